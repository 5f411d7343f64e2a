"""The ablation of direct code access: the paper preset, each switch alone, the pairs, the robust preset."""

from __future__ import annotations

from pathlib import Path

from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.experiments import Execution, run_many
from physics_minefield.lab.report import comparison, grouped, label_of, publish, table
from physics_minefield.lab.studies.reproduce import folder_name
from render.plots import plot_curves

#: label -> DA parameters: from the paper's method, one switch at a time, to the default and around it
VARIANTS = {
    "paper": {"preset": "paper"},
    "paper + complement-coded bearing": {"preset": "paper", "complement_state": "all"},
    "paper + verification d=0": {"preset": "paper", "verify_margin": 0.0},
    "paper + containment 0.95": {"preset": "paper", "containment": 0.95},
    "paper + resonance window": {"preset": "paper", "q_window": (-0.10, 0.20)},
    "paper + direct terminal Q": {"preset": "paper", "terminal": "direct"},
    "paper + complement + verification d=0": {"preset": "paper", "complement_state": "all", "verify_margin": 0.0},
    "paper + complement + verification + containment, rho3 0.75": {
        "preset": "paper",
        "complement_state": "all",
        "verify_margin": 0.25,
        "containment": 0.95,
        "rho": (0.25, 0.2, 0.75),
    },
    "v0.1 robust, bootstrapped terminal step": {"preset": "robust", "verify_margin": 0.25, "terminal": "bootstrap"},
    "v0.1 robust (default + verification d=0.25)": {"preset": "robust", "verify_margin": 0.25},
    "default (robust: no verification)": {"preset": "robust"},
    "default + unbounded update": {"preset": "robust", "bound": "none"},
    "default + two-sided bound": {"preset": "robust", "bound": "both"},
    "default + time-outs bootstrapped": {"preset": "robust", "timeout": "bootstrap"},
    "default + verification 0.25, look-ups through containing boxes": {
        "preset": "robust",
        "verify_margin": 0.25,
        "lookup_containment": True,
    },
    "default with the bootstrapped terminal step": {"preset": "robust", "terminal": "bootstrap"},
    "default without containment": {"preset": "robust", "containment": None},
    "default without the resonance window": {"preset": "robust", "q_window": None},
}


def ablation(
    out: str | Path,
    base: ExperimentConfig,
    variants: dict[str, dict] | None = None,
    *,
    groups: tuple[int, ...] = (0,),
    execution: Execution = Execution(),
) -> str:
    """Run every variant with the same seeds into ``out``; write ``ablation.md`` and the curves plot."""
    variants = VARIANTS if variants is None else variants
    root = Path(out)
    experiments = {
        label: (base.replace(agent="da", params=params), root / folder_name(label))
        for label, params in variants.items()
    }
    summaries = run_many(grouped(experiments, groups), execution)
    plot_curves(
        {
            label_of(k): s["blocks"]
            for k, s in summaries.items()
            if k == label_of(k) or k.endswith(f"[group {groups[0]}]")
        },
        "success",
        root / "ablation_success.png",
        "success rate (%)",
        "Direct code access: ablation",
        percent=True,
    )
    text = ablation_markdown(summaries, variants, base, groups, comparison(summaries, groups, root))
    return publish(root, "ablation.md", text, execution.progress)


def ablation_markdown(
    summaries: dict[str, dict],
    variants: dict[str, dict],
    base: ExperimentConfig,
    groups: tuple[int, ...] = (0,),
    compared: list[str] = (),
) -> str:
    """The ablation table as Markdown: every variant per seed group, and its held-out groups pooled."""
    late = next(iter(summaries.values()))["late_trials"]
    first = base.trials - late + 1
    lines = [
        f"# DA ablation: {base.runs} runs x {base.trials} trials a seed group, seed {base.seed}, seed groups "
        f"{list(groups)}; late = trials {first}-{base.trials}; greedy = {base.evaluation_episodes} fresh fields",
        "",
        *table(summaries, groups),
        "",
        *compared,
        "",
        "Parameters of each variant (a preset, then the values that differ from it):",
        "",
    ]
    lines += [f"- {label}: `{params}`" for label, params in variants.items()]
    return "\n".join(lines) + "\n"
