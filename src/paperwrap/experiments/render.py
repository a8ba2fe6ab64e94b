"""Numbers in the README and docs, rendered from the committed results/*.json.

A markdown file marks a block as

    <!-- results:NAME -->
    ...rendered text...
    <!-- /results:NAME -->

and ``render_text`` replaces what lies between the markers with ``RENDERERS[NAME](results)``.
`paperwrap render-docs` rewrites the files (``DOCS``); tests/experiments/test_render.py
re-renders them and fails when a committed file differs from what its results give, so a
number typed by hand, or a result changed without its doc, is caught.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

from paperwrap.experiments.stats import wilson

__all__ = ["DOCS", "RENDERERS", "render_file", "render_text"]

#: The files with rendered blocks, relative to the repository root.
DOCS = ("README.md", "docs/reproduce.md")
_BLOCK = re.compile(r"(<!-- results:([a-z0-9_]+) -->\n)(.*?)(<!-- /results:\2 -->)", re.S)


def _load(results: Path, name: str) -> dict | None:
    path = results / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


def _test_reading(results: Path) -> str:
    """Table I of the first test reading (results/table1.json read on the test range)."""
    data = _load(results, "table1")
    if data is None or data.get("stale") or data["table"].get("seeds") != "test":
        return "No test reading yet: `paperwrap reproduce` after the freeze writes it here.\n"
    t = data["table"]
    lines = [
        f"Table I on the test range (commit {data['commit']}, {data['time']}; "
        f"{t['runs_per_subtask']} runs a subtask):",
        "",
        "| phase | initial | trained | best_fixed | p (vs initial / best_fixed) |",
        "|---|---|---|---|---|",
    ]
    for ph in t["trained"]:
        cells = []
        for s in ("initial", "trained", "best_fixed"):
            c = t[s][ph]
            lo, hi = wilson(c["success"], c["runs"])
            cells.append(f"{c['success']}/{c['runs']} [{lo:.2f}, {hi:.2f}]")
        p = t["paired"][ph]
        lines.append(
            f"| {ph} | {' | '.join(cells)} | {p['initial']['p']:.3g} / {p['best_fixed']['p']:.3g} |"
        )
    return "\n".join(lines) + "\n"


def _freeze(results: Path) -> str:
    """The frozen seed ranges and held-out bands (results/freeze.json)."""
    data = _load(results, "freeze")
    if data is None:
        return "No freeze yet: `paperwrap freeze` writes results/freeze.json.\n"
    s = data["seeds"]
    h = data["table3"]
    return (
        f"- seed ranges: training below {s['train_max']:,}; selection from "
        f"{s['selection']:,}; validation from {s['validation']:,}; test from {s['test']:,}\n"
        f"- Table III held-out bands: the outer {h['held_out_fraction'][0]:.0%}–"
        f"{h['held_out_fraction'][1]:.0%} of each range, test boxes ≥ "
        f"{100 * h['margin_m']:.0f} cm from every training box\n"
        f"- committed policies frozen: {len(data['recipes'])}\n"
    )


RENDERERS: dict[str, Callable[[Path], str]] = {
    "test_reading": _test_reading,
    "freeze": _freeze,
}


def render_text(text: str, results: Path) -> str:
    def fill(m: re.Match) -> str:
        name = m.group(2)
        if name not in RENDERERS:
            raise KeyError(f"no renderer for results block '{name}': use {', '.join(RENDERERS)}")
        return m.group(1) + RENDERERS[name](results) + m.group(4)

    return _BLOCK.sub(fill, text)


def render_file(path: Path, results: Path, write: bool = True) -> bool:
    """Re-render ``path``'s blocks; returns whether its text changed."""
    old = Path(path).read_text()
    new = render_text(old, results)
    if write and new != old:
        Path(path).write_text(new)
    return new != old
