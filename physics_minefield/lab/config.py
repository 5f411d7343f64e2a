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
from falcon_core.parameters import reward_range_pair
from falcon_core.presets import default_preset, preset_values
from physics_minefield.continuous import BEARINGS as CONTINUOUS_BEARINGS
from physics_minefield.continuous import CONTROLLERS
from physics_minefield.lab import environments
from physics_minefield.lab.environments import MEASURE_STEPS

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


def option(
    help: str, default: Any = None, option: str | None = None, choices: tuple = (), parse: str | None = None
) -> Any:
    """A dataclass field the command line offers as ``--option`` (default: the field's name), with this
    help, these choices, the field's default and (``parse``) the name of the argument type that reads its
    option written once, here."""
    return field(default=default, metadata={"help": help, "option": option, "choices": choices, "parse": parse})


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
    reward_range: tuple | None = option(
        "the range the world's rewards lie in, LO,HI (e.g. -1,0): TD-FALCON learns (r - LO) / (HI - LO); a reward "
        "outside it is refused. Default: the range the environment declares (its reward_range), else [0, 1]",
        None,
        None,
        (),
        "pair",
    )
    obs_bounds: Any = option(
        "bounds of the observation the agents scale into [0, 1]: LO:HI for every unbounded entry, or LO:HI,LO:HI,... "
        f"one an entry. Default: the space's bounds, and for an unbounded entry the range seen in "
        f"{MEASURE_STEPS} random-policy steps from seed 0, widened by a tenth of it each side (recorded)",
        None,
        None,
        (),
        "bounds",
    )
    imports: tuple = option(
        "a module (dotted name or path/file.py) to import first, here and in every worker: one that registers "
        "noise models (register_noise) or Gymnasium ids (repeatable; imports = [...] in the [env] table)",
        (),
        "import",
        (),
        "modules",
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


#: the fields of the stock worlds' own options (every other field applies to any world)
STOCK_FIELDS = frozenset(
    name
    for name in EnvConfig.__dataclass_fields__
    if name not in ("kind", "kwargs", "given", "reward_range", "obs_bounds", "imports")
)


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
        object.__setattr__(self, "_resolved", resolved_params(self.agent, self.params, self.env, given, self.trials))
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
            self._check_rules_fit()

    def _check_rules_fit(self) -> None:
        """Refuse, before anything runs, rules the agent's network cannot hold (a bound below 1 on a feature its
        ``complement_state`` leaves out), naming what the preset does and what to pass."""
        from falcon_core import TDFalcon

        rules = self.parsed_rules()
        values = dict(self.resolved)
        size = self.env.facts()
        width = environments.flat_space(self.env.kind, size.observation).shape[0]
        actions = (
            {"n_actions": int(size.action.n)} if hasattr(size.action, "n") else {"action_dim": size.action.shape[0]}
        )
        probe = TDFalcon(width, selection="direct" if self.agent == "da" else "enumerate", **actions, **values)
        try:
            probe.insert_rules(rules)
        except ParameterError as error:
            coded = values["complement_state"]
            raise ParameterError(
                f"{error} (agent={self.agent!r} runs preset {values['preset']!r}, whose complement_state is "
                f"{coded!r} here: give --param complement_state=all to hold these rules)"
            ) from None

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
            "env": self.env.to_dict(),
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
        env_known = {f.name for f in dataclasses.fields(EnvConfig)} - {"given"}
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


def describe(config: ExperimentConfig) -> str:
    """What would run for a configuration, as text: the world's arguments with their defaults and the values
    given, its spaces, how the agents read its observations and rewards, its horizon, and the agent's resolved
    parameters (highway-env's ``default_config()``, for any world)."""
    env = config.env
    facts = env.facts()
    given = env.arguments()
    cls, env_id = environments.entry(env.kind)
    lines = [f"env: {env.kind} (class {environments.class_path(cls)}{f', id {env_id}' if env_id else ''})"]
    lines.append("arguments (* given here; the others at their defaults), with the value the world runs with:")
    made = environments.make(env.kind, given)
    try:
        for name in sorted(environments.parameters(env.kind) - {"render_mode"}):
            value = given[name] if name in given else getattr(made.unwrapped, name, env.argument(name))
            lines.append(f"  {'*' if name in given else ' '} {name} = {value!r}")
    finally:
        made.close()
    width = environments.flat_space(env.kind, facts.observation).shape[0]
    lines.append(f"observation: {facts.observation} -> {width} values in [0, 1] for the agents")
    if env.obs_bounds is not None:
        lines.append(
            "  scaled by the bounds (low, high) of each entry: " + ", ".join(f"{a:g}:{b:g}" for a, b in env.obs_bounds)
        )
    lines.append(f"action: {facts.action}")
    declared = env.learned_reward_range()
    source = "given" if env.reward_range else "declared by the environment" if facts.reward_range else "the default"
    lines.append(f"reward range: {list(declared or (0.0, 1.0))} ({source}; TD-FALCON learns (r - low) / (high - low))")
    limit = environments.facts_horizon(env.kind, env._key())
    lines.append(f"horizon: {limit if limit else 'none stated (no max_steps, no max_episode_steps)'}")
    lines.append(f"agent {config.agent}, with the parameters it would run with:")
    lines += [f"    {key} = {value!r}" for key, value in config.resolved.items()]
    return "\n".join(lines)


#: the default of every plain field of ExperimentConfig, read without making one (the command line's help)
EXPERIMENT_DEFAULTS = MappingProxyType(
    {f.name: f.default for f in dataclasses.fields(ExperimentConfig) if f.default is not dataclasses.MISSING}
)


def resolved_params(
    agent: str, params: Mapping[str, Any], env: EnvConfig, rules: bool = False, trials: int | None = None
) -> dict:
    """Every parameter value the agent will run with (its preset expanded, its exploration fitted to ``trials``),
    refusing unknown ones.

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
    preset = named or (world_preset(env, rules) if agent == "da" else None) or default_preset(selection, continuous)
    world = world_values(env, preset, rules) if named is None and agent == "da" else {}
    task = TASK_VALUES.get(preset, {}) if env.family is not None else {}  # the minefield's sonar, where it has one
    declared = env.learned_reward_range()
    mapped = {"reward_range": declared} if declared is not None else {}  # the world's rewards into [0, 1]
    merged = {**task, **world, **mapped, **values}
    resolved = FalconParameters.build(preset_values(preset), merged)
    resolved.check_mode(selection, continuous)
    if trials is not None:
        resolved = resolved.planned(trials)  # epsilon reaches its floor after exploration_fraction of the trials
    return {"preset": preset, **resolved.to_dict()}


def world_preset(env: EnvConfig, rules: bool = False) -> str | None:
    """The preset DA runs by default in this world: the world preset measured best there (None: the library's
    default). The grid world: ``grid`` on clean sonar, ``grid-map`` behind the map filter, ``noisy`` under
    sonar noise otherwise; the continuous world: ``steering`` with a continuous action, ``moves`` with the
    five moves. Starting from rules on the clean grid: ``knowledge`` (its loop breaking measured no gain)."""
    if env.family == "discrete":
        if not sonar_noise(env):
            return "knowledge" if rules else "grid"
        return "grid-map" if env.argument("sonar_filter") == "map" and not rules else "noisy"
    if env.family == "continuous":
        return "steering" if env.steering else "moves"
    return "knowledge" if rules else None


def sonar_noise(env: EnvConfig) -> bool:
    """Whether the world's sonar is noisy (a sonar model at a level above 0)."""
    from physics_minefield.noise import parse_noise

    noise = env.argument("noise")
    return any(model.kind.acts_on == "sonar" and model.level > 0 for model in parse_noise(noise or ""))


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
