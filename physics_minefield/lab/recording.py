"""Recording greedy episodes of an agent as a video: scenes from the environment, frames from ``render``."""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from physics_minefield.lab.factories import to_agent_action, to_env_action
from render.draw import draw_scene, end_card
from render.scene import Scene, interpolate
from render.still import save_png
from render.video import VideoWriter, tile

ACTION_NAMES = ("L90", "L45", "FWD", "R45", "R90")


@dataclass(frozen=True)
class VideoSettings:
    """How episodes become frames."""

    fps: int = 30  # frames per second, in [1, 240]
    size: int = 512  # pixels a side of one episode's frame, even, >= 64
    move_seconds: float = 0.2  # screen time of one decision
    end_seconds: float = 0.8  # screen time of the end card of an episode

    @property
    def frames_per_move(self) -> int:
        """Frames drawn for each decision (at least one)."""
        return max(1, round(self.fps * self.move_seconds))

    @property
    def end_frames(self) -> int:
        """Frames of each end card."""
        return max(1, round(self.fps * self.end_seconds))


def play_episode(agent, env, seed: int | None, trial: int) -> tuple[list[Scene], dict]:  # noqa: ANN001
    """Run one greedy episode and return the scene after reset and after every decision."""
    obs, info = env.reset(seed=seed)
    scenes = [env.scene(hud=f"episode {trial}  step 0")]
    while True:
        action = agent.act(obs, info.get("action_mask"), explore=False)
        obs, reward, terminated, truncated, info = env.step(to_env_action(env, action))
        decision = agent.last_decision
        if hasattr(env.action_space, "n"):
            shown = ACTION_NAMES[int(action)] if env.action_space.n == 5 else str(int(action))
        else:
            shown = " ".join(f"{v:+.2f}" for v in np.atleast_1d(to_env_action(env, to_agent_action(env, action))))
        node = "random" if decision.node is None else f"node {decision.node}"
        q = "" if decision.q is None else f" Q {decision.q:.2f}"
        hud = f"episode {trial}  step {info['steps']}  {shown}  greedy  {node}{q}"
        scenes.append(env.scene(hud=hud))
        if terminated or truncated:
            return scenes, info


def episode_frames(scenes: list[Scene], settings: VideoSettings):  # noqa: ANN201 - a generator of frames
    """Frames of one episode: ``frames_per_move`` per decision, then the end card."""
    steps = settings.frames_per_move
    for before, after in zip(scenes, scenes[1:]):
        for k in range(1, steps + 1):
            yield draw_scene(interpolate(before, after, k / steps), settings.size)
    final = scenes[-1]
    card = end_card(final, settings.size, (final.outcome or "end").upper())
    for _ in range(settings.end_frames):
        yield card


def record_video(
    agent,  # noqa: ANN001 - any agent with act(obs, mask, explore) and last_decision
    env,  # noqa: ANN001 - an environment with scene()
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
    if episodes < 1:
        raise ValueError(f"episodes={episodes!r} is not allowed: expected an integer >= 1")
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
                    streams = [episode_frames(scenes, settings) for scenes, _ in group]
                    last: list[np.ndarray | None] = [None] * len(streams)
                    while True:
                        alive = False
                        for i, stream in enumerate(streams):
                            frame = next(stream, None)
                            if frame is not None:
                                last[i], alive = frame, True
                        if not alive:
                            break
                        writer.write(tile([f for f in last if f is not None], rows, cols))
                        bar.update(1)
    return {"outcomes": outcomes, "moves": moves, "frames": writer.frames, "path": str(out)}


def snapshot(env, out: str | os.PathLike, seed: int = 0, size: int = 768) -> str:  # noqa: ANN001
    """Draw a freshly drawn field (after reset with ``seed``) to a PNG file."""
    env.reset(seed=seed)
    hud = f"{env.size}x{env.size} field, {len(env.layout.mines)} mines, seed {seed}"
    return str(save_png(draw_scene(env.scene(hud=hud), size), out))
