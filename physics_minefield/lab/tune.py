"""Choosing parameters with Optuna on seed group 0, then measuring the best on held-out seed groups.

A study samples agent (or environment) parameters by TPE, runs each sample's runs on the
executor in stages so that poor samples are pruned on their learning curve, and stores every
trial in a database (an SQLite file in the output folder by default, or any URL Optuna takes),
so a stopped study resumes and several processes or machines can work on one study. When it
ends, the best parameters and the configuration tuning started from are run on the held-out
groups and reported beside group 0; the best configuration is saved as a TOML that
``minefield train --config`` takes.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import math
import re
import sys
import warnings
from collections.abc import Mapping, Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from falcon_core import ParameterError
from physics_minefield.lab.config import ExperimentConfig, load_toml
from physics_minefield.lab.env_config import EnvConfig, option
from physics_minefield.lab.experiments import Execution, Executor, run_many
from physics_minefield.lab.report import comparison, grouped, table, write_index
from physics_minefield.lab.results import FolderLock
from physics_minefield.lab.stats import LATE_TRIALS, summarize
from physics_minefield.lab.storage import atomic_write_text, check_writable, source
from physics_minefield.lab.trials import RunCheckpoint, evaluation_seed, greedy_evaluation, play_stage

METRICS = ("late", "early", "greedy", "nodes", "us_agent")  # what an objective may weigh
EARLY_TRIALS = 200  # the first trials of a run that "early" summarizes
IMPORTANCE_SAMPLES = 5  # completed samples before parameter importances mean something
STAGED = ("da", "ae", "bp")  # agents whose runs can be checkpointed between stages (and so pruned)
_TRIPLE = re.compile(r"^(alpha|beta|gamma|rho)\[([0-2])\]$")


@dataclass(frozen=True)
class Dimension:
    """One tuned parameter: a range (``low`` to ``high``, on a log scale if ``log``) or a list of ``choices``.

    ``name`` is an agent parameter (``containment``), one channel of a per-channel one
    (``beta[0]`` for the state channel) or an environment field (``env.sonar_filter``).
    """

    name: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple = ()

    def __post_init__(self) -> None:
        if self.choices:
            if any(not isinstance(c, (bool, int, float, str)) for c in self.choices):
                raise ParameterError(
                    f"space {self.name}={list(self.choices)!r} is not allowed: expected numbers or strings as choices"
                )
            return
        if self.low is None or self.high is None or not self.low < self.high:
            raise ParameterError(
                f"space {self.name}: low={self.low!r}, high={self.high!r} is not allowed: expected low < high"
            )
        if self.log and self.low <= 0:
            raise ParameterError(f"space {self.name}: a log range needs low > 0, got {self.low!r}")

    @property
    def integer(self) -> bool:
        """A range of whole numbers (both ends written as integers)."""
        return isinstance(self.low, int) and isinstance(self.high, int)

    def suggest(self, trial: Any) -> object:
        """The value of this dimension that Optuna's ``trial`` samples."""
        if self.choices:
            return trial.suggest_categorical(self.name, list(self.choices))
        if self.integer:
            return trial.suggest_int(self.name, self.low, self.high, log=self.log)
        return trial.suggest_float(self.name, float(self.low), float(self.high), log=self.log)


def parse_dimension(text: str) -> Dimension:
    """``name=low:high``, ``name=low:high:log`` or ``name=a,b,c`` (the ``--space`` form)."""
    name, sep, value = text.partition("=")
    name = name.strip()
    if not sep or not name or not value:
        raise ParameterError(f"--space {text!r} is not allowed: expected NAME=LOW:HIGH[:log] or NAME=A,B,C")
    if ":" in value:
        parts = value.split(":")
        log = parts[-1] == "log"
        if log:
            parts = parts[:-1]
        if len(parts) != 2:
            raise ParameterError(f"--space {text!r} is not allowed: expected NAME=LOW:HIGH[:log]")
        return Dimension(name, _number(text, parts[0]), _number(text, parts[1]), log)
    return Dimension(name, choices=tuple(_literal(v.strip()) for v in value.split(",")))


