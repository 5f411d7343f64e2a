"""The reports of a results folder: the distribution of a study's results across runs and seed groups, as
figures and Markdown rows; the page of one trained configuration (a ``train`` folder: what was run, each
run's figures, the learning curve and the rules of the first run's agent, written as ``report.md``); a
trained agent's network as rules in the minefield's words (a Markdown table, a picture, the top ten:
``explain``); and the folder as one page to look at, ``index.html`` with its reports, figures and videos.

The page is self-contained in the sense that matters for results: inline style, no script and
nothing fetched from the network, every figure and video linked by its path relative to the
page. It opens offline, and from a copy of the folder fetched from a remote machine. Reports
(``*.md``) are converted with Python-Markdown; figures are the folder's PNG files, videos its
browser-playable files (H.264 ``.mp4`` and VP8 ``.webm``).
"""

from __future__ import annotations

import html
import json
import math
import os
import re
import sys
from collections.abc import Sequence
from pathlib import Path

from falcon_core import ParameterError, Rule, TDFalcon, load_agent
from physics_minefield.lab.agents import (
    BEARINGS,
    SONAR,
    action_names,
    check_agent_fits,
    feature_names,
    feature_ranges,
    make_env,
)
from physics_minefield.lab.config import ExperimentConfig, size_unit
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.stats import LATE_TRIALS, iqm_interval, performance_profile, probability_of_improvement
from physics_minefield.lab.storage import atomic_write_text, check_writable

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


RULES_LEGEND = (
    "The rules picture: one panel per bearing of the target, one row per rule (most used first), a bar per sonar "
    "ray from the lowest to the highest reading the rule's box holds, coloured by its action, with its Q and how "
    "often it won."
)
WORLDS = {"discrete": "Minefield-v0 (grid moves)", "continuous": "MinefieldContinuous-v0 (continuous motion)"}


def write_run_report(folder: str | os.PathLike, config: ExperimentConfig | None = None) -> Path:
    """Write ``report.md``, ``learning_curve.png`` and (for TD-FALCON) ``rules/`` from a train folder's
    ``summary.json`` and its configuration (``config``: the one that ran into it, else the one it records),
    then its ``index.html``; return the page's path."""
    from render.plots import plot_curves  # matplotlib is imported where a figure is drawn

    root = Path(folder)
    try:
        summary = json.loads((root / "summary.json").read_text(encoding="utf-8"))
        config = config or ExperimentConfig.from_dict(summary["config"])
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

    if config.agent not in ("da", "ae") or not (root / "agent-run0.npz").is_file():
        return []
    top = explain(root / "agent-run0.npz", root / "rules", config)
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
    from render.draw import LEGEND  # the drawing code is loaded where its legend is written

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


VIDEO_TYPES = {".mp4": "video/mp4", ".webm": "video/webm"}
DEPTH = 2  # folders below the page searched for figures and videos (a study's arms and seed groups)
STYLE = """
body { font-family: system-ui, sans-serif; margin: 2rem auto; max-width: 72rem; padding: 0 1rem; color: #222; }
h1, h2, h3 { font-weight: 600; } table { border-collapse: collapse; margin: 1rem 0; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.25rem 0.5rem; text-align: left; } th { background: #f2f0ea; }
figure { display: inline-block; margin: 0 1rem 1rem 0; vertical-align: top; }
figure img, figure video { max-width: 34rem; width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85rem; color: #555; } code { background: #f4f4f4; padding: 0 0.2rem; }
section img { max-width: 100%; height: auto; }
"""


def publish(root: Path, name: str, text: str, progress: bool, what: str = "") -> str:
    """Write a study's report ``root/name`` (atomically) and the folder's index.html; return the text."""
    atomic_write_text(root / name, text)
    write_index(root)
    if progress:
        print(f"wrote {root / name}{what}", file=sys.stderr)
    return text


def write_index(folder: str | os.PathLike, title: str | None = None) -> Path:
    """Write ``folder/index.html`` from the reports, figures and videos in the folder; return its path."""
    import markdown

    root = Path(folder)
    reports = sorted(p for p in root.glob("*.md"))
    shown: set[str] = set()
    body = []
    for report in reports:
        text = report.read_text(encoding="utf-8")
        shown |= set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text))  # figures a report places itself
        body.append(f'<section id="{html.escape(report.stem)}">')
        body.append(markdown.markdown(text, extensions=["tables", "fenced_code"], output_format="html"))
        body.append("</section>")
    figures = [p for p in _files(root, {".png"}) if _relative(p, root) not in shown]
    if figures:
        body.append("<h2>Figures</h2>")
        body += [_figure(p, root) for p in figures]
    videos = _files(root, set(VIDEO_TYPES))
    if videos:
        body.append("<h2>Videos</h2>")
        body += [_video(p, root) for p in videos]
    if not body:
        body.append("<p>No reports, figures or videos in this folder yet.</p>")
    heading = title or (reports[0].stem if reports else root.resolve().name)
    page = (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(heading)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
        + "\n".join(body)
        + "\n</body>\n</html>\n"
    )
    return atomic_write_text(root / "index.html", page)


def _files(root: Path, suffixes: set[str]) -> list[Path]:
    """Files with these suffixes in ``root`` and up to ``DEPTH`` folders below, in a stable order."""
    found = []
    for path in sorted(root.rglob("*")):
        depth = len(path.relative_to(root).parts) - 1
        if path.is_file() and path.suffix.lower() in suffixes and depth <= DEPTH and not path.name.startswith("."):
            found.append(path)
    return found


def _relative(path: Path, root: Path) -> str:
    return path.relative_to(root).as_posix()


