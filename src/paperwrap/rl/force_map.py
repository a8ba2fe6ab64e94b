"""How the policy's target-force output maps onto the environment's f_r action.

The environment reads f_r linearly: a = −1 is 0 N, a = +1 is f_max (25 N). On the top-edge
press only f_r below ≈ 0.5 N succeeds (docs/envs.md: 4 of 5 runs at 0 N, 2 of 5 at 0.5 N, at
most 1 of 5 from 1 N on, at fixed gains), i.e. a ≤ −0.96. SAC squashes its actions with tanh,
so holding a there takes a pre-squash mean below −2, where the squash passes on less than a
tenth of the actor's gradient. The quadratic map gives the low forces room: the policy's
u ∈ [−1, 1] sets f_r = f_max ((u + 1) / 2)², so 0.25, 1 and 6.25 N are u = −0.8, −0.6 and 0,
and 25 N is still u = 1. It is a choice of the policy's parametrisation, as the gains' log
range is the environment's; the environment, its physics and its hash do not change.

The map lives at the boundary between the learner and the environment: SAC, the replay and
the critics work in the policy's u; the collector hands the environment a = to_env(u); a loaded
policy returns environment actions. Fixed action dims (stage 1's force constants) are given in
environment units and are converted with `fixed_to_policy` where SAC needs them.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from paperwrap.envs.actions import F_R_INDEX

__all__ = ["FORCE_MAPS", "ForceMap", "ForceMapName"]

ForceMapName = Literal["linear", "quadratic"]
FORCE_MAPS: tuple[str, ...] = ("linear", "quadratic")


class ForceMap:
    """The policy's f_r output u against the environment's f_r action a (other dims pass)."""

    def __init__(self, name: str = "linear") -> None:
        if name not in FORCE_MAPS:
            raise ValueError(f"unknown force map '{name}': use {', '.join(FORCE_MAPS)}")
        self.name = name

    @property
    def identity(self) -> bool:
        return self.name == "linear"

    def to_env(self, u: np.ndarray) -> np.ndarray:
        """Policy action → environment action (a copy; NaN stays NaN for the env to refuse)."""
        a = np.array(u, dtype=np.float32, copy=True)
        if not self.identity:
            x = 0.5 * (np.clip(a[..., F_R_INDEX], -1.0, 1.0) + 1.0)
            a[..., F_R_INDEX] = 2.0 * x * x - 1.0
        return a

    def f_r_to_policy(self, a: float) -> float:
        """One environment f_r action → the policy's u that maps onto it."""
        if self.identity:
            return float(a)
        x = 0.5 * (min(max(float(a), -1.0), 1.0) + 1.0)
        return float(2.0 * np.sqrt(x) - 1.0)

    def fixed_to_policy(self, fixed: dict) -> dict[int, float]:
        """Fixed dims in environment units → the same dims in policy units."""
        return {
            int(k): self.f_r_to_policy(v) if int(k) == F_R_INDEX else float(v)
            for k, v in fixed.items()
        }
