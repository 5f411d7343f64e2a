"""The configuration of an experiment: one frozen dataclass per part, checked on construction.

Unknown keys are refused; every error names the parameter, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import json
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import gymnasium as gym

from falcon_core import BPParameters, FalconParameters, ParameterError
from falcon_core.errors import check_choice, check_int
from falcon_core.presets import default_preset, preset_values
from physics_minefield.continuous import BEARINGS as CONTINUOUS_BEARINGS
from physics_minefield.continuous import CONTROLLERS

AGENTS = ("da", "ae", "bp")  # the agents of falcon_core
DEEP_BASELINES = ("ppo", "dqn", "maskable-ppo", "recurrent-ppo")  # Stable-Baselines3's and sb3-contrib's
BASELINES = (*DEEP_BASELINES, "scripted")  # the deep-RL baselines and a rule
DEEP_PARAMETERS = {"n_envs": "int"}  # what the deep baselines take beside their library's defaults, and its type
MINEFIELD_SONAR = (0, 1, 2, 3, 4)  # the sonar readings in both environments' observations
#: what the lab adds to a preset on this task: the paper's state complement-codes the sonar only
TASK_VALUES = {"paper": {"complement_state": MINEFIELD_SONAR}, "reference": {"complement_state": MINEFIELD_SONAR}}


def size_unit(agent: str) -> str:
    """What an agent's size (the ``nodes`` column of its trial records) counts, in the words of a report."""
    if agent in DEEP_BASELINES:
        return "weights"
    return {"bp": "hidden units", "scripted": "(no size)"}.get(agent, "nodes")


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


def option(help: str, default: Any = None, option: str | None = None, choices: tuple = ()) -> Any:
    """A dataclass field the command line offers as ``--option`` (default: the field's name), with this
    help, these choices and the field's default written once, here."""
    return field(default=default, metadata={"help": help, "option": option, "choices": choices})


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
    kwargs: Mapping[str, Any] = field(default_factory=dict)  # the environment's own arguments (--env-arg)

    def __post_init__(self) -> None:
        from physics_minefield.lab import environments

        environments.entry(self.kind)  # refuses a name that names no environment
        if not isinstance(self.kwargs, Mapping) or not all(isinstance(k, str) for k in self.kwargs):
            raise ParameterError(
                f"kwargs={self.kwargs!r} is not allowed: expected a table of the environment's arguments"
            )
        object.__setattr__(self, "kwargs", dict(self.kwargs))
        fields = [f for f in dataclasses.fields(self) if f.name not in ("kind", "kwargs")]
        if environments.is_stock(self.kind):
            other = "continuous" if self.kind == "discrete" else "discrete"
            for name in ONLY[other]:
                if getattr(self, name) is not None:
                    raise ParameterError(
                        f"{name}={getattr(self, name)!r} is not allowed with env={self.kind!r}: it is an argument of "
                        f"the {other} environment only"
                    )
            for name in sorted(set(self.kwargs) & {f.name for f in fields}):
                raise ParameterError(
                    f"kwargs has {name!r}, an option of the stock worlds: give it as --{name.replace('_', '-')} "
                    f"(env.{name} in a TOML file)"
                )
            environments.spaces(self.kind, self._key())  # made once a process for these arguments: they check them
        else:
            for f in fields:
                if getattr(self, f.name) != f.default:
                    raise ParameterError(
                        f"{f.name}={getattr(self, f.name)!r} is not allowed with env={self.kind!r}: the stock options "
                        f"are the stock worlds'; pass the environment's own as --env-arg {f.name}=VALUE "
                        "([env.kwargs] in a TOML file)"
                    )
            environments.check_arguments(self.kind, self.kwargs)

    def arguments(self) -> dict:
        """The keyword arguments of the environment's constructor."""
        from physics_minefield.lab import environments

        if not environments.is_stock(self.kind):
            return dict(self.kwargs)
        names = ("size", "n_mines", "max_steps", "reward_scheme", "noise", "sonar_filter", "map_posterior")
        names += ONLY[self.kind]
        return {**{name: getattr(self, name) for name in names if getattr(self, name) is not None}, **self.kwargs}

    def environment(self) -> gym.Env:
        """The environment, as the lab's agents read it (observations scaled into [0, 1] from its bounds)."""
        from physics_minefield.lab import environments

        return environments.for_agents(environments.make(self.kind, self.arguments()), self.kind)

    def spaces(self) -> tuple[gym.Space, gym.Space]:
        """The environment's observation and action spaces (made once a process)."""
        from physics_minefield.lab import environments

        return environments.spaces(self.kind, self._key())

    def _key(self) -> str:
        """The arguments as one string: what the environment is made with, and the key of its checks."""
        return json.dumps(self.arguments(), sort_keys=True, default=repr)

    def argument(self, name: str) -> Any:
        """The value the environment's argument ``name`` takes: this configuration's, else (another
        environment) its registration's or its constructor's default; None when none is known."""
        from physics_minefield.lab import environments

        given = self.arguments()
        if name in given or environments.is_stock(self.kind):
            return given.get(name)
        return environments.default_argument(self.kind, name)

    def with_argument(self, name: str, value: Any) -> EnvConfig:
        """A copy that gives the environment's argument ``name`` this value (a stock option, or a kwarg)."""
        from physics_minefield.lab import environments

        if environments.is_stock(self.kind) and name in {f.name for f in dataclasses.fields(self)}:
            return dataclasses.replace(self, **{name: value})
        return dataclasses.replace(self, kwargs={**self.kwargs, name: value})

    @property
    def family(self) -> str | None:
        """Which stock world the environment is or is built on (its class derives from it): "discrete",
        "continuous", or None for any other environment."""
        from physics_minefield.continuous import MinefieldContinuousEnv
        from physics_minefield.env import MinefieldEnv
        from physics_minefield.lab import environments

        cls = environments.entry(self.kind)[0]
        if issubclass(cls, MinefieldContinuousEnv):
            return "continuous"
        return "discrete" if issubclass(cls, MinefieldEnv) else None

    @property
    def steering(self) -> bool:
        """True for an environment with a continuous action (the continuous world's steering)."""
        from physics_minefield.lab import environments

        if environments.is_stock(self.kind):
            return self.kind == "continuous" and self.controller != "moves"
        return isinstance(self.spaces()[1], gym.spaces.Box)


