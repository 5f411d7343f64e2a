"""The README's Python examples run as written (with fewer trials)."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


@pytest.mark.parametrize("index", range(len(BLOCKS)), ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_the_readme_example_runs(index, capsys):
    code = BLOCKS[index].replace("range(1500)", "range(40)")
    exec(compile(code, f"README.md, python block {index}", "exec"), {})


def test_the_readme_has_its_two_commands_first():
    first = re.findall(r"```bash\n(.*?)```", README.read_text(), re.S)[:2]
    assert first == ["pip install . && minefield demo\n", 'pip install -e ".[dev]" && python -m pytest -q\n']
