"""Shared helpers for the simulator tests."""

from __future__ import annotations

import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("pyrvo")

from cdplan.sim import Case


def make_case(
    robot_start=(0.0, -4.0),
    robot_goal=(0.0, 4.0),
    starts=(),
    goals=None,
    radius=0.3,
    v_pref=1.0,
    scenario="circle-crossing",
) -> Case:
    """A hand-built case: obstacles at ``starts`` heading to ``goals`` (default: stay put)."""
    starts = tuple(tuple(map(float, p)) for p in starts)
    goals = starts if goals is None else tuple(tuple(map(float, p)) for p in goals)
    n = len(starts)
    return Case(
        scenario=scenario,
        robot_start=tuple(map(float, robot_start)),
        robot_goal=tuple(map(float, robot_goal)),
        obstacle_starts=starts,
        obstacle_goals=goals,
        obstacle_radii=(float(radius),) * n,
        obstacle_v_pref=(float(v_pref),) * n,
    )


@pytest.fixture
def case_factory():
    """:func:`make_case` as a fixture (test modules here are not a package)."""
    return make_case
