"""How agents hold up under sensor noise: one noise model swept over levels, for several agents.

Protocols: ``train-noisy`` trains and measures each agent with the noise on (success over
the last trials of each run); ``train-clean-test-noisy`` trains once without noise, then
measures each trained agent greedily on noisy fields.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from falcon_core import ParameterError, load_agent
from physics_minefield.lab.config import AGENTS, EnvConfig, ExperimentConfig
from physics_minefield.lab.executors import Execution
from physics_minefield.lab.factories import make_env, to_env_action
from physics_minefield.lab.results import run_many
from physics_minefield.lab.stats import interval
from physics_minefield.lab.storage import atomic_write_csv, read_csv
from physics_minefield.noise import MODELS
from render.plots import plot_bands

PROTOCOLS = ("train-noisy", "train-clean-test-noisy")
SWEEP_COLUMNS = ("agent", "level", "run", "success", "mine", "timeout", "nodes")


def _noise(model: str, level: float) -> str:
    return "" if level == 0 else f"{model}={level:g}"


def evaluate(agent, config: ExperimentConfig, episodes: int, seed: int) -> dict:  # noqa: ANN001
    """Greedy success, mine and time-out rates of a trained agent over ``episodes`` episodes."""
    env = make_env(config)
    outcomes = []
    obs, info = env.reset(seed=seed)
    for episode in range(episodes):
        if episode:
            obs, info = env.reset()
        while True:
            action = agent.act(obs, info.get("action_mask"), explore=False)
            obs, _, terminated, truncated, info = env.step(to_env_action(env, action))
            if terminated or truncated:
                outcomes.append(info["outcome"])
                break
    return {k: outcomes.count(k) / episodes for k in ("success", "mine", "timeout")}


def noise_sweep(
    out: str | Path,
    base: ExperimentConfig,
    *,
    agents: tuple[str, ...] = ("da", "ae", "bp"),
    model: str = "sonar_gauss",
    levels: tuple[float, ...] = (0.0, 0.25, 0.5, 1.0, 2.0),
    protocol: str = "train-noisy",
    test_episodes: int = 500,
    execution: Execution = Execution(),
) -> list[dict]:
    """Run the sweep into ``out``; write ``sweep.csv`` and two plots; return the rows."""
    if model not in MODELS:
        raise ParameterError(f"model={model!r} is not allowed: expected one of {', '.join(MODELS)}")
    if protocol not in PROTOCOLS:
        raise ParameterError(f"protocol={protocol!r} is not allowed: expected one of {', '.join(PROTOCOLS)}")
    for a in agents:
        if a not in AGENTS:
            raise ParameterError(f"agents={a!r} is not allowed: expected some of {', '.join(AGENTS)}")
    if isinstance(test_episodes, bool) or not isinstance(test_episodes, int) or test_episodes < 1:
        raise ParameterError(f"test_episodes={test_episodes!r} is not allowed: expected an integer >= 1")
    low, high = MODELS[model]
    for level in levels:
        if level < low or (high is not None and level > high):
            raise ParameterError(f"levels={level:g} is not allowed for {model}: expected values in [{low}, {high}]")
    root = Path(out)
    rows: list[dict] = []
    if protocol == "train-noisy":
        experiments = {
            (a, level): (
                base.replace(agent=a, params={}, env=_with_noise(base, _noise(model, level))),
                root / f"{a}-{level:g}",
            )
            for a in agents
            for level in levels
        }
        labelled = {f"{a} {level:g}": value for (a, level), value in experiments.items()}
        summaries = run_many(labelled, execution)
        for a, level in experiments:
            s = summaries[f"{a} {level:g}"]
            for run, success in enumerate(s["late_success_per_run"]):
                rows.append(
                    {"agent": a, "level": level, "run": run, "success": success, "mine": "", "timeout": "", "nodes": ""}
                )
        _fill_from_blocks(rows, root)
    else:
        trained = {a: (base.replace(agent=a, params={}), root / f"{a}-clean") for a in agents}
        run_many(trained, execution)
        for a, (config, folder) in trained.items():
            for level in levels:
                cell = root / "test" / f"{a}-{level:g}.csv"
                if cell.exists() and not execution.force:
                    rows += [dict(r) for r in read_csv(cell)]
                    continue
                noisy = config.replace(env=_with_noise(config, _noise(model, level)))
                cell_rows = []
                for run in range(config.runs):
                    agent = load_agent(str(folder / f"agent-run{run}.npz"))
                    seed = int(np.random.SeedSequence([config.seed, run, 7919]).generate_state(1)[0])
                    rates = evaluate(agent, noisy, test_episodes, seed)
                    cell_rows.append({"agent": a, "level": level, "run": run, **rates, "nodes": agent.n_nodes})
                atomic_write_csv(cell, SWEEP_COLUMNS, cell_rows)
                rows += cell_rows
                if execution.progress:
                    print(f"tested {a} at {model}={level:g}", file=sys.stderr)
    atomic_write_csv(root / "sweep.csv", SWEEP_COLUMNS, rows)
    _plot(rows, agents, levels, model, root, protocol)
    return rows


def _with_noise(config: ExperimentConfig, noise: str) -> EnvConfig:
    return dataclasses.replace(config.env, noise=noise)


def _fill_from_blocks(rows: list[dict], root: Path) -> None:
    """Add late mine and time-out rates and final nodes to train-noisy rows from each run's trials."""
    for row in rows:
        trials = read_csv(root / f"{row['agent']}-{row['level']:g}" / "runs" / f"run{row['run']}.csv")
        late = trials[-min(len(trials), 1000) :]
        row["mine"] = sum(t["outcome"] == "mine" for t in late) / len(late)
        row["timeout"] = sum(t["outcome"] == "timeout" for t in late) / len(late)
        row["nodes"] = int(late[-1]["nodes"])


def _plot(
    rows: list[dict], agents: tuple[str, ...], levels: tuple[float, ...], model: str, root: Path, protocol: str
) -> None:
    for metric, name, percent in (("success", "sweep_success.png", True), ("nodes", "sweep_nodes.png", False)):
        series = {}
        for a in agents:
            stats = [
                interval([float(r[metric]) for r in rows if r["agent"] == a and float(r["level"]) == level])
                for level in levels
            ]
            series[a.upper()] = (list(levels), [s["mean"] for s in stats], [s["ci95"] for s in stats])
        plot_bands(
            series,
            root / name,
            f"{model} level",
            "success rate (%)" if percent else "nodes",
            f"{protocol}: {metric} against {model}",
            percent,
        )
