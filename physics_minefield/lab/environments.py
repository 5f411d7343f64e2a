"""Which environment a configuration names, and what the lab needs of it.

``env`` names one of the two stock worlds (``discrete``, ``continuous``), a registered Gymnasium
id (``Minefield-v0``, ``module:Id-v0`` which imports ``module`` first), or a class
(``module:Class``). Any of them runs in the lab if it offers a bounded ``Box`` observation and a
``Discrete`` or bounded ``Box`` action; its observations are scaled into the agents' [0, 1] from
the space's bounds, by the one function both the lab and ``agent_for`` use. A variant's own code
is part of a result's provenance: its source is hashed beside the package's.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.util
import inspect
import json
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import gymnasium as gym
import numpy as np

from falcon_core import ParameterError
from physics_minefield.lab.world_errors import api_error, in_user_code, is_user_file, reset, user_code, world_error

STOCK = {
    "discrete": "physics_minefield.env:MinefieldEnv",
    "continuous": "physics_minefield.continuous:MinefieldContinuousEnv",
}
ENTRY_HELP = "discrete, continuous, a registered Gymnasium id, module:Id-v0, module:Class or path/file.py:Class"


def is_stock(kind: str) -> bool:
    """Whether ``kind`` names one of the two stock worlds by its short name."""
    return kind in STOCK


@functools.cache
def entry(kind: str) -> tuple[type, str | None]:
    """The environment class ``kind`` names, and the Gymnasium id to make it by (None: call the class)."""
    if not isinstance(kind, str) or not kind.strip():
        raise ParameterError(f"env={kind!r} is not allowed: expected {ENTRY_HELP}")
    if is_stock(kind):
        module, _, name = STOCK[kind].partition(":")
        return getattr(importlib.import_module(module), name), None
    module, sep, name = kind.rpartition(":")
    if sep:
        try:
            loaded = _import(module)
        except (ImportError, SyntaxError) as error:
            raise ParameterError(f"env={kind!r}: cannot import {module!r} ({error}); expected {ENTRY_HELP}") from None
        target = getattr(loaded, name, None)
        if inspect.isclass(target):
            if not issubclass(target, gym.Env):
                raise ParameterError(f"env={kind!r} is not allowed: {name} is not a gymnasium.Env class")
            return target, None
        if name not in gym.registry:
            raise ParameterError(f"env={kind!r}: {module} defines no class and registers no Gymnasium id {name!r}")
        return _spec_class(kind, name), name  # the module is imported: make it by the id alone
    import physics_minefield  # noqa: F401  (registers the package's own ids)

    if kind not in gym.registry:
        raise ParameterError(f"env={kind!r} is not allowed: expected {ENTRY_HELP} (no Gymnasium id {kind!r})")
    return _spec_class(kind, kind), kind


def _import(module: str) -> ModuleType:
    """A module by its dotted name, or a Python file by its path (``variants/current.py``), imported once."""
    if not module.strip():
        raise ImportError("the module name before ':' is empty")
    if not module.endswith(".py"):
        try:
            return importlib.import_module(module)
        except (ImportError, SyntaxError):
            raise  # a module that cannot be imported: told as such by the caller
        except Exception as error:
            raise world_error(error, "the environment's module") from None
    path = Path(module).resolve()
    name = f"minefield_variant_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}_{path.stem}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or not path.is_file():
        raise ImportError(f"no such file {path}")
    if str(path.parent) not in sys.path:  # a variant imports the files beside it, here and in every worker
        sys.path.insert(0, str(path.parent))
    loaded = importlib.util.module_from_spec(spec)
    sys.modules[name] = loaded
    before = set(sys.modules)
    try:
        spec.loader.exec_module(loaded)
    except (ImportError, SyntaxError):
        del sys.modules[name]
        raise  # a module that cannot be imported: told as such by the caller
    except Exception as error:
        del sys.modules[name]
        raise world_error(error, "the environment's module") from None
    except BaseException:
        del sys.modules[name]
        raise
    _IMPORTED[name] = [sys.modules[m] for m in set(sys.modules) - before]  # what its import brought in
    return loaded


def resolved_module(module: str) -> str:
    """A module's name as it is, or a file's path made absolute."""
    return str(Path(module).expanduser().resolve()) if module.endswith(".py") else module


def import_user_module(module: str, option: str) -> ModuleType:
    """Import a module of the user's by name or path, refusing one that cannot be found in one line."""
    try:
        return _import(module)
    except (ImportError, SyntaxError) as error:
        raise ParameterError(f"{option}={module!r}: cannot import it ({error})") from None


