"""The mock's long-route scenario: obstacle patches along a straight route from home."""

from __future__ import annotations

import re

import numpy as np
import pytest

from cdplan._scenarios import SCENARIOS
from cdplan.bridges.mavlink import MockConfig, scenario_case


def test_long_route_case_starts_at_home_and_counts_vehicles_per_patch():
    cfg = MockConfig(scenario="long-route", route_length_m=120.0, route_patches=3, obstacles=4)
    case = scenario_case(cfg)
    length = float(np.hypot(*np.subtract(case.robot_goal, case.robot_start)))
    assert length == pytest.approx(120.0)
    assert cfg.obstacle_vehicles == 12 and len(case.obstacle_starts) == 12
    arena = scenario_case(MockConfig())
    assert tuple(arena.robot_start) == (0.0, -4.0) and tuple(arena.robot_goal) == (0.0, 4.0)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"scenario": "maze"}, f"scenario: expected one of {list(SCENARIOS)}, got 'maze'"),
        ({"route_length_m": 500.0}, "route_length_m: expected a route of 20..200 m, got 500.0"),
    ],
)  # fmt: skip
def test_bad_route_settings_are_refused(kw, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        MockConfig(**kw)
