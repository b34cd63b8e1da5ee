"""``MockAutopilot``: a SITL-free PX4 / ArduPilot stand-in speaking real MAVLink 2 over UDP.

It runs as its own process (``cdplan mock-autopilot``). System 1 / component 1 is the vehicle
(:class:`~cdplan.bridges.mavlink._mock_vehicle.MockVehicle`: heartbeat with the flavor's autopilot
type and custom modes, COMMAND_ACK for mode / arm / takeoff / land / RTL / message-interval
commands, first-order velocity response). Around its flight path it runs a crossing scenario of
obstacle vehicles driven by the simulator's ORCA (:class:`cdplan.sim.ObstacleCrowd`, CrowdNav's
per-agent view; our vehicle invisible to them unless ``vehicle_visible``). Each obstacle is its
own system id (``obstacle_sysid_base + i``) with its **own** ``MAVLink`` encoder (own sequence
numbers), publishing HEARTBEAT plus LOCAL_POSITION_NED or GLOBAL_POSITION_INT; with
``traffic="adsb"`` they are ADSB_VEHICLE reports relayed by the vehicle instead.

**Scenario frame.** The simulator's case has the robot going from ``(0, -R)`` to ``(0, R)``
(x = East, y = North). The mock puts that robot start on the vehicle's home (local NED origin):
``north = y + R``, ``east = x``. So a bridge started with ``--start 0,-R --goal 0,R`` flies the
paper's crossing. The crowd starts moving when the vehicle is airborne (``crowd_start``).

Faults (:class:`~cdplan.bridges.mavlink._faults.FaultConfig`): packet loss, latency, heartbeat and
position dropouts; ``rogue_sysid`` adds an unconfigured system that spoofs a vehicle sitting on
ours and sends it commands (a bridge must ignore both). ``record`` writes a JSON log of every
setpoint and command received (for tests and post-flight checks), atomically, at exit.
"""

from __future__ import annotations

import json
import math
import threading
import time
from dataclasses import asdict
from typing import Any

import numpy as np

from cdplan.files import atomic_write

from . import _protocol as P
from ._config import MockConfig
from ._connection import bound_port, open_link, parse_connection, setup_signing
from ._faults import FaultyLink
from ._frames import (
    PlannerFrame,
    course_from_vel_ned,
    global_from_ned,
    ned_from_world,
    world_from_ned,
)
from ._mock_vehicle import MockVehicle
from ._pymavlink import load_mavlink

#: PX4 SITL's default home (Zurich), as in Gazebo worlds.
HOME_LAT_DEG, HOME_LON_DEG, HOME_AMSL_M = 47.397742, 8.545594, 488.0
ADSB_ICAO_BASE = 0xC0DE00
ADSB_FLAGS = 1 | 2 | 4 | 8 | 16  # coords, altitude, heading, velocity, callsign valid

# message ids the mock streams and lets SET_MESSAGE_INTERVAL change
_STREAMS = {
    P.MSG_ID_LOCAL_POSITION_NED: "local",
    P.MSG_ID_GLOBAL_POSITION_INT: "global",
    1: "sys_status",
    245: "extended_sys_state",
    30: "attitude",
}


class _Schedule:
    """Fires at ``hz`` (interval adjustable; ``None`` = off)."""

    def __init__(self, hz: float | None) -> None:
        self.interval = None if not hz else 1.0 / hz
        self.next = 0.0

    def due(self, now: float) -> bool:
        if self.interval is None or now < self.next:
            return False
        self.next = max(self.next + self.interval, now - self.interval)
        return True


def scenario_case(config: MockConfig) -> Any:
    """The simulator case the mock flies its obstacles from: test case 0 of ``config.seed``.

    Its ``robot_start`` is the vehicle's home and ``robot_goal`` the natural goal of the
    scenario, both in the planner frame (x = East, y = North, m): ``cdplan mavlink --mock``
    flies from one to the other unless told otherwise.
    """
    from cdplan.sim import make_cases

    return make_cases(
        config.scenario,
        1,
        obstacles=config.obstacles,
        split="test",
        seed=config.seed,
        circle_radius=config.crossing_radius_m,
        obstacle_radius=config.obstacle_radius_m,
        obstacle_v_pref=config.obstacle_v_pref,
        robot_radius=config.vehicle_radius_m,
        route_length=config.route_length_m,
        route_patches=config.route_patches,
    )[0]


