"""``MavlinkBridge``: fly a PX4 or ArduPilot vehicle with the planner over MAVLink 2.

Sequence (docs/mavlink.md has the diagram):

1. open the link, wait for the vehicle's HEARTBEAT (configured system id, component 1, an
   autopilot type) and detect the flavor from its ``autopilot`` field;
2. request LOCAL_POSITION_NED (and GLOBAL_POSITION_INT, to place global traffic) with
   MAV_CMD_SET_MESSAGE_INTERVAL and wait for our own position;
3. take off as the :class:`~cdplan.bridges.mavlink._autopilot.Autopilot` says (PX4: stream,
   OFFBOARD, arm, climb with velocity setpoints; ArduPilot: GUIDED, arm, NAV_TAKEOFF);
4. every tick (``dt``): read own state and obstacles, convert NED -> planner frame, call
   the planner (a :class:`cdplan.sim.Policy`), convert back, hold altitude, clamp, send
   SET_POSITION_TARGET_LOCAL_NED;
5. at the goal: hover (keep streaming zero velocity for ``hover_s``), land or return to launch.

Fail-safes: hover (zero velocity) when our own position is stale, when the planner raises, and on
Ctrl-C before exiting; stop commanding and abort when the vehicle's heartbeat is lost or it leaves
the commanded mode or disarms (pilot takeover); on a link error try to hover, then stop. Every
setpoint is finite and within the speed limits
(:func:`~cdplan.bridges.mavlink._setpoint.safe_velocity_ned`). Time comes from ``clock`` and all
I/O goes through a :class:`~cdplan.bridges.mavlink._transport.Transport`, so tests can inject both.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from cdplan.runtime import Observation, goal_reached

from . import _protocol as P
from ._config import BridgeConfig
from ._flight_log import FlightLog, TickState, TrajectoryRow
from ._frames import PlannerFrame, ned_from_world, world_from_ned
from ._link import BridgeAbort, VehicleLink
from ._obstacles import tracks_world
from ._planners import PlannerLike, check_planner_dt, plan_velocity
from ._report import FlightReport
from ._setpoint import altitude_hold_vz
from ._transport import MavlinkTransport, Transport

__all__ = ["BridgeAbort", "BridgeConfig", "MavlinkBridge", "TickState"]
HOVER = np.zeros(3)  # zero velocity, vertical too: a hover holds where it is


class MavlinkBridge:
    """Flies one vehicle to one goal with a planner. Use :meth:`fly` (blocking) once.

    ``planner``: a :class:`cdplan.sim.Policy` (``reset()``, ``policy(obs) -> velocity``, world
    frame, m/s; :func:`load_planner`'s result) or a :class:`cdplan.runtime.Planner` (adapted by
    :func:`cdplan.sim.as_policy`); a model's ``spec.dt`` must equal ``config.dt``.
    ``on_tick(state: TickState)`` is called after each tick (exceptions in it are recorded as
    events, never stop the flight). ``link`` lets a caller pass an already-open pymavlink
    connection (``--mock`` binds port 0 first); ``transport`` replaces the link altogether and
    ``clock`` (monotonic seconds) the wall clock, for deterministic tests.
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
        transport: Transport | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        from cdplan.sim import as_policy

        check_planner_dt(planner, config.dt)
        self.config = config
        self.planner = as_policy(planner)
        self.planner_name = planner_name
        self.on_tick = on_tick
        self.link = link
        self.flight = FlightLog(keep_rows=bool(config.trajectory_csv))
        #: messages, heartbeats, commands and setpoints (transport, clock, vehicle state)
        self.io = VehicleLink(config=config, flight=self.flight, clock=clock, log=log)
        self.state = self.io.state
        self.io.transport = transport
        self._commanding = False  # sending setpoints: a stop hovers first
        self._engaged = False  # in the commanded mode and armed: leaving it is a takeover
        self._obstacle_alt = np.zeros(0)
        #: True after a flight ended by Ctrl-C (the CLI exits 130).
        self.interrupted = False

    @property
    def flavor(self) -> str | None:
        return None if self.io.autopilot is None else self.io.autopilot.flavor

    @property
    def ignored_messages(self) -> dict[int, int]:
        """System id -> count of messages ignored because that id is not configured."""
        return dict(self.io.router.ignored)

    # ================================================================== the fly sequence
    def fly(self) -> FlightReport:
        """Connect, take off, fly to the goal, finish; always returns a report (never raises for
        flight outcomes; ``KeyboardInterrupt`` becomes outcome ``aborted`` after hovering)."""
        cfg, log = self.config, self.flight
        self.io.t0 = self.io.clock()
        outcome, reason = "aborted", "not started"
        frame: PlannerFrame | None = None
        try:
            self._open()
            self.io.wait_vehicle()
            self.io.request_streams()
            self.io.wait_position()
            frame = PlannerFrame(start_ned=self.state.fix()[0], start_world=cfg.start_world)
            self._commanding = True
            self._take_off(frame)
            log.plan_start = (self.io.clock(), log.sent)
            outcome, reason = self._plan_loop(frame)
            log.plan_end = (self.io.clock(), log.sent)
            self._finish(frame)
        except KeyboardInterrupt as exc:  # Ctrl-C, or a stop signal turned into one
            what = "SIGTERM" if exc.args == ("SIGTERM",) else "Ctrl-C"
            outcome, reason = "aborted", f"interrupted ({what}): hovered, then exited"
            self._stop(reason, frame)
            self.interrupted = True
        except BridgeAbort as exc:
            outcome, reason = "aborted", str(exc)
            self.io.event(reason)
        except OSError as exc:  # serial unplugged, socket closed under us...
            outcome, reason = "aborted", f"link error: {exc}; tried to hover, then stopped"
            self.io.event(reason)
            if self._commanding:
                self.io.blind_hover(self.config.hover_s)
        return self._report(outcome, reason, frame)

    def close(self) -> None:
        """Close the transport (or the link passed in, if :meth:`fly` never opened one)."""
        if self.io.transport is None and self.link is not None:
            self.io.transport = MavlinkTransport(self.link)
        if self.io.transport is not None:
            self.io.transport.close()

    def _open(self) -> None:
        if self.io.transport is None:
            self.link = self.io.open(self.link)

    def _stop(self, reason: str, frame: PlannerFrame | None) -> None:
        """Record why, and hover for ``hover_s`` if we were commanding (best effort)."""
        self.io.event(reason)
        if self._commanding and frame is not None:
            self._hover_for(frame, self.config.hover_s, phase="hover")

    def _report(self, outcome: str, reason: str, frame: PlannerFrame | None) -> FlightReport:
        cfg, log = self.config, self.flight
        end = self.io.clock()
        dist = None
        if frame is not None and self.state.pos_ned is not None:
            pos_w = frame.pos_world(self.state.pos_ned)
            dist = float(np.hypot(*(np.asarray(cfg.goal_world) - pos_w)))
        if cfg.trajectory_csv:
            log.write_csv(cfg.trajectory_csv)
        self.io.summary_events()
        return log.report(
            outcome=outcome,
            reason=reason,
            end=end,
            total_time_s=end - self.io.t0,
            final_distance_to_goal_m=dist,
            csv_path=str(cfg.trajectory_csv) if cfg.trajectory_csv else None,
            flavor=self.flavor or "unknown",
            planner=self.planner_name,
            start_world=[float(x) for x in cfg.start_world],
            goal_world=[float(x) for x in cfg.goal_world],
            altitude_m=float(cfg.altitude_m),
            tick_dt_s=float(cfg.dt),
            signed=cfg.signing_key is not None,
        )

    # ================================================================== flight phases
    def _take_off(self, frame: PlannerFrame) -> None:
        cfg, ap = self.config, self.io.ap()
        stream = self._hover_tick(None, "setup") if ap.streams_during_setup else None
        if stream is not None:  # PX4 accepts OFFBOARD only once setpoints stream (> 2 Hz)
            self.io.spin(max(0.5, 3 * cfg.dt), on_tick=stream)
        mode = ap.set_mode_command()
        self.io.until_with_retry(f"switch to {ap.mode_label}", mode, self.io.in_mode, stream)
        arm = (P.CMD_COMPONENT_ARM_DISARM, (1.0,))
        self.io.until_with_retry("arm", arm, lambda: self.state.armed, stream)
        self._engaged = True
        if not ap.takeoff_command or self.state.altitude_m > 0.5:
            if ap.takeoff_command:  # ArduPilot refuses NAV_TAKEOFF in the air; velocity works
                self.io.event(f"already airborne at {self.state.altitude_m:.2f} m: no takeoff")
            self._climb(frame, takeoff_command=False)
            return
        result = None
        for _attempt in range(3):  # the command or its ACK may be lost: retry
            self.io.command(P.CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, cfg.altitude_m)
            if self.io.spin(1.0, until=lambda: P.CMD_NAV_TAKEOFF in self.state.acks):
                result = self.state.acks[P.CMD_NAV_TAKEOFF]
                break
        if result != P.RESULT_ACCEPTED:
            raise BridgeAbort(f"takeoff refused (COMMAND_ACK result {result})")
        self.io.event(f"takeoff to {cfg.altitude_m:.1f} m accepted")
        self._climb(frame, takeoff_command=True)

    def _stale_hover(self, now: float, phase: str, *, send: bool = True) -> bool:
        """Own position too old: count it, hover (unless ``send`` is off), return True."""
        age = now - self.state.stamp
        if age <= self.config.position_timeout_s:
            return False
        log = self.flight
        log.stale_ticks += 1
        log.hover_ticks += 1
        if log.stale_ticks == 1 or log.stale_ticks % 20 == 0:
            self.io.event(f"own position stale ({age:.2f} s) during the {phase}: hover")
        if send:
            self.io.send_velocity(HOVER)
        return True

    def _climb(self, frame: PlannerFrame, *, takeoff_command: bool) -> None:
        cfg, s = self.config, self.state
        tol = max(0.1, 0.05 * cfg.altitude_m)

        def tick() -> None:
            self._check_mode()
            # climbing blind: hover instead (a takeoff command climbs on its own)
            if self._stale_hover(self.io.clock(), "climb", send=not takeoff_command):
                pass
            elif not takeoff_command:  # climb with velocity setpoints
                vz = altitude_hold_vz(
                    float(s.fix()[0][2]),
                    altitude_m=cfg.altitude_m,
                    gain=cfg.altitude_gain * 2,
                    max_vertical_speed=cfg.max_vertical_speed,
                )
                self.io.send_velocity(np.array([0.0, 0.0, vz]))
            self._tick_hook(frame, "climb", np.zeros(2))

        budget = cfg.setup_timeout_s + cfg.altitude_m / cfg.max_vertical_speed
        if not self.io.spin(
            budget, on_tick=tick, until=lambda: abs(s.altitude_m - cfg.altitude_m) <= tol
        ):
            raise BridgeAbort(
                f"climb to {cfg.altitude_m:.1f} m not done within {budget:.0f} s "
                f"(altitude {s.altitude_m:.2f} m)"
            )
        self.io.event(f"at altitude {s.altitude_m:.2f} m")

    def _check_mode(self) -> None:
        """Pilot takeover (or an autopilot fail-safe): stop commanding at once."""
        if not self.io.in_mode():
            raise BridgeAbort(
                f"vehicle left {self.io.ap().mode_label} (now {self.io.mode_name()}); "
                "stopped commanding (pilot takeover or autopilot fail-safe)"
            )
        if not self.state.armed:
            raise BridgeAbort("vehicle disarmed during the flight; stopped commanding")

    def _plan_loop(self, frame: PlannerFrame) -> tuple[str, str]:
        cfg, s, log = self.config, self.state, self.flight
        goal = np.asarray(cfg.goal_world, dtype=np.float64)
        t0 = self.io.clock()
        self.planner.reset()
        result: list[tuple[str, str]] = []

        def tick() -> None:
            now = self.io.clock()
            log.tick_stamps.append(now)
            self._check_mode()
            pos_ned, _ = s.fix()
            pos_w = frame.pos_world(pos_ned)
            if goal_reached(pos_w, goal, cfg.goal_tolerance):  # the planner's and env's rule
                result.append(("reached", f"within {cfg.goal_tolerance:.2f} m of the goal"))
                return
            if now - t0 > cfg.time_limit_s:
                result.append(("timeout", f"goal not reached within {cfg.time_limit_s:.1f} s"))
                return
            obstacles_w = self._obstacles_world(frame, now)
            vel_w = np.zeros(2)
            if self._stale_hover(now, "flight"):
                pass
            elif (v := self._decide(pos_w, goal, obstacles_w)) is None:
                self.io.send_velocity(HOVER)
            else:
                vz = altitude_hold_vz(
                    float(pos_ned[2]),
                    altitude_m=cfg.altitude_m,
                    gain=cfg.altitude_gain,
                    max_vertical_speed=cfg.max_vertical_speed,
                )
                vel_w = world_from_ned(self.io.send_velocity(ned_from_world(v, vz))[:2])
            self._record(now - t0, pos_w, obstacles_w)
            self._tick_hook(frame, "plan", vel_w, obstacles_w)

        self.io.spin(cfg.time_limit_s + 5.0, on_tick=tick, until=lambda: bool(result))
        if not result:
            return "timeout", f"goal not reached within {cfg.time_limit_s:.1f} s"
        return result[0]

    def _decide(
        self, pos_w: np.ndarray, goal: np.ndarray, obstacles_w: np.ndarray
    ) -> np.ndarray | None:
        """One planner call; None (-> hover) when it raises or returns garbage."""
        try:
            obs = Observation.create(
                robot_pos=pos_w,
                robot_vel=world_from_ned(self.state.fix()[1][:2]),
                goal=goal,
                v_pref=self.config.v_pref,
                radius=self.config.radius,
                obstacles=obstacles_w,
            )
            return plan_velocity(self.planner, obs)
        except Exception as exc:  # any planner failure must end in a hover, never a crash
            self.flight.planner_errors += 1
            self.flight.hover_ticks += 1
            if self.flight.planner_errors <= 3:
                self.io.event(f"planner raised {type(exc).__name__}: {exc}: hover")
            return None

    def _obstacles_world(self, frame: PlannerFrame, now: float) -> np.ndarray:
        own_down = None if self.state.pos_ned is None else float(self.state.pos_ned[2])
        tracks = self.io.router.tracker.tracks(now, own_down)
        self._obstacle_alt = np.array([-t.pos_ned[2] for t in tracks], dtype=np.float64)
        self.flight.obstacle_keys.update(t.key for t in tracks)
        out = tracks_world(tracks, frame)
        if self.state.pos_ned is not None:
            pos_w = frame.pos_world(self.state.pos_ned)
            self.flight.separation(pos_w, self.config.radius, out)
        return out

    def _record(self, t: float, pos_w: np.ndarray, obstacles_w: np.ndarray) -> None:
        state = (*pos_w, *world_from_ned(self.state.fix()[1][:2]))
        cfg = self.config
        own = TrajectoryRow.of(
            t, "own", cfg.vehicle_sysid, state, self.state.altitude_m, cfg.radius
        )
        others = [
            TrajectoryRow.of(t, "obstacle", i, row[:4], alt, row[4])
            for i, (row, alt) in enumerate(zip(obstacles_w, self._obstacle_alt, strict=True))
        ]
        self.flight.record(own, others)

    def _tick_hook(
        self,
        frame: PlannerFrame,
        phase: str,
        vel_cmd_w: np.ndarray,
        obstacles_w: np.ndarray | None = None,
    ) -> None:
        if self.on_tick is None or self.state.pos_ned is None:
            return
        pos_ned, vel_ned = self.state.fix()
        if obstacles_w is None:
            obstacles_w = self._obstacles_world(frame, self.io.clock())
        state = TickState(
            t_s=self.io.clock() - self.io.t0,
            phase=phase,
            pos_world=frame.pos_world(pos_ned),
            vel_world=world_from_ned(vel_ned[:2]),
            altitude_m=self.state.altitude_m,
            goal_world=np.asarray(self.config.goal_world, dtype=np.float64),
            obstacles_world=obstacles_w,
            velocity_world=np.asarray(vel_cmd_w, dtype=np.float64),
            min_separation_m=self.flight.min_separation_m,
        )
        try:
            self.on_tick(state)
        except Exception as exc:  # a broken viewer must not crash a flight
            self.io.event(f"on_tick hook raised {type(exc).__name__}: {exc}")

    def _hover_tick(self, frame: PlannerFrame | None, phase: str) -> Callable[[], None]:
        """A tick that sends zero velocity (after a takeover check once engaged)."""

        def tick() -> None:
            if self._engaged:
                self._check_mode()
            self.io.send_velocity(HOVER)
            if frame is not None:
                self._tick_hook(frame, phase, np.zeros(2))

        return tick

    def _hover_for(self, frame: PlannerFrame, seconds: float, phase: str) -> None:
        try:
            self.io.spin(seconds, on_tick=self._hover_tick(frame, phase))
        except (BridgeAbort, OSError) as exc:
            self.io.event(f"hover ended early: {exc}")

    def _finish(self, frame: PlannerFrame) -> None:
        cfg = self.config
        if cfg.on_goal == "hover":
            self._hover_for(frame, cfg.hover_s, "hover")
            self.io.event("goal: hovering (vehicle holds position when setpoints stop)")
            return
        command, params = self.io.ap().on_goal_command(cfg.on_goal)
        self.io.command(command, *params)
        self.io.spin(2.0, until=lambda: not self.io.in_mode())
        self.io.event(f"goal: {cfg.on_goal} requested ({self.io.mode_name()})")
