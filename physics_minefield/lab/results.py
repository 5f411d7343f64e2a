"""Results on disk: the output folder of an experiment, its lock, what is finished there, and the summaries.

Each run's files are written atomically as it finishes (``physics_minefield.lab.experiments``);
running again into the same folder skips the runs already there, and refuses a folder that holds
another configuration's results.
"""

from __future__ import annotations

import csv
import json
import os
import secrets
import shutil
from pathlib import Path

from falcon_core import ParameterError, load_agent
from falcon_core.io import load_archive
from physics_minefield.lab.config import AGENTS, ExperimentConfig
from physics_minefield.lab.environments import variant_source
from physics_minefield.lab.stats import LATE_TRIALS, across_runs, blocks, interval, summarize, trials_to
from physics_minefield.lab.storage import (
    agents_digest,
    atomic_write_csv,
    atomic_write_json,
    check_writable,
    read_csv,
    source,
    versions,
)
from physics_minefield.lab.trials import TRIAL_COLUMNS

BLOCK_COLUMNS = (
    "run",
    "block",
    "first_trial",
    "last_trial",
    "trials",
    "success",
    "mine",
    "timeout",
    "wall",
    "normalized_steps",
    "nodes",
    "us_cycle",
    "us_agent",
    "return",
)


class ConfigMismatchError(ParameterError):
    """An output folder that already holds results of another configuration."""


def _comparable(config_dict: dict) -> dict:
    return {k: v for k, v in config_dict.items() if k != "runs"}


def prepare_out(config: ExperimentConfig, out: str | Path, force: bool = False) -> Path:
    """Make ``out`` ready for ``config``: refuse another configuration's results, or results made by other
    code, unless ``force``; a ``config.json`` that cannot be read is refused whatever ``force`` says."""
    folder = check_writable(out)
    existing = folder / "config.json"
    rules_from = agents_digest(config.rules_from) if config.rules_from else None
    variant = variant_source(config.env.kind, config.env.imports)
    if existing.exists() and not holds_results(folder):
        existing.unlink()  # a configuration without results (a run that failed before any finished): taken over
    if existing.exists():
        stored, made_by, read = _read_config(existing)
        # fill fields and parameters added since with today's defaults (a new one at its default changes
        # nothing), but keep the stored resolved parameters: a preset whose values changed is another run
        previous = read.to_dict()
        if "resolved_params" in stored:
            previous["resolved_params"] = {**previous["resolved_params"], **stored["resolved_params"]}
        problem = None
        if _comparable(previous) != _comparable(config.to_dict()):
            problem = "results of a different configuration"
        elif made_by.get("sha256") != source()["sha256"]:
            problem = f"results made by other code ({_describe(made_by)}; this code: {_describe(source())})"
        elif json.loads(existing.read_text()).get("rules_from_sha256") != rules_from:
            problem = f"results started from other rules (the agents in rules_from={config.rules_from!r} changed)"
        elif (stored_variant := json.loads(existing.read_text()).get("variant")) != variant:
            problem = f"results made by other environment code ({_variant(stored_variant)}; now: {_variant(variant)})"
        if problem is not None:
            if not force:
                raise ConfigMismatchError(
                    f"out={str(out)!r} holds {problem}: choose another folder, or force=True (--force) to discard them"
                )
            shutil.rmtree(folder / "runs", ignore_errors=True)
            for name in ("trials.csv", "blocks.csv", "summary.json"):
                (folder / name).unlink(missing_ok=True)
            for stale in folder.glob("agent-run*.npz"):
                stale.unlink()
    record = {"config": config.to_dict(), "versions": versions(), "source": source()}
    if rules_from is not None:
        record["rules_from_sha256"] = rules_from  # the source agents the rules are read from
    if variant is not None:
        record["variant"] = variant  # the environment's own code, beside the package's
    atomic_write_json(existing, record)
    return folder


def holds_results(folder: Path) -> bool:
    """Whether a results folder holds any result: a run's trial table, agent or evaluation, or a summary."""
    patterns = ("agent-run*.npz", "runs/run*.csv", "runs/eval*.json", "trials.csv", "summary.json")
    return any(next(folder.glob(pattern), None) is not None for pattern in patterns)


