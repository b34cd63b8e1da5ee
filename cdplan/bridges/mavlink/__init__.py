"""MAVLink bridge (PX4 / ArduPilot) and the SITL-free mock autopilot. Docs: docs/mavlink.md.

Importing this package does not import pymavlink; it is loaded (with ``MAVLINK20=1``) when a
bridge or mock opens a link.
"""

from ._autopilot import ArduPilot as ArduPilot
from ._autopilot import Autopilot as Autopilot
from ._autopilot import Px4 as Px4
from ._bridge import BridgeAbort as BridgeAbort
from ._bridge import MavlinkBridge as MavlinkBridge
from ._config import CROWD_START as CROWD_START
from ._config import ON_GOAL as ON_GOAL
from ._config import TRAFFIC_KINDS as TRAFFIC_KINDS
from ._config import BridgeConfig as BridgeConfig
from ._config import MockConfig as MockConfig
from ._connection import DEFAULT_CONNECTIONS as DEFAULT_CONNECTIONS
from ._connection import bound_port as bound_port
from ._connection import key_from_passphrase as key_from_passphrase
from ._connection import load_signing_key as load_signing_key
from ._connection import open_link as open_link
from ._connection import parse_connection as parse_connection
from ._faults import FaultConfig as FaultConfig
from ._faults import Window as Window
from ._flight_log import FlightLog as FlightLog
from ._flight_log import TickState as TickState
from ._flight_log import TrajectoryRow as TrajectoryRow
from ._frames import PlannerFrame as PlannerFrame
from ._mock import MockAutopilot as MockAutopilot
from ._mock import scenario_case as scenario_case
from ._mock_process import MockProcess as MockProcess
from ._planners import load_planner as load_planner
from ._progress import ProgressPrinter as ProgressPrinter
from ._protocol import FLAVORS as FLAVORS
from ._report import FlightReport as FlightReport
from ._report import write_report_json as write_report_json
from ._transport import MavlinkTransport as MavlinkTransport
from ._transport import Transport as Transport
from ._vehicle import MessageRouter as MessageRouter
from ._vehicle import VehicleState as VehicleState
