"""Running experiments: the runs of labelled configurations, side by side on one executor, each into its own
results folder, resuming where a folder stopped."""

from __future__ import annotations

import sys
from contextlib import ExitStack
from pathlib import Path

from tqdm import tqdm

from falcon_core import ParameterError
from physics_minefield.lab import environments
from physics_minefield.lab.config import DEEP_BASELINES, ExperimentConfig
from physics_minefield.lab.executors import Execution, Executor
from physics_minefield.lab.results import FolderLock, discard_if_empty, finished_runs, prepare_out, write_summaries
from physics_minefield.lab.run import execute_run
from physics_minefield.lab.storage import atomic_write_bytes, atomic_write_csv, atomic_write_json, check_writable
from physics_minefield.lab.trials import TRIAL_COLUMNS


def run_many(experiments: dict[str, tuple[ExperimentConfig, Path]], execution: Execution = Execution()) -> dict:
    """Run several labelled experiments side by side on one executor; returns each one's summary.

    Each experiment writes into its own folder (locked against a second writer while this
    runs); finished runs are skipped (and said so). Interrupted, every run that had finished
    is on disk, and running the same call again resumes.
    """
    for config, _ in experiments.values():
        preflight(config)
    made = {label: not Path(out).exists() for label, (_, out) in experiments.items()}
    with Executor(execution) as executor, ExitStack() as locks:
        tasks, prepared = [], []
        try:
            for label, (config, out) in experiments.items():
                locks.enter_context(FolderLock(check_writable(out)))
                folder = prepare_out(config, out, execution.force)
                prepared.append(label)
                done = finished_runs(folder, config)
                if done and execution.progress:
                    print(f"{label}: runs {done} finished before, skipped", file=sys.stderr)
                if not done and execution.progress and not environments.is_stock(config.env.kind):
                    found = environments.checked(config.env.kind, config.env._key())  # before its first run
                    if found:
                        print(f"note: {found}", file=sys.stderr)
                tasks += [(label, (config, r)) for r in range(config.runs) if r not in done]
            return _execute(experiments, executor, tasks, execution.progress)
        except Exception as error:  # a run failed: keep what finished, leave nothing that blocks the rerun
            kept = [discard_if_empty(Path(experiments[label][1]), made[label]) for label in prepared]
            if kept:
                error.add_note("; ".join(kept))
            raise


def _execute(
    experiments: dict[str, tuple[ExperimentConfig, Path]], executor: Executor, tasks: list, progress: bool
) -> dict:
    """Execute the runs ``tasks`` names, writing each one's files as it finishes, then every summary."""
    hide = not progress or not tasks
    with tqdm(total=len(tasks), desc="runs", unit="run", disable=hide, file=sys.stderr) as bar:
        for label, result in executor.map(execute_run, tasks):
            folder = Path(experiments[label][1])
            atomic_write_bytes(folder / f"agent-run{result.run}.npz", result.agent_npz)
            if result.evaluation is not None:
                atomic_write_json(folder / "runs" / f"eval{result.run}.json", result.evaluation)
            atomic_write_csv(folder / "runs" / f"run{result.run}.csv", TRIAL_COLUMNS, result.trials)
            bar.set_postfix_str(f"{label} run {result.run}: {result.seconds:.0f}s")
            bar.update(1)
    return {label: write_summaries(config, Path(out)) for label, (config, out) in experiments.items()}


def preflight(config: ExperimentConfig) -> None:
    """Refuse what would fail only once runs start (a missing extra, a missing source of rules) before
    anything is written: a refused command leaves no folder and no ``config.json`` behind."""
    if config.agent in DEEP_BASELINES:
        from physics_minefield.lab.baselines import require_baselines

        require_baselines()
    if config.rules_from:
        missing = [r for r in range(config.runs) if not (Path(config.rules_from) / f"agent-run{r}.npz").is_file()]
        if missing:
            raise ParameterError(
                f"rules_from={config.rules_from!r} is not allowed: it holds no agent-run{missing[0]}.npz (run "
                f"{missing[0]} starts from the rules of that folder's run {missing[0]}); name a folder of trained "
                "agents"
            )


def run_experiment(config: ExperimentConfig, out: str | Path, execution: Execution = Execution()) -> dict:
    """Run every run of ``config`` into ``out`` (skipping finished ones) and write the summaries.

    Writes ``config.json``, per-run files as they finish, then ``trials.csv``, ``blocks.csv``
    and ``summary.json``; returns the summary.
    """
    return run_many({str(out): (config, Path(out))}, execution)[str(out)]
