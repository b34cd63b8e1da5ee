"""The 81-action set shared by the simulator, the trainer, the exported graph and the runtime.

Index 0 is *stop*. Indices 1..80 follow CrowdNav's ``itertools.product(rotations, speeds)`` order:
``index = 1 + heading_j * N_SPEEDS + speed_i`` with heading ``theta_j = 2*pi*j/16`` (world frame,
radians, counter-clockwise from +x) and speed ``v_i = (e^((i+1)/5) - 1) / (e - 1) * v_pref``
(m/s, i = 0..4). Velocities are world-frame (holonomic robot).
"""

from __future__ import annotations

import math

import numpy as np

N_SPEEDS = 5
N_HEADINGS = 16
N_ACTIONS = 1 + N_SPEEDS * N_HEADINGS  # 81

#: Speeds as a fraction of ``v_pref``, shape (5,), increasing; the last one is exactly 1.
SPEED_FRACTIONS = np.array(
    [(math.exp((i + 1) / N_SPEEDS) - 1.0) / (math.e - 1.0) for i in range(N_SPEEDS)],
    dtype=np.float64,
)
#: Headings in radians, shape (16,), world frame.
HEADINGS = np.arange(N_HEADINGS, dtype=np.float64) * (2.0 * math.pi / N_HEADINGS)


def unit_action_set() -> np.ndarray:
    """Action velocities for ``v_pref = 1`` as a (81, 2) float64 array (m/s, world frame)."""
    out = np.zeros((N_ACTIONS, 2), dtype=np.float64)
    h = np.repeat(HEADINGS, N_SPEEDS)  # heading-major, as CrowdNav's product(rotations, speeds)
    s = np.tile(SPEED_FRACTIONS, N_HEADINGS)
    out[1:, 0] = s * np.cos(h)
    out[1:, 1] = s * np.sin(h)
    return out


def action_set(v_pref: float = 1.0) -> np.ndarray:
    """Action velocities scaled by ``v_pref`` (m/s), shape (81, 2), float64, world frame."""
    return unit_action_set() * float(v_pref)


def action_velocity(index: int, v_pref: float = 1.0) -> np.ndarray:
    """World-frame velocity (m/s), shape (2,), of action ``index`` in [0, 81)."""
    if not 0 <= int(index) < N_ACTIONS:
        raise ValueError(f"action index: expected an integer in [0, {N_ACTIONS}), got {index}")
    return unit_action_set()[int(index)] * float(v_pref)
