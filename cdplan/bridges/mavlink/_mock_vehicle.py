"""The mock autopilot's vehicle: PX4 / ArduPilot mode logic and first-order kinematics (no I/O).

Conventions reproduced (docs/mavlink.md, Autopilot conventions):

* **PX4**: OFFBOARD (main mode 6) is refused (``MAV_RESULT_TEMPORARILY_REJECTED``) unless a
  setpoint arrived within the last 0.5 s (the 2 Hz minimum stream); in OFFBOARD, no setpoint
  for ``COM_OF_LOSS_T`` (1 s) falls back to AUTO.LOITER (hold). Arming is allowed in any
  mode; the vehicle follows velocity setpoints (also vertically, so it can take off with them)
  while armed in OFFBOARD.
* **ArduPilot Copter**: GUIDED (mode 4); arming in GUIDED; velocity setpoints act only once
  airborne after MAV_CMD_NAV_TAKEOFF (refused with ``MAV_RESULT_FAILED`` unless armed in GUIDED);
  no setpoint for ``GUID_TIMEOUT`` (3 s) stops the vehicle (zero velocity, stays in GUIDED).
* Both: land (descend at 0.7 m/s, disarm on the ground), return to launch (fly home at the
  current altitude, then land), disarm command.

Kinematics: velocity follows the target with a first-order lag ``tau`` (s); the ground is
``down = 0`` (the vehicle cannot go below it). Units: metres, seconds, local NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _protocol as P

LAND_SPEED_M_S = 0.7
TAKEOFF_SPEED_M_S = 1.0
RTL_SPEED_M_S = 1.0
#: Height (m) below which the vehicle counts as on the ground.
GROUND_M = 0.05


@dataclass
class VehicleEvent:
    t_s: float
    text: str


@dataclass
class MockVehicle:
    """One simulated multicopter. Call :meth:`step` at the physics rate; feed it commands and
    setpoints as they arrive; read :attr:`pos_ned`, :attr:`vel_ned`, :meth:`heartbeat`."""

    flavor: str
    tau_s: float = 0.2
    max_speed_m_s: float = 5.0
    pos_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    vel_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    armed: bool = False
    custom_mode: int = 0
    events: list[VehicleEvent] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.flavor not in P.FLAVORS:
            raise ValueError(f"flavor: expected px4 or ardupilot, got {self.flavor!r}")
        if not (math.isfinite(self.tau_s) and self.tau_s >= 0):
            raise ValueError(f"tau_s: expected a finite value >= 0, got {self.tau_s}")
        self.custom_mode = (
            P.px4_custom_mode(P.PX4_MAIN_POSCTL) if self.flavor == "px4" else P.APM_LOITER
        )
        self._target_vel = np.zeros(3)
        self._last_setpoint = -math.inf
        self._takeoff_alt: float | None = None  # climbing to this (m) under a takeoff command
        self._airborne_ok = False  # ArduPilot: takeoff done, velocity setpoints act
        self._auto: str | None = None  # "land" | "rtl" | "hold" | None
        self.home_ned = self.pos_ned.copy()
        self.now = 0.0

    # ------------------------------------------------------------------ derived state
    @property
    def altitude_m(self) -> float:
        return float(-self.pos_ned[2])

    @property
    def on_ground(self) -> bool:
        return self.altitude_m <= GROUND_M

    def mode_name(self) -> str:
        if self.flavor == "px4":
            main, sub = P.px4_main_mode(self.custom_mode), P.px4_sub_mode(self.custom_mode)
            names = {
                P.PX4_MAIN_MANUAL: "MANUAL",
                P.PX4_MAIN_POSCTL: "POSCTL",
                P.PX4_MAIN_OFFBOARD: "OFFBOARD",
            }
            if main == P.PX4_MAIN_AUTO:
                return {
                    P.PX4_SUB_AUTO_LOITER: "AUTO.LOITER",
                    P.PX4_SUB_AUTO_RTL: "AUTO.RTL",
                    P.PX4_SUB_AUTO_LAND: "AUTO.LAND",
                    2: "AUTO.TAKEOFF",
                }.get(sub, "AUTO")
            return names.get(main, f"main{main}")
        return {
            P.APM_STABILIZE: "STABILIZE",
            P.APM_GUIDED: "GUIDED",
            P.APM_LOITER: "LOITER",
            P.APM_RTL: "RTL",
            P.APM_LAND: "LAND",
            P.APM_BRAKE: "BRAKE",
        }.get(self.custom_mode, f"mode{self.custom_mode}")

    def in_offboard_mode(self) -> bool:
        if self.flavor == "px4":
            return P.px4_main_mode(self.custom_mode) == P.PX4_MAIN_OFFBOARD
        return self.custom_mode == P.APM_GUIDED

    def heartbeat(self) -> tuple[int, int, int, int, int]:
        """(type, autopilot, base_mode, custom_mode, system_status) for HEARTBEAT."""
        base = P.MODE_FLAG_CUSTOM_MODE_ENABLED | (P.MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        status = P.STATE_ACTIVE if self.armed else P.STATE_STANDBY
        return (
            P.TYPE_QUADROTOR,
            P.AUTOPILOT_OF_FLAVOR[self.flavor],
            base,
            self.custom_mode,
            status,
        )

    def _event(self, text: str) -> None:
        self.events.append(VehicleEvent(self.now, text))

    def _set_mode(self, custom_mode: int) -> None:
        if custom_mode != self.custom_mode:
            self.custom_mode = custom_mode
            self._event(f"mode {self.mode_name()}")

    # ------------------------------------------------------------------ inputs
    def setpoint_streaming(self) -> bool:
        """PX4's offboard precondition: a setpoint within the last 0.5 s (the period of the
        2 Hz minimum stream). PX4 itself checks the freshness of ``offboard_control_mode``,
        which is why a client may send one setpoint and switch right away (MAVSDK does)."""
        return self.now - self._last_setpoint < 1.0 / P.PX4_OFFBOARD_MIN_RATE_HZ

    def on_velocity_setpoint(self, vel_ned: np.ndarray) -> None:
        """A SET_POSITION_TARGET_LOCAL_NED with the velocity-only mask (already validated)."""
        self._last_setpoint = self.now
        v = np.asarray(vel_ned, dtype=np.float64)
        if not np.all(np.isfinite(v)):
            self._event("rejected a non-finite setpoint")
            return
        n = float(np.linalg.norm(v))
        if n > self.max_speed_m_s:
            v = v * (self.max_speed_m_s / n)
        if not self.in_offboard_mode() or not self.armed or self._auto is not None:
            return
        if self.flavor == "ardupilot" and not self._airborne_ok:
            return  # GUIDED velocity targets need a completed takeoff
        self._target_vel = v.copy()

    def on_command(self, command: int, params: tuple[float, ...]) -> int:
        """Handle a COMMAND_LONG; returns the MAV_RESULT to ACK with."""
        p = list(params) + [0.0] * (7 - len(params))
        if command == P.CMD_DO_SET_MODE:
            return self._cmd_set_mode(p)
        if command == P.CMD_COMPONENT_ARM_DISARM:
            return self._cmd_arm(p[0] >= 0.5, force=abs(p[1] - 21196) < 0.5)
        if command == P.CMD_NAV_TAKEOFF:
            return self._cmd_takeoff(p[6])
        if command == P.CMD_NAV_LAND:
            return self._start_auto("land")
        if command == P.CMD_NAV_RETURN_TO_LAUNCH:
            return self._start_auto("rtl")
        return P.RESULT_UNSUPPORTED

    def _cmd_set_mode(self, p: list[float]) -> int:
        if not int(p[0]) & P.MODE_FLAG_CUSTOM_MODE_ENABLED:
            return P.RESULT_DENIED
        if self.flavor == "px4":
            main, sub = int(p[1]), int(p[2])
            if main == P.PX4_MAIN_OFFBOARD:
                if not self.setpoint_streaming():
                    self._event("OFFBOARD refused: no setpoint stream")
                    return P.RESULT_TEMPORARILY_REJECTED
                self._auto = None
                self._target_vel = np.zeros(3)
                self._set_mode(P.px4_custom_mode(main))
                return P.RESULT_ACCEPTED
            if main in (P.PX4_MAIN_MANUAL, P.PX4_MAIN_POSCTL):
                self._auto = None
                self._target_vel = np.zeros(3)
                self._set_mode(P.px4_custom_mode(main))
                return P.RESULT_ACCEPTED
            if main == P.PX4_MAIN_AUTO:
                if sub == P.PX4_SUB_AUTO_LAND:
                    return self._start_auto("land")
                if sub == P.PX4_SUB_AUTO_RTL:
                    return self._start_auto("rtl")
                self._start_auto("hold")
                return P.RESULT_ACCEPTED
            return P.RESULT_DENIED
        mode = int(p[1])
        if mode == P.APM_GUIDED:
            self._auto = None
            self._target_vel = np.zeros(3)
            self._set_mode(P.APM_GUIDED)
            return P.RESULT_ACCEPTED
        if mode == P.APM_LAND:
            return self._start_auto("land")
        if mode == P.APM_RTL:
            return self._start_auto("rtl")
        if mode in (P.APM_LOITER, P.APM_BRAKE, P.APM_STABILIZE):
            self._start_auto("hold")
            self._set_mode(mode)
            return P.RESULT_ACCEPTED
        return P.RESULT_DENIED

    def _cmd_arm(self, arm: bool, force: bool = False) -> int:
        if arm:
            if self.armed:
                return P.RESULT_ACCEPTED
            if (
                self.flavor == "ardupilot"
                and self.custom_mode
                not in (
                    P.APM_GUIDED,
                    P.APM_LOITER,
                    P.APM_STABILIZE,
                )
                and not force
            ):
                return P.RESULT_FAILED
            self.armed = True
            self._airborne_ok = False
            self._event("armed")
            return P.RESULT_ACCEPTED
        if not self.on_ground and not force:
            return P.RESULT_DENIED  # real autopilots refuse to disarm in flight
        self._disarm()
        return P.RESULT_ACCEPTED

    def _disarm(self) -> None:
        if self.armed:
            self.armed = False
            self._event("disarmed")
        self._target_vel = np.zeros(3)
        self._takeoff_alt = None
        self._airborne_ok = False

    def _cmd_takeoff(self, altitude_m: float) -> int:
        if not self.armed:
            return P.RESULT_FAILED
        if self.flavor == "ardupilot" and self.custom_mode != P.APM_GUIDED:
            return P.RESULT_FAILED
        alt = altitude_m if math.isfinite(altitude_m) and altitude_m > 0 else 2.5
        self._takeoff_alt = float(alt)
        self._airborne_ok = False
        if self.flavor == "px4":
            self._set_mode(P.px4_custom_mode(P.PX4_MAIN_AUTO, 2))  # AUTO.TAKEOFF
        self._event(f"takeoff to {alt:.1f} m")
        return P.RESULT_ACCEPTED

    def _start_auto(self, what: str) -> int:
        if what in ("land", "rtl") and not self.armed:
            return P.RESULT_FAILED
        self._auto = what
        self._takeoff_alt = None
        if self.flavor == "px4":
            sub = {
                "land": P.PX4_SUB_AUTO_LAND,
                "rtl": P.PX4_SUB_AUTO_RTL,
                "hold": P.PX4_SUB_AUTO_LOITER,
            }[what]
            self._set_mode(P.px4_custom_mode(P.PX4_MAIN_AUTO, sub))
        else:
            self._set_mode({"land": P.APM_LAND, "rtl": P.APM_RTL, "hold": P.APM_LOITER}[what])
        return P.RESULT_ACCEPTED

    # ------------------------------------------------------------------ physics
    def step(self, dt: float, now: float) -> None:
        """Advance by ``dt`` seconds to time ``now`` (the mock's clock, s)."""
        self.now = now
        target = self._target()
        if self.tau_s > 0:
            a = 1.0 - math.exp(-dt / self.tau_s)
            self.vel_ned += (target - self.vel_ned) * a
        else:
            self.vel_ned[:] = target
        self.pos_ned += self.vel_ned * dt
        if self.pos_ned[2] > 0.0:  # below ground: sit on it
            self.pos_ned[2] = 0.0
            self.vel_ned[2] = min(self.vel_ned[2], 0.0)
            if not self.armed:
                self.vel_ned[:] = 0.0
        if self._auto == "land" and self.on_ground:
            self._disarm()
            self._auto = "hold"

    def _target(self) -> np.ndarray:
        if not self.armed:
            return np.zeros(3)
        if self._takeoff_alt is not None:
            err = self._takeoff_alt - self.altitude_m
            if abs(err) < 0.05:
                self._takeoff_alt = None
                self._airborne_ok = True
                self._event("takeoff complete")
                if self.flavor == "px4":
                    self._start_auto("hold")
                return np.zeros(3)
            return np.array(
                [0.0, 0.0, -float(np.clip(2.0 * err, -TAKEOFF_SPEED_M_S, TAKEOFF_SPEED_M_S))]
            )
        if self._auto == "land":
            return np.array([0.0, 0.0, LAND_SPEED_M_S])
        if self._auto == "rtl":
            d = self.home_ned[:2] - self.pos_ned[:2]
            dist = float(np.hypot(*d))
            if dist < 0.2:
                self._auto = "land"
                self._event("RTL: home reached, landing")
                return np.zeros(3)
            v = d / dist * min(RTL_SPEED_M_S, dist)
            return np.array([v[0], v[1], 0.0])
        if self._auto == "hold":
            return np.zeros(3)
        if self.in_offboard_mode():
            age = self.now - self._last_setpoint
            if self.flavor == "px4" and age > P.PX4_OFFBOARD_LOSS_TIMEOUT_S:
                self._event(f"offboard lost: no setpoint for {age:.1f} s, holding")
                self._start_auto("hold")
                return np.zeros(3)
            if self.flavor == "ardupilot" and age > P.ARDUPILOT_GUIDED_TIMEOUT_S:
                if np.any(self._target_vel != 0):
                    self._event(f"guided timeout: no setpoint for {age:.1f} s, stopping")
                self._target_vel = np.zeros(3)
            return self._target_vel
        return np.zeros(3)  # POSCTL / LOITER with sticks centred: hold
