"""Tests of physics_minefield.lab.recording: videos and snapshots of any world."""

import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
import imageio_ffmpeg
import numpy as np
import pytest
from helpers.commands import TINY, run_main

from falcon_core import ParameterError, TDFalcon
from physics_minefield.lab import environments, recording
from physics_minefield.lab.config import ExperimentConfig
from physics_minefield.lab.env_config import EnvConfig
from physics_minefield.lab.recording import (
    VideoSettings,
    fit_frame,
    play_episode,
    record_comparison,
    record_video,
    snapshot,
    video_env,
)
from render.errors import RenderError
from render.scene import Ray, Scene, interpolate
from render.video import VideoWriter

#: worlds a user writes from scratch: a point on a 2-D plane that takes three moves; every episode lasts STEPS
#: decisions and ends cut by its own time limit, its info telling only is_success (and nothing before the end)
WORLDS = textwrap.dedent(
    """
    import gymnasium as gym
    import numpy as np
    from render import Scene

    STEPS = 4


    class Dot(gym.Env):
        metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

        def __init__(self, render_mode=None, channels=3):
            self.render_mode, self.channels = render_mode, channels
            self.observation_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
            self.action_space = gym.spaces.Discrete(3)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.position, self.steps = self.np_random.uniform(-0.5, 0.5, 2), 0
            return self.position.astype(np.float32), {}

        def step(self, action):
            self.position = np.clip(self.position + (int(action) - 1) * 0.2, -1.0, 1.0)
            self.steps += 1
            done = self.steps >= STEPS
            info = {"is_success": bool(self.position[0] > 0)} if done else {}
            return self.position.astype(np.float32), float(done), False, done, info

        def render(self):  # 48 x 80: wider than tall, a red dot on grey; RGBA, grey or RGB as asked
            frame = np.full((48, 80, 3), 90, np.uint8)
            x, y = (40 + 30 * self.position[0]), (24 + 18 * self.position[1])
            frame[int(y) - 3 : int(y) + 3, int(x) - 3 : int(x) + 3] = (230, 30, 30)
            if self.channels == 4:
                return np.concatenate([frame, np.full((48, 80, 1), 255, np.uint8)], axis=2)
            if self.channels == 1:
                return frame[:, :, 0]
            return frame


    class Unseen(Dot):
        metadata = {"render_modes": [], "render_fps": 10}


    class Drawn(Dot):
        "A world that draws itself as a render.Scene (its required fields only); no render mode at all."

        metadata = {"render_modes": []}

        def scene(self, hud=""):
            return Scene(8, ((2.0, 2.0),), 0.3, (7.0, 7.0), tuple(3.5 + 3 * self.position), 0.2, 0.0, hud=hud)


    class DrawnNoHud(Drawn):
        def scene(self):
            return Scene(8, (), 0.3, (7.0, 7.0), tuple(3.5 + 3 * self.position), 0.2, 0.0)
    """
)


STEPS = 4


SETTINGS = VideoSettings(fps=10, size=128)  # as FAST: 2 frames a decision, an end card of 8


HELD = STEPS + 1  # render() frames of an episode: after reset and after each decision