def discard_if_empty(folder: Path, made: bool) -> str:
    """After a command failed: remove what it wrote into ``folder`` when no result is there (the folder itself
    when the command made it); returns what is left, for the message."""
    if holds_results(folder):
        return f"the runs that had finished are kept in {folder}"
    (folder / "config.json").unlink(missing_ok=True)
    runs = folder / "runs"
    if runs.is_dir() and not any(runs.iterdir()):
        runs.rmdir()
    if made and folder.is_dir() and {p.name for p in folder.iterdir()} <= {FolderLock.NAME}:
        (folder / FolderLock.NAME).unlink(missing_ok=True)  # this command's own lock: it is leaving
        folder.rmdir()
        return f"{folder} was removed (it held no results)"
    return f"{folder} holds no results: the same command runs afresh"


def _read_config(path: Path) -> tuple[dict, dict, ExperimentConfig]:
    """The stored configuration, the source provenance of a results folder and the configuration as it reads
    today; refuses a file it cannot read."""
    try:
        data = json.loads(path.read_text())
        stored = data["config"]
        read = ExperimentConfig.from_dict(stored)
        made_by = data.get("source") or {}
        if not isinstance(made_by, dict):
            raise TypeError("source is not a table")
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise ParameterError(
            f"{path} cannot be read ({type(error).__name__}: {error}); nothing was changed: move that folder "
            "away or repair the file (--force never deletes results it cannot read)"
        ) from None
    return stored, made_by, read


def _variant(variant: dict | None) -> str:
    if not variant:
        return "the package's own environment"
    files = variant.get("files")
    named = ", ".join(Path(f).name for f in files) if isinstance(files, list) else files
    return f"{variant.get('class') or 'modules'} from {named}, sources {str(variant.get('sha256'))[:12]}"


def _describe(made_by: dict) -> str:
    if not made_by.get("sha256"):
        return "not recorded (made before provenance was kept)"
    text = f"sources {made_by['sha256'][:12]}"
    if made_by.get("git_commit"):
        text += f", git {made_by['git_commit'][:12]}{' with changes' if made_by.get('git_modified') else ''}"
    return text


def finished_runs(folder: Path, config: ExperimentConfig) -> list[int]:
    """The runs whose files are complete in ``folder``: a trial table with every trial, the agent, and the
    greedy evaluation when there is one. A run whose files exist but are incomplete is not finished."""
    return [r for r in range(config.runs) if _run_complete(folder, config, r)]


def _run_complete(folder: Path, config: ExperimentConfig, run: int) -> bool:
    table = folder / "runs" / f"run{run}.csv"
    agent = folder / f"agent-run{run}.npz"
    evaluation = folder / "runs" / f"eval{run}.json"
    try:
        if not agent.exists() or len(read_csv(table)) != config.trials:
            return False
        if config.agent in AGENTS:  # the agent file must load: a truncated one does not count
            load_agent(agent)
        else:
            load_archive(agent)
        if config.evaluation_episodes:
            return isinstance(json.loads(evaluation.read_text()).get("success"), (int, float))
    except (OSError, UnicodeDecodeError, ValueError, AttributeError, csv.Error):  # AgentFileError is a ValueError
        return False
    return True


