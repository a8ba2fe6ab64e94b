"""Fair baselines: the best constant action of a phase, found on the validation seeds.

`rl eval`'s best_fixed (paperwrap.rl.evaluate.best_fixed_action) reads `paperwrap sweep`: f_r
and the force gain only (position gains fixed at 0.5), on one subtask, 3–5 runs a level, under
the scripted nominal, and is then evaluated under the IL nominal. Here the constant action is
searched

- over f_r, the force gain and the position-gain scale (CT2: the two gains, it has no force
  axis), the grid ``GRID``;
- on every subtask of the phase, per phase and paper;
- under the nominal the evaluation uses (the EnvSpec is the table's);
- on the selection seeds (paperwrap.rl.seeds.SELECTION_SEED0: the part of the validation range
  where every choice is made), never on the seeds a table reports.

The search is successive halving: every candidate runs once on each subtask; the best third
(most successes, then fewest tears + wrinkles) goes on with twice the runs on new seeds, counts
accumulating, until one is left or ``max_rounds`` is reached; ties go to the smaller f_r, then
to the lower gains (the milder setting).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

__all__ = [
    "GRID",
    "Candidate",
    "action_of",
    "grid",
    "search_best_fixed",
]

#: The searched levels: f_r in newtons; gains normalised to [-1, 1] (the env's log ranges).
GRID = {
    "f_r": (0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 15.0),
    "kf": (-1.0, 0.0, 1.0),
    "kp": (-0.5, 0.25, 1.0),
}
#: CT2 (pinch) has no force axis: its position gains over a finer grid, and the force gain.
GRID_CT2 = {"f_r": (0.0,), "kf": (-1.0, 0.0, 1.0), "kp": (-1.0, -0.5, 0.0, 0.5, 1.0)}
ETA = 3  # keep the best 1/ETA of the candidates each round


@dataclass(frozen=True, order=True)
class Candidate:
    f_r: float  # N
    kf: float  # normalised force gain, every force dim
    kp: float  # normalised position gain, every position dim


def _thin(levels: Sequence[float], keep: int) -> tuple[float, ...]:
    """``keep`` of ``levels``, evenly spaced, both ends included when keep ≥ 2."""
    if keep >= len(levels):
        return tuple(levels)
    if keep == 1:
        return (levels[len(levels) // 2],)
    idx = sorted({round(i * (len(levels) - 1) / (keep - 1)) for i in range(keep)})
    return tuple(levels[i] for i in idx)


def grid(phase: str, scale: float = 1.0) -> list[Candidate]:
    """The candidates of ``phase``; ``scale`` < 1 (a dry run) thins every axis evenly so the
    grid has about ``scale`` times as many points (at least one level an axis)."""
    g = GRID_CT2 if phase == "CT2" else GRID
    axes = [k for k in ("f_r", "kf", "kp") if len(g[k]) > 1]
    factor = min(1.0, scale) ** (1.0 / max(len(axes), 1))
    levels = {k: _thin(g[k], max(1, round(len(g[k]) * factor))) for k in ("f_r", "kf", "kp")}
    return [Candidate(*c) for c in itertools.product(levels["f_r"], levels["kf"], levels["kp"])]


def action_of(c: Candidate, phase: str, f_max: float) -> list[float]:
    """The normalised 13-dim constant action of a candidate (position gains, force gains, f_r)."""
    f_r = -1.0 if phase == "CT2" else 2.0 * c.f_r / f_max - 1.0
    return [c.kp] * 6 + [c.kf] * 6 + [max(-1.0, min(1.0, f_r))]


def _rank(counts: dict, c: Candidate) -> tuple:
    return (counts["success"], -(counts["tears"] + counts["wrinkles"]), -c.f_r, -c.kf, -c.kp)


#: evaluate(candidates, round, runs per subtask) -> {candidate: outcome counts of that round}
Evaluate = Callable[[list[Candidate], int, int], dict[Candidate, dict]]


def search_best_fixed(
    candidates: list[Candidate], evaluate: Evaluate, *, max_rounds: int = 4, runs0: int = 1
) -> dict:
    """Successive halving over ``candidates``; returns the best and every round's counts.

    ``evaluate`` runs round ``r``'s candidates, ``runs0 · 2^r`` runs a subtask each, on seeds
    no earlier round used, and returns their counts ("runs", "success", "tears", "wrinkles",
    ...). Counts accumulate over the rounds a candidate survived.
    """
    if not candidates:
        raise ValueError("no candidates to search")
    alive = list(candidates)
    total: dict[Candidate, dict] = {}
    rounds = []
    for r in range(max_rounds):
        runs = runs0 * 2**r
        got = evaluate(alive, r, runs)
        for c in alive:
            acc = total.setdefault(c, dict.fromkeys(got[c], 0))
            for k, v in got[c].items():
                acc[k] = acc.get(k, 0) + v
        ranked = sorted(alive, key=lambda c: _rank(total[c], c), reverse=True)
        rounds.append(
            {
                "round": r,
                "runs_per_subtask": runs,
                "candidates": [{**c.__dict__, **total[c]} for c in ranked],
            }
        )
        alive = ranked[: max(1, math.ceil(len(ranked) / ETA))]
        if len(alive) == 1 or r == max_rounds - 1:
            alive = ranked[:1]  # one left: more runs of it would choose nothing
            break
    best = max(alive, key=lambda c: _rank(total[c], c))
    return {"best": {**best.__dict__}, "counts": total[best], "rounds": rounds}