@pytest.fixture
def worlds(tmp_path):
    """The worlds' file, written where a user would keep it, and the module it is imported as."""
    path = tmp_path / "worlds.py"
    path.write_text(WORLDS)
    spec = importlib.util.spec_from_file_location(f"worlds_{tmp_path.name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return path, module


def scaled(env):
    """A world as the lab's agents read it (observations in [0, 1])."""
    return environments.for_agents(env, type(env).__name__)


def decode(path):
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    return (width, height), [np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in reader]


def agent():
    return TDFalcon(2, n_actions=3, seed=0)


@pytest.mark.parametrize("channels", [3, 4, 1], ids=["rgb", "rgba", "grey"])
def test_a_world_without_scene_is_recorded_from_its_render_frames(tmp_path, worlds, channels):
    _, module = worlds
    out = tmp_path / "dot.mp4"
    env = scaled(module.Dot(render_mode="rgb_array", channels=channels))
    info = record_video(agent(), env, out, episodes=2, seed=3, settings=SETTINGS, progress=False)
    assert info["moves"] == [STEPS, STEPS] and set(info["outcomes"]) <= {"success", "timeout"}
    expected = 2 * (HELD * SETTINGS.frames_per_move + SETTINGS.end_frames)
    size, frames = decode(out)
    assert size == (128, 128) and info["frames"] == expected == len(frames)
    first = frames[0].astype(int)
    band = max(16, 128 // 16)
    assert np.abs(np.median(first[:band].reshape(-1, 3), axis=0) - (30, 30, 36)).max() < 15  # the band, dark
    assert first[:band].max() > 150  # with the episode and the step written on it
    assert first[band + 4 : band + 12].max() < 30  # black above the wide frame: its aspect ratio is kept
    assert np.abs(first[100, 4] - 90).max() < 25  # the world's grey fills the width below
    if channels != 1:
        red = (first[..., 0] > 150) & (first[..., 1] < 90)
        assert red.sum() > 20  # the world's red dot, scaled up
    assert frames[-1].mean() < frames[0].mean()  # the end card dims the last frame


def test_fit_frame_keeps_the_aspect_ratio_and_takes_float_and_bool_frames():
    tall = fit_frame(np.ones((100, 20), dtype=np.float32), 64, "step 0")
    band = max(16, 64 // 16)
    assert tall.shape == (64, 64, 3) and tall.dtype == np.uint8
    assert tall[band:, :10].max() == 0 and tall[40, 32].min() == 255  # black beside a tall frame, white inside
    assert fit_frame(np.ones((10, 10, 3), dtype=bool), 64)[40, 32].min() == 255
    with pytest.raises(ParameterError, match=r"render\(\) returned None"):
        fit_frame(None, 64)
    with pytest.raises(ParameterError, match="shape"):
        fit_frame(np.zeros((4, 4, 2), dtype=np.uint8), 64)


def test_a_world_made_without_render_mode_is_refused_in_one_line(tmp_path, worlds):
    _, module = worlds
    with pytest.raises(ParameterError, match="make it with render_mode='rgb_array'") as refused:
        record_video(agent(), scaled(module.Dot()), tmp_path / "dot.mp4", episodes=1, settings=SETTINGS, progress=False)
    assert "\n" not in str(refused.value)
    assert list(tmp_path.glob("*.mp4")) == [] and list(tmp_path.glob(".dot*")) == []


def test_video_env_makes_a_world_without_scene_with_render_mode(worlds):
    path, _ = worlds
    env = video_env(ExperimentConfig(env=EnvConfig(kind=f"{path}:Dot", kwargs={"channels": 4})))
    assert env.unwrapped.render_mode == "rgb_array" and env.unwrapped.channels == 4
    env.reset(seed=0)
    assert env.render().shape == (48, 80, 4)
    assert video_env(ExperimentConfig(env=EnvConfig(kind=f"{path}:Drawn"))).unwrapped.render_mode is None


FAST = ["--trials", "3", "--episodes", "2", "--fps", "10", "--px", "128", "--quiet"]


@pytest.mark.parametrize("suffix", [".mp4", ".webm", ".avi"])
def test_the_video_command_records_a_world_written_from_scratch(tmp_path, worlds, suffix):
    path, _ = worlds
    out = tmp_path / f"dot{suffix}"
    assert run_main(["video", "--env", f"{path}:Dot", *FAST, "--out", str(out)]) == 0
    size, frames = decode(out)
    assert out.stat().st_size > 0 and size == (128, 128)
    assert len(frames) == 2 * (HELD * SETTINGS.frames_per_move + SETTINGS.end_frames)


def test_the_video_command_tiles_and_compares_a_world_written_from_scratch(tmp_path, worlds):
    path, _ = worlds
    per_episode = HELD * SETTINGS.frames_per_move + SETTINGS.end_frames
    tiled = tmp_path / "tiled.mp4"
    assert run_main(["video", "--env", f"{path}:Dot", *FAST, "--tile", "1,2", "--out", str(tiled)]) == 0
    size, frames = decode(tiled)
    assert size == (256, 128) and len(frames) == per_episode  # two episodes side by side
    compared = tmp_path / "compare.mp4"
    assert run_main(["video", "--env", f"{path}:Dot", *FAST, "--compare", "da,ae", "--out", str(compared)]) == 0
    size, frames = decode(compared)
    assert size == (256, 128) and len(frames) == 2 * per_episode  # one tile an agent, episode after episode


def test_record_comparison_records_a_world_written_from_scratch(tmp_path, worlds):
    path, _ = worlds
    config = ExperimentConfig(env=EnvConfig(kind=f"{path}:Dot", kwargs={"channels": 1}))
    agents = {"A": agent(), "B": TDFalcon(2, n_actions=3, seed=1, selection="enumerate")}
    info = record_comparison(agents, config, tmp_path / "c.webm", episodes=1, seed=2, settings=SETTINGS)
    assert set(info["outcomes"]) == {"A", "B"} and info["frames"] == HELD * SETTINGS.frames_per_move + 8
    assert len(decode(tmp_path / "c.webm")[1]) == info["frames"]


def test_an_interrupted_video_of_a_world_leaves_no_file(tmp_path, worlds, monkeypatch, capsys):
    path, _ = worlds
    unpack, calls = recording._unpack, []

    def stop_midway(data):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return unpack(data)

    monkeypatch.setattr(recording, "_unpack", stop_midway)
    out = tmp_path / "dot.mp4"
    assert run_main(["video", "--env", f"{path}:Dot", *FAST, "--out", str(out)]) == 130
    assert "was not written" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".mp4") == []


@pytest.mark.parametrize("cls", ["Drawn", "DrawnNoHud"])
def test_a_scene_world_whose_info_has_no_steps_nor_outcome_is_recorded(tmp_path, worlds, cls):
    path, module = worlds
    out = tmp_path / "drawn.mp4"
    env = scaled(getattr(module, cls)())
    info = record_video(agent(), env, out, episodes=2, seed=1, settings=SETTINGS, progress=False)
    assert info["moves"] == [STEPS, STEPS] and set(info["outcomes"]) <= {"success", "timeout"}
    assert len(decode(out)[1]) == info["frames"] == 2 * (STEPS * SETTINGS.frames_per_move + SETTINGS.end_frames)
    cli = tmp_path / "cli.mp4"
    assert run_main(["video", "--env", f"{path}:{cls}", *FAST, "--out", str(cli)]) == 0
    assert len(decode(cli)[1]) == info["frames"]


def test_the_hud_counts_decisions_when_info_has_no_steps(worlds):
    _, module = worlds
    scenes, _ = recording.play_episode(agent(), scaled(module.Drawn()), seed=0, trial=7)
    assert [s.hud.split("  ")[1] for s in scenes] == [f"step {k}" for k in range(STEPS + 1)]
    assert scenes[0].hud == "episode 7  step 0" and "action " in scenes[1].hud


def one_line_refusal(capsys, *words: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and all(w in err[0] for w in words), err


def test_a_world_with_neither_scene_nor_rgb_array_is_refused_in_one_line_before_training(
    tmp_path, worlds, monkeypatch, capsys
):
    path, _ = worlds

    def trained(*args, **kwargs):
        raise AssertionError("trained an agent for a world that cannot be recorded")

    monkeypatch.setattr(recording, "run_trials", trained)
    out = tmp_path / "unseen.mp4"
    assert run_main(["video", "--env", f"{path}:Unseen", *FAST, "--out", str(out)]) == 2
    one_line_refusal(capsys, "cannot be recorded", "no scene()", "'rgb_array'")
    assert list(tmp_path.glob("*.mp4")) == []


def test_compare_with_a_saved_agent_is_refused_in_one_line(tmp_path, capsys):
    saved = tmp_path / "good.npz"
    TDFalcon(13, n_actions=5, seed=0).save(saved)
    out = tmp_path / "v.mp4"
    args = ["video", "--compare", "da,ae", "--agent", str(saved), "--trials", "3", *TINY, "--out", str(out)]
    assert run_main(args) == 2
    one_line_refusal(capsys, "--agent", "has no effect with --compare")
    assert not out.exists()


@pytest.mark.parametrize("text, words", [("", "--compare '' is not allowed"), ("da,da", "names da twice")])
def test_an_empty_or_repeated_compare_is_refused_in_one_line(tmp_path, capsys, text, words):
    out = tmp_path / "v.mp4"
    assert run_main(["video", "--compare", text, "--trials", "3", *TINY, "--out", str(out)]) == 2
    one_line_refusal(capsys, words)
    assert not out.exists()


def test_demo_refuses_episodes_without_a_video(tmp_path, capsys):
    out = tmp_path / "demo"
    assert run_main(["demo", "--no-video", "--episodes", "9", "--trials", "3", "--quiet", "--out", str(out)]) == 2
    one_line_refusal(capsys, "--episodes 9 has no effect with --no-video")
    assert not out.exists()


def test_a_huge_frame_is_refused_before_training(tmp_path, capsys):
    start = time.time()
    assert run_main(["video", "--px", "100000", "--out", str(tmp_path / "v.mp4"), *TINY]) == 2
    assert "--px: 100000 is not allowed" in capsys.readouterr().err and time.time() - start < 5


def test_video_names_the_choices_of_an_unknown_agent_and_never_suggests_pickle(tmp_path, capsys):
    assert run_main(["video", "--agent", "xyz", "--trials", "5", "--out", str(tmp_path / "v.mp4"), *TINY]) == 2
    assert "expected da, ae, bp" in capsys.readouterr().err
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not an archive")
    assert run_main(["video", "--agent", str(junk), "--out", str(tmp_path / "v.mp4"), *TINY]) == 2
    err = capsys.readouterr().err
    assert "not an agent archive" in err and "pickle" not in err


def test_snapshot_and_video_both_refuse_a_missing_folder(tmp_path, capsys):
    assert run_main(["snapshot", "--out", str(tmp_path / "missing" / "f.png")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert run_main(["video", "--trials", "3", "--out", str(tmp_path / "missing" / "v.mp4"), *TINY]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "missing").exists()


def test_recording_works_with_an_environment_from_gymnasium_make(tmp_path):
    env = gym.make("Minefield-v0")
    agent = TDFalcon(13, n_actions=5, seed=0)
    scenes, info = play_episode(agent, env, seed=3, trial=1)
    assert len(scenes) == info["steps"] + 1
    assert Path(snapshot(env, tmp_path / "f.png", seed=1, size=128)).exists()


def test_rays_stay_attached_to_the_moving_vehicle():
    """Between two decisions every ray starts at the vehicle; its length blends the two readings'."""
    a = Scene(8, (), 0.35, (7.0, 7.0), (1.0, 1.0), 0.15, 0.0, rays=(Ray((1.0, 1.0), (4.0, 1.0), 1 / 3),))
    b = Scene(8, (), 0.35, (7.0, 7.0), (2.0, 1.0), 0.15, 0.0, rays=(Ray((2.0, 1.0), (3.0, 1.0), 1.0),))
    middle = interpolate(a, b, 0.5)
    ray = middle.rays[0]
    assert ray.start == middle.vehicle == (1.5, 1.0)
    assert np.isclose(ray.end[0] - ray.start[0], 2.0) and np.isclose(ray.end[1], 1.0)
    assert ray.reading == 1 / 3  # the colour stays the decision's reading


def test_a_saved_agent_is_recorded_in_its_own_world_and_refused_in_the_other(saved, tmp_path, capsys):
    steering = str(saved / "steer" / "agent-run0.npz")
    assert run_main(["video", "--agent", steering, "--episodes", "1", "--quiet", "--out", str(tmp_path / "a.mp4")]) == 0
    assert (tmp_path / "a.mp4").stat().st_size > 0  # recorded in the continuous world it records
    grid = str(saved / "grid" / "agent-run0.npz")
    args = ["video", "--agent", grid, "--env", "continuous", "--episodes", "1", "--out", str(tmp_path / "b.mp4")]
    assert run_main(args) == 2
    assert "chooses among discrete moves" in capsys.readouterr().err
    assert run_main(["explain", steering, "--env", "discrete", "--out", str(tmp_path / "e")]) == 2
    assert "was trained in the continuous world" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0 or not shutil.which("mount"), reason="mounting a small file system needs root")
@pytest.mark.parametrize("suffix", [".mp4", ".webm", ".avi"])
def test_a_video_on_a_full_disk_fails_at_the_first_failed_write_and_names_the_reason(tmp_path, suffix):
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)]).returncode:
        pytest.skip("this machine does not let tests mount a tmpfs")
    try:
        frames = 2000
        written = 0
        with pytest.raises(RenderError, match="no space left on device"):
            with VideoWriter(disk / f"v{suffix}", 30) as writer:
                for _ in range(frames):
                    writer.write(np.random.default_rng(written).integers(0, 255, (128, 128, 3), dtype=np.uint8))
                    written += 1
        assert written < frames  # raised by a write, not after every frame was rendered (OpenCV's silent drops)
        assert list(disk.iterdir()) == []  # no partial file, hidden or not
    finally:
        subprocess.run(["umount", str(disk)])


ROOT = Path(__file__).resolve().parents[3]


@pytest.mark.slow
def test_a_webm_prints_nothing_of_the_encoder(tmp_path):
    code = (
        "import numpy as np; from render.video import VideoWriter\n"
        f"with VideoWriter({str(tmp_path / 'v.webm')!r}, 10) as w:\n"
        "    [w.write(np.zeros((64, 64, 3), np.uint8)) for _ in range(5)]\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert run.returncode == 0 and run.stderr == "" and run.stdout == ""


@pytest.mark.slow
def test_sigterm_during_a_video_removes_its_temporary_file_and_says_so(tmp_path):
    out = tmp_path / "v.mp4"
    command = [sys.executable, "-m", "physics_minefield.lab.cli", "video", "--trials", "200", "--episodes", "400"]
    process = subprocess.Popen([*command, "--out", str(out), "--quiet"], stderr=subprocess.PIPE, text=True, cwd=ROOT)
    deadline = time.time() + 120
    while time.time() < deadline and not list(tmp_path.glob(".v.*")):
        time.sleep(0.05)
    assert list(tmp_path.glob(".v.*")), "the video never started"
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143
    assert err.strip() == f"minefield: stopped; {out} was not written (nothing half-made is left)"
    assert list(tmp_path.iterdir()) == []
