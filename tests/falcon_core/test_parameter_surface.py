"""TDFalcon's parameters as a user sees them: every one an explicit, documented keyword, and get_params / set_params
in scikit-learn's convention."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from falcon_core import FalconParameters, ParameterError, TDFalcon
from falcon_core.parameters import PARAMETER_NAMES


def test_the_signature_and_the_docstring_name_every_parameter():
    signature = inspect.signature(TDFalcon)
    doc = inspect.getdoc(TDFalcon)
    for name in PARAMETER_NAMES:
        assert signature.parameters[name].kind is inspect.Parameter.KEYWORD_ONLY
        assert f"\n    {name}: " in doc or f"\n{name}: " in doc.replace("    ", ""), name
    assert set(PARAMETER_NAMES) == {f for f in FalconParameters.__dataclass_fields__}


def test_get_params_rebuilds_an_agent_that_makes_the_same_decisions():
    agent = TDFalcon(4, n_actions=3, seed=5, preset="noisy", containment=0.9, loop_break=2)
    twin = TDFalcon(**agent.get_params())
    assert twin.params == agent.params and twin.get_params() == agent.get_params()
    rng = np.random.default_rng(0)
    for _ in range(200):
        state, following = rng.random(4), rng.random(4)
        action = agent.act(state)
        assert twin.act(state) == action
        reward = float(rng.random())
        assert agent.learn(state, action, reward, following, False) == twin.learn(
            state, action, reward, following, False
        )
    assert agent.n_nodes == twin.n_nodes > 1


def test_set_params_changes_an_untrained_agent_and_refuses_a_trained_one():
    agent = TDFalcon(2, n_actions=2, seed=0, preset="noisy")
    assert agent.set_params(rho=(0.5, 0.2, 0.75)) is agent
    assert agent.params.rho == (0.5, 0.2, 0.75) and agent.params.beta == (0.2, 1.0, 1.0)  # the preset's stay
    with pytest.raises(ParameterError, match="rho"):
        agent.set_params(rho=(2.0, 0.2, 0.75))
    state = np.array([0.3, 0.6])
    agent.learn(state, 0, 1.0, state, True)
    with pytest.raises(ParameterError, match="set_params is not allowed on an agent that has learned"):
        agent.set_params(discount=0.5)
