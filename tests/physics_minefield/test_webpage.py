"""``index.html``: a results folder's reports, figures and videos as one page, checked in a real browser.

The browser test opens the page in headless Chromium (installed by .ci/run; CI sets
FALCON_REQUIRE_BROWSER=1 so that a missing browser fails there), checks that every figure and
every video loads, and that a screenshot of the page is not blank.
"""

import json
import os
import re
import shutil
import subprocess

import cv2
import pytest

from physics_minefield.lab.cli import main
from physics_minefield.lab.webpage import write_index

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