def space_from_toml(path: str | Path) -> list[Dimension]:
    """A ``[space]`` table of ``name = {low = 0.9, high = 0.99}``, ``{low, high, log = true}`` or ``{choices}``."""
    loaded = load_toml(path, "--space-file")
    if set(loaded) != {"space"} or not isinstance(loaded["space"], Mapping):
        raise ParameterError(f"--space-file {path}: expected one [space] table")
    out = []
    for name, entry in loaded["space"].items():
        if not isinstance(entry, Mapping) or set(entry) - {"low", "high", "log", "choices"}:
            raise ParameterError(f"--space-file {path}: {name} must be a table of low, high, log or choices")
        out.append(
            Dimension(
                name, entry.get("low"), entry.get("high"), bool(entry.get("log")), tuple(entry.get("choices", ()))
            )
        )
    return out


def _number(text: str, value: str) -> float | int:
    parsed = _literal(value.strip())
    if isinstance(parsed, bool) or not isinstance(parsed, (int, float)):
        raise ParameterError(f"--space {text!r} is not allowed: {value!r} is not a number")
    return parsed


def _literal(value: str) -> object:
    """A choice as written: a number, true or false (any case, as --param reads them), or a string."""
    if value.lower() in ("true", "false"):
        return value.lower() == "true"
    try:
        return ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return value


@dataclass(frozen=True)
class Objective:
    """A weighted sum of a study's figures, maximised: ``late``, ``early - 0.001 * nodes``, ``greedy``, ..."""

    weights: tuple[tuple[str, float], ...]

    @classmethod
    def parse(cls, text: str) -> Objective:
        """Read ``[+-][WEIGHT *] METRIC`` terms; metrics are those of ``METRICS``."""
        terms = re.findall(r"([+-]?)\s*(?:([0-9.]+(?:e-?[0-9]+)?)\s*\*\s*)?([a-z_]+)", text.replace(" ", ""))
        rebuilt = "".join(f"{s}{w + '*' if w else ''}{m}" for s, w, m in terms)
        if not terms or rebuilt != text.replace(" ", "") or any(m not in METRICS for _, _, m in terms):
            raise ParameterError(
                f"objective={text!r} is not allowed: expected a weighted sum of {', '.join(METRICS)}, "
                "for example late or early-0.001*nodes"
            )
        return cls(tuple((m, (-1.0 if s == "-" else 1.0) * float(w or 1.0)) for s, w, m in terms))

    def value(self, figures: Mapping[str, float]) -> float:
        """The objective of a sample's figures."""
        return sum(weight * figures[metric] for metric, weight in self.weights)

    @property
    def needs_greedy(self) -> bool:
        """Whether the sample's agents must be evaluated greedily after training."""
        return any(metric == "greedy" for metric, _ in self.weights)


def with_values(base: ExperimentConfig, values: Mapping[str, object]) -> ExperimentConfig:
    """``base`` with the sampled values set (agent parameters, one channel of a triple, or ``env.FIELD``)."""
    params = dict(base.params)
    env = base.env.to_dict()
    triples = dict(base.resolved)
    for name, value in values.items():
        match = _TRIPLE.match(name)
        if name.startswith("env.kwargs."):
            env["kwargs"] = {**env["kwargs"], name[11:]: value}  # the environment's own argument
        elif name.startswith("env."):
            if name[4:] not in env or name[4:] == "kwargs":
                raise ParameterError(
                    f"space {name}: {name[4:]!r} is not an environment field (env.kwargs.NAME for the "
                    "environment's own arguments)"
                )
            env[name[4:]] = value
        elif match:
            triple = list(params.get(match[1], triples[match[1]]))
            triple[int(match[2])] = value
            params[match[1]] = tuple(triple)
        else:
            params[name] = value
    return base.replace(params=params, env=EnvConfig(**env))


def advance_run(
    config: ExperimentConfig, run: int, checkpoint: RunCheckpoint | None, stop: int, evaluate: bool
) -> tuple:
    """Play run ``run`` of a configuration from ``checkpoint`` to trial ``stop`` (a picklable executor task).

    Returns the stage's records, the checkpoint where it stopped, and at the last stage with
    ``evaluate`` the greedy evaluation of the trained agent.
    """
    records, agent, env = play_stage(config, run, resume=checkpoint, stop=stop)
    evaluation = None
    if evaluate and stop >= config.trials:
        evaluation = greedy_evaluation(agent, config, config.evaluation_episodes, evaluation_seed(config, run))
    return records, RunCheckpoint.of(agent, env, stop), evaluation