def _command_params(msg: Any) -> tuple[float, ...]:
    """param1..param7 of a COMMAND_LONG; a COMMAND_INT carries x, y (degE7) and z as 5..7."""
    head = (msg.param1, msg.param2, msg.param3, msg.param4)
    if msg.get_type() == "COMMAND_INT":
        return (*head, msg.x * 1e-7, msg.y * 1e-7, msg.z)
    return (*head, msg.param5, msg.param6, msg.param7)


class MockAutopilot:
    """Run with :meth:`run` (blocks until ``stop`` is set, ``duration_s`` passes or Ctrl-C)."""

    def __init__(self, *, config: MockConfig) -> None:
        self.config = config
        self.stop = threading.Event()
        self.vehicle = MockVehicle(flavor=config.flavor, tau_s=config.response_time_s)
        self._t0 = time.monotonic()
        self.scenario_start_s: float | None = None
        self.min_separation_m: float | None = None
        self.setpoints: list[list[float]] = []
        self.commands: list[list[Any]] = []
        self.events: list[tuple[float, str]] = []
        self.rejected_signatures = 0
        self.bound_port: int | None = None
        self._crowd: Any = None
        self._crowd_t = 0.0
        self._crowd_next = 0.0
        self.case = scenario_case(config)
        # the scenario's robot start ((0, -R) in the arena) sits on the vehicle's home (NED 0)
        self._scenario = PlannerFrame(start_ned=(0.0, 0.0), start_world=self.case.robot_start)

    # ------------------------------------------------------------------ helpers
    def now(self) -> float:
        return time.monotonic() - self._t0

    def _event(self, text: str) -> None:
        self.events.append((round(self.now(), 3), text))

    def _window_t(self) -> float | None:
        return None if self.scenario_start_s is None else self.now() - self.scenario_start_s

    def _build_crowd(self) -> None:
        cfg = self.config
        from cdplan.sim import ObstacleCrowd

        self._crowd = ObstacleCrowd.from_case(
            self.case, time_step=cfg.crowd_dt_s, robot_visible=cfg.vehicle_visible
        )

    def _vehicle_scenario(self) -> tuple[np.ndarray, np.ndarray]:
        """Our vehicle in the scenario frame (x = E, y = N, robot start at (0, -R))."""
        v = self.vehicle
        return self._scenario.pos_world(v.pos_ned), world_from_ned(v.vel_ned)

    def obstacle_states_ned(self) -> tuple[np.ndarray, np.ndarray]:
        """Obstacle positions / velocities in local NED, (n, 3) each, extrapolated to now."""
        cfg = self.config
        n = self._crowd.n
        if n == 0:
            return np.zeros((0, 3)), np.zeros((0, 3))
        ahead = 0.0 if self.scenario_start_s is None else max(0.0, self.now() - self._crowd_t)
        ahead = min(ahead, cfg.crowd_dt_s)
        xy = self._crowd.positions + self._crowd.velocities * ahead
        pos = self._scenario.pos_ned(xy, down=-cfg.obstacle_altitude_m)
        return pos, ned_from_world(self._crowd.velocities)

    # ------------------------------------------------------------------ run
    def run(self) -> dict[str, Any]:
        """Serve until stopped; returns (and records, if configured) the log."""
        cfg = self.config
        mavlink = load_mavlink()
        self._build_crowd()
        self._t0 = time.monotonic()
        link = open_link(
            parse_connection(cfg.resolved_connection, allow_remote=cfg.allow_remote),
            source_system=1,
            source_component=P.AUTOPILOT_COMPONENT_ID,
        )
        if (port := bound_port(link)) is not None:  # UDP / TCP links (not serial)
            self.bound_port = port
        if cfg.signing_key is not None:
            setup_signing(link, cfg.signing_key, link_id=0)
        self._faulty = FaultyLink(link.write, cfg.faults, self.now)
        self._enc = self._encoder(mavlink, 1, link_id=0)
        self._obst_enc = [
            self._encoder(mavlink, cfg.obstacle_sysid_base + i, link_id=1 + i)
            for i in range(cfg.obstacle_vehicles)
        ]
        self._rogue_enc = (
            None
            if cfg.rogue_sysid is None
            else self._encoder(mavlink, cfg.rogue_sysid, link_id=200)
        )
        self._sched = {
            "heartbeat": _Schedule(cfg.heartbeat_hz),
            "local": _Schedule(cfg.position_hz),
            "global": _Schedule(cfg.global_position_hz),
            "sys_status": _Schedule(1.0),
            "extended_sys_state": _Schedule(1.0),
            "attitude": _Schedule(None),
            "obstacles": _Schedule(cfg.obstacle_hz),
            "obstacle_heartbeat": _Schedule(1.0),
        }
        self._event(
            f"mock {cfg.flavor} autopilot on {cfg.resolved_connection}, "
            f"{cfg.obstacle_vehicles} obstacles ({cfg.traffic})"
        )
        if cfg.crowd_start == "immediately":
            self._start_scenario()
        physics_dt = 1.0 / cfg.physics_hz
        last = self.now()
        next_step = last
        try:
            while not self.stop.is_set():
                now = self.now()
                if cfg.duration_s is not None and now >= cfg.duration_s:
                    break
                self._receive(link)
                if now >= next_step:
                    dt = min(now - last, 0.1)
                    last = now
                    self.vehicle.step(dt, now)
                    self._maybe_start_scenario()
                    self._step_crowd(now)
                    self._telemetry(now)
                    next_step += physics_dt
                    if next_step < now:
                        next_step = now + physics_dt
                self._faulty.flush()
                wait = next_step - self.now()
                if wait > 0:
                    try:
                        link.select(min(wait, 0.02))
                    except (OSError, ValueError):
                        time.sleep(min(wait, 0.005))
        except KeyboardInterrupt:
            self._event("interrupted")
        finally:
            try:
                link.close()
            except OSError:
                pass
        return self._finish()

    def _encoder(self, mavlink: Any, sysid: int, *, link_id: int) -> Any:
        enc = mavlink.MAVLink(self._faulty, srcSystem=sysid, srcComponent=1)
        if self.config.signing_key is not None:
            setup_signing(enc, self.config.signing_key, link_id=link_id)
        return enc

    def _maybe_start_scenario(self) -> None:
        if self.scenario_start_s is not None:
            return
        cfg = self.config
        alt = (
            0.8 * cfg.obstacle_altitude_m
            if cfg.crowd_start_altitude_m is None
            else cfg.crowd_start_altitude_m
        )
        if self.vehicle.armed and self.vehicle.altitude_m >= alt:
            self._start_scenario()

    def _start_scenario(self) -> None:
        self.scenario_start_s = self.now()
        self._crowd_t = self.scenario_start_s
        self._crowd_next = self.scenario_start_s
        self._event("scenario started: obstacles moving")

    def _step_crowd(self, now: float) -> None:
        if self.scenario_start_s is None or self._crowd.n == 0:
            return
        while now >= self._crowd_next:
            rp, rv = self._vehicle_scenario()
            self._crowd.step(rp, rv)
            self._crowd_t = self._crowd_next
            self._crowd_next += self.config.crowd_dt_s
        if not self.vehicle.on_ground:
            pos, _vel = self.obstacle_states_ned()
            d = np.hypot(pos[:, 0] - self.vehicle.pos_ned[0], pos[:, 1] - self.vehicle.pos_ned[1])
            sep = float(np.min(d - self._crowd.radii - self.config.vehicle_radius_m))
            self.min_separation_m = (
                sep if self.min_separation_m is None else min(self.min_separation_m, sep)
            )

    # ------------------------------------------------------------------ receive
    def _receive(self, link: Any) -> None:
        while True:
            try:
                msg = link.recv_match(blocking=False)
            except (OSError, ValueError):
                return
            if msg is None:
                return
            if self._faulty.drop_incoming():
                continue
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                if "signature" in str(getattr(msg, "reason", "")).lower():
                    self.rejected_signatures += 1
                continue
            self.vehicle.now = self.now()
            if mtype in ("COMMAND_LONG", "COMMAND_INT") and msg.target_system in (0, 1):
                self._command(msg, int(msg.command), _command_params(msg))
            elif mtype == "SET_POSITION_TARGET_LOCAL_NED" and msg.target_system in (0, 1):
                self._setpoint(msg)

    def _ack(self, msg: Any, command: int, result: int) -> None:
        self._enc.command_ack_send(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )

    def _command(self, msg: Any, command: int, params: tuple[float, ...]) -> None:
        now = self.now()
        if command == P.CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(int(params[0]), float(params[1]))
        elif command in (P.CMD_REQUEST_MESSAGE, 520):
            msg_id = P.MSG_ID_AUTOPILOT_VERSION if command == 520 else int(params[0])
            result = self._send_requested(msg_id)
        else:
            # mode changes show in the next regular heartbeat only, as on PX4 / ArduPilot
            result = self.vehicle.on_command(command, params)
        self.commands.append([round(now, 3), msg.get_srcSystem(), command, result])
        self._ack(msg, command, result)

    def _set_interval(self, msg_id: int, interval_us: float) -> int:
        name = _STREAMS.get(msg_id)
        if name is None:
            return P.RESULT_UNSUPPORTED
        sched = self._sched[name]
        if interval_us < 0:
            sched.interval = None
        elif interval_us == 0:
            defaults = {"local": self.config.position_hz, "global": self.config.global_position_hz}
            hz = defaults.get(name, 1.0)
            sched.interval = 1.0 / hz
        else:
            sched.interval = max(interval_us * 1e-6, 1.0 / self.config.physics_hz)
        sched.next = self.now()
        return P.RESULT_ACCEPTED

    def _send_requested(self, msg_id: int) -> int:
        mavlink = load_mavlink()
        if msg_id == P.MSG_ID_AUTOPILOT_VERSION:
            caps = (
                mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            )
            self._enc.autopilot_version_send(
                caps, 0, 0, 0, 0, bytes(8), bytes(8), bytes(8), 0, 0, 1, bytes(18)
            )
            return P.RESULT_ACCEPTED
        if msg_id == 242:  # HOME_POSITION
            self._enc.home_position_send(
                int(HOME_LAT_DEG * 1e7),
                int(HOME_LON_DEG * 1e7),
                int(HOME_AMSL_M * 1e3),
                0.0,
                0.0,
                0.0,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
            )
            return P.RESULT_ACCEPTED
        if msg_id == 49:  # GPS_GLOBAL_ORIGIN
            self._enc.gps_global_origin_send(
                int(HOME_LAT_DEG * 1e7), int(HOME_LON_DEG * 1e7), int(HOME_AMSL_M * 1e3)
            )
            return P.RESULT_ACCEPTED
        if msg_id in _STREAMS:
            self._telemetry_one(_STREAMS[msg_id], self.now())
            return P.RESULT_ACCEPTED
        return P.RESULT_UNSUPPORTED

    def _setpoint(self, msg: Any) -> None:
        now = self.now()
        vel = np.array([msg.vx, msg.vy, msg.vz], dtype=np.float64)
        self.setpoints.append(
            [
                round(now, 4),
                msg.get_srcSystem(),
                float(msg.vx),
                float(msg.vy),
                float(msg.vz),
                int(msg.type_mask),
                int(msg.coordinate_frame),
            ]
        )
        if msg.coordinate_frame != P.FRAME_LOCAL_NED:
            return
        if msg.type_mask & 0b111000:  # velocity ignored: position/other targets keep the
            self.vehicle.on_velocity_setpoint(self.vehicle.vel_ned * 0.0)  # stream alive; hold
            return
        self.vehicle.on_velocity_setpoint(vel)

    # ------------------------------------------------------------------ telemetry
    def _telemetry(self, now: float) -> None:
        cfg = self.config
        wt = self._window_t()
        hb_dropped = (
            cfg.faults.heartbeat_dropout is not None and cfg.faults.heartbeat_dropout.contains(wt)
        )
        pos_dropped = (
            cfg.faults.position_dropout is not None and cfg.faults.position_dropout.contains(wt)
        )
        for name in (
            "heartbeat",
            "local",
            "global",
            "sys_status",
            "extended_sys_state",
            "attitude",
        ):
            if self._sched[name].due(now):
                if name == "heartbeat" and hb_dropped:
                    continue
                if name in ("local", "global") and pos_dropped:
                    continue
                self._telemetry_one(name, now)
        if self._sched["obstacle_heartbeat"].due(now):
            for enc in self._obst_enc:
                if cfg.traffic != "adsb":
                    enc.heartbeat_send(
                        P.TYPE_QUADROTOR,
                        P.AUTOPILOT_OF_FLAVOR[cfg.flavor],
                        P.MODE_FLAG_CUSTOM_MODE_ENABLED | P.MODE_FLAG_SAFETY_ARMED,
                        0,
                        P.STATE_ACTIVE,
                    )
            if self._rogue_enc is not None:
                self._rogue_enc.heartbeat_send(
                    P.TYPE_QUADROTOR,
                    P.AUTOPILOT_OF_FLAVOR[cfg.flavor],
                    P.MODE_FLAG_CUSTOM_MODE_ENABLED,
                    0,
                    P.STATE_ACTIVE,
                )
        if self._sched["obstacles"].due(now):
            self._publish_obstacles(now)

    def _telemetry_one(self, name: str, now: float) -> None:
        v = self.vehicle
        enc = self._enc
        t_ms = int(now * 1000) & 0xFFFFFFFF
        if name == "heartbeat":
            enc.heartbeat_send(*v.heartbeat())
        elif name == "local":
            p, vel = v.pos_ned, v.vel_ned
            enc.local_position_ned_send(t_ms, p[0], p[1], p[2], vel[0], vel[1], vel[2])
        elif name == "global":
            lat, lon = global_from_ned(
                v.pos_ned[0], v.pos_ned[1], ref_lat_deg=HOME_LAT_DEG, ref_lon_deg=HOME_LON_DEG
            )
            enc.global_position_int_send(
                t_ms,
                _int(lat * 1e7),
                _int(lon * 1e7),
                _int((HOME_AMSL_M + v.altitude_m) * 1e3),
                _int(v.altitude_m * 1e3),
                _int(v.vel_ned[0] * 100),
                _int(v.vel_ned[1] * 100),
                _int(v.vel_ned[2] * 100),
                65535,
            )
        elif name == "sys_status":
            sensors = 0x3FFFFF
            enc.sys_status_send(sensors, sensors, sensors, 200, 12600, -1, 100, 0, 0, 0, 0, 0, 0)
        elif name == "extended_sys_state":
            landed = 1 if v.on_ground else 2  # MAV_LANDED_STATE_ON_GROUND / IN_AIR
            enc.extended_sys_state_send(0, landed)
        elif name == "attitude":
            enc.attitude_send(t_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def _publish_obstacles(self, now: float) -> None:
        cfg = self.config
        t_ms = int(now * 1000) & 0xFFFFFFFF
        pos, vel = self.obstacle_states_ned()
        for i in range(pos.shape[0]):
            p, v = pos[i], vel[i]
            if cfg.traffic == "local":
                self._obst_enc[i].local_position_ned_send(t_ms, p[0], p[1], p[2], v[0], v[1], v[2])
                continue
            lat, lon = global_from_ned(
                p[0], p[1], ref_lat_deg=HOME_LAT_DEG, ref_lon_deg=HOME_LON_DEG
            )
            alt = -p[2]
            if cfg.traffic == "global":
                self._obst_enc[i].global_position_int_send(
                    t_ms,
                    _int(lat * 1e7),
                    _int(lon * 1e7),
                    _int((HOME_AMSL_M + alt) * 1e3),
                    _int(alt * 1e3),
                    _int(v[0] * 100),
                    _int(v[1] * 100),
                    _int(v[2] * 100),
                    65535,
                )
            else:
                course, speed = course_from_vel_ned(v[0], v[1])
                self._enc.adsb_vehicle_send(
                    ADSB_ICAO_BASE + i,
                    _int(lat * 1e7),
                    _int(lon * 1e7),
                    1,
                    _int((HOME_AMSL_M + alt) * 1e3),
                    _int(course * 100) % 36000,
                    _int(speed * 100),
                    _int(-v[2] * 100),
                    f"OBST{i:02d}".encode(),
                    14,
                    1,
                    ADSB_FLAGS,
                    1200,
                )
        if self._rogue_enc is not None:
            # a spoofer sitting exactly on our vehicle, then commanding it to stop
            q, u = self.vehicle.pos_ned, self.vehicle.vel_ned
            self._rogue_enc.local_position_ned_send(t_ms, q[0], q[1], q[2], u[0], u[1], u[2])
            self._rogue_enc.command_long_send(
                255, P.BRIDGE_COMPONENT_ID, P.CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0
            )

    # ------------------------------------------------------------------ end
    def _finish(self) -> dict[str, Any]:
        cfg = self.config
        v = self.vehicle
        log = {
            "flavor": cfg.flavor,
            "connection": cfg.resolved_connection,
            "obstacles": cfg.obstacles,
            "traffic": cfg.traffic,
            "faults": asdict(cfg.faults),
            "scenario_start_s": self.scenario_start_s,
            "min_separation_m": self.min_separation_m,
            "setpoint_columns": ["t_s", "sysid", "vx", "vy", "vz", "type_mask", "frame"],
            "setpoints": self.setpoints,
            "command_columns": ["t_s", "sysid", "command", "result"],
            "commands": self.commands,
            "events": self.events + [(round(e.t_s, 3), e.text) for e in v.events],
            "final": {
                "pos_ned": v.pos_ned.tolist(),
                "vel_ned": v.vel_ned.tolist(),
                "armed": v.armed,
                "mode": v.mode_name(),
            },
            "packets_sent": self._faulty.sent,
            "packets_dropped": self._faulty.dropped,
            "rejected_signatures": self.rejected_signatures,
        }
        if cfg.record:
            atomic_write(cfg.record, json.dumps(_jsonable(log)) + "\n")
        return log


def _int(x: float) -> int:
    """Nearest integer (MAVLink's scaled integer fields)."""
    return int(np.rint(x))


def _jsonable(x: Any) -> Any:
    """Strict JSON: non-finite floats become null, numpy scalars plain numbers."""
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
