"""The values derived for a world no preset was measured in (``derived_values``): each rule acts where the world
declares what it reads and nowhere else, every result is a valid set of parameters, and bad declarations are refused
naming the argument."""

import pytest

from falcon_core import ParameterError, TDFalcon
from falcon_core.parameters import FalconParameters
from falcon_core.presets import FINE_STATE_VIGILANCE, LONG_HORIZON, PRESETS, SMALL_STATE, derived_values

#: the declarations of the training suite's worlds (what the lab reads from each)
SUITE = {
    "minefield": {"obs_size": 13, "n_actions": 5, "horizon": 30},
    "corridor": {"obs_size": 2, "n_actions": 3, "horizon": 12},
    "cartpole": {"obs_size": 4, "n_actions": 2, "horizon": 500, "measured_bounds": True},
    "acrobot": {"obs_size": 6, "n_actions": 3, "horizon": 500},
    "mountaincar": {"obs_size": 2, "n_actions": 3, "horizon": 200},
    "steering": {"obs_size": 13, "action_dims": 1, "horizon": 30},
    "bicycle": {"obs_size": 13, "action_dims": 2, "horizon": 30},
}


def test_a_minefield_sized_world_keeps_the_defaults_measured_there():
    assert derived_values(**SUITE["minefield"]) == {}
    assert derived_values(13, n_actions=5) == {}  # no horizon stated: nothing is fitted to one


def test_a_small_state_competes_without_containment_and_explores_over_the_whole_budget():
    assert derived_values(**SUITE["corridor"]) == {"containment": None, "exploration_fraction": 1.0}
    assert derived_values(SMALL_STATE + 1, n_actions=3) == {}


def test_measured_bounds_make_a_small_state_s_boxes_finer_and_nothing_else():
    declared = derived_values(4, n_actions=2)
    measured = derived_values(4, n_actions=2, measured_bounds=True)
    assert "rho" not in declared
    assert measured["rho"] == (FINE_STATE_VIGILANCE, *FalconParameters().rho[1:])
    assert derived_values(13, n_actions=5, measured_bounds=True) == {}  # a large state: its boxes are not refined
    bicycle = derived_values(4, action_dims=2, measured_bounds=True)
    assert bicycle["rho"] == (FINE_STATE_VIGILANCE, *PRESETS["vehicle"]["rho"][1:])  # the vehicle's action vigilance


def test_a_long_horizon_fits_the_discount_to_it():
    assert derived_values(**SUITE["cartpole"])["discount"] == pytest.approx(0.99)
    assert derived_values(**SUITE["mountaincar"])["discount"] == pytest.approx(0.975)
    assert "discount" not in derived_values(13, n_actions=5, horizon=LONG_HORIZON - 1)


def test_continuous_actions_take_the_steering_preset_for_one_control_and_the_vehicle_preset_for_two():
    assert derived_values(**SUITE["steering"]) == dict(PRESETS["steering"])
    assert derived_values(**SUITE["bicycle"]) == dict(PRESETS["vehicle"])
    assert derived_values(13, action_dims=3)["explore_lattice"] == 2  # 2^3 joint values: at most 9


@pytest.mark.parametrize("world", sorted(SUITE))
def test_every_derived_set_builds_an_agent(world):
    declared = SUITE[world]
    values = derived_values(**declared)
    params = FalconParameters.build({}, values)
    params.check_mode("direct", "action_dims" in declared)
    actions = {"n_actions": declared.get("n_actions"), "action_dim": declared.get("action_dims")}
    agent = TDFalcon(declared["obs_size"], **actions, seed=0, preset="robust", **values)
    assert agent.params == params


@pytest.mark.parametrize(
    ("arguments", "named"),
    [
        ({"obs_size": 0, "n_actions": 3}, "obs_size"),
        ({"obs_size": 4}, "n_actions"),
        ({"obs_size": 4, "n_actions": 3, "action_dims": 2}, "n_actions"),
        ({"obs_size": 4, "n_actions": 1}, "n_actions"),
        ({"obs_size": 4, "action_dims": 0}, "action_dims"),
        ({"obs_size": 4, "n_actions": 3, "horizon": 0}, "horizon"),
        ({"obs_size": 4, "n_actions": 3, "measured_bounds": 1}, "measured_bounds"),
    ],
)
def test_bad_declarations_are_refused_naming_the_argument(arguments, named):
    with pytest.raises(ParameterError, match=rf"^{named}="):
        derived_values(**arguments)
