"""The paper's figures 3-5 and reaction times: DA (both presets), AE and BP side by side."""

from __future__ import annotations

import math
import re
from pathlib import Path

from falcon_core import ParameterError
from physics_minefield.lab.baselines import DEEP, require_baselines
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.experiments import Execution, run_many
from physics_minefield.lab.report import comparison, grouped, label_of, publish, table
from render.plots import plot_curves

#: label -> (agent, agent parameters) of the paper comparison
AGENTS = {
    "DA robust": ("da", {"preset": "robust"}),
    "DA paper": ("da", {"preset": "paper"}),
    "AE": ("ae", {}),
    "BP": ("bp", {}),
}
#: label -> agent of the modern baselines (``--baselines``)
BASELINE_LABELS = {"PPO": "ppo", "DQN": "dqn", "MaskablePPO": "maskable-ppo", "scripted rule": "scripted"}


def folder_name(label: str) -> str:
    """A label as a folder name: lower case, every run of other characters one dash ("DA robust" -> "da-robust")."""
    return re.sub(r"[^a-z0-9]+", "-", label.lower().replace("+", " plus ")).strip("-")


def reproduce(
    out: str | Path,
    base: ExperimentConfig,
    labels: tuple[str, ...] = tuple(AGENTS),
    *,
    groups: tuple[int, ...] = (0,),
    execution: Execution = Execution(),
) -> str:
    """Run the comparison into ``out``, once per seed group; write three figures and ``summary.md``; return it.

    The figures and the block table show the first group; the late-trial table every group,
    and the held-out groups (all but group 0) pooled.
    """
    known = {**AGENTS, **{label: (agent, {}) for label, agent in BASELINE_LABELS.items()}}
    unknown = [label for label in labels if label not in known]
    if unknown:
        raise ParameterError(f"labels={unknown[0]!r} is not allowed: expected some of {', '.join(known)}")
    if any(known[label][0] in DEEP for label in labels):
        require_baselines()
    root = Path(out)
    experiments = {
        label: (base.replace(agent=known[label][0], params=known[label][1]), root / folder_name(label))
        for label in labels
    }
    summaries = run_many(grouped(experiments, groups), execution)
    first = {label_of(k): s for k, s in summaries.items() if k == label_of(k) or k.endswith(f"[group {groups[0]}]")}
    curves = {label: s["blocks"] for label, s in first.items()}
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
    text = summary_markdown(summaries, first, base, groups, comparison(summaries, groups, root))
    return publish(root, "summary.md", text, execution.progress, " and three figures")


def _fmt(stat: dict, scale: float = 1.0, digits: int = 1) -> str:
    if stat["n"] == 0 or math.isnan(stat["mean"]):
        return "-"
    return f"{stat['mean'] * scale:.{digits}f} ± {stat['ci95'] * scale:.{digits}f}"


def summary_markdown(
    summaries: dict[str, dict],
    first: dict[str, dict],
    base: ExperimentConfig,
    groups: tuple[int, ...],
    compared: list[str] = (),
) -> str:
    """The block table (first group), the distribution over runs and groups, and the reaction times."""
    labels = list(first)
    blocks = first[labels[0]]["blocks"]
    env = base.env
    lines = [
        f"# Reproduction: {base.runs} runs x {base.trials} trials a seed group, {env.size}x{env.size} field, "
        f"{env.n_mines} mines, {env.reward_scheme} reward, seed {base.seed}, seed groups {list(groups)}",
        "",
        f"Success rate per block (%), mean ± 95% interval over the runs of seed group {groups[0]}:",
        "",
        "| trials | " + " | ".join(labels) + " |",
        "|---" * (len(labels) + 1) + "|",
    ]
    for index, block in enumerate(blocks):
        cells = [_fmt(first[label]["blocks"][index]["success"], 100) for label in labels]
        lines.append(f"| {block['first_trial']}-{block['last_trial']} | " + " | ".join(cells) + " |")
    late = first[labels[0]]["late_trials"]
    lines += [
        "",
        f"Each run's last {late} trials (late), the first trial at which it held 90% over {base.block} trials, "
        f"and its greedy success on {base.evaluation_episodes} fresh fields after training:",
        "",
        *table(summaries, groups),
        "",
        *compared,
    ]
    da = [label for label in labels if label.startswith("DA")]
    if da and "AE" in first:
        ae = first["AE"]["late"]["us_agent"]["mean"]
        lines += [
            "",
            "Reaction time (agent act + learn per step, late trials; AE's look-ups share the state's part of the "
            "choice across actions): the paper gives 0.12 ms for DA and 4-5 ms for AE on 2007 hardware.",
        ]
        for label in da:
            value = first[label]["late"]["us_agent"]["mean"]
            lines.append(f"- {label}: {value:.1f} us; AE {ae:.1f} us; AE / {label} = {ae / value:.1f}")
    return "\n".join(lines) + "\n"
