"""``import cdplan`` and a planner run need only numpy + onnxruntime (heavy imports blocked)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from cdplan.runtime import BUNDLED_MODELS, bundled_model_path

BLOCKED = (
    "torch",
    "gymnasium",
    "pyrvo",
    "rvo2",
    "pymavlink",
    "viser",
    "scipy",
    "matplotlib",
    "onnx",
    "onnxscript",
    "rich",
    "cdplan.sim",
    "cdplan.train",
    "exporters",
)

SCRIPT = textwrap.dedent(
    """
    import importlib.abc, sys
    BLOCKED = {blocked!r}

    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if any(name == b or name.startswith(b + ".") for b in BLOCKED):
                raise ImportError(f"blocked import of {{name}}")
            return None

    sys.meta_path.insert(0, Block())
    import numpy as np
    import cdplan
    from cdplan import Planner

    planner = Planner.load({model!r})
    cmd = planner.step({{"robot_pos": [0.0, -4.0], "robot_vel": [0.0, 0.0], "goal": [0.0, 4.0],
                        "obstacles": np.array([[0.5, 0.0, 0.0, -1.0, 0.3]])}})
    empty = planner.step({{"robot_pos": [0.0, -4.0], "robot_vel": [0.0, 0.0], "goal": [0.0, 4.0]}})
    loaded = [m for m in sys.modules if any(m == b or m.startswith(b + ".") for b in BLOCKED)]
    assert not loaded, loaded
    assert 0 <= cmd.action < 81 and 0 <= empty.action < 81
    print("OK", cmd.action, cmd.velocity.tolist())
    """
)


def _run(model) -> str:
    code = SCRIPT.format(blocked=BLOCKED, model=model)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_exported_planner_runs_without_torch(model_dir):
    assert _run(str(model_dir / "causal.onnx")).startswith("OK")


def test_import_cdplan_is_light():
    code = (
        "import sys, cdplan; from cdplan import Planner; "
        f"bad = [m for m in sys.modules if m.split('.')[0] in {BLOCKED!r} "
        "or m.startswith(('cdplan.sim', 'cdplan.train'))]; "
        "assert not bad, bad; assert 'onnxruntime' not in sys.modules"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


@pytest.mark.parametrize("name", [None, *sorted(BUNDLED_MODELS)])
def test_bundled_planner_runs_without_torch(name):
    path = bundled_model_path(name or "cd-lstm-rl")
    if not path.is_file():
        pytest.skip(f"bundled model {path.name} not exported yet")
    assert _run(name).startswith("OK")


def test_embedding_example_runs_without_torch():
    """examples/01_embed_planner.py with the heavy packages blocked."""
    from pathlib import Path

    if not bundled_model_path("cd-lstm-rl").is_file():
        pytest.skip("bundled model cd-lstm-rl.onnx not exported yet")
    example = Path(__file__).resolve().parents[2] / "examples" / "01_embed_planner.py"
    code = SCRIPT.format(blocked=BLOCKED, model=None).split("import numpy as np")[0] + (
        f"import runpy, sys; sys.argv = [{str(example)!r}]\n"
        f"try:\n    runpy.run_path({str(example)!r}, run_name='__main__')\n"
        "except SystemExit as e:\n    assert e.code == 0, e.code\n"
        "loaded = [m for m in sys.modules\n"
        "          if any(m == b or m.startswith(b + '.') for b in BLOCKED)]\n"
        "assert not loaded, loaded\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "goal reached" in out.stdout
