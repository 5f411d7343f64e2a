"""The page of one trained configuration (a ``train`` folder): what was run, each run's figures, the learning
curve and the rules of the first run's agent, written as ``report.md`` beside ``index.html``."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from falcon_core import ParameterError
from physics_minefield.lab.config import ExperimentConfig, size_unit
from physics_minefield.lab.stats import LATE_TRIALS
from physics_minefield.lab.storage import atomic_write_text
from physics_minefield.lab.webpage import write_index
from render.draw import LEGEND
from render.plots import plot_curves

RULES_LEGEND = (
    "The rules picture: one panel per bearing of the target, one row per rule (most used first), a bar per sonar "
    "ray from the lowest to the highest reading the rule's box holds, coloured by its action, with its Q and how "
    "often it won."
)
WORLDS = {"discrete": "Minefield-v0 (grid moves)", "continuous": "MinefieldContinuous-v0 (continuous motion)"}


def write_run_report(folder: str | os.PathLike) -> Path:
    """Write ``report.md``, ``learning_curve.png`` and (for TD-FALCON) ``rules/`` from a train folder's
    ``config.json`` and ``summary.json``, then its ``index.html``; return the page's path."""
    root = Path(folder)
    try:
        summary = json.loads((root / "summary.json").read_text(encoding="utf-8"))
        config = ExperimentConfig.from_dict(summary["config"])
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as error:
        raise ParameterError(
            f"folder={str(folder)!r} is not allowed: its summary.json cannot be read ({type(error).__name__}: "
            f"{error}); run the train command into it again"
        ) from None
    unit = size_unit(config.agent)
    label = config.agent.upper() if config.agent in ("da", "ae", "bp") else config.agent
    measure = "success" if summary.get("success_signal", True) else "return"  # an environment that tells no success
    plot_curves(
        {label: summary["blocks"]},
        measure,
        root / "learning_curve.png",
        "success rate (%)" if measure == "success" else "return per trial",
        f"{label}: {measure} per block of {config.block} trials "
        + (f"(mean over {config.runs} runs, 95% band)" if config.runs > 1 else "(one run)"),
        percent=measure == "success",
    )
    task = "the minefield" if config.env.kind in WORLDS else f"`{config.env.kind}`"
    lines = [f"# {label} on {task}: {config.runs} run(s) of {config.trials} trials", "", settings(config)]
    lines += ["", "## Runs", "", *_run_table(summary, unit), "", "![learning curve](learning_curve.png)"]
    lines += _rules(root, config)
    lines += ["", *files_and_next_steps(root, root / "agent-run0.npz")]
    atomic_write_text(root / "report.md", "\n".join(lines) + "\n")
    return write_index(root)


def settings(config: ExperimentConfig, measures: bool = True) -> str:
    """One paragraph: the task and the agent a configuration runs, in words (with how success is measured
    over runs unless ``measures`` is False)."""
    env = config.env
    if env.kind not in WORLDS:
        arguments = ", ".join(f"{k}={v!r}" for k, v in env.kwargs.items()) or "its defaults"
        task = f"The task: the environment `{env.kind}` ({arguments}; its code's SHA-256 is in `config.json`)"
    else:
        task = ""
    world = WORLDS.get(env.kind, "") + (f", {env.controller or 'steering'}" if env.kind == "continuous" else "")
    noise = f"sensor noise `{env.noise}`" if env.noise else "noiseless sensors"
    if env.sonar_filter == "map":
        noise += " behind the map filter (an occupancy grid of the field)"
    elif env.sonar_filter != 1:
        noise += f" behind a line filter of {env.sonar_filter} readings"
    preset = config.resolved.get("preset")
    if not task:
        task = (
            f"The task: drive a vehicle to its target through a field of {env.size} x {env.size} cells with "
            f"{env.n_mines} mines, a new field every trial, in {env.max_steps} decisions at most ({world}; {noise}; "
            f"{env.reward_scheme} reward)"
        )
    return (
        task
        + f". The agent: `{config.agent}`"
        + (f" with the `{preset}` preset" if preset else "")
        + f"; base seed {config.seed}, seed group {config.seed_group}"
        + (
            f"; late success counts the last {min(config.trials, LATE_TRIALS)} trials of each run, greedy success "
            f"{config.evaluation_episodes} episodes on fresh fields after training"
            if measures
            else ""
        )
        + ". Every parameter is in `config.json`."
    )


