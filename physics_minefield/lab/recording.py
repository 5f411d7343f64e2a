"""Recording greedy episodes of an agent as a video: scenes from the environment, frames from ``render``.

A world is recorded in one of two ways. One with a ``scene()`` method (the minefield's, or any returning a
``render.Scene``) is drawn by the package, sliding the vehicle between decisions. Any other world is
recorded from its own ``render()`` frames (made with ``render_mode="rgb_array"``): the frame after reset
and after every decision, each held for one decision's screen time, fitted into the video's square frame
below a band that names the episode and the step, then an end card with the outcome. No key of
``info`` is needed beyond what Gymnasium asks for: a missing ``steps`` is the count of decisions and the
outcome is ``environments.outcome``'s.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import gymnasium as gym
import numpy as np
from tqdm import tqdm

from falcon_core import Decision, ParameterError, load_agent
from falcon_core.agent import Agent
from physics_minefield.base import MinefieldBase
from physics_minefield.lab import environments, world_errors
from physics_minefield.lab.agents import check_agent_fits, make_env
from physics_minefield.lab.config import AGENTS, ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.rollout import Episode, play, to_agent_action, to_env_action
from physics_minefield.lab.trials import run_trials
from render.draw import HUD_BACKGROUND, HUD_TEXT, OUTCOME_COLOURS, Geometry, _banner, _text, draw_scene, end_card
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


def video_env(config: ExperimentConfig) -> gym.Env:
    """The environment of ``config`` as a video records it, as the agents read it: a world with a ``scene()`` as
    the lab makes it, any other made with ``render_mode="rgb_array"`` (refused in one line when its
    ``metadata["render_modes"]`` has no ``rgb_array``)."""
    kind = config.env.kind
    cls, _ = environments.entry(kind)
    if callable(getattr(cls, "scene", None)):
        return make_env(config)
    modes = list((getattr(cls, "metadata", None) or {}).get("render_modes") or ())
    if "rgb_array" not in modes:
        raise ParameterError(_unrecordable(kind, modes))
    try:
        environments.check_arguments(kind, {**config.env.arguments(), "render_mode": "rgb_array"})
    except ParameterError:
        raise ParameterError(
            f"env={kind!r} lists 'rgb_array' in metadata['render_modes'] but its constructor takes no render_mode: "
            "add a render_mode=None argument and keep it as self.render_mode"
        ) from None
    env = config.env.with_argument("render_mode", "rgb_array").environment()  # made and wrapped as the lab does
    _check_recordable(env)
    return env


def _unrecordable(name: str, modes: list) -> str:
    """Why a world cannot be recorded, in one line."""
    return (
        f"env={name!r} cannot be recorded: it has no scene() and its metadata['render_modes'] {modes!r} has no "
        "'rgb_array'; give it a render() for render_mode='rgb_array' (frames as (height, width, 3) uint8 arrays), "
        "or a scene() returning a render.Scene"
    )


def _has_scene(env: gym.Env) -> bool:
    return callable(getattr(env.unwrapped, "scene", None))


def _check_recordable(env: gym.Env) -> None:
    """Refuse, in one line, an environment that has no ``scene()`` and was not made to render ``rgb_array``."""
    if _has_scene(env):
        return
    world = env.unwrapped
    name = environments.class_path(type(world))
    modes = list((getattr(world, "metadata", None) or {}).get("render_modes") or ())
    if "rgb_array" not in modes:
        raise ParameterError(_unrecordable(name, modes))
    mode = getattr(world, "render_mode", None)
    if mode != "rgb_array":
        raise ParameterError(
            f"env={name!r} has no scene(), so a video records its render() frames, but its render_mode is {mode!r}: "
            "make it with render_mode='rgb_array' (and keep it as self.render_mode)"
        )


def trained_or_loaded(
    spec: str, config: ExperimentConfig, progress: bool = True, recorded_world: bool = False
) -> tuple[Agent, gym.Env]:
    """A fresh agent trained for ``config.trials`` (``spec`` "da", "ae" or "bp") or one loaded from a file.

    Returns it with the environment of ``config`` as a video records it (``video_env``), or with
    ``recorded_world`` the one a saved agent records it was trained in (when it records one); a saved
    agent must fit that environment. A world that cannot be recorded is refused before any training.
    """
    if spec in AGENTS:
        env = video_env(config)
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
    env = video_env(config)
    check_agent_fits(agent, env, spec)
    return agent, env


@dataclass
class Recorded:
    """One greedy episode as a video shows it: the scenes it passed through (a world with ``scene()``), or the
    world's own frames (``stills``: PNG-compressed, already fitted to the video's frame with their band)."""

    info: dict  # the info of the last step
    outcome: str  # how it ended (``environments.outcome``)
    scenes: list[Scene] = dataclasses.field(default_factory=list)  # after reset and after every decision
    stills: list[bytes] = dataclasses.field(default_factory=list)  # the same moments, from render()

    @property
    def moves(self) -> int:
        """Decisions of the episode."""
        return len(self.scenes or self.stills) - 1

    def frame_count(self, settings: VideoSettings) -> int:
        """The frames ``frames`` yields."""
        if self.scenes:
            return self.moves * settings.frames_per_move + settings.end_frames
        return len(self.stills) * settings.frames_per_move + settings.end_frames

    def frames(self, settings: VideoSettings) -> Iterator[np.ndarray]:
        """The episode's frames: scenes slide from one decision to the next (``frames_per_move`` each); the
        world's own frames are held ``frames_per_move`` each (the one after reset too); then the end card."""
        if self.scenes:
            yield from episode_frames(self.scenes, settings, self.outcome)
            return
        frame = None
        for still in self.stills:
            frame = _unpack(still)
            if frame.shape[0] != settings.size:
                raise ParameterError(
                    f"size={settings.size}: these frames were fitted to {frame.shape[0]} pixels when they were played"
                )
            for _ in range(settings.frames_per_move):
                yield frame
        card = still_card(frame, self.outcome)
        for _ in range(settings.end_frames):
            yield card


