"""The ``minefield`` command's subcommands: each turns its parsed options into a configuration and calls one
library function of the lab with it."""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from pathlib import Path

from falcon_core import ParameterError
from physics_minefield.lab.config import AGENTS, EnvConfig, ExperimentConfig, load_rules_tables, load_toml, size_unit
from physics_minefield.lab.executors import Execution
from physics_minefield.lab.options import CHANNEL_PARAMS, FLOAT_PARAMS, TRAINING_OPTIONS

#: the environment's fields, each an option whose value build_config reads
_ENV_FIELDS = dataclasses.fields(EnvConfig)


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


def build_config(args: argparse.Namespace, defaults: dict, study: bool = False) -> ExperimentConfig:
    """The configuration from the command's defaults, then ``--config``, then explicit options."""
    keys = ("agent", "trials", "runs", "seed", "block", "evaluation_episodes")
    data: dict = {k: v for k, v in defaults.items() if k in (*keys, "env")}
    if getattr(args, "config", None):
        loaded = load_toml(args.config)
        if study and ({"agent", "params"} & set(loaded)):
            raise ParameterError(
                f"--config {args.config}: this study sets the agents and their parameters itself; "
                "remove 'agent' and [params] from the file"
            )
        data.update({k: v for k, v in loaded.items() if k not in ("env", "params")})
        env = loaded.get("env", {})
        data["env"] = {**defaults.get("env", {}), **env} if isinstance(env, dict) else env
        data["params"] = loaded.get("params", {})
    for key in keys:
        if getattr(args, key, None) is not None:
            data[key] = getattr(args, key)
    if not isinstance(data.get("env", {}), dict) or not isinstance(data.get("params", {}), dict):
        return ExperimentConfig.from_dict(data)  # refuses a non-table env or params with its own message
    env = dict(data.get("env", {}))
    for f in _ENV_FIELDS:
        if getattr(args, f.name, None) is not None:
            env[f.name] = getattr(args, f.name)
    if getattr(args, "env_arg", None):
        kwargs = env.get("kwargs", {})
        env["kwargs"] = {**(kwargs if isinstance(kwargs, dict) else {}), **dict(args.env_arg)}
    data["env"] = env
    params = dict(data.get("params", {}))
    for key in ("preset", *CHANNEL_PARAMS, *FLOAT_PARAMS):
        if getattr(args, key, None) is not None:
            params[key] = getattr(args, key)
    params.update(dict(getattr(args, "param", []) or []))
    data["params"] = params
    if getattr(args, "rules", None):
        data["rules"] = load_rules_tables(args.rules)
    return ExperimentConfig.from_dict(data)


# ------------------------------------------------------------------------------- commands
TRAIN = {"agent": "da", "trials": 3000, "runs": 1}
REPRODUCE = {"trials": 3000, "runs": 10}
ABLATION = {"agent": "da", "trials": 3000, "runs": 10}
SWEEP = {"trials": 3000, "runs": 5}
CONTINUOUS = {"trials": 3000, "runs": 5, "env": {"kind": "continuous"}}  # each arm sets its controller
VIDEO = {"agent": "da", "trials": 1500, "runs": 1}
TUNE = {"agent": "da", "trials": 3000, "runs": 5}


def train(args: argparse.Namespace) -> None:
    """Train one agent for some runs on each seed group; print each group's late success."""
    from physics_minefield.lab.experiments import run_many
    from physics_minefield.lab.report import grouped
    from physics_minefield.lab.run_report import write_run_report

    config = build_config(args, TRAIN)
    experiments = grouped({config.agent: (config, Path(results_folder(args)))}, args.seed_groups)
    summaries = run_many(experiments, execution(args))
    unit = size_unit(config.agent)
    for summary, group, (_, folder) in zip(summaries.values(), args.seed_groups, experiments.values()):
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
        write_run_report(folder)
    print(results_line(args.out))


def _labels(text: str | None, known: Sequence[str], option: str) -> tuple[str, ...]:
    if text is None:
        return tuple(known)
    labels = tuple(a.strip() for a in text.split(","))
    for label in labels:
        if label not in known:
            raise ParameterError(f"{option} {label!r} is not allowed: expected some of {', '.join(known)}")
    return labels


def reproduce(args: argparse.Namespace) -> None:
    """The paper's comparison: DA (default and paper), AE and BP, and the baselines if asked."""
    from physics_minefield.lab.studies.reproduce import AGENTS as LABELS
    from physics_minefield.lab.studies.reproduce import BASELINE_LABELS, reproduce

    labels = _labels(args.agents, list(LABELS), "--agents")
    if args.baselines:
        labels += tuple(BASELINE_LABELS)
    config = build_config(args, REPRODUCE, study=True)
    print(reproduce(results_folder(args), config, labels, groups=args.seed_groups, execution=execution(args)))
    print(results_line(args.out))


def ablation(args: argparse.Namespace) -> None:
    """The switches of direct code access one by one, on the same seeds."""
    from physics_minefield.lab.studies.ablation import ablation

    config = build_config(args, ABLATION, study=True)
    print(ablation(results_folder(args), config, groups=args.seed_groups, execution=execution(args)))
    print(results_line(args.out))


