"""The ``minefield`` command: a thin layer over the library functions of ``physics_minefield``."""

from __future__ import annotations

import argparse
import ast
import sys
from collections.abc import Sequence
from pathlib import Path

from falcon_core import AgentFileError, ParameterError
from physics_minefield.lab.config import AGENTS, ENVS, ExperimentConfig, load_toml

#: command-line option -> (section, key) in the configuration
_ENV_OPTIONS = {
    "controller": "controller",
    "bearing": "bearing",
    "env": "kind",
    "size": "size",
    "mines": "n_mines",
    "max_steps": "max_steps",
    "reward": "reward_scheme",
    "sonar": "sonar_mode",
    "noise": "noise",
}
_PARAM_OPTIONS = (
    "preset",
    "alpha",
    "beta",
    "gamma",
    "rho",
    "learning_rate",
    "discount",
    "initial_q",
    "epsilon_start",
    "epsilon_decay",
    "epsilon_floor",
)


def _triple(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers like 0.25,0.2,0.5") from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: expected three numbers (state, action, reward)")
    return values  # type: ignore[return-value]


def _param(text: str) -> tuple[str, object]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE, for example verify_margin=0.25")
    try:
        parsed = ast.literal_eval(value)
    except (ValueError, SyntaxError):
        parsed = value
    return key.strip(), parsed


def _experiment_options(parser: argparse.ArgumentParser, agent: bool = True) -> None:
    group = parser.add_argument_group("experiment (override --config)")
    if agent:
        group.add_argument("--agent", choices=AGENTS, default=None, help="da, ae or bp (default da)")
    group.add_argument("--trials", type=int, default=None, help="trials a run (default 3000)")
    group.add_argument("--runs", type=int, default=None, help="independent runs (default 1)")
    group.add_argument("--seed", type=int, default=None, help="base seed (default 0)")
    group.add_argument("--block", type=int, default=None, help="trials a summary block (default 200)")
    group.add_argument("--config", metavar="FILE", help="TOML file with the same keys as config.json")
    env = parser.add_argument_group("environment")
    env.add_argument("--env", choices=ENVS, default=None, help="discrete (Minefield-v0) or continuous")
    env.add_argument("--size", type=int, default=None, help="cells a side (default 16)")
    env.add_argument("--mines", type=int, default=None, help="mines (default 10)")
    env.add_argument("--max-steps", type=int, default=None, help="decisions before a time-out (default 30)")
    env.add_argument("--reward", choices=("delayed", "immediate"), default=None)
    env.add_argument("--sonar", choices=("grid", "continuous"), default=None)
    env.add_argument("--noise", default=None, metavar="SPEC", help="e.g. sonar_gauss=0.5,bearing_flip=0.1")
    env.add_argument("--controller", choices=("steering", "moves"), default=None, help="continuous world only")
    env.add_argument("--bearing", choices=("octant", "fine", "continuous"), default=None, help="continuous world only")
    params = parser.add_argument_group("agent parameters")
    params.add_argument("--preset", default=None, help="paper, robust or reference (TD-FALCON)")
    for name in ("alpha", "beta", "gamma", "rho"):
        params.add_argument(f"--{name}", type=_triple, default=None, metavar="S,A,R")
    for name in ("learning_rate", "discount", "initial_q", "epsilon_start", "epsilon_decay", "epsilon_floor"):
        params.add_argument(f"--{name.replace('_', '-')}", dest=name, type=float, default=None)
    params.add_argument("--perfect-mismatch", action="store_true", default=None, help="reference-code switch")
    params.add_argument(
        "--param",
        type=_param,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any other agent parameter, e.g. verify_margin=0.25 (repeatable)",
    )


