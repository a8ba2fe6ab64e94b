"""The wrap's subtasks on one persistent sheet, run with the scripted expert.

Each subtask of the plan (task/plan.py) is simulated on its region of the whole sheet
(sim/wrap_region.py), starting from the state its predecessors left; the region's end goes back
into the whole sheet's state, which the next subtask starts from. The turntable presents the
worked side: the scene's box frame is the plan's box frame at the subtask's turntable angle,
turned a half turn more for the second side of a pair (+y side, +x end) so that the scripted
motions (sim/scripted.py, written for the box's −y side) work on it. The box is symmetric under
that half turn, so the physical box is the same; the sheet's state is kept in the box frame at
turntable 0 and mapped to the world at each subtask's angle.

So far the long sides: FT-1 → CT1-1 → CT1-2 → FT-2 → CT1-3 → CT1-4 (`LONG_SIDE_IDS`). The ends
(CT1-5..8, CT2, FT-3/4) need the tube's end geometry first (docs/notes/2026-12-22-whole-sheet.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from paperwrap.config import CellConfig
from paperwrap.sim.cell import PaperCell
from paperwrap.sim.scene import EDGE_INSET, PatchGeometry
from paperwrap.sim.scripted import ScriptedParams, run_scripted
from paperwrap.sim.wrap_region import RegionScene, RegionSpec, top_layer_colliders
from paperwrap.sim.wrap_sheet import WrapSheet, WrapSheetState
from paperwrap.task.plan import Subtask, WrapPlan

__all__ = [
    "LONG_SIDE_IDS",
    "SubtaskRecord",
    "json_safe",
    "on_its_mesh",
    "region_spec",
    "run_sequence",
    "run_subtask",
    "sheet_for_state",
    "subtask_region",
    "working_config",
]

LONG_SIDE_IDS = ("FT-1", "CT1-1", "CT1-2", "FT-2", "CT1-3", "CT1-4")
# A long flap's region reaches this far past its bottom-edge line [m]: under the box those rows
# are clamped anyway, beside it they are the end flaps, which the flap's ends (beyond the box)
# pull on when they fold up. Held at the flap's own edge, FT-1's fold angle read 6.1° off the
# whole sheet's; 5 cm in, 0.9° (docs/notes/2026-12-22-whole-sheet.md).
REGION_REACH = 0.05
_SECOND = ("+y side", "+x end")


@dataclass(frozen=True)
class SubtaskRecord:
    """What one subtask left on the sheet, read off the simulation as paper_state does."""

    id: str
    kind: str
    # "tear", "wrinkle", then "crease" / "no crease" (press), "fold held" / "fold lost" (fold)
    outcome: str
    torn: bool
    wrinkled: bool
    wrinkle_dihedral_rms_deg: float
    crease_formed: bool
    fold_angle_deg: float  # at the subtask's fold line, at its end
    retained_fold_deg: float  # what stays there when the sheet is released (springback)
    flap_on_top: float  # fold: fraction of the free edge (along the box) over the top face
    edge_lift_mm: float  # the flap's free edge above the top face (springback), mean
    standoff_rms_mm: float  # the face rows' RMS stand-off from their face (paper_state)
    peak_tear_ratio: float
    wall_s: float
    physics_steps: int
    ms_per_step: float
    n_free: int  # free vertices in the scene
    n_held: int
    colliders: int  # layers standing in as static boxes
    self_collide: bool  # the region holds the earlier flap and the sheet collides with itself
    layer_gap_mm: float  # lowest clearance of this flap over the earlier layer (nan: none)

    def as_dict(self) -> dict:
        return asdict(self)


def _wrap_angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def _press_edge(sub: Subtask) -> str:
    if sub.face == "top":
        return "top"
    if np.allclose(sub.edge[:, 2], 0.0):
        return "bottom"
    return "vertical"


def _at_an_end(sub: Subtask) -> bool:
    return sub.side in ("-x end", "+x end")


def working_config(cfg: CellConfig, sub: Subtask) -> CellConfig:
    """The cell the scripted motions of ``sub`` run in: the box at the subtask's turntable angle
    (a half turn more for the second side of a pair) and the press's edge."""
    if _at_an_end(sub):
        # The scenes see an end as the −y face of a box of size (W, L, H) (CellConfig
        # .scene_box): a quarter turn of the box frame puts the worked end there, and the
        # scene's −x end of that face on the worked vertical edge (CT1-6, CT1-8).
        extra = -math.pi / 2 if sub.side == "-x end" else math.pi / 2
        presented = "end"
    else:
        extra = math.pi if sub.side in _SECOND else 0.0
        presented = "long_side"
    box = cfg.box.model_copy(update={"yaw": _wrap_angle(cfg.box.yaw + sub.turntable_yaw + extra)})
    update: dict = {"box": box, "presented": presented}
    if sub.kind == "press":
        update["press_edge"] = _press_edge(sub)
        if presented == "end" and update["press_edge"] == "vertical":
            # The scene's −x end of the presented end face is the worked edge when the edge's
            # box x and y differ in sign (CT1-6, CT1-8); else its mirror image, the +x end.
            x, y = sub.edge[0][0], sub.edge[0][1]
            update["press_end"] = "-x" if x * y < 0 else "+x"
    return cfg.model_copy(update=update)


