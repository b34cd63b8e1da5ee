"""MAVLink numbers the bridge and the mock agree on (autopilot conventions), as plain constants.

Kept free of pymavlink so it can be read and tested without it. Values from the MAVLink common
dialect, PX4's ``px4_custom_mode.h`` and ArduPilot Copter's ``mode.h`` (docs/mavlink.md,
Autopilot conventions).
"""

from __future__ import annotations

# Our own identity: an onboard computer (companion), not an autopilot.
BRIDGE_COMPONENT_ID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
AUTOPILOT_COMPONENT_ID = 1  # MAV_COMP_ID_AUTOPILOT1

# MAV_AUTOPILOT
AUTOPILOT_ARDUPILOTMEGA = 3
AUTOPILOT_INVALID = 8
AUTOPILOT_PX4 = 12
FLAVOR_OF_AUTOPILOT = {AUTOPILOT_PX4: "px4", AUTOPILOT_ARDUPILOTMEGA: "ardupilot"}
AUTOPILOT_OF_FLAVOR = {v: k for k, v in FLAVOR_OF_AUTOPILOT.items()}
FLAVORS = ("px4", "ardupilot")

# MAV_TYPE
TYPE_QUADROTOR = 2
TYPE_GCS = 6
TYPE_ONBOARD_CONTROLLER = 18
TYPE_ADSB = 27
#: Heartbeat types that are never a vehicle (ground stations, companions, ADS-B receivers...).
NON_VEHICLE_TYPES = frozenset({TYPE_GCS, TYPE_ONBOARD_CONTROLLER, TYPE_ADSB, 26, 30, 31})

# MAV_MODE_FLAG
MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MODE_FLAG_SAFETY_ARMED = 128

# MAV_STATE
STATE_STANDBY = 3
STATE_ACTIVE = 4

# PX4 main modes (custom_mode = main << 16 | sub << 24)
PX4_MAIN_MANUAL = 1
PX4_MAIN_POSCTL = 3
PX4_MAIN_AUTO = 4
PX4_MAIN_OFFBOARD = 6
PX4_SUB_AUTO_LOITER = 3
PX4_SUB_AUTO_RTL = 5
PX4_SUB_AUTO_LAND = 6


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4 ``custom_mode`` as sent in HEARTBEAT: main mode in bits 16..23, sub mode in 24..31."""
    return (int(main) << 16) | (int(sub) << 24)


def px4_main_mode(custom_mode: int) -> int:
    """PX4 main mode from a heartbeat's ``custom_mode``."""
    return (int(custom_mode) >> 16) & 0xFF


def px4_sub_mode(custom_mode: int) -> int:
    return (int(custom_mode) >> 24) & 0xFF


# ArduPilot Copter custom modes
APM_STABILIZE = 0
APM_GUIDED = 4
APM_LOITER = 5
APM_RTL = 6
APM_LAND = 9
APM_BRAKE = 17

# MAV_CMD
CMD_NAV_RETURN_TO_LAUNCH = 20
CMD_NAV_LAND = 21
CMD_NAV_TAKEOFF = 22
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
CMD_SET_MESSAGE_INTERVAL = 511
CMD_REQUEST_MESSAGE = 512

# MAV_RESULT
RESULT_ACCEPTED = 0
RESULT_TEMPORARILY_REJECTED = 1
RESULT_DENIED = 2
RESULT_UNSUPPORTED = 3
RESULT_FAILED = 4

# MAV_FRAME
FRAME_LOCAL_NED = 1

#: SET_POSITION_TARGET_LOCAL_NED type_mask that uses only vx, vy, vz (ignores position,
#: acceleration, yaw and yaw rate): 0b0000_1101_1100_0111.
TYPE_MASK_VELOCITY_ONLY = 3527

# Message ids used with SET_MESSAGE_INTERVAL
MSG_ID_LOCAL_POSITION_NED = 32
MSG_ID_GLOBAL_POSITION_INT = 33
MSG_ID_AUTOPILOT_VERSION = 148

# Timeouts of the real autopilots that the mock reproduces (seconds).
PX4_OFFBOARD_LOSS_TIMEOUT_S = 1.0  # COM_OF_LOSS_T
PX4_OFFBOARD_MIN_RATE_HZ = 2.0  # PX4 needs setpoints faster than 2 Hz before OFFBOARD
ARDUPILOT_GUIDED_TIMEOUT_S = 3.0  # GUID_TIMEOUT
