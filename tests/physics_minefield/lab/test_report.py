"""Tests of physics_minefield.lab.report: index.html, the run report and explain."""

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import cv2
import pytest
from helpers.commands import TINY, run_main

from falcon_core import TDFalcon
from physics_minefield.lab.cli import main
from physics_minefield.lab.report import distribution, row, write_index


@pytest.fixture(scope="module")
def demo_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--trials", "40", "--episodes", "1", "--out", str(folder), "--quiet"]) == 0
    return folder


@pytest.mark.slow
def test_the_page_shows_every_report_figure_and_video(demo_folder):
    page = (demo_folder / "index.html").read_text()
    assert "<h1>Demo: direct code access, 40 trials</h1>" in page
    assert 'src="learning_curve.png"' in page and 'src="episodes.mp4"' in page
    assert "http" not in re.sub(r"<!DOCTYPE[^>]*>", "", page)  # nothing fetched from the network


def test_a_report_places_its_own_figures_and_the_rest_are_listed(tmp_path):
    (tmp_path / "study.md").write_text("# Study\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n![curve](curve.png)\n")
    for name in ("curve.png", "other.png"):
        (tmp_path / name).write_bytes(b"")
    page = write_index(tmp_path).read_text()
    assert "<table>" in page and page.count('src="curve.png"') == 1 and 'src="other.png"' in page


