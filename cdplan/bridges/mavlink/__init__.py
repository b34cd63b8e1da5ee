"""MAVLink bridge (PX4 / ArduPilot) and the SITL-free mock autopilot. Docs: docs/mavlink.md.

Importing this package does not import pymavlink; it is loaded (with ``MAVLINK20=1``) when a
bridge or mock opens a link.
"""

from ._bridge import BridgeAbort as BridgeAbort
from ._bridge import BridgeConfig as BridgeConfig
from ._bridge import MavlinkBridge as MavlinkBridge
from ._bridge import TickState as TickState
from ._connection import bound_port as bound_port
from ._connection import load_signing_key as load_signing_key
from ._connection import open_link as open_link
from ._connection import parse_connection as parse_connection
from ._faults import FaultConfig as FaultConfig
from ._faults import Window as Window
from ._frames import PlannerFrame as PlannerFrame
from ._mock import MockAutopilot as MockAutopilot
from ._mock import MockConfig as MockConfig
from ._mock_process import MockProcess as MockProcess
from ._planners import load_planner as load_planner
from ._report import FlightReport as FlightReport
