"""Learning curves in the style of the paper's figures: mean over runs with a shaded 95% band."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from render.files import publish, temporary_beside

COLOURS = ("#1f5fbf", "#d2452c", "#2e9a4a", "#8a4fbf", "#c08a12", "#333333", "#17a2b8", "#e377c2")


def plot_curves(
    curves: Mapping[str, Sequence[Mapping]],
    metric: str,
    path: str | os.PathLike,
    ylabel: str,
    title: str = "",
    percent: bool = False,
    xlabel: str = "trial",
) -> None:
    """Plot one metric's across-run statistics per block for several labelled series.

    Each series is a list of block entries with ``last_trial`` and ``metric`` holding ``mean``
    and ``ci95`` (the output of ``physics_minefield.lab.stats.across_runs``).
    """
    series = {
        label: (
            [b["last_trial"] for b in blocks],
            [b[metric]["mean"] for b in blocks],
            [b[metric]["ci95"] for b in blocks],
        )
        for label, blocks in curves.items()
    }
    plot_bands(series, path, xlabel, ylabel, title, percent)


def plot_bands(
    series: Mapping[str, tuple[Sequence[float], Sequence[float], Sequence[float]]],
    path: str | os.PathLike,
    xlabel: str,
    ylabel: str,
    title: str = "",
    percent: bool = False,
) -> None:
    """Plot mean with a shaded 95% band, one line per label: ``(x values, means, ci95 half-widths)``."""
    ranges = {
        label: (x, means, [m - h for m, h in zip(means, half)], [m + h for m, h in zip(means, half)])
        for label, (x, means, half) in series.items()
    }
    plot_ranges(ranges, path, xlabel, ylabel, title, percent)


def plot_ranges(
    series: Mapping[str, tuple[Sequence[float], Sequence[float], Sequence[float], Sequence[float]]],
    path: str | os.PathLike,
    xlabel: str,
    ylabel: str,
    title: str = "",
    percent: bool = False,
    step: bool = False,
) -> None:
    """Plot a line with a shaded band, one per label: ``(x values, values, band lows, band highs)``.

    ``step`` draws a staircase (a performance profile); the band may be asymmetric (a bootstrap interval).
    """
    figure = Figure(figsize=(6.4, 4.2), dpi=120)  # drawn off-screen; the caller's pyplot backend is left alone
    FigureCanvasAgg(figure)
    axes = figure.subplots()
    scale = 100.0 if percent else 1.0
    for colour, (label, (x, values, lows, highs)) in zip(COLOURS * 4, series.items()):
        drawn = dict(drawstyle="steps-post") if step else dict(marker="o", markersize=3)
        axes.plot(x, [v * scale for v in values], color=colour, label=label, **drawn)
        axes.fill_between(
            x,
            [v * scale for v in lows],
            [v * scale for v in highs],
            color=colour,
            alpha=0.18,
            linewidth=0,
            step="post" if step else None,
        )
    axes.set_xlabel(xlabel)
    axes.set_ylabel(ylabel)
    if percent:
        axes.set_ylim(-3, 103)  # room for a marker at 0 or 100%: it is drawn whole, not cut by the frame
        axes.set_yticks(range(0, 101, 20))
    if title:
        axes.set_title(title, fontsize=10)
    axes.grid(alpha=0.3)
    # outside the axes, below them: the legend never covers a line, wherever the lines run
    axes.legend(frameon=False, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=min(4, len(series)))
    figure.tight_layout()
    _save(figure, path)


def plot_boxes(
    panels: Mapping[str, Sequence[tuple[str, Sequence[tuple[float, float]], str]]],
    columns: Sequence[str],
    path: str | os.PathLike,
    title: str = "",
) -> None:
    """Draw interval boxes in a grid of panels: per panel, rows ``(label, intervals, group)``.

    Each row shows one interval per column as a bar (the part of [0, 1] it allows); rows of
    the same ``group`` share a colour. Meant for rule boxes: a panel per condition, a row per rule.
    """
    names = list(panels)
    cols = 4 if len(names) > 4 else len(names)
    rows = -(-len(names) // cols)
    longest = max((len(r) for r in panels.values()), default=1)
    figure = Figure(figsize=(4.2 * cols, 0.9 + 0.32 * max(longest, 3) * rows), dpi=110)
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, cols, squeeze=False)
    groups = sorted({g for rows_ in panels.values() for _, _, g in rows_})
    colour = {g: COLOURS[i % len(COLOURS)] for i, g in enumerate(groups)}
    for ax, name in zip(axes.flat, names):
        entries = panels[name]
        for row, (label, intervals, group) in enumerate(entries):
            y = len(entries) - 1 - row
            for column, (low, high) in enumerate(intervals):
                ax.broken_barh(
                    [(column + 0.1 + 0.8 * low, max(0.8 * (high - low), 0.02))],
                    (y - 0.3, 0.6),
                    color=colour[group],
                    alpha=0.85,
                )
            ax.text(len(columns) + 0.05, y, label, va="center", fontsize=7)
        ax.set_xlim(0, len(columns) + 2.6)
        ax.set_ylim(-0.7, max(len(entries), 1) - 0.3)
        ax.set_xticks([c + 0.5 for c in range(len(columns))], columns, fontsize=6, rotation=30)
        ax.set_yticks([])
        for c in range(len(columns) + 1):
            ax.axvline(c, color="#dddddd", linewidth=0.5)
        ax.set_title(name, fontsize=9)
    for ax in list(axes.flat)[len(names) :]:
        ax.set_visible(False)
    if title:
        figure.suptitle(title, fontsize=10)
    figure.tight_layout()
    _save(figure, path)


def _save(figure: Figure, path: str | os.PathLike) -> None:
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_beside(target, target.suffix)
    try:
        figure.savefig(tmp)
        publish(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
