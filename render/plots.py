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
    figure = Figure(figsize=(6.4, 4.2), dpi=120)  # drawn off-screen; the caller's pyplot backend is left alone
    FigureCanvasAgg(figure)
    axes = figure.subplots()
    scale = 100.0 if percent else 1.0
    for colour, (label, (x, means, half)) in zip(COLOURS * 4, series.items()):
        m = [v * scale for v in means]
        h = [v * scale for v in half]
        axes.plot(x, m, marker="o", markersize=3, color=colour, label=label)
        axes.fill_between(
            x, [a - b for a, b in zip(m, h)], [a + b for a, b in zip(m, h)], color=colour, alpha=0.18, linewidth=0
        )
    axes.set_xlabel(xlabel)
    axes.set_ylabel(ylabel)
    if percent:
        axes.set_ylim(0, 100)
    if title:
        axes.set_title(title)
    axes.grid(alpha=0.3)
    axes.legend(frameon=False)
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
