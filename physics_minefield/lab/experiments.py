"""Running experiments: what one run is (an agent trained on its run's fields, evaluated greedily, and saved,
from its configuration, which every executor carries to another process as it is), where independent runs
execute (in this process, in a pool of local processes, or on a Dask cluster), and the runs of labelled
configurations side by side on one executor, each into its own results folder, resuming where a folder
stopped.

Every run draws its seeds from ``(config.seed, run)``, so its result is the same on every executor.
"""

from __future__ import annotations

import _thread
import multiprocessing
import os
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from falcon_core import ParameterError
from falcon_core.errors import RewardRangeError
from physics_minefield.lab import environments
from physics_minefield.lab.baselines import TRAINERS
from physics_minefield.lab.config import DEEP_BASELINES, ExperimentConfig
from physics_minefield.lab.environments import variant_source
from physics_minefield.lab.results import FolderLock, discard_if_empty, finished_runs, prepare_out, write_summaries
from physics_minefield.lab.storage import atomic_write_bytes, atomic_write_csv, atomic_write_json, check_writable
from physics_minefield.lab.trials import TRIAL_COLUMNS, evaluation_seed, greedy_evaluation, run_seeds, run_trials


class ClusterError(RuntimeError):
    """A Dask cluster that went away during a run (the runs that finished are kept)."""


class StopRequested(BaseException):
    """SIGTERM arrived while runs were executing (the counterpart of KeyboardInterrupt for Ctrl-C)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by signal {signum}")
        self.signum = signum


@dataclass(frozen=True)
class Execution:
    """How independent runs execute; passed by keyword to every study."""

    workers: int = 1  # local worker processes, >= 1; started by spawn, so a script asking for more than one
    #   needs the usual `if __name__ == "__main__":` guard around its entry point
    dask: str | None = None  # address of a Dask scheduler (the "cluster" extra), or None for local
    force: bool = False  # discard results of another configuration in the output folder
    progress: bool = True  # progress bars and notes on standard error

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise ParameterError(f"workers={self.workers!r} is not allowed: expected an integer >= 1")
        if isinstance(self.dask, str) and not self.dask.strip():  # an empty address would run locally, unsaid
            raise ParameterError(
                f"dask={self.dask!r} is not allowed: expected the address of a Dask scheduler like tcp://HOST:8786, "
                "or no --dask to run locally"
            )


def _watch_parent(parent: int) -> None:
    """In a worker: ignore Ctrl-C (the parent stops the workers) and exit when the parent has died."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(3)

    threading.Thread(target=watch, daemon=True).start()


class Executor:
    """Runs (label, config dict, run) tasks where ``Execution`` says; a context manager.

    A Dask scheduler is reached on entering, before anything is written. Interrupted
    (Ctrl-C, SIGTERM), it cancels the queued runs at once, stops its workers, still yields
    the runs that had finished, and then lets the interruption go on.
    """

    def __init__(self, execution: Execution) -> None:
        self.execution = execution
        self.client = None
        self.processes: ProcessPoolExecutor | None = None

    def __enter__(self) -> Executor:
        if self.execution.dask:
            from distributed import Client

            try:
                self.client = Client(self.execution.dask, timeout="10s")
            except (OSError, TimeoutError, ValueError, TypeError) as error:
                raise ParameterError(
                    f"dask={self.execution.dask!r}: cannot reach a Dask scheduler there ({error}); expected an "
                    "address like tcp://HOST:8786"
                ) from None
        return self

    def __exit__(self, *exc: object) -> None:
        if self.processes is not None:
            self.processes.shutdown()
            self.processes = None
        if self.client is not None:
            self.client.close()

    def map(self, function: Callable, calls: list[tuple[object, tuple]]) -> Iterator[tuple[object, object]]:
        """Call ``function(*args)`` for every (key, args) where ``Execution`` says; yield (key, result) as each
        finishes. ``function`` must be importable by name (a module-level function) for the pool and Dask."""
        previous = signal.getsignal(signal.SIGTERM)
        main = threading.current_thread() is threading.main_thread()
        if main:
            signal.signal(signal.SIGTERM, raise_stop)
        try:
            if self.client is not None:
                yield from self._dask(function, calls)
            elif self.execution.workers > 1 and len(calls) > 1:
                yield from self._pool(function, calls)
            else:
                for key, args in calls:
                    yield key, function(*args)
        finally:
            if main:
                signal.signal(signal.SIGTERM, previous)

    def _pool(self, function: Callable, calls: list[tuple[object, tuple]]) -> Iterator[tuple[object, object]]:
        # spawned, not forked: a forked worker inherits the parent's thread pools half-made (torch's,
        # once a baseline has trained in the parent) and can hang in them
        if self.processes is None:  # started once and kept for every call of this executor
            self.processes = ProcessPoolExecutor(
                self.execution.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_watch_parent,
                initargs=(os.getpid(),),
            )
        pool = self.processes
        futures = {pool.submit(function, *args): key for key, args in calls}
        given = set()
        try:
            for future in as_completed(futures):
                given.add(future)
                yield futures[future], future.result()
        except BaseException:
            self.processes = None
            pool.shutdown(wait=False, cancel_futures=True)
            for child in multiprocessing.active_children():
                child.terminate()
            for future, key in futures.items():
                if future not in given and future.done() and not future.cancelled() and future.exception() is None:
                    yield key, future.result()
            raise

    def _dask(self, function: Callable, calls: list[tuple[object, tuple]]) -> Iterator[tuple[object, object]]:
        from distributed import as_completed as dask_completed

        futures = {self.client.submit(function, *args, pure=False): key for key, args in calls}
        given = set()
        try:
            for future in dask_completed(list(futures)):
                given.add(future)
                try:
                    result = future.result()
                except Exception as error:
                    if future.status == "error":
                        raise  # the call itself failed: its own error
                    raise ClusterError(
                        f"dask={self.execution.dask!r}: the cluster stopped answering ({type(error).__name__}); "
                        "the runs that had finished are kept: run the same command again to resume"
                    ) from None
                yield futures[future], result
        except BaseException:
            self.client.cancel([f for f in futures if not f.done()])
            for future, key in futures.items():
                if future not in given and future.status == "finished":
                    yield key, future.result()
            raise