def resolved_kind(kind: object) -> object:
    """``kind`` with a file's path made absolute (``variants/ferry.py:Ferry`` -> ``/home/.../ferry.py:Ferry``), so
    that a configuration names the same file from any folder and on any worker; any other name as it is."""
    if not isinstance(kind, str):
        return kind
    module, sep, name = kind.rpartition(":")
    if not sep or not module.endswith(".py"):
        return kind
    return f"{Path(module).expanduser().resolve()}:{name}"


def parameters(kind: str) -> frozenset[str]:
    """The names of the arguments the environment's constructor takes (its registration's included); where it
    passes ``**keywords`` on, the arguments of the classes it derives from too."""
    cls, env_id = entry(kind)
    names: set[str] = set(gym.registry[env_id].kwargs) if env_id is not None else set()
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        signature = inspect.signature(init)
        names |= {p.name for p in signature.parameters.values() if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)}
        if not any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values()):
            break
    names.discard("self")
    return frozenset(names)


def copy_of(env: gym.Env) -> gym.Env:
    """A copy of an environment object (wrappers included) to step without touching the original; the original
    itself when it cannot be copied."""
    import copy

    try:
        return copy.deepcopy(env)
    except Exception:  # noqa: BLE001  (an environment holding what cannot be copied: step the original)
        return env


def _spec_class(kind: str, env_id: str) -> type:
    """The class a registered id makes (a factory function's environment class is read by making one)."""
    creator = gym.registry[env_id].entry_point
    made = gym.envs.registration.load_env_creator(creator) if isinstance(creator, str) else creator
    if inspect.isclass(made):
        return made
    env = gym.make(env_id)
    try:
        return type(env.unwrapped)
    finally:
        env.close()


def class_path(cls: type) -> str:
    """``module:Class`` of a class, as ``env`` names it."""
    return f"{cls.__module__}:{cls.__qualname__}"


def make(kind: str, arguments: Mapping) -> gym.Env:
    """The environment ``kind`` names, made with ``arguments`` (the environment checks them itself)."""
    cls, env_id = entry(kind)
    try:
        env = gym.make(env_id, **arguments) if env_id is not None else cls(**arguments)
    except TypeError as error:
        if in_user_code(error):  # raised by the constructor's own code, not by the call's keywords
            raise world_error(error, cls=cls) from None
        raise ParameterError(f"env={kind!r} does not take these arguments {dict(arguments)!r}: {error}") from None
    except Exception as error:
        raise world_error(error, cls=cls) from None
    for name in ("observation_space", "action_space"):
        if not isinstance(getattr(env, name, None), gym.spaces.Space):
            raise api_error(
                f"the constructor must set {name} to a gymnasium.spaces.Space", "it set none", env, "__init__"
            )
    return env


def check_arguments(kind: str, arguments: Mapping) -> None:
    """Refuse arguments the environment's constructor does not take, without making the environment."""
    cls, env_id = entry(kind)
    given = dict(arguments)
    if env_id is not None:
        given = {**gym.registry[env_id].kwargs, **given}
    try:
        inspect.signature(cls).bind(**given)
    except TypeError as error:
        raise ParameterError(f"env={kind!r} does not take the arguments {dict(arguments)!r}: {error}") from None


def default_argument(kind: str, name: str) -> object:
    """The value an environment's argument takes when none is given: its registration's, else its
    constructor's default (None when it has neither)."""
    cls, env_id = entry(kind)
    if env_id is not None and name in gym.registry[env_id].kwargs:
        return gym.registry[env_id].kwargs[name]
    parameter = inspect.signature(cls).parameters.get(name)
    return None if parameter is None or parameter.default is inspect.Parameter.empty else parameter.default


MEASURE_STEPS = 10_000  # random-policy steps that measure the bounds of an unbounded observation
MEASURE_SEED = 0  # their seed: the same bounds in every process, recorded with the results
MEASURE_MARGIN = 0.1  # measured bounds are widened by this share of their span on each side


@dataclass(frozen=True)
class WorldFacts:
    """What the lab reads of a made environment: its spaces, and the reward range it declares (None: none)."""

    observation: gym.Space
    action: gym.Space
    reward_range: tuple[float, float] | None


@functools.cache
def facts(kind: str, arguments_json: str) -> WorldFacts:
    """The spaces and declared reward range of ``kind`` made with these arguments (as JSON), read once a process
    (an environment's spaces are known only once it is made); the action space is checked against the lab's
    minimum."""
    env = make(kind, json.loads(arguments_json))
    try:
        check_action_space(kind, env.action_space)
        return WorldFacts(env.observation_space, env.action_space, declared_reward_range(env))
    finally:
        env.close()