def figures(per_run: Sequence[Sequence[dict]], evaluations: Sequence[dict | None]) -> dict[str, float]:
    """The figures an objective weighs, over runs: late and early success, greedy success, nodes, us/step."""
    late = [summarize(r[-min(len(r), LATE_TRIALS) :]) for r in per_run]
    early = [summarize(r[:EARLY_TRIALS])["success"] for r in per_run]
    greedy = [e["success"] for e in evaluations if e is not None]
    return {
        "late": sum(s["success"] for s in late) / len(late),
        "early": sum(early) / len(early),
        "greedy": sum(greedy) / len(greedy) if greedy else math.nan,
        "nodes": sum(s["nodes"] for s in late) / len(late),
        "us_agent": sum(s["us_agent"] for s in late) / len(late),
    }


@dataclass(frozen=True)
class TuneSettings:
    """How a study searches: its size, objective, pruning, storage."""

    n_trials: int = option("samples in the study, >= 1 (a rerun with more continues the study)", 20)
    objective: str = option(
        "maximised: a weighted sum of late, early, greedy, nodes and us_agent, e.g. late-0.001*nodes "
        "(late: success in the last 1000 trials)",
        "late",
    )
    report_every: int = option("trials between reports of the learning curve to the pruner, >= 1", 500)
    prune: bool = option("stop samples whose learning curve falls below the median of earlier ones", True)
    storage: str | None = option(
        "an Optuna storage URL shared by several processes or machines (None: sqlite in the output folder)"
    )
    study_name: str = option("the study's name in its storage", "minefield-tune")
    held_out_runs: int | None = option(
        "runs a seed group when the best is measured on the held-out groups, >= 1 (None: as many as a sample)"
    )

    def __post_init__(self) -> None:
        if isinstance(self.n_trials, bool) or not isinstance(self.n_trials, int) or self.n_trials < 1:
            raise ParameterError(f"n_trials={self.n_trials!r} is not allowed: expected an integer >= 1")
        if isinstance(self.report_every, bool) or not isinstance(self.report_every, int) or self.report_every < 1:
            raise ParameterError(f"report_every={self.report_every!r} is not allowed: expected an integer >= 1")
        Objective.parse(self.objective)
        runs = self.held_out_runs
        if runs is not None and (isinstance(runs, bool) or not isinstance(runs, int) or runs < 1):
            raise ParameterError(f"held_out_runs={runs!r} is not allowed: expected an integer >= 1, or None")


def _storage(optuna: object, url: str) -> object:
    """Optuna's database storage at ``url``; one it cannot open is refused in one line naming it."""
    try:
        return optuna.storages.RDBStorage(url, heartbeat_interval=60, grace_period=180)  # type: ignore[attr-defined]
    except Exception as error:  # SQLAlchemy's errors (a bad URL, no server) and a missing database driver
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ParameterError(
            f"storage={url!r} is not allowed: Optuna cannot open it ({type(error).__name__}: {reason}); give an "
            "RDB URL such as sqlite:///study.db or postgresql://user@host/db"
        ) from None


