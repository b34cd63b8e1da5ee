"""Feature transform, look-ahead reward and sort keys against hand-computed values."""

from __future__ import annotations

import math

import pytest
import torch

from cdplan.train.backbones import criticality_key
from cdplan.train.features import (
    append_pad_row,
    joint_features,
    lookahead_reward,
    propagate,
    robot_features,
)


def _robot(px, py, vx, vy, gx, gy, v_pref=1.0, radius=0.3):
    return torch.tensor([[px, py, vx, vy, gx, gy, v_pref, radius]], dtype=torch.float32)


def test_joint_features_hand_computed():
    # Goal straight "up" (+y): the robot frame is the world rotated by +90 degrees.
    robot = _robot(1.0, 1.0, 0.5, 0.0, 1.0, 5.0)
    obst = torch.tensor([[[2.0, 1.0, 0.0, 1.0, 0.2]]])
    rows, rpart = joint_features(robot, obst, torch.ones(1, 1))
    expected = [4.0, 1.0, 0.0, 0.3, 0.0, -0.5, 0.0, -1.0, 1.0, 0.0, 0.2, 1.0, 0.5]
    assert rows.shape == (1, 1, 13)
    assert rows[0, 0].tolist() == pytest.approx(expected, abs=1e-6)
    assert rpart[0].tolist() == pytest.approx(expected[:6], abs=1e-6)


def test_joint_features_zero_padding_rows():
    robot = _robot(0.0, 0.0, 0.0, 0.0, 3.0, 4.0)
    obst = torch.tensor([[[1.0, 1.0, 0.0, 0.0, 0.3], [5.0, 5.0, 1.0, 1.0, 0.3]]])
    rows, _ = joint_features(robot, obst, torch.tensor([[1.0, 0.0]]))
    assert torch.count_nonzero(rows[0, 1]) == 0
    assert rows[0, 0, 0] == pytest.approx(5.0)  # dg


def test_robot_at_goal_uses_world_frame():
    rpart = robot_features(_robot(2.0, 2.0, 0.3, -0.4, 2.0, 2.0))
    assert rpart[0].tolist() == pytest.approx([0.0, 1.0, 0.0, 0.3, 0.3, -0.4], abs=1e-6)


def test_propagate_constant_velocity():
    robot = _robot(0.0, 0.0, 0.0, 0.0, 0.0, 4.0)
    obst = torch.tensor([[[1.0, 2.0, -1.0, 0.5, 0.3]]])
    vel = torch.tensor([[[0.0, 1.0], [1.0, 0.0]]])
    r_next, o_next = propagate(robot, obst, vel, 0.25)
    assert r_next.shape == (1, 2, 8) and o_next.shape == (1, 1, 1, 5)
    assert r_next[0, 0, :4].tolist() == pytest.approx([0.0, 0.25, 0.0, 1.0])
    assert r_next[0, 1, :4].tolist() == pytest.approx([0.25, 0.0, 1.0, 0.0])
    assert o_next[0, 0, 0].tolist() == pytest.approx([0.75, 2.125, -1.0, 0.5, 0.3])


@pytest.mark.parametrize(
    ("robot_xy", "obst_xy", "expected"),
    [
        ((0.0, 3.8), (5.0, 5.0), 1.0),  # within radius 0.3 of the goal (0, 4)
        ((0.0, 0.0), (0.5, 0.0), -0.25),  # overlapping: 0.5 - 0.6 < 0
        ((0.0, 0.0), (0.7, 0.0), (0.1 - 0.2) * 0.5 * 0.25),  # discomfort, d_min = 0.1
        ((0.0, 0.0), (0.9, 0.0), 0.0),  # d_min = 0.3 >= 0.2
        ((0.0, 3.8), (0.5, 3.8), -0.25),  # collision wins over success
    ],
)
def test_lookahead_reward_matches_crowdnav(robot_xy, obst_xy, expected):
    r_next = torch.tensor([[[*robot_xy, 0.0, 0.0, 0.0, 4.0, 1.0, 0.3]]])
    o_next = torch.tensor([[[[*obst_xy, 0.0, 0.0, 0.3]]]])
    r = lookahead_reward(r_next, o_next, torch.ones(1, 1), 0.25)
    assert float(r[0, 0]) == pytest.approx(expected, abs=1e-7)


def test_lookahead_reward_ignores_padding_and_empty_scene():
    r_next = torch.tensor([[[0.0, 0.0, 0.0, 0.0, 0.0, 4.0, 1.0, 0.3]]])
    robot = r_next[:, 0]
    obst, mask = append_pad_row(robot, torch.zeros(1, 0, 5), torch.zeros(1, 0))
    assert obst.shape == (1, 1, 5) and mask.tolist() == [[0.0]]
    r = lookahead_reward(r_next, obst.unsqueeze(1), mask, 0.25)
    assert float(r[0, 0]) == 0.0


def test_criticality_key_orders_by_time_to_collision():
    # Robot at rest facing +x; obstacle rows in the robot frame (13 features).
    def row(px, py, vx, vy):
        da = math.hypot(px, py)
        return [4.0, 1.0, 0.0, 0.3, 0.0, 0.0, px, py, vx, vy, 0.3, da, 0.6]

    rows = torch.tensor(
        [
            [
                row(3.0, 0.0, -1.0, 0.0),  # head-on: contact when 3 - t = 0.6 -> t = 2.4
                row(2.0, 0.0, -1.0, 0.0),  # t = 1.4
                row(0.0, 5.0, 1.0, 0.0),  # never collides, distance 5
                row(0.0, 2.0, 1.0, 0.0),  # never collides, distance 2
            ]
        ]
    )
    key = criticality_key(rows)[0]
    assert key[0].item() == pytest.approx(-1.0 / 3.4, abs=1e-6)  # -1 / (1 + TTC)
    assert key[1].item() == pytest.approx(-1.0 / 2.4, abs=1e-6)
    assert key[2].item() == pytest.approx(5.0) and key[3].item() == pytest.approx(2.0)
    order = torch.argsort(key, descending=True).tolist()
    assert order == [2, 3, 0, 1]  # far safe, near safe, late collision, imminent last


def test_criticality_key_keeps_close_distances_and_overlaps_apart():
    """Keys of obstacles 1e-4 m apart differ (an offset key 1e6 + d rounded them to one value,
    and torch and ONNX broke the tie differently); overlapping obstacles sort last, deepest
    last of all."""

    def row(px, py, vx, vy):
        da = math.hypot(px, py)
        return [4.0, 1.0, 0.0, 0.3, 0.0, 0.0, px, py, vx, vy, 0.3, da, 0.6]

    rows = torch.tensor(
        [
            [
                row(0.0, 1.1731, 1.0, 0.0),  # never collides, distance 1.1731
                row(0.0, 1.1732, 1.0, 0.0),  # never collides, distance 1.1732
                row(0.5, 0.0, 0.0, 0.0),  # overlapping (0.5 < 0.6), shallow
                row(0.2, 0.0, 0.0, 0.0),  # overlapping, deep
                row(2.0, 0.0, -1.0, 0.0),  # contact in 1.4 s
            ]
        ]
    )
    key = criticality_key(rows)[0]
    assert len(set(key.tolist())) == 5
    assert torch.argsort(key, descending=True).tolist() == [1, 0, 4, 2, 3]
    assert key[3].item() == pytest.approx(0.2**2 - 0.6**2 - 1.0, abs=1e-6)
