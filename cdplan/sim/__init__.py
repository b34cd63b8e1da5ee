"""The CrowdNav-compatible crowd simulator (numpy + RVO2 via ``pyrvo`` + gymnasium).

Importing this package registers the gymnasium ids of :data:`ENV_IDS`
(``cdplan/CircleCrossing-v0``, ``cdplan/SquareCrossing-v0``, ``cdplan/LongRoute-v0`` and the
geometry families ``cdplan/Open-v0``, ``cdplan/Pillars-v0``, ``cdplan/Corridor-v0``,
``cdplan/Doorway-v0``; or use
``gymnasium.make("cdplan.sim:cdplan/CircleCrossing-v0")`` without importing it first).
:data:`SCENARIOS` lists the scenario names (the registry is ``cdplan/_scenarios.py``).
Docs: ``docs/simulator.md``.
"""

from __future__ import annotations

from .._scenarios import ENV_IDS as ENV_IDS
from .attack import Attack as Attack
from .attack import PositionAttack as PositionAttack
from .attack import attack_episode_seed as attack_episode_seed
from .cases import SCENARIOS as SCENARIOS
from .cases import SPLIT_IDS as SPLIT_IDS
from .cases import Case as Case
from .cases import SpawnConfig as SpawnConfig
from .cases import make_cases as make_cases
from .cases import sample_case as sample_case
from .crowd import ObstacleCrowd as ObstacleCrowd
from .env import CrowdNavEnv as CrowdNavEnv
from .env import swept_distances as swept_distances
from .metrics import EpisodeRecord as EpisodeRecord
from .metrics import discounted_return as discounted_return
from .metrics import run_episode as run_episode
from .metrics import run_episodes as run_episodes
from .metrics import summarize as summarize
from .models import BASELINES as BASELINES
from .models import RUN_ONNX_NAME as RUN_ONNX_NAME
from .models import ModelRef as ModelRef
from .models import available_models as available_models
from .models import installed_planners as installed_planners
from .models import resolve_model as resolve_model
from .policies import ORCAPolicy as ORCAPolicy
from .policies import PlannerPolicy as PlannerPolicy
from .policies import Policy as Policy
from .policies import StraightPolicy as StraightPolicy
from .policies import as_policy as as_policy
from .policies import make_policy as make_policy


def register_envs() -> None:
    """Register the gymnasium ids (idempotent)."""
    import gymnasium as gym

    for scenario, env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="cdplan.sim.env:CrowdNavEnv",
                kwargs={"scenario": scenario},
            )


register_envs()
