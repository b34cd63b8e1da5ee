"""``BridgeConfig`` and ``MockConfig``, and the one set of checks both validate with.

Both are plain frozen dataclasses with one docstring right under each field (the CLI's option
help is generated from them). Units are in the field names or docstrings: metres, seconds, Hz,
m/s. Every check raises ``ValueError`` naming the field, what was expected and what was given.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

from . import _protocol as P
from ._connection import parse_connection
from ._faults import FaultConfig

ON_GOAL = ("hover", "land", "rtl")
MAX_TICK_HZ = 50.0
DEFAULT_MOCK_CONNECTIONS = {"px4": "udpout:127.0.0.1:14540", "ardupilot": "udpout:127.0.0.1:14550"}
TRAFFIC_KINDS = ("local", "global", "adsb")
CROWD_START = ("airborne", "immediately")


# ---------------------------------------------------------------------- shared checks
def check_number(
    name: str, value: object, *, gt: float | None = None, ge: float | None = None
) -> None:
    """A finite real number (not a bool), optionally ``> gt`` or ``>= ge``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    if gt is not None and not value > gt:
        raise ValueError(f"{name}: expected > {gt:g}, got {value!r}")
    if ge is not None and not value >= ge:
        raise ValueError(f"{name}: expected >= {ge:g}, got {value!r}")


