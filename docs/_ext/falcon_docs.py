"""The documentation's generated parts, read from the code so that they cannot drift from it.

- ``write_api_pages``: one page per package (``falcon_core``, ``physics_minefield``, ``physics_minefield.lab``,
  ``render``): its docstring, its public names, and every public module's members (autodoc), written into
  ``reference/api/`` when the build starts (a generated folder, like autosummary's).
- ``{dataclass-fields} falcon_core.parameters.FalconParameters``: a table of a dataclass's fields, their
  defaults, and their meaning from the ``#`` comments beside each field in its source (continuation
  comment lines, ``#   ...``, included).
- ``{presets-table}``: ``falcon_core.presets.PRESETS``, each preset's values, and its meaning from the
  presets module's docstring.
- ``markdown_in_docstrings``: the package's docstrings are reStructuredText, but the environments' cards
  (written as Gymnasium writes its own) hold Markdown headings and tables, and the equations write a norm as
  ``|x ^ w_j|``: read as such (headings as rubrics, tables as list-tables, a norm's bars escaped), not as
  reStructuredText substitutions. A docstring a method inherits from a class outside the package (Gymnasium's
  ``Env.step``) is replaced by a link to it.
- ``{noise-models-table}``: ``physics_minefield.noise.MODELS``, each model's levels and kind, and its
  formula from the noise module's docstring.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import io
import pkgutil
import re
import textwrap
import tokenize
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import Directive

#: the packages whose API the reference documents: (package, subpackages that have a page of their own)
PACKAGES = {
    "falcon_core": (),
    "physics_minefield": ("physics_minefield.lab",),
    "physics_minefield.lab": (),
    "render": (),
}
API_FOLDER = Path("reference") / "api"
#: classes with a page of their own (the agent a user builds), left out of their module's section
CLASS_PAGES = {"falcon_core.td_falcon.TDFalcon": "falcon_core"}


# ---------------------------------------------------------------- API pages


def public_modules(package: str) -> list[str]:
    """The package's public modules (no ``_private`` part), without the subpackages that have their own page."""
    own = PACKAGES.get(package, ())
    module = importlib.import_module(package)
    names = []
    for info in pkgutil.walk_packages(module.__path__, package + "."):
        parts = info.name.split(".")
        if any(part.startswith("_") for part in parts):
            continue
        if any(info.name == sub or info.name.startswith(sub + ".") for sub in own):
            continue
        names.append(info.name)
    return sorted(names)


def public_names(package: str) -> list[str]:
    """``__all__`` of the package, or its public classes and functions defined in it."""
    module = importlib.import_module(package)
    if hasattr(module, "__all__"):
        return list(module.__all__)
    return [
        name
        for name, value in vars(module).items()
        if not name.startswith("_")
        and (inspect.isclass(value) or inspect.isfunction(value))
        and getattr(value, "__module__", "").startswith(package)
    ]


def first_line(doc: str | None) -> str:
    """The first sentence-line of a docstring, or ''."""
    if not doc:
        return ""
    return inspect.cleandoc(doc).split("\n\n")[0].replace("\n", " ").strip()


def canonical(package: str, name: str) -> tuple[str, str]:
    """(role, target) of a public name: the object where it is defined."""
    value = getattr(importlib.import_module(package), name)
    if inspect.isclass(value) or inspect.isfunction(value):
        role = "py:class" if inspect.isclass(value) else "py:func"
        return role, f"{value.__module__}.{value.__qualname__}"
    return "py:data", f"{package}.{name}"


def _cell(text: str) -> str:
    """Text for a Markdown table cell: no pipes, no line breaks."""
    return text.replace("|", "\\|").replace("\n", " ")


