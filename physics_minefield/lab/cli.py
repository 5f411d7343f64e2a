"""The minefield command: each subcommand calls one library function of the lab with the same arguments."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Callable, Sequence

from falcon_core import AgentFileError, ParameterError
from physics_minefield.errors import MinefieldError
from physics_minefield.lab import commands as run
from physics_minefield.lab.commands import ABLATION, CONTINUOUS, REPRODUCE, SWEEP, TRAIN, TUNE
from physics_minefield.lab.executors import ClusterError, StopRequested, raise_stop
from physics_minefield.lab.options import (
    OneLineParser,
    add_field_options,
    agent_options,
    env_options,
    experiment_options,
    folder,
    pixels,
    positive,
    run_options,
    seed,
)
from physics_minefield.lab.tune import TuneSettings
from render.errors import RenderError

#: the errors that mean "bad input": one line and exit code 2 (anything else keeps its traceback)
USER_ERRORS = (ParameterError, MinefieldError, AgentFileError, RenderError, OSError)
#: the commands that write a results folder of runs, which a rerun resumes
RESUMABLE = ("train", "reproduce", "ablation", "continuous", "noise-sweep", "tune", "rules-study")
DESCRIPTION = (
    "TD-FALCON with direct code access on a pymunk minefield: train agents, reproduce the paper's "
    "figures, run the ablation and noise studies, and record episode videos off-screen."
)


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

    def command(name: str, summary: str, func: Callable) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=summary, description=summary)
        p.set_defaults(func=func)
        return p

    p = command("train", "train one agent for some runs; write trials, blocks, summary and agents", run.train)
    experiment_options(p, TRAIN, agent=True)
    env_options(p)
    agent_options(p)
    p.add_argument("--rules", metavar="FILE", help="start TD-FALCON from the [[rule]] tables of a TOML file")
    run_options(p)

    p = command("reproduce", "DA (robust and paper), AE and BP side by side: the paper's figures 3-5", run.reproduce)
    experiment_options(p, REPRODUCE, agent=False)
    env_options(p)
    run_options(p)
    p.add_argument("--agents", help="comma-separated labels (default: DA robust,DA paper,AE,BP)")
    p.add_argument(
        "--baselines",
        action="store_true",
        help="add PPO, DQN and MaskablePPO (the 'baselines' extra) and the scripted rule, on the same seeds",
    )

    p = command("ablation", "the switches of direct code access one by one, on the same seeds", run.ablation)
    experiment_options(p, ABLATION, agent=False)
    env_options(p)
    run_options(p)

    p = command(
        "continuous",
        "continuous motion: DA steering, DA driving the five moves, the scripted rule and PPO, in the same physics",
        run.continuous,
    )
    experiment_options(p, CONTINUOUS, agent=False)
    env_options(p, world=False)
    run_options(p)
    p.add_argument("--baselines", action="store_true", help="add PPO with the steering action and with the five moves")

    p = command("noise-sweep", "success and nodes against the level of one sensor-noise model", run.sweep)
    experiment_options(p, SWEEP, agent=False)
    env_options(p, noise=False)
    run_options(p)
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

    p = command(
        "tune",
        "choose parameters with Optuna on seed group 0, then run the best on held-out groups",
        run.tune,
    )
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

    p = command("demo", "the main job: train DA on the paper's field, print its curve, write plot and video", run.demo)
    p.add_argument("--out", type=folder, default="minefield-demo", help="output folder (default minefield-demo)")
    p.add_argument("--trials", type=positive, default=1500, help="training trials (default 1500)")
    p.add_argument("--seed", type=seed, default=0, help="seed of the run (default 0)")
    p.add_argument("--episodes", type=positive, help="greedy episodes in the video (default 4; not with --no-video)")
    p.add_argument("--no-video", action="store_true", help="skip the video")
    p.add_argument("--quiet", action="store_true", help="no progress bars")

    p = command("video", "record greedy episodes of a freshly trained or a saved agent", run.video)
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

    p = command(
        "rules-study", "the default DA with and without a rules file, and the rules round trip", run.rules_study
    )
    experiment_options(p, REPRODUCE, agent=False)
    env_options(p)
    run_options(p)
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

    p = command("explain", "read a saved TD-FALCON agent as rules: rules.md, rules.png, the ten most used", run.explain)
    p.add_argument("agent_file", metavar="AGENT.npz", help="a saved TD-FALCON agent")
    p.add_argument("--out", type=folder, default="explain", help="output folder (default explain)")
    env_options(p, fields=False, mines=False)  # a rule's thresholds depend on the world and its size only

    p = command("report", "write index.html: a folder's reports, figures and videos as one page", run.report)
    p.add_argument("folder", metavar="DIR", help="a results folder (of any command)")

    p = command(
        "env-args",
        "print a world's arguments and the values that would run, its spaces, how the agents read it, the agent",
        run.env_args,
    )
    experiment_options(p, TRAIN, agent=True)
    env_options(p)
    agent_options(p)

    p = command("snapshot", "draw a freshly drawn field to a PNG", run.snapshot)
    p.add_argument("--out", required=True, help="FILE.png (its folder must exist)")
    p.add_argument("--px", type=pixels, default=768, help="pixels a side, 64-4096 (default 768)")
    p.add_argument("--seed", type=seed, help="seed of the field (default 0)")
    env_options(p, fields=False)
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