def test_report_command_writes_the_page_and_refuses_a_missing_folder(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 0
    assert (tmp_path / "index.html").exists()
    assert main(["report", str(tmp_path / "missing")]) == 2


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


CHECK = """<script>
window.addEventListener('load', () => setTimeout(() => {
  const images = [...document.images].map(i => i.complete && i.naturalWidth > 0);
  const videos = [...document.querySelectorAll('video')].map(v => v.readyState >= 1 && v.videoWidth > 0);
  document.body.setAttribute('data-check', JSON.stringify({images, videos}));
}, 2000));
</script></body>"""


@pytest.mark.slow
@pytest.mark.skipif(
    CHROMIUM is None and os.environ.get("FALCON_REQUIRE_BROWSER") != "1", reason="no Chromium on this machine"
)
def test_in_a_real_browser_every_figure_and_video_loads_and_the_page_is_not_blank(demo_folder, tmp_path):
    assert CHROMIUM, "FALCON_REQUIRE_BROWSER=1 but no chromium on PATH"
    probe = demo_folder / "check.html"
    probe.write_text((demo_folder / "index.html").read_text().replace("</body>", CHECK))
    profile = ["--user-data-dir=" + str(tmp_path / "profile")]
    dom = subprocess.run(
        [CHROMIUM, *FLAGS, *profile, "--virtual-time-budget=10000", "--dump-dom", probe.as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
    ).stdout
    found = re.search(r'data-check="([^"]*)"', dom)
    assert found, dom[-2000:]
    check = json.loads(found.group(1).replace("&quot;", '"'))
    assert check["images"] and all(check["images"]), check
    assert check["videos"] and all(check["videos"]), check
    shot = tmp_path / "page.png"
    subprocess.run(
        [
            CHROMIUM,
            *FLAGS,
            *profile,
            f"--screenshot={shot}",
            "--window-size=900,700",
            (demo_folder / "index.html").as_uri(),
        ],
        capture_output=True,
        timeout=120,
    )
    image = cv2.imread(str(shot))
    assert image is not None and image.shape[:2] == (700, 900)
    assert image.std() > 10  # text and a figure, not a blank page


@pytest.mark.slow
def test_plots_leave_the_callers_matplotlib_backend_alone(tmp_path):
    code = textwrap.dedent(
        f"""
        import matplotlib
        matplotlib.use("svg")
        from render.plots import plot_bands
        plot_bands({{"x": ([0, 1], [0.0, 1.0], [0.0, 0.0])}}, {str(tmp_path / "p.png")!r}, "x", "y", "t")
        print(matplotlib.get_backend())
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "svg" and (tmp_path / "p.png").exists()


RULES = Path(__file__).resolve().parents[3] / "examples" / "minefield_rules.toml"


@pytest.mark.slow
def test_train_from_the_shipped_rules_and_explain_the_agent(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        run_main(
            [
                "train",
                "--rules",
                str(RULES),
                "--trials",
                "20",
                "--evaluation-episodes",
                "5",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    saved = json.loads((out / "config.json").read_text())["config"]
    assert len(saved["rules"]) == 9
    agent = TDFalcon.load(out / "agent-run0.npz")
    assert agent.n_nodes >= 9
    capsys.readouterr()
    assert run_main(["explain", str(out / "agent-run0.npz"), "--out", str(tmp_path / "explained")]) == 0
    printed = capsys.readouterr().out
    assert "most used" in printed and "THEN" in printed
    report = (tmp_path / "explained" / "rules.md").read_text()
    every_rule, inserted = report.split("## The 9 inserted rules")
    assert sum(line.startswith("| ") and "IF" in line for line in every_rule.splitlines()) == agent.n_nodes
    assert sum(line.startswith("| ") and "IF" in line for line in inserted.splitlines()) == 9
    assert (tmp_path / "explained" / "rules.png").stat().st_size > 1000


@pytest.mark.slow
def test_explain_reads_the_field_size_from_the_agent_and_refuses_what_changes_nothing(saved, tmp_path, capsys):
    grid = str(saved / "grid" / "agent-run0.npz")
    assert run_main(["explain", grid, "--out", str(tmp_path / "ok")]) == 0  # trained on 6 cells: read as such
    assert run_main(["explain", grid, "--size", "8", "--out", str(tmp_path / "e")]) == 2
    assert "6 cells a side" in capsys.readouterr().err
    assert run_main(["explain", grid, "--mines", "3", "--out", str(tmp_path / "e")]) == 2  # not an option of explain
    assert "unrecognized arguments: --mines" in capsys.readouterr().err


@pytest.mark.slow
def test_explain_tells_what_learning_did_to_each_inserted_rule(tmp_path, capsys):
    rules = Path(__file__).resolve().parents[3] / "examples" / "minefield_rules.toml"
    out = tmp_path / "from-rules"
    args = ["train", "--rules", str(rules), "--trials", "60", "--evaluation-episodes", "0", "--quiet"]
    assert run_main([*args, "--out", str(out)]) == 0
    capsys.readouterr()
    assert run_main(["explain", str(out / "agent-run0.npz"), "--out", str(tmp_path / "e")]) == 0
    head = capsys.readouterr().out.splitlines()[0]
    counts = dict((w, int(n)) for n, w in re.findall(r"(\d+) (unchanged|refined|abandoned)", head))
    assert head.startswith("inserted rules:") and sum(counts.values()) == 9  # the nine rules of the file
    report = (tmp_path / "e" / "rules.md").read_text()
    assert "## The 9 inserted rules" in report and report.count("| refined |") == counts["refined"]


@pytest.mark.slow
def test_explain_tells_which_inserted_rules_are_still_held(tmp_path, capsys):
    rules = Path(__file__).resolve().parents[3] / "examples" / "minefield_rules.toml"
    out = tmp_path / "held"
    args = ["train", "--rules", str(rules), "--preset", "knowledge", "--trials", "60", "--evaluation-episodes", "0"]
    assert run_main([*args, "--quiet", "--out", str(out)]) == 0
    from falcon_core import load_agent

    held = load_agent(out / "agent-run0.npz").art.held[:9]
    assert run_main(["explain", str(out / "agent-run0.npz"), "--out", str(tmp_path / "e")]) == 0
    report = (tmp_path / "e" / "rules.md").read_text()
    rows = [line for line in report.splitlines() if re.match(r"\| \d+ \| \d+ \| \w+ \| (held|released) \|", line)]
    assert len(rows) == 9 and [row.split(" | ")[3] == "held" for row in rows] == held.tolist()


@pytest.mark.slow
def test_a_train_folder_gets_a_page_with_its_runs_curve_rules_and_files(tmp_path, capsys):
    out = tmp_path / "out"
    assert run_main(["train", "--runs", "2", "--out", str(out), "--trials", "40", *TINY]) == 0
    report = (out / "report.md").read_text()
    assert "| 0 |" in report and "| 1 |" in report and "![learning curve](learning_curve.png)" in report
    assert "rules of run 0's agent" in report and (out / "rules" / "rules.md").exists()
    assert all(f"[{name}]({name})" in report for name in ("config.json", "summary.json", "agent-run1.npz"))
    (out / "report.md").unlink()
    (out / "index.html").unlink()
    assert run_main(["report", str(out)]) == 0  # a train folder's page is made again from its results
    page = (out / "index.html").read_text()
    assert "learning_curve.png" in page and "rules/rules.png" in page and "What to try next" in page


def test_a_report_calls_a_deep_baseline_s_size_weights():
    summary = {
        "config": {"agent": "ppo"},
        "late_success_per_run": [0.9],
        "late_nodes_per_run": [9733],
        "trials_to_90_per_run": [None],
        "greedy_per_run": [],
        "late": {"us_agent": {"mean": 800.0}},
    }
    assert "9733, 9733 weights" in row("PPO", "0", distribution([summary]))
    summary["config"]["agent"] = "da"
    assert "| 9733, 9733 |" in row("DA", "0", distribution([summary]))
    from physics_minefield.lab.studies.noise_sweep import _size_label

    assert _size_label(("da", "ppo@map", "scripted")) == "size: nodes, weights"  # the sweep's size axis too
