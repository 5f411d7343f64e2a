"""The configuration of an experiment: one frozen dataclass per part, checked on construction, and the one
function that makes it from a command's defaults, a TOML file and the options given (``merged``).

Unknown keys are refused; every error names the parameter, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from falcon_core import BPParameters, FalconParameters, ParameterError
from falcon_core.errors import check_choice, check_int
from falcon_core.presets import default_preset, preset_values
from physics_minefield.lab import environments
from physics_minefield.lab.env_config import EnvConfig, option, world_derived, world_preset, world_values

AGENTS = ("da", "ae", "bp")  # the agents of falcon_core
DEEP_BASELINES = ("ppo", "dqn", "maskable-ppo", "recurrent-ppo")  # Stable-Baselines3's and sb3-contrib's
BASELINES = (*DEEP_BASELINES, "scripted")  # the deep-RL baselines and a rule
DEEP_PARAMETERS = {"n_envs": int}  # what the deep baselines take beside their library's defaults, and its type
MINEFIELD_SONAR = (0, 1, 2, 3, 4)  # the sonar readings in both environments' observations
#: what the lab adds to a preset on this task: the paper's state complement-codes the sonar only
TASK_VALUES = {"paper": {"complement_state": MINEFIELD_SONAR}, "reference": {"complement_state": MINEFIELD_SONAR}}
#: the tables of a configuration that a later source merges into (their keys one by one) rather than replaces
TABLES = ("env", "params")


def size_unit(agent: str) -> str:
    """What an agent's size (the ``nodes`` column of its trial records) counts, in the words of a report."""
    if agent in DEEP_BASELINES:
        return "weights"
    return {"bp": "hidden units", "scripted": "(no size)"}.get(agent, "nodes")


@dataclass(frozen=True)
class ExperimentConfig:
    """One experiment: an agent, its parameters, the task, and how many trials and runs (the fields with an
    ``option`` are the command line's, with its help)."""

    agent: str = option(
        "da, ae or bp; or a baseline: ppo, dqn, maskable-ppo, recurrent-ppo (an LSTM policy), scripted",
        "da",
        None,
        AGENTS + BASELINES,
    )
    trials: int = option("trials a run", 3000, low=1)  # trials (episodes) a run
    runs: int = option("independent runs", 1, low=1)
    seed: int = option("base seed; run r draws its seeds from (seed, r)", 0, low=0)  # and from the seed group
    seed_group: int = 0  # >= 0; group 0 is where parameters are chosen, the others are held out
    block: int = option("trials a summary block", 200, low=1)
    evaluation_episodes: int = option("greedy episodes on fresh fields after training, 0 for none", 500)  # >= 0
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
        from physics_minefield.lab.agents import action_names, feature_names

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
    known = world_preset(env, rules) if agent == "da" else None
    preset = named or known or default_preset(selection, continuous)
    world = world_values(env, preset, rules) if named is None and agent == "da" else {}
    # a world no preset was measured in: the values its declaration gives (recorded beside the resolved values)
    derived = world_derived(env) if named is None and agent == "da" and known is None else {}
    task = TASK_VALUES.get(preset, {}) if env.family is not None else {}  # the minefield's sonar, where it has one
    declared = env.learned_reward_range()
    mapped = {"reward_range": declared} if declared is not None else {}  # the world's rewards into [0, 1]
    merged = {**task, **world, **derived, **mapped, **values}
    resolved = FalconParameters.build(preset_values(preset), merged)
    resolved.check_mode(selection, continuous)
    if trials is not None:
        resolved = resolved.planned(trials)  # epsilon reaches its floor after exploration_fraction of the trials
    return {"preset": preset, **({"derived": sorted(derived)} if derived else {}), **resolved.to_dict()}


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


def merged(*sources: Mapping[str, Any]) -> ExperimentConfig:
    """The configuration the sources describe, each over the ones before it: a command's defaults, then a
    TOML file's values, then the options given on the command line (each with the keys of config.json).
    A later source replaces a value, and merges into the ``env`` and ``params`` tables (and ``env.kwargs``)
    key by key; a table that is not one is kept for ``from_dict`` to refuse in its own words."""
    data: dict = {}
    for source in sources:
        for key, value in source.items():
            base = data.get(key, {})
            if key not in TABLES or not isinstance(value, Mapping) or not isinstance(base, Mapping):
                data[key] = base if key in TABLES and not isinstance(base, Mapping) else value
                continue
            table = {**base, **value}
            if isinstance(base.get("kwargs"), Mapping) and isinstance(value.get("kwargs"), Mapping):
                table["kwargs"] = {**base["kwargs"], **value["kwargs"]}
            data[key] = table
    return ExperimentConfig.from_dict(data)
