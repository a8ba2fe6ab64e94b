"""Gymnasium environments of the wrapping subtasks, registered at import under `paperwrap/`.

- ``paperwrap/Fold-v0``   FT, fold a flap over the box edge (force along the paper)
- ``paperwrap/Crease-v0`` CT1, press the fold onto the face (force normal to the face)
- ``paperwrap/Pinch-v0``  CT2, pinch a standing mountain fold (position only)

Each takes ``subtask=`` one of the plan's ids that the cell simulates (``SUBTASKS_BY_PHASE``,
envs/subtasks.py), e.g. ``gym.make("paperwrap/Fold-v0", subtask="FT-3")``.
"""

import gymnasium as gym

from paperwrap.envs.nominal import LinearNominal, NominalSource, ScriptedNominal, make_nominal
from paperwrap.envs.outcome import Outcome, classify
from paperwrap.envs.subtasks import (
    DEFAULT_SUBTASK,
    SUBTASK_SCENES,
    SUBTASKS_BY_PHASE,
    UNSIMULATED,
    subtask_scene,
)
from paperwrap.envs.wrap_env import ENV_ID_OF, KIND_PHASE, OBS_DIM, PaperWrapEnv

__all__ = [
    "DEFAULT_SUBTASK",
    "ENV_IDS",
    "KIND_PHASE",
    "OBS_DIM",
    "SUBTASKS_BY_PHASE",
    "SUBTASK_SCENES",
    "UNSIMULATED",
    "LinearNominal",
    "NominalSource",
    "Outcome",
    "PaperWrapEnv",
    "ScriptedNominal",
    "classify",
    "make_nominal",
    "subtask_scene",
]

ENV_IDS = ENV_ID_OF

for _kind, _id in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point="paperwrap.envs.wrap_env:PaperWrapEnv",
            kwargs={"kind": _kind},
            max_episode_steps=None,  # the env truncates itself at EnvConfig.max_steps
        )