class FolderLock:
    """A lock file in an output folder, holding the writer's process id; a stale lock is taken over.

    The lock is made complete (the process id written and synced) under a temporary name and
    then hard-linked to its name, which fails if the name exists: a second starter never sees
    an empty lock. A holder that cannot be probed counts as alive.
    """

    NAME = ".minefield.lock"

    def __init__(self, folder: Path) -> None:
        self.path = Path(folder) / self.NAME

    def __enter__(self) -> FolderLock:
        tmp = self.path.with_name(f"{self.NAME}.{os.getpid()}.{secrets.token_hex(4)}")
        try:
            tmp.write_text(f"{os.getpid()}\n")
            for _ in range(3):
                try:
                    os.link(tmp, self.path)
                    return self
                except FileExistsError:
                    holder = _lock_holder(self.path)
                    if holder == "gone":
                        self.path.unlink(missing_ok=True)  # a stale lock of a process that is gone
                        continue
                    if holder == os.getpid():
                        raise ParameterError(
                            f"out={str(self.path.parent)!r} is already being written by this process"
                        ) from None
                    raise ParameterError(
                        f"out={str(self.path.parent)!r} is being written by another minefield command "
                        f"({'process ' + str(holder) if isinstance(holder, int) else holder}; lock file "
                        f"{self.path}): wait for it to finish, choose another folder, or remove the lock file "
                        "if no minefield command is writing there"
                    ) from None
            raise ParameterError(f"out={str(self.path.parent)!r}: could not take the lock file {self.path}")
        except OSError as error:
            raise OSError(f"could not write the lock file {self.path}: {error.strerror or error}") from None
        finally:
            tmp.unlink(missing_ok=True)

    def __exit__(self, *exc: object) -> None:
        self.path.unlink(missing_ok=True)


def _lock_holder(path: Path) -> int | str:
    """Who holds a lock file: a live process id, "gone" when the lock is stale, or why it cannot be told."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return "gone"  # released while we looked
    except OSError as error:
        return f"unreadable: {error.strerror}"
    try:
        pid = int(text.split()[0])
    except (ValueError, IndexError):
        return "a lock of unknown content"
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return "gone"
    except OSError:
        return pid  # it exists but may not be probed (another user's): alive
    if not _could_be_minefield(pid):
        return "gone"  # the id was reused by a program that is not a minefield command
    return pid


def _could_be_minefield(pid: int) -> bool:
    """False only when the process is known to be a program other than Python (Linux's /proc tells)."""
    try:
        command = Path(f"/proc/{pid}/cmdline").read_bytes().lower()
    except OSError:
        return True
    return not command or b"python" in command or b"minefield" in command


def load_trials(folder: Path, runs: int) -> list[list[dict]]:
    """Per-run trial records read back from a results folder."""
    return [read_csv(folder / "runs" / f"run{r}.csv") for r in range(runs)]


def write_summaries(config: ExperimentConfig, folder: Path) -> dict:
    """Build trials.csv, blocks.csv and summary.json from the per-run files."""
    per_run = load_trials(folder, config.runs)
    atomic_write_csv(folder / "trials.csv", TRIAL_COLUMNS, (t for trials in per_run for t in trials))
    per_run_blocks = [blocks(trials, config.block) for trials in per_run]
    atomic_write_csv(
        folder / "blocks.csv",
        BLOCK_COLUMNS,
        ({"run": r, **b} for r, bs in enumerate(per_run_blocks) for b in bs),
    )
    late = [summarize(trials[-min(len(trials), LATE_TRIALS) :]) for trials in per_run]
    evaluations = (
        [json.loads((folder / "runs" / f"eval{r}.json").read_text()) for r in range(config.runs)]
        if config.evaluation_episodes
        else []
    )
    summary = {
        "config": config.to_dict(),
        "versions": versions(),
        "source": source(),
        "variant": variant_source(config.env.kind, config.env.imports),
        "blocks": across_runs(per_run_blocks),
        "late_trials": min(config.trials, LATE_TRIALS),
        "late_success_per_run": [round(s["success"], 4) for s in late],
        "late_nodes_per_run": [s["nodes"] for s in late],
        "trials_to_90_per_run": [trials_to(trials, 0.9, config.block) for trials in per_run],
        "greedy_per_run": evaluations,
        "greedy": {
            k: interval([e[k] for e in evaluations if k in e])  # "return": since version 0.5
            for k in ("success", "mine", "timeout", "us_decision", "return")
        },
        "late": {
            k: interval([s[k] for s in late])
            for k in ("success", "normalized_steps", "nodes", "us_cycle", "us_agent", "return")
        },
        "success_signal": any(t["outcome"] != "end" for trials in per_run for t in trials),  # else: the return
        "runs_at_90": sum(s["success"] >= 0.9 for s in late),
        "overall_success": interval([summarize(trials)["success"] for trials in per_run]),
    }
    atomic_write_json(folder / "summary.json", summary)
    return summary
