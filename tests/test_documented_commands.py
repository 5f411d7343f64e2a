"""Every ``minefield`` command the documentation shows parses, the ones a user copies first run, and the Python
code blocks of the README and the tutorial pages run.

Where the commands come from:

- README.md and every page under ``docs/`` (``*.md``), except ``docs/_build/`` (the built site, copies of the
  pages) and ``docs/reference/api/`` (generated from docstrings: no commands). The results pages
  (``docs/results/``) and the experiments' records (``docs/notes/``, with ``docs/rules_example.md``) are read
  like any page: a record's commands that are current must parse, and its historic ones (HISTORIC) must not.
- the module docstrings of ``examples/**/*.py``: lines like ``Run it in the lab:  minefield train ...``, with
  backslash continuations joined.

In a page, a command is a line of a fenced block that starts with ``minefield`` (after ``$`` or ``&&``;
backslash continuations joined, a trailing ``# comment`` dropped), or an inline code span that starts with
``minefield`` (it may wrap across lines). A span that is only ``minefield COMMAND`` is a command named in prose
(``minefield video`` records...), checked as ``minefield COMMAND --help``. Placeholders: a ``...`` word is
dropped, an optional ``[...]`` group is dropped, and the capital-letter placeholders of PLACEHOLDERS are given
a value.

What is checked: every command parses with ``physics_minefield.lab.cli.parser()``. The commands of the pages a
user copies first (RUN_PAGES and the examples' docstrings) also run, in-process, at a tiny size: the options of
TINY are appended (the last of a repeated option wins in argparse), ``--workers 1`` replaces more workers and a
``--seed-groups`` range is cut to its first group. A page's commands run in order in one folder of their own
(with a copy of ``examples/``), so a later command finds the files an earlier one wrote; a command whose input
no earlier command of its page writes, that needs a Dask scheduler or Stable-Baselines3, or whose shape (see
``_shape``) already ran is parsed only, and its test id says
why. The results pages, the explanation's method and the notes, whose commands are 3000-trial studies of many
runs, are parsed only.

The Python blocks of README.md, ``docs/getting-started.md`` and ``docs/tutorials/*.md`` run each in a fresh
namespace in a fresh folder; the only change made to them is SHORTEN: ``range(1500)`` (the README's training
loop: 1500 trials) becomes ``range(20)`` and ``total_timesteps=2000`` (the continuous world's ``learn``)
becomes ``total_timesteps=200``.

Last, ``minefield demo`` is run at a tiny size and every command its ``demo.md`` suggests parses.
"""

from __future__ import annotations

import ast
import re
import shlex
import shutil
from pathlib import Path

import pytest

from physics_minefield.lab.cli import main, parser

