"""Geometry of the paper patch that each kind of subtask works on.

Frames: the world z axis is up, the table top is z = 0. The box's near long face faces the robot
(its outward normal is the box's −y axis); `u` runs along that face's edges (box x axis), `v`
across them. Only the sheet that the robot works on is simulated: the part under the box is
clamped between box and table and carries no information, so its boundary row is pinned
(documented in docs/cell.md).

- fold  (FT):  the flap lies flat on the table, v = 0 at the box's bottom edge, v = flap length at
               the free edge, which the gripper holds. Fold lines at v = 0 and v = box height.
- press (CT1): the flap already folded up the side face and over the top edge onto the top face,
               its free edge held on the top face (by the fold that put it there). Fold line at
               the top edge (v = height).
- pinch (CT2): a standing mountain fold (two layers joined by a rounded ridge) rising from the
               top face; the gripper closes on the ridge without touching the box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from paperwrap.config import CellConfig
from paperwrap.sim.mesh import SheetMesh, fold_refined_mesh

__all__ = [
    "PINCH_FIN_HEIGHT",
    "PINCH_GAP",
    "PINCH_LENGTH",
    "PRESS_BULGE",
    "PRESS_TOUCHDOWN",
    "PatchGeometry",
    "PressFrame",
    "patch_geometry",
    "press_frame",
]

PINCH_FIN_HEIGHT = 0.035  # m, height of the standing fold above the top face
PINCH_GAP = 0.012  # m, initial distance between the fin's two layers
PINCH_LENGTH = 0.15  # m, length of the mountain fold along u
EDGE_INSET = 0.005  # m, patch ends short of the box ends
PRESS_BULGE = 0.02  # m, radius of the unpressed fold round the top edge at the start of CT1
PRESS_TOUCHDOWN = 0.04  # m, where the unpressed flap comes down onto the top face


@dataclass(frozen=True)
class PatchGeometry:
    """A scene's paper patch: mesh, initial world positions and the rows that matter."""

    kind: str
    mesh: SheetMesh
    positions: np.ndarray  # (nvert, 3) world positions at the start
    flat_positions: np.ndarray  # (nvert, 3) the unstressed flat layout (the flex's rest shape)
    pinned: np.ndarray  # (nvert,) bool, vertices fixed in the world (same in both layouts)
    held: np.ndarray  # (nvert,) bool, vertices held at their start position by a constraint
    fold_row: int  # index into mesh.v of the fold line this scene creases
    fold_angle: float  # rad, the fold angle the subtask is meant to leave at that line
    face_rows: tuple[int, int]  # rows [lo, hi) that should end flat on a face (wrinkle read)
    face_normal: np.ndarray  # world normal of that face
    face_point: np.ndarray  # a world point on that face
    grasp_vertices: tuple[int, ...]  # vertices the gripper holds at the start (fold scene)
    # The whole-sheet regions (sim/wrap_region.py) need three more things; the patch scenes
    # keep the defaults, which leave the cell exactly as before.
    # u range [m] of the fold line that the paper reads use (fold angle, crease, wrinkle): on a
    # whole sheet the fold line runs on past the box ends, where no box edge creases it.
    fold_span: tuple[float, float] | None = None
    # Whether held vertices may slide on a press's rail (sim/builder.py `_hold_rail`): a
    # region's held vertices are the sheet round it, held where it lies.
    held_slides: bool = True
    # Static boxes (centre, half sizes, 3×3 world rotation) standing for layers of the sheet
    # that are not simulated (an earlier flap lying on the top face): the sheet lands on them.
    colliders: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...] = ()
    # Whether the sheet collides with itself (a region holding two layers: FT-2's flap lands on
    # FT-1's); off in the patches, which hold one layer.
    self_collide: bool = False
    # Vertices the fold tapes to the face where it lays them, just before the grasp lets go
    # (a hand wrap tapes the first long flap before the second goes over it; the paper does
    # not say how its sheet was held): the whole sheet's long folds tape the grasped vertex.
    tape_vertices: tuple[int, ...] = ()
    # Sheet layers already lying where a fold lays its free edge (the second long flap lands
    # on the first): the fold path lays the edge that much higher (2 paper radii a layer).
    layers_under: int = 0
    # A fold line that is not a mesh row (the ends fold along columns and 45° ridges): the
    # segment ((u0, v0), (u1, v1)) in sheet coordinates, whose extent replaces `fold_span`.
    # None: the row `fold_row` over `fold_span`.
    fold_line: tuple[tuple[float, float], tuple[float, float]] | None = None
    # Where the sheet should end flat on the face, (u_lo, u_hi, v_lo, v_hi) in sheet
    # coordinates; None: the rows `face_rows` over the whole u range.
    face_region: tuple[float, float, float, float] | None = None
    # The press first sweeps a wing that stands out past face B onto it (the whole sheet's
    # side walls at the box's ends; sim/scripted.py `_tuck_path`).
    tuck: bool = False

    def fold_segment(self) -> tuple[np.ndarray, np.ndarray]:
        """The fold line's ends (u, v): `fold_line`, else the fold row over the span."""
        if self.fold_line is not None:
            p0, p1 = (np.asarray(p, dtype=float) for p in self.fold_line)
        else:
            fold_v = float(self.mesh.v[self.fold_row])
            lo, hi = self.fold_span or (float(self.mesh.u.min()), float(self.mesh.u.max()))
            p0, p1 = np.array([lo, fold_v]), np.array([hi, fold_v])
        if not np.linalg.norm(p1 - p0) > 0:
            raise ValueError(f"the fold line {p0} → {p1} has no length")
        return p0, p1


