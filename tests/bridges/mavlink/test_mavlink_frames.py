import math
import re

import numpy as np
import pytest

from cdplan.bridges.mavlink._frames import (
    PlannerFrame,
    course_from_vel_ned,
    global_from_ned,
    ned_from_global,
    ned_from_world,
    vel_ned_from_course,
    world_from_ned,
)


def test_world_is_east_north_and_ned_is_north_east_down():
    # 3 m North, 1 m East, 2 m up
    pos_ned = [3.0, 1.0, -2.0]
    np.testing.assert_allclose(world_from_ned(pos_ned), [1.0, 3.0])
    np.testing.assert_allclose(ned_from_world([1.0, 3.0], down=-2.0), pos_ned)


def test_round_trip_batched():
    rng = np.random.default_rng(0)
    w = rng.normal(size=(7, 2))
    np.testing.assert_allclose(world_from_ned(ned_from_world(w)), w)


def test_planner_frame_anchors_the_start():
    frame = PlannerFrame(start_ned=[10.0, -5.0, -0.1], start_world=(0.0, -4.0))
    np.testing.assert_allclose(frame.pos_world([10.0, -5.0, -2.0]), [0.0, -4.0])
    # 8 m north of the start is the paper's goal (0, 4)
    np.testing.assert_allclose(frame.pos_world([18.0, -5.0, 0.0]), [0.0, 4.0])
    np.testing.assert_allclose(frame.pos_ned([1.0, -4.0], down=-2.0), [10.0, -4.0, -2.0])


def test_frame_errors_name_the_field():
    with pytest.raises(ValueError, match=re.escape("vec_ned")):
        world_from_ned([1.0])
    with pytest.raises(ValueError, match=re.escape("vec_world")):
        ned_from_world([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=re.escape("start_world")):
        PlannerFrame(start_ned=[0, 0], start_world=(1.0, 2.0, 3.0))


def test_global_projection_round_trip_and_scale():
    lat0, lon0 = 47.397742, 8.545594
    lat, lon = global_from_ned(100.0, -50.0, ref_lat_deg=lat0, ref_lon_deg=lon0)
    n, e = ned_from_global(lat, lon, ref_lat_deg=lat0, ref_lon_deg=lon0)
    assert n == pytest.approx(100.0, abs=1e-6) and e == pytest.approx(-50.0, abs=1e-6)
    # one degree of latitude is ~111.3 km
    assert ned_from_global(lat0 + 1, lon0, ref_lat_deg=lat0, ref_lon_deg=lon0)[0] == (
        pytest.approx(111319.5, rel=1e-4)
    )


@pytest.mark.parametrize("course", [0.0, 45.0, 90.0, 200.0, 359.0])
def test_adsb_course_round_trip(course):
    vn, ve = vel_ned_from_course(course, 2.0)
    c, s = course_from_vel_ned(vn, ve)
    assert s == pytest.approx(2.0)
    assert math.isclose(c, course, abs_tol=1e-9)
    if course == 90.0:  # due East
        assert vn == pytest.approx(0.0, abs=1e-12) and ve == pytest.approx(2.0)