def region_spec(
    sheet: WrapSheet, sub: Subtask, *, whole: bool = False, layers: bool = True
) -> RegionSpec:
    """The region ``sub`` is simulated on and what it reads there (whole: the whole sheet).

    A long-side subtask works on its whole long flap: the plan's `paper_region` of a press is
    the strip the tool touches, but pressing the bulge flat moves the flap beyond it. The second
    side's region holds the first side's flap too (``layers``), as a second layer the sheet
    collides with.
    """
    if _at_an_end(sub):
        return _end_region_spec(sheet, sub, whole=whole)
    _L, W, H = sheet.box_size
    sx, sy = sheet.size
    e, f, r = sheet.end, sheet.flap, sheet.radius
    span = (e + EDGE_INSET, sx - e - EDGE_INSET)
    top = ((0.0, f - H), np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, H + r]))
    side = ((f - H, f), np.array([0.0, -1.0, 0.0]), np.array([0.0, -W / 2 - r, H / 2]))
    grasp = None
    if sub.kind == "fold":
        fold_v, (face_v, n, p), grasp = f - H, top, (sx / 2, 0.0)
    elif _press_edge(sub) == "bottom":
        fold_v, (face_v, n, p) = f, side
    else:
        fold_v, (face_v, n, p) = f - H, top
    reach = min(REGION_REACH, sy / 2 - f)
    bounds = (0.0, sx, 0.0, sy) if whole else (0.0, sx, 0.0, f + reach)
    extra: tuple[tuple[float, float], ...] = ()
    if sub.side in _SECOND:  # the half turn: (u, v) → (sx − u, sy − v), box (x, y) → (−x, −y)
        Q = np.diag([-1.0, -1.0, 1.0])
        if not whole:
            bounds = (0.0, sx, sy - f - reach, sy)
            # The second flap lands on the first: that flap is simulated too, and the sheet
            # collides with itself (else the second would pass through it).
            extra = ((0.0, f + reach),) if layers else ()
        fold_v = sy - fold_v
        span = (sx - span[1], sx - span[0])
        face_v = (sy - face_v[1], sy - face_v[0])
        n, p = Q @ n, Q @ p
        grasp = None if grasp is None else (sx - grasp[0], sy - grasp[1])
    return RegionSpec(
        bounds=bounds,
        kind=sub.kind,
        fold_v=fold_v,
        fold_angle=math.pi / 2,
        fold_span=span,
        face_v=face_v,
        face_normal=n,
        face_point=p,
        grasp_uv=grasp,
        extra_v=extra,
        self_collide=whole and layers and sub.side in _SECOND,
        tape_grasp=sub.kind == "fold",
    )