def _along_polyline(pts: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at arc lengths ``s`` along a polyline (the last segment extends as needed)."""
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    out = np.empty((len(s), pts.shape[1]))
    for k, sk in enumerate(s):
        i = min(int(np.searchsorted(cum, sk, side="right")) - 1, len(seg) - 1)
        t = (sk - cum[i]) / seg[i]
        out[k] = pts[i] + t * (pts[i + 1] - pts[i])
    return out


@dataclass(frozen=True)
class PressFrame:
    """Where a press works, in the (scene) box frame.

    Canonical press coordinates c: x along the edge, y on the pressed face B away from the edge,
    z out of face B; the edge is the x axis, face A (where the sheet comes from) the plane
    y = 0 with the box at y > 0, face B the plane z = 0 with the box at z < 0.
    """

    edge: str  # "top", "bottom" or "vertical" (CellConfig.press_edge)
    origin: np.ndarray  # box-frame point of c = 0: the middle of the edge
    R: np.ndarray  # 3×3, canonical axes as box-frame columns
    edge_length: float  # the box edge's length
    span: float  # the patch's length along the edge
    face_a: float  # sheet on face A, from the edge to the pinned row
    face_b: float  # sheet beyond the edge (round it and on face B) to the free end
    on_table: bool  # face A is the box's bottom: the sheet there lies clamped on the table
    hold_end: bool  # the free end is held: by the sheet beyond the patch, or taped (top edge)
    touchdown: float = PRESS_TOUCHDOWN  # where the unpressed sheet comes onto face B (c_y)

    def to_box(self, c: np.ndarray) -> np.ndarray:
        return self.origin + np.asarray(c) @ self.R.T

    def to_canonical(self, p_box: np.ndarray) -> np.ndarray:
        return (np.asarray(p_box) - self.origin) @ self.R

    @property
    def normal(self) -> np.ndarray:
        """Outward normal of the pressed face B (box frame)."""
        return self.R[:, 2]


# How far the sheet under the box (bottom edge) and on the side face (vertical edge) reaches
# from the edge to its pinned row [m]: beyond the fold band and its reading strip.
PRESS_FACE_A_UNDER = 0.02
PRESS_FACE_A_SIDE = 0.03
# The side triangle reaches this far onto the end face [m] (at most to 1 cm short of its middle).
PRESS_TRIANGLE = 0.09
# Bottom edge: the unpressed sheet rises off the table on an arc of this radius [m] and leans
# back onto the side face this high up it (at most 60 % of the box height).
PRESS_TABLE_ARC = 0.01
PRESS_TABLE_TOUCHDOWN = 0.03
# The sheet's held upper end on the side face stops this far below the top edge [m].
PRESS_END_BELOW_TOP = 0.005


def _table_touchdown(H: float) -> float:
    return min(PRESS_TABLE_TOUCHDOWN, 0.6 * H)


def _table_layout_length(H: float, r: float) -> float:
    """Arc length from the bottom edge to the held upper end in the table layout."""
    rho, t = PRESS_TABLE_ARC, _table_touchdown(H)
    lean = math.hypot(t - (r + rho), 2 * rho - r)
    return rho + math.pi * rho / 2 + lean + (H - PRESS_END_BELOW_TOP - t)


def press_frame(cfg: CellConfig) -> PressFrame:
    """The press scene's edge and faces on the presented side (``cfg.press_edge``)."""
    L, W, H = cfg.scene_box.size
    x, y, z = np.eye(3)
    if cfg.press_edge == "top":
        # Under the pressing crease model the flap's free edge is taped to the top face (an
        # assumption of this model, as a hand wrap tapes the first long flap before the
        # second goes over it; the paper does not say how its sheet was held): loose, a
        # sliding press drags the uncreased flap round in the plane of the top face (rubber
        # pads, μ 0.9, on a flap that only its weight holds), and the fold line leaves the
        # fingertips (docs/notes/2026-12-22-top-edge-press.md). The geometric model keeps
        # the free flap the committed policies were trained on.
        from paperwrap.sim.crease import crease_model

        return PressFrame(
            "top", np.array([0.0, -W / 2, H]), np.eye(3), L, L - 2 * EDGE_INSET, H,
            cfg.flap_length - H, on_table=False, hold_end=crease_model() == "pressing",
        )  # fmt: skip
    if cfg.press_edge == "bottom":
        return PressFrame(
            "bottom", np.array([0.0, -W / 2, 0.0]), np.column_stack([x, z, -y]), L,
            L - 2 * EDGE_INSET, PRESS_FACE_A_UNDER,
            _table_layout_length(H, cfg.physics.paper_radius), on_table=True, hold_end=True,
            touchdown=_table_touchdown(H),
        )  # fmt: skip
    # The vertical edge at the presented face's −x end: c_x runs down the edge, c_y along the
    # end face towards its middle, c_z out of it (−y). At the +x end (the whole sheet's CT1-5,
    # CT1-7) c_y runs towards −x, so c_x runs up the edge to keep the frame right-handed.
    if cfg.press_end == "+x":
        return PressFrame(
            "vertical", np.array([L / 2, -W / 2, H / 2]), np.column_stack([z, -x, -y]), H,
            H - 2 * EDGE_INSET, PRESS_FACE_A_SIDE, min(PRESS_TRIANGLE, L / 2 - 0.01),
            on_table=False, hold_end=True,
        )  # fmt: skip
    return PressFrame(
        "vertical", np.array([-L / 2, -W / 2, H / 2]), np.column_stack([-z, x, -y]), H,
        H - 2 * EDGE_INSET, PRESS_FACE_A_SIDE, min(PRESS_TRIANGLE, L / 2 - 0.01),
        on_table=False, hold_end=True,
    )  # fmt: skip


def _press_layout(frame: PressFrame, v: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Canonical (y, z) of the unpressed sheet at arc lengths ``v``, and of its flat rest shape."""
    fa = frame.face_a
    if frame.on_table:
        # Clamped under the box, out along the table, up on an arc of radius PRESS_TABLE_ARC,
        # leaning back onto face B at PRESS_TABLE_TOUCHDOWN, then up face B to the held end.
        rho = PRESS_TABLE_ARC
        pts = [np.array([r, -fa]), np.array([r, rho])]
        pts += [
            np.array([r + rho - rho * math.cos(t), rho + rho * math.sin(t)])
            for t in np.linspace(0.0, math.pi / 2, 12)[1:]
        ]
        pts += [np.array([frame.touchdown, r]), np.array([2 * (fa + frame.face_b), r])]
        flat = np.column_stack([np.full(len(v), r), v - fa])  # the sheet as it lay on the table
    else:
        # Leaning off face A, over the edge on an arc of radius PRESS_BULGE about it (not
        # touching the corner), down onto face B PRESS_TOUCHDOWN beyond the edge, then flat.
        rho = PRESS_BULGE
        pts = [np.array([-r, -fa])]
        pts += [
            np.array([-rho * math.cos(p), rho * math.sin(p)])
            for p in np.linspace(0.0, math.pi / 2, 24)
        ]
        pts.append(np.array([frame.touchdown, r]))
        pts.append(np.array([2 * (fa + frame.face_b), r]))
        flat = np.column_stack([np.full(len(v), -r), v - fa])  # standing flat in face A's plane
    return _along_polyline(np.array(pts), v), flat


def patch_geometry(cfg: CellConfig, kind: str) -> PatchGeometry:
    """Mesh and initial placement of the patch for ``kind`` in ``{"fold", "press", "pinch"}``."""
    L, W, H = cfg.scene_box.size
    r = cfg.physics.paper_radius
    sh = cfg.sheet
    centre, R = cfg.scene_box.centre, cfg.scene_box.rotation
    flap = cfg.flap_length
    if kind in ("fold", "press"):
        # The patch stops EDGE_INSET short of the box's ends: a vertex exactly on the line
        # where two box faces meet flips its contact normal between them (a tension spike).
        span = L - 2 * EDGE_INSET
        mesh = fold_refined_mesh(
            span,
            flap,
            (0.0, H),
            sh.spacing_along_fold,
            sh.spacing_fine,
            sh.spacing_coarse,
            sh.fold_band,
        )
        u = mesh.uv[:, 0] - span / 2
        v = mesh.uv[:, 1]
        local = np.zeros((len(u), 3))
        local[:, 0] = u
        if kind == "fold":
            # The mid-surface lies r (the collision radius) off the side face, as it lies r
            # above the table: on the face, the box's contacts on the pinned row's triangles
            # (almost no effective mass, 2.5e16 N) pushed their free vertices through the table.
            local[:, 1] = -W / 2 - r - v
            local[:, 2] = r
            pinned = np.isclose(v, 0.0)
            top_lo = mesh.fold_rows[1]
            face_rows = (top_lo, mesh.nv)  # after the fold these rows lie on the top face
            face_normal_local = np.array([0.0, 0.0, 1.0])
            face_point_local = np.array([0.0, 0.0, H + r])
            flat = local.copy()
            held = np.zeros(len(v), dtype=bool)
        else:
            # The sheet as the fold before it leaves it, not yet pressed (`_press_layout`), laid
            # out by arc length so that it starts unstrained, placed on the press's edge.
            frame = press_frame(cfg)
            if frame.edge == "vertical" and cfg.press_end != "-x":
                raise ValueError(
                    "the press patch scene works at the presented face's −x vertical edge "
                    "(press_end '-x'; the +x edge is its mirror image); press_end '+x' is for "
                    "the whole sheet's regions (sim/wrap_run.py)"
                )
            if frame.edge != "top":
                mesh = fold_refined_mesh(
                    frame.span,
                    frame.face_a + frame.face_b,
                    (0.0, frame.face_a),
                    min(sh.spacing_along_fold, frame.span / 4),  # a short vertical edge
                    sh.spacing_fine,
                    sh.spacing_coarse,
                    sh.fold_band,
                )
                span = frame.span
                v = mesh.uv[:, 1]
            canon = np.zeros((len(mesh.uv), 3))
            canon[:, 0] = mesh.uv[:, 0] - span / 2
            yz, flat_yz = _press_layout(frame, v, r)
            canon[:, 1:] = yz
            local = frame.to_box(canon)
            canon[:, 1:] = flat_yz
            flat = frame.to_box(canon)
            # Pinned: the row at face A's far end, or everything clamped under the box.
            pinned = v <= frame.face_a + 1e-9 if frame.on_table else np.isclose(v, 0.0)
            # The sheet on a vertical face B is held at its end by the sheet beyond the patch;
            # the top flap rests on the top face, free to slide.
            held = np.isclose(v, v.max()) if frame.hold_end else np.zeros(len(v), dtype=bool)
            face_rows = (mesh.fold_rows[1] + 1, mesh.nv)
            face_normal_local = frame.normal
            face_point_local = frame.to_box(np.array([0.0, 0.0, r]))
        free_row = mesh.nv - 1
        iu_mid = int(np.argmin(np.abs(mesh.u - span / 2)))
        grasp = (mesh.index(iu_mid, free_row),) if kind == "fold" else ()
        fold_row = mesh.fold_rows[1]
        fold_angle = math.pi / 2
    elif kind == "pinch":
        a = PINCH_FIN_HEIGHT
        g = PINCH_GAP
        length = min(PINCH_LENGTH, L)
        total = 2 * a
        mesh = fold_refined_mesh(
            length,
            total,
            (a,),
            sh.spacing_along_fold,
            sh.spacing_fine,
            sh.spacing_coarse,
            sh.fold_band,
        )
        u = mesh.uv[:, 0] - length / 2
        v = mesh.uv[:, 1]
        # Centre line of the fin: up one layer, round the ridge (radius g/2), down the other.
        arc = math.pi * g / 2
        straight = a - arc / 2
        local = np.zeros((len(u), 3))
        local[:, 0] = u
        y0 = -W / 2 + 0.06  # fin stands 6 cm in from the near top edge
        for k, s in enumerate(v):
            if s <= straight:
                local[k, 1:] = (y0 - g / 2, H + r + s)
            elif s >= total - straight:
                local[k, 1:] = (y0 + g / 2, H + r + (total - s))
            else:
                phi = (s - straight) / (g / 2)  # 0 → π over the ridge
                local[k, 1:] = (
                    y0 - (g / 2) * math.cos(phi),
                    H + r + straight + (g / 2) * math.sin(phi),
                )
        flat = local.copy()
        flat[:, 1] = y0 - g / 2  # rest shape: one flat sheet standing up from the first row
        flat[:, 2] = H + r + v
        pinned = np.isclose(v, 0.0)
        held = np.isclose(v, total)
        fold_row = mesh.fold_rows[0]
        fold_angle = math.pi
        face_rows = (0, mesh.nv)
        face_normal_local = np.array([0.0, 1.0, 0.0])
        face_point_local = np.array([0.0, y0, 0.0])
        grasp = ()
    else:
        raise ValueError(f"unknown scene kind '{kind}': use 'fold', 'press' or 'pinch'")
    positions = centre + local @ R.T
    return PatchGeometry(
        kind=kind,
        mesh=mesh,
        positions=positions,
        flat_positions=centre + flat @ R.T,
        pinned=pinned,
        held=held,
        fold_row=fold_row,
        fold_angle=fold_angle,
        face_rows=face_rows,
        face_normal=R @ face_normal_local,
        face_point=centre + R @ face_point_local,
        grasp_vertices=grasp,
    )