def _run_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, help="results folder")
    parser.add_argument("--workers", type=int, default=1, help="local processes for independent runs")
    parser.add_argument("--dask", metavar="ADDRESS", default=None, help="run on a Dask cluster (extra 'cluster')")
    parser.add_argument("--force", action="store_true", help="discard results of another configuration in --out")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def build_config(args: argparse.Namespace, defaults: dict | None = None) -> ExperimentConfig:
    """The configuration from built-in defaults, then ``--config``, then explicit options."""
    data: dict = dict(defaults or {})
    if getattr(args, "config", None):
        loaded = load_toml(args.config)
        data.update({k: v for k, v in loaded.items() if k not in ("env", "params")})
        data["env"] = {**data.get("env", {}), **loaded.get("env", {})}
        data["params"] = {**data.get("params", {}), **loaded.get("params", {})}
    for key in ("agent", "trials", "runs", "seed", "block"):
        if getattr(args, key, None) is not None:
            data[key] = getattr(args, key)
    env = dict(data.get("env", {}))
    for option, key in _ENV_OPTIONS.items():
        if getattr(args, option, None) is not None:
            env[key] = getattr(args, option)
    data["env"] = env
    params = dict(data.get("params", {}))
    for key in _PARAM_OPTIONS:
        if getattr(args, key, None) is not None:
            params[key] = getattr(args, key)
    if getattr(args, "perfect_mismatch", None):
        params["perfect_mismatch"] = True
    params.update(dict(getattr(args, "param", []) or []))
    data["params"] = params
    return ExperimentConfig.from_dict(data)


def _cmd_train(args: argparse.Namespace) -> None:
    from physics_minefield.lab.results import run_experiment

    config = build_config(args)
    summary = run_experiment(config, args.out, args.workers, args.dask, args.force, not args.quiet)
    late = summary["late"]
    print(
        f"{config.agent}: late success {late['success']['mean'] * 100:.1f}% "
        f"(runs {[round(s * 100, 1) for s in summary['late_success_per_run']]}), "
        f"nodes {late['nodes']['mean']:.0f}, {late['us_agent']['mean']:.0f} us/cycle (agent); "
        f"results in {args.out}"
    )


def _cmd_reproduce(args: argparse.Namespace) -> None:
    from physics_minefield.lab.studies.reproduce import AGENTS as LABELS
    from physics_minefield.lab.studies.reproduce import reproduce

    labels = tuple(LABELS) if args.agents is None else tuple(a.strip() for a in args.agents.split(","))
    config = build_config(args, {"runs": 10, "trials": 3000})
    print(reproduce(args.out, config, labels, args.workers, args.dask, args.force, not args.quiet))


def _cmd_ablation(args: argparse.Namespace) -> None:
    from physics_minefield.lab.studies.ablation import ablation

    config = build_config(args, {"runs": 10, "trials": 3000, "agent": "da"})
    print(ablation(args.out, config, None, args.workers, args.dask, args.force, not args.quiet))


def _cmd_sweep(args: argparse.Namespace) -> None:
    from physics_minefield.lab.studies.noise_sweep import noise_sweep

    try:
        levels = tuple(float(v) for v in args.levels.split(","))
    except ValueError:
        raise ParameterError(f"--levels {args.levels!r} is not allowed: expected numbers like 0,0.5,1") from None
    agents = tuple(a.strip() for a in args.agents.split(","))
    for a in agents:
        if a not in AGENTS:
            raise ParameterError(f"--agents {a!r} is not allowed: expected some of {', '.join(AGENTS)}")
    config = build_config(args, {"runs": 5, "trials": 3000})
    rows = noise_sweep(
        args.out,
        config,
        agents,
        args.noise_model,
        levels,
        args.protocol,
        args.test_episodes,
        args.workers,
        args.dask,
        args.force,
        not args.quiet,
    )
    print(f"{len(rows)} rows in {Path(args.out) / 'sweep.csv'}; plots sweep_success.png, sweep_nodes.png")


def _cmd_demo(args: argparse.Namespace) -> None:
    from physics_minefield.lab.demo import demo

    print(demo(args.out, args.trials, args.seed, args.episodes, not args.no_video, not args.quiet))


