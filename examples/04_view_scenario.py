"""Open the 3D viewer on one case with both bundled planners: the paper's Fig. 4, interactive.

    python examples/04_view_scenario.py [--scenario circle-crossing] [--obstacles 10]
                                        [--seed 0] [--case 3] [--port 8080]
                                        [--attack-p 0.3 --attack-delta 0.5]

The causal planner (``cd-lstm-rl``, CD-DRL-MP, red) and the non-causal one (``lstm-rl``, blue
ghost) drive two robots through the *same* case: same start, goal and obstacles (the robot is
invisible to the obstacles, so both see the same crowd). Open the printed URL, press Play, drag
the time scrubber to compare where their paths part. Ctrl-C stops the server.
Needs the ``[viz]`` extra; the two models ship in ``cdplan/models``.
"""

from __future__ import annotations

import argparse
import sys
import threading

import viser

from cdplan.runtime import bundled_model_path
from cdplan.viz import CaseSpec, ViewerApp

PLANNERS = ["cd-lstm-rl", "lstm-rl"]  # causal first (red), non-causal as the ghost (blue)


def main() -> int:
    """Serve the viewer on the case the command line asks for until Ctrl-C; exit code."""
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n", 1)[0])
    ap.add_argument("--scenario", default="circle-crossing", help="circle- or square-crossing")
    ap.add_argument("--obstacles", type=int, default=10, help="obstacle count (default 10)")
    ap.add_argument("--seed", type=int, default=0, help="case-set seed (default 0)")
    ap.add_argument("--case", type=int, default=3, help="case index in the test set (default 3)")
    ap.add_argument("--attack-p", type=float, default=0.0, help="attack probability per tick")
    ap.add_argument("--attack-delta", type=float, default=0.0, help="attack radius (m)")
    ap.add_argument("--port", type=int, default=8080, help="port on 127.0.0.1 (default 8080)")
    args = ap.parse_args()

    missing = [n for n in PLANNERS if not bundled_model_path(n).is_file()]
    if missing:
        print(f"bundled planners not installed: {missing} (expected in cdplan/models)")
        return 2
    spec = CaseSpec.from_args(args)
    server = viser.ViserServer(host="127.0.0.1", port=args.port, verbose=False)
    app = ViewerApp(server=server, spec=spec, planners=PLANNERS)
    print(f"open http://127.0.0.1:{server.get_port()} (Ctrl-C to stop)")
    app.play()
    stop = threading.Event()
    try:
        app.run(stop)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
