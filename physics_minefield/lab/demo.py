"""The main job: train DA on the default field, print its learning curve, save a plot and a video."""

from __future__ import annotations

import sys
from pathlib import Path

from tqdm import tqdm

from falcon_core import ParameterError
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.recording import VideoSettings, record_video, video_env
from physics_minefield.lab.report import files_and_next_steps, settings, write_index
from physics_minefield.lab.stats import across_runs, blocks
from physics_minefield.lab.storage import (
    atomic_write_csv,
    atomic_write_json,
    atomic_write_text,
    check_writable,
    source,
    versions,
)
from physics_minefield.lab.trials import TRIAL_COLUMNS, run_trials
from render.plots import plot_curves

COLUMNS_LEGEND = (
    "Each row is a block of trials: the share that reached the target (success), hit a mine or ran out of "
    "decisions (timeout); normalized steps, the steps taken over the shortest path's (1.0: shortest) on "
    "successful trials; nodes, the network's size at the block's end; and the microseconds of one "
    "sense-act-learn cycle."
)


def demo(
    out: str | Path = "minefield-demo",
    trials: int = 1500,
    seed: int = 0,
    episodes: int = 4,
    video: bool = True,
    progress: bool = True,
) -> str:
    """Train DA (robust preset) for ``trials`` trials; write curve, agent and video into ``out``.

    Returns the learning-curve table that is also printed.
    """
    config = ExperimentConfig(agent="da", trials=trials, seed=seed, block=max(1, trials // 10))  # checks first
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ParameterError(f"episodes={episodes!r} is not allowed: expected an integer >= 1")
    folder = check_writable(out)
    atomic_write_json(folder / "config.json", {"config": config.to_dict(), "versions": versions(), "source": source()})
    if not video:
        (folder / "episodes.mp4").unlink(missing_ok=True)  # a video of an earlier demo would not match
    with tqdm(total=trials, desc="training DA", unit="trial", disable=not progress, file=sys.stderr) as bar:
        records, agent = run_trials(config, 0, progress=bar.update)
    atomic_write_csv(folder / "trials.csv", TRIAL_COLUMNS, records)
    agent.save(folder / "agent.npz")
    table = blocks(records, config.block)
    plot_curves(
        {"DA (robust)": across_runs([table])},
        "success",
        folder / "learning_curve.png",
        "success rate (%)",
        "TD-FALCON with direct code access",
        percent=True,
    )
    lines = ["trials       success  mine  timeout  norm.steps  nodes  us/cycle"]
    for b in table:
        lines.append(
            f"{b['first_trial']:>5}-{b['last_trial']:<5}  {b['success'] * 100:6.1f}%  {b['mine'] * 100:4.0f}%  "
            f"{b['timeout'] * 100:6.0f}%  {b['normalized_steps']:10.3f}  {b['nodes']:5d}  {b['us_cycle']:8.0f}"
        )
    text = "\n".join(lines)
    if video:
        env = video_env(config)
        info = record_video(
            agent,
            env,
            folder / "episodes.mp4",
            episodes=episodes,
            seed=seed,
            settings=VideoSettings(),
            progress=progress,
        )
        text += f"\n\ngreedy episodes in {info['path']}: {', '.join(info['outcomes'])}"
    report = [f"# Demo: direct code access, {trials} trials", "", settings(config, measures=False), ""]
    report += ["## The learning curve", ""]
    report += ["```", text, "```", "", COLUMNS_LEGEND, "", "![learning curve](learning_curve.png)"]
    if video:
        report += [
            "",
            "## Greedy episodes",
            "",
            f"`episodes.mp4`: {episodes} greedy episodes on fresh fields, one after another (what a frame shows: "
            "How to read the pictures, below).",
        ]
    atomic_write_text(folder / "demo.md", "\n".join(report) + "\n")  # written first: the file list names it
    report += ["", *files_and_next_steps(folder, folder / "agent.npz")]
    atomic_write_text(folder / "demo.md", "\n".join(report) + "\n")
    write_index(folder)
    text += f"\nwrote {folder}/: learning_curve.png, trials.csv, agent.npz, config.json, demo.md, index.html" + (
        ", episodes.mp4" if video else ""
    )
    return text