def package_page(package: str) -> str:
    """The MyST source of a package's page: its docstring, its public names and its modules' pages."""
    lines = [
        f"# `{package}`",
        "",
        "```{eval-rst}",
        f".. automodule:: {package}",
        "   :no-members:",
        "```",
        "",
    ]
    names = public_names(package)
    if names:
        lines += ["## Public names", "", "| name | what it is |", "|---|---|"]
        module = importlib.import_module(package)
        for name in names:
            role, target = canonical(package, name)
            doc = first_line(getattr(getattr(module, name), "__doc__", None)) if role != "py:data" else ""
            lines.append(f"| {{{role}}}`{name} <{target}>` | {_cell(doc)} |")
        lines.append("")
    subpackages = list(PACKAGES.get(package, ()))
    if subpackages:
        lines += [
            "Subpackages with a page of their own: "
            + ", ".join(f"{{doc}}`{sub} <{sub}>`" for sub in subpackages)
            + ".",
            "",
        ]
    # autodoc writes reStructuredText (and the docstrings are reStructuredText): parsed as such, not as MyST;
    # one page a package (a page a module makes furo's navigation cost more than the rest of the build)
    own = {path: package_of for path, package_of in CLASS_PAGES.items() if package_of == package}
    if own:
        lines += ["```{toctree}", ":hidden:", "", *own, "```", ""]
    for module in public_modules(package):
        excluded = [path.rpartition(".")[2] for path in own if path.rpartition(".")[0] == module]
        lines += [f"## `{module}`", "", "```{eval-rst}", f".. automodule:: {module}"]
        if excluded:
            lines += [f"   :exclude-members: {', '.join(excluded)}", "```", ""]
            lines += [f"- {{py:class}}`{path}`: on a page of its own." for path in own if path.startswith(module)]
            lines.append("")
        else:
            lines += ["```", ""]
    return "\n".join(lines)


def class_page(path: str) -> str:
    """The MyST source of a class's own page."""
    name = path.rpartition(".")[2]
    return "\n".join(
        [
            f"# `{name}`",
            "",
            f"`{path}`, exported as `{path.split('.')[0]}.{name}`. Its keyword parameters are the fields of",
            "{doc}`FalconParameters </reference/parameters>`; a preset names a set of them",
            "({doc}`/reference/presets`).",
            "",
            "```{eval-rst}",
            f".. autoclass:: {path}",
            "```",
            "",
        ]
    )


def write_api_pages(app) -> None:
    """Write ``reference/api/*.md`` (only the files whose text changed, removing stale ones)."""
    folder = Path(app.srcdir) / API_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    pages = {}
    for package in PACKAGES:
        pages[package] = package_page(package)
    for path in CLASS_PAGES:
        pages[path] = class_page(path)
    for name, text in pages.items():
        path = folder / f"{name}.md"
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
    for path in folder.glob("*.md"):
        if path.stem not in pages:
            path.unlink()


# ---------------------------------------------------------------- tables


def inline(text: str) -> list[nodes.Node]:
    """Plain text with ``code`` spans as literals (the code's comments and docstrings write them so)."""
    out: list[nodes.Node] = []
    pieces = re.split(r"(``.+?``|`[^`]+`)", text)
    for piece in pieces:
        if not piece:
            continue
        if piece.startswith("`") and piece.endswith("`"):
            out.append(nodes.literal(text=piece.strip("`")))
        else:
            out.append(nodes.Text(piece))
    return out


def table(header: list[str], rows: list[list[list[nodes.Node] | str]], widths: list[int]) -> nodes.table:
    """A docutils table of paragraphs."""
    tab = nodes.table(classes=["generated-table"])
    group = nodes.tgroup(cols=len(header))
    tab += group
    for width in widths:
        group += nodes.colspec(colwidth=width)

    def row_of(cells):
        row = nodes.row()
        for cell in cells:
            entry = nodes.entry()
            para = nodes.paragraph()
            if isinstance(cell, str):
                para += inline(cell)
            else:
                para += cell
            entry += para
            row += entry
        return row

    head = nodes.thead()
    head += row_of(header)
    group += head
    body = nodes.tbody()
    for cells in rows:
        body += row_of(cells)
    group += body
    return tab


