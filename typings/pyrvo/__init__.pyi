# Type stub for pyrvo (RVO2 / ORCA bindings): the compiled extension ships no stubs and its
# __init__ re-exports with a star import that pyright cannot see through. Declares what cdplan
# calls (signatures from pyrvo's orca_bind.cpp); 2D vectors are any (x, y) sequence.
from collections.abc import Sequence
from typing import overload

import numpy as np

_Vec = Sequence[float] | np.ndarray

class Vector2:
    @property
    def x(self) -> float: ...
    @property
    def y(self) -> float: ...
    def to_tuple(self) -> tuple[float, float]: ...

class RVOSimulator:
    @overload
    def __init__(self) -> None: ...
    @overload
    def __init__(
        self,
        time_step: float,
        neighbor_dist: float,
        max_neighbors: int,
        time_horizon: float,
        time_horizon_obst: float,
        radius: float,
        max_speed: float,
        velocity: Vector2 = ...,
    ) -> None: ...
    @overload
    def add_agent(self, position: _Vec) -> int: ...
    @overload
    def add_agent(
        self,
        position: _Vec,
        neighbor_dist: float,
        max_neighbors: int,
        time_horizon: float,
        time_horizon_obst: float,
        radius: float,
        max_speed: float,
        velocity: _Vec = ...,
    ) -> int: ...
    def do_step(self) -> None: ...
    def get_num_agents(self) -> int: ...
    def get_agent_velocity(self, agent_no: int) -> Vector2: ...
    def set_agent_position(self, agent_no: int, position: _Vec) -> None: ...
    def set_agent_velocity(self, agent_no: int, velocity: _Vec) -> None: ...
    def set_agent_pref_velocity(self, agent_no: int, velocity: _Vec) -> None: ...
    def set_time_step(self, time_step: float) -> None: ...
