"""The paper's figures 3-5 and reaction times: DA (both presets), AE and BP side by side."""

from __future__ import annotations

import math
import re
import sys
from pathlib import Path

from falcon_core import ParameterError
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.executors import Execution
from physics_minefield.lab.results import run_many
from physics_minefield.lab.storage import atomic_write_text
from render.plots import plot_curves

#: label -> (agent, agent parameters) of the paper comparison
AGENTS = {
    "DA robust": ("da", {"preset": "robust"}),
    "DA paper": ("da", {"preset": "paper"}),
    "AE": ("ae", {}),
    "BP": ("bp", {}),
}


def folder_name(label: str) -> str:
    """A label as a folder name: lower case, every run of other characters one dash ("DA robust" -> "da-robust")."""
    return re.sub(r"[^a-z0-9]+", "-", label.lower().replace("+", " plus ")).strip("-")


def reproduce(
    out: str | Path,
    base: ExperimentConfig,
    labels: tuple[str, ...] = tuple(AGENTS),
    *,
    execution: Execution = Execution(),
) -> str:
    """Run the comparison into ``out``; write the three figures and ``summary.md``; return the summary."""
    unknown = [label for label in labels if label not in AGENTS]
    if unknown:
        raise ParameterError(f"labels={unknown[0]!r} is not allowed: expected some of {', '.join(AGENTS)}")
    root = Path(out)
    experiments = {
        label: (base.replace(agent=AGENTS[label][0], params=AGENTS[label][1]), root / folder_name(label))
        for label in labels
    }
    summaries = run_many(experiments, execution)
    curves = {label: s["blocks"] for label, s in summaries.items()}
    plot_curves(
        curves, "success", root / "figure3_success.png", "success rate (%)", "Figure 3: success rate", percent=True
    )
    plot_curves(
        curves,
        "normalized_steps",
        root / "figure4_steps.png",
        "normalized steps",
        "Figure 4: normalized steps (1 = shortest path)",
    )
    plot_curves(curves, "nodes", root / "figure5_nodes.png", "nodes", "Figure 5: network size")
    text = summary_markdown(summaries, base)
    atomic_write_text(root / "summary.md", text)
    if execution.progress:
        print(f"wrote {root / 'summary.md'} and three figures", file=sys.stderr)
    return text


def _fmt(stat: dict, scale: float = 1.0, digits: int = 1) -> str:
    if stat["n"] == 0 or math.isnan(stat["mean"]):
        return "-"
    return f"{stat['mean'] * scale:.{digits}f} ± {stat['ci95'] * scale:.{digits}f}"


def summary_markdown(summaries: dict[str, dict], base: ExperimentConfig) -> str:
    """The block table, the late figures and the reaction times, as Markdown."""
    labels = list(summaries)
    blocks = summaries[labels[0]]["blocks"]
    lines = [
        f"# Reproduction: {base.runs} runs x {base.trials} trials, {base.env.size}x{base.env.size} field, "
        f"{base.env.n_mines} mines, {base.env.reward_scheme} reward, seed {base.seed}",
        "",
        "Success rate per block (%), mean ± 95% interval over runs:",
        "",
        "| trials | " + " | ".join(labels) + " |",
        "|---" * (len(labels) + 1) + "|",
    ]
    for index, block in enumerate(blocks):
        cells = [_fmt(summaries[label]["blocks"][index]["success"], 100) for label in labels]
        lines.append(f"| {block['first_trial']}-{block['last_trial']} | " + " | ".join(cells) + " |")
    late = summaries[labels[0]]["late_trials"]
    lines += [
        "",
        f"Last {late} trials of each run:",
        "",
        "| agent | success % | worst run % | runs >= 90% | normalized steps | nodes | agent us/cycle "
        "| env+agent us/cycle |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label in labels:
        s = summaries[label]
        lines.append(
            f"| {label} | {_fmt(s['late']['success'], 100)} | {min(s['late_success_per_run']) * 100:.1f} | "
            f"{s['runs_at_90']}/{len(s['late_success_per_run'])} | {_fmt(s['late']['normalized_steps'], 1, 3)} | "
            f"{_fmt(s['late']['nodes'], 1, 0)} | {_fmt(s['late']['us_agent'], 1, 0)} | "
            f"{_fmt(s['late']['us_cycle'], 1, 0)} |"
        )
    da = [label for label in labels if label.startswith("DA")]
    if da and "AE" in summaries:
        ae = summaries["AE"]["late"]["us_agent"]["mean"]
        lines += ["", "Reaction time (agent act + learn per step, last trials): paper 0.12 ms DA, 4-5 ms AE (2007)."]
        for label in da:
            value = summaries[label]["late"]["us_agent"]["mean"]
            lines.append(f"- {label}: {value:.0f} us; AE {ae:.0f} us; AE / {label} = {ae / value:.2f}")
    return "\n".join(lines) + "\n"
