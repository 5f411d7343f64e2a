"""The environment of an experiment, as the lab describes it: ``EnvConfig``, one frozen dataclass of the
world's name and arguments, checked on construction by the environment itself; for a world that is not
stock it records only what it was given (its ``kwargs``). Each field carries its command-line option
(``option``): its help, its flag and, where the field's type does not say it, how its text is read."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from falcon_core import ParameterError
from falcon_core.parameters import reward_range_pair
from falcon_core.presets import derived_values, preset_values
from physics_minefield.continuous import BEARINGS as CONTINUOUS_BEARINGS
from physics_minefield.continuous import CONTROLLERS
from physics_minefield.lab import environments
from physics_minefield.lab.environments import MEASURE_STEPS

SONARS = ("grid", "continuous")
BEARINGS = tuple(CONTINUOUS_BEARINGS)  # the continuous world's bearing encodings, as it names them


#: environment arguments that only one of the two environments takes
ONLY = {
    "discrete": ("sonar_mode",),
    "continuous": (
        "controller",
        "bearing",
        "speed",
        "min_speed",
        "speed_control",
        "decision_seconds",
        "substeps",
        "sonar_range",
        "target_radius",
        "current",
        "target_distance",
        "sonar_rays",
    ),
}


def option(
    help: str,
    default: Any = None,
    option: str | None = None,
    choices: tuple = (),
    parse: Callable[[str], Any] | None = None,
    low: int | None = None,
) -> Any:
    """A dataclass field the command line offers as ``--option`` (default: the field's name), with this
    help, these choices and the field's default; its text is read as the field's type says (``parse``: a
    reader of its own, for a type that does not say how it is written; ``low``: an integer's least value)."""
    metadata = {"help": help, "option": option, "choices": choices, "parse": parse, "low": low}
    return field(default=default, metadata=metadata)


def reward_range_text(text: str) -> tuple[float, float]:
    """``LO,HI``: two numbers with LO < HI (a range of rewards), checked as the agent checks it."""
    try:
        return reward_range_pair("--reward-range", text.split(","))
    except ParameterError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not allowed: expected LO,HI, two finite numbers with LO < HI, e.g. -1,0"
        ) from None


def bounds_text(text: str) -> list:
    """``LO:HI`` (every unbounded observation entry), or ``LO:HI,LO:HI,...`` (one an entry)."""
    bad = f"{text!r} is not allowed: expected LO:HI, or LO:HI,LO:HI,... one an entry, each LO < HI"
    try:
        pairs = [tuple(float(v) for v in part.split(":")) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(bad) from None
    if any(len(p) != 2 or not (math.isfinite(p[0]) and math.isfinite(p[1]) and p[0] < p[1]) for p in pairs):
        raise argparse.ArgumentTypeError(bad)
    return [list(p) for p in pairs]


@dataclass(frozen=True)
class EnvConfig:
    """The task: which environment and its arguments (None: the environment's own default).

    ``kind`` names a stock world (``discrete``, ``continuous``), a registered Gymnasium id, ``module:Id-v0``
    or ``module:Class`` (``physics_minefield.lab.environments``). The stock worlds take the fields below
    (a field of the other world is refused); every environment takes ``kwargs``, passed to its
    constructor as they are. Each value is checked by the environment itself, so its ranges and
    choices live in one place.
    """

    kind: str = option(
        "discrete (Minefield-v0), continuous (MinefieldContinuous-v0), a registered Gymnasium id, module:Id-v0, "
        "module:Class or path/file.py:Class",
        "discrete",
        "env",
    )
    size: int = option("cells a side, in [4, 256]", 16)
    n_mines: int = option("mines, in [0, size^2 - 2]", 10, "mines")
    max_steps: int = option("decisions before a time-out, >= 1", 30)
    reward_scheme: str = option("reward scheme", "delayed", "reward", ("delayed", "immediate"))
    noise: str = option("sensor noise, e.g. sonar_gauss=0.5,bearing_flip=0.1 ('': none)", "")
    sonar_filter: int | str = option(
        "under sonar noise: N, each ray reports the mean of its last N readings along the same line; or map, "
        "an occupancy grid of the field (a Bayes filter) reports each ray's obstacle, erring toward danger",
        1,
    )
    map_posterior: bool | None = option(
        "behind the map filter: five more observation entries, each ray's probability of an adjacent obstacle"
    )
    sonar_mode: str | None = option("discrete world: sonar readings in whole moves or not", None, "sonar", SONARS)
    controller: str | None = option(
        "continuous world: a steering angle, the five moves, a differential drive (two wheel speeds) or a car-like "
        "bicycle model (steering angle and throttle)",
        None,
        None,
        CONTROLLERS,
    )
    bearing: str | None = option("continuous world: 8 or 16 sectors, or (sin, cos)", None, None, BEARINGS)
    speed: float | None = option("continuous world: cells per second, in (0, 10]")
    min_speed: float | None = option("continuous world: slowest speed under speed control, cells/s")
    speed_control: bool | None = option("continuous world: a second action dimension sets the speed (true/false)")
    decision_seconds: float | None = option("continuous world: seconds of motion per decision, in (0, 10]")
    substeps: int | None = option("continuous world: physics steps per decision, in [1, 1000]")
    sonar_range: float | None = option("continuous world: farthest sonar reading, in cells, >= 1")
    target_radius: float | None = option("continuous world: distance that counts as reaching the target, in cells")
    current: str | None = option("continuous world: the water's flow, uniform=VX:VY, vortex=S or shear=S (cells/s)")
    target_distance: bool | None = option("continuous world: one more observation entry, 1 / the target's distance")
    sonar_rays: int | None = option("continuous world: sonar rays spread over -90..+90 degrees, odd, in [3, 31]")
    reward_range: tuple[float, float] | None = option(
        "the range the world's rewards lie in, LO,HI (e.g. -1,0): TD-FALCON learns (r - LO) / (HI - LO); a reward "
        "outside it is refused. Default: the range the environment declares (its reward_range), else [0, 1]",
        None,
        None,
        (),
        reward_range_text,
    )
    obs_bounds: Any = option(
        "bounds of the observation the agents scale into [0, 1]: LO:HI for every unbounded entry, or LO:HI,LO:HI,... "
        f"one an entry. Default: the space's bounds, and for an unbounded entry the range seen in "
        f"{MEASURE_STEPS} random-policy steps from seed 0, widened by a tenth of it each side (recorded)",
        None,
        None,
        (),
        bounds_text,
    )
    imports: tuple[str, ...] = option(
        "a module (dotted name or path/file.py) to import first, here and in every worker: one that registers "
        "noise models (register_noise) or Gymnasium ids (repeatable; imports = [...] in the [env] table)",
        (),
        "import",
    )
    kwargs: Mapping[str, Any] = field(default_factory=dict)  # the environment's own arguments (--env-arg)
    given: gym.Env | None = field(default=None, compare=False, repr=False)  # agent_for: the environment object
    #   itself, wrappers included, whose spaces and observations are read instead of a new one's

    def __post_init__(self) -> None:
        if isinstance(self.imports, (str, bytes)) or not all(isinstance(m, str) and m for m in self.imports):
            raise ParameterError(
                f"imports={self.imports!r} is not allowed: expected a list of module names or path/file.py"
            )
        object.__setattr__(self, "imports", tuple(environments.resolved_module(m) for m in self.imports))
        self.load_imports()
        if self.given is None:
            object.__setattr__(self, "kind", environments.resolved_kind(self.kind))  # a file by its absolute path
            environments.entry(self.kind)  # refuses a name that names no environment
        if not isinstance(self.kwargs, Mapping) or not all(isinstance(k, str) for k in self.kwargs):
            raise ParameterError(
                f"kwargs={self.kwargs!r} is not allowed: expected a table of the environment's arguments"
            )
        object.__setattr__(self, "kwargs", dict(self.kwargs))
        if self.reward_range is not None:
            object.__setattr__(self, "reward_range", reward_range_pair("reward_range", self.reward_range))
        fields = [f for f in dataclasses.fields(self) if f.name in STOCK_FIELDS]
        if environments.is_stock(self.kind):
            other = "continuous" if self.kind == "discrete" else "discrete"
            for name in ONLY[other]:
                if getattr(self, name) is not None:
                    raise ParameterError(
                        f"{name}={getattr(self, name)!r} is not allowed with env={self.kind!r}: it is an argument of "
                        f"the {other} environment only"
                    )
            for f in fields:
                if f.name in self.kwargs:
                    flag = (f.metadata["option"] or f.name).replace("_", "-")
                    raise ParameterError(
                        f"kwargs has {f.name!r}, an option of the stock worlds: give it as --{flag} "
                        f"(env.{f.name} in a TOML file)"
                    )
        elif self.given is None:
            self._move_stock_options(fields)
            environments.check_arguments(self.kind, self.kwargs)
        facts = self.facts()
        bounds = environments.resolve_bounds(self.kind, facts.observation, self.obs_bounds, self._measure)
        environments.check_spaces(self.kind, facts.observation, facts.action, bounds)
        object.__setattr__(self, "obs_bounds", bounds)

    def load_imports(self) -> None:
        """Import the ``imports`` modules (once a process): what registers the world's noise models or ids."""
        for module in self.imports:
            environments.import_user_module(module, "imports")

    def _move_stock_options(self, fields: list[dataclasses.Field]) -> None:
        """For a world that is not stock: a stock option given (``--noise``, ``--mines``, ...) becomes its
        constructor's argument of that name when it takes one, and is refused in one line when it does not."""
        cls, _ = environments.entry(self.kind)
        takes = environments.parameters(self.kind)
        for f in fields:
            value = getattr(self, f.name)
            if value == f.default:
                continue
            flag = (f.metadata["option"] or f.name).replace("_", "-")
            if f.name not in takes:
                raise ParameterError(
                    f"--{flag} {value!r} is not allowed with env={self.kind!r}: {cls.__name__} takes no argument "
                    f"{f.name!r} (its arguments: {', '.join(sorted(takes)) or 'none'})"
                )
            if f.name in self.kwargs and self.kwargs[f.name] != value:
                raise ParameterError(
                    f"{f.name} is given twice for env={self.kind!r}: --{flag} {value!r} and --env-arg "
                    f"{f.name}={self.kwargs[f.name]!r}; give it once"
                )
            self.kwargs[f.name] = value
            object.__setattr__(self, f.name, f.default)

    def _measure(self) -> Any:
        """The range every observation entry took in the lab's random-policy steps (its unbounded entries'
        bounds): on a copy of the given environment, else on one made with these arguments."""
        if self.given is None:
            return environments.measured_bounds(self.kind, self._key())
        return environments.measure_observations(environments.copy_of(self.given), self.kind)

    def to_dict(self) -> dict:
        """Plain JSON-ready form (the ``env`` table of config.json): a stock world's every field, any other
        world's name, the arguments it received (``kwargs``) and the lab's two maps of its values."""
        if environments.is_stock(self.kind):
            names = [f.name for f in dataclasses.fields(self) if f.name != "given"]
        else:
            names = ["kind", "kwargs", "reward_range", "obs_bounds", "imports"]
        out = {name: getattr(self, name) for name in names}
        out["kwargs"], out["imports"] = dict(self.kwargs), list(self.imports)
        if out["reward_range"] is not None:
            out["reward_range"] = list(out["reward_range"])
        return out

    def arguments(self) -> dict:
        """The keyword arguments of the environment's constructor."""
        if not environments.is_stock(self.kind):
            return dict(self.kwargs)
        names = ("size", "n_mines", "max_steps", "reward_scheme", "noise", "sonar_filter", "map_posterior")
        names += ONLY[self.kind]
        return {**{name: getattr(self, name) for name in names if getattr(self, name) is not None}, **self.kwargs}

    def environment(self) -> gym.Env:
        """The environment, as the lab's agents read it (observations flattened and scaled into [0, 1])."""
        self.load_imports()  # a worker's first use of a configuration made elsewhere
        return environments.for_agents(environments.make(self.kind, self.arguments()), self.kind, self.obs_bounds)

    def facts(self) -> Any:
        """The environment's spaces and the reward range it declares (``environments.WorldFacts``), read once
        a process (from the given environment itself, for ``agent_for``)."""
        if self.given is not None:
            env = self.given
            return environments.WorldFacts(
                env.observation_space, env.action_space, environments.declared_reward_range(env)
            )
        return environments.facts(self.kind, self._key())

    def spaces(self) -> tuple[gym.Space, gym.Space]:
        """The environment's observation and action spaces (made once a process)."""
        facts = self.facts()
        return facts.observation, facts.action

    def learned_reward_range(self) -> tuple[float, float] | None:
        """The range TD-FALCON maps the world's rewards from: the one given, else the one the environment
        declares; None for [0, 1] (no map)."""
        declared = self.reward_range or self.facts().reward_range
        return None if declared is None or tuple(declared) == (0.0, 1.0) else tuple(declared)

    def _key(self) -> str:
        """The arguments as one string: what the environment is made with, and the key of its checks."""
        return json.dumps(self.arguments(), sort_keys=True, default=repr)

    def argument(self, name: str) -> Any:
        """The value the environment's argument ``name`` takes: this configuration's, else (another
        environment) its registration's or its constructor's default; None when none is known."""
        given = self.arguments()
        if name in given or environments.is_stock(self.kind):
            return given.get(name)
        return environments.default_argument(self.kind, name)

    def with_argument(self, name: str, value: Any) -> EnvConfig:
        """A copy that gives the environment's argument ``name`` this value (a stock option, or a kwarg)."""
        if environments.is_stock(self.kind) and name in STOCK_FIELDS:
            return dataclasses.replace(self, **{name: value})
        return dataclasses.replace(self, kwargs={**self.kwargs, name: value})

    def takes(self, name: str) -> bool:
        """Whether the environment takes the argument ``name`` (a stock world takes its own options)."""
        if environments.is_stock(self.kind):
            return name in STOCK_FIELDS and name not in ONLY["continuous" if self.kind == "discrete" else "discrete"]
        return name in environments.parameters(self.kind)

    @property
    def family(self) -> str | None:
        """Which stock world the environment is or is built on (its class derives from it): "discrete",
        "continuous", or None for any other environment."""
        from physics_minefield.continuous import MinefieldContinuousEnv
        from physics_minefield.env import MinefieldEnv

        cls = type(self.given.unwrapped) if self.given is not None else environments.entry(self.kind)[0]
        if issubclass(cls, MinefieldContinuousEnv):
            return "continuous"
        return "discrete" if issubclass(cls, MinefieldEnv) else None

    @property
    def steering(self) -> bool:
        """True for an environment with a continuous action (the continuous world's steering)."""
        if self.given is None and environments.is_stock(self.kind):
            return self.kind == "continuous" and self.controller != "moves"
        return isinstance(self.spaces()[1], gym.spaces.Box)

    def description(self) -> list[str]:
        """What would run in this world, as lines: its arguments with their defaults and the values given, its
        spaces, how the agents read its observations and rewards, and its horizon (highway-env's
        ``default_config()``, for any world)."""
        facts, given = self.facts(), self.arguments()
        cls, env_id = environments.entry(self.kind)
        lines = [f"env: {self.kind} (class {environments.class_path(cls)}{f', id {env_id}' if env_id else ''})"]
        lines.append("arguments (* given here; the others at their defaults), with the value the world runs with:")
        made = environments.make(self.kind, given)
        try:
            for name in sorted(environments.parameters(self.kind) - {"render_mode"}):
                value = given[name] if name in given else self.argument(name)
                held = getattr(made.unwrapped, name, value)  # the value the world resolved it to (max_steps=None: 30)
                if name not in given and (held is None or isinstance(held, (bool, int, float, str))):
                    value = held  # an attribute of another kind under the argument's name is not its value
                lines.append(f"  {'*' if name in given else ' '} {name} = {value!r}")
        finally:
            made.close()
        width = environments.flat_space(self.kind, facts.observation).shape[0]
        lines.append(f"observation: {facts.observation} -> {width} values in [0, 1] for the agents")
        if self.obs_bounds is not None:
            scaled = ", ".join(f"{a:g}:{b:g}" for a, b in self.obs_bounds)
            lines.append(f"  scaled by the bounds (low, high) of each entry: {scaled}")
        lines.append(f"action: {facts.action}")
        declared = self.learned_reward_range()
        source = (
            "given" if self.reward_range else "declared by the environment" if facts.reward_range else "the default"
        )
        lines.append(
            f"reward range: {list(declared or (0.0, 1.0))} ({source}; TD-FALCON learns (r - low) / (high - low))"
        )
        limit = environments.facts_horizon(self.kind, self._key())
        lines.append(f"horizon: {limit if limit else 'none stated (no max_steps, no max_episode_steps)'}")
        return lines


#: the fields of the stock worlds' own options (every other field applies to any world)
STOCK_FIELDS = frozenset(
    name
    for name in EnvConfig.__dataclass_fields__
    if name not in ("kind", "kwargs", "given", "reward_range", "obs_bounds", "imports")
)


def world_preset(env: EnvConfig, rules: bool = False) -> str | None:
    """The preset DA runs by default in this world: the world preset measured best there (None: the library's
    default). The grid world: ``grid`` on clean sonar, ``grid-map`` behind the map filter, ``noisy`` under
    sonar noise otherwise; the continuous world: ``steering`` with one continuous action, ``vehicle`` with the
    two controls of the bicycle model or the differential drive, ``moves`` with the five moves. Starting from
    rules on the clean grid: ``knowledge`` (its loop breaking measured no gain)."""
    if env.family == "discrete":
        if not sonar_noise(env):
            return "knowledge" if rules else "grid"
        return "grid-map" if env.argument("sonar_filter") == "map" and not rules else "noisy"
    if env.family == "continuous":
        if env.argument("controller") in ("bicycle", "differential"):
            return "vehicle"
        return "steering" if env.steering else "moves"
    return "knowledge" if rules else None


def sonar_noise(env: EnvConfig) -> bool:
    """Whether the world's sonar is noisy (a sonar model at a level above 0)."""
    from physics_minefield.noise import parse_noise

    noise = env.argument("noise")
    return any(model.kind.acts_on == "sonar" and model.level > 0 for model in parse_noise(noise or ""))


def world_derived(env: EnvConfig) -> dict:
    """The values derived from what a world the lab knows no preset for declares (``falcon_core.presets.
    derived_values``): the size of its flattened observation, whether some entry's bounds are not declared (and so
    measured or given), its action space and its horizon."""
    observation, action = env.spaces()
    if env.given is not None:
        try:
            horizon: int | None = environments.horizon(env.given)
        except ParameterError:
            horizon = None
    else:
        horizon = environments.facts_horizon(env.kind, env._key())
    if isinstance(action, gym.spaces.Discrete):
        actions = {"n_actions": int(action.n)}
    else:
        actions = {"action_dims": int(action.shape[0])}
    return derived_values(
        int(environments.flat_space(env.kind, observation).shape[0]),
        horizon=horizon,
        measured_bounds=environments.unbounded(env.kind, observation),
        **actions,
    )


def world_values(env: EnvConfig, preset: str, rules: bool) -> dict:
    """What the lab adds to its world preset, each a value that the world itself decides, recorded in
    ``resolved_params``: the steering lattice of a sonar of other than five rays (one value a ray, so that
    what is explored is what the sensor measured), and, starting from rules where the world's preset is
    not ``knowledge``, the knowledge preset's hold of the rules."""
    values: dict = {}
    if preset == "steering" and (env.argument("sonar_rays") or 5) != 5:
        values["explore_lattice"] = env.argument("sonar_rays")
    if rules and preset != "knowledge":
        values.update({k: v for k, v in preset_values("knowledge").items()})
    if rules and preset in ("grid", "grid-map"):
        values["loop_break"] = None  # measured with the knowledge preset: no gain
    return values
