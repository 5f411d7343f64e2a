"""The configuration of an experiment: one frozen dataclass per part, checked on construction.

Unknown keys are refused; every error names the parameter, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from falcon_core import BPParameters, FalconParameters, ParameterError
from falcon_core.errors import check_choice, check_int
from falcon_core.presets import DEFAULT_PRESET, PRESETS
from physics_minefield.layout import check_field
from physics_minefield.noise import parse_noise

AGENTS = ("da", "ae", "bp")
ENVS = ("discrete", "continuous")


@dataclass(frozen=True)
class EnvConfig:
    """The task: field, episode length, reward and sensing."""

    kind: str = "discrete"  # "discrete" (Minefield-v0) or "continuous" (MinefieldContinuous-v0)
    size: int = 16  # cells a side, in [4, 256]
    n_mines: int = 10  # mines, in [0, size^2 - 2]
    max_steps: int = 30  # decisions before a time-out, >= 1
    reward_scheme: str = "delayed"  # "delayed" or "immediate"
    sonar_mode: str = "grid"  # "grid" (ceil) or "continuous" (unrounded)
    noise: str = ""  # sensor noise spec, e.g. "sonar_gauss=0.5,bearing_flip=0.1"; "" for none
    controller: str = "steering"  # continuous world only: "steering" (Box action) or "moves" (the five moves)
    bearing: str = "octant"  # continuous world only: "octant", "fine" (16 sectors) or "continuous"

    def __post_init__(self) -> None:
        check_choice("env", self.kind, ENVS)
        check_field(self.size, self.n_mines)
        check_int("max_steps", self.max_steps, 1)
        check_choice("reward_scheme", self.reward_scheme, ("delayed", "immediate"))
        check_choice("sonar_mode", self.sonar_mode, ("grid", "continuous"))
        parse_noise(self.noise)
        check_choice("controller", self.controller, ("steering", "moves"))
        check_choice("bearing", self.bearing, ("octant", "fine", "continuous"))


@dataclass(frozen=True)
class ExperimentConfig:
    """One experiment: an agent, its parameters, the task, and how many trials and runs."""

    agent: str = "da"  # "da" (direct code access), "ae" (action enumeration) or "bp" (backprop)
    trials: int = 3000  # trials (episodes) a run, >= 1
    runs: int = 1  # independent runs, >= 1
    seed: int = 0  # base seed; run r draws its own seeds from (seed, r)
    block: int = 200  # trials a summary block, >= 1
    env: EnvConfig = field(default_factory=EnvConfig)
    params: Mapping[str, Any] = field(default_factory=dict)  # agent parameters (preset, rho, ...)

    def __post_init__(self) -> None:
        check_choice("agent", self.agent, AGENTS)
        check_int("trials", self.trials, 1)
        check_int("runs", self.runs, 1)
        check_int("seed", self.seed, 0)
        check_int("block", self.block, 1)
        object.__setattr__(self, "params", dict(self.params))
        resolved_params(self.agent, self.params, self.env)

    def to_dict(self) -> dict:
        """Plain JSON-ready form (the one written to config.json)."""
        return {
            "agent": self.agent,
            "trials": self.trials,
            "runs": self.runs,
            "seed": self.seed,
            "block": self.block,
            "env": dataclasses.asdict(self.env),
            "params": {k: list(v) if isinstance(v, tuple) else v for k, v in self.params.items()},
            "resolved_params": resolved_params(self.agent, self.params, self.env),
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


def resolved_params(agent: str, params: Mapping[str, Any], env: EnvConfig) -> dict:
    """Every parameter value the agent will run with (its preset expanded), refusing unknown ones."""
    values = dict(params)
    if agent == "bp":
        known = {f.name for f in dataclasses.fields(BPParameters)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError(
                f"unknown parameter {unknown[0]!r} for agent 'bp': expected one of {', '.join(sorted(known))}"
            )
        return dataclasses.asdict(BPParameters(**values))
    preset = values.pop("preset", None)
    if preset is None:
        steering = env.kind == "continuous" and env.controller == "steering"
        preset = "continuous" if steering else DEFAULT_PRESET["direct" if agent == "da" else "enumerate"]
    if preset not in PRESETS:
        raise ParameterError(f"preset={preset!r} is not allowed: expected one of {', '.join(map(repr, PRESETS))}")
    return {"preset": preset, **FalconParameters.build(dict(PRESETS[preset]), values).to_dict()}


def load_toml(path: str | Path) -> dict:
    """Read an experiment configuration from a TOML file (same keys as config.json)."""
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise ParameterError(f"--config {path}: no such file") from None
    except tomllib.TOMLDecodeError as error:
        raise ParameterError(f"--config {path}: not valid TOML ({error})") from None
