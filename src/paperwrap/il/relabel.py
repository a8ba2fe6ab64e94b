"""Relabeling (Lynch et al., 2020): many (current, via, goal) triples from each demonstration.

A window [i, j] is drawn inside a demo (i < j); its start is p_init = pose[i], its end the goal
p_g = pose[j]; a current index k in [i, j] gives p_c = pose[k] and the via-point
p_v = pose[min(k + n_IL, j)], exactly n_IL policy steps ahead (n_IL = EnvConfig.n_il, the
environments' via-point refresh). v = p_g − p_init (positions) is the motion direction, and the
direction label l_d is the reference vector with the largest cosine to v, one-hot over
``REFERENCE_DIRECTIONS`` (the ±x, ±y, ±z axes of the box frame: 6 labels, the skill nets'
label-branch input size). A share of the windows is the whole demo, as at run time, where
p_init is where the subtask starts and p_g its goal.

D_ph = {(p_c, v, ph)} trains the phase net, D_sk^task = {(p_c, p_v, p_g, l_d)} each skill net.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from paperwrap.demos.dataset import PHASES, Demo

__all__ = ["REFERENCE_DIRECTIONS", "Relabeled", "direction_label", "relabel"]

#: l_d^ref: the box frame's ±x, ±y, ±z axes.
REFERENCE_DIRECTIONS: NDArray[np.float64] = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
)
REFERENCE_DIRECTIONS.setflags(write=False)


def direction_label(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """One-hot (…, 6) of the reference direction with the largest cosine to v (…, 3)."""
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    cos = (v / np.maximum(n, 1e-12)) @ REFERENCE_DIRECTIONS.T
    return np.eye(len(REFERENCE_DIRECTIONS))[np.argmax(cos, axis=-1)]


@dataclass
class Relabeled:
    """Relabeled samples; row r comes from demo ``demo[r]`` at indices ``idx[r] = (i, k, j)``."""

    p_c: NDArray[np.float64]  # (N, 7)
    p_v: NDArray[np.float64]  # (N, 7)
    p_g: NDArray[np.float64]  # (N, 7)
    p_init: NDArray[np.float64]  # (N, 7)
    v: NDArray[np.float64]  # (N, 3)
    l_d: NDArray[np.float64]  # (N, 6)
    phase: NDArray[np.int64]  # (N,) index into PHASES
    demo: NDArray[np.int64]  # (N,)
    idx: NDArray[np.int64]  # (N, 3)

    def __len__(self) -> int:
        return len(self.phase)

    def select(self, mask: NDArray[np.bool_]) -> Relabeled:
        return Relabeled(**{k: getattr(self, k)[mask] for k in self.__dataclass_fields__})


def relabel(
    demos: list[Demo],
    n_il: int,
    samples_per_demo: int = 64,
    rng: np.random.Generator | None = None,
    whole_share: float = 0.3,
) -> Relabeled:
    """Draw ``samples_per_demo`` relabeled triples from every demo."""
    if n_il < 1:
        raise ValueError(f"n_il must be ≥ 1, got {n_il}")
    rng = rng or np.random.default_rng(0)
    rows: dict[str, list] = {k: [] for k in ("i", "k", "j", "demo")}
    for d_i, d in enumerate(demos):
        T = len(d.pose)
        m = samples_per_demo
        i = rng.integers(0, T - 1, m)
        j = i + 1 + (rng.random(m) * (T - 1 - i)).astype(int)  # i < j ≤ T − 1
        whole = rng.random(m) < whole_share
        i[whole], j[whole] = 0, T - 1
        k = i + (rng.random(m) * (j - i + 1)).astype(int)  # i ≤ k ≤ j
        k = np.minimum(k, j)
        for name, val in (("i", i), ("k", k), ("j", j), ("demo", np.full(m, d_i))):
            rows[name].append(val)
    i, k, j, demo = (np.concatenate(rows[n]) for n in ("i", "k", "j", "demo"))
    poses = [d.pose for d in demos]

    def take(index: np.ndarray) -> np.ndarray:
        return np.array([poses[d][t] for d, t in zip(demo, index, strict=True)])

    p_c, p_g, p_init = take(k), take(j), take(i)
    p_v = take(np.minimum(k + n_il, j))
    v = p_g[:, :3] - p_init[:, :3]
    phase = np.array([PHASES.index(demos[d].phase) for d in demo], dtype=np.int64)
    return Relabeled(
        p_c=p_c,
        p_v=p_v,
        p_g=p_g,
        p_init=p_init,
        v=v,
        l_d=direction_label(v),
        phase=phase,
        demo=demo,
        idx=np.column_stack([i, k, j]),
    )
