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
from pathlib import Path
from types import ModuleType

import gymnasium as gym
import numpy as np

from falcon_core import ParameterError
from physics_minefield.lab.storage import SOURCE_PACKAGES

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
    if not module.endswith(".py"):
        return importlib.import_module(module)
    path = Path(module).resolve()
    name = f"minefield_variant_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}_{path.stem}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or not path.is_file():
        raise ImportError(f"no such file {path}")
    loaded = importlib.util.module_from_spec(spec)
    sys.modules[name] = loaded
    try:
        spec.loader.exec_module(loaded)
    except BaseException:
        del sys.modules[name]
        raise
    return loaded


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
        return gym.make(env_id, **arguments) if env_id is not None else cls(**arguments)
    except TypeError as error:
        raise ParameterError(f"env={kind!r} does not take these arguments {dict(arguments)!r}: {error}") from None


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


@functools.cache
def spaces(kind: str, arguments_json: str) -> tuple[gym.Space, gym.Space]:
    """The observation and action spaces of ``kind`` made with these arguments (as JSON), made once a process
    (an environment's spaces are known only once it is made); both are checked against the lab's minimum."""
    env = make(kind, json.loads(arguments_json))
    try:
        check_spaces(kind, env.observation_space, env.action_space)
        return env.observation_space, env.action_space
    finally:
        env.close()


def check_spaces(kind: str, observation: gym.Space, action: gym.Space) -> None:
    """Refuse an environment the lab's agents cannot run: they need a bounded ``Box`` observation and a
    ``Discrete`` or bounded ``Box`` action."""
    if (
        not isinstance(observation, gym.spaces.Box)
        or not np.all(np.isfinite(observation.low))
        or not np.all(np.isfinite(observation.high))
    ):
        raise ParameterError(
            f"env={kind!r} is not allowed: its observation space {observation} is not a bounded Box (the agents "
            "read values scaled from the bounds; wrap it, e.g. with gymnasium.wrappers.TransformObservation)"
        )
    bounded_box = (
        isinstance(action, gym.spaces.Box) and np.all(np.isfinite(action.low)) and np.all(np.isfinite(action.high))
    )
    if not isinstance(action, gym.spaces.Discrete) and not (bounded_box and len(action.shape) == 1):
        raise ParameterError(
            f"env={kind!r} is not allowed: its action space {action} is neither Discrete nor a bounded 1-D Box"
        )


def observation_scaler(space: gym.spaces.Box) -> Callable[[np.ndarray], np.ndarray] | None:
    """The map of an observation of ``space`` into [0, 1] by its bounds (flattened); None when it already is."""
    low, high = np.asarray(space.low, dtype=np.float64), np.asarray(space.high, dtype=np.float64)
    if len(space.shape) == 1 and np.all(low == 0.0) and np.all(high == 1.0):
        return None
    low, span = low.ravel(), np.where(high > low, high - low, 1.0).ravel()

    def scale(observation: np.ndarray) -> np.ndarray:
        flat = np.asarray(observation, dtype=np.float64).ravel()
        return np.clip((flat - low) / span, 0.0, 1.0).astype(np.float32)

    return scale


def for_agents(env: gym.Env, kind: str) -> gym.Env:
    """``env`` as the lab's agents read it: its observation scaled into [0, 1] (unchanged when it is already)."""
    check_spaces(kind, env.observation_space, env.action_space)
    scale = observation_scaler(env.observation_space)
    if scale is None:
        return env
    width = int(np.prod(env.observation_space.shape))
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


def horizon(env: gym.Env) -> int:
    """The most steps an episode of ``env`` takes: its ``max_steps``, or its spec's ``max_episode_steps``."""
    steps = getattr(env.unwrapped, "max_steps", None) or getattr(env.spec, "max_episode_steps", None)
    if not isinstance(steps, int) or steps < 1:
        raise ParameterError(
            f"env={class_path(type(env.unwrapped))!r} states no horizon (no max_steps, no max_episode_steps): a "
            "deep baseline's budget is trials x horizon steps; register the id with max_episode_steps"
        )
    return steps


def variant_source(kind: str) -> dict | None:
    """The SHA-256 of a variant's source: its module file, or the folder of its top-level package when it has one
    (None for the package's own environments, which the package's source hash covers)."""
    cls, _ = entry(kind)
    module = sys.modules.get(cls.__module__)
    top = cls.__module__.partition(".")[0]
    if top in SOURCE_PACKAGES or module is None or getattr(module, "__file__", None) is None:  # hashed already
        return None
    path = Path(module.__file__).resolve()
    package = sys.modules.get(top)
    root = Path(package.__file__).resolve().parent if "." in cls.__module__ and package and package.__file__ else None
    files = sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts) if root else [path]
    digest = hashlib.sha256()
    for file in files:
        digest.update(f"{file.relative_to(root).as_posix() if root else file.name}\0".encode())
        digest.update(file.read_bytes())
        digest.update(b"\0")
    return {"env": kind, "class": class_path(cls), "files": str(root or path), "sha256": digest.hexdigest()}
