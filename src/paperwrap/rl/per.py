"""Prioritized experience replay (Schaul et al. 2016) on cpprb's sum/min trees.

Priorities are |TD error| + ε (raised to α inside cpprb); sampling returns the importance-sampling
weights (normalised by their maximum) that the critic losses are multiplied by. cpprb has no
priority getter, so a mirror of the raw priorities is kept here: a checkpoint stores the
transitions with their priorities and a resumed run samples from the same distribution.

cpprb draws its samples from a C++ generator that cannot be seeded, so two runs with the same
seed diverge after the first update. ``sampler="seeded"`` keeps the transitions in numpy and
draws the same stratified proportional samples with a seeded numpy generator (O(N) per batch,
≈ 0.5 ms at 200k transitions): use it where a run must repeat bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from cpprb import PrioritizedReplayBuffer

__all__ = ["PERSamples", "PrioritizedReplay", "beta_at"]

_FIELDS = ("obs", "act", "rew", "next_obs", "done")


@dataclass
class PERSamples:
    """A batch with the names SB3's SAC reads, plus the IS weights and the buffer indexes."""

    observations: torch.Tensor
    actions: torch.Tensor
    next_observations: torch.Tensor
    dones: torch.Tensor
    rewards: torch.Tensor
    weights: torch.Tensor
    indexes: np.ndarray
    discounts: torch.Tensor | None = None


def beta_at(step: int, total: int, beta0: float, beta_final: float = 1.0) -> float:
    """β annealed linearly from β0 to β_final over the run (Schaul et al.)."""
    frac = min(1.0, max(0.0, step / max(1, total)))
    return beta0 + frac * (beta_final - beta0)


class PrioritizedReplay:
    """Transitions (o, a, r, o', terminated) with priorities; new ones default to the max."""

    def __init__(
        self,
        size: int,
        obs_dim: int,
        act_dim: int,
        *,
        alpha: float = 0.6,
        eps: float = 1e-6,
        sampler: str = "cpprb",
        seed: int = 0,
    ) -> None:
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"PER alpha must be in [0, 1], got {alpha}")
        if sampler not in ("cpprb", "seeded"):
            raise ValueError(f"PER sampler must be 'cpprb' or 'seeded', got {sampler!r}")
        self.size, self.obs_dim, self.act_dim = size, obs_dim, act_dim
        self.alpha, self.eps, self.sampler = alpha, eps, sampler
        self.rng = np.random.default_rng(seed)
        if sampler == "seeded":
            dims = {"obs": obs_dim, "act": act_dim, "rew": 1, "next_obs": obs_dim, "done": 1}
            self.data = {k: np.zeros((size, d), np.float32) for k, d in dims.items()}
        self.rb = PrioritizedReplayBuffer(
            size,
            {
                "obs": {"shape": obs_dim},
                "act": {"shape": act_dim},
                "rew": {},
                "next_obs": {"shape": obs_dim},
                "done": {},
            },
            alpha=alpha,
            eps=eps,
        )
        self.priorities = np.zeros(size, dtype=np.float64)
        self.device = torch.device("cpu")

    def __len__(self) -> int:
        return int(self.rb.get_stored_size())

    def add(
        self,
        obs: np.ndarray,
        act: np.ndarray,
        rew: np.ndarray,
        next_obs: np.ndarray,
        done: np.ndarray,
        priorities: np.ndarray | None = None,
    ) -> None:
        n = len(rew)
        if n == 0:
            return
        if priorities is None:
            priorities = np.full(n, max(self.max_priority(), 1.0))
        priorities = np.abs(np.asarray(priorities, dtype=np.float64)) + self.eps
        start = int(self.rb.get_next_index())
        self.rb.add(obs=obs, act=act, rew=rew, next_obs=next_obs, done=done, priorities=priorities)
        idx = (start + np.arange(n)) % self.size
        self.priorities[idx] = priorities
        if self.sampler == "seeded":  # the numpy copy that the seeded sampler draws from
            given = {"obs": obs, "act": act, "rew": rew, "next_obs": next_obs, "done": done}
            for k, v in given.items():
                self.data[k][idx] = np.asarray(v, np.float32).reshape(n, -1)

    def max_priority(self) -> float:
        n = len(self)
        return float(self.priorities[:n].max()) if n else 1.0

    def sample(self, batch_size: int, beta: float) -> PERSamples:
        if len(self) == 0:
            raise RuntimeError("sample() from an empty replay: collect transitions first")
        s = (
            self._seeded(batch_size, beta)
            if self.sampler == "seeded"
            else self.rb.sample(batch_size, beta=beta)
        )

        def t(x):
            return torch.as_tensor(x, dtype=torch.float32, device=self.device)

        return PERSamples(
            observations=t(s["obs"]),
            actions=t(s["act"]),
            next_observations=t(s["next_obs"]),
            dones=t(s["done"]).reshape(-1, 1),
            rewards=t(s["rew"]).reshape(-1, 1),
            weights=t(s["weights"]).reshape(-1, 1),
            indexes=s["indexes"].astype(np.int64),
        )

    def _seeded(self, batch_size: int, beta: float) -> dict:
        """Stratified proportional sampling (as cpprb's) with a seeded generator."""
        n = len(self)
        p = self.priorities[:n] ** self.alpha
        cum = np.cumsum(p)
        total = cum[-1]
        u = (np.arange(batch_size) + self.rng.random(batch_size)) * (total / batch_size)
        idx = np.minimum(np.searchsorted(cum, u, side="right"), n - 1)
        w = (p[idx] / total * n) ** (-beta)
        w_max = (p.min() / total * n) ** (-beta)
        out = {k: self.data[k][idx] for k in _FIELDS}
        out["weights"] = (w / w_max).astype(np.float32)
        out["indexes"] = idx
        return out

    def update_priorities(self, indexes: np.ndarray, td_errors: np.ndarray) -> None:
        p = np.abs(np.asarray(td_errors, dtype=np.float64)).reshape(-1) + self.eps
        self.rb.update_priorities(indexes, p)
        self.priorities[indexes] = p

    # ------------------------------------------------------------------ persistence
    def save(self, path: Path) -> None:
        """Transitions in insertion order with their raw priorities (np.savez)."""
        n = len(self)
        data = self.data if self.sampler == "seeded" else self.rb.get_all_transitions()
        nxt = int(self.rb.get_next_index())
        order = np.arange(n) if n < self.size else (nxt + np.arange(n)) % self.size
        np.savez(
            path,
            **{k: data[k][order] for k in _FIELDS},
            priorities=self.priorities[order],
            alpha=self.alpha,
        )

    def load(self, path: Path) -> None:
        self.rb.clear()
        self.priorities[:] = 0.0
        with np.load(path) as z:
            if len(z["rew"]):
                self.add(*(z[k] for k in _FIELDS), priorities=z["priorities"] - self.eps)