def _end_region_spec(sheet: WrapSheet, sub: Subtask, *, whole: bool) -> RegionSpec:
    """An end subtask's region: the end flap, both wings and their layers, colliding.

    So far the vertical-edge presses (CT1-5…8): the wing beyond the end face turned onto it
    about the vertical edge. The face read is the side triangle's middle: up to its apex (H/2
    from the edge, at mid-height) over the middle half of its height; the reads leave out the
    edge's own fold band, as everywhere.
    """
    if not sheet.ends:
        raise ValueError(
            f"{sub.id} folds the ends: its sheet must be the ends' mesh (WrapSheet.for_cell("
            "..., ends=True)), reached with sim/wrap_remesh.remesh_state after the long sides"
        )
    if sub.kind != "press" or _press_edge(sub) != "vertical":
        raise NotImplementedError(
            f"{sub.id} ({sub.kind} on the {sub.side}) does not run on the whole sheet yet: so "
            "far the vertical-edge presses CT1-5…8"
        )
    L, _W, H = sheet.box_size
    sx, sy = sheet.size
    e, f, r = sheet.end, sheet.flap, sheet.radius
    reach = REGION_REACH
    x, y = sub.edge[0][0], sub.edge[0][1]  # the vertical edge's place in the box frame
    u_edge = e if x < 0 else sx - e
    v_bottom = f if y < 0 else sy - f
    v_top = v_bottom - H if y < 0 else v_bottom + H
    v_lo, v_hi = min(v_bottom, v_top), max(v_bottom, v_top)
    apex, rows = 0.5 * H, 0.25 * H
    if x < 0:
        bounds = (0.0, e + reach, 0.0, sy)
        face = (u_edge - apex, u_edge, v_lo + rows, v_hi - rows)
    else:
        bounds = (sx - e - reach, sx, 0.0, sy)
        face = (u_edge, u_edge + apex, v_lo + rows, v_hi - rows)
    n = np.array([math.copysign(1.0, x), 0.0, 0.0])
    p = np.array([math.copysign(L / 2 + r, x), 0.0, H / 2])
    if whole:
        bounds = (0.0, sx, 0.0, sy)
    return RegionSpec(
        bounds=bounds,
        kind=sub.kind,
        fold_v=0.5 * (v_lo + v_hi),  # unused: the fold line is a u line
        fold_angle=math.pi / 2,
        fold_span=(v_lo, v_hi),
        face_v=(v_lo, v_hi),
        face_normal=n,
        face_point=p,
        self_collide=True,  # the wing turns over the end flap's layers and the ear forms
        fold_line=((u_edge, v_bottom), (u_edge, v_top)),
        face_region=face,
        tuck=True,
    )


def _free_edge(sheet: WrapSheet, spec: RegionSpec) -> np.ndarray:
    """The vertices of the flap's free edge (the sheet's edge row) within the box's length."""
    mesh = sheet.mesh
    edge_v = 0.0 if spec.fold_v < sheet.size[1] / 2 else sheet.size[1]
    row = np.flatnonzero(np.isclose(mesh.uv[:, 1], edge_v))
    lo, hi = spec.fold_span
    return row[(mesh.uv[row, 0] >= lo) & (mesh.uv[row, 0] <= hi)]


def _flap_on_top(sheet: WrapSheet, state: WrapSheetState, spec: RegionSpec) -> float:
    """Fraction of the flap's free edge, within the box's length, lying on the top face."""
    p = state.positions[_free_edge(sheet, spec)]
    _L, W, H = sheet.box_size
    # Over the top face (not fallen back past the edge); how high it springs is `edge_lift_mm`.
    on = (np.abs(p[:, 1]) <= W / 2) & (p[:, 2] > H - 1e-3)
    return float(on.mean())


def _edge_lift(sheet: WrapSheet, state: WrapSheetState, spec: RegionSpec) -> float:
    """Mean height [mm] of the folded flap's free edge (within the span) above the top face
    (a long side's; nan at the ends, whose free edges are not laid on the top)."""
    if spec.fold_line is not None:
        return float("nan")
    row = _free_edge(sheet, spec)
    H = sheet.box_size[2]
    return float(1e3 * np.mean(state.positions[row, 2] - H - sheet.radius))


def _layer_gap(cell: PaperCell, n_colliders: int) -> float:
    """Lowest clearance [mm] of the sheet's vertices over the collider layers' top surface,
    among the vertices above a layer's footprint (nan without a collider)."""
    if n_colliders == 0:
        return float("nan")
    gaps = []
    x = cell.data.flexvert_xpos
    for k in range(n_colliders):
        g = cell.model.geom(f"layer{k}").id
        R = cell.data.geom_xmat[g].reshape(3, 3)
        c = cell.data.geom_xpos[g]
        half = cell.model.geom_size[g]
        q = (x - c) @ R
        over = (np.abs(q[:, 0]) <= half[0]) & (np.abs(q[:, 1]) <= half[1])
        if over.any():
            gaps.append(float((q[over, 2] - half[2]).min()))
    return 1e3 * min(gaps) if gaps else float("nan")


