"""Running experiments: the trial loop of the paper's Table 1, independent runs, executors, resume.

Every run draws its environment and agent seeds from ``(config.seed, run)``, so its result is
the same whichever executor runs it. Each run's files are written atomically as it finishes;
running again into the same folder skips the runs already there.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from falcon_core import BPQLearner, ParameterError, TDFalcon
from physics_minefield.config import ExperimentConfig
from physics_minefield.stats import across_runs, blocks, interval, summarize
from physics_minefield.storage import (
    atomic_write_bytes,
    atomic_write_csv,
    atomic_write_json,
    check_writable,
    read_csv,
    versions,
)

TRIAL_COLUMNS = ("run", "trial", "outcome", "steps", "shortest_distance", "nodes", "epsilon", "us_cycle", "us_agent")
BLOCK_COLUMNS = (
    "run",
    "block",
    "first_trial",
    "last_trial",
    "trials",
    "success",
    "mine",
    "timeout",
    "wall",
    "normalized_steps",
    "nodes",
    "us_cycle",
    "us_agent",
)


class ConfigMismatchError(ParameterError):
    """An output folder that already holds results of another configuration."""


def run_seeds(seed: int, run: int) -> tuple[int, int]:
    """The environment seed and the agent seed of run ``run``."""
    env_seed, agent_seed = np.random.SeedSequence([seed, run]).generate_state(2)
    return int(env_seed), int(agent_seed)


def make_env(config: ExperimentConfig):  # noqa: ANN201 - a gymnasium.Env
    """The environment a configuration describes."""
    e = config.env
    common = {
        "size": e.size,
        "n_mines": e.n_mines,
        "max_steps": e.max_steps,
        "reward_scheme": e.reward_scheme,
        "noise": e.noise,
    }
    if e.kind == "continuous":
        from physics_minefield.continuous import MinefieldContinuousEnv

        return MinefieldContinuousEnv(controller=e.controller, bearing=e.bearing, **common)
    from physics_minefield.env import MinefieldEnv

    return MinefieldEnv(sonar_mode=e.sonar_mode, **common)


def make_agent(config: ExperimentConfig, seed: int, env) -> TDFalcon | BPQLearner:  # noqa: ANN001
    """The agent a configuration describes, sized for ``env``."""
    state_dim = int(env.observation_space.shape[0])
    params = dict(config.params)
    if config.agent == "bp":
        return BPQLearner(state_dim, int(env.action_space.n), seed=seed, **params)
    selection = "direct" if config.agent == "da" else "enumerate"
    if hasattr(env.action_space, "n"):
        return TDFalcon(state_dim, n_actions=int(env.action_space.n), selection=selection, seed=seed, **params)
    return TDFalcon(state_dim, action_dim=int(env.action_space.shape[0]), selection=selection, seed=seed, **params)


def to_env_action(env, action):  # noqa: ANN001, ANN201
    """Map an agent's action to the environment's: continuous [0, 1] vectors onto the Box bounds."""
    if hasattr(env.action_space, "n"):
        return action
    low, high = env.action_space.low, env.action_space.high
    return (low + (high - low) * np.asarray(action)).astype(np.float32)


def to_agent_action(env, action):  # noqa: ANN001, ANN201
    """The inverse of ``to_env_action``."""
    if hasattr(env.action_space, "n"):
        return action
    low, high = env.action_space.low, env.action_space.high
    return np.clip((np.asarray(action, dtype=np.float64) - low) / (high - low), 0.0, 1.0)


@dataclass
class RunResult:
    """What one run produced: its trial records and its trained agent as ``.npz`` bytes."""

    run: int
    trials: list[dict]
    agent_npz: bytes
    seconds: float


def run_trials(
    config: ExperimentConfig,
    run: int,
    progress: Callable[[int], None] | None = None,
    agent: TDFalcon | BPQLearner | None = None,
) -> tuple[list[dict], TDFalcon | BPQLearner]:
    """Train one agent for ``config.trials`` trials and return the per-trial records and the agent."""
    env_seed, agent_seed = run_seeds(config.seed, run)
    env = make_env(config)
    agent = agent if agent is not None else make_agent(config, agent_seed, env)
    clock = time.perf_counter_ns
    records = []
    obs, info = env.reset(seed=env_seed)
    for trial in range(config.trials):
        if trial:
            obs, info = env.reset()
        agent_ns = cycle_ns = 0
        while True:
            t0 = clock()
            action = agent.act(obs, info.get("action_mask"))
            t1 = clock()
            next_obs, reward, terminated, truncated, next_info = env.step(to_env_action(env, action))
            t2 = clock()
            done = terminated or truncated
            agent.learn(obs, action, reward, next_obs, done, None if done else next_info.get("action_mask"))
            t3 = clock()
            agent_ns += (t1 - t0) + (t3 - t2)
            cycle_ns += t3 - t0
            obs, info = next_obs, next_info
            if done:
                break
        steps = next_info["steps"]
        records.append(
            {
                "run": run,
                "trial": trial + 1,
                "outcome": next_info["outcome"],
                "steps": steps,
                "shortest_distance": next_info["shortest_distance"],
                "nodes": agent.n_nodes,
                "epsilon": round(agent.epsilon, 6),
                "us_cycle": round(cycle_ns / 1000 / max(steps, 1), 3),
                "us_agent": round(agent_ns / 1000 / max(steps, 1), 3),
            }
        )
        agent.exploration.step()
        if progress is not None:
            progress(1)
    return records, agent


def execute_run(config_dict: dict, run: int) -> RunResult:
    """Run ``run`` of a configuration given as a dict (the picklable entry point of every executor)."""
    config = ExperimentConfig.from_dict(config_dict)
    start = time.perf_counter()
    records, agent = run_trials(config, run)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "agent.npz"
        agent.save(path)
        data = path.read_bytes()
    return RunResult(run, records, data, time.perf_counter() - start)


def _comparable(config_dict: dict) -> dict:
    return {k: v for k, v in config_dict.items() if k != "runs"}


def prepare_out(config: ExperimentConfig, out: str | Path, force: bool = False) -> Path:
    """Make ``out`` ready for ``config``: refuse another configuration's results unless ``force``."""
    folder = check_writable(out)
    existing = folder / "config.json"
    if existing.exists():
        try:
            stored = json.loads(existing.read_text())["config"]
            # fill fields added since with today's defaults (a new field at its default changes nothing),
            # but keep the stored resolved parameters: a preset whose values changed is another run
            previous = ExperimentConfig.from_dict(stored).to_dict()
            if "resolved_params" in stored:
                previous["resolved_params"] = stored["resolved_params"]
        except (json.JSONDecodeError, KeyError, TypeError, ParameterError):
            previous = None
        if previous is None or _comparable(previous) != _comparable(config.to_dict()):
            if not force:
                raise ConfigMismatchError(
                    f"--out {out} holds results of a different configuration; choose another --out, "
                    "or pass --force to discard them"
                )
            shutil.rmtree(folder / "runs", ignore_errors=True)
            for name in ("trials.csv", "blocks.csv", "summary.json"):
                (folder / name).unlink(missing_ok=True)
            for stale in folder.glob("agent-run*.npz"):
                stale.unlink()
    atomic_write_json(existing, {"config": config.to_dict(), "versions": versions()})
    return folder


