"""How agents hold up under sensor noise: one noise model swept over levels, for several agents.

Protocols: ``train-noisy`` trains and measures each agent with the noise on (success over
the last trials of each run); ``train-clean-test-noisy`` trains once without noise, then
measures each trained agent greedily on noisy fields. An agent is ``da``, ``ae`` or ``bp`` with
its default parameters, TD-FALCON under a named preset (``da:noisy``), or, in train-noisy, a
baseline (``scripted``, ``ppo``, ...).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from falcon_core import ParameterError, load_agent
from falcon_core.presets import preset_values
from physics_minefield.lab.baselines import DEEP, require_baselines
from physics_minefield.lab.config import AGENTS, BASELINES, ExperimentConfig, size_unit
from physics_minefield.lab.experiments import Execution, run_many
from physics_minefield.lab.report import write_index
from physics_minefield.lab.stats import LATE_TRIALS, interval
from physics_minefield.lab.storage import atomic_write_csv, read_csv
from physics_minefield.lab.trials import evaluation_seed, greedy_evaluation
from physics_minefield.noise import MODELS
from render.plots import plot_bands

PROTOCOLS = ("train-noisy", "train-clean-test-noisy")
DEFAULT_TEST_EPISODES = 500  # greedy noisy test episodes of an agent trained clean
SWEEP_COLUMNS = ("agent", "group", "level", "run", "success", "mine", "timeout", "nodes")


def agent_spec(label: str) -> tuple[str, dict, int | str | None]:
    """The agent, parameters and sonar filter a sweep label names: ``da``, ``ae``, ``bp``, a baseline, or
    ``da:PRESET``, each optionally ``@FILTER`` (``@3``: the line filter of 3 readings, ``@map``, ``@none``; no
    ``@``: the configuration's own filter), so that one sweep sets arms side by side behind different filters."""
    name, at, behind = label.partition("@")
    agent, sep, preset = name.partition(":")
    if agent not in AGENTS + BASELINES or (sep and agent not in ("da", "ae")):
        raise ParameterError(
            f"agents={label!r} is not allowed: expected da, ae, bp or a baseline ({', '.join(BASELINES)}), "
            "or da:PRESET or ae:PRESET (a TD-FALCON preset), each optionally @3, @map or @none (a sonar filter)"
        )
    sonar_filter: int | str | None = None
    if at:
        sonar_filter = {"none": 1, "map": "map"}.get(behind, int(behind) if behind.isdigit() else behind)
        if sonar_filter != "map" and not (isinstance(sonar_filter, int) and 1 <= sonar_filter <= 100):
            raise ParameterError(
                f"agents={label!r} is not allowed: the filter after @ is a number of readings in [1, 100], map or none"
            )
    if sep:
        preset_values(preset)
    return agent, ({"preset": preset} if sep else {}), sonar_filter


def _file_label(label: str) -> str:
    """A sweep label as part of a file or folder name (``da:noisy@map`` -> ``da-noisy-map``)."""
    return label.replace(":", "-").replace("@", "-")


def _noise(model: str, level: float, sonar_filter: int | str) -> str:
    """The noise spec of one level; level 0 is no noise, written as the model at 0 when a sonar filter is on (the
    noiseless environment: a level-0 model draws nothing, and the filter of a clean sensor changes nothing)."""
    return "" if level == 0 and sonar_filter == 1 else f"{model}={level:g}"


def noise_sweep(
    out: str | Path,
    base: ExperimentConfig,
    *,
    agents: tuple[str, ...] = ("da", "ae", "bp"),
    model: str = "sonar_gauss",
    levels: tuple[float, ...] = (0.0, 0.25, 0.5, 1.0, 2.0),
    protocol: str = "train-noisy",
    test_episodes: int | None = None,
    groups: tuple[int, ...] = (0,),
    execution: Execution = Execution(),
) -> list[dict]:
    """Run the sweep into ``out`` (every seed group); write ``sweep.csv`` and two plots; return the rows.

    Every level of a seed group sees the same fields (the noise has a generator of its own).
    """
    if model not in MODELS:
        raise ParameterError(f"model={model!r} is not allowed: expected one of {', '.join(MODELS)}")
    if not base.env.takes("noise"):
        raise ParameterError(
            f"env={base.env.kind!r} is not allowed in a noise sweep: it takes no noise argument, through which the "
            "sweep sets each level (build the world on MinefieldEnv or MinefieldContinuousEnv, or give its "
            "constructor a noise argument)"
        )
    if protocol not in PROTOCOLS:
        raise ParameterError(f"protocol={protocol!r} is not allowed: expected one of {', '.join(PROTOCOLS)}")
    specs = {a: agent_spec(a) for a in agents}
    untested = [a for a, (agent, _, _) in specs.items() if agent in BASELINES]
    if untested and protocol != "train-noisy":
        raise ParameterError(
            f"agents={untested[0]!r} is not allowed with protocol={protocol!r}: the baselines run in train-noisy only"
        )
    if any(agent in DEEP for agent, _, _ in specs.values()):
        require_baselines()
    if protocol == "train-noisy" and test_episodes is not None:
        raise ParameterError(
            f"test_episodes={test_episodes!r} is not allowed with protocol='train-noisy': agents trained under the "
            "noise are evaluated on the configuration's evaluation_episodes (--evaluation-episodes)"
        )
    test_episodes = DEFAULT_TEST_EPISODES if test_episodes is None else test_episodes
    if isinstance(test_episodes, bool) or not isinstance(test_episodes, int) or test_episodes < 1:
        raise ParameterError(f"test_episodes={test_episodes!r} is not allowed: expected an integer >= 1")
    if len(set(levels)) != len(levels):
        raise ParameterError(f"levels={tuple(levels)!r} is not allowed: a level is given twice; give each level once")
    low, high = MODELS[model].low, MODELS[model].high
    for level in levels:
        if not np.isfinite(level) or level < low or (high is not None and level > high):
            allowed = f"finite values >= {low}" if high is None else f"values in [{low}, {high}]"
            raise ParameterError(f"levels={level:g} is not allowed for {model}: expected {allowed}")
    root = Path(out)
    rows: list[dict] = []
    cells = [(a, g) for a in agents for g in groups]

    def folder(a: str, g: int, name: str) -> Path:
        name = _file_label(name)
        return root / name if groups == (0,) else root / name / f"group-{g}"

    def config_of(a: str, g: int, level: float | None = None) -> ExperimentConfig:
        """Arm ``a`` in group ``g``: at a noise level, or (None) on the configuration's own sensor."""
        agent, params, behind = specs[a]
        given = base.env.arguments()
        sonar_filter = given.get("sonar_filter", 1) if behind is None else behind
        noise = given.get("noise", "") if level is None else _noise(model, level, sonar_filter)
        env = base.env.with_argument("noise", noise)
        if "sonar_filter" in given or (noise and sonar_filter != 1):  # a variant may take no filter at all
            env = env.with_argument("sonar_filter", sonar_filter if noise else 1)
        return base.replace(agent=agent, params=params, seed_group=g, env=env)

    if protocol == "train-noisy":
        experiments = {
            f"{a} {level:g} [group {g}]": (
                config_of(a, g, level),
                folder(a, g, f"{a}-{level:g}"),
            )
            for a, g in cells
            for level in levels
        }
        summaries = run_many(experiments, execution)
        for a, g in cells:
            for level in levels:
                key = f"{a} {level:g} [group {g}]"
                trials_folder = experiments[key][1]
                for run, success in enumerate(summaries[key]["late_success_per_run"]):
                    row = {"agent": a, "group": g, "level": level, "run": run, "success": success}
                    rows.append({**row, **_late_rates(trials_folder, run)})
    else:
        trained = {f"{a} [group {g}]": (config_of(a, g), folder(a, g, f"{a}-clean")) for a, g in cells}
        run_many(trained, execution)
        for (a, g), (config, trained_folder) in zip(cells, trained.values()):
            for level in levels:
                name = _file_label(a)
                cell = (
                    root / "test" / (f"{name}-{level:g}.csv" if groups == (0,) else f"{name}-{level:g}-group-{g}.csv")
                )
                if cell.exists() and not execution.force:
                    rows += [dict(r) for r in read_csv(cell)]
                    continue
                noisy = config_of(a, g, level)
                cell_rows = []
                for run in range(config.runs):
                    agent = load_agent(str(trained_folder / f"agent-run{run}.npz"))
                    rates = greedy_evaluation(agent, noisy, test_episodes, evaluation_seed(config, run))
                    rates = {k: rates[k] for k in ("success", "mine", "timeout")}
                    cell_rows.append(
                        {"agent": a, "group": g, "level": level, "run": run, **rates, "nodes": agent.n_nodes}
                    )
                atomic_write_csv(cell, SWEEP_COLUMNS, cell_rows)
                rows += cell_rows
                if execution.progress:
                    print(f"tested {a} (seed group {g}) at {model}={level:g}", file=sys.stderr)
    atomic_write_csv(root / "sweep.csv", SWEEP_COLUMNS, rows)
    write_index(root, f"Noise sweep: {model}")
    _plot(rows, agents, levels, model, root, protocol)
    return rows


def _late_rates(folder: Path, run: int) -> dict:
    """Late mine and time-out rates and the final node count of one run of a train-noisy cell."""
    trials = read_csv(folder / "runs" / f"run{run}.csv")
    late = trials[-min(len(trials), LATE_TRIALS) :]
    return {
        "mine": sum(t["outcome"] == "mine" for t in late) / len(late),
        "timeout": sum(t["outcome"] == "timeout" for t in late) / len(late),
        "nodes": int(late[-1]["nodes"]),
    }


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
            "success rate (%)" if percent else _size_label(agents),
            f"{protocol}: {metric} against {model}",
            percent,
        )


def _size_label(agents: tuple[str, ...]) -> str:
    """The size axis in the words of what each arm's size counts (TD-FALCON's nodes, PPO's weights, ...)."""
    units = dict.fromkeys(size_unit(agent_spec(a)[0]) for a in agents if size_unit(agent_spec(a)[0]) != "(no size)")
    return "nodes" if list(units) in (["nodes"], []) else "size: " + ", ".join(units)
