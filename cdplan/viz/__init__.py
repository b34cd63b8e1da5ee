"""The viser 3D viewer: watch, compare and replay planners on the simulator's cases.

* :class:`Episode`, :class:`Track`, :class:`Frame`: the episode log (numpy only; JSON on disk);
* :class:`ViewerModel`: the cursor over an episode plus its live runners, stepped without viser;
* :func:`live_model`: run one or two planners (compare mode) on one case of ``cdplan.sim``;
* :class:`SceneView`: draws an episode at a tick on a ``viser.ViserServer``;
* :class:`ViewerApp`: the GUI (scenario, planners, attack, play / pause / step, scrubber,
  metrics, recording) around a model and a scene;
* :func:`record_viser`: write an episode as a ``.viser`` recording (viser's scene serializer).

Importing this package imports viser; ``cdplan`` itself never imports it.
"""

from ._episode import Episode as Episode
from ._episode import Frame as Frame
from ._episode import Track as Track
from ._episode import TrackMetrics as TrackMetrics
from ._live import CaseSpec as CaseSpec
from ._live import live_model as live_model
from ._model import ViewerModel as ViewerModel
from ._scene import SceneStyle as SceneStyle
from ._scene import SceneView as SceneView
