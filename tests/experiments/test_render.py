"""Rendered doc blocks: filled from results/*.json, and the committed docs agree with them."""

import json
from pathlib import Path

import pytest

from paperwrap.experiments.render import DOCS, render_text

REPO = Path(__file__).resolve().parents[2]


def _table1(tmp_path: Path, seeds: str) -> Path:
    c = {"runs": 40, "success": 38, "tears": 0, "wrinkles": 2, "no_crease": 0, "not_reached": 0}
    p = {"initial": {"p": 0.0001}, "best_fixed": {"p": 0.5}}
    table = {"seeds": seeds, "runs_per_subtask": 10, "initial": {"FT": c}, "trained": {"FT": c},
             "best_fixed": {"FT": c}, "paired": {"FT": p}}  # fmt: skip
    (tmp_path / "table1.json").write_text(
        json.dumps({"table": table, "commit": "abc1234", "time": "t", "stale": False})
    )
    return tmp_path


def test_blocks_are_filled_from_the_results(tmp_path):
    text = "a\n<!-- results:test_reading -->\nold 12/40\n<!-- /results:test_reading -->\nb\n"
    assert "No test reading yet" in render_text(text, tmp_path)
    out = render_text(text, _table1(tmp_path, "test"))
    assert "38/40 [0.83, 0.99]" in out and "old 12/40" not in out
    assert out.startswith("a\n") and out.endswith("<!-- /results:test_reading -->\nb\n")
    # A validation-range table is not a test reading.
    assert "No test reading yet" in render_text(text, _table1(tmp_path, "validation"))


def test_unknown_block_is_an_error(tmp_path):
    with pytest.raises(KeyError, match="no renderer"):
        render_text("<!-- results:nope -->\n<!-- /results:nope -->", tmp_path)


def test_committed_docs_agree_with_committed_results():
    """Every rendered block of README.md and docs equals what results/*.json give."""
    blocks = 0
    for name in DOCS:
        text = (REPO / name).read_text()
        blocks += text.count("<!-- results:")
        assert render_text(text, REPO / "results") == text, (
            f"{name} disagrees with results/*.json: run `paperwrap render-docs`"
        )
    assert blocks >= 2  # the README's test reading and docs/reproduce.md's freeze
