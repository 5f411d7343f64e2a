"""The documentation: the site builds with warnings as errors, every public class, function, method and property
of every module has a docstring, every
relative link of the README and the docs' pages points at a file that exists, and every results page and note
says in its first paragraph whether its figures are of today's default.

The site's build needs the ``docs`` extra (``pip install -e ".[docs]"``); without it that test is skipped,
unless ``FALCON_REQUIRE_DOCS=1`` (as CI sets it), where it fails.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PACKAGES = ("falcon_core", "physics_minefield", "physics_minefield.lab", "render")
SPHINX_PACKAGES = ("sphinx", "furo", "myst_parser", "sphinxarg")


def require_sphinx() -> None:
    """Skip (or fail, under FALCON_REQUIRE_DOCS=1) when the docs extra is not installed."""
    missing = [name for name in SPHINX_PACKAGES if importlib.util.find_spec(name) is None]
    if not missing:
        return
    reason = f"the docs extra is not installed ({', '.join(missing)} missing): pip install -e '.[docs]'"
    if os.environ.get("FALCON_REQUIRE_DOCS") == "1":
        pytest.fail(f"FALCON_REQUIRE_DOCS=1 but {reason}")
    pytest.skip(reason)


@pytest.mark.slow
def test_the_site_builds_with_warnings_as_errors(tmp_path):
    require_sphinx()
    html = tmp_path / "html"
    command = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html"]
    command += ["-d", str(tmp_path / "doctrees"), str(DOCS), str(html)]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"the docs build failed:\n{done.stdout[-4000:]}\n{done.stderr[-8000:]}"
    # the generated parts are there: every parameter, every subcommand, the reference of TDFalcon
    from falcon_core.parameters import FalconParameters
    from physics_minefield.lab.cli import parser

    parameters = (html / "reference" / "parameters.html").read_text()
    for name in FalconParameters.__dataclass_fields__:
        assert f">{name}<" in parameters, f"parameter {name} is not in the generated table"
    from falcon_core.presets import PRESETS
    from physics_minefield.noise import BUILT_IN  # the package's own (a test may register more in this process)

    presets = (html / "reference" / "presets.html").read_text()
    for name in [*PRESETS, *sorted(BUILT_IN)]:
        assert f">{name}<" in presets, f"{name} is not in the generated tables of presets and noise models"
    cli = (html / "reference" / "cli.html").read_text()
    subparsers = next(action for action in parser()._actions if action.__class__.__name__ == "_SubParsersAction")
    for command_name in subparsers.choices:
        assert f'id="minefield-{command_name}"' in cli, f"subcommand {command_name} is not on the CLI page"
    api = (html / "reference" / "api" / "falcon_core.td_falcon.TDFalcon.html").read_text()
    assert 'id="falcon_core.td_falcon.TDFalcon"' in api


def public_objects() -> list[tuple[str, str, object]]:
    """(package, name, object) of every public class and function: ``__all__``, else what the package defines."""
    out = []
    for package in PACKAGES:
        module = importlib.import_module(package)
        if hasattr(module, "__all__"):
            names = list(module.__all__)
        else:
            names = [
                name
                for name, value in vars(module).items()
                if not name.startswith("_") and getattr(value, "__module__", "").startswith(package)
            ]
        for name in names:
            value = getattr(module, name)
            if inspect.isclass(value) or inspect.isfunction(value):  # data (PRESETS) is documented on its page
                out.append((package, name, value))
    return out


@pytest.mark.parametrize("package, name, value", public_objects(), ids=lambda v: v if isinstance(v, str) else "")
def test_every_public_name_has_a_docstring(package, name, value):
    doc = value.__doc__  # its own, not one inherited from a base class (inspect.getdoc would find that)
    assert doc and doc.strip(), f"{package}.{name} has no docstring"


def module_members() -> list[tuple[str, type | None, object]]:
    """(dotted name, the class it is a member of or None, object) of every public class, function, method and
    property defined in a public module of the packages: what the generated reference pages list."""
    import pkgutil

    out = []
    for package in ("falcon_core", "physics_minefield", "render"):
        root = importlib.import_module(package)
        names = [package] + [
            info.name
            for info in pkgutil.walk_packages(root.__path__, package + ".")
            if not info.name.rsplit(".", 1)[-1].startswith("_")
        ]
        for module_name in names:
            module = importlib.import_module(module_name)
            for name, value in vars(module).items():
                if name.startswith("_") or getattr(value, "__module__", None) != module_name:
                    continue
                if not (inspect.isclass(value) or inspect.isfunction(value)):
                    continue
                out.append((f"{module_name}.{name}", None, value))
                if inspect.isclass(value):
                    for member, raw in vars(value).items():
                        if not member.startswith("_") and (inspect.isfunction(raw) or isinstance(raw, property)):
                            out.append((f"{module_name}.{name}.{member}", value, raw))
    return out


def documented(dotted: str, owner: type | None, value: object) -> bool:
    """Whether a member has a docstring: its own, or that of the member it implements in a base class of
    ``owner`` (what autodoc shows for it)."""
    if owner is not None:
        member = dotted.rsplit(".", 1)[1]
        for klass in inspect.getmro(owner):
            raw = vars(klass).get(member)
            doc = raw.fget.__doc__ if isinstance(raw, property) else getattr(raw, "__doc__", None)
            if raw is not None and doc and doc.strip():
                return True
        return False
    return bool((value.__doc__ or "").strip())


def test_every_public_member_of_every_module_has_a_docstring():
    members = module_members()
    missing = [dotted for dotted, owner, value in members if not documented(dotted, owner, value)]
    assert len(members) > 300, f"only {len(members)} members found: the walk missed modules"
    assert not missing, f"{len(missing)} public members have no docstring: {missing}"


def test_the_docstring_check_sees_a_missing_docstring():
    class Bare:
        def verb(self) -> None:
            pass

    assert not documented("module.Bare.verb", Bare, Bare.verb) and not documented("module.Bare", None, Bare)
    Bare.verb.__doc__ = "Do the verb."
    assert documented("module.Bare.verb", Bare, Bare.verb)


LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)
PAGES = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted(DOCS.glob("**/*.md"))]


def relative_links(path: Path) -> list[str]:
    """The targets of a Markdown page's links and images that are not URLs or anchors (code blocks left out)."""
    text = FENCE.sub("", path.read_text())
    text = re.sub(r"`[^`\n]*`", "", text)  # inline code is not a link
    targets = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue
        targets.append(target)
    return targets


