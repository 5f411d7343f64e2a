"""FusionART: choice, match, learning and the match-tracking search, checked against hand computation."""

import numpy as np
import pytest

from falcon_core import Channel, FusionART, ParameterError
from falcon_core.equations import MATCH_TRACKING_STEP, first_resonant


def two_channel(**kwargs) -> FusionART:
    return FusionART([Channel(2, alpha=0.1, rho=0.0), Channel(2, alpha=0.1, rho=0.0)], **kwargs)


def test_first_input_commits_the_uncommitted_node_and_a_fresh_one_appears():
    art = two_channel()
    assert art.n_nodes == 0 and art.weights(0).shape == (1, 2)
    j = art.resonate([[0.2, 0.6], [1.0, 0.0]])
    assert j == 0 and art.n_nodes == 1
    np.testing.assert_allclose(art.weights(0), [[0.2, 0.6], [1.0, 1.0]])
    np.testing.assert_allclose(art.weights(1), [[1.0, 0.0], [1.0, 1.0]])


def test_choice_and_match_values_by_hand():
    art = two_channel()
    art.resonate([[0.2, 0.6], [1.0, 0.0]])
    x = np.array([0.4, 0.3])
    overlap = art.overlap(0, x)
    # |x ^ w0| = min(.4,.2) + min(.3,.6) = 0.5 ; uncommitted: |x| = 0.7
    np.testing.assert_allclose(overlap, [0.5, 0.7])
    np.testing.assert_allclose(art.match(0, x), [0.5 / 0.7, 1.0])
    np.testing.assert_allclose(art.activation(0, x).fit, [0.5 / 0.8, 0.7 / 2.0])
    action = np.array([1.0, 0.0])
    expected0 = 0.5 / (0.1 + 0.8) + 1.0 / (0.1 + 1.0)
    expected1 = 0.7 / (0.1 + 2.0) + 1.0 / (0.1 + 2.0)
    np.testing.assert_allclose(art.choice_of([x, action]), [expected0, expected1])
    np.testing.assert_allclose(art.choice_of([x, None]), [0.5 / 0.9, 0.7 / 2.1])


def test_fuzzy_and_learning_with_partial_beta():
    art = FusionART([Channel(2, beta=0.5)])
    art.resonate([[0.8, 0.4]])
    art.resonate([[0.2, 0.4]])
    # beta .5: w <- .5 w + .5 (x ^ w) = .5 (.8,.4) + .5 (.2,.4) = (.5, .4)
    np.testing.assert_allclose(art.weights(0)[0], [0.5, 0.4])
    assert art.n_nodes == 1
    np.testing.assert_allclose(art.norms(0)[0], 0.9)


def test_node_count_grows_by_one_exactly_when_the_uncommitted_node_wins():
    rng = np.random.default_rng(3)
    art = FusionART([Channel(4, rho=0.8, complement=True)])
    for _ in range(200):
        before = art.n_nodes
        j = art.resonate([rng.random(4)])
        assert art.n_nodes == before + (1 if j == before else 0)
        assert np.all(art.weights(0)[art.uncommitted] == 1.0)


def test_match_tracking_order_and_raised_vigilance():
    # candidates by choice: 0 (state match .9, fails channel 1), 1 (state match .85), 2 (state match .95)
    choice = np.array([3.0, 2.0, 1.0, 0.0])
    state_match = np.array([0.9, 0.85, 0.95, 1.0])
    ok = np.array([False, True, True, True])
    # after resetting node 0 the vigilance is .9 + step: node 1 (.85) fails, node 2 (.95) resonates
    assert first_resonant(choice, state_match, ok, 0.2) == 2
    # were node 2's match below .901 too, the search would end at the uncommitted node
    assert first_resonant(choice, np.array([0.9, 0.85, 0.9005, 1.0]), ok, 0.2) == 3
    assert MATCH_TRACKING_STEP == 0.001


def test_baseline_vigilance_is_restored_for_each_presentation():
    art = FusionART([Channel(2, rho=0.5), Channel(2, rho=0.9)])
    art.resonate([[0.5, 0.5], [1.0, 0.0]])
    art.resonate([[0.5, 0.5], [0.0, 1.0]])  # node 0 fails channel 1, vigilance raised to 1: new node
    assert art.n_nodes == 2
    # state match .9 passes the baseline .5 again (it would fail a vigilance left at 1)
    assert art.resonate([[0.6, 0.4], [1.0, 0.0]], learn=False) == 0


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"rho": 1.5}, "rho"),
        ({"rho": -0.1}, "rho"),
        ({"alpha": 0.0}, "alpha"),
        ({"beta": 1.2}, "beta"),
        ({"gamma": -1.0}, "gamma"),
        ({"dim": 0}, "dim"),
    ],
    ids=["rho-high", "rho-negative", "alpha-zero", "beta-high", "gamma-negative", "dim-zero"],
)
def test_invalid_channel_parameters_name_the_parameter(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        Channel(**{"dim": 2, **kwargs})


def test_all_zero_gammas_are_refused():
    with pytest.raises(ParameterError, match="gamma"):
        FusionART([Channel(2, gamma=0.0)])


@pytest.mark.parametrize(
    "bad", [[0.1], [0.1, np.nan], [0.1, 1.5], [-0.2, 0.1]], ids=["length", "nan", "above", "below"]
)
def test_invalid_inputs_raise(bad):
    art = FusionART([Channel(2)])
    with pytest.raises(ValueError, match="inputs"):
        art.resonate([bad])


def test_weight_views_are_read_only_and_follow_learning():
    art = two_channel()
    view = art.weights(0)
    with pytest.raises(ValueError):
        view[0, 0] = 0.0
    art.resonate([[0.2, 0.6], [1.0, 0.0]])
    assert art.weights(0).shape == (2, 2)


def test_growth_past_the_initial_capacity_keeps_caches_right():
    rng = np.random.default_rng(0)
    art = FusionART([Channel(3, rho=0.99, complement=True)], capacity=2)
    probe = art.code(0, [0.3, 0.3, 0.3])
    art.overlap(0, probe)
    for _ in range(40):
        art.resonate([rng.random(3)])
    assert art.n_nodes > 8
    fresh = np.minimum(art.weights(0), probe).sum(axis=1)
    activation = art.activation(0, probe)
    np.testing.assert_allclose(activation.overlap, fresh)
    np.testing.assert_allclose(activation.match[:-1], fresh[:-1] / probe.sum())
    np.testing.assert_allclose(activation.fit, fresh / art.norms(0))
    np.testing.assert_allclose(art.one_hot_term(0, 1), art.weights(0)[:, 1] / (0.1 + art.norms(0)))
    np.testing.assert_allclose(art.norms(0), art.weights(0).sum(axis=1))
