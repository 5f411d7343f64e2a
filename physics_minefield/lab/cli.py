"""The ``minefield`` command: its options generated from the typed fields of the configuration's dataclasses,
and each subcommand a function of its options beside the handler that calls one library function with them."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import re
import signal
import sys
import threading
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from falcon_core import AgentFileError, BPParameters, FalconParameters, ParameterError
from falcon_core.presets import PRESETS
from physics_minefield.errors import MinefieldError
from physics_minefield.lab.config import (
    AGENTS,
    DEEP_PARAMETERS,
    ExperimentConfig,
    load_rules_tables,
    load_toml,
    merged,
    size_unit,
)
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.experiments import ClusterError, Execution, StopRequested, raise_stop
from physics_minefield.lab.tune import TuneSettings
from render.errors import RenderError
from render.scene import frame_size_problem

#: the errors that mean "bad input": one line and exit code 2 (anything else keeps its traceback)
USER_ERRORS = (ParameterError, MinefieldError, AgentFileError, RenderError, OSError)
#: the commands that write a results folder of runs, which a rerun resumes
RESUMABLE = ("train", "reproduce", "ablation", "continuous", "noise-sweep", "tune", "rules-study")
DESCRIPTION = (
    "TD-FALCON with direct code access on a pymunk minefield: train agents, reproduce the paper's "
    "figures, run the ablation and noise studies, and record episode videos off-screen."
)


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (the usage is one --help away), and that reads a value
    starting with a minus and a digit as a value (``--reward-range -1,0``): no option of ours looks like one."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# ------------------------------------------------------------------------------- argument types
def boolean(text: str) -> bool:
    """An argument type: true or false."""
    if text.lower() not in ("true", "false"):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: expected true or false")
    return text.lower() == "true"


def integer(low: int) -> Callable[[str], int]:
    """An argument type: an integer >= ``low``."""

    def parse(text: str) -> int:
        """``text`` as an integer of at least the bound, or argparse's error naming the value and the bound."""
        try:
            value: int | None = int(text)
        except ValueError:
            value = None
        if value is None or value < low:
            raise argparse.ArgumentTypeError(f"{text!r} is not allowed: expected an integer >= {low}")
        return value

    return parse


positive, seed = integer(1), integer(0)