def _hud(env: gym.Env, label: str, trial: int, step: object, action: object, decision: Decision | None) -> str:
    """The band's text: the episode and the step, and after a decision the action and what chose it."""
    text = f"{label}  " if label else ""
    text += f"episode {trial}  step {step}"
    if decision is None:
        return text
    if hasattr(env.action_space, "n"):
        moves = env.action_space.n == 5 and isinstance(env.unwrapped, MinefieldBase)
        shown = ACTION_NAMES[int(action)] if moves else f"action {int(action)}"
    else:
        shown = " ".join(f"{v:+.2f}" for v in np.atleast_1d(to_env_action(env, to_agent_action(env, action))))
    node = "random" if decision.node is None else f"node {decision.node}"
    q = "" if decision.q is None else f" Q {decision.q:.2f}"
    return f"{text}  {shown}  greedy  {node}{q}"


def _scene(env: gym.Env, hud: str) -> Scene:
    """The world's scene now, with ``hud`` as its band's text (a ``scene()`` that takes no ``hud`` gets it set)."""
    method = env.unwrapped.scene
    try:
        parameters = inspect.signature(method).parameters.values()
    except (TypeError, ValueError):
        parameters = ()
    takes_hud = any(p.name == "hud" or p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters)
    made = method(hud=hud) if takes_hud else method()
    if not isinstance(made, Scene):
        raise ParameterError(
            f"env={environments.class_path(type(env.unwrapped))!r}: scene() returned {type(made).__name__}, "
            "expected a render.Scene (help(render.Scene) names its fields)"
        )
    return made if takes_hud else dataclasses.replace(made, hud=hud)


def record_episode(
    agent: Agent, env: gym.Env, seed: int | None, trial: int, label: str = "", size: int = 512
) -> Recorded:
    """Run one greedy episode and keep what its video shows: the scene after reset and after every decision, or
    (a world without ``scene()``, made with ``render_mode="rgb_array"``) its ``render()`` frames fitted to
    ``size`` pixels a side.

    ``env`` may be wrapped (as ``gymnasium.make`` returns it): scenes come from ``env.unwrapped``.
    """
    problem = frame_size_problem(size)
    if problem:
        raise ParameterError(f"size={problem}")
    _check_recordable(env)
    scenes = _has_scene(env)
    obs, info = world_errors.reset(env, seed=seed)
    kept: list = []
    decisions = 0

    def keep(hud: str) -> None:
        with world_errors.user_code("the environment's scene() or render()"):  # a world's drawing is its code
            kept.append(_scene(env, hud) if scenes else _pack(fit_frame(env.render(), size, hud)))

    keep(_hud(env, label, trial, 0, None, None))

    def after_step(action: object, decision: Decision, info: dict) -> None:
        nonlocal decisions
        decisions += 1
        keep(_hud(env, label, trial, info.get("steps", decisions), action, decision))

    episode: Episode = play(agent, env, obs, info, learn=False, explore=False, after_step=after_step)
    if scenes:
        return Recorded(episode.info, episode.outcome, scenes=kept)
    return Recorded(episode.info, episode.outcome, stills=kept)