def spaces(kind: str, arguments_json: str) -> tuple[gym.Space, gym.Space]:
    """The observation and action spaces of ``kind`` made with these arguments (as JSON)."""
    made = facts(kind, arguments_json)
    return made.observation, made.action


def declared_reward_range(env: gym.Env) -> tuple[float, float] | None:
    """The finite (low, high) an environment declares its rewards lie in, as Gymnasium 0.x's ``reward_range``
    attribute did (read through wrappers); None when it declares none or an infinite one."""
    for layer in _layers(env):
        declared = getattr(layer, "__dict__", {}).get("reward_range", getattr(type(layer), "reward_range", None))
        if declared is None:
            continue
        try:
            low, high = (float(v) for v in declared)
        except (TypeError, ValueError):
            return None
        return (low, high) if np.isfinite(low) and np.isfinite(high) and low < high else None
    return None


def _layers(env: gym.Env) -> list:
    """An environment and the environments it wraps, outermost first."""
    layers, current = [], env
    while current is not None and current not in layers:
        layers.append(current)
        current = getattr(current, "env", None)
    return layers


def check_action_space(kind: str, action: gym.Space) -> None:
    """Refuse an action the lab's agents cannot take: they need a ``Discrete`` or a bounded 1-D ``Box`` action."""
    bounded_box = (
        isinstance(action, gym.spaces.Box) and np.all(np.isfinite(action.low)) and np.all(np.isfinite(action.high))
    )
    if not isinstance(action, gym.spaces.Discrete) and not (bounded_box and len(action.shape) == 1):
        raise ParameterError(
            f"env={kind!r} is not allowed: its action space {action} is neither Discrete nor a bounded 1-D Box"
        )


def flat_space(kind: str, observation: gym.Space) -> gym.spaces.Box:
    """The observation as one vector, in Gymnasium's flattening order (``gymnasium.spaces.flatten``: a Dict's
    entries in its keys' order, a Tuple's in its order, a Discrete one-hot); refuses a space that has none."""
    if isinstance(observation, gym.spaces.Box) and len(observation.shape) == 1:
        return observation
    try:
        flat = gym.spaces.flatten_space(observation)
    except NotImplementedError:
        flat = None
    if not isinstance(flat, gym.spaces.Box):
        raise ParameterError(
            f"env={kind!r} is not allowed: its observation space {observation} has no flat vector form (the agents "
            "read a vector: Box, Discrete, MultiDiscrete, MultiBinary, or a Dict or Tuple of them)"
        )
    return flat


def unbounded(kind: str, observation: gym.Space) -> bool:
    """Whether some entry of the flattened observation has an infinite bound."""
    flat = flat_space(kind, observation)
    return not (np.all(np.isfinite(flat.low)) and np.all(np.isfinite(flat.high)))


def resolve_bounds(kind: str, observation: gym.Space, given: object, measure: Callable[[], np.ndarray]) -> list | None:
    """The bounds of every flattened observation entry the agents scale by, as [[low, high], ...]: None where the
    space's own are finite and none are given. ``given`` is None, one [low, high] for every unbounded entry, or
    one pair per entry (replacing the space's); unbounded entries with none given are ``measure()``d."""
    flat = flat_space(kind, observation)
    low, high = np.asarray(flat.low, dtype=np.float64).copy(), np.asarray(flat.high, dtype=np.float64).copy()
    infinite = ~(np.isfinite(low) & np.isfinite(high))
    if given is None and not infinite.any():
        return None
    allowed = f"one [low, high] for every unbounded entry, or {low.size} of them (one an entry), each low < high"
    pairs = _pairs(given, allowed)
    if pairs is None:  # measured from random steps, widened by a margin
        seen = measure()
        span = np.maximum(seen[1] - seen[0], 1e-6)
        low[infinite] = (seen[0] - MEASURE_MARGIN * span)[infinite]
        high[infinite] = (seen[1] + MEASURE_MARGIN * span)[infinite]
    elif len(pairs) == 1:
        low[infinite], high[infinite] = pairs[0]
    elif len(pairs) == low.size:
        low, high = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
    else:
        raise ParameterError(f"obs_bounds={given!r} is not allowed for env={kind!r}: expected {allowed}")
    return [[round(float(a), 9), round(float(b), 9)] for a, b in zip(low, high)]


