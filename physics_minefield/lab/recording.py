"""Recording greedy episodes of an agent as a video: scenes from the environment, frames from ``render``."""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from falcon_core import Decision, ParameterError, load_agent
from falcon_core.agent import Agent
from physics_minefield.lab.config import AGENTS, EnvConfig, ExperimentConfig
from physics_minefield.lab.factories import check_agent_fits, make_env, to_agent_action, to_env_action
from physics_minefield.lab.rollout import play
from physics_minefield.lab.trials import run_trials
from render.draw import draw_scene, end_card
from render.scene import Scene, frame_size_problem, interpolate
from render.still import save_png
from render.video import VideoWriter, tile

ACTION_NAMES = ("L90", "L45", "FWD", "R45", "R90")


@dataclass(frozen=True)
class VideoSettings:
    """How episodes become frames."""

    fps: int = 30  # frames per second, in [1, 240]
    size: int = 512  # pixels a side of one episode's frame, even, in [64, 4096]
    move_seconds: float = 0.2  # screen time of one decision
    end_seconds: float = 0.8  # screen time of the end card of an episode

    def __post_init__(self) -> None:
        if isinstance(self.fps, bool) or not isinstance(self.fps, int) or not 1 <= self.fps <= 240:
            raise ParameterError(f"fps={self.fps!r} is not allowed: expected an integer in [1, 240]")
        problem = frame_size_problem(self.size)
        if problem:
            raise ParameterError(f"size={problem}")

    @property
    def frames_per_move(self) -> int:
        """Frames drawn for each decision (at least one)."""
        return max(1, round(self.fps * self.move_seconds))

    @property
    def end_frames(self) -> int:
        """Frames of each end card."""
        return max(1, round(self.fps * self.end_seconds))


def trained_or_loaded(
    spec: str, config: ExperimentConfig, progress: bool = True, recorded_world: bool = False
) -> tuple[Agent, gym.Env]:
    """A fresh agent trained for ``config.trials`` (``spec`` "da", "ae" or "bp") or one loaded from a file.

    Returns it with the environment of ``config``, or with ``recorded_world`` the one a saved agent
    records it was trained in (when it records one); a saved agent must fit that environment.
    """
    if spec in AGENTS:
        env = make_env(config)
        with tqdm(total=config.trials, desc=f"training {spec}", unit="trial", disable=not progress) as bar:
            _, agent = run_trials(config, 0, progress=bar.update)
        return agent, env
    if not Path(spec).is_file():
        raise ParameterError(
            f"agent={spec!r} is not allowed: expected da, ae, bp (trained first) or the path of a saved agent (.npz)"
        )
    agent = load_agent(spec)
    recorded = agent.context.get("env")
    if recorded_world and isinstance(recorded, dict):
        config = config.replace(env=EnvConfig(**recorded))
    env = make_env(config)
    check_agent_fits(agent, env, spec)
    return agent, env


def play_episode(agent: Agent, env: gym.Env, seed: int | None, trial: int, label: str = "") -> tuple[list[Scene], dict]:
    """Run one greedy episode and return the scene after reset and after every decision.

    ``env`` may be wrapped (as ``gymnasium.make`` returns it): scenes come from ``env.unwrapped``.
    """
    if not callable(getattr(env.unwrapped, "scene", None)):
        raise ParameterError(
            f"env={type(env.unwrapped).__name__}: a video draws a minefield world's scene (env.scene()); this "
            "environment has none: build it on MinefieldEnv or MinefieldContinuousEnv, or record its own "
            "render() frames with gymnasium.wrappers.RecordVideo"
        )
    obs, info = env.reset(seed=seed)
    prefix = f"{label}  " if label else ""
    scenes = [env.unwrapped.scene(hud=f"{prefix}episode {trial}  step 0")]

    def draw(action: object, decision: Decision, info: dict) -> None:
        if hasattr(env.action_space, "n"):
            shown = ACTION_NAMES[int(action)] if env.action_space.n == 5 else str(int(action))
        else:
            shown = " ".join(f"{v:+.2f}" for v in np.atleast_1d(to_env_action(env, to_agent_action(env, action))))
        node = "random" if decision.node is None else f"node {decision.node}"
        q = "" if decision.q is None else f" Q {decision.q:.2f}"
        scenes.append(
            env.unwrapped.scene(hud=f"{prefix}episode {trial}  step {info['steps']}  {shown}  greedy  {node}{q}")
        )

    episode = play(agent, env, obs, info, learn=False, explore=False, after_step=draw)
    return scenes, episode.info