@pytest.mark.parametrize(
    "page",
    [page for page in PAGES if page.exists() and "_build" not in page.parts and "api" not in page.parts],
    ids=lambda page: str(page.relative_to(ROOT)),
)
def test_every_relative_link_points_at_a_file(page):
    missing = []
    for target in relative_links(page):
        path = target.split("#", 1)[0]
        if path and not (page.parent / path).exists():
            missing.append(target)
    assert not missing, f"{page.relative_to(ROOT)} links to files that do not exist: {missing}"


#: the pages of measured results: each says in its first paragraph which agent its figures are of
RESULT_PAGES = sorted([*(DOCS / "results").glob("*.md"), *(DOCS / "notes").glob("*.md")])


@pytest.mark.parametrize("page", RESULT_PAGES, ids=lambda page: str(page.relative_to(ROOT)))
def test_a_results_page_names_today_s_default_in_its_first_paragraph(page):
    # no page's results describe an agent other than today's default without saying so first
    body = page.read_text().split("\n\n")
    assert body[0].startswith("# ") and len(body) > 1, f"{page.name}: a title, then a first paragraph"
    first = " ".join(body[1].split())
    assert re.search(r"today's defaults?\b", first, re.I), f"{page.name} does not say whose results it gives: {first!r}"


def test_the_results_pages_are_found():
    assert len(RESULT_PAGES) >= 15


def test_the_link_checker_sees_links():
    # the README links into docs/: a checker that finds no link checks nothing
    assert "docs/extending.md" in relative_links(ROOT / "README.md")


def test_the_version_lives_in_pyproject_and_the_readme_and_changelog_name_it():
    import tomllib

    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    citation = re.search(r"version\s*=\s*\{([^}]*)\}", (ROOT / "README.md").read_text())
    assert citation and citation.group(1) == version, f"the README's citation says {citation and citation.group(1)}"
    headings = re.findall(r"^## (\S+)", (ROOT / "CHANGELOG.md").read_text(), re.M)
    assert version in headings, f"CHANGELOG.md has no section for {version}: {headings}"
    conf = (DOCS / "conf.py").read_text()
    assert "metadata.version" in conf  # the site reads it, never a copy