def _run_table(summary: dict, unit: str) -> list[str]:
    greedy = summary.get("greedy_per_run") or []
    lines = [f"| run | late success % | greedy success % | trials to 90% | {unit} |", "|---|---|---|---|---|"]
    for run, late in enumerate(summary["late_success_per_run"]):
        shown = f"{greedy[run]['success'] * 100:.1f}" if run < len(greedy) else "-"
        reached = summary["trials_to_90_per_run"][run]
        size = "-" if unit == "(no size)" else str(summary["late_nodes_per_run"][run])
        lines.append(f"| {run} | {late * 100:.1f} | {shown} | {'never' if reached is None else reached} | {size} |")
    late = summary["late"]["success"]["mean"]
    mean = summary["greedy"]["success"]["mean"]
    lines.append(
        f"| **mean** | **{late * 100:.1f}** | {'-' if math.isnan(mean) else f'{mean * 100:.1f}'} | | "
        f"{'-' if unit == '(no size)' else round(summary['late']['nodes']['mean'])} |"
    )
    return lines


def _rules(root: Path, config: ExperimentConfig) -> list[str]:
    """Run 0's agent read as rules (TD-FALCON only), written to ``rules/``."""
    from physics_minefield.lab.explain import explain

    if config.agent not in ("da", "ae") or not (root / "agent-run0.npz").is_file():
        return []
    top = explain(root / "agent-run0.npz", root / "rules")
    listed = [line.strip() for line in top.splitlines()[1:] if line.startswith("  ")]
    lines = ["", "## The rules of run 0's agent", "", top.splitlines()[0], ""]
    lines += [f"- `{rule}`" for rule in listed]
    lines += ["", "Every rule is in [rules/rules.md](rules/rules.md)."]
    if (root / "rules" / "rules.png").exists():
        lines += ["", "![rules](rules/rules.png)"]
    return lines


def files_and_next_steps(root: Path, agent: Path) -> list[str]:
    """Markdown sections: a link to every file of the folder, what the drawings show, and the commands to try
    next with ``agent`` (a saved agent of the folder)."""
    names = sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file() and _listed(p, root))
    if agent.name.startswith("agent-run"):  # a train folder: rules_from reads its agent-run{r}.npz
        start = f'`rules_from = "{agent.parent}"` in a `--config` TOML file'
    else:
        start = (
            '`rules_from = "FOLDER"` in a `--config` TOML file, FOLDER a `minefield train` results folder (run r '
            "starts from the rules of its agent-run{r}.npz)"
        )
    return [
        "## Files",
        "",
        *[f"- [{name}]({name})" for name in names],
        "",
        "## How to read the pictures",
        "",
        *[f"- {line}" for line in LEGEND],
        *([f"- {RULES_LEGEND}"] if (root / "rules" / "rules.png").exists() else []),
        "",
        "## What to try next",
        "",
        f"- a video of the agent: `minefield video --agent {agent} --out episodes.mp4`",
        "- under sonar noise: `minefield train --noise sonar_gauss=0.5 --out noisy`, and the noise study: "
        "`minefield noise-sweep --out sweep`",
        "- continuous motion: `minefield train --env continuous --out steering`",
        "- held-out seed groups: `minefield train --runs 10 --seed-groups 1-3 --out held-out`",
        f"- its rules, read out: `minefield explain {agent}`; a new run that starts from them: " + start,
    ]


def _listed(path: Path, root: Path) -> bool:
    parts = path.relative_to(root).parts
    return not any(part.startswith(".") for part in parts) and parts[0] not in ("report.md", "index.html")
