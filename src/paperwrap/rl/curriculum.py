"""Which subtask a training episode gets: in turn, or weighted toward the ones that fail.

One policy serves all of a phase's subtasks (rl.envs). Taken in turn, each subtask gets the
same share of a fixed budget whether the policy already solves it or not: CT1's trained policy
succeeds on nearly every vertical press and on half of its top-edge presses (docs/rl.md), yet
those get a quarter of its episodes. Failure-weighted sampling is success-rate task sampling
(as in prioritized level replay, Jiang et al. 2021, with a subtask's recent failure rate as
its score): a share of the episodes is drawn uniformly, so no subtask is left out, the rest in
proportion to each subtask's failure rate over its last episodes.

The learner keeps the counts over every actor's episodes (Ape-X's one central view) and sends
the probabilities with each chunk it asks for; a resumed run rebuilds them from episodes.csv.
"""

from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["SubtaskCurriculum"]


class SubtaskCurriculum:
    """Failure rates of a phase's subtasks over their last episodes, and sampling weights."""

    def __init__(self, subtasks: list[str], window: int, uniform_mix: float) -> None:
        if not subtasks:
            raise ValueError("a curriculum needs at least one subtask")
        if window < 1 or not 0.0 <= uniform_mix <= 1.0:
            raise ValueError(
                f"curriculum window must be >= 1 and uniform_mix in [0, 1], got {window}, "
                f"{uniform_mix}"
            )
        self.subtasks = list(subtasks)
        self.uniform_mix = float(uniform_mix)
        self._outcomes = {s: deque(maxlen=window) for s in self.subtasks}

    def record(self, subtask: str, outcome: str) -> None:
        """Count one finished episode; outcomes other than "success" are failures."""
        if subtask not in self._outcomes:
            raise ValueError(f"subtask '{subtask}' is not one of {', '.join(self.subtasks)}")
        self._outcomes[subtask].append(outcome != "success")

    def failure_rates(self) -> dict[str, float]:
        """Laplace-smoothed failure rate per subtask: 1/2 before its first episode."""
        return {s: (sum(q) + 1.0) / (len(q) + 2.0) for s, q in self._outcomes.items()}

    def probabilities(self) -> list[float]:
        """Sampling probability per subtask, in the order of ``subtasks``."""
        rates = np.array([self.failure_rates()[s] for s in self.subtasks])
        k = len(self.subtasks)
        p = self.uniform_mix / k + (1.0 - self.uniform_mix) * rates / rates.sum()
        return (p / p.sum()).tolist()
