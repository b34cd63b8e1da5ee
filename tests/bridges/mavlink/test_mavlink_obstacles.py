import re
from types import SimpleNamespace

import pytest

from cdplan.bridges.mavlink._frames import global_from_ned
from cdplan.bridges.mavlink._obstacles import ObstacleTracker

LAT0, LON0 = 47.397742, 8.545594


def local(x, y, z, vx=0.0, vy=0.0, vz=0.0):
    return SimpleNamespace(x=x, y=y, z=z, vx=vx, vy=vy, vz=vz)


def test_local_tracks_time_out():
    t = ObstacleTracker(radius=0.4, timeout_s=1.0)
    t.update_local(3, local(1.0, 2.0, -2.0, 0.5), now=10.0)
    (tr,) = t.tracks(now=10.5)
    assert tr.key == "sys3" and tr.radius == 0.4 and tr.vel_ned[0] == 0.5
    assert t.tracks(now=11.1) == []


def test_non_finite_reports_are_dropped():
    t = ObstacleTracker()
    t.update_local(3, local(float("nan"), 0.0, 0.0), now=0.0)
    assert t.tracks(now=0.0) == []


def test_global_and_adsb_need_our_origin_then_project():
    t = ObstacleTracker(traffic_radius=1.5)
    lat, lon = global_from_ned(5.0, -3.0, ref_lat_deg=LAT0, ref_lon_deg=LON0)
    g = SimpleNamespace(
        lat=round(lat * 1e7), lon=round(lon * 1e7), relative_alt=2000, vx=100, vy=-50, vz=0
    )
    t.update_global(4, g, now=0.0)
    assert t.tracks(now=0.0) == []  # origin unknown yet
    # we are 1 m north of our origin, at 2 m above home (488 m AMSL)
    me_lat, me_lon = global_from_ned(1.0, 0.0, ref_lat_deg=LAT0, ref_lon_deg=LON0)
    t.set_reference_from_own(
        lat_deg=me_lat, lon_deg=me_lon, amsl_m=490.0, relative_alt_m=2.0, north_m=1.0, east_m=0.0
    )
    t.update_global(4, g, now=0.0)
    a = SimpleNamespace(
        lat=round(lat * 1e7),
        lon=round(lon * 1e7),
        altitude=490000,
        heading=9000,
        hor_velocity=200,
        ver_velocity=0,
        ICAO_address=0xABC123,
    )
    t.update_adsb(a, now=0.0)
    adsb, sysid = t.tracks(now=0.0)
    assert sysid.key == "sys4" and adsb.key == "adsbABC123" and adsb.radius == 1.5
    for tr in (adsb, sysid):
        assert tr.pos_ned[0] == pytest.approx(5.0, abs=0.02)
        assert tr.pos_ned[1] == pytest.approx(-3.0, abs=0.02)
        assert tr.pos_ned[2] == pytest.approx(-2.0, abs=1e-3)
    assert sysid.vel_ned[:2] == pytest.approx([1.0, -0.5])
    assert adsb.vel_ned[:2] == pytest.approx([0.0, 2.0], abs=1e-9)  # heading 90 = East


def test_vertical_band_filters_far_altitudes():
    t = ObstacleTracker(vertical_band_m=5.0)
    t.update_local(2, local(0, 0, -2.0), now=0.0)
    t.update_local(3, local(0, 0, -100.0), now=0.0)
    assert [tr.key for tr in t.tracks(now=0.0, own_down_m=-2.0)] == ["sys2"]


@pytest.mark.parametrize(
    "kw,match",
    [
        ({"radius": -1.0}, "radius: expected a finite value >= 0, got -1.0"),
        ({"timeout_s": 0.0}, "timeout_s: expected a finite value > 0, got 0.0"),
        ({"vertical_band_m": 0.0}, "vertical_band_m: expected > 0 or None, got 0.0"),
    ],
)
def test_tracker_validation(kw, match):
    with pytest.raises(ValueError, match=re.escape(match)):
        ObstacleTracker(**kw)


def test_state_and_link_guards_before_the_flight_has_them():
    """Position, transport and autopilot are read only once known; before, a clear error."""
    from cdplan.bridges.mavlink import BridgeConfig, FlightLog, VehicleState
    from cdplan.bridges.mavlink._link import VehicleLink

    with pytest.raises(RuntimeError, match=re.escape("no LOCAL_POSITION_NED received yet")):
        VehicleState().fix()
    cfg = BridgeConfig(connection="udpin:127.0.0.1:0", goal_world=(1.0, 0.0))
    link = VehicleLink(config=cfg, flight=FlightLog(), clock=lambda: 0.0)
    with pytest.raises(RuntimeError, match=re.escape("VehicleLink has no transport yet")):
        link.tx()
    with pytest.raises(RuntimeError, match=re.escape("autopilot not known yet")):
        link.ap()