def _pairs(given: object, allowed: str) -> list[tuple[float, float]] | None:
    """``obs_bounds`` as a list of (low, high) pairs (None: none given), or the error."""
    if given is None:
        return None
    try:
        items = list(given)  # type: ignore[call-overload]
        if len(items) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            items = [items]
        pairs = [(float(a), float(b)) for a, b in items]
    except (TypeError, ValueError):
        raise ParameterError(f"obs_bounds={given!r} is not allowed: expected {allowed}") from None
    if not pairs or any(not (np.isfinite(a) and np.isfinite(b) and a < b) for a, b in pairs):
        raise ParameterError(f"obs_bounds={given!r} is not allowed: expected {allowed}")
    return pairs


def measure_observations(env: gym.Env, kind: str, steps: int = MEASURE_STEPS, seed: int = MEASURE_SEED) -> np.ndarray:
    """The lowest and highest value of every flattened observation entry over ``steps`` random-policy steps of
    ``env`` (valid actions only where it masks them), from ``seed``: a (2, n) array."""
    space = env.observation_space
    flat = flat_space(kind, space)
    env.action_space.seed(seed)
    obs, info = reset(env, seed=seed)
    seen = np.empty((2, flat.shape[0]))
    seen[0] = seen[1] = gym.spaces.flatten(space, obs)
    for _ in range(steps):
        mask = info.get("action_mask")
        action = env.action_space.sample(mask=np.asarray(mask, np.int8)) if mask is not None else None
        with user_code():
            obs, _, terminated, truncated, info = env.step(env.action_space.sample() if action is None else action)
        values = gym.spaces.flatten(space, obs)
        np.minimum(seen[0], values, out=seen[0])
        np.maximum(seen[1], values, out=seen[1])
        if terminated or truncated:
            obs, info = reset(env)
    return seen


@functools.cache
def measured_bounds(kind: str, arguments_json: str) -> np.ndarray:
    """``measure_observations`` of ``kind`` made with these arguments, once a process."""
    env = make(kind, json.loads(arguments_json))
    try:
        return measure_observations(env, kind)
    finally:
        env.close()


def check_spaces(kind: str, observation: gym.Space, action: gym.Space, bounds: list | None = None) -> None:
    """Refuse an environment the lab's agents cannot run: an observation with a flat form whose every entry has
    finite bounds (the space's, or ``bounds``), and a ``Discrete`` or bounded 1-D ``Box`` action."""
    check_action_space(kind, action)
    if bounds is None and unbounded(kind, observation):
        raise ParameterError(
            f"env={kind!r} is not allowed: its observation space {observation} has unbounded entries, and no bounds "
            "were measured or given for them (obs_bounds: --obs-bounds LO:HI in the lab, agent_for(env, "
            "obs_bounds=...) in Python)"
        )


def observation_scaler(
    space: gym.Space, bounds: list | None = None, kind: str = "env"
) -> Callable[[object], np.ndarray] | None:
    """The map of an observation of ``space`` into the agents' flat [0, 1] vector: flattened, then scaled by
    ``bounds`` (one [low, high] an entry) or the space's own bounds and clipped; None when it already is one."""
    flat = flat_space(kind, space)
    if bounds is None:
        low, high = np.asarray(flat.low, dtype=np.float64), np.asarray(flat.high, dtype=np.float64)
    else:
        low, high = np.array([b[0] for b in bounds], np.float64), np.array([b[1] for b in bounds], np.float64)
    if flat is space and np.all(low == 0.0) and np.all(high == 1.0):
        return None
    span = np.where(high > low, high - low, 1.0)
    nested = flat is not space

    def scale(observation: object) -> np.ndarray:
        values = gym.spaces.flatten(space, observation) if nested else observation
        flat_values = np.asarray(values, dtype=np.float64).ravel()
        return np.clip((flat_values - low) / span, 0.0, 1.0).astype(np.float32)

    return scale


def for_agents(env: gym.Env, kind: str, bounds: list | None = None) -> gym.Env:
    """``env`` as the lab's agents read it: its observation flattened and scaled into [0, 1] (unchanged when it is
    already such a vector)."""
    check_spaces(kind, env.observation_space, env.action_space, bounds)
    scale = observation_scaler(env.observation_space, bounds, kind)
    if scale is None:
        return env
    width = flat_space(kind, env.observation_space).shape[0]
    return gym.wrappers.TransformObservation(env, scale, gym.spaces.Box(0.0, 1.0, (width,), np.float32))


def outcome(info: Mapping, terminated: bool, truncated: bool) -> str:
    """How an episode ended, from its last step: the environment's ``outcome``, else Gymnasium's ``is_success``
    ("success", else "timeout" when cut by a time limit and "failure" otherwise), else "end" (no success signal:
    its return is its measure)."""
    told = info.get("outcome")
    if isinstance(told, str):
        return told
    if "is_success" in info:
        return "success" if bool(info["is_success"]) else ("timeout" if truncated and not terminated else "failure")
    return "end"


