"""The examples in the packages' docstrings run and print what they show (doctest, module by module).

The reference pages are generated from these docstrings, so an example that stopped working would be
published wrong; a module list that found no example would check nothing, hence the count below.
"""

import doctest
import importlib
import pkgutil

import pytest

PACKAGES = ("falcon_core", "physics_minefield", "render")


def modules() -> list[str]:
    """Every importable module of the packages (compiled extensions and private helpers left out)."""
    names = []
    for package in PACKAGES:
        root = importlib.import_module(package)
        names.append(package)
        for info in pkgutil.walk_packages(root.__path__, package + "."):
            if not info.name.rsplit(".", 1)[-1].startswith("_"):
                names.append(info.name)
    return names


MODULES = modules()


@pytest.mark.parametrize("name", MODULES)
def test_the_docstring_examples_of_a_module_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} docstring examples of {name} failed"


def test_the_packages_have_examples_to_run():
    finder = doctest.DocTestFinder()
    examples = {
        name: sum(len(test.examples) for test in finder.find(importlib.import_module(name))) for name in MODULES
    }
    with_examples = {name for name, count in examples.items() if count}
    assert {"physics_minefield.env", "physics_minefield.noise", "render.draw"} <= with_examples, with_examples