def _layer_order_gap(sheet: WrapSheet, state: WrapSheetState, spec: RegionSpec) -> float:
    """Lowest height [mm] of the worked flap over the earlier flap where one lies over the
    other (box frame): for each worked-flap vertex over the top face, its height above the
    highest earlier-flap vertex within 10 mm of it across the face. Negative: it went through.
    nan where the flaps do not meet."""
    if not spec.extra_v:
        return float("nan")
    uv, p = sheet.mesh.uv, state.positions
    L, W, H = sheet.box_size
    _u0, _u1, v0, v1 = spec.bounds
    first = np.zeros(sheet.nvert, dtype=bool)
    for a, b in spec.extra_v:
        first |= (uv[:, 1] >= a - 1e-9) & (uv[:, 1] <= b + 1e-9)
    worked = (uv[:, 1] >= v0 - 1e-9) & (uv[:, 1] <= v1 + 1e-9)
    over = (np.abs(p[:, 0]) <= L / 2) & (np.abs(p[:, 1]) <= W / 2) & (p[:, 2] > H)
    a, b = p[worked & over], p[first & over]
    if len(a) == 0 or len(b) == 0:
        return float("nan")
    d = np.linalg.norm(a[:, None, :2] - b[None, :, :2], axis=2)
    near = d <= 0.01
    hit = near.any(axis=1)
    if not hit.any():
        return float("nan")
    top = np.where(near, b[None, :, 2], -np.inf).max(axis=1)
    return float(1e3 * (a[hit, 2] - top[hit]).min())


def subtask_region(
    cfg: CellConfig,
    sheet: WrapSheet,
    state: WrapSheetState,
    sub: Subtask,
    *,
    whole: bool = False,
    layers: str = "collide",
) -> tuple[RegionScene, PatchGeometry]:
    """The region ``sub`` works on and its scene's sheet from ``state``, the box frame at the
    subtask's turntable angle (``whole``, ``layers``: as `run_subtask`)."""
    sheet.check_state(state)
    if layers not in ("collide", "slab", "none"):
        raise ValueError(f"layers must be 'collide', 'slab' or 'none', got {layers!r}")
    region = RegionScene(sheet, region_spec(sheet, sub, whole=whole, layers=layers == "collide"))
    centre = cfg.box.centre
    yaw = cfg.box.yaw + sub.turntable_yaw  # the box frame's yaw (the sheet's, turntable at 0)
    slab = layers == "slab"
    colliders = top_layer_colliders(sheet, state, region, centre, yaw) if slab else ()
    return region, region.patch(state, centre, yaw, colliders=colliders)


def run_subtask(
    cfg: CellConfig,
    sheet: WrapSheet,
    state: WrapSheetState,
    sub: Subtask,
    *,
    params: ScriptedParams | None = None,
    seed: int = 0,
    whole: bool = False,
    layers: str = "collide",
) -> tuple[WrapSheetState, SubtaskRecord]:
    """Run ``sub`` with the scripted expert from ``state``; the sheet after it and its record.

    ``whole``: simulate the whole sheet (every vertex not under the box free) instead of the
    region. ``layers``: how the second flap meets the first: "collide" simulates the first flap
    too, the sheet colliding with itself; "slab" stands the part of the sheet outside the region
    lying on the top face in as one static box (cheap, right only while that layer lies flat);
    "none" lets it pass through.
    """
    wcfg = working_config(cfg, sub)
    region, patch = subtask_region(cfg, sheet, state, sub, whole=whole, layers=layers)
    spec, colliders = region.spec, patch.colliders
    centre = cfg.box.centre
    yaw = cfg.box.yaw + sub.turntable_yaw
    t0 = time.perf_counter()
    cell = PaperCell(wcfg, sub.kind, patch=patch)
    try:
        start = region.start_sheet(cell, state)
        res = run_scripted(cell, params, seed=seed, sheet=start)
        settle = round(wcfg.physics.settle_time / wcfg.physics.timestep)
        steps = cell.steps + settle
        wall = time.perf_counter() - t0
        last = res.paper[-1]
        crease, frac = cell.monitor.crease_formed(cell.data)
        angle = cell.monitor.fold_angle(cell.data.flexvert_xpos)
        gap = _layer_gap(cell, len(colliders))
        new = region.write_back(state, cell, centre, yaw, sub.id)
        if spec.extra_v:
            gap = _layer_order_gap(sheet, new, spec)
    finally:
        cell.close()
    on_top = _flap_on_top(sheet, new, spec) if sub.kind == "fold" else float("nan")
    if new.torn:
        outcome = "tear"
    elif last.wrinkled:
        outcome = "wrinkle"
    elif sub.kind == "fold":
        outcome = "fold held" if on_top >= 0.9 else "fold lost"
    else:
        outcome = "crease" if crease else "no crease"
    rec = SubtaskRecord(
        id=sub.id,
        kind=sub.kind,
        outcome=outcome,
        torn=new.torn,
        wrinkled=last.wrinkled,
        wrinkle_dihedral_rms_deg=last.wrinkle_dihedral_rms_deg,
        crease_formed=crease,
        fold_angle_deg=math.degrees(angle),
        retained_fold_deg=math.degrees(frac * spec.fold_angle),
        flap_on_top=on_top,
        edge_lift_mm=_edge_lift(sheet, new, spec),
        standoff_rms_mm=1e3 * last.wrinkle_standoff_rms_m,
        peak_tear_ratio=max(p.tear_ratio for p in res.paper),
        wall_s=wall,
        physics_steps=steps,
        ms_per_step=1e3 * wall / max(steps, 1),
        n_free=int((~patch.pinned & ~patch.held).sum()),
        n_held=int(patch.held.sum()),
        colliders=len(colliders),
        self_collide=bool(spec.extra_v) or spec.self_collide,
        layer_gap_mm=gap,
    )
    return new, rec


