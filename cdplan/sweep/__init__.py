"""Sweeps: train and evaluate a grid (backbone x state x scenario x seed x preset) and gather
the results into one table (``cdplan sweep SPEC.toml``; docs/sweeps.md).

Modules: :mod:`~cdplan.sweep.spec` (the TOML spec and its cells), :mod:`~cdplan.sweep.cell`
(one cell: train, export, evaluate, ``result.json``), :mod:`~cdplan.sweep.runner` (the
``local`` and ``ray`` backends, skip / resume rules) and :mod:`~cdplan.sweep.table`. Needs the
``[train]`` and ``[eval]`` extras, and ``[sweep]`` for the Ray backend (and TOML on Python 3.10).
Importing this package loads neither torch nor Ray.
"""

from __future__ import annotations

from .runner import SweepReport as SweepReport
from .runner import run_sweep as run_sweep
from .spec import Cell as Cell
from .spec import SweepSpec as SweepSpec
from .spec import load_spec as load_spec
from .spec import parse_spec as parse_spec
from .table import build_table as build_table