def field_comments(cls: type) -> dict[str, str]:
    """The ``#`` comment beside each field of a class, with its continuation lines (``#   ...``)."""
    source = textwrap.dedent(inspect.getsource(cls))
    tree = ast.parse(source)
    body = tree.body[0].body  # type: ignore[attr-defined]
    comments: dict[int, str] = {}
    code_lines: set[int] = set()
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            comments[token.start[0]] = token.string
        elif token.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT, tokenize.ENDMARKER):
            code_lines.add(token.start[0])
    out: dict[str, str] = {}
    for statement in body:
        if not (isinstance(statement, ast.AnnAssign) and isinstance(statement.target, ast.Name)):
            continue
        line = statement.end_lineno or statement.lineno
        parts = []
        if line in comments:
            parts.append(comments[line].lstrip("#").strip())
            following = line + 1
            while following in comments and following not in code_lines:
                parts.append(comments[following].lstrip("#").strip())
                following += 1
        out[statement.target.id] = " ".join(part for part in parts if part)
    return out


def value_text(value: object) -> str:
    """A default as the code writes it, floats shortened."""
    if isinstance(value, float):
        return repr(round(value, 6)) if value != 1 / 3 else "1/3"
    if isinstance(value, tuple):
        return "(" + ", ".join(value_text(item) for item in value) + ("," if len(value) == 1 else "") + ")"
    return repr(value)


def import_object(path: str):
    """The object at ``module.Name``."""
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(module), name)


class DataclassFields(Directive):
    """``{dataclass-fields} module.Class``: name, default and meaning of every field."""

    required_arguments = 1

    def run(self):
        cls = import_object(self.arguments[0])
        meaning = field_comments(cls)
        rows = []
        for field in dataclasses.fields(cls):
            default = field.default
            if default is dataclasses.MISSING and field.default_factory is not dataclasses.MISSING:
                default = field.default_factory()
            rows.append(
                [
                    [nodes.literal(text=field.name)],
                    [nodes.literal(text=value_text(default))],
                    meaning.get(field.name, ""),
                ]
            )
        return [table(["parameter", "default", "meaning (from the source)"], rows, [18, 22, 60])]


def preset_meanings() -> dict[str, str]:
    """Each preset's paragraph from the presets module's docstring (``- ``name``: ...``)."""
    doc = importlib.import_module("falcon_core.presets").__doc__ or ""
    out = {}
    for match in re.finditer(r"^- ``([\w-]+)``: (.*?)(?=^- ``|^\S|\Z)", doc, re.S | re.M):
        out[match.group(1)] = " ".join(match.group(2).split())
    return out


class PresetsTable(Directive):
    """``{presets-table}``: every entry of ``falcon_core.presets.PRESETS``."""

    def run(self):
        from falcon_core.presets import PRESETS

        meaning = preset_meanings()
        rows = []
        for name, values in PRESETS.items():
            changes = ", ".join(f"{key}={value_text(value)}" for key, value in values.items()) or "(the defaults)"
            rows.append([[nodes.literal(text=name)], [nodes.literal(text=changes)], meaning.get(name, "")])
        return [table(["preset", "differences from FalconParameters()", "what it is for"], rows, [12, 30, 58])]


def noise_meanings() -> dict[str, tuple[str, str]]:
    """(value, formula) of each model in the noise module docstring's table."""
    doc = importlib.import_module("physics_minefield.noise").__doc__ or ""
    out = {}
    for line in doc.splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("``"):
            out[cells[0].strip("`")] = (cells[1], cells[2])
    return out


class NoiseModelsTable(Directive):
    """``{noise-models-table}``: every entry of ``physics_minefield.noise.MODELS``."""

    def run(self):
        from physics_minefield.noise import MODELS

        meaning = noise_meanings()
        rows = []
        for name, kind in MODELS.items():
            value, formula = meaning.get(name, ("", ""))
            levels = f"[{value_text(kind.low)}, {'inf' if kind.high is None else value_text(kind.high)}]"
            traits = [kind.acts_on]
            if kind.stateful:
                traits.append("stateful")
            if kind.after_filter:
                traits.append("after the filter")
            if kind.acts_on == "sonar":
                traits.append("map filter: yes" if kind.likelihood is not None else "map filter: refused")
            rows.append(
                [
                    [nodes.literal(text=name)],
                    value,
                    [nodes.literal(text=levels)],
                    ", ".join(traits),
                    formula,
                ]
            )
        return [table(["model", "level", "levels allowed", "kind", "what it does"], rows, [14, 12, 12, 22, 40])]


