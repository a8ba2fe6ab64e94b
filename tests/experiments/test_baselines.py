"""best_fixed's search: the grid, the action layout and successive halving."""

import itertools

import pytest

from paperwrap.experiments.baselines import GRID, Candidate, action_of, grid, search_best_fixed


def test_grid_spans_f_r_force_gain_and_position_gain():
    full = grid("FT")
    assert len(full) == len(GRID["f_r"]) * len(GRID["kf"]) * len(GRID["kp"])
    assert {c.kp for c in full} == set(GRID["kp"])  # position-gain scale is searched too
    assert {c.f_r for c in grid("CT2")} == {0.0}  # the pinch has no force axis
    small = grid("FT", 0.1)
    assert 1 <= len(small) < len(full)
    # Thinning keeps both ends of the f_r axis.
    assert min(c.f_r for c in small) == 0.0 and max(c.f_r for c in small) == 15.0


def test_action_layout():
    a = action_of(Candidate(f_r=12.5, kf=0.0, kp=0.25), "FT", f_max=25.0)
    assert a[:6] == [0.25] * 6 and a[6:12] == [0.0] * 6 and a[12] == pytest.approx(0.0)
    assert action_of(Candidate(0.0, 1.0, -1.0), "CT2", 25.0)[12] == -1.0


def _counts(success, runs, tears=0):
    return {"runs": runs, "success": success, "tears": tears, "wrinkles": 0}


def test_successive_halving_finds_the_best_and_accumulates():
    cands = grid("FT")
    best = Candidate(2.0, 0.0, 0.25)
    calls = []

    def evaluate(alive, rnd, runs):
        calls.append((len(alive), rnd, runs))
        return {c: _counts(runs if c == best else (runs // 2), runs) for c in alive}

    res = search_best_fixed(cands, evaluate, max_rounds=4)
    assert Candidate(**res["best"]) == best
    assert calls[0] == (len(cands), 0, 1)
    assert all(n2 < n1 for (n1, *_), (n2, *_) in itertools.pairwise(calls))
    assert [r for _, _, r in calls] == [1, 2, 4, 8][: len(calls)]
    assert res["counts"]["runs"] == sum(r for _, _, r in calls)  # counts accumulate


def test_ties_go_to_the_milder_setting_and_tears_count():
    a, b, c = Candidate(8.0, 0.0, 0.25), Candidate(1.0, 0.0, 0.25), Candidate(0.5, 0.0, 0.25)
    counts = {a: _counts(3, 4), b: _counts(3, 4), c: _counts(3, 4, tears=1)}
    res = search_best_fixed([a, b, c], lambda alive, r, n: {x: counts[x] for x in alive})
    assert Candidate(**res["best"]) == b  # c tore; a and b tie, b has the smaller f_r


def test_no_candidates_is_an_error():
    with pytest.raises(ValueError, match="no candidates"):
        search_best_fixed([], lambda *a: {})


def test_search_stops_when_one_candidate_is_left():
    cands = grid("FT", 0.1)  # three candidates: one survives the first round
    calls = []

    def evaluate(alive, rnd, runs):
        calls.append(len(alive))
        return {c: _counts(int(c.f_r == 2.0), runs) for c in alive}

    res = search_best_fixed(cands, evaluate)
    assert calls == [len(cands)] and len(res["rounds"]) == 1
