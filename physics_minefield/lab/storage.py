"""Writing results so that nothing is lost: atomic files, CSV tables, and the versions of a run."""

from __future__ import annotations

import csv
import functools
import hashlib
import importlib
import io
import json
import os
import platform
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Sequence
from importlib import metadata
from pathlib import Path

from falcon_core import ParameterError
from falcon_core.io import atomic_write

PACKAGES = (
    "td-falcon-minefield",
    "numpy",
    "pymunk",
    "gymnasium",
    "opencv-python-headless",
    "imageio-ffmpeg",
    "matplotlib",
)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    return atomic_write(path, lambda handle: handle.write(data))


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write text atomically (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, data: object) -> Path:
    """Write JSON atomically, indented, with a final newline."""
    return atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False) + "\n")


def atomic_write_csv(path: str | os.PathLike, columns: Sequence[str], rows: Iterable[dict]) -> Path:
    """Write a CSV table with the given columns atomically."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: row[c] for c in columns})
    return atomic_write_text(path, buffer.getvalue())


def read_csv(path: str | os.PathLike) -> list[dict]:
    """Read a CSV table as a list of dicts of strings."""
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def versions() -> dict:
    """Python, platform and the versions of the packages a result depends on."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


#: the packages whose code makes a run's results (their .py and .pyx files and compiled modules are hashed)
SOURCE_PACKAGES = ("falcon_core", "physics_minefield", "render")


@functools.cache
def source() -> dict:
    """Which code made a result: a SHA-256 of the packages' sources and, in a git checkout, the revision.

    The hash covers every ``.py``, ``.pyx`` and ``.pxd`` file of the three packages (paths and contents; the
    wheel ships the Cython sources beside the modules compiled from them), and no build output: a reinstall of
    the same sources, with or without an extra, hashes the same, so its results resume.
    """
    digest = hashlib.sha256()
    roots = [Path(importlib.import_module(name).__file__).parent for name in SOURCE_PACKAGES]
    for root in roots:
        for path in sorted(p for p in root.rglob("*") if p.suffix in SOURCE_SUFFIXES and "__pycache__" not in p.parts):
            digest.update(f"{root.name}/{path.relative_to(root).as_posix()}\0".encode())
            digest.update(path.read_bytes())
            digest.update(b"\0")
    return {"sha256": digest.hexdigest(), **_git_revision(roots[0].parent)}


SOURCE_SUFFIXES = (".py", ".pyx", ".pxd")  # the files a package's results are made by


def agents_digest(folder: str | os.PathLike) -> str:
    """A SHA-256 of the trained agents (``agent-run*.npz``) in ``folder``, names and contents: what a run that
    starts from their rules (``rules_from``) depends on besides the code."""
    digest = hashlib.sha256()
    for path in sorted(Path(folder).glob("agent-run*.npz")):
        digest.update(f"{path.name}\0".encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _git_revision(folder: Path) -> dict:
    """The git commit of a checkout holding the packages, and whether their files differ from it ({} otherwise)."""
    if not (folder / ".git").exists():
        return {}
    try:
        commit = subprocess.run(
            ["git", "-C", str(folder), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        changes = subprocess.run(
            ["git", "-C", str(folder), "status", "--porcelain", "--", *SOURCE_PACKAGES],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {}
    return {"git_commit": commit, "git_modified": bool(changes)}


def check_writable(folder: str | os.PathLike) -> Path:
    """Create ``folder`` if needed and make sure files can be written in it."""
    if not str(folder).strip():
        raise ParameterError(f"out={str(folder)!r} is not allowed: expected a folder's name (use . for this folder)")
    path = Path(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path, prefix=".write-check.", delete=True)
        probe.close()
    except OSError as error:
        raise OSError(f"out={str(folder)!r}: cannot write there ({error.strerror or error})") from None
    return path