def folder(text: str) -> str:
    """An argument type: a folder's name (an empty one would write into the current folder unasked)."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed: expected a folder's name (use . for this folder)")
    return text


def pixels(text: str) -> int:
    """An argument type: pixels a side of a frame (an even number in the renderer's range)."""
    try:
        value: object = int(text)
    except ValueError:
        value = text
    problem = frame_size_problem(value)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return value  # type: ignore[return-value]


def triple(text: str) -> tuple[float, float, float]:
    """An argument type: three numbers, one per channel (state, action, reward)."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers like 0.25,0.2,0.5") from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers (state, action, reward)")
    return values  # type: ignore[return-value]


#: the most seed groups one command runs (every group is the whole experiment once more)
MAX_GROUPS = 10_000


def groups(text: str) -> tuple[int, ...]:
    """``N`` (groups 0 to N-1), or a list of groups and ranges such as ``1,2`` or ``3-3`` or ``1-3``; at most
    ``MAX_GROUPS`` groups."""
    bad = f"{text!r} is not allowed: expected N (groups 0..N-1), or groups and ranges like 1,2 or 3-3"
    many = f"{text!r} is not allowed: expected at most {MAX_GROUPS} seed groups (each runs the whole experiment)"
    if text.strip().isdigit():
        if int(text) < 1:  # N counts groups: 0 of them runs nothing
            raise argparse.ArgumentTypeError(
                f"{text!r} is not allowed: N counts groups (at least 1); group 0 alone is 1 or 0-0"
            )
        if int(text) > MAX_GROUPS:
            raise argparse.ArgumentTypeError(many)
        return tuple(range(int(text)))
    values: list[int] = []
    try:
        for part in text.split(","):
            low, _, high = part.partition("-")
            first, last = int(low), int(high or low)
            if last < first:
                raise argparse.ArgumentTypeError(f"{text!r} is not allowed: the range {part!r} runs downward")
            if len(values) + last - first + 1 > MAX_GROUPS:  # refused before the list is built
                raise argparse.ArgumentTypeError(many)
            values += range(first, last + 1)
    except ValueError:
        raise argparse.ArgumentTypeError(bad) from None
    if not values or min(values) < 0 or len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(bad)
    return tuple(values)


#: every agent parameter --param may set, with the type of its field (and the deep baselines' one)
PARAM_TYPES = {
    **{name: kind for cls in (BPParameters, FalconParameters) for name, kind in typing.get_type_hints(cls).items()},
    **DEEP_PARAMETERS,
}


def param(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` for a field of FalconParameters or BPParameters, VALUE read as that field's type."""
    key, sep, value = text.partition("=")
    key, value = key.strip(), value.strip()
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE, for example verify_margin=0.25")
    kind = PARAM_TYPES.get(key)
    if kind is None:
        raise argparse.ArgumentTypeError(f"unknown parameter {key!r}: expected one of {', '.join(sorted(PARAM_TYPES))}")
    word = value[1:-1] if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"" else value
    kinds = [k for k in typing.get_args(kind) or (kind,) if k is not type(None)]
    try:
        if len(kinds) < len(typing.get_args(kind)) and word.lower() == "none":
            return key, None
        if kinds[0] is bool and word.lower() in ("true", "false"):
            return key, word.lower() == "true"
        if kinds[0] in (int, float, str):
            return key, kinds[0](word)
        if kinds[0] is tuple:
            return key, tuple(float(v) for v in word.strip("()[] ").split(","))
        if kinds[0] is Any:
            return key, ast.literal_eval(value) if value[:1] in "([{0123456789" else word
    except (ValueError, SyntaxError):
        pass
    named = str(kind) if typing.get_args(kind) else kind.__name__
    raise argparse.ArgumentTypeError(f"{key}={value!r} is not allowed: expected a value of type {named}")


def env_arg(text: str) -> tuple[str, object]:
    """``KEY=VALUE``: an argument of the environment's constructor; VALUE read as a Python literal (a number,
    true/false, none, nan, inf, a list) where it is one, else as a word."""
    key, sep, value = text.partition("=")
    key, value = key.strip(), value.strip()
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE, for example current=0.3")
    lowered = value.lower()
    if lowered in ("true", "false", "none"):
        return key, None if lowered == "none" else lowered == "true"
    if lowered.lstrip("+-") in ("nan", "inf", "infinity"):  # numbers that are no Python literal
        return key, float(lowered)
    try:
        return key, ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return key, value


class EnvArgs(argparse.Action):
    """The action of ``--env-arg``: the (KEY, VALUE) pairs in their order, refusing a KEY given twice (the last
    would win unsaid)."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any, flag: Any = None):
        given = list(getattr(namespace, self.dest, None) or [])
        key, value = values
        before = [v for k, v in given if k == key]
        if before:
            parser.error(
                f"{flag} {key}={value!r} is not allowed: {key} is given already ({key}={before[0]!r}); expected "
                "each argument of the environment once"
            )
        setattr(namespace, self.dest, [*given, values])


# ------------------------------------------------------------------------------- options from typed fields
def field_type(f: dataclasses.Field, hint: Any) -> Callable[[str], object]:
    """The argument type of a field's option: its ``parse`` reader, else the one its type (``hint``) names:
    true/false for a bool, an integer (>= its ``low``), a number, a word; ``int | str`` a whole number, else
    the word, for the environment to check."""
    kinds = [k for k in typing.get_args(hint) or (hint,) if k is not type(None)]
    if f.metadata["parse"] or kinds == [int, str]:
        return f.metadata["parse"] or (lambda text: int(text) if text.strip().lstrip("-").isdigit() else text)
    if kinds == [int] and f.metadata["low"] is not None:
        return integer(f.metadata["low"])
    return boolean if kinds == [bool] else kinds[0]


def add_field_options(
    group: Any,
    cls: type,
    names: Sequence[str] | None = None,
    *,
    defaults: dict | None = None,
    unset: bool = True,
    none_means: str | None = None,
) -> None:
    """One option per field of ``cls`` made with ``option`` (or per one of ``names``, in their order), its help,
    flag and choices read from the field's metadata, its argument type from the field's type.

    With ``unset`` (the configuration's dataclasses), an option left out is None, so a TOML file or the
    command's own default (``defaults``, shown in the help) can fill it; otherwise the option's default is
    the field's, and a boolean field that defaults to True becomes a ``--no-...`` flag. ``none_means`` is
    printed as the default of a field whose default is None (nothing when it is None: the help says it).
    """
    hints, fields = typing.get_type_hints(cls), {f.name: f for f in dataclasses.fields(cls)}
    for f in [fields[n] for n in names] if names is not None else fields.values():
        if "help" not in f.metadata:
            continue
        name, value = (f.metadata["option"] or f.name).replace("_", "-"), (defaults or {}).get(f.name, f.default)
        shown = none_means if value is None else repr(value) if value == "" else value
        if not unset and value is True:
            group.add_argument(f"--no-{name}", dest=f.name, action="store_false", help=f"do not {f.metadata['help']}")
            continue
        kwargs: dict = {"dest": f.name, "help": f.metadata["help"] + ("" if shown is None else f" (default {shown})")}
        if not unset:
            kwargs["default"] = value
        if typing.get_origin(hints[f.name]) is tuple:  # a list of values: the option repeated
            kwargs.update(action="append", metavar="MODULE", help=f.metadata["help"])
        elif f.metadata["choices"]:
            kwargs["choices"] = f.metadata["choices"]
        else:
            kwargs.update(type=field_type(f, hints[f.name]), metavar=name.upper().replace("-", "_"))
        group.add_argument(f"--{name}", **kwargs)


# ------------------------------------------------------------------------------- option groups
#: agent parameters with an option of their own (any other through --param), with their help
FLOAT_PARAMS = {
    "learning_rate": "TD learning rate of the Q update",
    "discount": "TD discount of the next state's Q",
    "initial_q": "Q of a state and action nothing is known about",
    "epsilon_start": "first exploration rate",
    "epsilon_decay": "fall of the exploration rate per trial",
    "epsilon_floor": "lowest exploration rate",
}
CHANNEL_PARAMS = ("alpha", "beta", "gamma", "rho")
#: options that only shape the training of a fresh agent
TRAINING_OPTIONS = ("trials", "preset", *CHANNEL_PARAMS, *FLOAT_PARAMS, "param")
#: the world's own options: kept out of a study that sets the world itself
WORLD_FIELDS = ("kind", "sonar_mode", "controller")
#: the configuration's values an option of the experiment group gives
EXPERIMENT_KEYS = ("agent", "trials", "runs", "seed", "block", "evaluation_episodes")


def experiment_options(parser: argparse.ArgumentParser, defaults: dict, agent: bool) -> None:
    """What to run, how often and from which seeds (``defaults``: the command's own)."""
    group = parser.add_argument_group("experiment (values given here override --config)")
    first = ("agent", "trials", "runs", "seed", "block") if agent else ("trials", "runs", "seed", "block")
    add_field_options(group, ExperimentConfig, first, defaults=defaults)
    group.add_argument(
        "--seed-groups",
        type=groups,
        default=(0,),
        metavar="N|LIST",
        help="seed groups to run: N (groups 0..N-1), or groups and ranges like 1,2 or 3-3; group 0 is for "
        "choosing parameters, the others are held out (default 1: group 0 alone)",
    )
    add_field_options(group, ExperimentConfig, ("evaluation_episodes",))
    group.add_argument("--config", metavar="FILE", help="TOML file with the keys of config.json")


def env_options(
    parser: argparse.ArgumentParser, noise: bool = True, fields: bool = True, world: bool = True, mines: bool = True
) -> None:
    """The environment's options, generated from EnvConfig: all of them, or (``fields=False``) the world, its
    size and (unless ``mines=False``) its mines only; ``world=False`` leaves out the choice of world,
    ``noise=False`` the noise."""
    skip = ({"noise"} if not noise else set()) | (set(WORLD_FIELDS) if not world else set())
    if not fields:
        skip |= {f.name for f in dataclasses.fields(EnvConfig)} - {"kind", "size", *(("n_mines",) if mines else ())}
    group = parser.add_argument_group("environment")
    names = [f.name for f in dataclasses.fields(EnvConfig) if f.name not in skip]
    add_field_options(group, EnvConfig, names, none_means="the environment's own")
    if world:
        group.add_argument(
            "--env-arg",
            type=env_arg,
            action=EnvArgs,
            default=[],
            metavar="KEY=VALUE",
            help="an argument of the environment's own constructor, e.g. current=0.3 (repeatable; [env.kwargs] "
            "in a TOML file)",
        )


def agent_options(parser: argparse.ArgumentParser) -> None:
    """The preset, the per-channel parameters, the TD and exploration rates, and --param for any other."""
    params = parser.add_argument_group("agent parameters (TD-FALCON; --param for any other)")
    params.add_argument("--preset", choices=list(PRESETS), help="a named parameter set (default: by agent and world)")
    for name in CHANNEL_PARAMS:
        params.add_argument(f"--{name}", type=triple, metavar="S,A,R", help=f"{name} per channel")
    defaults = FalconParameters()
    for name, text in FLOAT_PARAMS.items():
        flag, value = f"--{name.replace('_', '-')}", getattr(defaults, name)
        params.add_argument(
            flag, dest=name, type=PARAM_TYPES[name], help=f"{text} (default {value:g}, or the preset's)"
        )
    params.add_argument(
        "--param",
        type=param,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any agent parameter, e.g. verify_margin=0.25 or terminal='bootstrap' (repeatable)",
    )


def run_options(parser: argparse.ArgumentParser) -> None:
    """Where results go and how the runs are executed."""
    group = parser.add_argument_group("execution")
    group.add_argument(
        "--out",
        type=folder,
        help="results folder (default runs/COMMAND-YYYYmmdd-HHMMSS, named when the command starts and printed "
        "at its end); a rerun resumes where it stopped only when it is given the same --out",
    )
    group.add_argument("--workers", type=positive, default=1, help="local processes for the runs (default 1)")
    group.add_argument("--dask", metavar="ADDRESS", help="run on a Dask scheduler (extra 'cluster')")
    group.add_argument("--force", action="store_true", help="discard results of another configuration in --out")
    group.add_argument("--quiet", action="store_true", help="no progress bars")


# ------------------------------------------------------------------------------- from options to a configuration
def _named(args: argparse.Namespace, names: Sequence[str]) -> dict:
    """The options among ``names`` that were given, by name."""
    return {name: getattr(args, name) for name in names if getattr(args, name, None) is not None}


def env_given(args: argparse.Namespace) -> dict:
    """The environment's values the command line gives (the ``env`` table of config.json; empty: none)."""
    env = _named(args, [f.name for f in dataclasses.fields(EnvConfig)])
    return {**env, "kwargs": dict(args.env_arg)} if getattr(args, "env_arg", None) else env


def given(args: argparse.Namespace) -> dict:
    """The configuration's values the command line gives (the keys of config.json; only the options given)."""
    params = {**_named(args, ("preset", *CHANNEL_PARAMS, *FLOAT_PARAMS)), **dict(getattr(args, "param", None) or [])}
    rules = {"rules": load_rules_tables(args.rules)} if getattr(args, "rules", None) else {}
    return {**_named(args, EXPERIMENT_KEYS), "env": env_given(args), "params": params, **rules}


def config_of(args: argparse.Namespace, defaults: dict, study: bool = False) -> ExperimentConfig:
    """The command's configuration: its ``defaults``, under ``--config``, under the options given. A study
    (``study``) sets the agents and their parameters itself, and refuses a file that sets them."""
    loaded = load_toml(args.config) if getattr(args, "config", None) else {}
    if study and ({"agent", "params"} & set(loaded)):
        raise ParameterError(
            f"--config {args.config}: this study sets the agents and their parameters itself; "
            "remove 'agent' and [params] from the file"
        )
    return merged(defaults, loaded, given(args))


def results_folder(args: argparse.Namespace) -> str:
    """The command's results folder: ``--out``, or when it is not given ``runs/COMMAND-YYYYmmdd-HHMMSS`` named
    now (``-2``, ``-3``, ... after it when a command of the same second made it), set on ``args`` so that a stop's
    message names it too; a rerun resumes only with the same --out."""
    if args.out is None:
        import time

        stem = f"runs/{args.command}-{time.strftime('%Y%m%d-%H%M%S')}"
        args.out = next(name for n in range(1, 10_000) if not Path(name := stem + (f"-{n}" if n > 1 else "")).exists())
    return args.out


def results_line(out: str) -> str:
    """The last line of a command that wrote a results folder: where its results are."""
    return f"results in {out} (open {Path(out) / 'index.html'})"


def execution(args: argparse.Namespace) -> Execution:
    """How the runs of a command are executed: workers, a Dask scheduler, force, progress bars."""
    return Execution(workers=args.workers, dask=args.dask, force=args.force, progress=not args.quiet)


def labels(text: str | None, known: Sequence[str], option: str) -> tuple[str, ...]:
    """The comma-separated labels of ``option``, each one of ``known`` (all of them when it is not given)."""
    if text is None:
        return tuple(known)
    chosen = tuple(a.strip() for a in text.split(","))
    for label in chosen:
        if label not in known:
            raise ParameterError(f"{option} {label!r} is not allowed: expected some of {', '.join(known)}")
    return chosen


# ------------------------------------------------------------------------------- subcommands
#: each subcommand: (name, summary, its options, its handler), in the order of --help
SUBCOMMANDS: list[tuple[str, str, Callable[[argparse.ArgumentParser], None], Callable]] = []


def subcommand(name: str, summary: str, options: Callable[[argparse.ArgumentParser], None]) -> Callable:
    """Register the decorated handler as the subcommand ``name``, whose options ``options`` adds."""

    def register(handler: Callable[[argparse.Namespace], None]) -> Callable[[argparse.Namespace], None]:
        SUBCOMMANDS.append((name, summary, options, handler))
        return handler

    return register


TRAIN = {"agent": "da", "trials": 3000, "runs": 1}
REPRODUCE = {"trials": 3000, "runs": 10}
ABLATION = {"agent": "da", "trials": 3000, "runs": 10}
SWEEP = {"trials": 3000, "runs": 5}
CONTINUOUS = {"trials": 3000, "runs": 5, "env": {"kind": "continuous"}}  # each arm sets its controller
VIDEO = {"agent": "da", "trials": 1500, "runs": 1}
TUNE = {"agent": "da", "trials": 3000, "runs": 5}


def _train_options(p: argparse.ArgumentParser) -> None:
    experiment_options(p, TRAIN, agent=True)
    env_options(p)
    agent_options(p)
    p.add_argument("--rules", metavar="FILE", help="start TD-FALCON from the [[rule]] tables of a TOML file")
    run_options(p)


@subcommand("train", "train one agent for some runs; write trials, blocks, summary and agents", _train_options)
def train(args: argparse.Namespace) -> None:
    """Train one agent for some runs on each seed group; print each group's late success."""
    from physics_minefield.lab.experiments import run_many
    from physics_minefield.lab.report import grouped, write_run_report

    config = config_of(args, TRAIN)
    experiments = grouped({config.agent: (config, Path(results_folder(args)))}, args.seed_groups)
    summaries = run_many(experiments, execution(args))
    unit = size_unit(config.agent)
    for summary, group, (ran, folder) in zip(summaries.values(), args.seed_groups, experiments.values()):
        late = summary["late"]
        greedy = summary["greedy"]["success"]["mean"]
        if summary["success_signal"]:
            measure = (
                f"late success {late['success']['mean'] * 100:.1f}% "
                f"(runs {[round(s * 100, 1) for s in summary['late_success_per_run']]}), "
                + ("" if greedy != greedy else f"greedy {greedy * 100:.1f}%, ")
            )
        else:  # a world that tells no success: its return, in its own units
            greedy_return = summary["greedy"]["return"]["mean"]
            measure = f"late return {late['return']['mean']:.4g}, " + (
                "" if greedy_return != greedy_return else f"greedy return {greedy_return:.4g}, "
            )
        print(
            f"{config.agent} (seed group {group}): "
            + measure
            + ("" if unit == "(no size)" else f"{unit} {late['nodes']['mean']:.0f}, ")
            + f"{late['us_agent']['mean']:.1f} us/step (agent)"
        )
        write_run_report(folder, ran)
    print(results_line(args.out))


def _study_options(defaults: dict, **environment: bool) -> Callable[[argparse.ArgumentParser], None]:
    """The options of a study: its experiment (its own defaults), its environment, its execution."""

    def options(p: argparse.ArgumentParser) -> None:
        experiment_options(p, defaults, agent=False)
        env_options(p, **environment)
        run_options(p)

    return options


def _reproduce_options(p: argparse.ArgumentParser) -> None:
    _study_options(REPRODUCE)(p)
    p.add_argument("--agents", help="comma-separated labels (default: DA robust,DA paper,AE,BP)")
    p.add_argument(
        "--baselines",
        action="store_true",
        help="add PPO, DQN and MaskablePPO (the 'baselines' extra) and the scripted rule, on the same seeds",
    )


@subcommand("reproduce", "DA (robust and paper), AE and BP side by side: the paper's figures 3-5", _reproduce_options)
def reproduce(args: argparse.Namespace) -> None:
    """The paper's comparison: DA (default and paper), AE and BP, and the baselines if asked."""
    from physics_minefield.lab.studies.reproduce import AGENTS as LABELS
    from physics_minefield.lab.studies.reproduce import BASELINE_LABELS, reproduce

    chosen = labels(args.agents, list(LABELS), "--agents") + (tuple(BASELINE_LABELS) if args.baselines else ())
    config = config_of(args, REPRODUCE, study=True)
    print(reproduce(results_folder(args), config, chosen, groups=args.seed_groups, execution=execution(args)))
    print(results_line(args.out))


@subcommand("ablation", "the switches of direct code access one by one, on the same seeds", _study_options(ABLATION))
def ablation(args: argparse.Namespace) -> None:
    """The switches of direct code access one by one, on the same seeds."""
    from physics_minefield.lab.studies.ablation import ablation

    config = config_of(args, ABLATION, study=True)
    print(ablation(results_folder(args), config, groups=args.seed_groups, execution=execution(args)))
    print(results_line(args.out))


def _continuous_options(p: argparse.ArgumentParser) -> None:
    _study_options(CONTINUOUS, world=False)(p)
    p.add_argument("--baselines", action="store_true", help="add PPO with the steering action and with the five moves")


@subcommand(
    "continuous",
    "continuous motion: DA steering, DA driving the five moves, the scripted rule and PPO, in the same physics",
    _continuous_options,
)
def continuous(args: argparse.Namespace) -> None:
    """The continuous world's study: DA steering and driving the five moves beside the rule and PPO."""
    from physics_minefield.lab.studies.continuous import continuous_study

    config = config_of(args, CONTINUOUS, study=True)
    out = results_folder(args)
    print(continuous_study(out, config, args.baselines, groups=args.seed_groups, execution=execution(args)))
    print(results_line(out))


def _sweep_options(p: argparse.ArgumentParser) -> None:
    _study_options(SWEEP, noise=False)(p)
    p.add_argument(
        "--agents",
        help="comma-separated: da, ae, bp, da:PRESET such as da:noisy, or a baseline (default da,ae,bp)",
    )
    p.add_argument(
        "--baselines",
        action="store_true",
        help="add PPO (Stable-Baselines3 defaults, the 'baselines' extra) on the same fields and episode budget",
    )
    p.add_argument("--noise-model", default="sonar_gauss", help="the noise model swept (default sonar_gauss)")
    p.add_argument("--levels", default="0,0.25,0.5,1,2", help="its levels (default 0,0.25,0.5,1,2)")
    p.add_argument(
        "--protocol",
        default="train-noisy",
        choices=("train-noisy", "train-clean-test-noisy"),
        help="learn under the noise, or learn clean and test noisy (default train-noisy)",
    )
    p.add_argument(
        "--test-episodes",
        type=positive,
        help="train-clean-test-noisy only: greedy noisy test episodes per run and level (default 500); under "
        "train-noisy the trained agents are evaluated on --evaluation-episodes",
    )


@subcommand("noise-sweep", "success and nodes against the level of one sensor-noise model", _sweep_options)
def sweep(args: argparse.Namespace) -> None:
    """Success and nodes against the level of one sensor-noise model."""
    from physics_minefield.lab.studies.noise_sweep import noise_sweep

    try:
        levels = tuple(float(v) for v in args.levels.split(","))
    except ValueError:
        raise ParameterError(f"--levels {args.levels!r} is not allowed: expected numbers like 0,0.5,1") from None
    agents = AGENTS if args.agents is None else tuple(a.strip() for a in args.agents.split(","))
    if args.baselines and "ppo" not in agents:
        agents += ("ppo",)
    defaults = SWEEP
    if args.sonar_filter not in (None, 1):  # the filter acts on the swept model; its clean base: that model at 0
        defaults = {**SWEEP, "env": {"noise": f"{args.noise_model}=0"}}
    rows = noise_sweep(
        results_folder(args),
        config_of(args, defaults, study=True),
        agents=agents,
        model=args.noise_model,
        levels=levels,
        protocol=args.protocol,
        test_episodes=args.test_episodes,
        groups=args.seed_groups,
        execution=execution(args),
    )
    print(f"{len(rows)} rows in {Path(args.out) / 'sweep.csv'}; plots sweep_success.png, sweep_nodes.png")


def _tune_options(p: argparse.ArgumentParser) -> None:
    experiment_options(p, TUNE, agent=True)
    env_options(p)
    agent_options(p)
    run_options(p)
    p.add_argument(
        "--space",
        action="append",
        default=[],
        metavar="NAME=LOW:HIGH[:log]|NAME=A,B,C",
        help="a tuned parameter: an agent parameter, one channel like beta[0], env.FIELD, or env.kwargs.NAME "
        "(the environment's own argument) (repeatable)",
    )
    p.add_argument(
        "--space-file", metavar="FILE", help="a TOML [space] table of name = {low, high[, log]} or {choices}"
    )
    add_field_options(p.add_argument_group("search"), TuneSettings, unset=False)


@subcommand(
    "tune", "choose parameters with Optuna on seed group 0, then run the best on held-out groups", _tune_options
)
def tune(args: argparse.Namespace) -> None:
    """Choose parameters with Optuna on seed group 0, then measure the best on held-out groups."""
    from physics_minefield.lab.tune import parse_dimension, space_from_toml, tune

    space = [parse_dimension(text) for text in args.space]
    if args.space_file:
        space += space_from_toml(args.space_file)
    settings = TuneSettings(**{f.name: getattr(args, f.name) for f in dataclasses.fields(TuneSettings)})
    held_out = tuple(g for g in args.seed_groups if g != 0) or (1, 2)
    print(tune(results_folder(args), config_of(args, TUNE), space, settings, held_out, execution(args)))


def _demo_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=folder, default="minefield-demo", help="output folder (default minefield-demo)")
    p.add_argument("--trials", type=positive, default=1500, help="training trials (default 1500)")
    p.add_argument("--seed", type=seed, default=0, help="seed of the run (default 0)")
    p.add_argument("--episodes", type=positive, help="greedy episodes in the video (default 4; not with --no-video)")
    p.add_argument("--no-video", action="store_true", help="skip the video")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


@subcommand("demo", "the main job: train DA on the paper's field, print its curve, write plot and video", _demo_options)
def demo(args: argparse.Namespace) -> None:
    """The main job: train DA on the paper's field, print its curve, write its plot and video."""
    from physics_minefield.lab.demo import demo

    if args.no_video and args.episodes is not None:
        raise ParameterError(
            f"--episodes {args.episodes} has no effect with --no-video: no video is recorded; leave out one of them"
        )
    episodes = {} if args.episodes is None else {"episodes": args.episodes}  # else the library's default
    print(demo(args.out, args.trials, args.seed, **episodes, video=not args.no_video, progress=not args.quiet))


def _video_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--agent",
        help="da, ae, bp (trained first), or PATH.npz of a saved agent, recorded in the world it was trained in "
        "unless environment options are given (default da; not with --compare)",
    )
    p.add_argument("--trials", type=positive, help="training trials of a fresh agent (default 1500)")
    p.add_argument("--seed", type=seed, help="seed of training and of the recorded fields (default 0)")
    p.add_argument("--episodes", type=positive, default=5, help="episodes recorded (default 5)")
    p.add_argument("--out", required=True, help="FILE.mp4 (H.264), .webm (VP8) or .avi (MJPG)")
    p.add_argument("--fps", type=int, default=30, help="frames per second (default 30)")
    p.add_argument("--px", type=pixels, default=512, help="pixels a side of one episode's frame, 64-4096 (default 512)")
    p.add_argument("--tile", metavar="ROWS,COLS", help="several episodes side by side")
    p.add_argument(
        "--compare",
        metavar="AGENTS",
        help="agents trained fresh and recorded side by side on the same fields, e.g. da,ae (not with --agent)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    env_options(p)
    agent_options(p)


@subcommand("video", "record greedy episodes of a freshly trained or a saved agent", _video_options)
def video(args: argparse.Namespace) -> None:
    """Record greedy episodes of a freshly trained or a saved agent, or of several side by side."""
    from physics_minefield.lab.recording import VideoSettings, record_comparison, record_video, trained_or_loaded
    from render.video import VideoWriter

    if args.compare is not None:
        if not args.compare.strip():
            raise ParameterError(
                f"--compare {args.compare!r} is not allowed: expected the agents to compare, some of "
                f"{', '.join(AGENTS)} such as da,ae"
            )
        if args.agent is not None:
            raise ParameterError(
                f"--agent {args.agent} has no effect with --compare {args.compare}: the compared agents are the ones "
                "--compare names, each trained fresh; leave out --agent, or record the saved agent without --compare"
            )
    grid = None
    if args.tile:
        try:
            grid = tuple(int(v) for v in args.tile.split(","))
        except ValueError:
            grid = ()
        if len(grid) != 2 or min(grid) < 1:
            raise ParameterError(f"--tile {args.tile!r} is not allowed: expected ROWS,COLS like 2,2")
    if grid is not None and args.compare:
        raise ParameterError(
            f"--tile {args.tile} has no effect with --compare: the compared agents stand side by side, one episode "
            "each at a time; leave out --tile"
        )
    settings = VideoSettings(fps=args.fps, size=args.px)
    VideoWriter(args.out, args.fps).abort()  # checks extension and folder before any training
    if args.compare:
        kinds = labels(args.compare, AGENTS, "--compare")
        twice = sorted({kind for kind in kinds if kinds.count(kind) > 1})
        if twice:
            raise ParameterError(f"--compare {args.compare!r} names {twice[0]} twice: expected each agent once")
        config = config_of(argparse.Namespace(**{**vars(args), "agent": None}), VIDEO)
        agents = {
            kind.upper(): trained_or_loaded(kind, config.replace(agent=kind), not args.quiet)[0] for kind in kinds
        }
        info = record_comparison(agents, config, args.out, args.episodes, config.seed, settings, not args.quiet)
        summary = "; ".join(f"{label} {', '.join(o)}" for label, o in info["outcomes"].items())
        print(f"wrote {info['path']}: {info['frames']} frames; outcomes {summary}")
        return
    spec = VIDEO["agent"] if args.agent is None else args.agent
    saved = spec not in AGENTS
    if saved and Path(spec).is_file():  # a saved agent is not trained again: training options change nothing
        given_options = [
            f"--{k.replace('_', '-')}" for k in TRAINING_OPTIONS if getattr(args, k, None) not in (None, [])
        ]
        if given_options:
            raise ParameterError(
                f"{given_options[0]} has no effect with a saved agent (--agent {spec}): it is not trained again; "
                "leave it out, or give --agent da, ae or bp to train a fresh one"
            )
    kind = "da" if saved else spec  # a saved agent: the configuration only sets the world
    config = config_of(argparse.Namespace(**{**vars(args), "agent": None}), {**VIDEO, "agent": kind})
    agent, env = trained_or_loaded(spec, config, not args.quiet, recorded_world=saved and not env_given(args))
    info = record_video(agent, env, args.out, args.episodes, config.seed, settings, grid, not args.quiet)
    print(f"wrote {info['path']}: {info['frames']} frames, outcomes {', '.join(info['outcomes'])}")


def _rules_study_options(p: argparse.ArgumentParser) -> None:
    _study_options(REPRODUCE)(p)
    p.add_argument("--rules", required=True, metavar="FILE", help="the [[rule]] tables to start from")
    p.add_argument(
        "--start-epsilon",
        type=float,
        default=0.1,
        help="the first exploration rate of the arms that start from rules (default 0.1)",
    )
    p.add_argument(
        "--transfer",
        action="store_true",
        help="also carry the DA agents' rules to a 24 x 24 field with 20 mines and to the continuous world's "
        "five moves, against agents that start there from scratch",
    )


@subcommand(
    "rules-study",
    "the default DA with and without a rules file, and the rules round trip",
    _rules_study_options,
)
def rules_study(args: argparse.Namespace) -> None:
    """The default DA with and without a rules file, and the rules' round trip."""
    from physics_minefield.lab.studies.rules import rules_study

    config = config_of(args, REPRODUCE, study=True)
    out = results_folder(args)
    print(
        rules_study(
            out,
            config.replace(rules=()),
            config.rules,
            start_epsilon=args.start_epsilon,
            transfer=args.transfer,
            groups=args.seed_groups,
            execution=execution(args),
        )
    )
    print(results_line(out))


def _explain_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("agent_file", metavar="AGENT.npz", help="a saved TD-FALCON agent")
    p.add_argument("--out", type=folder, default="explain", help="output folder (default explain)")
    env_options(p, fields=False, mines=False)  # a rule's thresholds depend on the world and its size only


@subcommand(
    "explain", "read a saved TD-FALCON agent as rules: rules.md, rules.png, the ten most used", _explain_options
)
def explain(args: argparse.Namespace) -> None:
    """Read a saved TD-FALCON agent as rules."""
    from physics_minefield.lab.report import explain

    print(explain(args.agent_file, args.out, config_of(args, TRAIN) if env_given(args) else None))


def _report_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("folder", metavar="DIR", help="a results folder (of any command)")


@subcommand("report", "write index.html: a folder's reports, figures and videos as one page", _report_options)
def report(args: argparse.Namespace) -> None:
    """Write a results folder's index.html."""
    from physics_minefield.lab.report import write_index, write_run_report

    if not Path(args.folder).is_dir():
        raise ParameterError(f"folder={args.folder!r} is not allowed: expected a results folder that exists")
    if (Path(args.folder) / "summary.json").is_file():  # a train folder: its report is made from its results
        print(f"wrote {write_run_report(args.folder)}")
    else:
        print(f"wrote {write_index(args.folder)}")


def _env_args_options(p: argparse.ArgumentParser) -> None:
    experiment_options(p, TRAIN, agent=True)
    env_options(p)
    agent_options(p)


@subcommand(
    "env-args",
    "print a world's arguments and the values that would run, its spaces, how the agents read it, the agent",
    _env_args_options,
)
def env_args(args: argparse.Namespace) -> None:
    """Print what would run in a world: its arguments and their values, spaces, maps and the agent."""
    config = config_of(args, TRAIN)
    lines = [*config.env.description(), f"agent {config.agent}, with the parameters it would run with:"]
    print("\n".join(lines + [f"    {key} = {value!r}" for key, value in config.resolved.items()]))


def _snapshot_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, help="FILE.png (its folder must exist)")
    p.add_argument("--px", type=pixels, default=768, help="pixels a side, 64-4096 (default 768)")
    p.add_argument("--seed", type=seed, help="seed of the field (default 0)")
    env_options(p, fields=False)


@subcommand("snapshot", "draw a freshly drawn field to a PNG", _snapshot_options)
def snapshot(args: argparse.Namespace) -> None:
    """Draw a freshly drawn field to a PNG."""
    from physics_minefield.lab.recording import snapshot

    config = config_of(args, TRAIN)
    print(f"wrote {snapshot(config.env.environment(), args.out, config.seed, args.px)}")


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``minefield`` command."""
    from falcon_core import __version__

    top = OneLineParser(prog="minefield", description=DESCRIPTION)
    top.add_argument("--version", action="version", version=f"minefield {__version__}")
    top.add_argument(
        "--traceback",
        action="store_true",
        help="print the whole traceback of an error instead of its one line; an option of the minefield command, "
        "given before the subcommand (minefield --traceback train ...); MINEFIELD_TRACEBACK=1 does the same",
    )
    sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser)
    for name, summary, options, handler in SUBCOMMANDS:
        p = sub.add_parser(name, help=summary, description=summary)
        p.set_defaults(func=handler)
        options(p)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command: bad input, a user's world that raises included, prints one line and exits 2 (the whole
    traceback with --traceback or MINEFIELD_TRACEBACK=1); Ctrl-C exits 130 and SIGTERM 143, with one line
    whenever the signal comes."""
    import os
    import traceback

    args = parser().parse_args(argv)
    whole = args.traceback or os.environ.get("MINEFIELD_TRACEBACK", "").strip() not in ("", "0")
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, raise_stop) if main_thread else None
    try:
        try:
            args.func(args)
        finally:
            if main_thread:  # a SIGTERM up to here stops the command; a later one adds nothing to its end
                signal.signal(signal.SIGTERM, signal.SIG_IGN)
    except USER_ERRORS as error:
        if whole:
            print(getattr(error, "traceback_text", "") or traceback.format_exc(), end="", file=sys.stderr)
        else:
            print(f"minefield: error: {error}", file=sys.stderr)
        return 2
    except ClusterError as error:
        print(f"minefield: error: {error}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, StopRequested) as stop:
        if args.command in RESUMABLE:
            where = f" in {args.out}" if getattr(args, "out", None) else ""
            again = f" with --out {args.out}" if getattr(args, "out", None) else ""
            text = f"the runs that had finished are kept{where}; run the same command{again} again to resume"
        else:
            text = f"{args.out} was not written (nothing half-made is left)" if getattr(args, "out", None) else ""
        print(f"minefield: stopped{'; ' + text if text else ''}", file=sys.stderr)
        return 143 if isinstance(stop, StopRequested) else 130
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)
    return 0


if __name__ == "__main__":
    sys.exit(main())
