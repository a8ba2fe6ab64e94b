"""The one-line notice `paperwrap demo` (make run) prints about stale committed policies."""

from __future__ import annotations

import shutil

import torch

from paperwrap.rl import evaluate
from paperwrap.rl.evaluate import committed_stale_summary


def _copy_policy(tmp_path, stale: dict | None):
    src = next(evaluate.default_policy_dir().rglob("policy.pt"))
    dest = tmp_path / "FT-stage1" / "policy.pt"
    dest.parent.mkdir(parents=True)
    shutil.copy(src, dest)
    state = torch.load(dest, map_location="cpu", weights_only=False)
    state["meta"].pop("stale", None)
    if stale:
        state["meta"]["stale"] = stale
    torch.save(state, dest)


def test_no_notice_when_every_policy_is_current(tmp_path, monkeypatch):
    _copy_policy(tmp_path, None)
    monkeypatch.setattr(evaluate, "default_policy_dir", lambda: tmp_path)
    assert committed_stale_summary() is None


def test_the_notice_names_the_count_the_reason_and_the_retrain_command(tmp_path, monkeypatch):
    stale = {"since": "abc1234", "why": "crease by pressing", "retrain": "x", "changed": "env"}
    _copy_policy(tmp_path, stale)
    monkeypatch.setattr(evaluate, "default_policy_dir", lambda: tmp_path)
    line = committed_stale_summary()
    assert "1 of 1" in line and "crease by pressing" in line
    assert "scripts/train_policies.py --resume" in line