def tune(
    out: str | Path,
    base: ExperimentConfig,
    space: Sequence[Dimension],
    settings: TuneSettings = TuneSettings(),
    groups: Sequence[int] = (1, 2),
    execution: Execution = Execution(),
) -> str:
    """Run (or continue) the study in ``out`` on seed group 0, then the best and ``base`` on ``groups``.

    Writes ``study.db`` (unless another storage is named), ``best.toml``, ``tune.md`` and its
    figures; returns the report's text.
    """
    optuna = _optuna()
    if not space:
        raise ParameterError("space=[] is not allowed: name at least one parameter to tune (--space NAME=LOW:HIGH)")
    if any(g == 0 for g in groups):
        raise ParameterError(f"groups={list(groups)!r} is not allowed: group 0 is where tuning chooses; name others")
    base = base.replace(seed_group=0)
    episodes = base.evaluation_episodes  # for the held-out runs
    objective = Objective.parse(settings.objective)
    if not objective.needs_greedy:
        base = base.replace(evaluation_episodes=0)  # not measured while tuning; the held-out runs evaluate
    for dimension in space:  # every end of every range must make a valid configuration before anything runs
        for value in dimension.choices or (dimension.low, dimension.high):
            with_values(base, {dimension.name: value})
    shared = None if settings.storage is None else _storage(optuna, settings.storage)  # refused before any file
    folder = check_writable(out)
    # with a shared storage several processes work on one study: the output folder is not locked then
    with FolderLock(folder) if settings.storage is None else nullcontext(), Executor(execution) as executor:
        study = optuna.create_study(
            storage=shared or _storage(optuna, f"sqlite:///{(folder / 'study.db').resolve()}"),
            study_name=settings.study_name,
            direction="maximize",
            sampler=optuna.samplers.TPESampler(seed=base.seed),
            pruner=optuna.pruners.MedianPruner(n_startup_trials=4, n_warmup_steps=settings.report_every)
            if settings.prune
            else optuna.pruners.NopPruner(),
            load_if_exists=True,
        )
        _check_study(study, base, space, settings, execution.force)
        done = optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED
        remaining = settings.n_trials - len(study.get_trials(deepcopy=False, states=done))
        if remaining > 0:
            study.optimize(
                lambda trial: _sample(trial, base, space, objective, settings, executor, execution.progress),
                callbacks=[optuna.study.MaxTrialsCallback(settings.n_trials, states=done)],
                gc_after_trial=False,
            )
        elif execution.progress:
            print(f"{settings.study_name}: {settings.n_trials} samples finished before, none added", file=sys.stderr)
    completed = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if not completed:
        raise ParameterError(f"study {settings.study_name!r} has no completed sample: every one was pruned or failed")
    best = study.best_trial
    tuned = with_values(base, best.params)
    atomic_write_text(folder / "best.toml", _toml(tuned.replace(evaluation_episodes=episodes)))
    held_out = (0, *groups)
    arms = {"tuned": (tuned, folder / "tuned"), "start": (base, folder / "start")}
    runs = settings.held_out_runs or base.runs
    evaluated = {label: (c.replace(evaluation_episodes=episodes, runs=runs), f) for label, (c, f) in arms.items()}
    summaries = run_many(grouped(evaluated, held_out), execution)
    _plots(optuna, study, folder)
    return _report(folder, study, best, objective, summaries, held_out, settings)


def _sample(
    trial: Any,
    base: ExperimentConfig,
    space: Sequence[Dimension],
    objective: Objective,
    settings: TuneSettings,
    executor: Executor,
    progress: bool,
) -> float:
    """One sample: its runs played in stages on the executor, the learning curve reported after each."""
    import optuna

    config = with_values(base, {d.name: d.suggest(trial) for d in space})
    stops = list(range(settings.report_every, config.trials, settings.report_every)) + [config.trials]
    if config.agent not in STAGED:
        stops = [config.trials]  # a deep-RL baseline trains in one piece
    per_run: list[list[dict]] = [[] for _ in range(config.runs)]
    checkpoints: list[RunCheckpoint | None] = [None] * config.runs
    evaluations: list[dict | None] = [None] * config.runs
    for stop in stops:
        calls = [(run, (config, run, checkpoints[run], stop, objective.needs_greedy)) for run in range(config.runs)]
        for run, (records, checkpoint, evaluation) in executor.map(advance_run, calls):
            per_run[run] += records
            checkpoints[run], evaluations[run] = checkpoint, evaluation
        start = stop - len(records)
        curve = sum(summarize(r[start:stop])["success"] for r in per_run) / config.runs
        trial.report(curve, stop)
        if stop < config.trials and trial.should_prune():
            if progress:
                print(f"sample {trial.number}: pruned at trial {stop} ({curve * 100:.1f}% success)", file=sys.stderr)
            raise optuna.TrialPruned()
    values = figures(per_run, evaluations)
    for name, value in values.items():
        trial.set_user_attr(name, value)
    trial.set_user_attr("late_per_run", [summarize(r[-min(len(r), LATE_TRIALS) :])["success"] for r in per_run])
    result = objective.value(values)
    if progress:
        print(f"sample {trial.number}: {trial.params} -> {result:.4f}", file=sys.stderr)
    return result


