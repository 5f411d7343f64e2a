"""Continuous motion: DA steering against DA driving the five moves in the same physics, a rule, and PPO.

Every arm runs in ``MinefieldContinuous-v0`` on the same seeds and the same episode budget;
they differ in the controller (a steering angle or the five moves) and the agent.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from physics_minefield.lab.baselines import require_baselines
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.experiments import Execution, run_many
from physics_minefield.lab.report import comparison, grouped, publish, table
from physics_minefield.lab.studies.reproduce import folder_name

#: label -> (agent, controller, agent parameters)
ARMS = {
    "DA steering, the continuous preset alone": ("da", "steering", {"preset": "continuous"}),
    "DA steering + verification d=0.25": ("da", "steering", {"preset": "continuous", "verify_margin": 0.25}),
    "DA steering, the 0.1 preset (state vigilance 0.3, bootstrapped terminal)": (
        "da",
        "steering",
        {"preset": "continuous", "rho": [0.3, 0.95, 0.75], "terminal": "bootstrap"},
    ),
    "DA steering + a lattice of the 5 ray directions": (
        "da",
        "steering",
        {"preset": "continuous", "explore_lattice": 5},
    ),
    "DA steering (default: the lattice of 5 + two-sided bound)": ("da", "steering", {}),
    "DA five moves, the robust preset alone": ("da", "moves", {"preset": "robust"}),
    "DA five moves + verification d=0.25": ("da", "moves", {"preset": "robust", "verify_margin": 0.25}),
    "DA five moves + verification d=0.25 through containing boxes": (
        "da",
        "moves",
        {"preset": "robust", "verify_margin": 0.25, "lookup_containment": True},
    ),
    "DA five moves (default: containment 0.99, verification d=0.4 through containing boxes)": ("da", "moves", {}),
    "scripted rule steering (along the ray of its move)": ("scripted", "steering", {}),
    "scripted rule, five moves": ("scripted", "moves", {}),
}
#: the deep-RL arms (``--baselines``): PPO with the Box steering action, and with the five moves
BASELINE_ARMS = {
    "PPO steering": ("ppo", "steering", {}),
    "PPO five moves": ("ppo", "moves", {}),
}


def continuous_study(
    out: str | Path,
    base: ExperimentConfig,
    baselines: bool = False,
    *,
    groups: tuple[int, ...] = (0,),
    execution: Execution = Execution(),
) -> str:
    """Run every arm (and the PPO arms with ``baselines``) into ``out``; write ``continuous.md``; return it."""
    if baselines:
        require_baselines()
    arms = {**ARMS, **(BASELINE_ARMS if baselines else {})}
    root = Path(out)
    experiments = {
        label: (
            base.replace(
                agent=agent,
                params=params,
                env=dataclasses.replace(base.env, kind="continuous", controller=controller),
            ),
            root / folder_name(label),
        )
        for label, (agent, controller, params) in arms.items()
    }
    summaries = run_many(grouped(experiments, groups), execution)
    late = next(iter(summaries.values()))["late_trials"]
    lines = [
        f"# Continuous motion: {base.runs} runs x {base.trials} trials a seed group, seed {base.seed}, seed groups "
        f"{list(groups)}; late = trials {base.trials - late + 1}-{base.trials}; greedy = "
        f"{base.evaluation_episodes} fresh fields; nodes of PPO = its trainable parameters",
        "",
        *table(summaries, groups),
        "",
        *comparison(summaries, groups, root),
        "",
        "Each arm (agent, controller, parameters beyond its defaults):",
        "",
        *[f"- {label}: {agent}, {controller}, `{params}`" for label, (agent, controller, params) in arms.items()],
    ]
    text = "\n".join(lines) + "\n"
    return publish(root, "continuous.md", text, execution.progress)
