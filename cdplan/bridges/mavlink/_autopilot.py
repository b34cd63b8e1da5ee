"""What differs between PX4 and ArduPilot, behind one protocol (docs/mavlink.md, "Message flow").

* **PX4**: the commanded mode is OFFBOARD (custom main mode 6), which PX4 accepts only while
  setpoints already stream, so the bridge streams zero velocity before and while switching and
  arming; it climbs with velocity setpoints; land / RTL are NAV_LAND / NAV_RETURN_TO_LAUNCH.
* **ArduPilot Copter**: GUIDED (mode 4); after arming, MAV_CMD_NAV_TAKEOFF (velocity setpoints
  act only after it); land / RTL are the LAND / RTL modes.

The bridge asks these objects, never ``if flavor == ...``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from . import _protocol as P

#: A MAVLink command and its parameters (COMMAND_LONG param1..7, trailing zeros omitted).
Command = tuple[int, tuple[float, ...]]


class Autopilot(Protocol):
    """The flavor-specific facts the bridge's fly sequence needs."""

    # Read-only properties (not plain attributes): the implementations are frozen dataclasses.
    @property
    def flavor(self) -> str: ...

    @property
    def mode_label(self) -> str:
        """The mode the bridge commands in ("OFFBOARD", "GUIDED"); leaving it is a takeover."""
        ...

    @property
    def streams_during_setup(self) -> bool:
        """Stream zero-velocity setpoints before and during the mode switch and arming."""
        ...

    @property
    def takeoff_command(self) -> bool:
        """Take off with MAV_CMD_NAV_TAKEOFF (else: climb with velocity setpoints)."""
        ...

    def set_mode_command(self) -> Command: ...

    def in_commanded_mode(self, custom_mode: int) -> bool: ...

    def mode_name(self, custom_mode: int) -> str: ...

    def on_goal_command(self, on_goal: str) -> Command: ...


@dataclass(frozen=True)
class Px4:
    flavor: str = "px4"
    mode_label: str = "OFFBOARD"
    streams_during_setup: bool = True
    takeoff_command: bool = False

    def set_mode_command(self) -> Command:
        return P.CMD_DO_SET_MODE, (P.MODE_FLAG_CUSTOM_MODE_ENABLED, P.PX4_MAIN_OFFBOARD, 0)

    def in_commanded_mode(self, custom_mode: int) -> bool:
        return P.px4_main_mode(custom_mode) == P.PX4_MAIN_OFFBOARD

    def mode_name(self, custom_mode: int) -> str:
        return f"PX4 main mode {P.px4_main_mode(custom_mode)} sub {P.px4_sub_mode(custom_mode)}"

    def on_goal_command(self, on_goal: str) -> Command:
        return (P.CMD_NAV_LAND if on_goal == "land" else P.CMD_NAV_RETURN_TO_LAUNCH), ()


@dataclass(frozen=True)
class ArduPilot:
    flavor: str = "ardupilot"
    mode_label: str = "GUIDED"
    streams_during_setup: bool = False
    takeoff_command: bool = True

    def set_mode_command(self) -> Command:
        return P.CMD_DO_SET_MODE, (P.MODE_FLAG_CUSTOM_MODE_ENABLED, P.APM_GUIDED)

    def in_commanded_mode(self, custom_mode: int) -> bool:
        return custom_mode == P.APM_GUIDED

    def mode_name(self, custom_mode: int) -> str:
        return f"ArduPilot mode {custom_mode}"

    def on_goal_command(self, on_goal: str) -> Command:
        mode = P.APM_LAND if on_goal == "land" else P.APM_RTL
        return P.CMD_DO_SET_MODE, (P.MODE_FLAG_CUSTOM_MODE_ENABLED, mode)


AUTOPILOTS: dict[str, Autopilot] = {"px4": Px4(), "ardupilot": ArduPilot()}
