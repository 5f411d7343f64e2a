"""Sphinx configuration of the td-falcon-minefield documentation (MyST Markdown pages, furo theme).

Build offline with warnings as errors: ``python -m sphinx -W --keep-going -b html docs docs/_build/html``.
"""

from __future__ import annotations

import importlib.util
import sys
from importlib import metadata
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))  # the project's own extension: generated tables and API pages
sys.path.insert(0, str(HERE.parent))  # the package from the checkout when it is not installed

project = "td-falcon-minefield"
author = "td-falcon-minefield authors"
copyright = "2026, td-falcon-minefield authors"
try:
    release = metadata.version("td-falcon-minefield")
except metadata.PackageNotFoundError:  # a checkout that is not installed: read pyproject.toml
    import tomllib

    release = tomllib.loads((HERE.parent / "pyproject.toml").read_text())["project"]["version"]
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinxarg.ext",
    "falcon_docs",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**/.ipynb_checkpoints"]
templates_path: list[str] = []
smartquotes = False  # an option's "--config" stays two hyphens, not an en dash

# MyST: the pages are GitHub Markdown with $...$ maths in explanation/method.md, headings linked as anchors
myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# autodoc: members in source order, the signature's annotations in the description, nothing imported twice
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_preserve_defaults = False  # True reparses every function's source: seconds of the build
# the deep baselines' and the tuner's packages are optional extras: mocked only where they are not installed
autodoc_mock_imports = [
    name
    for name in ("torch", "stable_baselines3", "sb3_contrib", "optuna", "dask", "distributed", "tomli_w")
    if importlib.util.find_spec(name) is None
]
napoleon_google_docstring = True
napoleon_numpy_docstring = True

html_theme = "furo"
html_title = f"td-falcon-minefield {release}"
html_static_path: list[str] = []
html_theme_options = {"navigation_with_keys": True}
