"""Videos (video.py, and the recordings that write them): frame counts, codec, content, tiles, and clean failures."""

import re
import subprocess

import imageio_ffmpeg
import numpy as np
import pytest

from falcon_core import TDFalcon
from physics_minefield import MinefieldEnv
from physics_minefield.lab.recording import VideoSettings, record_video
from render.errors import RenderError
from render.video import VideoWriter

SETTINGS = VideoSettings(fps=10, size=128, move_seconds=0.3, end_seconds=0.5)  # 3 frames a move, 5 end frames


def decode(path):
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8).reshape(meta["size"][1], meta["size"][0], 3) for f in reader]
    return meta, frames


def codec(path) -> str:
    probe = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)], capture_output=True, text=True
    )
    return re.search(r"Video: (\w+)", probe.stderr).group(1)


@pytest.mark.slow
def test_mp4_has_the_expected_frames_codec_and_content(tmp_path, agent):
    out = tmp_path / "episodes.mp4"
    info = record_video(agent, MinefieldEnv(), out, episodes=2, seed=4, settings=SETTINGS, progress=False)
    expected = sum(m * SETTINGS.frames_per_move for m in info["moves"]) + 2 * SETTINGS.end_frames
    meta, frames = decode(out)
    assert info["frames"] == expected == len(frames)
    assert codec(out) == "h264"
    assert all(f.std() > 5 for f in frames)
    per_move = SETTINGS.frames_per_move
    decisions = frames[per_move - 1 : info["moves"][0] * per_move : per_move]
    assert all(np.abs(a.astype(int) - b).sum() > 0 for a, b in zip(decisions, decisions[1:]))


@pytest.mark.parametrize("suffix", [".webm", ".avi"])
def test_opencv_formats(tmp_path, suffix):
    out = tmp_path / f"v{suffix}"
    with VideoWriter(out, fps=10) as writer:
        for i in range(6):
            writer.write(np.full((64, 64, 3), 40 * i, dtype=np.uint8))
    assert out.stat().st_size > 0


def test_wrong_extension_odd_size_and_unwritable_path_fail_cleanly(tmp_path):
    with pytest.raises(RenderError, match="extension"):
        VideoWriter(tmp_path / "v.gif")
    with pytest.raises(RenderError, match="does not exist"):
        VideoWriter(tmp_path / "missing" / "v.mp4")
    out = tmp_path / "v.mp4"
    with pytest.raises(RenderError, match="even"):
        with VideoWriter(out) as writer:
            writer.write(np.zeros((65, 64, 3), dtype=np.uint8))
    with pytest.raises(RenderError, match="expected 64x64"):
        with VideoWriter(out) as writer:
            writer.write(np.zeros((64, 64, 3), dtype=np.uint8))
            writer.write(np.zeros((32, 32, 3), dtype=np.uint8))
    with pytest.raises(RenderError, match="uint8"):
        with VideoWriter(out) as writer:
            writer.write(np.zeros((64, 64, 4), dtype=np.uint8))
    assert list(tmp_path.iterdir()) == []


def test_tiled_video(tmp_path, agent):
    out = tmp_path / "tiled.mp4"
    info = record_video(agent, MinefieldEnv(), out, episodes=4, seed=1, settings=SETTINGS, grid=(2, 2), progress=False)
    meta, frames = decode(out)
    assert meta["size"] == (256, 256) and len(frames) == info["frames"]
    assert len(frames) == max(m * SETTINGS.frames_per_move for m in info["moves"]) + SETTINGS.end_frames


def test_a_comparison_video_has_a_tile_per_agent_on_the_same_field(tmp_path):
    """Two agents, one noisy field: two tiles side by side whose mines are drawn in the same places."""
    from physics_minefield.lab.config import ExperimentConfig
    from physics_minefield.lab.env_config import EnvConfig
    from physics_minefield.lab.recording import record_comparison
    from render.draw import MINE

    config = ExperimentConfig(env=EnvConfig(noise="sonar_gauss=0.5"))
    agents = {"DA": TDFalcon(13, n_actions=5, seed=0), "AE": TDFalcon(13, n_actions=5, seed=1, selection="enumerate")}
    out = tmp_path / "compare.mp4"
    info = record_comparison(agents, config, out, episodes=1, seed=4, settings=VideoSettings(fps=10, size=128))
    assert set(info["outcomes"]) == {"DA", "AE"}
    meta, frames = decode(out)
    assert tuple(meta["size"]) == (256, 128)
    first = frames[0]
    left, right = first[:, :128].astype(int), first[:, 128:].astype(int)
    mines = [np.all(np.abs(tile - np.array(MINE)) < 25, axis=2)[20:] for tile in (left, right)]  # below the HUD
    overlap = (mines[0] & mines[1]).sum() / max((mines[0] | mines[1]).sum(), 1)
    assert mines[0].sum() > 50 and overlap > 0.8