def play_episode(agent: Agent, env: gym.Env, seed: int | None, trial: int, label: str = "") -> tuple[list[Scene], dict]:
    """Run one greedy episode and return the scene after reset and after every decision, and the last info.

    ``env`` may be wrapped (as ``gymnasium.make`` returns it): scenes come from ``env.unwrapped``. A world
    without ``scene()`` has no scenes: ``record_episode`` and ``record_video`` record its ``render()`` frames.
    """
    if not _has_scene(env):
        raise ParameterError(
            f"env={environments.class_path(type(env.unwrapped))!r} has no scene(): play_episode returns scenes; "
            "record_episode or record_video records its render() frames (made with render_mode='rgb_array')"
        )
    recorded = record_episode(agent, env, seed, trial, label)
    return recorded.scenes, recorded.info


def fit_frame(frame: object, size: int, hud: str = "") -> np.ndarray:
    """A world's ``render()`` frame as one frame of a video: ``(size, size, 3)`` RGB ``uint8``, a band of ``hud``
    on top (as tall as a scene's) and below it the frame scaled to fit, its aspect ratio kept, centred on
    black. A grey frame (2-D, or one channel) is repeated into three channels, an RGBA frame loses its alpha,
    a float frame is read as 0..1 (0..255 when it goes above 1) and a bool frame as black and white."""
    if frame is None:
        raise ParameterError(
            "render() returned None: a video of a world without scene() needs the world made with "
            "render_mode='rgb_array', and its render() to return the frame"
        )
    image = np.asarray(frame)
    if image.ndim == 3 and image.shape[2] in (1, 3, 4):
        image = np.repeat(image, 3, axis=2) if image.shape[2] == 1 else image[:, :, :3]
    elif image.ndim == 2:
        image = np.repeat(image[:, :, None], 3, axis=2)
    else:
        raise ParameterError(
            f"render() returned an array of shape {image.shape}: expected (height, width, 3) RGB, (height, width, 4) "
            "RGBA or (height, width) grey"
        )
    if image.shape[0] < 1 or image.shape[1] < 1:
        raise ParameterError(f"render() returned an empty frame of shape {image.shape}")
    if image.dtype != np.uint8:
        if image.dtype == np.bool_:
            image = image.astype(np.uint8) * 255
        elif np.issubdtype(image.dtype, np.number) and not np.issubdtype(image.dtype, np.complexfloating):
            values = np.nan_to_num(image.astype(np.float64), nan=0.0, posinf=255.0, neginf=0.0)
            if np.issubdtype(image.dtype, np.floating) and values.max(initial=0.0) <= 1.0:
                values = values * 255.0
            image = np.clip(np.rint(values), 0, 255).astype(np.uint8)
        else:
            raise ParameterError(f"render() returned an array of {image.dtype}: expected uint8 RGB values")
    band = Geometry(1, size).band
    out = np.zeros((size, size, 3), dtype=np.uint8)
    out[:band] = HUD_BACKGROUND
    room = size - band
    height, width = image.shape[:2]
    scale = min(size / width, room / height)
    new_w, new_h = max(1, min(size, round(width * scale))), max(1, min(room, round(height * scale)))
    shrink = new_w < width or new_h < height
    fitted = cv2.resize(
        np.ascontiguousarray(image), (new_w, new_h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
    )
    top, left = band + (room - new_h) // 2, (size - new_w) // 2
    out[top : top + new_h, left : left + new_w] = fitted
    _text(out, hud, Geometry(1, size))
    return out


def still_card(frame: np.ndarray, outcome: str) -> np.ndarray:
    """The end card of a world's own frames: its last frame dimmed, with its outcome written large."""
    card = (frame.astype(np.uint16) * 2 // 5).astype(np.uint8)
    _banner(card, (outcome or "end").upper(), OUTCOME_COLOURS.get(outcome or "", HUD_TEXT))
    return card


def _pack(frame: np.ndarray) -> bytes:
    """A frame kept in memory as PNG bytes (lossless; a long episode's frames would not fit raw)."""
    ok, data = cv2.imencode(".png", frame, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise RuntimeError("OpenCV could not encode a frame")
    return data.tobytes()


def _unpack(data: bytes) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)


def episode_frames(scenes: list[Scene], settings: VideoSettings, outcome: str | None = None) -> Iterator[np.ndarray]:
    """Frames of one episode: ``frames_per_move`` per decision, then the end card (its word: the last scene's
    outcome, else ``outcome``, else "end")."""
    steps = settings.frames_per_move
    for before, after in zip(scenes, scenes[1:]):
        for k in range(1, steps + 1):
            yield draw_scene(interpolate(before, after, k / steps), settings.size)
    final = scenes[-1]
    if final.outcome is None and outcome is not None:
        final = dataclasses.replace(final, outcome=outcome)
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


def _check_episodes(episodes: object) -> None:
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ParameterError(f"episodes={episodes!r} is not allowed: expected an integer >= 1")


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

    ``env`` is drawn from its ``scene()``, or, without one, recorded from its ``render()`` frames: it must then
    be made with ``render_mode="rgb_array"`` (``video_env`` makes a configuration's so). Returns the
    outcomes, the number of decisions and of frames written.
    """
    settings = settings or VideoSettings()
    _check_episodes(episodes)
    if grid is not None and episodes < grid[0] * grid[1]:
        raise ParameterError(
            f"grid={grid!r} is not allowed with episodes={episodes}: its {grid[0] * grid[1]} tiles would show "
            f"{grid[0] * grid[1] - episodes} black; record at least {grid[0] * grid[1]} episodes, or a smaller grid"
        )
    _check_recordable(env)
    seeds = np.random.SeedSequence(seed).generate_state(episodes)
    played = [record_episode(agent, env, int(s), e + 1, size=settings.size) for e, s in enumerate(seeds)]
    rows, cols = grid or (1, 1)
    groups = [played[i : i + rows * cols] for i in range(0, len(played), rows * cols)] if grid else []
    if grid is None:
        total = sum(r.frame_count(settings) for r in played)
    else:
        total = sum(max(r.frame_count(settings) for r in group) for group in groups)
    with VideoWriter(out, settings.fps) as writer:
        with tqdm(total=total, desc="writing", unit="frame", disable=not progress) as bar:
            streams = (
                (frame for r in played for frame in r.frames(settings))
                if grid is None
                else (frame for group in groups for frame in tiled([r.frames(settings) for r in group], rows, cols))
            )
            for frame in streams:
                writer.write(frame)
                bar.update(1)
    return {
        "outcomes": [r.outcome for r in played],
        "moves": [r.moves for r in played],
        "frames": writer.frames,
        "path": str(out),
    }


def snapshot(env: gym.Env, out: str | os.PathLike, seed: int = 0, size: int = 768) -> str:
    """Draw a freshly drawn field (after reset with ``seed``) to a PNG file."""
    world = env.unwrapped
    if not isinstance(world, MinefieldBase):
        raise ParameterError(
            f"env={type(world).__name__}: a snapshot draws a minefield world's field, and this world is none; "
            "record its episodes with minefield video (its scene() or render())"
        )
    env.reset(seed=seed)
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
    the fields are the same whatever the noise), in the world ``video_env`` makes. Returns each
    agent's outcomes and the frame count.
    """
    settings = settings or VideoSettings()
    _check_episodes(episodes)
    seeds = [int(s) for s in np.random.SeedSequence(seed).generate_state(episodes)]
    played: dict[str, list[Recorded]] = {}
    for label, agent in agents.items():
        played[label] = []
        for e, s in enumerate(seeds):
            env = video_env(config)
            try:
                played[label].append(record_episode(agent, env, s, e + 1, label, settings.size))
            finally:
                env.close()
    outcomes = {label: [r.outcome for r in runs] for label, runs in played.items()}
    with VideoWriter(out, settings.fps) as writer:
        for episode in range(episodes):
            streams = [played[label][episode].frames(settings) for label in agents]
            for frame in tiled(streams, 1, len(streams)):
                writer.write(frame)
    return {"outcomes": outcomes, "frames": writer.frames, "path": str(out)}