@functools.cache
def checked(kind: str, arguments_json: str) -> str | None:
    """What Gymnasium's ``check_env`` finds in ``kind`` made with these arguments, as one line (None: nothing);
    once a process. It reports; it refuses nothing (a world the checker dislikes may still run)."""
    import warnings

    from gymnasium.utils.env_checker import check_env

    env = make(kind, json.loads(arguments_json))
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                check_env(env.unwrapped, skip_render_check=True)
            except Exception as error:  # noqa: BLE001  (the checker's finding, reported)
                return f"env={kind!r}: Gymnasium's check_env stops at {type(error).__name__}: {_first_line(error)}"
    finally:
        env.close()
    found = sorted({_first_line(w.message) for w in caught})
    if not found:
        return None
    more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
    return f"env={kind!r}: Gymnasium's check_env warns: {found[0]}{more}"


def _first_line(message: object) -> str:
    """A message's first line, without the colour codes Gymnasium's logger adds."""
    import re

    text = re.sub(r"\x1b\[[0-9;]*m", "", str(message)).strip()
    return text.splitlines()[0] if text else type(message).__name__


@functools.cache
def facts_horizon(kind: str, arguments_json: str) -> int | None:
    """The horizon of ``kind`` made with these arguments (None when it states none)."""
    env = make(kind, json.loads(arguments_json))
    try:
        return horizon(env)
    except ParameterError:
        return None
    finally:
        env.close()


def horizon(env: gym.Env) -> int:
    """The most steps an episode of ``env`` takes: its ``max_steps``, or its spec's ``max_episode_steps``."""
    steps = getattr(env.unwrapped, "max_steps", None) or getattr(env.spec, "max_episode_steps", None)
    if not isinstance(steps, int) or steps < 1:
        raise ParameterError(
            f"env={class_path(type(env.unwrapped))!r} states no horizon (no max_steps, no max_episode_steps): a "
            "deep baseline's budget is trials x horizon steps; register the id with max_episode_steps"
        )
    return steps


def variant_source(kind: str, imports: tuple[str, ...] = ()) -> dict | None:
    """The SHA-256 of the user's code a run depends on: the variant's module (or the folder of its top-level
    package) and every module of the user's it uses (through its namespace, its classes' bases, or what its
    import brought in), and the ``imports`` modules (``--import``): every file that lies outside the installed
    packages, the standard library and this package. None when there is none (the package's own
    environments, which the package's source hash covers)."""
    modules = [sys.modules.get(entry(kind)[0].__module__)] if kind else []
    modules += [_import(name) for name in imports]
    files = sorted(user_files([m for m in modules if m is not None]))
    if not files:
        return None
    digest = hashlib.sha256()
    for file in files:
        digest.update(f"{file.name}\0".encode())
        digest.update(file.read_bytes())
        digest.update(b"\0")
    record = {"env": kind, "files": [str(file) for file in files], "sha256": digest.hexdigest()}
    if kind:
        record["class"] = class_path(entry(kind)[0])
    return record


def user_files(modules: list[ModuleType]) -> set[Path]:
    """The source files of ``modules`` and of every user module they reach (a module, class or function of their
    namespace, the bases of their classes, the modules imported while they were): files not under an installed
    location (site-packages, the standard library) nor this package's own folders."""
    seen: set[Path] = set()
    queue = list(modules)
    while queue:
        module = queue.pop()
        path = _user_path(module)
        if path is None or path in seen:
            continue
        seen.add(path)
        if path.name == "__init__.py":  # a package of the user's: every module file in it
            seen |= {p for p in path.parent.rglob("*.py") if "__pycache__" not in p.parts}
        for value in list(vars(module).values()) + list(_IMPORTED.get(module.__name__, ())):
            owner = value if isinstance(value, ModuleType) else sys.modules.get(getattr(value, "__module__", "") or "")
            if owner is not None:
                queue.append(owner)
            for base in getattr(value, "__mro__", ())[1:] if inspect.isclass(value) else ():
                queue.append(sys.modules.get(base.__module__))
        queue = [m for m in queue if m is not None]
    return seen


#: the modules first imported while a variant's file ran (module name -> those modules), read by user_files
_IMPORTED: dict[str, list[ModuleType]] = {}


def _user_path(module: ModuleType) -> Path | None:
    """The source file of a module of the user's (None for an installed, built-in or compiled one)."""
    file = getattr(module, "__file__", None)
    if not file or not file.endswith(".py") or not is_user_file(file):
        return None
    return Path(file).resolve()
