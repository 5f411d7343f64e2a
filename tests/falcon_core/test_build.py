"""The package's own build: with a C compiler that fails, it still installs, on the NumPy backend.

Builds a wheel of a copy of the sources with ``CC=/bin/false`` (no build isolation, so nothing is
downloaded), installs it into a folder and imports it from there. Before the fix ``cythonize()``
dropped the extension's ``optional`` flag and the build failed.
"""

import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SKIP = shutil.ignore_patterns(".git", ".venv", ".ci-venv", "build", "*.egg-info", "*.so", "*.c", "__pycache__")


@pytest.mark.slow
def test_a_failing_compiler_gives_a_numpy_only_install_with_one_warning(tmp_path):
    pytest.importorskip("Cython")
    source = tmp_path / "src"
    for name in ("falcon_core", "physics_minefield", "render"):
        shutil.copytree(ROOT / name, source / name, ignore=SKIP)
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy(ROOT / name, source / name)
    wheels = tmp_path / "wheels"
    env = {**os.environ, "CC": "/bin/false", "PIP_NO_INPUT": "1"}
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", str(wheels), str(source)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert build.returncode == 0, build.stdout[-2000:] + build.stderr[-2000:]
    (wheel,) = wheels.glob("*.whl")
    assert not [n for n in zipfile.ZipFile(wheel).namelist() if n.endswith((".so", ".pyd"))]
    target = tmp_path / "site"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--target", str(target), str(wheel)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert install.returncode == 0, install.stderr[-2000:]
    probe = (
        "import warnings, numpy as np\n"
        "from falcon_core import TDFalcon, backend\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        "    agent = TDFalcon(2, n_actions=3, seed=0)\n"
        "print(backend(), agent.backend, len(caught), str(caught[0].message))\n"
        "agent.learn(np.array([0.1, 0.9]), 1, 1.0, np.array([0.1, 0.9]), True)\n"
    )
    # -S: no site hooks, so an editable install of the checkout cannot shadow the wheel; the site folders
    # come after the wheel's folder for NumPy
    path = os.pathsep.join([str(target), *site.getsitepackages()])
    run = subprocess.run(
        [sys.executable, "-S", "-c", probe],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": path},
        timeout=120,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.startswith("numpy numpy 1 ")
    assert "40 times slower" in run.stdout
