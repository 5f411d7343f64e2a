"""What the fuzz tests share: derandomized settings, so CI sees the same cases every run, and the values of every
kind a caller may pass by mistake (to falcon_core's agents; to the environments and the lab's configuration)."""

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

FUZZ = settings(derandomize=True, max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: values of every kind a caller may pass by mistake
ANY = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-3, 40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=6),
    st.lists(st.one_of(st.integers(-2, 30), st.floats(-1, 2)), max_size=4),
    st.sampled_from(["all", "none", "direct", "upper", "both", "q", "terminal", "bootstrap", "absorbing"]),
)


def fuzz(examples: int) -> settings:
    """Derandomized settings of ``examples`` cases, for tests that draw inside a function-scoped fixture."""
    return settings(
        derandomize=True,
        deadline=None,
        max_examples=examples,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    )


WORDS = ["", "x", "grid", "continuous", "steering", "moves", "octant", "fine", "delayed", "immediate", "rgb_array"]


NOISE = ["sonar_gauss=0.5", "sonar_gauss=-1", "bearing_flip=0.1", "sonar_dropout=2", "gauss", "sonar_echo=0.2,x=1"]


VALUES = st.one_of(
    st.booleans(),
    st.integers(-3, 24),
    st.floats(-2, 40, allow_nan=False),
    st.sampled_from([float("nan"), float("inf")]),
    st.sampled_from(WORDS + NOISE),
    st.lists(st.integers(-1, 5), max_size=3),
)
