"""Where independent runs execute: in this process, in a pool of local processes, or on a Dask cluster.

Every run draws its seeds from ``(config.seed, run)``, so its result is the same on every executor.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.trials import run_trials


@dataclass
class RunResult:
    """What one run produced: its trial records and its trained agent as ``.npz`` bytes."""

    run: int
    trials: list[dict]
    agent_npz: bytes
    seconds: float


def execute_run(config_dict: dict, run: int) -> RunResult:
    """Run ``run`` of a configuration given as a dict (the picklable entry point of every executor)."""
    config = ExperimentConfig.from_dict(config_dict)
    start = time.perf_counter()
    records, agent = run_trials(config, run)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "agent.npz"
        agent.save(path)
        data = path.read_bytes()
    return RunResult(run, records, data, time.perf_counter() - start)


def results(tasks: list[tuple[str, dict, int]], workers: int, dask: str | None) -> Iterator[tuple[str, RunResult]]:
    """Run (label, config dict, run) tasks on the chosen executor, yielding results as they finish."""
    if dask:
        from distributed import Client
        from distributed import as_completed as dask_completed

        with Client(dask) as client:
            futures = {client.submit(execute_run, c, r, pure=False): label for label, c, r in tasks}
            for future in dask_completed(list(futures)):
                yield futures[future], future.result()
        return
    if workers > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(execute_run, c, r): label for label, c, r in tasks}
            for future in as_completed(futures):
                yield futures[future], future.result()
        return
    for label, c, r in tasks:
        yield label, execute_run(c, r)