@dataclass(frozen=True)
class ExperimentConfig:
    """One experiment: an agent, its parameters, the task, and how many trials and runs."""

    agent: str = "da"  # "da" (direct code access), "ae" (action enumeration) or "bp" (backprop)
    trials: int = 3000  # trials (episodes) a run, >= 1
    runs: int = 1  # independent runs, >= 1
    seed: int = 0  # base seed; run r draws its own seeds from (seed, r) and the seed group
    seed_group: int = 0  # >= 0; group 0 is where parameters are chosen, the others are held out
    block: int = 200  # trials a summary block, >= 1
    evaluation_episodes: int = 500  # greedy episodes on fresh fields after training, >= 0 (0: none)
    env: EnvConfig = field(default_factory=EnvConfig)
    params: Mapping[str, Any] = field(default_factory=dict)  # agent parameters (preset, rho, ...)
    rules: tuple = ()  # TD-FALCON starts from these rules: [[rule]] tables (if, then, q) as in a rules file
    rules_from: str = ""  # a folder of trained TD-FALCON agents (agent-run{r}.npz): run r starts from the rules
    #   read out of run r's agent (knowledge transferred to this configuration's task); "": none

    def __post_init__(self) -> None:
        check_choice("agent", self.agent, AGENTS + BASELINES)
        check_int("trials", self.trials, 1)
        check_int("runs", self.runs, 1)
        check_int("seed", self.seed, 0)
        check_int("seed_group", self.seed_group, 0)
        check_int("block", self.block, 1)
        check_int("evaluation_episodes", self.evaluation_episodes, 0)
        object.__setattr__(self, "params", dict(self.params))
        if self.agent not in ("da", "ppo", "recurrent-ppo", "scripted") and self.env.steering:
            raise ParameterError(
                f"agent={self.agent!r} is not allowed with a continuous action (env={self.env.kind!r} takes a Box): it "
                "chooses among a finite set of actions; use controller='moves', or agent='da', 'ppo' or 'scripted'"
            )
        if self.agent == "scripted" and self.env.controller in ("differential", "bicycle"):
            raise ParameterError(
                f"agent='scripted' is not allowed with controller={self.env.controller!r}: the rule steers or picks "
                "moves; it drives no wheels or throttle"
            )
        if self.agent == "scripted" and self.env.family is None:
            raise ParameterError(
                f"agent='scripted' is not allowed with env={self.env.kind!r}: the rule reads a minefield's sonar and "
                "bearing; run it on a minefield world or a variant built on one"
            )
        given = bool(self.rules) or bool(self.rules_from)
        object.__setattr__(self, "_resolved", resolved_params(self.agent, self.params, self.env, given))
        if isinstance(self.rules, (str, bytes, Mapping)) or not isinstance(self.rules, (list, tuple)):
            raise ParameterError(f"rules={self.rules!r} is not allowed: expected a list of [[rule]] tables")
        object.__setattr__(self, "rules", tuple(dict(r) if isinstance(r, Mapping) else r for r in self.rules))
        if not isinstance(self.rules_from, str):
            raise ParameterError(f"rules_from={self.rules_from!r} is not allowed: expected a folder's path ('': none)")
        if self.rules or self.rules_from:
            if self.agent not in ("da", "ae"):
                raise ParameterError(f"rules are not allowed for agent={self.agent!r}: only TD-FALCON takes rules")
            if self.rules and self.rules_from:
                raise ParameterError("rules and rules_from are not allowed together: start from one source of rules")
        if self.rules:
            self.parsed_rules()

    @property
    def resolved(self) -> Mapping[str, Any]:
        """Every parameter value the agent runs with (its preset expanded), resolved once, when the
        configuration was made: what ``config.json`` records and what the agent is built with."""
        return MappingProxyType(self._resolved)  # type: ignore[attr-defined]

    def parsed_rules(self) -> list:
        """The rules, checked against this configuration's environment (its feature and move names)."""
        from falcon_core.rules import parse_rules
        from physics_minefield.lab.names import action_names, feature_names

        env = self.env.environment()
        return parse_rules({"rule": list(self.rules)}, feature_names(env), action_names(env))

    def to_dict(self) -> dict:
        """Plain JSON-ready form (the one written to config.json)."""
        return {
            "agent": self.agent,
            "trials": self.trials,
            "runs": self.runs,
            "seed": self.seed,
            "seed_group": self.seed_group,
            "block": self.block,
            "evaluation_episodes": self.evaluation_episodes,
            "env": dataclasses.asdict(self.env),
            "params": {k: list(v) if isinstance(v, tuple) else v for k, v in self.params.items()},
            "resolved_params": dict(self.resolved),
            "rules": [dict(r) for r in self.rules],
            "rules_from": self.rules_from,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ExperimentConfig:
        """Build from the ``to_dict`` / TOML form, refusing unknown keys."""
        known = {f.name for f in dataclasses.fields(cls)} | {"resolved_params"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ParameterError(
                f"unknown configuration key {unknown[0]!r}: expected one of {', '.join(sorted(known))}"
            )
        values = dict(data)
        values.pop("resolved_params", None)  # derived from agent, params and env; recomputed
        env = values.pop("env", {})
        if not isinstance(env, Mapping):
            raise ParameterError(f"env={env!r} is not allowed: expected a table of environment settings")
        env_known = {f.name for f in dataclasses.fields(EnvConfig)}
        env_unknown = sorted(set(env) - env_known)
        if env_unknown:
            raise ParameterError(f"unknown env key {env_unknown[0]!r}: expected one of {', '.join(sorted(env_known))}")
        params = values.pop("params", {})
        if not isinstance(params, Mapping):
            raise ParameterError(f"params={params!r} is not allowed: expected a table of agent parameters")
        return cls(env=EnvConfig(**env), params=dict(params), **values)

    def replace(self, **changes: Any) -> ExperimentConfig:
        """A copy with some fields changed (and checked again)."""
        return dataclasses.replace(self, **changes)


#: the default of every plain field of ExperimentConfig, read without making one (the command line's help)
EXPERIMENT_DEFAULTS = MappingProxyType(
    {f.name: f.default for f in dataclasses.fields(ExperimentConfig) if f.default is not dataclasses.MISSING}
)


def resolved_params(agent: str, params: Mapping[str, Any], env: EnvConfig, rules: bool = False) -> dict:
    """Every parameter value the agent will run with (its preset expanded), refusing unknown ones.

    For the ``paper`` and ``reference`` presets the lab adds what the paper's state layout
    implies on this task: the five sonar readings complement-coded, the bearing not.
    """
    values = dict(params)
    if agent in DEEP_BASELINES and set(values) <= set(DEEP_PARAMETERS):
        if values:  # only when given: the runs of earlier versions keep their recorded configuration
            check_int("n_envs", values["n_envs"], 1, 64)
        return values
    if agent in BASELINES:
        if values:
            allowed = "the deep baselines take only n_envs" if agent in DEEP_BASELINES else "the rule takes none"
            raise ParameterError(
                f"params={values!r} is not allowed for agent={agent!r}: the baselines run with their library's "
                f"default settings ({allowed})"
            )
        return {}
    if agent == "bp":
        known = {f.name for f in dataclasses.fields(BPParameters)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError(
                f"unknown parameter {unknown[0]!r} for agent 'bp': expected one of {', '.join(sorted(known))}"
            )
        return dataclasses.asdict(BPParameters(**values))
    selection = "direct" if agent == "da" else "enumerate"
    continuous = env.steering
    named = values.pop("preset", None)
    chosen = world_preset(env) if named is None and agent == "da" else None
    preset = named or chosen or default_preset(selection, continuous)
    world = world_values(env) if named is None and agent == "da" else {}
    if rules and named is None and agent == "da":  # starting from rules: hold them (the knowledge preset's values)
        world = {**world, **preset_values("knowledge")}
        world.pop("loop_break", None)  # measured with the knowledge preset: no gain (docs/method.md)
    task = TASK_VALUES.get(preset, {}) if env.family is not None else {}  # the minefield's sonar, where it has one
    merged = {**preset_values(preset), **task, **world, **values}
    resolved = FalconParameters.build({}, merged)
    resolved.check_mode(selection, continuous)
    return {"preset": preset, **resolved.to_dict()}


def world_preset(env: EnvConfig) -> str | None:
    """The preset DA runs by default in this world where one was measured best there (None: the library's
    default): ``noisy`` in the grid world under sonar noise."""
    return "noisy" if sonar_noise(env) and env.family == "discrete" else None


def sonar_noise(env: EnvConfig) -> bool:
    """Whether the world's sonar is noisy (a sonar model at a level above 0)."""
    from physics_minefield.noise import parse_noise

    noise = env.argument("noise")
    return any(model.kind.acts_on == "sonar" and model.level > 0 for model in parse_noise(noise or ""))


LOOP_RUN = 3  # the grid world's loop_break: chosen on seed group 0 by its worst run, confirmed on groups 4-6


def world_values(env: EnvConfig) -> dict:
    """What the lab adds to DA's default in each world: the best arm measured there.

    In the grid world on clean sonar, loops broken at decision time: a decision that repeats a run of
    ``LOOP_RUN`` (state, action) pairs of its episode takes a random other move (``loop_break``). With the
    steering action, random steering takes one of as many values as the world has sonar
    rays, so that what is explored is what the sensor measured (the library's ``explore_lattice``;
    the number comes from the world), and the two-sided bound of the Q update. With the five
    moves, containment 0.99 and verification (margin 0.4) whose look-ups read only the boxes that
    contain the state.
    """
    if env.family == "discrete":  # where exact states repeat: clean sonar, or behind the map filter
        repeats = not sonar_noise(env) or env.argument("sonar_filter") == "map"
        return {"loop_break": LOOP_RUN} if repeats else {}
    if env.family != "continuous":
        return {}
    if env.steering:
        return {"explore_lattice": env.argument("sonar_rays") or 5, "bound": "both"}
    return {"containment": 0.99, "verify_margin": 0.4, "lookup_containment": True}


def load_toml(path: str | Path, option: str = "--config") -> dict:
    """Read a TOML file (an experiment configuration has the keys of config.json)."""
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise ParameterError(f"{option} {path}: no such file") from None
    except tomllib.TOMLDecodeError as error:
        raise ParameterError(f"{option} {path}: not valid TOML ({error})") from None
    except UnicodeDecodeError as error:
        raise ParameterError(
            f"{option} {path}: not valid TOML (not UTF-8 text: {error.reason} at byte {error.start})"
        ) from None


def load_rules_tables(path: str | Path, option: str = "--rules") -> list:
    """The ``[[rule]]`` tables of a rules file (a TOML file of those tables only)."""
    loaded = load_toml(path, option)
    if set(loaded) - {"rule"} or not isinstance(loaded.get("rule"), list):
        raise ParameterError(f"{option} {path}: expected [[rule]] tables only")
    return loaded["rule"]
