"""A trained policy on disk (`policy.pt`): actor and critic weights plus what made them.

Small (≈ 0.3 MB with the default 128×128 networks) so that the defaults can be committed. The
metadata holds the phase, stage, paper, nominal, fixed action dims, config hashes, budget, seed
and the exact command, so a reader can retrain and compare.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

__all__ = ["LoadedPolicy", "load_policy", "save_policy"]


def save_policy(model, meta: dict, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "actor": model.policy.actor.state_dict(),
            "critic": model.policy.critic.state_dict(),
            "ent_coef": model.ent_coef_value(),
            "meta": meta,
        },
        path,
    )
    return path


@dataclass
class LoadedPolicy:
    """A policy for evaluation: deterministic (mean) actions with its fixed dims applied."""

    policy: object
    meta: dict
    state: dict
    _held: np.ndarray | None = field(default=None, init=False, repr=False)

    @property
    def action_repeat(self) -> int:
        """Env steps each action holds (TrainConfig.action_repeat; 1 for older policies)."""
        return int(self.meta.get("train", {}).get("action_repeat", 1))

    def act_at(self, step: int, obs: np.ndarray) -> np.ndarray:
        """The action for episode step ``step``: a new one every ``action_repeat`` steps."""
        if step % self.action_repeat == 0 or self._held is None:
            self._held = self.act(obs)
        return self._held

    def act(self, obs: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """The environment's action (rl.force_map applied; fixed dims in env units)."""
        from paperwrap.rl.force_map import ForceMap

        with torch.no_grad():
            a, _ = self.policy.predict(obs, deterministic=deterministic)
        a = ForceMap(self.meta.get("train", {}).get("force_map", "linear")).to_env(
            np.clip(a, -1.0, 1.0)
        )
        for k, v in self.meta.get("fixed_actions", {}).items():
            a[int(k)] = v
        return a.astype(np.float32)


def load_policy(path: Path) -> LoadedPolicy:
    from paperwrap.rl.actor import make_policy

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(
            f"no policy at {path}: train one with `paperwrap rl train` (docs/rl.md) or pass "
            "--policy-dir with the committed policies"
        )
    state = torch.load(path, map_location="cpu", weights_only=False)
    policy = make_policy(state["meta"]["net_arch"])
    policy.actor.load_state_dict(state["actor"])
    policy.critic.load_state_dict(state["critic"])
    policy.critic_target.load_state_dict(state["critic"])
    policy.set_training_mode(False)
    return LoadedPolicy(policy=policy, meta=state["meta"], state=state)
