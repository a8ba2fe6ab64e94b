"""Wilson intervals and the exact McNemar test against values computed by hand."""

import math

import pytest

from paperwrap.experiments.stats import mcnemar_exact, paired, rate, wilson


def test_mcnemar_by_hand():
    # b = 5, c = 0: 2 · C(5,0) / 2^5 = 2/32.
    assert mcnemar_exact(5, 0) == pytest.approx(0.0625)
    assert mcnemar_exact(0, 5) == pytest.approx(0.0625)
    # b = 6, c = 1: 2 · (C(7,0) + C(7,1)) / 2^7 = 16/128.
    assert mcnemar_exact(6, 1) == pytest.approx(0.125)
    # b = 10, c = 2: 2 · (1 + 12 + 66) / 4096 = 158/4096.
    assert mcnemar_exact(10, 2) == pytest.approx(158 / 4096)
    # Balanced discordance: the tail is more than half, the p-value is capped at 1.
    assert mcnemar_exact(3, 3) == 1.0
    assert mcnemar_exact(0, 0) == 1.0
    # b = 6, c = 0 is the smallest all-one-way count below 0.05: 2/64.
    assert mcnemar_exact(6, 0) == pytest.approx(0.03125)


def test_mcnemar_refuses_negative_counts():
    with pytest.raises(ValueError, match="non-negative"):
        mcnemar_exact(-1, 2)


def test_paired_counts_only_discordant_seeds():
    first = [True, True, True, False, True, False]
    second = [True, False, False, False, True, True]
    p = paired(first, second)
    assert (p.runs, p.first, p.second, p.b, p.c) == (6, 4, 3, 2, 1)
    # b = 2, c = 1: 2 · (1 + 3) / 8 = 1.
    assert p.p == 1.0
    # All agree: nothing to test.
    assert paired([True, False], [True, False]).p == 1.0
    with pytest.raises(ValueError, match="same seeds"):
        paired([True], [True, False])


def test_wilson_by_hand():
    # k = 8, n = 10, z = 1.96: centre (0.8 + 0.19208) / 1.38416, half-width
    # 1.96 · sqrt(0.016 + 0.009604) / 1.38416.
    lo, hi = wilson(8, 10)
    z = 1.96
    centre = (0.8 + z * z / 20) / (1 + z * z / 10)
    half = z * math.sqrt(0.8 * 0.2 / 10 + z * z / 400) / (1 + z * z / 10)
    assert (lo, hi) == pytest.approx((centre - half, centre + half))
    assert (lo, hi) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    # 40 of 40 is not certainty: the interval reaches down to about 0.912.
    assert wilson(40, 40) == pytest.approx((0.9124, 1.0), abs=1e-4)
    assert wilson(0, 0) == (0.0, 1.0)


def test_rate_carries_its_interval():
    r = rate(38, 40)
    assert r["k"] == 38 and r["n"] == 40 and r["rate"] == pytest.approx(0.95)
    assert r["lo"] < 0.95 < r["hi"]
