"""Start states from the wrap: the whole sheet as the scripted expert's wrap leaves it before a
subtask, cached on disk, a few variants per subtask.

Training meets the states the wrap produces (issue 27, item 5): an environment with
``start="wrap"`` simulates its subtask's region of the whole sheet from one of these. They come
from the scripted expert, never from a learned policy, so training does not feed on itself.
Variant k > 0 runs the expert's folds with the gripper's lay-down shifted along the edge
(`ScriptedParams.lateral_offset`, drawn per variant within ±`LATERAL_SPREAD`), so that seeds
draw among sheets that differ as a hand's placement would; variant 0 is the expert itself.
Cached like the chained patch starts (sim/chain.py: $PAPERWRAP_CACHE), keyed by the cell
configuration, the variant, the physics code and the crease model, so a physics change rebuilds
them.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from paperwrap.config import CellConfig
from paperwrap.sim.chain import _code_digest, cache_dir
from paperwrap.sim.scripted import ScriptedParams
from paperwrap.sim.wrap_run import LONG_SIDE_IDS, run_subtask
from paperwrap.sim.wrap_sheet import WrapSheet, WrapSheetState
from paperwrap.task import make_plan

__all__ = [
    "LATERAL_SPREAD",
    "load_state",
    "read_state",
    "save_state",
    "variant_params",
    "wrap_start_state",
]

# m: how far a variant's folds lay the edge off the plan's middle, at most. The fold scene's
# own misalignment test uses 5 mm (ScriptedParams.lateral_offset); a hand lays a sheet within
# a few millimetres of where it means to (docs/envs.md, the sheet-placement draw).
LATERAL_SPREAD = 0.005
_WRAP_FILES = ("wrap_sheet.py", "wrap_region.py", "wrap_run.py", "wrap_starts.py")


def variant_params(variant: int) -> ScriptedParams:
    """The scripted expert of one variant (0: as it is)."""
    if variant < 0:
        raise ValueError(f"a start variant is a whole number ≥ 0, got {variant}")
    if variant == 0:
        return ScriptedParams()
    rng = np.random.default_rng([27, variant])
    return ScriptedParams(lateral_offset=float(rng.uniform(-LATERAL_SPREAD, LATERAL_SPREAD)))


def _key(cfg: CellConfig, sid: str, variant: int) -> str:
    from importlib import resources

    from paperwrap.sim.crease import crease_constants, crease_model

    h = hashlib.sha256()
    pkg = resources.files("paperwrap.sim")
    for part in (
        cfg.model_dump_json(), sid, str(variant), _code_digest(),
        repr((crease_model(), crease_constants())),
        *(pkg.joinpath(n).read_text() for n in _WRAP_FILES),
    ):  # fmt: skip
        h.update(part.encode())
    return h.hexdigest()[:24]


def save_state(path: Path, state: WrapSheetState) -> None:
    """Write a wrap state as .npz, atomically (what `load_state` reads back)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(
        tmp, positions=state.positions, edge_plastic=state.edge_plastic,
        elem_plastic=state.elem_plastic, torn=state.torn, mesh_digest=state.mesh_digest,
        taped=state.taped, history=np.array(state.history, dtype=str),
    )  # fmt: skip
    tmp.replace(path)  # atomic: an interrupted run never leaves half a file


def read_state(path: Path) -> WrapSheetState:
    """The state saved at ``path`` (any mesh); ValueError naming the file if it is not one."""
    try:
        with np.load(path) as f:
            return WrapSheetState(
                positions=f["positions"], edge_plastic=f["edge_plastic"],
                elem_plastic=f["elem_plastic"], torn=bool(f["torn"]),
                mesh_digest=str(f["mesh_digest"]), taped=f["taped"],
                history=tuple(str(x) for x in f["history"]),
            )  # fmt: skip
    except (OSError, KeyError, ValueError) as err:
        raise ValueError(f"{path} is not a saved sheet state ({err})") from err


def load_state(path: Path, sheet: WrapSheet) -> WrapSheetState | None:
    """The state at ``path`` if it is one of ``sheet``'s; a corrupt or foreign file is
    removed and None returned (a cache rebuilds it)."""
    try:
        return sheet.check_state(read_state(path))
    except ValueError:
        path.unlink(missing_ok=True)  # a corrupt or foreign entry is rebuilt, not trusted
        return None


def wrap_start_state(
    cfg: CellConfig, subtask: str, variant: int = 0, *, use_cache: bool = True
) -> tuple[WrapSheet, WrapSheetState]:
    """(sheet, state) the scripted wrap leaves before ``subtask`` (a long-side subtask)."""
    if subtask not in LONG_SIDE_IDS:
        raise ValueError(
            f"{subtask} has no start state from the wrap: only the long sides are on the whole "
            f"sheet yet ({', '.join(LONG_SIDE_IDS)}); use start 'chained' or 'scene' for it"
        )
    sheet = WrapSheet.for_cell(cfg)
    plan = make_plan(cfg)
    order = [s.id for s in plan if s.id in LONG_SIDE_IDS]
    before = order[: order.index(subtask)]
    params = variant_params(variant)
    state = sheet.initial_state()
    done: list[str] = []
    # Each prefix is its own cache entry, so the subtasks of one variant share the work.
    for k in range(len(before), 0, -1):
        path = cache_dir() / f"wrap-{before[k - 1]}-{_key(cfg, before[k - 1], variant)}.npz"
        if use_cache and path.is_file():
            got = load_state(path, sheet)
            if got is not None:
                state, done = got, before[:k]
                break
    for i in range(len(done), len(before)):
        sid = before[i]
        state, _ = run_subtask(cfg, sheet, state, plan.by_id(sid), params=params, seed=i)
        if use_cache:
            save_state(cache_dir() / f"wrap-{sid}-{_key(cfg, sid, variant)}.npz", state)
    return sheet, state