def continuous(args: argparse.Namespace) -> None:
    """The continuous world's study: DA steering and driving the five moves beside the rule and PPO."""
    from physics_minefield.lab.studies.continuous import continuous_study

    config = build_config(args, CONTINUOUS, study=True)
    out = results_folder(args)
    text = continuous_study(out, config, args.baselines, groups=args.seed_groups, execution=execution(args))
    print(text)
    print(results_line(out))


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
        build_config(args, defaults, study=True),
        agents=agents,
        model=args.noise_model,
        levels=levels,
        protocol=args.protocol,
        test_episodes=args.test_episodes,
        groups=args.seed_groups,
        execution=execution(args),
    )
    print(f"{len(rows)} rows in {Path(args.out) / 'sweep.csv'}; plots sweep_success.png, sweep_nodes.png")


def tune(args: argparse.Namespace) -> None:
    """Choose parameters with Optuna on seed group 0, then measure the best on held-out groups."""
    from physics_minefield.lab.tune import TuneSettings, parse_dimension, space_from_toml, tune

    space = [parse_dimension(text) for text in args.space]
    if args.space_file:
        space += space_from_toml(args.space_file)
    settings = TuneSettings(**{f.name: getattr(args, f.name) for f in dataclasses.fields(TuneSettings)})
    groups = tuple(g for g in args.seed_groups if g != 0) or (1, 2)
    print(tune(results_folder(args), build_config(args, TUNE), space, settings, groups, execution(args)))


def report(args: argparse.Namespace) -> None:
    """Write a results folder's index.html."""
    from physics_minefield.lab.run_report import write_run_report
    from physics_minefield.lab.webpage import write_index

    if not Path(args.folder).is_dir():
        raise ParameterError(f"folder={args.folder!r} is not allowed: expected a results folder that exists")
    if (Path(args.folder) / "summary.json").is_file():  # a train folder: its report is made from its results
        print(f"wrote {write_run_report(args.folder)}")
    else:
        print(f"wrote {write_index(args.folder)}")


def demo(args: argparse.Namespace) -> None:
    """The main job: train DA on the paper's field, print its curve, write its plot and video."""
    from physics_minefield.lab.demo import demo

    if args.no_video and args.episodes is not None:
        raise ParameterError(
            f"--episodes {args.episodes} has no effect with --no-video: no video is recorded; leave out one of them"
        )
    episodes = {} if args.episodes is None else {"episodes": args.episodes}  # else the library's default
    print(demo(args.out, args.trials, args.seed, **episodes, video=not args.no_video, progress=not args.quiet))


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
        kinds = _labels(args.compare, AGENTS, "--compare")
        twice = sorted({kind for kind in kinds if kinds.count(kind) > 1})
        if twice:
            raise ParameterError(f"--compare {args.compare!r} names {twice[0]} twice: expected each agent once")
        config = build_config(argparse.Namespace(**{**vars(args), "agent": None}), VIDEO)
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
        given = [f"--{k.replace('_', '-')}" for k in TRAINING_OPTIONS if getattr(args, k, None) not in (None, [])]
        if given:
            raise ParameterError(
                f"{given[0]} has no effect with a saved agent (--agent {spec}): it is not trained again; "
                "leave it out, or give --agent da, ae or bp to train a fresh one"
            )
    kind = "da" if saved else spec  # a saved agent: the configuration only sets the world
    config = build_config(argparse.Namespace(**{**vars(args), "agent": None}), {**VIDEO, "agent": kind})
    agent, env = trained_or_loaded(spec, config, not args.quiet, recorded_world=saved and not env_given(args))
    info = record_video(agent, env, args.out, args.episodes, config.seed, settings, grid, not args.quiet)
    print(f"wrote {info['path']}: {info['frames']} frames, outcomes {', '.join(info['outcomes'])}")


def rules_study(args: argparse.Namespace) -> None:
    """The default DA with and without a rules file, and the rules' round trip."""
    from physics_minefield.lab.studies.rules import rules_study

    config = build_config(args, REPRODUCE, study=True)
    rules = config.rules
    config = config.replace(rules=())
    print(
        rules_study(
            results_folder(args),
            config,
            rules,
            start_epsilon=args.start_epsilon,
            transfer=args.transfer,
            groups=args.seed_groups,
            execution=execution(args),
        )
    )
    print(results_line(args.out))


def explain(args: argparse.Namespace) -> None:
    """Read a saved TD-FALCON agent as rules."""
    from physics_minefield.lab.explain import explain

    print(explain(args.agent_file, args.out, build_config(args, TRAIN) if env_given(args) else None))


def env_given(args: argparse.Namespace) -> bool:
    """Whether any environment option was given on the command line."""
    return any(getattr(args, f.name, None) is not None for f in _ENV_FIELDS) or bool(getattr(args, "env_arg", None))


def env_args(args: argparse.Namespace) -> None:
    """Print what would run in a world: its arguments and their values, spaces, maps and the agent."""
    from physics_minefield.lab.config import describe

    print(describe(build_config(args, TRAIN)))


def snapshot(args: argparse.Namespace) -> None:
    """Draw a freshly drawn field to a PNG."""
    from physics_minefield.lab.factories import make_env
    from physics_minefield.lab.recording import snapshot

    config = build_config(args, TRAIN)
    print(f"wrote {snapshot(make_env(config), args.out, config.seed, args.px)}")