ROOT = Path(__file__).resolve().parents[1]
SKIPPED_DIRS = ("docs/_build/", "docs/reference/api/")
PAGES = ["README.md"] + sorted(
    str(p.relative_to(ROOT))
    for p in (ROOT / "docs").rglob("*.md")
    if not str(p.relative_to(ROOT)).startswith(SKIPPED_DIRS)
)
EXAMPLES = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "examples").rglob("*.py"))
#: the pages whose commands run (the others parse only)
RUN_PAGES = (
    "README.md",
    "docs/getting-started.md",
    "docs/extending.md",
    "docs/environments.md",
    *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs" / "tutorials").glob("*.md")),
    *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs" / "howto").glob("*.md")),
)
#: the pages whose ```python blocks run
PYTHON_PAGES = (
    "README.md",
    "docs/getting-started.md",
    *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs" / "tutorials").glob("*.md")),
)
#: a placeholder word (or word part) of a page, and the value it is checked with
PLACEHOLDERS = {
    "ID": "Minefield-v0",  # --env ID
    "A": "da",  # --agent A
    "X": "Minefield-v0",  # env-args --env X
    "sonar_gauss=S": "sonar_gauss=1",
    "FOLDER": "runs/da",  # report FOLDER
    "COMMAND": "train",  # minefield COMMAND --help
    "S,A,R": "0.25,0.2,0.5",  # --rho S,A,R
    "B,1,1": "0.5,1,1",  # --beta B,1,1
}
#: a value that is one capital letter (``--param rule_hold=H``, ``containment=C``, ``n_envs=N``): checked as 1
_LETTER_VALUE = re.compile(r"=([A-Z])$")
#: commands of the results pages that name a parameter since removed, as the page says: they must keep failing
#: (so that a parameter of that name coming back is noticed), (page, text in the command): why
HISTORIC = {
    ("docs/notes/clean-grid.md", "loop_learn"): "loop_learn was tried 'in a patched copy, now removed' (as noted)",
    ("docs/notes/continuous.md", "blend_margin"): "blend_margin was tried in 0.3, removed: 'superseded by the lattice'",
}
#: the literal numbers of the Python blocks that set their length, and what they become here
SHORTEN = {"range(1500)": "range(20)", "total_timesteps=2000": "total_timesteps=200"}
_SMALL = ["--runs", "1", "--size", "6", "--mines", "2"]
TINY = {  # options added to each command so that it finishes in a second or two
    "train": ["--trials", "12", *_SMALL, "--evaluation-episodes", "3"],
    "reproduce": ["--trials", "8", *_SMALL, "--evaluation-episodes", "2"],
    "ablation": ["--trials", "6", *_SMALL, "--evaluation-episodes", "2"],
    "noise-sweep": ["--trials", "6", *_SMALL, "--evaluation-episodes", "2"],
    "continuous": ["--trials", "6", *_SMALL, "--evaluation-episodes", "2"],
    "video": ["--trials", "8", "--px", "64", "--size", "6", "--mines", "2", "--episodes", "1"],
    "rules-study": ["--trials", "12", "--runs", "1", "--evaluation-episodes", "3"],
    "demo": ["--trials", "20", "--episodes", "1"],
    "snapshot": ["--px", "64"],
    "tune": ["--trials", "20", *_SMALL, "--evaluation-episodes", "2", "--n-trials", "2"],
    "report": [],
    "explain": [],
    "env-args": [],
}
#: commands without a --quiet option
_NO_QUIET = ("explain", "snapshot", "report", "env-args")
#: the size options of TINY that a world of its own or a saved agent keeps out
_WORLD_OPTIONS = ("--size", "--mines")


# ------------------------------------------------------------------------------- extraction
def _words(text: str) -> list[str]:
    """A documented command's words after ``minefield``, its placeholders given values."""
    text = re.sub(r"\[[^\]]*\]", " ", text)  # an optional group
    text = re.sub(r"\s+#.*$", "", text)  # a trailing comment
    text = re.sub(r"--[\w-]+\s+\.\.\.", " ", text)  # an option with any value: --param ...
    words = [w for w in shlex.split(text) if w != "..."]
    return [_LETTER_VALUE.sub("=1", PLACEHOLDERS.get(w, w)) for w in words[1:]]


def page_commands(page: str) -> list[tuple[int, str]]:
    """(line, command text) of every ``minefield`` command of a Markdown page, in the page's order."""
    lines = (ROOT / page).read_text(encoding="utf-8").splitlines()
    found: list[tuple[int, str]] = []
    prose: list[str] = []
    fence = None
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith("```"):
            fence = None if fence is not None else line.strip()[3:].strip()
            prose.append("")
            i += 1
            continue
        if fence is not None:
            start = i
            while line.rstrip().endswith("\\") and i + 1 < len(lines):
                i += 1
                line = line.rstrip()[:-1] + " " + lines[i].strip()
            if fence.lower() in ("bash", "sh", "console", "shell", ""):
                for part in re.split(r"&&|;", line):
                    part = re.sub(r"^\s*\$\s*", "", part).strip()
                    if part.startswith("minefield "):
                        found.append((start + 1, part))
            prose.extend([""] * (i - start + 1))
        else:
            prose.append(line)
        i += 1
    text = "\n".join(prose)
    for match in re.finditer(r"`(minefield [^`]+)`", text):
        found.append((text.count("\n", 0, match.start()) + 1, " ".join(match.group(1).split())))
    return sorted(found)


def example_commands(path: str) -> list[tuple[int, str]]:
    """(line of the docstring, command text) of every ``minefield`` command of an example's module docstring."""
    doc = ast.get_docstring(ast.parse((ROOT / path).read_text(encoding="utf-8"))) or ""
    doc = re.sub(r"\\\n\s*", " ", doc)  # a raw docstring's continuations (a plain one's are joined by Python)
    found = []
    for number, line in enumerate(doc.splitlines(), 1):
        for match in re.finditer(r"minefield [a-z-]+.*?(?=\s{2,}minefield |$)", line):
            found.append((number, " ".join(match.group(0).split())))
    return found


