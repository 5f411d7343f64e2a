"""Every default of the lab is the best arm its world was measured with on held-out seeds.

The record is docs/defaults.toml: per world, the arms measured on held-out groups and their late
success; docs/results.md quotes each figure. A default changed without a measurement that puts it
first, or a figure that left the results page, fails here.
"""

import tomllib
from pathlib import Path

import pytest

from physics_minefield.lab.config import EnvConfig, resolved_params

DOCS = Path(__file__).resolve().parents[2] / "docs"
RECORD = tomllib.loads((DOCS / "defaults.toml").read_text())["world"]


def values(agent_params: dict) -> dict:
    """The values an agent runs with, whatever its preset is named (a world preset holds the measured arm's)."""
    return {k: v for k, v in agent_params.items() if k != "preset"}


@pytest.mark.parametrize("world", RECORD, ids=[w["name"] for w in RECORD])
def test_the_lab_default_is_the_best_held_out_arm(world):
    env = EnvConfig(**world["env"])
    best = max(world["arm"], key=lambda arm: arm["late"])
    default = values(resolved_params("da", {}, env))
    assert values(resolved_params("da", best["params"], env)) == default, best["label"]
    others = [arm for arm in world["arm"] if arm is not best]
    assert others, "a default is chosen against at least one other measured arm"
    assert all(values(resolved_params("da", arm["params"], env)) != default for arm in others)


@pytest.mark.parametrize("world", RECORD, ids=[w["name"] for w in RECORD])
def test_every_recorded_figure_is_quoted_on_the_results_page(world):
    results = (DOCS / "results.md").read_text()
    missing = [arm["quote"] for arm in world["arm"] if arm["quote"] not in results]
    assert missing == []