def _figure(path: Path, root: Path) -> str:
    name = html.escape(_relative(path, root))
    return f'<figure><img src="{name}" alt="{name}" loading="lazy"><figcaption>{name}</figcaption></figure>'


def _video(path: Path, root: Path) -> str:
    name = html.escape(_relative(path, root))
    kind = VIDEO_TYPES[path.suffix.lower()]
    return (
        f'<figure><video controls preload="metadata" src="{name}" type="{kind}"></video>'
        f"<figcaption>{name}</figcaption></figure>"
    )


TOP = 10  # rules printed


def explain(agent_path: str | os.PathLike, out: str | os.PathLike, config: ExperimentConfig | None = None) -> str:
    """Write ``rules.md`` (every rule, most used first) and ``rules.png`` into ``out``; return the top rules' text."""
    from render.plots import plot_boxes  # matplotlib is imported where a figure is drawn

    agent = load_agent(agent_path)
    if not isinstance(agent, TDFalcon):
        raise ParameterError(f"agent={str(agent_path)!r} holds a {type(agent).__name__}: only TD-FALCON reads as rules")
    recorded = agent.context.get("env")
    if config is not None and recorded == json.loads(json.dumps(config.env.to_dict(), default=repr)):
        recorded = None  # the configuration given is the world the agent learned in (a run's own report)
    if isinstance(recorded, dict):  # the world the agent learned in sets the thresholds its rules are read with
        trained = EnvConfig(**recorded)
        if config is not None and (config.env.kind, config.env.size) != (trained.kind, trained.size):
            raise ParameterError(
                f"agent={str(agent_path)!r} was trained in the {trained.kind} world of {trained.size} cells a side; "
                f"its rules cannot be read for the {config.env.kind} world of {config.env.size}: leave out --env "
                "and --size (they are read from the agent's file)"
            )
        config = ExperimentConfig(env=trained)
    env = make_env(config or ExperimentConfig())
    check_agent_fits(agent, env, str(agent_path))
    rules = agent.rules(feature_names(env), action_names(env), feature_ranges(env))
    ranked = sorted(rules, key=lambda r: -r.wins)
    folder = check_writable(out)
    total = sum(r.wins for r in rules) or 1
    top_share = sum(r.wins for r in ranked[:TOP]) / total
    lines = [
        f"# Rules of {Path(agent_path).name}",
        "",
        f"{len(rules)} rules (one per committed node), most used first. The {min(TOP, len(rules))} most used "
        f"won {top_share * 100:.1f}% of the {total:,} greedy decisions counted.",
        "",
        "| # | node | rule | action | Q | won | share % |",
        "|---|---|---|---|---|---|---|",
    ]
    for rank, rule in enumerate(ranked, start=1):
        node = rules.index(rule)
        condition = " AND ".join(rule.conditions()) or "always"
        lines.append(
            f"| {rank} | {node} | IF {condition} | {rule.action_text()} | {rule.q:.2f} | {rule.wins:,} "
            f"| {rule.wins / total * 100:.1f} |"
        )
    fates = agent.rule_fates()
    if fates:
        counted = {fate: sum(f == fate for _, f in fates) for fate in ("unchanged", "refined", "abandoned")}
        lines += [
            "",
            f"## The {len(fates)} inserted rules: " + ", ".join(f"{n} {fate}" for fate, n in counted.items()),
            "",
            "Unchanged: it won greedy decisions with the weights it was inserted with; refined: it won and "
            "learning moved its box or its Q; abandoned: it never won a greedy decision. Held: still trusted "
            "(`rule_hold`: exploited when it wins an exploring step, its box never widens); released: its own "
            "action once failed in its box (its box still never widens).",
            "",
            "| inserted | node | fate | hold | rule now | won |",
            "|---|---|---|---|---|---|",
        ]
        held = agent.art.held
        for index, (node, fate) in enumerate(fates, start=1):
            hold = ("held" if held[node] else "released") if agent.params.rule_hold is not None else "-"
            lines.append(f"| {index} | {node} | {fate} | {hold} | {rules[node]} | {rules[node].wins:,} |")
    atomic_write_text(folder / "rules.md", "\n".join(lines) + "\n")
    if not agent.continuous and agent.state_dim == len(SONAR) + len(BEARINGS):
        plot_boxes(
            _panels(ranked),
            [f"sonar {ray}" for ray in SONAR],
            folder / "rules.png",
            f"{len(rules)} rules: the sonar box of each, per bearing of the target (most used first)",
        )
    head = [f"{len(rules)} rules; the {min(TOP, len(rules))} most used ({top_share * 100:.1f}% of decisions):"]
    if fates:
        head.insert(0, "inserted rules: " + ", ".join(f"{n} {fate}" for fate, n in counted.items()))
    head += [f"  {rule}" for rule in ranked[:TOP]]
    return (
        "\n".join(head)
        + f"\nwrote {folder / 'rules.md'}"
        + (f" and {folder / 'rules.png'}" if (folder / "rules.png").exists() else "")
    )


def _panels(ranked: list[Rule], per_panel: int = 12) -> dict:
    """Per bearing octant: the rules whose box admits it, as (label, sonar intervals, action)."""
    panels = {}
    for b, bearing in enumerate(BEARINGS):
        entries = []
        for rule in ranked:
            low, high = rule.intervals[len(SONAR) + b]
            others_allow_zero = all(rule.intervals[len(SONAR) + o][0] <= 0.0 for o in range(len(BEARINGS)) if o != b)
            if high >= 1.0 and others_allow_zero:
                label = f"{rule.action_text()}  Q {rule.q:.2f}  ({rule.wins:,})"
                entries.append((label, rule.intervals[: len(SONAR)], rule.action_text()))
        panels[f"target {bearing}"] = entries[:per_panel]
    return panels