def _is_name_only(words: list[str]) -> bool:
    return len(words) == 1


def _inputs(words: list[str]) -> list[str]:
    """The files a command reads: positional paths, --agent/--rules/--config files (not --out)."""
    paths = []
    for i, word in enumerate(words[1:], 1):
        previous = words[i - 1]
        if previous == "--out" or (word.startswith("-")):
            continue
        if previous in ("--agent", "--rules", "--config", "--env") or not previous.startswith("-"):
            candidate = word.split(":")[0] if previous == "--env" else word
            if "/" in candidate or candidate.endswith((".npz", ".toml", ".py")):
                paths.append(candidate)
    return paths


def _outputs(words: list[str]) -> list[str]:
    """What a command writes: its --out, or its default folder."""
    if "--out" in words:
        return [words[words.index("--out") + 1]]
    return {"demo": ["minefield-demo"], "explain": ["explain"]}.get(_command(words), [])


def _why_not_run(words: list[str], written: list[str]) -> str | None:
    if "--dask" in words:
        return "needs a Dask scheduler"
    if "--baselines" in words or {"ppo", "dqn", "maskable-ppo"} & set(words):
        return "trains Stable-Baselines3's networks, tens of seconds even at a tiny size"
    for path in _inputs(words):
        if path.startswith("examples/"):
            continue
        if not any(path == out or path.startswith(out.rstrip("/") + "/") for out in written):
            return f"needs {path}, which no earlier command of its page writes"
    return None


def _shape(words: list[str]) -> tuple[str, ...]:
    """A command and the options it gives, without their values and without the options that only set how much
    it runs or where it writes (a world of one's own, ``--env FILE.py:NAME``, counts with its file): one command
    of each shape runs, the others parse."""
    files = [w.split(":")[0] for w in words if ".py:" in w]
    return (_command(words), *sorted({w for w in words if w.startswith("-")} - _AMOUNTS), *files)


def _command(words: list[str]) -> str:
    return next(w for w in words if not w.startswith("-"))


#: options that set only how much a command runs, or where it writes
_AMOUNTS = {"--out", "--runs", "--workers", "--seed-groups", "--trials", "--episodes", "--evaluation-episodes"}


def _cases():
    parse, run = [], []
    sources = [(page, page_commands(page)) for page in PAGES] + [(ex, example_commands(ex)) for ex in EXAMPLES]
    ran: dict[tuple[str, ...], str] = {}  # a command that ran, and where
    for source, commands in sources:
        written: list[str] = []
        runs = source in RUN_PAGES or source.startswith("examples/")
        page_words = [_words(text) for _, text in commands]
        for n, (line, text) in enumerate(commands):
            words = page_words[n]
            needed = any(
                path.startswith(out.rstrip("/") + "/") or path == out
                for later in page_words[n + 1 :]
                for path in _inputs(later)
                for out in _outputs(words)
            )
            label = f"{source}:{line} {' '.join(words[:2])}"
            why = next((why for (page, part), why in HISTORIC.items() if page == source and part in text), None)
            marks = [pytest.mark.xfail(reason=why, strict=True)] if why else []
            parse.append(pytest.param(words, id=label + (" (historic)" if why else ""), marks=marks))
            if runs and (not _is_name_only(words) or words == ["demo"]) and "--help" not in words:
                reason = _why_not_run(words, written)
                shape = _shape(words)
                if reason is None and shape in ran and not needed:
                    reason = f"a command with the same options ran at {ran[shape]}"
                if reason is None:
                    ran.setdefault(shape, f"{source}:{line}")
                marks = [pytest.mark.skip(reason=reason)] if reason else []
                run.append(
                    pytest.param(source, words, id=label + (f" (parsed only: {reason})" if reason else ""), marks=marks)
                )
                written += _outputs(words)
    return parse, run


PARSE_CASES, RUN_CASES = _cases()


def parses(words: list[str]) -> str | None:
    """None when the words parse as a minefield command, else argparse's message."""
    import contextlib
    import io

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            parser().parse_args(words)
    except SystemExit as stop:
        return None if stop.code == 0 else err.getvalue().strip() or f"exit {stop.code}"
    return None


