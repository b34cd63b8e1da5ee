"""The scenario registry: every simulator scenario's name and gymnasium id, in one place.

Dependency-free on purpose: the command-line parsers (``cdplan sim``, ``cdplan eval``,
``cdplan view``) list these names in ``--help`` without importing gymnasium or RVO2
(``cdplan/cli/__init__.py``). ``cdplan.sim`` re-exports both and registers the ids; the
scenarios themselves are documented in ``docs/simulator.md``.
"""

from __future__ import annotations

#: scenario name -> gymnasium id (registered when ``cdplan.sim`` is imported), in listing order.
ENV_IDS: dict[str, str] = {
    "circle-crossing": "cdplan/CircleCrossing-v0",
    "square-crossing": "cdplan/SquareCrossing-v0",
    "long-route": "cdplan/LongRoute-v0",
    "open": "cdplan/Open-v0",
    "pillars": "cdplan/Pillars-v0",
    "corridor": "cdplan/Corridor-v0",
    "doorway": "cdplan/Doorway-v0",
}

#: The scenario names, in listing order (the first is every command's default).
SCENARIOS: tuple[str, ...] = tuple(ENV_IDS)
