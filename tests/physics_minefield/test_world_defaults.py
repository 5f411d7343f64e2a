"""What DA runs when no preset is named: the world preset of what the lab knows of each world.

The grid world runs exactly ``TDFalcon(13, n_actions=5, preset="grid")`` (the library's default with loops
broken at decision time: a hand-written loop and the lab get the same agent); the continuous world's steering
(``steering``) adds an exploration lattice of as many values as the world has sonar rays and the two-sided
bound, and its five moves (``moves``) add containment 0.99 and verification through containing boxes.
"""

import pytest

from falcon_core import TDFalcon
from physics_minefield.lab.config import EnvConfig, ExperimentConfig, resolved_params
from physics_minefield.lab.factories import make_agent, make_env
from physics_minefield.sensors import SONAR_OFFSETS


def test_the_grid_world_runs_the_library_default_with_loops_broken_at_decision_time():
    lab = resolved_params("da", {}, EnvConfig())
    assert lab == {"preset": "grid", **TDFalcon(13, n_actions=5, loop_break=3).params.to_dict()}
    assert TDFalcon(13, n_actions=5, preset="grid").params == TDFalcon(13, n_actions=5, loop_break=3).params
    assert TDFalcon(13, n_actions=5).params.loop_break is None  # the library's own default keeps no memory


def test_steering_adds_a_lattice_of_the_ray_directions_and_the_two_sided_bound():
    lab = resolved_params("da", {}, EnvConfig(kind="continuous"))
    library = TDFalcon(6, action_dim=1).params.to_dict()
    assert lab["preset"] == "steering" and lab["explore_lattice"] == len(SONAR_OFFSETS) == 5
    assert lab["bound"] == "both" and library["bound"] == "upper"
    changed = ("preset", "explore_lattice", "bound")
    assert {k: v for k, v in lab.items() if k not in changed} == {k: v for k, v in library.items() if k not in changed}


def test_the_five_moves_of_the_continuous_world_verify_through_containing_boxes():
    lab = resolved_params("da", {}, EnvConfig(kind="continuous", controller="moves"))
    library = TDFalcon(13, n_actions=5).params.to_dict()
    added = {"containment": 0.99, "verify_margin": 0.4, "lookup_containment": True}
    assert lab == {"preset": "moves", **library, **added}
    assert all(library[k] != v for k, v in added.items())
    config = ExperimentConfig(env=EnvConfig(kind="continuous", controller="moves"))
    agent = make_agent(config, 0, make_env(config))
    assert {k: getattr(agent.params, k) for k in added} == added


@pytest.mark.parametrize("kind, controller", [("continuous", "moves"), ("continuous", None)])
def test_a_named_preset_or_another_agent_gets_nothing_added(kind, controller):
    env = EnvConfig(kind=kind, controller=controller)
    preset = "robust" if controller == "moves" else "continuous"
    assert resolved_params("da", {"preset": preset}, env) == {
        "preset": preset,
        **TDFalcon(6, **({"n_actions": 5} if controller else {"action_dim": 1}), preset=preset).params.to_dict(),
    }
    if controller == "moves":
        assert resolved_params("ae", {}, env)["verify_margin"] is None
