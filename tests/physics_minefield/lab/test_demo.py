"""Tests of physics_minefield.lab.demo: the main job."""

import pytest
from helpers.commands import run_main


def test_demo_with_a_bad_seed_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "demo"
    assert run_main(["demo", "--seed", "-1", "--out", str(out)]) == 2
    assert not out.exists()


def test_demo_without_video_removes_an_earlier_video(tmp_path):
    out = tmp_path / "demo"
    out.mkdir()
    (out / "episodes.mp4").write_bytes(b"old")
    assert run_main(["demo", "--trials", "20", "--no-video", "--quiet", "--out", str(out)]) == 0
    assert not (out / "episodes.mp4").exists() and (out / "learning_curve.png").exists()


@pytest.mark.slow
def test_the_demo_page_says_what_was_run_and_links_every_file(tmp_path):
    from physics_minefield.lab.demo import demo

    demo(tmp_path, trials=30, episodes=1, progress=False)
    page = (tmp_path / "index.html").read_text()
    assert "16 x 16 cells with 10 mines" in page and "How to read the pictures" in page
    assert "What to try next" in page and "minefield noise-sweep" in page
    for name in ("agent.npz", "trials.csv", "config.json", "episodes.mp4", "learning_curve.png"):
        assert f'href="{name}"' in page, name
