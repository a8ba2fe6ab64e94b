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
    "patch_geometry",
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
            local[:, 1] = -W / 2 - v
            local[:, 2] = r
            pinned = np.isclose(v, 0.0)
            top_lo = mesh.fold_rows[1]
            face_rows = (top_lo, mesh.nv)  # after the fold these rows lie on the top face
            face_normal_local = np.array([0.0, 0.0, 1.0])
            face_point_local = np.array([0.0, 0.0, H + r])
            flat = local.copy()
            held = np.zeros(len(v), dtype=bool)
        else:
            # The flap as a fold leaves it before pressing: leaning off the side face, over the
            # top edge on an arc of radius PRESS_BULGE about it (not touching the corner), down
            # onto the top face PRESS_TOUCHDOWN beyond the edge, then flat to the free edge,
            # which the fold holds there. Laid out by arc length, so it starts unstrained.
            rho = PRESS_BULGE
            pts = [np.array([-W / 2 - r, 0.0])]
            pts += [
                np.array([-W / 2 - rho * math.cos(p), H + rho * math.sin(p)])
                for p in np.linspace(0.0, math.pi / 2, 24)
            ]
            pts.append(np.array([-W / 2 + PRESS_TOUCHDOWN, H + r]))
            pts.append(np.array([-W / 2 + 2 * flap, H + r]))
            local[:, 1:] = _along_polyline(np.array(pts), v)
            flat = local.copy()
            flat[:, 1] = -W / 2 - r  # rest shape: the sheet standing flat up the side face
            flat[:, 2] = v
            pinned = np.isclose(v, 0.0)
            held = np.zeros(len(v), dtype=bool)  # the flap rests on the top face, free to slide
            face_rows = (mesh.fold_rows[1] + 1, mesh.nv)
            face_normal_local = np.array([0.0, 0.0, 1.0])
            face_point_local = np.array([0.0, 0.0, H + r])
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
