"""The IL nominal source: the learned networks behind the environments' NominalSource interface.

Every n_IL policy steps the environment asks for a via-point: the phase net estimates the phase
from the current TCP pose p_c and v = p_g − p_init, the estimated phase's skill net gives p_v.
All in the box frame of ``NominalPath.box_pose``, so any box size and placement works; the goal
is the path's goal (position and held orientation). Passed into the environments from above
(``PaperWrapEnv(kind, nominal=load_il_nominal())``): paperwrap.envs never imports this module.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from paperwrap.demos.dataset import PHASES
from paperwrap.demos.poses import pose7_to_world, world_to_pose7
from paperwrap.il.model import ILModel
from paperwrap.il.relabel import direction_label

__all__ = ["ILNominal", "load_il_nominal"]


class ILNominal:
    """NominalSource from an `ILModel`; ``phases`` logs the phase estimated at each call."""

    def __init__(self, model: ILModel) -> None:
        self.model = model
        self.phases: list[str] = []

    @property
    def weights_hash(self) -> str:
        """Hash of the networks' files: a policy trained on them stores it (rl/hashing.py)."""
        return str(self.model.meta.get("weights_sha256", "unknown"))

    def set_goal(self, goal_world: np.ndarray, box_pose: np.ndarray) -> None:
        """Start an episode towards a world goal pose (4×4) (the plan's subtasks use this)."""
        self.box_pose = np.asarray(box_pose, dtype=float)
        self.p_g = world_to_pose7(goal_world, self.box_pose)
        self.p_init: np.ndarray | None = None
        self.phases = []

    def reset(self, path, policy_dt: float, n_il: int) -> None:
        goal = np.eye(4)
        goal[:3, :3] = path.orientation
        goal[:3, 3] = path.goal
        self.n_il = n_il
        self.set_goal(goal, path.box_pose)

    def via_point(self, step: int, tcp_pose: np.ndarray) -> np.ndarray:
        p_c = world_to_pose7(tcp_pose, self.box_pose)
        if self.p_init is None:
            self.p_init = p_c
        v = self.p_g[:3] - self.p_init[:3]
        ph = PHASES[int(self.model.phase(p_c[None], v[None])[0])]
        self.phases.append(ph)
        p_v = self.model.via(ph, p_c[None], self.p_g[None], direction_label(v)[None])[0]
        return pose7_to_world(p_v, self.box_pose)


def load_il_nominal(path: str | Path | None = None) -> ILNominal:
    """The IL nominal source from a model folder (default: the committed paperwrap/data/il)."""
    return ILNominal(ILModel.load(path))