# ---------------------------------------------------------------- docstrings

OWN_PACKAGES = ("falcon_core", "physics_minefield", "render")
LITERAL = re.compile(r"(``.+?``)")


def escape_bars(line: str) -> str:
    """``|`` outside inline literals escaped; an inline literal followed by a letter separated (``x``\\ d)."""
    parts = LITERAL.split(line)
    out = []
    for index, part in enumerate(parts):
        if index % 2:  # a literal
            out.append(part)
            following = parts[index + 1] if index + 1 < len(parts) else ""
            if following[:1].isalnum():
                out.append("\\ ")
        else:
            out.append(part.replace("|", "\\|"))
    return "".join(out)


def table_cells(line: str) -> list[str]:
    """The cells of a Markdown table row (bars inside inline literals kept)."""
    cells, current, in_literal, i = [], "", False, 0
    body = line.strip()
    body = body[1:] if body.startswith("|") else body
    body = body[:-1] if body.endswith("|") else body
    while i < len(body):
        if body.startswith("``", i):
            in_literal = not in_literal
            current += "``"
            i += 2
            continue
        if body[i] == "|" and not in_literal:
            cells.append(current.strip())
            current = ""
        else:
            current += body[i]
        i += 1
    cells.append(current.strip())
    return cells


SEPARATOR = re.compile(r"^\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")


def list_table(rows: list[str], indent: str) -> list[str]:
    """A Markdown table's rows as an RST list-table."""
    header = len(rows) > 1 and bool(SEPARATOR.match(rows[1].strip()))
    body = [table_cells(row) for index, row in enumerate(rows) if not (header and index == 1)]
    width = max(len(cells) for cells in body)
    out = ["", f"{indent}.. list-table::"]
    if header:
        out.append(f"{indent}   :header-rows: 1")
    out.append("")
    for cells in body:
        cells = cells + [""] * (width - len(cells))
        for index, cell in enumerate(cells):
            out.append(f"{indent}   {'*' if index == 0 else ' '} - {cell}".rstrip())
    out.append("")
    return out


def foreign_base(name: str) -> str | None:
    """The first class outside the package that documents method ``name`` (``module.Class.method``), if any."""
    owner, _, member = name.rpartition(".")
    try:
        cls = import_object(owner)
    except (ImportError, AttributeError):
        return None
    for base in inspect.getmro(cls)[1:]:
        value = vars(base).get(member)
        if value is not None and getattr(value, "__doc__", None):
            return (
                None if base.__module__.startswith(OWN_PACKAGES) else f"{base.__module__}.{base.__qualname__}.{member}"
            )
    return None


def markdown_in_docstrings(app, what, name, obj, options, lines):
    """Read the docstrings' Markdown headings, tables and norms as such (see the module's docstring)."""
    if what in ("method", "property") and getattr(obj, "__doc__", None) is None:
        inherited = foreign_base(name)
        if inherited:  # the text is another package's (Gymnasium's, in its own conventions): a link to it
            lines[:] = [f"As :py:obj:`{inherited}` (the docstring is inherited from it)."]
            return
    out: list[str] = []
    index = 0
    while index < len(lines):
        line = lines[index]
        stripped = line.lstrip()
        indent = line[: len(line) - len(stripped)]
        heading = re.match(r"^#{1,6} (.+)$", stripped)
        if heading:
            out += ["", f"{indent}.. rubric:: {heading.group(1)}", ""]
            index += 1
            continue
        if stripped.startswith("|") and stripped.rstrip().endswith("|"):
            rows = []
            while index < len(lines) and lines[index].lstrip().startswith("|"):
                rows.append(lines[index])
                index += 1
            out += list_table(rows, indent)
            continue
        out.append(escape_bars(line))
        index += 1
    lines[:] = out


def setup(app):
    """Register the directives and write the API pages when the build starts."""
    app.add_directive("dataclass-fields", DataclassFields)
    app.add_directive("presets-table", PresetsTable)
    app.add_directive("noise-models-table", NoiseModelsTable)
    app.connect("builder-inited", write_api_pages)
    app.connect("autodoc-process-docstring", markdown_in_docstrings, priority=400)  # before napoleon
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}