def finished_runs(folder: Path, runs: int) -> list[int]:
    """The runs whose files are already complete in ``folder``."""
    return [
        r for r in range(runs) if (folder / "runs" / f"run{r}.csv").exists() and (folder / f"agent-run{r}.npz").exists()
    ]


def _results(tasks: list[tuple[str, dict, int]], workers: int, dask: str | None) -> Iterator[tuple[str, RunResult]]:
    """Run (label, config dict, run) tasks on the chosen executor, yielding results as they finish."""
    if dask:
        from distributed import Client
        from distributed import as_completed as dask_completed

        with Client(dask) as client:
            futures = {client.submit(execute_run, c, r, pure=False): label for label, c, r in tasks}
            for future in dask_completed(list(futures)):
                yield futures[future], future.result()
        return
    if workers > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(execute_run, c, r): label for label, c, r in tasks}
            for future in as_completed(futures):
                yield futures[future], future.result()
        return
    for label, c, r in tasks:
        yield label, execute_run(c, r)


def run_many(
    experiments: dict[str, tuple[ExperimentConfig, Path]],
    workers: int = 1,
    dask: str | None = None,
    force: bool = False,
    progress: bool = True,
) -> dict[str, dict]:
    """Run several labelled experiments side by side on one executor; returns each one's summary.

    Each experiment writes into its own folder; finished runs are skipped (and said so).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError(f"workers={workers!r} is not allowed: expected an integer >= 1")
    tasks = []
    for label, (config, out) in experiments.items():
        folder = prepare_out(config, out, force)
        done = finished_runs(folder, config.runs)
        if done and progress:
            print(f"{label}: runs {done} finished before, skipped", file=sys.stderr)
        tasks += [(label, config.to_dict(), r) for r in range(config.runs) if r not in done]
    with tqdm(total=len(tasks), desc="runs", unit="run", disable=not progress or not tasks, file=sys.stderr) as bar:
        for label, result in _results(tasks, workers, dask):
            folder = Path(experiments[label][1])
            atomic_write_bytes(folder / f"agent-run{result.run}.npz", result.agent_npz)
            atomic_write_csv(folder / "runs" / f"run{result.run}.csv", TRIAL_COLUMNS, result.trials)
            bar.set_postfix_str(f"{label} run {result.run}: {result.seconds:.0f}s")
            bar.update(1)
    return {label: write_summaries(config, Path(out)) for label, (config, out) in experiments.items()}


def run_experiment(
    config: ExperimentConfig,
    out: str | Path,
    workers: int = 1,
    dask: str | None = None,
    force: bool = False,
    progress: bool = True,
) -> dict:
    """Run every run of ``config`` into ``out`` (skipping finished ones) and write the summaries.

    Writes ``config.json``, per-run files as they finish, then ``trials.csv``, ``blocks.csv``
    and ``summary.json``; returns the summary.
    """
    return run_many({str(out): (config, Path(out))}, workers, dask, force, progress)[str(out)]


def load_trials(folder: Path, runs: int) -> list[list[dict]]:
    """Per-run trial records read back from a results folder."""
    return [read_csv(folder / "runs" / f"run{r}.csv") for r in range(runs)]


def write_summaries(config: ExperimentConfig, folder: Path) -> dict:
    """Build trials.csv, blocks.csv and summary.json from the per-run files."""
    per_run = load_trials(folder, config.runs)
    atomic_write_csv(folder / "trials.csv", TRIAL_COLUMNS, (t for trials in per_run for t in trials))
    per_run_blocks = [blocks(trials, config.block) for trials in per_run]
    atomic_write_csv(
        folder / "blocks.csv",
        BLOCK_COLUMNS,
        ({"run": r, **b} for r, bs in enumerate(per_run_blocks) for b in bs),
    )
    late = [summarize(trials[-min(len(trials), 1000) :]) for trials in per_run]
    summary = {
        "config": config.to_dict(),
        "versions": versions(),
        "blocks": across_runs(per_run_blocks),
        "late_trials": min(config.trials, 1000),
        "late_success_per_run": [round(s["success"], 4) for s in late],
        "late": {
            k: interval([s[k] for s in late]) for k in ("success", "normalized_steps", "nodes", "us_cycle", "us_agent")
        },
        "runs_at_90": sum(s["success"] >= 0.9 for s in late),
        "overall_success": interval([summarize(trials)["success"] for trials in per_run]),
    }
    atomic_write_json(folder / "summary.json", summary)
    return summary
