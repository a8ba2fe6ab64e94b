"""The statistics of the reproduction: Wilson 95 % intervals and the exact McNemar test.

Every rate in the report carries a Wilson score interval (the same one `rl eval` prints,
paperwrap.rl.evaluate.wilson). Every trained-vs-baseline comparison is *paired*: both settings
ran the same seeds (same subtask, box pose, material draw), so the test counts only the seeds on
which the two disagree. With b = seeds where the first setting succeeded and the second did not,
and c the reverse, the exact McNemar test is the two-sided binomial test of b against
Binomial(b + c, 1/2):

    p = min(1, 2 · Σ_{k ≤ min(b, c)} C(b + c, k) / 2^(b + c)),

and p = 1 when b + c = 0 (the settings never disagree). It needs no large-sample
approximation, which matters here: most comparisons rest on a handful of discordant seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from paperwrap.rl.evaluate import wilson

__all__ = ["Paired", "mcnemar_exact", "paired", "rate", "wilson"]


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value from the discordant counts ``b`` and ``c``."""
    if b < 0 or c < 0:
        raise ValueError(f"discordant counts must be non-negative, got {b} and {c}")
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, k) for k in range(min(b, c) + 1))
    return min(1.0, 2.0 * tail / 2**n)


@dataclass(frozen=True)
class Paired:
    """A paired comparison of two settings over the same seeds (success = True)."""

    runs: int
    first: int  # successes of the first setting
    second: int  # successes of the second
    b: int  # first succeeded, second did not
    c: int  # second succeeded, first did not
    p: float  # exact McNemar, two-sided

    def as_json(self) -> dict:
        return {
            "runs": self.runs,
            "first": self.first,
            "second": self.second,
            "b": self.b,
            "c": self.c,
            "p": self.p,
        }


def paired(first: Sequence[bool], second: Sequence[bool]) -> Paired:
    """The exact McNemar test of two settings' outcomes, seed by seed (same order, same length)."""
    if len(first) != len(second):
        raise ValueError(
            f"paired outcomes need the same seeds: {len(first)} against {len(second)} runs"
        )
    b = sum(1 for x, y in zip(first, second, strict=True) if x and not y)
    c = sum(1 for x, y in zip(first, second, strict=True) if y and not x)
    return Paired(
        runs=len(first),
        first=sum(map(bool, first)),
        second=sum(map(bool, second)),
        b=b,
        c=c,
        p=mcnemar_exact(b, c),
    )


def rate(k: int, n: int) -> dict:
    """{"k", "n", "rate", "lo", "hi"}: a count as a rate with its Wilson 95 % interval."""
    lo, hi = wilson(k, n)
    return {"k": k, "n": n, "rate": k / n if n else math.nan, "lo": lo, "hi": hi}
