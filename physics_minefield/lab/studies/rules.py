"""Starting from rules: the default DA with and without a rules file, and rules read out and written back.

The arms share seeds. Starting from rules the agent also starts exploring less (a schedule of
its own, given as ``start_epsilon``), and one arm shows that lower exploration without rules,
so that the gain of the rules is told apart from the gain of exploring less; one arm holds the
inserted rules (the ``knowledge`` preset: exploited at exploring steps while their Q holds, boxes
that never widen, time-outs bootstrapped).
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path

from falcon_core import TDFalcon, load_agent
from falcon_core.presets import PRESETS
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.experiments import Execution, run_many
from physics_minefield.lab.report import grouped, label_of, publish, table
from physics_minefield.lab.stats import summarize, trials_to
from physics_minefield.lab.storage import read_csv
from physics_minefield.lab.studies.reproduce import folder_name
from physics_minefield.lab.trials import evaluation_seed, greedy_evaluation

EARLY = 200  # trials whose success shows what the agent knew from the start
#: the tasks the DA agents' rules are carried to (``transfer``): a bigger, denser field, and the continuous world
TRANSFERS = {
    "24 x 24 field, 20 mines": lambda env: dataclasses.replace(env, size=24, n_mines=20),
    "continuous world, five moves": lambda env: EnvConfig(kind="continuous", controller="moves"),
}
#: the library's values of what the lab's default adds to an agent that starts from rules (``knowledge``): an arm
#: with rules that are not held
UNHELD = {"rule_hold": None, "timeout": "terminal"}
#: (label, whether it starts from the DA agents' rules, agent parameters) of each task's arms
TRANSFER_ARMS = (
    ("from scratch", False, {}),
    ("from the DA agents' rules", True, UNHELD),
    # the knowledge preset's two values without naming it, so that the lab's values for the task still apply
    ("from the DA agents' rules, held (rule_hold 0.6, time-outs bootstrapped)", True, dict(PRESETS["knowledge"])),
)


def rules_study(
    out: str | Path,
    base: ExperimentConfig,
    rules: tuple,
    *,
    start_epsilon: float = 0.1,
    transfer: bool = False,
    groups: tuple[int, ...] = (0,),
    execution: Execution = Execution(),
) -> str:
    """Run the arms into ``out``, test the round trip on every trained agent, write ``rules.md``; return it.

    With ``transfer``, the rules read out of each trained DA agent also start an agent on each task of
    ``TRANSFERS`` (run r from run r's agent), against an agent that starts there from scratch.
    """
    arms = {
        "DA": {},
        "DA + rules": {"rules": rules, **UNHELD},
        f"DA + rules, epsilon from {start_epsilon:g}": {"rules": rules, "epsilon_start": start_epsilon, **UNHELD},
        "DA knowledge + rules (held rules, time-outs bootstrapped)": {"rules": rules, "preset": "knowledge"},
        f"DA, epsilon from {start_epsilon:g}": {"epsilon_start": start_epsilon},
    }
    root = Path(out)
    experiments = {}
    for label, arm in arms.items():
        params = {k: v for k, v in arm.items() if k != "rules"}
        config = base.replace(agent="da", params=params, rules=arm.get("rules", ()))
        experiments[label] = (config, root / folder_name(label))
    runs = grouped(experiments, groups)
    summaries = run_many(runs, execution)
    lines = [
        f"# Starting from rules: {base.runs} runs x {base.trials} trials a seed group, seed groups {list(groups)}",
        "",
        *arm_table(runs, arms, base.block),
    ]
    lines += ["", "The same runs in the table of every study:", "", *table(summaries, groups), ""]
    lines += round_trip_lines(runs, execution.progress)
    if transfer:
        lines += transfer_lines(root, base, runs, groups, execution)
    text = "\n".join(lines) + "\n"
    return publish(root, "rules.md", text, execution.progress)


def arm_table(runs: dict, labels: Sequence[str], block: int) -> list[str]:
    """One row per arm: early success, when 90% is first held, late success and nodes, over every run."""
    lines = [
        f"| arm | runs | success in trials 1-{EARLY} % | trial 90% first held over {block} (median, worst) "
        "| late success % | nodes |",
        "|---|---|---|---|---|---|",
    ]
    for label in labels:
        early, to_90, late, nodes = [], [], [], []
        for key, (config, folder) in runs.items():
            if label_of(key) != label:
                continue
            for run in range(config.runs):
                trials = read_csv(folder / "runs" / f"run{run}.csv")
                early.append(summarize(trials[:EARLY])["success"])
                to_90.append(trials_to(trials, 0.9, config.block))
                late.append(summarize(trials[-min(len(trials), 1000) :])["success"])
                nodes.append(int(trials[-1]["nodes"]))
        reached = sorted(t for t in to_90 if t is not None)
        median = reached[len(reached) // 2] if len(reached) * 2 > len(to_90) else "never"
        worst = max(reached) if len(reached) == len(to_90) else "never"
        lines.append(
            f"| {label} | {len(early)} | {sum(early) / len(early) * 100:.1f} | {median}, {worst} "
            f"| {sum(late) / len(late) * 100:.1f} | {sum(nodes) / len(nodes):.0f} |"
        )
    return lines


def transfer_lines(root: Path, base: ExperimentConfig, runs: dict, groups: Sequence[int], execution: Execution):
    """Run each task of ``TRANSFERS`` from scratch and from the DA arm's rules (run r from run r's agent)."""
    source = {config.seed_group: folder for key, (config, folder) in runs.items() if label_of(key) == "DA"}
    experiments, labels = {}, []
    for task, changes in TRANSFERS.items():
        env = changes(base.env)
        for arm, rules_from, params in TRANSFER_ARMS:
            label = f"{task}, {arm}"
            labels.append(label)
            for g in groups:
                folder = root / folder_name(label) / (f"group-{g}" if tuple(groups) != (0,) else "")
                config = base.replace(agent="da", params=params, env=env, seed_group=g)
                if rules_from:
                    config = config.replace(rules_from=str(source[g]))
                experiments[label if tuple(groups) == (0,) else f"{label} [group {g}]"] = (config, folder)
    summaries = run_many(experiments, execution)
    return [
        "",
        "## Transfer: the rules of the DA agents above, read out and inserted into agents on other tasks",
        "",
        "Run r of each task starts from the rules of the DA arm's run r; the same seeds start from scratch.",
        "",
        *arm_table(experiments, labels, base.block),
        "",
        "The same runs in the table of every study:",
        "",
        *table(summaries, groups),
        "",
    ]


def round_trip_lines(runs: dict, progress: bool) -> list[str]:
    """Rules read out of each trained default agent, written into a fresh one, played greedily without learning."""
    kept = []
    for key, (config, folder) in runs.items():
        if label_of(key) != "DA":
            continue
        for run in range(config.runs):
            trained = load_agent(folder / f"agent-run{run}.npz")
            fresh = TDFalcon(
                trained.state_dim,
                n_actions=trained.n_actions,
                preset=trained.preset,
                **{k: v for k, v in trained.params.to_dict().items()},
            )
            fresh.insert_rules(trained.rules())
            episodes, seed = config.evaluation_episodes or 500, evaluation_seed(config, run)
            before = greedy_evaluation(trained, config, episodes, seed)["success"]
            after = greedy_evaluation(fresh, config, episodes, seed)["success"]
            kept.append((before, after, trained.n_nodes))
    if progress:
        print(f"round trip on {len(kept)} agents", file=sys.stderr)
    if not kept:
        return []
    ratio = [a / b for b, a, _ in kept if b > 0]
    return [
        "Round trip: the rules read out of each trained DA agent, inserted into a fresh agent, played greedily "
        "without learning on the same fresh fields:",
        "",
        f"- agents: {len(kept)}, rules per agent: {sum(n for *_, n in kept) / len(kept):.0f} (mean)",
        f"- greedy success, trained agent: {sum(b for b, *_ in kept) / len(kept) * 100:.1f}%; rebuilt from its "
        f"rules: {sum(a for _, a, _ in kept) / len(kept) * 100:.1f}%",
        f"- kept: {min(ratio) * 100:.1f}% of the trained agent's success at worst, {sum(ratio) / len(ratio) * 100:.1f}%"
        " on average"
        if ratio
        else "- kept: not measured (no trained agent succeeded greedily, so there is nothing to keep)",
    ]