def raise_stop(signum: int, frame: object) -> None:
    """A SIGTERM handler: stop as Ctrl-C does, so that what is being written is cleaned up on the way out.

    A handler runs between any two bytecodes of the main thread, so the stop may be raised where an exception is
    not propagated: in a weakref callback, a ``__del__``, a garbage collection. Python would print it there as an
    "Exception ignored" traceback and go on as if no signal had come; the hook that prints those takes the stop
    instead and raises it again a moment later, wherever the main thread then is. A SIGTERM that comes while a
    stop or a Ctrl-C is already on its way out (being handled, its cleanup running) adds nothing.
    """
    if _stopping():
        return
    _take_lost_stops()
    raise StopRequested(signum)


def _stopping() -> bool:
    """Whether the exception being handled where the main thread is, or one it arose from, is a stop."""
    error, seen = sys.exc_info()[1], set()
    while error is not None and id(error) not in seen:
        if isinstance(error, (StopRequested, KeyboardInterrupt)):
            return True
        seen.add(id(error))
        error = error.__context__
    return False


def _take_lost_stops() -> None:
    """Make ``sys.unraisablehook`` (the printer of exceptions raised where they cannot propagate) raise a stop again
    instead of printing it; any other exception goes on to the hook that was there."""
    printer = sys.unraisablehook
    if getattr(printer, "takes_stops", False):
        return

    def hook(unraisable: object) -> None:
        stop = getattr(unraisable, "exc_value", None)
        if not isinstance(stop, StopRequested):
            printer(unraisable)
            return
        try:
            threading.Thread(target=_raise_again, args=(stop.signum,), daemon=True).start()
        except StopRequested:  # raised again before this hook returned: once more, from outside it
            threading.Thread(target=_raise_again, args=(stop.signum,), daemon=True).start()

    hook.takes_stops = True  # type: ignore[attr-defined]
    sys.unraisablehook = hook


def _raise_again(signum: int) -> None:
    """In a thread of its own: the signal ``signum`` once more in the main thread, once the hook has returned (does
    nothing when its handler is no longer Python's, the command having ended)."""
    time.sleep(0.01)
    _thread.interrupt_main(signum)


@dataclass
class RunResult:
    """What one run produced: its trial records and its trained agent as ``.npz`` bytes."""

    run: int
    trials: list[dict]
    agent_npz: bytes
    seconds: float
    evaluation: dict | None = None  # the greedy evaluation after training (None when switched off)


def reward_refusal(config: ExperimentConfig, error: RewardRangeError) -> ParameterError:
    """The lab's one line for a reward outside the range the agent maps from: the value seen and how to declare
    the world's range."""
    low, high = error.reward_range
    return ParameterError(
        f"env={config.env.kind!r} gave reward={error.reward!r}, outside the reward range [{low:g}, {high:g}] "
        "TD-FALCON maps into [0, 1]: declare the range the world's rewards lie in with --reward-range LO,HI "
        "(reward_range = [LO, HI] in the [env] table of a TOML file; a reward_range attribute on the environment)"
    )


def execute_run(config: ExperimentConfig, run: int) -> RunResult:
    """Run ``run`` of a configuration (the entry point of every executor: the configuration, resolved and checked
    once where the command started, reaches the worker as it is, pickled, and is not built again)."""
    start = time.perf_counter()
    if config.agent in TRAINERS:
        records, agent = TRAINERS[config.agent](config, run, run_seeds(config.seed, run, config.seed_group)[0])
    else:
        try:
            records, agent = run_trials(config, run)
        except RewardRangeError as error:
            raise reward_refusal(config, error) from None
    evaluation = None
    if config.evaluation_episodes:
        evaluation = greedy_evaluation(agent, config, config.evaluation_episodes, evaluation_seed(config, run))
    agent.context = {"env": config.env.to_dict()}  # the world it learned in, for video and explain
    variant = variant_source(config.env.kind, config.env.imports)
    if variant is not None:
        agent.context["variant"] = variant  # the environment's own code
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "agent.npz"
        agent.save(path)
        data = path.read_bytes()
    return RunResult(run, records, data, time.perf_counter() - start, evaluation)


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
