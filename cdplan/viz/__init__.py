"""The viser 3D viewer: watch, compare and replay planners on the simulator's cases.

* :class:`Episode`, :class:`Track`, :class:`Frame`: the episode log (numpy only; JSON on disk);
* :class:`ViewerModel`: the cursor over an episode plus its live runners, stepped without viser;
* :func:`live_model`: run one or two planners (compare mode) on one case of ``cdplan.sim``;
* :class:`SceneView`: draws an episode at a tick on a ``viser.ViserServer``;
* :class:`ViewerApp`: the GUI (scenario, planners, attack, play / pause / step, scrubber,
  metrics, recording) around a model and a scene;
* :func:`record_viser`: write an episode as a ``.viser`` recording (viser's scene serializer).
* :func:`load_episode`, :func:`serve_recording`: read an episode log, serve a recording to a
  browser; :class:`FlightView`: draws a live MAVLink flight (``cdplan mavlink --view``).

Importing this package imports viser; ``cdplan`` itself never imports it.
"""

from ._app import PLAYBACK_SPEEDS as PLAYBACK_SPEEDS
from ._app import ViewerApp as ViewerApp
from ._episode import Episode as Episode
from ._episode import Frame as Frame
from ._episode import Track as Track
from ._episode import TrackMetrics as TrackMetrics
from ._flight import FlightView as FlightView
from ._live import CaseSpec as CaseSpec
from ._live import live_model as live_model
from ._model import ViewerModel as ViewerModel
from ._recording import free_port as free_port
from ._recording import load_episode as load_episode
from ._recording import record_viser as record_viser
from ._recording import serve_recording as serve_recording
from ._scene import SceneStyle as SceneStyle
from ._scene import SceneView as SceneView
