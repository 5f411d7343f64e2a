"""The distribution of a study's results across runs and seed groups, as figures and Markdown rows."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from physics_minefield.lab.config import ExperimentConfig, size_unit
from physics_minefield.lab.stats import iqm_interval, performance_profile, probability_of_improvement

COLUMNS = (
    "| agent | groups | runs | late success % | late IQM % [95% CI] | worst run % | runs >= 90% "
    "| trials to 90% (median, worst) | greedy success % (mean, worst) | nodes (mean, max) | us/decision "
    "| us/step (agent) |"
)
PROFILE_THRESHOLDS = tuple(i / 100 for i in range(0, 101))  # late success levels of a performance profile


def grouped(
    experiments: dict[str, tuple[ExperimentConfig, Path]], groups: Sequence[int]
) -> dict[str, tuple[ExperimentConfig, Path]]:
    """Each experiment once per seed group: group g in ``folder/group-g`` (group 0 alone keeps ``folder``)."""
    if tuple(groups) == (0,):
        return dict(experiments)
    return {
        f"{label} [group {g}]": (config.replace(seed_group=g), Path(folder) / f"group-{g}")
        for label, (config, folder) in experiments.items()
        for g in groups
    }


def label_of(key: str) -> str:
    """The experiment's label of a key made by ``grouped``."""
    return key.split(" [group ", 1)[0]


def distribution(summaries: Sequence[dict]) -> dict:
    """Pool the per-run figures of several summaries (seed groups) of one agent."""
    late = [s for summary in summaries for s in summary["late_success_per_run"]]
    robust = iqm_interval([summary["late_success_per_run"] for summary in summaries])  # seed groups as strata
    nodes = [n for summary in summaries for n in summary["late_nodes_per_run"]]
    to_90 = [t for summary in summaries for t in summary["trials_to_90_per_run"]]
    greedy = [e for summary in summaries for e in summary.get("greedy_per_run", [])]
    reached = sorted(t for t in to_90 if t is not None)
    return {
        "runs": len(late),
        "late_success_mean": sum(late) / len(late),
        "late_success_worst": min(late),
        "late_iqm": robust["iqm"],
        "late_iqm_low": robust["low"],
        "late_iqm_high": robust["high"],
        "runs_at_90": sum(s >= 0.9 for s in late),
        "trials_to_90_median": reached[len(reached) // 2] if len(reached) * 2 > len(to_90) else None,
        "trials_to_90_worst": max(reached) if len(reached) == len(to_90) else None,
        "greedy_success_mean": sum(e["success"] for e in greedy) / len(greedy) if greedy else math.nan,
        "greedy_success_worst": min((e["success"] for e in greedy), default=math.nan),
        "nodes_mean": sum(nodes) / len(nodes),
        "nodes_max": max(nodes),
        "us_decision": sum(e["us_decision"] for e in greedy) / len(greedy) if greedy else math.nan,
        "us_agent": sum(s["late"]["us_agent"]["mean"] for s in summaries) / len(summaries),
        "size_unit": size_unit(summaries[0]["config"]["agent"]),
    }


def _trials(value: int | None) -> str:
    return "never" if value is None else str(value)


def row(label: str, groups: str, d: dict) -> str:
    """One Markdown row of ``COLUMNS``."""
    greedy = (
        "-"
        if math.isnan(d["greedy_success_mean"])
        else (f"{d['greedy_success_mean'] * 100:.1f}, {d['greedy_success_worst'] * 100:.1f}")
    )
    decision = "-" if math.isnan(d["us_decision"]) else f"{d['us_decision']:.1f}"
    return (
        f"| {label} | {groups} | {d['runs']} | {d['late_success_mean'] * 100:.1f} "
        f"| {d['late_iqm'] * 100:.1f} [{d['late_iqm_low'] * 100:.1f}, {d['late_iqm_high'] * 100:.1f}] "
        f"| {d['late_success_worst'] * 100:.1f} "
        f"| {d['runs_at_90']}/{d['runs']} | {_trials(d['trials_to_90_median'])}, {_trials(d['trials_to_90_worst'])} "
        f"| {greedy} | {_size(d)} | {decision} | {d['us_agent']:.1f} |"
    )


def _size(d: dict) -> str:
    """The size column: nodes (mean, max) of TD-FALCON; another agent's size named as what it counts."""
    if d["size_unit"] == "(no size)":
        return "-"
    size = f"{d['nodes_mean']:.0f}, {d['nodes_max']}"
    return size if d["size_unit"] == "nodes" else f"{size} {d['size_unit']}"


def table(summaries: dict[str, dict], groups: Sequence[int]) -> list[str]:
    """Markdown lines: per agent, one row per seed group, and a pooled row of the held-out groups (all but 0)."""
    lines = [COLUMNS, "|" + "---|" * (COLUMNS.count("|") - 1)]
    labels = list(dict.fromkeys(label_of(k) for k in summaries))
    for label in labels:
        mine = {k: s for k, s in summaries.items() if label_of(k) == label}
        for g, summary in zip(groups, mine.values()):
            lines.append(row(label, str(g), distribution([summary])))
        held_out = [s for g, s in zip(groups, mine.values()) if g != 0]
        if len(mine) > 1 and held_out:
            names = ",".join(str(g) for g in groups if g != 0)
            lines.append(row(f"**{label}**", f"**{names} pooled**", distribution(held_out)))
    return lines


def comparison(summaries: dict[str, dict], groups: Sequence[int], root: Path) -> list[str]:
    """Markdown lines comparing the arms on the held-out groups (group 0 when it is alone), by the protocol of
    Agarwal et al.: the probability that a run of the first arm beats a run of each other arm, with its 95%
    bootstrap interval, and a performance profile of late success (``profiles.png``)."""
    labels = list(dict.fromkeys(label_of(k) for k in summaries))
    measured = [g for g in groups if g != 0] or list(groups)
    late = {
        label: [
            s
            for key, summary in summaries.items()
            if label_of(key) == label and _group_of(key, groups) in measured
            for s in summary["late_success_per_run"]
        ]
        for label in labels
    }
    if measured == [0]:
        where = "group 0"
    else:
        where = ("held-out group " if len(measured) == 1 else "held-out groups ") + ",".join(map(str, measured))
    from render.plots import plot_ranges  # matplotlib is imported where a figure is drawn, not with the command line

    profiles = {}
    for label, values in late.items():
        profile = performance_profile(values, PROFILE_THRESHOLDS)
        profiles[label] = (profile["thresholds"], profile["fraction"], profile["low"], profile["high"])
    plot_ranges(
        profiles,
        root / "profiles.png",
        "late success threshold",
        "fraction of runs above it",
        f"Performance profiles ({where})",
        step=True,
    )
    lines = [
        f"Probability that a run of {labels[0]} has the higher late success than a run of another arm ({where}; "
        "ties count half; 95% bootstrap interval); the performance profiles are in `profiles.png`:",
        "",
        f"| {labels[0]} against | P(improvement) | 95% CI |",
        "|---|---|---|",
    ]
    for label in labels[1:]:
        p = probability_of_improvement(late[labels[0]], late[label])
        lines.append(f"| {label} | {p['p']:.2f} | [{p['low']:.2f}, {p['high']:.2f}] |")
    return lines


def _group_of(key: str, groups: Sequence[int]) -> int:
    """The seed group of a key made by ``grouped`` (the only group when the key carries none)."""
    return int(key.rsplit("[group ", 1)[1].rstrip("]")) if "[group " in key else groups[0]