def episode_frames(scenes: list[Scene], settings: VideoSettings) -> Iterator[np.ndarray]:
    """Frames of one episode: ``frames_per_move`` per decision, then the end card."""
    steps = settings.frames_per_move
    for before, after in zip(scenes, scenes[1:]):
        for k in range(1, steps + 1):
            yield draw_scene(interpolate(before, after, k / steps), settings.size)
    final = scenes[-1]
    card = end_card(final, settings.size, (final.outcome or "end").upper())
    for _ in range(settings.end_frames):
        yield card


def tiled(streams: list[Iterator[np.ndarray]], rows: int, cols: int) -> Iterator[np.ndarray]:
    """Frames of several episodes side by side until the longest ends (a finished one holds its last frame)."""
    last: list[np.ndarray | None] = [None] * len(streams)
    while True:
        alive = False
        for i, stream in enumerate(streams):
            frame = next(stream, None)
            if frame is not None:
                last[i], alive = frame, True
        if not alive:
            return
        yield tile([f for f in last if f is not None], rows, cols)


def record_video(
    agent: Agent,
    env: gym.Env,
    out: str | os.PathLike,
    episodes: int = 5,
    seed: int = 0,
    settings: VideoSettings | None = None,
    grid: tuple[int, int] | None = None,
    progress: bool = True,
) -> dict:
    """Record ``episodes`` greedy episodes to ``out`` (tiled ``grid`` = (rows, cols) if given).

    Returns the outcomes, the number of decisions and of frames written.
    """
    settings = settings or VideoSettings()
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ParameterError(f"episodes={episodes!r} is not allowed: expected an integer >= 1")
    if grid is not None and episodes < grid[0] * grid[1]:
        raise ParameterError(
            f"grid={grid!r} is not allowed with episodes={episodes}: its {grid[0] * grid[1]} tiles would show "
            f"{grid[0] * grid[1] - episodes} black; record at least {grid[0] * grid[1]} episodes, or a smaller grid"
        )
    seeds = np.random.SeedSequence(seed).generate_state(episodes)
    played = [play_episode(agent, env, int(s), e + 1) for e, s in enumerate(seeds)]
    outcomes = [info["outcome"] for _, info in played]
    moves = [len(scenes) - 1 for scenes, _ in played]
    rows, cols = grid or (1, 1)
    with VideoWriter(out, settings.fps) as writer:
        if grid is None:
            total = sum(m * settings.frames_per_move + settings.end_frames for m in moves)
            with tqdm(total=total, desc="writing", unit="frame", disable=not progress) as bar:
                for scenes, _ in played:
                    for frame in episode_frames(scenes, settings):
                        writer.write(frame)
                        bar.update(1)
        else:
            groups = [played[i : i + rows * cols] for i in range(0, len(played), rows * cols)]
            total = sum(
                max(m * settings.frames_per_move + settings.end_frames for m in [len(s) - 1 for s, _ in group])
                for group in groups
            )
            with tqdm(total=total, desc="writing", unit="frame", disable=not progress) as bar:
                for group in groups:
                    for frame in tiled([episode_frames(scenes, settings) for scenes, _ in group], rows, cols):
                        writer.write(frame)
                        bar.update(1)
    return {"outcomes": outcomes, "moves": moves, "frames": writer.frames, "path": str(out)}


def snapshot(env: gym.Env, out: str | os.PathLike, seed: int = 0, size: int = 768) -> str:
    """Draw a freshly drawn field (after reset with ``seed``) to a PNG file."""
    env.reset(seed=seed)
    world = env.unwrapped
    hud = f"{world.size}x{world.size} field, {len(world.layout.mines)} mines, seed {seed}"
    return str(save_png(draw_scene(world.scene(hud=hud), size), out))


def record_comparison(
    agents: dict[str, Agent],
    config: ExperimentConfig,
    out: str | os.PathLike,
    episodes: int = 3,
    seed: int = 0,
    settings: VideoSettings | None = None,
    progress: bool = True,
) -> dict:
    """Record the same fields for several agents side by side, one tile per agent, episode after episode.

    Every agent plays each field from the same seed (sensor noise has a generator of its own, so
    the fields are the same whatever the noise). Returns each agent's outcomes and the frame count.
    """
    settings = settings or VideoSettings()
    if episodes < 1:
        raise ParameterError(f"episodes={episodes!r} is not allowed: expected an integer >= 1")
    seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(episodes)]
    played = {
        label: [play_episode(agent, make_env(config), s, e + 1, label) for e, s in enumerate(seeds)]
        for label, agent in agents.items()
    }
    outcomes = {label: [info["outcome"] for _, info in runs] for label, runs in played.items()}
    with VideoWriter(out, settings.fps) as writer:
        for episode in range(episodes):
            streams = [episode_frames(played[label][episode][0], settings) for label in agents]
            for frame in tiled(streams, 1, len(streams)):
                writer.write(frame)
    return {"outcomes": outcomes, "frames": writer.frames, "path": str(out)}
