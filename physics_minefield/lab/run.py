"""What one run is: an agent trained on its run's fields, evaluated greedily, and saved, from its
configuration, which every executor carries to another process as it is."""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from falcon_core import ParameterError
from falcon_core.errors import RewardRangeError
from physics_minefield.lab.baselines import TRAINERS
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.environments import variant_source
from physics_minefield.lab.evaluation import evaluation_seed, greedy_evaluation
from physics_minefield.lab.trials import run_seeds, run_trials


@dataclass
class RunResult:
    """What one run produced: its trial records and its trained agent as ``.npz`` bytes."""

    run: int
    trials: list[dict]
    agent_npz: bytes
    seconds: float
    evaluation: dict | None = None  # the greedy evaluation after training (None when switched off)


def reward_refusal(config: ExperimentConfig, error: RewardRangeError) -> ParameterError:
    """The lab's one line for a reward outside the range the agent maps from: the value seen and how to declare
    the world's range."""
    low, high = error.reward_range
    return ParameterError(
        f"env={config.env.kind!r} gave reward={error.reward!r}, outside the reward range [{low:g}, {high:g}] "
        "TD-FALCON maps into [0, 1]: declare the range the world's rewards lie in with --reward-range LO,HI "
        "(reward_range = [LO, HI] in the [env] table of a TOML file; a reward_range attribute on the environment)"
    )


def execute_run(config: ExperimentConfig, run: int) -> RunResult:
    """Run ``run`` of a configuration (the entry point of every executor: the configuration, resolved and checked
    once where the command started, reaches the worker as it is, pickled, and is not built again)."""
    start = time.perf_counter()
    if config.agent in TRAINERS:
        records, agent = TRAINERS[config.agent](config, run, run_seeds(config.seed, run, config.seed_group)[0])
    else:
        try:
            records, agent = run_trials(config, run)
        except RewardRangeError as error:
            raise reward_refusal(config, error) from None
    evaluation = None
    if config.evaluation_episodes:
        evaluation = greedy_evaluation(agent, config, config.evaluation_episodes, evaluation_seed(config, run))
    agent.context = {"env": config.env.to_dict()}  # the world it learned in, for video and explain
    variant = variant_source(config.env.kind, config.env.imports)
    if variant is not None:
        agent.context["variant"] = variant  # the environment's own code
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "agent.npz"
        agent.save(path)
        data = path.read_bytes()
    return RunResult(run, records, data, time.perf_counter() - start, evaluation)
