"""A results folder as one page to look at: ``index.html`` with its reports, figures and videos.

The page is self-contained in the sense that matters for results: inline style, no script and
nothing fetched from the network, every figure and video linked by its path relative to the
page. It opens offline, and from a copy of the folder fetched from a remote machine. Reports
(``*.md``) are converted with Python-Markdown; figures are the folder's PNG files, videos its
browser-playable files (H.264 ``.mp4`` and VP8 ``.webm``).
"""

from __future__ import annotations

import html
import os
import re
import sys
from pathlib import Path

from physics_minefield.lab.storage import atomic_write_text

VIDEO_TYPES = {".mp4": "video/mp4", ".webm": "video/webm"}
DEPTH = 2  # folders below the page searched for figures and videos (a study's arms and seed groups)
STYLE = """
body { font-family: system-ui, sans-serif; margin: 2rem auto; max-width: 72rem; padding: 0 1rem; color: #222; }
h1, h2, h3 { font-weight: 600; } table { border-collapse: collapse; margin: 1rem 0; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.25rem 0.5rem; text-align: left; } th { background: #f2f0ea; }
figure { display: inline-block; margin: 0 1rem 1rem 0; vertical-align: top; }
figure img, figure video { max-width: 34rem; width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85rem; color: #555; } code { background: #f4f4f4; padding: 0 0.2rem; }
section img { max-width: 100%; height: auto; }
"""


def publish(root: Path, name: str, text: str, progress: bool, what: str = "") -> str:
    """Write a study's report ``root/name`` (atomically) and the folder's index.html; return the text."""
    atomic_write_text(root / name, text)
    write_index(root)
    if progress:
        print(f"wrote {root / name}{what}", file=sys.stderr)
    return text


def write_index(folder: str | os.PathLike, title: str | None = None) -> Path:
    """Write ``folder/index.html`` from the reports, figures and videos in the folder; return its path."""
    import markdown

    root = Path(folder)
    reports = sorted(p for p in root.glob("*.md"))
    shown: set[str] = set()
    body = []
    for report in reports:
        text = report.read_text(encoding="utf-8")
        shown |= set(re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text))  # figures a report places itself
        body.append(f'<section id="{html.escape(report.stem)}">')
        body.append(markdown.markdown(text, extensions=["tables", "fenced_code"], output_format="html"))
        body.append("</section>")
    figures = [p for p in _files(root, {".png"}) if _relative(p, root) not in shown]
    if figures:
        body.append("<h2>Figures</h2>")
        body += [_figure(p, root) for p in figures]
    videos = _files(root, set(VIDEO_TYPES))
    if videos:
        body.append("<h2>Videos</h2>")
        body += [_video(p, root) for p in videos]
    if not body:
        body.append("<p>No reports, figures or videos in this folder yet.</p>")
    heading = title or (reports[0].stem if reports else root.resolve().name)
    page = (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(heading)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n"
        + "\n".join(body)
        + "\n</body>\n</html>\n"
    )
    return atomic_write_text(root / "index.html", page)


def _files(root: Path, suffixes: set[str]) -> list[Path]:
    """Files with these suffixes in ``root`` and up to ``DEPTH`` folders below, in a stable order."""
    found = []
    for path in sorted(root.rglob("*")):
        depth = len(path.relative_to(root).parts) - 1
        if path.is_file() and path.suffix.lower() in suffixes and depth <= DEPTH and not path.name.startswith("."):
            found.append(path)
    return found


def _relative(path: Path, root: Path) -> str:
    return path.relative_to(root).as_posix()


def _figure(path: Path, root: Path) -> str:
    name = html.escape(_relative(path, root))
    return f'<figure><img src="{name}" alt="{name}" loading="lazy"><figcaption>{name}</figcaption></figure>'


def _video(path: Path, root: Path) -> str:
    name = html.escape(_relative(path, root))
    kind = VIDEO_TYPES[path.suffix.lower()]
    return (
        f'<figure><video controls preload="metadata" src="{name}" type="{kind}"></video>'
        f"<figcaption>{name}</figcaption></figure>"
    )
