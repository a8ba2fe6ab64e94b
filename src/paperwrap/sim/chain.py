"""Subtasks chain: a subtask starts from the sheet its predecessor left (plastic state included).

The default start of a subtask with a predecessor in the cell's scenes is what running the
predecessor with the scripted expert leaves: CT1 (press) presses the flap that FT (fold) folded.
Computed once and cached on disk, keyed by everything that decides it: the cell configuration,
the scripted parameters and the source of the physics code, so it is rebuilt when the physics or
the plan changes.
"""

from __future__ import annotations

import hashlib
import os
from importlib import resources
from pathlib import Path

import numpy as np

from paperwrap.config import CellConfig
from paperwrap.sim.cell import PaperCell, SheetState
from paperwrap.sim.scripted import ScriptedParams, run_scripted

__all__ = ["PREDECESSOR", "cache_dir", "chained_sheet"]

# The scene whose end state a scene starts from (scenes that share one mesh).
PREDECESSOR = {"press": "fold"}
_CODE_FILES = (
    "builder.py", "scene.py", "mesh.py", "cell.py", "scripted.py", "paper_state.py", "crease.py",
    "contacts.py", "membrane.py",
)  # fmt: skip


def cache_dir() -> Path:
    """Where chained start states are kept: $PAPERWRAP_CACHE or ~/.cache/paperwrap/chain."""
    root = os.environ.get("PAPERWRAP_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "paperwrap" / "chain"


def _code_digest() -> str:
    h = hashlib.sha256()
    pkg = resources.files("paperwrap.sim")
    for name in _CODE_FILES:
        h.update(pkg.joinpath(name).read_bytes())
    h.update(resources.files("paperwrap.data").joinpath("calibration.json").read_bytes())
    return h.hexdigest()


def _key(cfg: CellConfig, kind: str, params: ScriptedParams, seed: int) -> str:
    from paperwrap.sim.crease import crease_constants, crease_model

    # The crease model is chosen by the environment ($PAPERWRAP_CREASE and its scales), not
    # the config: a sheet chained under one model is not the other's.
    physics = repr((crease_model(), crease_constants()))
    h = hashlib.sha256()
    for part in (cfg.model_dump_json(), kind, repr(params), str(seed), _code_digest(), physics):
        h.update(part.encode())
    return h.hexdigest()[:24]


def chained_sheet(
    cfg: CellConfig,
    kind: str,
    params: ScriptedParams | None = None,
    *,
    seed: int = 0,
    use_cache: bool = True,
) -> SheetState | None:
    """The sheet ``kind`` starts from, or None when the scene has no predecessor."""
    pred = PREDECESSOR.get(kind)
    if pred is None or (kind == "press" and cfg.press_edge != "top"):
        # Only the top-edge press shares the fold's mesh; the bottom-edge and vertical-edge
        # presses start from their scene's layout of the sheet the fold left.
        return None
    params = params or ScriptedParams()
    path = cache_dir() / f"{pred}-to-{kind}-{_key(cfg, pred, params, seed)}.npz"
    if use_cache and path.is_file():
        try:
            with np.load(path) as f:
                return SheetState(
                    positions=f["positions"],
                    plastic=f["plastic"],
                    torn=bool(f["torn"]),
                    source=str(f["source"]),
                )
        except (OSError, KeyError, ValueError):
            path.unlink(missing_ok=True)  # a corrupt cache entry is rebuilt, not trusted
    cell = PaperCell(cfg, pred)
    run_scripted(cell, params, seed=seed)
    sheet = cell.sheet_state(source=f"scripted {pred} ({cfg.paper.name} paper, seed {seed})")
    cell.close()
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(
            tmp,
            positions=sheet.positions,
            plastic=sheet.plastic,
            torn=sheet.torn,
            source=sheet.source,
        )
        tmp.replace(path)  # atomic: an interrupted run never leaves a half-written entry
    return sheet
