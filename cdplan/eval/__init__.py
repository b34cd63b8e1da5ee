"""Evaluation suite: run planners (ONNX through ``cdplan.runtime``) and baselines over seeded
test sets, with bootstrap and over-seed intervals, significance tests and the paper's
protocols (Tables 1-5, Figs. 4-5). Needs the ``[eval]`` extra (simulator, scipy, matplotlib).

Modules: :mod:`~cdplan.eval.models` (what a MODEL argument names), :mod:`~cdplan.eval.testsets`
(seeded test sets, ``--obstacles`` / ``--attack`` parsing), :mod:`~cdplan.eval.runner`
(process-parallel episodes, episode cache), :mod:`~cdplan.eval.evaluate` (``cdplan eval``'s
result), :mod:`~cdplan.eval.summary`, :mod:`~cdplan.eval.stats`, :mod:`~cdplan.eval.paper` (the
paper's numbers), :mod:`~cdplan.eval.protocols` (the named presets), :mod:`~cdplan.eval.runs`
(training-run convention), :mod:`~cdplan.eval.reproduce` (``cdplan reproduce``),
:mod:`~cdplan.eval.figures`, :mod:`~cdplan.eval.suites` (``cdplan eval --suite``, the benchmark
suites). Docs: docs/reproduction.md, docs/benchmark.md.
"""
