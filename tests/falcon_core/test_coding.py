"""Complement coding (coding.py): the entries ``complement_state`` names are coded as (x, 1 - x), the others as x."""

import numpy as np

from falcon_core import TDFalcon


def test_complement_coded_entries_double_the_field():
    assert TDFalcon(13, n_actions=5, complement_state="none").art.channels[0].field_dim == 13
    assert TDFalcon(13, n_actions=5, complement_state=(0, 1, 2, 3, 4)).art.channels[0].field_dim == 18
    assert TDFalcon(13, n_actions=5, complement_state="all").art.channels[0].field_dim == 26
    agent = TDFalcon(3, n_actions=2, complement_state=(1,))
    np.testing.assert_allclose(agent.art.code(0, [0.2, 0.7, 0.1]), [0.2, 0.7, 0.1, 0.3])