# ------------------------------------------------------------------------------- the checks
def test_the_pages_show_commands():
    assert len(PARSE_CASES) > 50 and len(RUN_CASES) > 20
    assert any(str(case.id).startswith("examples/variants/corridor.py") for case in PARSE_CASES)


def test_every_historic_command_is_found():
    # a historic command that moved to another page would otherwise be parsed (and fail) unmarked, or not at all
    for (page, part), why in HISTORIC.items():
        found = [text for _, text in page_commands(page) if part in text]
        assert found, f"no command of {page} names {part}: {why}"


@pytest.mark.parametrize("words", PARSE_CASES)
def test_every_documented_command_parses(words):
    if _is_name_only(words):  # a command named in prose: it exists
        words = [*words, "--help"]
    problem = parses(words)
    assert problem is None, f"minefield {' '.join(words)}: {problem}"


@pytest.fixture(scope="module")
def page_folders(tmp_path_factory):
    """One folder per page, with a copy of examples/, in which the page's commands run in order."""
    folders: dict[str, Path] = {}

    def folder(page: str) -> Path:
        if page not in folders:
            folders[page] = tmp_path_factory.mktemp(re.sub(r"\W", "_", page))
            shutil.copytree(ROOT / "examples", folders[page] / "examples")
        return folders[page]

    return folder


def tiny(words: list[str]) -> list[str]:
    """The command at a tiny size: TINY appended, one worker, one seed group."""
    command, words = _command(words), list(words)
    extra = list(TINY[command])
    own_world = any(w.startswith("--env") and ".py:" in n for w, n in zip(words, [*words[1:], ""]))
    saved_agent = command == "video" and "--agent" in words and words[words.index("--agent") + 1].endswith(".npz")
    if own_world or saved_agent:  # a world of its own, or the world a saved agent was trained in, keeps its size
        for option in _WORLD_OPTIONS:
            if option in extra:
                del extra[extra.index(option) : extra.index(option) + 2]
    if saved_agent:  # a saved agent is not trained again: its training options are refused
        del extra[extra.index("--trials") : extra.index("--trials") + 2]
    if "--tile" in words:  # its tiles need their episodes
        del extra[extra.index("--episodes") : extra.index("--episodes") + 2]
    if "--workers" in words:
        extra += ["--workers", "1"]
    if "--seed-groups" in words:
        extra += ["--seed-groups", re.split(r"[-,]", words[words.index("--seed-groups") + 1])[0]]
    if command == "tune" and "--seed-groups" not in words:
        extra += ["--seed-groups", "1-1"]
    return [*words, *extra, *([] if command in _NO_QUIET else ["--quiet"])]


@pytest.mark.slow
@pytest.mark.parametrize(("page", "words"), RUN_CASES)
def test_the_first_commands_run(page, words, page_folders, monkeypatch, capsys):
    monkeypatch.chdir(page_folders(page))
    args = tiny(words)
    code = main(args)
    out, err = capsys.readouterr()
    assert code == 0, f"minefield {' '.join(args)}: {err.strip()}"


def python_blocks() -> list:
    cases = []
    for page in PYTHON_PAGES:
        lines = (ROOT / page).read_text(encoding="utf-8").splitlines()
        start = None
        for number, line in enumerate(lines, 1):
            if line.strip() == "```python":
                start = number
            elif line.strip() == "```" and start is not None:
                code = "\n".join(lines[start : number - 1])
                cases.append(pytest.param(code, id=f"{page}:{start}"))
                start = None
    return cases


@pytest.mark.parametrize("code", python_blocks())
def test_every_python_block_runs(code, tmp_path, monkeypatch):
    for long, short in SHORTEN.items():
        code = code.replace(long, short)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "<block>", "exec"), {"__name__": "__block__"})


def test_the_python_blocks_are_found():
    assert len(python_blocks()) >= 4


@pytest.mark.slow
def test_the_demos_suggestions_parse(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["demo", "--trials", "20", "--episodes", "1", "--quiet", "--out", "demo"]) == 0
    text = (tmp_path / "demo" / "demo.md").read_text(encoding="utf-8")
    commands = [" ".join(c.split()) for c in re.findall(r"`(minefield [^`]+)`", text)]
    assert commands
    problems = [f"{c}: {p}" for c in commands if (p := parses(_words(c)))]
    assert not problems, problems