def run_sequence(
    cfg: CellConfig,
    plan: WrapPlan,
    ids: tuple[str, ...] = LONG_SIDE_IDS,
    *,
    params: ScriptedParams | None = None,
    seed: int = 0,
    state: WrapSheetState | None = None,
    layers: str = "collide",
    on_record=None,
    on_remesh=None,
) -> tuple[WrapSheetState, list[SubtaskRecord]]:
    """Run the subtasks ``ids`` in plan order on one persistent sheet (flat at the start, or
    ``state`` on either mesh). Before the first end subtask the sheet moves onto the ends' mesh
    (sim/wrap_remesh.py; ``on_remesh`` gets its report); `sheet_for_state` finds the sheet of
    the state it returns."""
    sheet = WrapSheet.for_cell(cfg) if state is None else sheet_for_state(cfg, state)
    state = sheet.initial_state() if state is None else state
    order = [s.id for s in plan]
    unknown = [i for i in ids if i not in order]
    if unknown:
        raise ValueError(f"unknown subtask ids {unknown}: the plan has {order}")
    records = []
    for k, sid in enumerate(sorted(ids, key=order.index)):
        sub = plan.by_id(sid)
        sheet, state, report = on_its_mesh(cfg, sheet, state, sub)
        if report is not None and on_remesh is not None:
            on_remesh(report)
        state, rec = run_subtask(
            cfg, sheet, state, sub, params=params, seed=seed + k, layers=layers
        )
        records.append(rec)
        if on_record is not None:
            on_record(rec)
    return state, records


def on_its_mesh(cfg: CellConfig, sheet: WrapSheet, state: WrapSheetState, sub: Subtask) -> tuple:
    """(sheet, state, remesh report or None) for ``sub``: an end subtask on the long sides'
    mesh moves the state onto the ends' mesh (sim/wrap_remesh.py); otherwise as given."""
    if not _at_an_end(sub) or sheet.ends:
        return sheet, state, None
    from paperwrap.sim.wrap_remesh import remesh_state

    ends = WrapSheet.for_cell(cfg, sheet.size, ends=True)
    moved, report = remesh_state(state, sheet, ends, cfg.paper)
    return ends, moved, report


def sheet_for_state(cfg: CellConfig, state: WrapSheetState) -> WrapSheet:
    """The whole sheet of ``cfg`` (the long sides' mesh or the ends') that ``state`` is on."""
    for ends in (False, True):
        sheet = WrapSheet.for_cell(cfg, ends=ends)
        if sheet.digest == state.mesh_digest:
            sheet.check_state(state)
            return sheet
    raise ValueError(
        f"the sheet state (mesh {state.mesh_digest}) is on neither mesh of this cell's sheet: "
        "it was made for another box, sheet or mesh"
    )


def json_safe(x: object) -> object:
    """``x`` with every NaN replaced by None (nested dicts and lists), so it prints as JSON."""
    if isinstance(x, float) and math.isnan(x):
        return None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, list):
        return [json_safe(v) for v in x]
    return x
