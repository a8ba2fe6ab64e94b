"""`paperwrap reproduce`: refusals before anything runs, stale policies, the JSON line."""

from pathlib import Path

import pytest
import torch

from paperwrap.experiments.reproduce import Options, ReproduceError, final_line, reproduce
from paperwrap.experiments.tables import StalePolicy, check_policy, counts
from paperwrap.rl.evaluate import default_policy_dir


def test_a_dry_run_never_reads_the_test_range(tmp_path):
    with pytest.raises(ReproduceError, match="never reads the test range"):
        reproduce(Options(allow_stale=True, seeds="test", out=tmp_path))


def test_unknown_table_and_range_are_refused(tmp_path):
    with pytest.raises(ReproduceError, match="unknown table 9"):
        reproduce(Options(seeds="validation", tables=("1", "9"), out=tmp_path))
    with pytest.raises(ValueError, match="unknown seed range"):
        reproduce(Options(seeds="nope", out=tmp_path))


def test_test_range_on_a_dirty_tree_is_refused(tmp_path, monkeypatch):
    from paperwrap.rl import seeds

    def dirty(repo=None):
        raise seeds.DirtyTree("the test range is read only on committed code; uncommitted: x")

    monkeypatch.setattr(seeds, "require_clean_tree", dirty)
    with pytest.raises(ReproduceError, match="committed code"):
        reproduce(Options(seeds="test", out=tmp_path))


def _stale_copy(tmp_path: Path) -> Path:
    src = default_policy_dir() / "CT2-stage1" / "policy.pt"
    state = torch.load(src, map_location="cpu", weights_only=False)
    state["meta"]["stale"] = {"since": "2026-12-22 abc", "why": "crease model: physics hash "
                              "changed", "retrain": "python scripts/train_policies.py --phases "
                              "CT2"}  # fmt: skip
    dest = tmp_path / "CT2-stage1" / "policy.pt"
    dest.parent.mkdir(parents=True)
    torch.save(state, dest)
    return dest


def test_stale_policy_is_refused_with_reason_and_command(tmp_path):
    path = _stale_copy(tmp_path)
    with pytest.raises(StalePolicy, match=r"crease model.*train_policies\.py --phases CT2"):
        check_policy(path, allow_stale=False)
    info = check_policy(path, allow_stale=True)
    assert "crease model" in info["stale"] and len(info["sha256"]) == 16
    # The whole reproduction stops on it before computing anything.
    with pytest.raises(StalePolicy, match="--allow-stale"):
        reproduce(Options(seeds="validation", policy_dir=tmp_path, out=tmp_path / "out"))


def _summary() -> dict:
    c = counts(["success", "tear", "success", "wrinkle"])
    per = {s: {"FT": dict(c)} for s in ("initial", "trained", "best_fixed")}
    t1 = {**per, "mean_f_idl": {s: {"FT": 2.0} for s in per},
          "paired": {"FT": {"initial": {"p": 0.5}, "best_fixed": {"p": 1.0}}}}  # fmt: skip
    return {
        "seeds": "validation",
        "stale": True,
        "tables": {
            "table1": {"table": t1},
            "table1_random_boxes": {"unavailable": "not asked for (--tables)"},
            "table2": {"table": {"thin": t1}},
            "table3": {"table": {"table3": {"default": {"FT": 1.0, "CT1": 1.0, "CT2": 1.0}}}},
            "table4": {"table": {v: {"FT": c} for v in ("il_rl", "rl_only", "position_only")}},
        },
        "wrap": {"available": False, "success_rate": None, "reason": "no wrap command"},
        "report": "r/report.md",
    }


def test_final_line_has_the_issue_shape():
    out = final_line(_summary())
    assert set(out) >= {"table1", "table1_random_boxes", "table2", "table3", "table4",
                        "paired_p", "wrap", "report"}  # fmt: skip
    assert out["table1"]["trained"]["FT"] == {
        "runs": 4,
        "success": 2,
        "tears": 1,
        "wrinkles": 1,
        "no_crease": 0,
        "not_reached": 0,
    }
    assert out["table2"]["thin"]["trained"]["FT"]["mean_f_idl"] == 2.0
    assert out["table4"]["rl_only"]["FT-1"]["success"] == 2
    assert out["paired_p"] == {"FT": {"initial": 0.5, "best_fixed": 1.0}}
    assert out["wrap"] == {"success_rate": None, "reason": "no wrap command"}
    assert out["stale"] == "stale policies: not a result"