def check_int(name: str, value: object, *, low: int, high: int) -> None:
    """An integer (not a bool) in ``low..high``."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{name}: expected an integer {low}..{high}, got {value!r}")


def check_choice(name: str, value: object, choices: Iterable[str]) -> None:
    choices = tuple(choices)
    if value not in choices:
        raise ValueError(f"{name}: expected one of {list(choices)}, got {value!r}")


def check_signing_key(key: bytes | None) -> None:
    if key is not None and len(key) != 32:
        raise ValueError(f"signing_key: expected 32 bytes, got {len(key)}")


def _check_all(obj: object, names: Iterable[str], **bound: float) -> None:
    for name in names:
        check_number(name, getattr(obj, name), **bound)


# ---------------------------------------------------------------------- bridge
@dataclass(frozen=True, kw_only=True)
class BridgeConfig:
    """Everything a flight needs. Planner frame: x = East, y = North, metres, anchored so the
    vehicle's start position is ``start_world``; altitudes in metres above the EKF origin."""

    connection: str
    """pymavlink connection string: udpin:/udpout:/tcp:/tcpin:HOST:PORT or a serial device
    (/dev/ttyACM0, /dev/ttyUSB0,57600, COM3)."""
    goal_world: tuple[float, float]
    """Goal in the planner frame (x = East, y = North, m)."""
    start_world: tuple[float, float] = (0.0, 0.0)
    """Planner-frame name of the vehicle's start position (m)."""
    altitude_m: float = 2.0
    """Flight altitude above the EKF origin (m)."""
    dt: float = 0.25
    """Planner tick (s), 1/50 .. 1; must equal the model's dt (baselines: any)."""
    v_pref: float = 1.0
    """Preferred speed given to the planner (m/s)."""
    radius: float = 0.3
    """Vehicle radius for planning and separation (m)."""
    max_speed: float = 1.0
    """Hard limit on every setpoint's speed (m/s)."""
    max_vertical_speed: float = 1.0
    """Limit on the vertical setpoint speed (m/s)."""
    goal_tolerance_m: float | None = None
    """Goal reached within this distance (m); None: the vehicle radius (the simulator's rule)."""
    time_limit_s: float = 30.0
    """Timeout of the planning phase (s)."""
    flavor: str = "auto"
    """Expected autopilot: auto (detect from the heartbeat), px4 or ardupilot."""
    vehicle_sysid: int = 1
    """System id of the vehicle to fly."""
    obstacle_sysids: tuple[int, ...] = tuple(range(2, 12))
    """System ids whose LOCAL_POSITION_NED / GLOBAL_POSITION_INT are obstacles."""
    traffic_sysids: tuple[int, ...] | None = None
    """System ids whose ADSB_VEHICLE reports are obstacles; None: the vehicle's own id."""
    obstacle_radius: float = 0.3
    """Radius of MAVLink obstacle vehicles (m)."""
    traffic_radius: float = 0.3
    """Radius of ADS-B traffic (m)."""
    obstacle_timeout_s: float = 2.0
    """Forget an obstacle not heard from for this long (s)."""
    vertical_band_m: float | None = 10.0
    """Ignore obstacles more than this far above / below us (m); None: no band."""
    position_timeout_s: float = 0.5
    """Own position older than this (s) is stale: hover."""
    heartbeat_timeout_s: float = 3.0
    """Abort when no vehicle heartbeat arrives for this long (s)."""
    connect_timeout_s: float = 15.0
    """Seconds to wait for the vehicle's first heartbeat."""
    setup_timeout_s: float = 30.0
    """Seconds allowed for each of mode switch, arming and climb."""
    position_rate_hz: float = 20.0
    """LOCAL_POSITION_NED rate requested from the vehicle (Hz)."""
    on_goal: str = "hover"
    """At the goal: hover, land or rtl (return to launch)."""
    hover_s: float = 1.0
    """Zero-velocity setpoints sent for this long at the goal and on fail-safe stops (s)."""
    altitude_gain: float = 1.0
    """Proportional gain of the altitude hold (1/s)."""
    signing_key: bytes | None = None
    """MAVLink 2 signing key (32 bytes); None: unsigned."""
    allow_remote: bool = False
    """Allow non-loopback hosts in ``connection``."""
    source_system: int = 255
    """Our own system id."""
    source_component: int = P.BRIDGE_COMPONENT_ID
    """Our own component id (191, onboard computer)."""
    trajectory_csv: str | None = None
    """Write the trajectory log (own vehicle and obstacles per tick) here."""

    def __post_init__(self) -> None:
        for name in ("goal_world", "start_world"):
            v = getattr(self, name)
            if len(v) != 2 or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                for x in v
            ):
                raise ValueError(f"{name}: expected two finite numbers (x=E, y=N), got {v!r}")
        check_number("dt", self.dt, gt=0.0)
        if self.dt < 1.0 / MAX_TICK_HZ - 1e-12 or self.dt > 1.0:
            raise ValueError(f"dt: expected 1/{MAX_TICK_HZ:.0f} s (50 Hz) .. 1 s, got {self.dt}")
        _check_all(
            self,
            (
                "altitude_m",
                "v_pref",
                "max_speed",
                "max_vertical_speed",
                "time_limit_s",
                "position_timeout_s",
                "heartbeat_timeout_s",
                "connect_timeout_s",
                "setup_timeout_s",
                "position_rate_hz",
                "obstacle_timeout_s",
                "altitude_gain",
            ),
            gt=0.0,
        )
        _check_all(self, ("radius", "obstacle_radius", "traffic_radius", "hover_s"), ge=0.0)
        if self.goal_tolerance_m is not None:
            check_number("goal_tolerance_m", self.goal_tolerance_m, gt=0.0)
        if self.vertical_band_m is not None:
            check_number("vertical_band_m", self.vertical_band_m, gt=0.0)
        check_choice("flavor", self.flavor, ("auto", *P.FLAVORS))
        check_choice("on_goal", self.on_goal, ON_GOAL)
        check_int("vehicle_sysid", self.vehicle_sysid, low=1, high=255)
        check_int("source_system", self.source_system, low=1, high=255)
        for s in self.obstacle_sysids:
            check_int("obstacle_sysids", s, low=1, high=255)
        for s in self.traffic_sysids or ():
            check_int("traffic_sysids", s, low=1, high=255)
        if self.vehicle_sysid in self.obstacle_sysids:
            raise ValueError(
                f"obstacle_sysids: must not contain the vehicle's system id {self.vehicle_sysid}"
            )
        if self.source_system in (self.vehicle_sysid, *self.obstacle_sysids):
            raise ValueError(
                f"source_system: {self.source_system} clashes with the vehicle or an obstacle id"
            )
        check_signing_key(self.signing_key)
        parse_connection(self.connection, allow_remote=self.allow_remote)

    @property
    def goal_tolerance(self) -> float:
        """The goal tolerance in effect (m): ``goal_tolerance_m`` or the vehicle radius."""
        return self.radius if self.goal_tolerance_m is None else self.goal_tolerance_m


# ---------------------------------------------------------------------- mock
@dataclass(frozen=True, kw_only=True)
class MockConfig:
    """Mock autopilot settings. Distances in metres, rates in Hz, times in seconds."""

    flavor: str = "px4"
    """Autopilot conventions: px4 or ardupilot (heartbeat type, custom modes, timeouts)."""
    connection: str | None = None
    """pymavlink connection string; None: udpout to the flavor's default port."""
    obstacles: int = 5
    """Number of obstacle vehicles in the crossing scenario, per patch on a long route (0..50)."""
    seed: int = 0
    """Seed of the scenario (test case 0 of this seed)."""
    scenario: str = "circle-crossing"
    """Obstacle scenario: circle-crossing, square-crossing or long-route (patches of crossing
    obstacles along a straight route; the vehicle's home is the route's start)."""
    crossing_radius_m: float = 4.0
    """Circle radius R (m); the vehicle's home is the robot start (0, -R)."""
    route_length_m: float = 100.0
    """long-route: length of the route (m, 20..200)."""
    route_patches: int = 3
    """long-route: number of obstacle patches along the route (>= 1)."""
    obstacle_radius_m: float = 0.3
    """Obstacle radius (m)."""
    obstacle_v_pref: float = 1.0
    """Obstacle preferred speed (m/s)."""
    obstacle_altitude_m: float = 2.0
    """Altitude the obstacles fly at (m above home)."""
    obstacle_sysid_base: int = 2
    """System id of the first obstacle; the others follow."""
    traffic: str = "local"
    """How obstacles are published: local, global (own system ids) or adsb (relayed)."""
    vehicle_visible: bool = False
    """Obstacles see and avoid our vehicle (false: it is invisible to them, as in training)."""
    vehicle_radius_m: float = 0.3
    """Our vehicle's radius, for the true separation (m)."""
    crowd_start: str = "airborne"
    """When obstacles start moving: airborne or immediately."""
    crowd_start_altitude_m: float | None = None
    """Altitude that counts as airborne (m); None: 80 % of obstacle_altitude_m."""
    crowd_dt_s: float = 0.25
    """Tick of the obstacles' ORCA (s)."""
    physics_hz: float = 50.0
    """Rate of the vehicle physics (Hz)."""
    heartbeat_hz: float = 1.0
    """Vehicle HEARTBEAT rate (Hz)."""
    position_hz: float = 10.0
    """LOCAL_POSITION_NED rate before SET_MESSAGE_INTERVAL changes it (Hz)."""
    global_position_hz: float = 2.0
    """GLOBAL_POSITION_INT rate before SET_MESSAGE_INTERVAL changes it (Hz)."""
    obstacle_hz: float = 10.0
    """Obstacle position rate (Hz)."""
    response_time_s: float = 0.2
    """First-order velocity response time constant (s)."""
    faults: FaultConfig = field(default_factory=FaultConfig)
    """Injected faults: loss, latency, heartbeat / position dropouts."""
    rogue_sysid: int | None = None
    """An unconfigured system spoofing a vehicle on ours and commanding it (a bridge ignores it)."""
    signing_key: bytes | None = None
    """MAVLink 2 signing key (32 bytes); None: unsigned."""
    duration_s: float | None = None
    """Stop after this many seconds; None: run until stopped."""
    record: str | None = None
    """Write a JSON log of setpoints, commands and events here at exit."""
    allow_remote: bool = False
    """Allow a non-loopback host in ``connection``."""

    def __post_init__(self) -> None:
        from cdplan._scenarios import SCENARIOS

        check_choice("flavor", self.flavor, P.FLAVORS)
        check_int("obstacles", self.obstacles, low=0, high=50)
        check_choice("scenario", self.scenario, SCENARIOS)
        check_number("route_length_m", self.route_length_m, gt=0.0)
        if not 20.0 <= self.route_length_m <= 200.0:
            raise ValueError(
                f"route_length_m: expected a route of 20..200 m, got {self.route_length_m}"
            )
        check_int("route_patches", self.route_patches, low=1, high=20)
        check_choice("traffic", self.traffic, TRAFFIC_KINDS)
        check_choice("crowd_start", self.crowd_start, CROWD_START)
        _check_all(
            self,
            (
                "crossing_radius_m",
                "obstacle_v_pref",
                "crowd_dt_s",
                "physics_hz",
                "heartbeat_hz",
                "position_hz",
                "global_position_hz",
                "obstacle_hz",
            ),
            gt=0.0,
        )
        _check_all(
            self,
            ("obstacle_radius_m", "obstacle_altitude_m", "vehicle_radius_m", "response_time_s"),
            ge=0.0,
        )
        last = self.obstacle_sysid_base + self.obstacle_vehicles - 1
        if not (2 <= self.obstacle_sysid_base and last <= 254):
            raise ValueError(
                f"obstacle_sysid_base: obstacles need ids {self.obstacle_sysid_base}..{last}, "
                "expected within 2..254"
            )
        if self.rogue_sysid is not None and (
            not 2 <= self.rogue_sysid <= 254 or self.obstacle_sysid_base <= self.rogue_sysid <= last
        ):
            raise ValueError(
                f"rogue_sysid: expected 2..254 outside the obstacle ids "
                f"{self.obstacle_sysid_base}..{last}, got {self.rogue_sysid}"
            )
        check_signing_key(self.signing_key)
        parse_connection(self.resolved_connection, allow_remote=self.allow_remote)

    @property
    def obstacle_vehicles(self) -> int:
        """How many obstacle vehicles the mock flies (``obstacles`` per patch on a long route)."""
        per = self.route_patches if self.scenario == "long-route" else 1
        return self.obstacles * per

    @property
    def resolved_connection(self) -> str:
        """The connection in effect: ``connection`` or the flavor's default udpout."""
        return self.connection or DEFAULT_MOCK_CONNECTIONS[self.flavor]
