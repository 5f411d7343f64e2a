"""What the fuzz tests of falcon_core share: derandomized settings, so CI sees the same cases every run, and the
values of every kind a caller may pass by mistake."""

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
