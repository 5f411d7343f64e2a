"""Tests of physics_minefield.lab.storage: atomic writes, writable targets and the source hash."""

import importlib.util
import json
import os
from pathlib import Path

import pytest
from helpers.commands import TINY, run_main

from physics_minefield.lab import storage


@pytest.mark.parametrize("target", ["/proc/x.mp4", "/proc/x.png"])
def test_an_unwritable_target_is_named_as_asked(target, capsys):
    command = ["snapshot", "--out", target] if target.endswith(".png") else ["video", "--out", target]
    if command[0] == "video":
        command += ["--trials", "5", "--episodes", "1", "--quiet"]
    assert run_main(command) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"could not write {target}" in err[0] and "/proc/." not in err[0]


@pytest.mark.slow
def test_a_full_disk_loses_no_run_file_silently(tmp_path, capsys):
    """A file-size limit stands in for a full disk: every write past it fails, as ENOSPC would."""
    import resource
    import signal
    import subprocess
    import sys

    code = (
        "import resource, signal, sys\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))\n"
        "from physics_minefield.lab.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    del resource, signal
    out = tmp_path / "full"
    args = ["train", "--trials", "1000", "--evaluation-episodes", "0", "--out", str(out), *TINY]
    run = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)
    assert run.returncode == 2
    err = run.stderr.strip().splitlines()
    assert len(err) == 1 and "could not write" in err[0] and str(out) in err[0]
    leftovers = [p.name for p in out.rglob("*") if p.is_file() and p.name.startswith(".") and "lock" not in p.name]
    assert leftovers == []
    if (out / "runs").exists():
        assert not list((out / "runs").glob("run*.csv"))  # nothing partial under a finished name
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["trials"] == 1000
    assert os.path.getsize(out / "config.json") > 0


def test_the_source_hash_covers_sources_and_not_build_outputs(tmp_path, monkeypatch):
    """A rebuild (a reinstall with an extra) changes the compiled modules, not the sources: the same hash, so its
    results resume; an edit of a Cython declaration file changes it."""
    package = tmp_path / "made_here"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "_kernel.pxd").write_text("cdef int n\n")
    module = package / "_kernel.cpython-311-x86_64-linux-gnu.so"
    module.write_bytes(b"compiled once")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(storage, "SOURCE_PACKAGES", ("made_here",))
    before = storage.source.__wrapped__()["sha256"]
    module.write_bytes(b"compiled again")
    (package / "_kernel.c").write_text("/* generated again */")
    assert storage.source.__wrapped__()["sha256"] == before
    (package / "_kernel.pxd").write_text("cdef int m\n")
    assert storage.source.__wrapped__()["sha256"] != before


ROOT = Path(__file__).resolve().parents[3]


def test_a_quick_benchmark_writes_apart_from_the_committed_figures():
    spec = importlib.util.spec_from_file_location("benchmark_run", ROOT / "benchmarks" / "run.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.default_out(quick=False) == "benchmarks/results.json"
    assert Path(module.default_out(quick=True)).parent != Path("benchmarks")