def _check_study(study: Any, base: ExperimentConfig, space: Sequence[Dimension], settings: TuneSettings, force: bool):
    """A study continues only with the configuration, space and objective it began with, and the same code."""
    identity = {
        "config": base.to_dict(),
        "space": [dataclasses.asdict(d) for d in space],
        "objective": settings.objective,
        "report_every": settings.report_every,
    }
    identity = json.loads(json.dumps(identity))  # the JSON form a study's attributes store (tuples as lists)
    stored = study.user_attrs.get("identity")
    if stored is None:
        study.set_user_attr("identity", identity)
        study.set_user_attr("source", source())
        return
    if stored != identity:
        raise ParameterError(
            f"study {settings.study_name!r} was begun with another configuration, space or objective: choose "
            "another --study-name or --out"
        )
    made_by = study.user_attrs.get("source", {}).get("sha256")
    if made_by != source()["sha256"] and not force:
        raise ParameterError(
            f"study {settings.study_name!r} holds samples made by other code (sources {str(made_by)[:12]}, this "
            f"code {source()['sha256'][:12]}): choose another --study-name, or --force to add to it anyway"
        )


def _toml(config: ExperimentConfig) -> str:
    """The configuration as a TOML file that ``minefield train --config`` reads (None values left out)."""
    import tomli_w

    data = config.to_dict()
    data.pop("resolved_params")
    data["env"] = {k: v for k, v in data["env"].items() if v is not None}
    data["params"] = {k: v for k, v in data["params"].items() if v is not None}
    if not data["rules"]:
        data.pop("rules")
    return "# the best parameters of a minefield tune study (seed group 0)\n" + tomli_w.dumps(data)


def _plots(optuna: Any, study: Any, folder: Path) -> None:
    """Optuna's optimisation history and parameter importances as PNG files (importances from
    ``IMPORTANCE_SAMPLES`` completed samples on)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib import pyplot
    from optuna.visualization import matplotlib as plots

    completed = len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,)))
    drawings = [("history.png", plots.plot_optimization_history)]
    if completed >= IMPORTANCE_SAMPLES:
        drawings.append(("importances.png", plots.plot_param_importances))
    for name, draw in drawings:
        try:
            axes = draw(study)
        except (ValueError, RuntimeError, ZeroDivisionError):
            continue  # too few completed samples, or a parameter that never varied
        figure = axes.figure
        figure.set_size_inches(7, 4.5)
        figure.tight_layout()
        path = folder / name
        tmp = path.with_name(f".{name}.tmp.png")
        figure.savefig(tmp, dpi=110)
        tmp.replace(path)
        pyplot.close(figure)


def _report(folder: Path, study: Any, best: Any, objective: Objective, summaries: dict, groups, settings) -> str:
    import optuna

    states = [t.state for t in study.trials]
    lines = [
        f"# Tuning study {settings.study_name}",
        "",
        f"{states.count(optuna.trial.TrialState.COMPLETE)} samples completed, "
        f"{states.count(optuna.trial.TrialState.PRUNED)} pruned; objective `{settings.objective}` on seed group 0.",
        "",
        f"Best sample {best.number}: objective {best.value:.4f}; "
        + ", ".join(f"`{k}` = {v!r}" for k, v in best.params.items()),
        "",
        "The best parameters (`tuned`, saved as `best.toml`) and the configuration tuning started from (`start`), "
        "on group 0 and the held-out groups:",
        "",
        *table(summaries, groups),
        "",
        *comparison(summaries, groups, folder),
        "",
    ]
    for name in ("history.png", "importances.png"):
        if (folder / name).exists():
            lines += [f"![{name[:-4]}]({name})", ""]
    text = "\n".join(lines)
    atomic_write_text(folder / "tune.md", text)
    write_index(folder)
    return text + f"\nwrote {folder / 'tune.md'} and {folder / 'best.toml'}"


def _optuna() -> Any:
    try:
        import optuna
    except ImportError:
        raise ParameterError("tuning needs Optuna: pip install 'td-falcon-minefield[tune]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    # the heartbeat (which fails the samples of a process that died) and the matplotlib plots are marked
    # experimental by Optuna; this package relies on them as they are in the pinned range
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna
