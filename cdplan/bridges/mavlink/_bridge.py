"""``MavlinkBridge``: fly a PX4 or ArduPilot vehicle with the planner over MAVLink 2.

Sequence (docs/mavlink.md has the diagram):

1. open the link, wait for the vehicle's HEARTBEAT (configured system id, component 1, an
   autopilot type) and detect the flavor from its ``autopilot`` field;
2. request LOCAL_POSITION_NED (and GLOBAL_POSITION_INT, to place global traffic) with
   MAV_CMD_SET_MESSAGE_INTERVAL and wait for our own position;
3. PX4: stream zero-velocity setpoints, switch to OFFBOARD, arm, climb with velocity setpoints;
   ArduPilot: GUIDED, arm, MAV_CMD_NAV_TAKEOFF to the altitude;
4. every tick (``dt``): read own state and obstacles, convert NED -> planner frame, call
   the planner (a :class:`cdplan.sim.Policy`), convert back, hold altitude, clamp, send
   SET_POSITION_TARGET_LOCAL_NED;
5. at the goal: hover (keep streaming zero velocity for ``hover_s``), land or return to launch.

Fail-safes: hover (zero velocity) when our own position is stale, when the planner raises, and on
Ctrl-C before exiting; stop commanding and abort when the vehicle's heartbeat is lost or it leaves
the commanded mode; every setpoint is finite and within the speed limits
(:func:`~cdplan.bridges.mavlink._setpoint.safe_velocity_ned`); messages from system ids other
than the vehicle and the configured obstacle / traffic sources are ignored.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _protocol as P
from ._connection import Endpoint, bound_port, open_link, parse_connection, setup_signing
from ._frames import PlannerFrame, ned_from_world, world_from_ned
from ._obstacles import ObstacleTracker
from ._planners import PlannerLike
from ._report import FlightReport, tick_statistics, write_trajectory_csv
from ._setpoint import altitude_hold_vz, safe_velocity_ned

ON_GOAL = ("hover", "land", "rtl")
MAX_TICK_HZ = 50.0


class BridgeAbort(RuntimeError):
    """The flight cannot go on (heartbeat lost, mode refused...); the message says why."""


@dataclass(frozen=True, kw_only=True)
class BridgeConfig:
    """Everything a flight needs. Planner frame: x = East, y = North, metres, anchored so the
    vehicle's start position is ``start_world``; altitudes in metres above the EKF origin."""

    connection: str
    goal_world: tuple[float, float]
    start_world: tuple[float, float] = (0.0, 0.0)
    altitude_m: float = 2.0
    dt: float = 0.25
    v_pref: float = 1.0
    radius: float = 0.3
    max_speed: float = 1.0
    max_vertical_speed: float = 1.0
    goal_tolerance_m: float | None = None  # None: the vehicle radius (the simulator's rule)
    time_limit_s: float = 30.0
    flavor: str = "auto"  # auto | px4 | ardupilot
    vehicle_sysid: int = 1
    obstacle_sysids: tuple[int, ...] = tuple(range(2, 12))
    traffic_sysids: tuple[int, ...] | None = None  # ADSB_VEHICLE sources; None = the vehicle
    obstacle_radius: float = 0.3
    traffic_radius: float = 0.3
    obstacle_timeout_s: float = 2.0
    vertical_band_m: float | None = 10.0
    position_timeout_s: float = 0.5
    heartbeat_timeout_s: float = 3.0
    connect_timeout_s: float = 15.0
    setup_timeout_s: float = 30.0
    position_rate_hz: float = 20.0
    on_goal: str = "hover"
    hover_s: float = 1.0
    altitude_gain: float = 1.0
    signing_key: bytes | None = None
    allow_remote: bool = False
    source_system: int = 255
    source_component: int = P.BRIDGE_COMPONENT_ID
    trajectory_csv: str | None = None

    def __post_init__(self) -> None:
        def finite(name: str, v: float, *, low: float | None = None, strict: bool = True) -> None:
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name}: expected a finite number, got {v!r}")
            if low is not None and (v <= low if strict else v < low):
                raise ValueError(f"{name}: expected {'>' if strict else '>='} {low}, got {v}")

        for name in ("goal_world", "start_world"):
            v = getattr(self, name)
            if len(v) != 2 or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in v):
                raise ValueError(f"{name}: expected two finite numbers (x=E, y=N), got {v!r}")
        finite("altitude_m", self.altitude_m, low=0.0)
        finite("dt", self.dt, low=0.0)
        if self.dt < 1.0 / MAX_TICK_HZ - 1e-12 or self.dt > 1.0:
            raise ValueError(f"dt: expected 1/{MAX_TICK_HZ:.0f} s (50 Hz) .. 1 s, got {self.dt}")
        for name in (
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
        ):
            finite(name, getattr(self, name), low=0.0)
        for name in ("radius", "obstacle_radius", "traffic_radius", "hover_s"):
            finite(name, getattr(self, name), low=0.0, strict=False)
        if self.goal_tolerance_m is not None:
            finite("goal_tolerance_m", self.goal_tolerance_m, low=0.0)
        if self.flavor not in ("auto", *P.FLAVORS):
            raise ValueError(f"flavor: expected auto, px4 or ardupilot, got {self.flavor!r}")
        if self.on_goal not in ON_GOAL:
            raise ValueError(f"on_goal: expected one of {list(ON_GOAL)}, got {self.on_goal!r}")
        for name in ("vehicle_sysid", "source_system"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 1 <= v <= 255):
                raise ValueError(f"{name}: expected an integer 1..255, got {v!r}")
        for s in (*self.obstacle_sysids, *(self.traffic_sysids or ())):
            if not (isinstance(s, int) and 1 <= s <= 255):
                raise ValueError(f"obstacle/traffic system id: expected 1..255, got {s!r}")
        if self.vehicle_sysid in self.obstacle_sysids:
            raise ValueError(
                f"obstacle_sysids: must not contain the vehicle's system id {self.vehicle_sysid}"
            )
        if self.source_system in (self.vehicle_sysid, *self.obstacle_sysids):
            raise ValueError(
                f"source_system: {self.source_system} clashes with the vehicle or an obstacle id"
            )
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ValueError(f"signing_key: expected 32 bytes, got {len(self.signing_key)}")
        parse_connection(self.connection, allow_remote=self.allow_remote)

    @property
    def goal_tolerance(self) -> float:
        return self.radius if self.goal_tolerance_m is None else self.goal_tolerance_m


@dataclass(frozen=True)
class TickState:
    """What one tick saw and did, for ``on_tick`` hooks (the viewer). Planner frame, metres.

    ``obstacles_world`` is (n, 5): px, py, vx, vy, radius. ``velocity_world`` is the horizontal
    command sent (after the fail-safes), ``phase`` one of setup / climb / plan / hover / land.
    """

    t_s: float
    phase: str
    pos_world: np.ndarray
    vel_world: np.ndarray
    altitude_m: float
    goal_world: np.ndarray
    obstacles_world: np.ndarray
    velocity_world: np.ndarray
    min_separation_m: float | None


@dataclass
class _Own:
    pos_ned: np.ndarray | None = None
    vel_ned: np.ndarray | None = None
    stamp: float = -math.inf
    heartbeat_stamp: float = -math.inf
    base_mode: int = 0
    custom_mode: int = 0
    autopilot: int | None = None
    acks: dict[int, int] = field(default_factory=dict)  # command -> last MAV_RESULT


class MavlinkBridge:
    """Flies one vehicle to one goal with a planner. Use :meth:`fly` (blocking) once.

    ``planner``: a :class:`cdplan.sim.Policy` (``reset()``, ``policy(obs) -> velocity``, world
    frame, m/s; :func:`load_planner`'s result) or a :class:`cdplan.runtime.Planner` (adapted by
    :func:`cdplan.sim.as_policy`). ``on_tick(state: TickState)`` is called after
    each tick (exceptions in it are recorded as events, never stop the flight). ``link`` lets a
    caller pass an already-open pymavlink connection (``--mock`` binds port 0 first).
    """

    def __init__(
        self,
        *,
        config: BridgeConfig,
        planner: PlannerLike,
        planner_name: str = "planner",
        on_tick: Callable[[TickState], None] | None = None,
        link: Any = None,
        log: Callable[[str], None] | None = None,
    ) -> None:
        from cdplan.sim import as_policy

        self.config = config
        self.planner = as_policy(planner)
        self.planner_name = planner_name
        self.on_tick = on_tick
        self._log = log or (lambda _msg: None)
        self.endpoint: Endpoint = parse_connection(
            config.connection, allow_remote=config.allow_remote
        )
        self.link = link
        self._own = _Own()
        self._tracker = ObstacleTracker(
            radius=config.obstacle_radius,
            traffic_radius=config.traffic_radius,
            timeout_s=config.obstacle_timeout_s,
            vertical_band_m=config.vertical_band_m,
        )
        self._traffic_ids = frozenset(
            (config.vehicle_sysid,) if config.traffic_sysids is None else config.traffic_sysids
        )
        self._obstacle_ids = frozenset(config.obstacle_sysids)
        self._t0 = time.monotonic()
        self._last_hb_sent = -math.inf
        self._events: list[str] = []
        self._ignored: dict[int, int] = {}
        self._rejected_signatures = 0
        self._own_global: tuple[float, float, float, float] | None = None
        self.flavor: str | None = None
        #: True after a flight ended by Ctrl-C (the CLI exits 130).
        self.interrupted = False
        # report counters
        self._sent = 0
        self._clamped = 0
        self._hover_ticks = 0
        self._stale_ticks = 0
        self._planner_errors = 0
        self._rows: list[tuple] = []
        self._min_sep: float | None = None
        self._obstacle_keys: set[str] = set()
        self._obstacle_alt = np.zeros(0)

    # ================================================================== public
    @property
    def ignored_messages(self) -> dict[int, int]:
        """System id -> count of messages ignored because that id is not configured."""
        return dict(self._ignored)

    def fly(self) -> FlightReport:
        """Connect, take off, fly to the goal, finish; always returns a report (never raises for
        flight outcomes; ``KeyboardInterrupt`` becomes outcome ``aborted`` after hovering)."""
        cfg = self.config
        self._t0 = time.monotonic()
        outcome, reason = "aborted", "not started"
        frame: PlannerFrame | None = None
        plan_t0: float | None = None
        stamps: list[float] = []
        sent_at_plan_start = sent_at_plan_end = 0
        plan_end: float | None = None
        commanding = False
        try:
            if self.link is None:
                self.link = open_link(
                    self.endpoint,
                    source_system=cfg.source_system,
                    source_component=cfg.source_component,
                )
            if cfg.signing_key is not None:
                setup_signing(self.link, cfg.signing_key)
            self._wait_vehicle()
            self._request_streams()
            self._wait_position()
            frame = PlannerFrame(start_ned=self._own.pos_ned, start_world=cfg.start_world)
            commanding = True
            self._take_off(frame)
            plan_t0 = time.monotonic()
            sent_at_plan_start = self._sent
            outcome, reason = self._plan_loop(frame, plan_t0, stamps)
            plan_end = time.monotonic()
            sent_at_plan_end = self._sent
            self._finish(frame)
        except KeyboardInterrupt:
            outcome, reason = "aborted", "interrupted (Ctrl-C): hovered, then exited"
            self._event(reason)
            if commanding and frame is not None:
                self._hover_for(frame, cfg.hover_s, phase="hover")
            self.interrupted = True
        except BridgeAbort as exc:
            outcome, reason = "aborted", str(exc)
            self._event(reason)
        except OSError as exc:  # serial unplugged, socket closed under us...
            outcome, reason = "aborted", f"link error: {exc}"
            self._event(reason)
        end = time.monotonic()
        if plan_end is None:
            plan_end, sent_at_plan_end = end, self._sent
        pos_w = None
        if frame is not None and self._own.pos_ned is not None:
            pos_w = frame.pos_world(self._own.pos_ned)
        dist = None if pos_w is None else float(np.hypot(*(np.asarray(cfg.goal_world) - pos_w)))
        if outcome in ("reached", "timeout") and self._min_sep is not None and self._min_sep < 0:
            outcome, reason = (
                "collision",
                f"{reason}, but the separation fell to {self._min_sep:.2f} m",
            )
        mean, std, mx = tick_statistics(stamps)
        flight_time = 0.0 if plan_t0 is None else plan_end - plan_t0
        n_plan_sent = sent_at_plan_end - sent_at_plan_start if plan_t0 is not None else 0
        csv_path = None
        if cfg.trajectory_csv:
            write_trajectory_csv(self._rows, cfg.trajectory_csv)
            csv_path = str(cfg.trajectory_csv)
        if self._ignored:
            self._event(f"ignored messages from unconfigured system ids {dict(self._ignored)}")
        if self._rejected_signatures:
            self._event(f"rejected {self._rejected_signatures} messages with a bad or no signature")
        return FlightReport(
            outcome=outcome,
            reason=reason,
            flavor=self.flavor or "unknown",
            planner=self.planner_name,
            start_world=[float(x) for x in cfg.start_world],
            goal_world=[float(x) for x in cfg.goal_world],
            altitude_m=float(cfg.altitude_m),
            flight_time_s=float(flight_time),
            total_time_s=float(end - self._t0),
            min_separation_m=self._min_sep,
            final_distance_to_goal_m=dist,
            path_length_m=self._path_length(),
            ticks=len(stamps),
            tick_dt_s=float(cfg.dt),
            setpoint_rate_hz=float(n_plan_sent / flight_time) if flight_time > 0 else 0.0,
            tick_period_mean_s=mean,
            tick_jitter_s=std,
            tick_period_max_s=mx,
            hover_ticks=self._hover_ticks,
            planner_errors=self._planner_errors,
            stale_position_ticks=self._stale_ticks,
            clamped_setpoints=self._clamped,
            obstacles_seen=len(self._obstacle_keys),
            signed=cfg.signing_key is not None,
            trajectory_csv=csv_path,
            events=list(self._events),
        )

    def close(self) -> None:
        if self.link is not None:
            try:
                self.link.close()
            except OSError:
                pass

    # ================================================================== messages
    def _now(self) -> float:
        return time.monotonic()

    def _event(self, text: str) -> None:
        stamped = f"t={self._now() - self._t0:.2f}s {text}"
        self._events.append(stamped)
        self._log(stamped)

    def _drain(self) -> None:
        """Handle every message waiting on the link (non-blocking, so nothing is discarded)."""
        while True:
            msg = self.link.recv_match(blocking=False)
            if msg is None:
                return
            self._handle(msg)

    def _handle(self, msg: Any) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            if "signature" in str(getattr(msg, "reason", "")).lower():
                self._rejected_signatures += 1
            return
        sysid = msg.get_srcSystem()
        compid = msg.get_srcComponent()
        now = self._now()
        cfg = self.config
        if sysid == cfg.vehicle_sysid and compid == P.AUTOPILOT_COMPONENT_ID:
            if mtype == "HEARTBEAT":
                if msg.autopilot == P.AUTOPILOT_INVALID or msg.type in P.NON_VEHICLE_TYPES:
                    return
                o = self._own
                o.heartbeat_stamp = now
                o.base_mode = int(msg.base_mode)
                o.custom_mode = int(msg.custom_mode)
                o.autopilot = int(msg.autopilot)
            elif mtype == "LOCAL_POSITION_NED":
                pos = np.array([msg.x, msg.y, msg.z], dtype=np.float64)
                vel = np.array([msg.vx, msg.vy, msg.vz], dtype=np.float64)
                if np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)):
                    self._own.pos_ned, self._own.vel_ned, self._own.stamp = pos, vel, now
            elif mtype == "GLOBAL_POSITION_INT":
                self._own_global = (
                    msg.lat * 1e-7,
                    msg.lon * 1e-7,
                    msg.alt * 1e-3,
                    msg.relative_alt * 1e-3,
                )
                if self._own.pos_ned is not None and self._tracker.ref_lat_deg is None:
                    lat, lon, amsl, rel = self._own_global
                    self._tracker.set_reference_from_own(
                        lat_deg=lat,
                        lon_deg=lon,
                        amsl_m=amsl,
                        relative_alt_m=rel,
                        north_m=float(self._own.pos_ned[0]),
                        east_m=float(self._own.pos_ned[1]),
                    )
            elif mtype == "COMMAND_ACK":
                if msg.target_system in (0, cfg.source_system):
                    self._own.acks[int(msg.command)] = int(msg.result)
            elif mtype == "ADSB_VEHICLE" and sysid in self._traffic_ids:
                self._tracker.update_adsb(msg, now)
            elif mtype == "STATUSTEXT":
                self._event(f"vehicle: {msg.text}")
            return
        if sysid == cfg.vehicle_sysid:
            if mtype == "ADSB_VEHICLE" and sysid in self._traffic_ids:
                self._tracker.update_adsb(msg, now)  # an ADS-B receiver component
            return
        if sysid in self._obstacle_ids:
            if mtype == "LOCAL_POSITION_NED":
                self._tracker.update_local(sysid, msg, now)
            elif mtype == "GLOBAL_POSITION_INT":
                self._tracker.update_global(sysid, msg, now)
            elif mtype == "ADSB_VEHICLE" and sysid in self._traffic_ids:
                self._tracker.update_adsb(msg, now)
            return
        if sysid in self._traffic_ids:
            if mtype == "ADSB_VEHICLE":
                self._tracker.update_adsb(msg, now)
            return
        if sysid != cfg.source_system:
            self._ignored[sysid] = self._ignored.get(sysid, 0) + 1

    # ================================================================== sending
    def _heartbeat_if_due(self) -> None:
        now = self._now()
        if now - self._last_hb_sent >= 1.0:
            self._last_hb_sent = now
            self.link.mav.heartbeat_send(
                P.TYPE_ONBOARD_CONTROLLER, P.AUTOPILOT_INVALID, 0, 0, P.STATE_ACTIVE
            )

    def _command(self, command: int, *params: float) -> None:
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self._own.acks.pop(command, None)
        self.link.mav.command_long_send(
            self.config.vehicle_sysid, P.AUTOPILOT_COMPONENT_ID, command, 0, *p
        )

    def _command_was_unsafe(self, vel_ned: np.ndarray) -> bool:
        """Non-finite, or horizontally faster than the limit (what ``clamped_setpoints`` counts;
        trimming the altitude-hold component to fit the 3D limit is routine, not counted)."""
        v = np.asarray(vel_ned, dtype=np.float64)
        if not np.all(np.isfinite(v)):
            return True
        return bool(math.hypot(v[0], v[1]) > self.config.max_speed * (1 + 1e-6))

    def _send_velocity(self, vel_ned: np.ndarray) -> np.ndarray:
        """Clamp and send one velocity setpoint (NED, m/s); returns what was sent."""
        cfg = self.config
        v, changed = safe_velocity_ned(
            vel_ned, max_speed=cfg.max_speed, max_vertical_speed=cfg.max_vertical_speed
        )
        if changed and self._command_was_unsafe(vel_ned):
            self._clamped += 1
        t_ms = int((self._now() - self._t0) * 1000) & 0xFFFFFFFF
        self.link.mav.set_position_target_local_ned_send(
            t_ms,
            cfg.vehicle_sysid,
            P.AUTOPILOT_COMPONENT_ID,
            P.FRAME_LOCAL_NED,
            P.TYPE_MASK_VELOCITY_ONLY,
            0.0,
            0.0,
            0.0,
            float(v[0]),
            float(v[1]),
            float(v[2]),
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        )
        self._sent += 1
        return v

    def _hover_vel(self) -> np.ndarray:
        """Zero velocity; vertical too (a hover holds where it is, no altitude correction)."""
        return np.zeros(3)

    # ================================================================== waiting
    def _check_heartbeat(self) -> None:
        age = self._now() - self._own.heartbeat_stamp
        if age > self.config.heartbeat_timeout_s:
            raise BridgeAbort(
                f"vehicle heartbeat lost: none from system {self.config.vehicle_sysid} for "
                f"{age:.1f} s (limit {self.config.heartbeat_timeout_s:.1f} s); stopped commanding"
            )

    def _spin(
        self,
        duration: float,
        on_tick: Callable[[], None] | None = None,
        until: Callable[[], bool] | None = None,
    ) -> bool:
        """Process messages for up to ``duration`` s, calling ``on_tick`` every dt.

        Returns True as soon as ``until()`` holds, False on timeout. Checks the heartbeat.
        """
        end = self._now() + duration
        next_tick = self._now()
        while True:
            self._drain()
            self._heartbeat_if_due()
            if until is not None and until():
                return True
            now = self._now()
            if self._own.heartbeat_stamp > -math.inf:
                self._check_heartbeat()
            if now >= end:
                return False
            if on_tick is not None and now >= next_tick:
                on_tick()
                next_tick += self.config.dt
                if next_tick < now:
                    next_tick = now + self.config.dt
            wake = min(end, next_tick if on_tick is not None else end, now + 0.05)
            self._select(max(0.0, wake - self._now()))

    def _select(self, timeout: float) -> None:
        if timeout <= 0:
            return
        try:
            self.link.select(timeout)
        except (OSError, ValueError):
            time.sleep(min(timeout, 0.01))

    def _wait_vehicle(self) -> None:
        cfg = self.config
        where = cfg.connection
        port = bound_port(self.link)
        if self.endpoint.scheme in ("udpin", "tcpin") and port is not None:
            where = f"{self.endpoint.scheme}:{self.endpoint.host}:{port}"
        self._event(f"waiting for the heartbeat of system {cfg.vehicle_sysid} on {where}")
        ok = self._spin(cfg.connect_timeout_s, until=lambda: self._own.autopilot is not None)
        if not ok:
            extra = ""
            if self._rejected_signatures:
                extra = f" ({self._rejected_signatures} messages rejected: bad or no signature)"
            elif self._ignored:
                extra = f" (heard only unconfigured system ids {sorted(self._ignored)})"
            raise BridgeAbort(
                f"no vehicle heartbeat from system {cfg.vehicle_sysid} on {cfg.connection} "
                f"within {cfg.connect_timeout_s:.0f} s{extra}"
            )
        flavor = P.FLAVOR_OF_AUTOPILOT.get(self._own.autopilot)
        if flavor is None:
            raise BridgeAbort(
                f"vehicle autopilot type {self._own.autopilot} is neither PX4 (12) nor "
                "ArduPilot (3)"
            )
        if cfg.flavor != "auto" and cfg.flavor != flavor:
            raise BridgeAbort(f"expected a {cfg.flavor} vehicle, the heartbeat says {flavor}")
        self.flavor = flavor
        self._event(f"vehicle found: {flavor} (system {cfg.vehicle_sysid})")

    def _request_streams(self) -> None:
        cfg = self.config
        interval_us = 1e6 / cfg.position_rate_hz
        for msg_id, us in (
            (P.MSG_ID_LOCAL_POSITION_NED, interval_us),
            (P.MSG_ID_GLOBAL_POSITION_INT, max(interval_us, 2e5)),
        ):
            for _attempt in range(3):
                self._command(P.CMD_SET_MESSAGE_INTERVAL, msg_id, us)
                if self._spin(0.5, until=lambda: P.CMD_SET_MESSAGE_INTERVAL in self._own.acks):
                    break
            result = self._own.acks.get(P.CMD_SET_MESSAGE_INTERVAL)
            if result != P.RESULT_ACCEPTED:
                # not fatal: many setups stream positions anyway; the position wait decides
                self._event(f"SET_MESSAGE_INTERVAL({msg_id}) not accepted (result {result})")

    def _wait_position(self) -> None:
        cfg = self.config
        ok = self._spin(
            max(3.0, cfg.position_timeout_s * 4), until=lambda: self._own.pos_ned is not None
        )
        if not ok:
            raise BridgeAbort("no LOCAL_POSITION_NED from the vehicle (is its EKF origin set?)")

    def _armed(self) -> bool:
        return bool(self._own.base_mode & P.MODE_FLAG_SAFETY_ARMED)

    def _in_mode(self) -> bool:
        if self.flavor == "px4":
            return P.px4_main_mode(self._own.custom_mode) == P.PX4_MAIN_OFFBOARD
        return self._own.custom_mode == P.APM_GUIDED

    def _mode_name(self) -> str:
        cm = self._own.custom_mode
        if self.flavor == "px4":
            return f"PX4 main mode {P.px4_main_mode(cm)} sub {P.px4_sub_mode(cm)}"
        return f"ArduPilot mode {cm}"

    def _until_with_retry(
        self,
        what: str,
        send: Callable[[], None],
        cond: Callable[[], bool],
        command: int,
        stream: Callable[[], None] | None,
    ) -> None:
        """Send a command every second until ``cond`` (seen in the heartbeat) or the timeout."""
        cfg = self.config
        deadline = self._now() + cfg.setup_timeout_s
        last_result = None
        while self._now() < deadline:
            send()
            if self._spin(1.0, on_tick=stream, until=cond):
                self._event(f"{what}: done")
                return
            last_result = self._own.acks.get(command, last_result)
        raise BridgeAbort(
            f"{what} failed within {cfg.setup_timeout_s:.0f} s (last COMMAND_ACK result "
            f"{last_result}, vehicle in {self._mode_name()}, armed={self._armed()})"
        )

    # ================================================================== flight phases
    def _take_off(self, frame: PlannerFrame) -> None:
        cfg = self.config
        zero = lambda: self._send_velocity(self._hover_vel())  # noqa: E731
        if self.flavor == "px4":
            # PX4 accepts OFFBOARD only once setpoints stream (> 2 Hz): stream first.
            self._spin(max(0.5, 3 * cfg.dt), on_tick=zero)
            self._until_with_retry(
                "switch to OFFBOARD",
                lambda: self._command(
                    P.CMD_DO_SET_MODE, P.MODE_FLAG_CUSTOM_MODE_ENABLED, P.PX4_MAIN_OFFBOARD, 0
                ),
                self._in_mode,
                P.CMD_DO_SET_MODE,
                zero,
            )
            self._until_with_retry(
                "arm",
                lambda: self._command(P.CMD_COMPONENT_ARM_DISARM, 1),
                self._armed,
                P.CMD_COMPONENT_ARM_DISARM,
                zero,
            )
            self._climb(frame)
        else:
            self._until_with_retry(
                "switch to GUIDED",
                lambda: self._command(
                    P.CMD_DO_SET_MODE, P.MODE_FLAG_CUSTOM_MODE_ENABLED, P.APM_GUIDED
                ),
                self._in_mode,
                P.CMD_DO_SET_MODE,
                None,
            )
            self._until_with_retry(
                "arm",
                lambda: self._command(P.CMD_COMPONENT_ARM_DISARM, 1),
                self._armed,
                P.CMD_COMPONENT_ARM_DISARM,
                None,
            )
            if self._altitude() > 0.5:
                # already flying: ArduPilot refuses NAV_TAKEOFF in the air, GUIDED velocity works
                self._event(f"already airborne at {self._altitude():.2f} m: no takeoff")
                self._climb(frame)
                return
            result = None
            for _attempt in range(3):  # the command or its ACK may be lost: retry
                self._command(P.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, cfg.altitude_m)
                if self._spin(1.0, until=lambda: P.CMD_NAV_TAKEOFF in self._own.acks):
                    result = self._own.acks[P.CMD_NAV_TAKEOFF]
                    break
            if result != P.RESULT_ACCEPTED:
                raise BridgeAbort(f"takeoff refused (COMMAND_ACK result {result})")
            self._event(f"takeoff to {cfg.altitude_m:.1f} m accepted")
            self._climb(frame, takeoff_command=True)

    def _altitude(self) -> float:
        return float(-self._own.pos_ned[2]) if self._own.pos_ned is not None else 0.0

    def _climb(self, frame: PlannerFrame, takeoff_command: bool = False) -> None:
        cfg = self.config
        tol = max(0.1, 0.05 * cfg.altitude_m)

        def tick() -> None:
            self._check_mode()
            if self._now() - self._own.stamp > cfg.position_timeout_s:
                self._stale_ticks += 1
                self._hover_ticks += 1
                if not takeoff_command:
                    self._send_velocity(self._hover_vel())  # climbing blind: hover instead
            elif not takeoff_command:  # PX4: climb with velocity setpoints
                vz = altitude_hold_vz(
                    float(self._own.pos_ned[2]),
                    altitude_m=cfg.altitude_m,
                    gain=cfg.altitude_gain * 2,
                    max_vertical_speed=cfg.max_vertical_speed,
                )
                self._send_velocity(np.array([0.0, 0.0, vz]))
            self._tick_hook(frame, "climb", np.zeros(2))

        budget = cfg.setup_timeout_s + cfg.altitude_m / cfg.max_vertical_speed
        ok = self._spin(
            budget, on_tick=tick, until=lambda: abs(self._altitude() - cfg.altitude_m) <= tol
        )
        if not ok:
            raise BridgeAbort(
                f"climb to {cfg.altitude_m:.1f} m not done within {budget:.0f} s "
                f"(altitude {self._altitude():.2f} m)"
            )
        self._event(f"at altitude {self._altitude():.2f} m")

    def _check_mode(self) -> None:
        if not self._in_mode():
            raise BridgeAbort(
                f"vehicle left {'OFFBOARD' if self.flavor == 'px4' else 'GUIDED'} "
                f"(now {self._mode_name()}); stopped commanding"
            )
        if not self._armed():
            raise BridgeAbort("vehicle disarmed during the flight; stopped commanding")

    def _plan_loop(self, frame: PlannerFrame, t0: float, stamps: list[float]) -> tuple[str, str]:
        cfg = self.config
        goal = np.asarray(cfg.goal_world, dtype=np.float64)
        self.planner.reset()
        result: list[tuple[str, str]] = []

        def tick() -> None:
            now = self._now()
            stamps.append(now)
            self._check_mode()
            o = self._own
            pos_w = frame.pos_world(o.pos_ned)
            if float(np.hypot(*(goal - pos_w))) <= cfg.goal_tolerance:
                result.append(("reached", f"within {cfg.goal_tolerance:.2f} m of the goal"))
                return
            if now - t0 > cfg.time_limit_s:
                result.append(("timeout", f"goal not reached within {cfg.time_limit_s:.1f} s"))
                return
            obstacles_w = self._obstacles_world(frame, now)
            if now - o.stamp > cfg.position_timeout_s:
                self._stale_ticks += 1
                self._hover_ticks += 1
                if self._stale_ticks == 1 or self._stale_ticks % 20 == 0:
                    self._event(f"own position stale ({now - o.stamp:.2f} s): hover")
                vel_w = np.zeros(2)
                self._send_velocity(self._hover_vel())
            else:
                vel_w = self._decide(pos_w, world_from_ned(o.vel_ned[:2]), goal, obstacles_w)
                if vel_w is None:
                    vel_w = np.zeros(2)
                    self._send_velocity(self._hover_vel())
                else:
                    vz = altitude_hold_vz(
                        float(o.pos_ned[2]),
                        altitude_m=cfg.altitude_m,
                        gain=cfg.altitude_gain,
                        max_vertical_speed=cfg.max_vertical_speed,
                    )
                    sent = self._send_velocity(ned_from_world(vel_w, vz))
                    vel_w = world_from_ned(sent[:2])
            self._record(now - t0, pos_w, world_from_ned(o.vel_ned[:2]), obstacles_w)
            self._tick_hook(frame, "plan", vel_w, obstacles_w)

        self._spin(cfg.time_limit_s + 5.0, on_tick=tick, until=lambda: bool(result))
        if not result:
            return "timeout", f"goal not reached within {cfg.time_limit_s:.1f} s"
        return result[0]

    def _decide(
        self, pos_w: np.ndarray, vel_w: np.ndarray, goal: np.ndarray, obstacles_w: np.ndarray
    ) -> np.ndarray | None:
        """One planner call; None (-> hover) when it raises or returns garbage."""
        cfg = self.config
        from cdplan.runtime import Observation

        try:
            obs = Observation.create(
                robot_pos=pos_w,
                robot_vel=vel_w,
                goal=goal,
                v_pref=cfg.v_pref,
                radius=cfg.radius,
                obstacles=obstacles_w,
            )
            v = np.asarray(self.planner(obs), dtype=np.float64).reshape(2)
        except Exception as exc:  # any planner failure must end in a hover, never a crash
            self._planner_errors += 1
            self._hover_ticks += 1
            if self._planner_errors <= 3:
                self._event(f"planner raised {type(exc).__name__}: {exc}: hover")
            return None
        return v

    def _obstacles_world(self, frame: PlannerFrame, now: float) -> np.ndarray:
        own_down = None if self._own.pos_ned is None else float(self._own.pos_ned[2])
        tracks = self._tracker.tracks(now, own_down)
        out = np.zeros((len(tracks), 5))
        self._obstacle_alt = np.array([-t.pos_ned[2] for t in tracks], dtype=np.float64)
        for i, t in enumerate(tracks):
            self._obstacle_keys.add(t.key)
            out[i, :2] = frame.pos_world(t.pos_ned)
            out[i, 2:4] = world_from_ned(t.vel_ned[:2])
            out[i, 4] = t.radius
        if len(tracks) and self._own.pos_ned is not None:
            pos_w = frame.pos_world(self._own.pos_ned)
            sep = float(np.min(np.hypot(*(out[:, :2] - pos_w).T) - out[:, 4] - self.config.radius))
            self._min_sep = sep if self._min_sep is None else min(self._min_sep, sep)
        return out

    def _record(self, t: float, pos_w, vel_w, obstacles_w: np.ndarray) -> None:
        if not self.config.trajectory_csv:
            self._rows.append(("own", float(pos_w[0]), float(pos_w[1])))  # for path length only
            return
        alt = self._altitude()
        self._rows.append(
            (
                t,
                "own",
                self.config.vehicle_sysid,
                float(pos_w[0]),
                float(pos_w[1]),
                float(vel_w[0]),
                float(vel_w[1]),
                alt,
                self.config.radius,
            )
        )
        for i, row in enumerate(obstacles_w):
            self._rows.append(
                (
                    t,
                    "obstacle",
                    i,
                    float(row[0]),
                    float(row[1]),
                    float(row[2]),
                    float(row[3]),
                    float(self._obstacle_alt[i]),
                    float(row[4]),
                )
            )

    def _path_length(self) -> float:
        pts = [
            (r[3], r[4]) if len(r) > 3 else (r[1], r[2])
            for r in self._rows
            if (len(r) > 3 and r[1] == "own") or (len(r) == 3)
        ]
        if len(pts) < 2:
            return 0.0
        a = np.asarray(pts)
        return float(np.sum(np.hypot(*np.diff(a, axis=0).T)))

    def _tick_hook(
        self,
        frame: PlannerFrame,
        phase: str,
        vel_cmd_w: np.ndarray,
        obstacles_w: np.ndarray | None = None,
    ) -> None:
        if self.on_tick is None or self._own.pos_ned is None:
            return
        if obstacles_w is None:
            obstacles_w = self._obstacles_world(frame, self._now())
        state = TickState(
            t_s=self._now() - self._t0,
            phase=phase,
            pos_world=frame.pos_world(self._own.pos_ned),
            vel_world=world_from_ned(self._own.vel_ned[:2]),
            altitude_m=self._altitude(),
            goal_world=np.asarray(self.config.goal_world, dtype=np.float64),
            obstacles_world=obstacles_w,
            velocity_world=np.asarray(vel_cmd_w, dtype=np.float64),
            min_separation_m=self._min_sep,
        )
        try:
            self.on_tick(state)
        except Exception as exc:  # a broken viewer must not crash a flight
            self._event(f"on_tick hook raised {type(exc).__name__}: {exc}")

    def _hover_for(self, frame: PlannerFrame, seconds: float, phase: str) -> None:
        def tick() -> None:
            self._send_velocity(self._hover_vel())
            self._tick_hook(frame, phase, np.zeros(2))

        try:
            self._spin(seconds, on_tick=tick)
        except BridgeAbort as exc:
            self._event(f"hover ended early: {exc}")

    def _finish(self, frame: PlannerFrame) -> None:
        cfg = self.config
        if cfg.on_goal == "hover":
            self._hover_for(frame, cfg.hover_s, "hover")
            self._event("goal: hovering (vehicle holds position when setpoints stop)")
            return
        if cfg.on_goal == "land":
            if self.flavor == "px4":
                self._command(P.CMD_NAV_LAND)
            else:
                self._command(P.CMD_DO_SET_MODE, P.MODE_FLAG_CUSTOM_MODE_ENABLED, P.APM_LAND)
        else:
            if self.flavor == "px4":
                self._command(P.CMD_NAV_RETURN_TO_LAUNCH)
            else:
                self._command(P.CMD_DO_SET_MODE, P.MODE_FLAG_CUSTOM_MODE_ENABLED, P.APM_RTL)
        self._spin(2.0, until=lambda: not self._in_mode())
        self._event(f"goal: {cfg.on_goal} requested ({self._mode_name()})")
