"""How the ``minefield`` command is made from the lab's dataclasses: fields that carry their option's help,
the argument types that parse options, and the option groups the commands share."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import math
import re
from collections.abc import Callable, Iterable
from typing import Any

from falcon_core import BPParameters, FalconParameters, ParameterError
from falcon_core.parameters import reward_range_pair
from falcon_core.presets import PRESETS
from physics_minefield.lab.config import AGENTS, BASELINES, DEEP_PARAMETERS, EXPERIMENT_DEFAULTS, EnvConfig
from render.scene import frame_size_problem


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
        try:
            value = int(text)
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
        if int(text) < 1:
            raise argparse.ArgumentTypeError(bad)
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


#: every agent parameter --param may set, with the type its field is annotated with (and the deep baselines' one)
PARAM_TYPES = {
    **{f.name: str(f.type) for cls in (BPParameters, FalconParameters) for f in dataclasses.fields(cls)},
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
    optional, base = "None" in kind, kind.replace("| None", "").strip()
    try:
        if optional and word.lower() == "none":
            return key, None
        if base == "bool" and word.lower() in ("true", "false"):
            return key, word.lower() == "true"
        if base in ("int", "float", "str"):
            return key, {"int": int, "float": float, "str": str}[base](word)
        if base == "tuple":
            return key, tuple(float(v) for v in word.strip("()[] ").split(","))
        if base == "Any":
            return key, ast.literal_eval(value) if value[:1] in "([{0123456789" else word
    except (ValueError, SyntaxError):
        pass
    raise argparse.ArgumentTypeError(f"{key}={value!r} is not allowed: expected a value of type {kind}")


def env_arg(text: str) -> tuple[str, object]:
    """``KEY=VALUE``: an argument of the environment's constructor; VALUE read as a Python literal (a number,
    true/false, none, nan, inf, a list) where it is one, else as a word."""
    key, sep, value = text.partition("=")
    key, value = key.strip(), value.strip()
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE, for example current=0.3")
    lowered = value.lower()
    if lowered in ("true", "false"):
        return key, lowered == "true"
    if lowered == "none":
        return key, None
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


# ------------------------------------------------------------------------------- options from fields
def pair(text: str) -> tuple[float, float]:
    """An argument type: ``LO,HI``, two numbers with LO < HI (a range of rewards), checked as the agent checks it."""
    try:
        return reward_range_pair("--reward-range", text.split(","))
    except ParameterError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not allowed: expected LO,HI, two finite numbers with LO < HI, e.g. -1,0"
        ) from None


def bounds(text: str) -> list:
    """An argument type: ``LO:HI`` (every unbounded observation entry), or ``LO:HI,LO:HI,...`` (one an entry)."""
    bad = f"{text!r} is not allowed: expected LO:HI, or LO:HI,LO:HI,... one an entry, each LO < HI"
    try:
        pairs = [tuple(float(v) for v in part.split(":")) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(bad) from None
    if any(len(p) != 2 or not (math.isfinite(p[0]) and math.isfinite(p[1]) and p[0] < p[1]) for p in pairs):
        raise argparse.ArgumentTypeError(bad)
    return [list(p) for p in pairs]


#: the argument types a field names in its ``parse`` metadata
PARSERS = {"pair": pair, "bounds": bounds}


def field_type(f: dataclasses.Field) -> Callable[[str], object]:
    """The argument type of a generated option: the one its ``parse`` metadata names, else read from the field's
    annotation (``int | str``: a whole number, else the word, for the environment to check)."""
    if f.metadata.get("parse"):
        return PARSERS[f.metadata["parse"]]
    kind = str(f.type)
    if "bool" in kind:
        return boolean
    if kind == "int | str":
        return lambda text: int(text) if text.strip().lstrip("-").isdigit() else text
    return int if "int" in kind else float if "float" in kind else str


def add_field_options(
    group: Any, cls: type, skip: Iterable[str] = (), *, unset: bool = True, none_means: str | None = None
) -> None:
    """One option per field of ``cls`` made with ``config.option``, its help and default read from the field.

    With ``unset`` (the configuration's dataclasses), an option left out is None, so a TOML file or the
    command's own default can fill it; otherwise the option's default is the field's. A boolean field
    that defaults to True becomes a ``--no-...`` flag; ``none_means`` is printed as the default of a
    field whose default is None (nothing when it is None: the field's help says it).
    """
    for f in dataclasses.fields(cls):
        if f.name in skip or "help" not in f.metadata:
            continue
        name = (f.metadata["option"] or f.name).replace("_", "-")
        default = none_means if f.default is None else repr(f.default) if f.default == "" else f.default
        if not unset and f.default is True:
            group.add_argument(f"--no-{name}", dest=f.name, action="store_false", help=f"do not {f.metadata['help']}")
            continue
        text = f.metadata["help"] if default is None else f"{f.metadata['help']} (default {default})"
        kwargs: dict = {"dest": f.name, "help": text}
        if not unset:
            kwargs["default"] = f.default
        if f.metadata.get("parse") == "modules":
            kwargs.update(action="append", metavar="MODULE")
            kwargs["help"] = f.metadata["help"]
        elif f.metadata["choices"]:
            kwargs["choices"] = f.metadata["choices"]
        else:
            kwargs.update(type=field_type(f), metavar=name.upper().replace("-", "_"))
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


def experiment_options(parser: argparse.ArgumentParser, defaults: dict, agent: bool) -> None:
    """What to run, how often and from which seeds (``defaults``: the command's own)."""
    group = parser.add_argument_group("experiment (values given here override --config)")
    if agent:
        group.add_argument(
            "--agent",
            choices=AGENTS + BASELINES,
            help="da, ae or bp; or a baseline: ppo, dqn, maskable-ppo, recurrent-ppo (an LSTM policy), scripted "
            f"(default {defaults['agent']})",
        )
    group.add_argument("--trials", type=positive, help=f"trials a run (default {defaults['trials']})")
    group.add_argument("--runs", type=positive, help=f"independent runs (default {defaults['runs']})")
    base = EXPERIMENT_DEFAULTS
    group.add_argument(
        "--seed", type=seed, help=f"base seed; run r draws its seeds from (seed, r) (default {base['seed']})"
    )
    group.add_argument("--block", type=positive, help=f"trials a summary block (default {base['block']})")
    group.add_argument(
        "--seed-groups",
        type=groups,
        default=(0,),
        metavar="N|LIST",
        help="seed groups to run: N (groups 0..N-1), or groups and ranges like 1,2 or 3-3; group 0 is for "
        "choosing parameters, the others are held out (default 1: group 0 alone)",
    )
    group.add_argument(
        "--evaluation-episodes",
        type=int,
        help=f"greedy episodes on fresh fields after training, 0 for none (default {base['evaluation_episodes']})",
    )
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
    add_field_options(group, EnvConfig, skip, none_means="the environment's own")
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
        params.add_argument(flag, dest=name, type=float, help=f"{text} (default {value:g}, or the preset's)")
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
