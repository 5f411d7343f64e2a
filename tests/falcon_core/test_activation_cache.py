"""The activation cache (activation_cache.py): what a FusionART network reads for a cached input after learning
equals a fresh recomputation from the weights, for zero inputs, perfect matches and empty boxes too. Each test
failed before its fix."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from falcon_core import Channel, FusionART

GRID = [0.0, 0.25, 0.5, 0.75, 1.0]


def fresh_activation(art: FusionART, k: int, coded: np.ndarray) -> dict:
    """Every node's overlap, match and containment recomputed from the weights (the equations)."""
    w = art.weights(k)
    overlap = np.minimum(w, coded).sum(axis=1)
    norm = coded.sum()
    match = overlap / norm if norm > 0 else np.ones_like(overlap)
    match[-1] = 1.0
    norms = w.sum(axis=1)
    fit = np.where(norms > 0, overlap / np.where(norms > 0, norms, 1.0), 1.0)
    term = (overlap / (art.channels[k].alpha + norms)) * art.channels[k].gamma
    return {"overlap": overlap, "match": match, "fit": fit, "term": term}


inputs = st.lists(st.sampled_from(GRID), min_size=3, max_size=3) | st.lists(
    st.floats(0.0, 1.0, allow_nan=False), min_size=3, max_size=3
)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(inputs, st.sampled_from([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])), min_size=1, max_size=25))
def test_cached_activations_equal_a_fresh_recomputation_after_any_sequence(presentations):
    """Zero vectors, exact duplicates and grid values included: the cache never depends on its history."""
    art = FusionART([Channel(3, alpha=0.1, rho=0.6), Channel(2, alpha=0.1, rho=0.0)])
    probes = [art.code(0, [0.0, 0.0, 0.0]), art.code(0, [0.5, 0.5, 0.5])]
    for probe in probes:
        art.activation(0, probe)  # cached before the learning that follows
    for state, other in presentations:
        art.resonate([state, other])
        for coded in probes + [art.code(0, state)]:
            cached = art.activation(0, coded)
            expected = fresh_activation(art, 0, coded)
            for name in ("overlap", "match", "fit"):
                np.testing.assert_array_equal(getattr(cached, name), expected[name], err_msg=name)
            np.testing.assert_allclose(cached.term, expected["term"], rtol=1e-15)


def test_an_all_zero_input_resonates_with_its_node_after_learning():
    art = FusionART([Channel(3, alpha=0.1, rho=0.5), Channel(2, alpha=0.1, rho=0.0)])
    art.resonate([[0, 0, 0], [1, 0]])
    art.resonate([[0.2, 0.5, 0.9], [0, 1]])
    np.testing.assert_array_equal(art.match(0, art.code(0, [0, 0, 0])), [1.0, 1.0, 1.0])
    art.resonate([[0, 0, 0], [1, 0]])
    assert art.n_nodes == 2


def test_a_perfect_match_reads_exactly_one_after_learning():
    art = FusionART([Channel(1, alpha=0.1, rho=1.0)])
    art.resonate([[0.09]])
    art.resonate([[0.09]])
    assert art.n_nodes == 1
    assert art.match(0, art.code(0, [0.09]))[0] == 1.0


def test_an_empty_box_contains_every_input_in_fill_and_in_patch():
    art = FusionART([Channel(2, alpha=0.1, rho=0.0)])
    probe = art.code(0, [0.4, 0.6])
    art.activation(0, probe)
    art.resonate([[0.0, 0.0]])  # a node with |w| = 0, patched into the cached probe
    patched = art.activation(0, probe).fit[0]
    art.set_weights([np.array(art.weights(0))])  # clears the cache: the next look-up fills
    assert patched == art.activation(0, probe).fit[0] == 1.0