def _cmd_video(args: argparse.Namespace) -> None:
    from falcon_core import load_agent
    from physics_minefield.lab.factories import make_env
    from physics_minefield.lab.recording import VideoSettings, record_video
    from physics_minefield.lab.trials import run_trials

    grid = None
    if args.tile:
        try:
            grid = tuple(int(v) for v in args.tile.split(","))
        except ValueError:
            grid = ()
        if len(grid) != 2 or min(grid) < 1:
            raise ParameterError(f"--tile {args.tile!r} is not allowed: expected ROWS,COLS like 2,2")
    if args.px < 64 or args.px % 2:
        raise ParameterError(f"--px {args.px} is not allowed: expected an even number of pixels >= 64")
    settings = VideoSettings(fps=args.fps, size=args.px)
    from render.video import VideoWriter

    VideoWriter(args.out, args.fps).abort()  # checks extension and folder before any training
    config = build_config(
        argparse.Namespace(**{**vars(args), "agent": None}),
        {"agent": args.agent if args.agent in AGENTS else "da", "trials": args.train_trials},
    )
    env = make_env(config)
    if args.agent in AGENTS:
        from tqdm import tqdm

        with tqdm(
            total=config.trials, desc=f"training {args.agent}", unit="trial", disable=args.quiet, file=sys.stderr
        ) as bar:
            _, agent = run_trials(config, 0, progress=bar.update)
    else:
        agent = load_agent(args.agent)
    info = record_video(agent, env, args.out, args.episodes, config.seed, settings, grid, not args.quiet)
    print(f"wrote {info['path']}: {info['frames']} frames, outcomes {', '.join(info['outcomes'])}")


def _cmd_snapshot(args: argparse.Namespace) -> None:
    from physics_minefield.lab.factories import make_env
    from physics_minefield.lab.recording import snapshot

    config = build_config(args)
    print(f"wrote {snapshot(make_env(config), args.out, config.seed, args.px)}")


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``minefield`` command."""
    top = argparse.ArgumentParser(prog="minefield", description=__doc__)
    sub = top.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="train an agent for some runs; write trials, blocks, summary, agents")
    _experiment_options(p)
    _run_options(p)
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("reproduce", help="DA, AE and BP side by side: the paper's figures 3-5")
    _experiment_options(p, agent=False)
    _run_options(p)
    p.add_argument("--agents", default=None, help="comma-separated labels (default: DA robust,DA paper,AE,BP)")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("ablation", help="the DA switches one by one, with the same seeds")
    _experiment_options(p, agent=False)
    _run_options(p)
    p.set_defaults(func=_cmd_ablation)

    p = sub.add_parser("noise-sweep", help="success and nodes against a sensor-noise level")
    _experiment_options(p, agent=False)
    _run_options(p)
    p.add_argument("--agents", default="da,ae,bp")
    p.add_argument("--noise-model", "--model", dest="noise_model", default="sonar_gauss")
    p.add_argument("--levels", default="0,0.25,0.5,1,2")
    p.add_argument("--protocol", default="train-noisy", choices=("train-noisy", "train-clean-test-noisy"))
    p.add_argument("--test-episodes", type=int, default=500)
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("demo", help="train DA on the default field; print the curve; write plot and video")
    p.add_argument("--out", default="minefield-demo")
    p.add_argument("--trials", type=int, default=1500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--no-video", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("video", help="record greedy episodes of a trained or saved agent")
    _experiment_options(p, agent=False)
    p.add_argument("--agent", default="da", help="da, ae, bp, or PATH.npz of a saved agent")
    p.add_argument("--train-trials", type=int, default=1500)
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--out", required=True, help="FILE.mp4 (H.264), .webm or .avi")
    p.add_argument("--fps", type=int, default=30)
    p.add_argument("--px", type=int, default=512, help="pixels a side of one episode's frame")
    p.add_argument("--tile", default=None, metavar="ROWS,COLS")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_video)

    p = sub.add_parser("snapshot", help="draw a field to a PNG")
    _experiment_options(p)
    p.add_argument("--out", required=True, help="FILE.png")
    p.add_argument("--px", type=int, default=768, help="pixels a side")
    p.set_defaults(func=_cmd_snapshot)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; bad input prints one line and exits with code 2."""
    args = parser().parse_args(argv)
    for name in ("trials", "runs", "workers", "episodes", "train_trials", "test_episodes"):
        value = getattr(args, name, None)
        if value is not None and value < 1:
            print(
                f"minefield: error: --{name.replace('_', '-')} {value} is not allowed: expected an integer >= 1",
                file=sys.stderr,
            )
            return 2
    try:
        args.func(args)
    except (ParameterError, AgentFileError, ValueError, OSError) as error:
        print(f"minefield: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
