import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cdplan.bridges.mavlink._setpoint import altitude_hold_vz, safe_velocity_ned


@pytest.mark.parametrize(
    "bad", [[math.nan, 0, 0], [0, math.inf, 0], [0, 0, -math.inf], "x", [1.0, 2.0]]
)
def test_non_finite_or_malformed_becomes_hover(bad):
    v, changed = safe_velocity_ned(bad, max_speed=1.0, max_vertical_speed=0.5)
    assert changed
    np.testing.assert_array_equal(v, np.zeros(3))


def test_clamps_horizontal_vertical_and_norm():
    v, changed = safe_velocity_ned([30.0, 40.0, 0.0], max_speed=2.0, max_vertical_speed=1.0)
    assert changed
    np.testing.assert_allclose(v, [1.2, 1.6, 0.0])
    v, _ = safe_velocity_ned([0.0, 0.0, -5.0], max_speed=2.0, max_vertical_speed=1.0)
    np.testing.assert_allclose(v, [0.0, 0.0, -1.0])
    v, _ = safe_velocity_ned([2.0, 0.0, 1.0], max_speed=2.0, max_vertical_speed=1.0)
    assert np.linalg.norm(v) <= 2.0


def test_within_limits_unchanged():
    v, changed = safe_velocity_ned([0.3, -0.4, 0.1], max_speed=1.0, max_vertical_speed=1.0)
    assert not changed
    np.testing.assert_allclose(v, [0.3, -0.4, 0.1])


def test_limits_are_validated():
    with pytest.raises(ValueError, match=re.escape("max_speed")):
        safe_velocity_ned([0, 0, 0], max_speed=math.nan, max_vertical_speed=1.0)
    with pytest.raises(ValueError, match=re.escape("max_vertical_speed")):
        safe_velocity_ned([0, 0, 0], max_speed=1.0, max_vertical_speed=0.0)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=3, max_size=3),
    st.floats(min_value=0.01, max_value=20.0),
    st.floats(min_value=0.01, max_value=5.0),
)
def test_output_always_finite_and_within_limits(vel, vmax, vzmax):
    v, _ = safe_velocity_ned(vel, max_speed=vmax, max_vertical_speed=vzmax)
    assert np.all(np.isfinite(v))
    assert np.linalg.norm(v) <= vmax
    assert math.hypot(v[0], v[1]) <= vmax
    assert abs(v[2]) <= vzmax


def test_altitude_hold_points_toward_the_altitude():
    # at 1 m (down = -1) wanting 2 m: climb (negative down velocity), clamped
    assert altitude_hold_vz(-1.0, altitude_m=2.0, gain=5.0, max_vertical_speed=0.5) == -0.5
    assert altitude_hold_vz(-2.5, altitude_m=2.0, gain=1.0, max_vertical_speed=1.0) == 0.5
