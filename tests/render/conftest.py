"""What the render tests share: an untrained agent to play the episodes they draw and record."""

import pytest

from falcon_core import TDFalcon


@pytest.fixture(scope="module")
def agent():
    return TDFalcon(13, n_actions=5, seed=0)
