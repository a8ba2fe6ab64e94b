"""A region of the whole sheet as a scene: the part one subtask works on, the rest held.

A region is a rectangle of the whole sheet's grid (sim/wrap_sheet.py) plus a halo of one node
row round it. Its triangles are the whole mesh's triangles there, in the same order and with the
same vertices, so its hinges are the whole mesh's hinges: the state maps into the region and
back exactly. In the scene

- vertices clamped under the box, and halo vertices still at their flat place, are pinned (no
  degrees of freedom: they lie where the flat layout puts them);
- the other halo vertices are *held* where the predecessors left them (builder's hold
  constraint), so the sheet round the region stays where it lies;
- everything else is free and starts from the whole sheet's state, plastic state included.

`RegionScene.patch` gives the builder a `PatchGeometry` (the seam every scene goes through), with
the fold line, the face the flap should end on and the grasped vertex of the subtask, and the
layers outside the region that lie on the top face as static colliders. `write_back` puts the
scene's end into the whole sheet's state: the free vertices' positions, the plastic state of
the region's interior hinges (a hinge on the region's border has only one of its triangles in
the scene and is not simulated there), of its triangles, and the tear latch. Nothing else
changes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from paperwrap.config.cell import yaw_rotation
from paperwrap.sim.cell import ON_FACE_TOL, PaperCell, SheetState
from paperwrap.sim.mesh import SheetMesh
from paperwrap.sim.scene import PatchGeometry
from paperwrap.sim.wrap_sheet import WrapSheet, WrapSheetState

__all__ = ["LayerCollider", "RegionScene", "RegionSpec", "top_layer_colliders"]


@dataclass(frozen=True)
class RegionSpec:
    """What a subtask's region reads, in whole-sheet coordinates (box frame, turntable 0).

    Attributes:
        bounds: (u0, u1, v0, v1) of the simulated rectangle before the halo [m].
        kind: the scene kind ("fold", "press", "pinch"): the cell's motions and reads.
        fold_v: v of the fold line the subtask creases (a v line of the sheet).
        fold_angle: the fold angle it should leave there [rad].
        fold_span: (u_lo, u_hi) where the box edge creases that line.
        face_v: (v_lo, v_hi) of the sheet that should end flat on ``face_normal``'s face.
        face_normal, face_point: that face (box frame).
        grasp_uv: the (u, v) the gripper holds at the start (folds), or None.
    """

    bounds: tuple[float, float, float, float]
    kind: str
    fold_v: float
    fold_angle: float
    fold_span: tuple[float, float]
    face_v: tuple[float, float]
    face_normal: np.ndarray
    face_point: np.ndarray
    grasp_uv: tuple[float, float] | None = None
    # More v ranges simulated with the same u range (each with its halo): the earlier flap a
    # fold lands on. Then the sheet collides with itself.
    extra_v: tuple[tuple[float, float], ...] = ()
    # The sheet collides with itself (always with ``extra_v``; a whole-sheet run of the second
    # side asks for it too).
    self_collide: bool = False
    # A fold tapes the grasped vertex where it lays it, before letting go (scene.PatchGeometry
    # .tape_vertices); later regions hold it there.
    tape_grasp: bool = False
    # A fold line that is not a v line (the ends: the vertical edges are u lines, the ridges
    # 45° lines): ((u0, v0), (u1, v1)) in sheet coordinates; ``fold_v`` and ``fold_span`` are
    # then unused by the reads. ``face_region`` (u_lo, u_hi, v_lo, v_hi) replaces ``face_v``.
    fold_line: tuple[tuple[float, float], tuple[float, float]] | None = None
    face_region: tuple[float, float, float, float] | None = None
    # Sweep the standing wing onto the face before the press (the ends' side walls).
    tuck: bool = False


LayerCollider = tuple[np.ndarray, np.ndarray, np.ndarray]


class RegionScene:
    """One region of a `WrapSheet`: its vertices, triangles and mesh, and the maps both ways."""

    def __init__(self, sheet: WrapSheet, spec: RegionSpec, halo: int = 1) -> None:
        self.sheet = sheet
        self.spec = spec
        mesh = sheet.mesh
        u0, u1, v0, v1 = spec.bounds
        tol = 1e-9
        cu = np.flatnonzero((mesh.u >= u0 - tol) & (mesh.u <= u1 + tol))
        row_sets, inner_rows = [], []
        for a, b in ((v0, v1), *spec.extra_v):
            cv = np.flatnonzero((mesh.v >= a - tol) & (mesh.v <= b + tol))
            if len(cu) < 2 or len(cv) < 2:
                raise ValueError(
                    f"region ({u0}, {u1}) × ({a}, {b}) holds fewer than 2 node lines of the sheet"
                )
            row_sets.append(np.arange(max(cv[0] - halo, 0), min(cv[-1] + halo, mesh.nv - 1) + 1))
            inner_rows.append(cv)
        self.cols = np.arange(max(cu[0] - halo, 0), min(cu[-1] + halo, mesh.nu - 1) + 1)
        self.rows = np.unique(np.concatenate(row_sets))
        # Region vertex k = iu·nv + iv (the SheetMesh convention) ↔ global vertex.
        self.verts = (self.cols[:, None] * mesh.nv + self.rows[None, :]).ravel()
        self.local = -np.ones(sheet.nvert, dtype=int)
        self.local[self.verts] = np.arange(len(self.verts))
        inside = (self.local[mesh.triangles] >= 0).all(axis=1)
        self.tris = np.flatnonzero(inside)  # global triangle ids, in global order
        # Not on the halo (the sheet's own border, with nothing beyond it, has none).
        iu, iv = np.meshgrid(self.cols, self.rows, indexing="ij")
        in_rows = np.isin(iv, np.concatenate(inner_rows))
        self.inner = ((iu >= cu[0]) & (iu <= cu[-1]) & in_rows).ravel()
        v_local = mesh.v[self.rows]
        fold_rows = tuple(
            int(np.argmin(np.abs(v_local - x)))
            for x in sheet.lines_v
            if any(a - tol <= x <= b + tol for a, b in ((v0, v1), *spec.extra_v))
        )
        # The ends fold along u lines too: their bands stay out of the wrinkle read (the long
        # sides' reads keep rows only, as they were measured).
        u_local = mesh.u[self.cols]
        fold_cols = ()
        if spec.fold_line is not None:
            fold_cols = tuple(
                int(np.argmin(np.abs(u_local - x)))
                for x in sheet.lines_u
                if u0 - tol <= x <= u1 + tol
            )
        self.mesh = SheetMesh(
            u=u_local.copy(),
            v=v_local.copy(),
            uv=mesh.uv[self.verts].copy(),
            triangles=self.local[mesh.triangles[self.tris]],
            fold_rows=fold_rows,
            fold_cols=fold_cols,
        )
        self.clamped = sheet.clamped[self.verts]

    @property
    def nvert(self) -> int:
        return len(self.verts)

    # ------------------------------------------------------------------ into the scene
    def patch(
        self,
        state: WrapSheetState,
        centre: np.ndarray,
        yaw: float,
        *,
        colliders: tuple[LayerCollider, ...] = (),
    ) -> PatchGeometry:
        """The region as a scene's sheet, the box frame at world ``centre`` yawed ``yaw``."""
        sh = self.sheet
        sh.check_state(state)
        R = yaw_rotation(yaw)
        c = np.asarray(centre, dtype=float)
        pos = c + state.positions[self.verts] @ R.T
        flat = c + sh.flat_box()[self.verts] @ R.T
        at_flat = np.linalg.norm(pos - flat, axis=1) < 1e-12
        border = ~self.inner
        pinned = self.clamped | (border & at_flat)
        held = (border | state.taped[self.verts]) & ~pinned
        pos[pinned] = flat[pinned]  # exactly: a pinned body sits at its flat place
        spec = self.spec
        fold_row = int(np.argmin(np.abs(self.mesh.v - spec.fold_v)))
        lo = int(np.argmin(np.abs(self.mesh.v - spec.face_v[0])))
        hi = int(np.argmin(np.abs(self.mesh.v - spec.face_v[1])))
        grasp: tuple[int, ...] = ()
        if spec.grasp_uv is not None:
            g = int(np.argmin(np.linalg.norm(self.mesh.uv - np.asarray(spec.grasp_uv), axis=1)))
            if pinned[g] or held[g]:
                raise ValueError(f"the grasped vertex at {spec.grasp_uv} is not free in the region")
            grasp = (g,)
        return PatchGeometry(
            kind=spec.kind,
            mesh=self.mesh,
            positions=pos,
            flat_positions=flat,
            pinned=pinned,
            held=held,
            fold_row=fold_row,
            fold_angle=spec.fold_angle,
            face_rows=(min(lo, hi), max(lo, hi) + 1),
            face_normal=R @ np.asarray(spec.face_normal, dtype=float),
            face_point=c + R @ np.asarray(spec.face_point, dtype=float),
            grasp_vertices=grasp,
            fold_span=spec.fold_span,
            held_slides=False,
            colliders=colliders,
            self_collide=bool(spec.extra_v) or spec.self_collide,
            tape_vertices=grasp if spec.tape_grasp else (),
            layers_under=int(bool(spec.extra_v) or spec.self_collide),
            fold_line=spec.fold_line,
            face_region=spec.face_region,
            tuck=spec.tuck,
        )

    def _plastic_layout(self, cell: PaperCell) -> tuple[int, int, np.ndarray, np.ndarray]:
        """(element entries per triangle, offset of the bend entries, global hinge per MuJoCo
        edge, whether each MuJoCo edge is a hinge in the region)."""
        m = cell.model
        nelem = int(m.flex_elemnum[0])
        per_elem = 3 if int(m.flex_plasticmode[0]) & 2 else 0
        adr, n = int(m.flex_edgeadr[0]), int(m.flex_edgenum[0])
        e = m.flex_edge.reshape(-1, 2)[adr : adr + n]
        flaps = m.flex_edgeflap.reshape(-1, 2)[adr : adr + n]
        g = np.sort(self.verts[e], axis=1)
        idx = np.array([self.sheet.edge_index[(int(a), int(b))] for a, b in g], dtype=int)
        hinge = (flaps[:, 0] >= 0) & (flaps[:, 1] >= 0)
        if nelem != len(self.tris):
            raise RuntimeError("the region scene has other triangles than the region")
        return per_elem, per_elem * nelem, idx, hinge

    def _check_cell(self, cell: PaperCell) -> None:
        mesh = cell.cm.patch.mesh
        if (
            mesh.uv.shape != self.mesh.uv.shape
            or not np.array_equal(mesh.triangles, self.mesh.triangles)
            or not np.allclose(mesh.uv, self.mesh.uv, atol=1e-12)
        ):
            raise ValueError(
                f"the cell's sheet ({len(mesh.uv)} vertices) is not this region's "
                f"({self.nvert} vertices on columns {self.cols[0]}-{self.cols[-1]}, rows "
                f"{self.rows[0]}-{self.rows[-1]}): a region maps back only from its own scene"
            )

    def start_sheet(self, cell: PaperCell, state: WrapSheetState) -> SheetState:
        """The scene's start (``PaperCell.reset(sheet=...)``): the whole sheet's state there."""
        self._check_cell(cell)
        self.sheet.check_state(state)
        per_elem, off, idx, _hinge = self._plastic_layout(cell)
        plastic = np.zeros(off + len(idx))
        if per_elem and state.elem_plastic.shape[1] == per_elem:
            plastic[:off] = state.elem_plastic[self.tris].ravel()
        plastic[off:] = state.edge_plastic[idx]
        return SheetState(
            positions=cell.cm.patch.positions.copy(),
            plastic=plastic,
            torn=state.torn,
            source=f"whole sheet after {', '.join(state.history) or 'nothing'}",
        )

    def write_back(
        self, state: WrapSheetState, cell: PaperCell, centre: np.ndarray, yaw: float, label: str
    ) -> WrapSheetState:
        """The whole sheet after the scene: its free vertices, interior hinges, triangles, tear."""
        self._check_cell(cell)
        self.sheet.check_state(state)
        end = cell.sheet_state()
        patch = cell.cm.patch
        free = ~patch.pinned & ~patch.held
        pos = state.positions.copy()
        box = (end.positions - np.asarray(centre)) @ yaw_rotation(yaw)
        pos[self.verts[free]] = box[free]
        per_elem, off, idx, hinge = self._plastic_layout(cell)
        edge = state.edge_plastic.copy()
        edge[idx[hinge]] = end.plastic[off:][hinge]
        elem = state.elem_plastic
        if per_elem:
            if elem.shape[1] != per_elem:
                elem = np.zeros((len(self.sheet.mesh.triangles), per_elem))
            else:
                elem = elem.copy()
            elem[self.tris] = end.plastic[:off].reshape(-1, per_elem)
        taped = state.taped.copy()
        taped[self.verts[list(cell.taped)]] = True
        return state.with_update(
            positions=pos,
            taped=taped,
            edge_plastic=edge,
            elem_plastic=elem,
            torn=bool(state.torn or end.torn),
            history=(*state.history, label),
        )


def top_layer_colliders(
    sheet: WrapSheet,
    state: WrapSheetState,
    region: RegionScene,
    centre: np.ndarray,
    yaw: float,
) -> tuple[LayerCollider, ...]:
    """The sheet outside ``region`` that lies on the top face, as one thin static box.

    The box spans the footprint of those vertices (box frame, axis-aligned) at their mean height,
    half as thick as the sheet's contact radius on each side: another flap landing there lies on
    it as it would on the layer (the layer is flat on the face after its presses).
    """
    H = sheet.box_size[2]
    L, W = sheet.box_size[0], sheet.box_size[1]
    outside = region.local < 0
    p = state.positions
    on_top = (
        outside
        & (np.abs(p[:, 2] - H - sheet.radius) < ON_FACE_TOL)
        & (np.abs(p[:, 0]) <= L / 2 + 1e-9)
        & (np.abs(p[:, 1]) <= W / 2 + 1e-9)
    )
    if not on_top.any():
        return ()
    q = p[on_top]
    lo, hi = q[:, :2].min(axis=0), q[:, :2].max(axis=0)
    r = sheet.radius
    z = float(q[:, 2].mean())
    c_box = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), z])
    half = np.array([0.5 * (hi[0] - lo[0]) + r, 0.5 * (hi[1] - lo[1]) + r, r])
    R = yaw_rotation(yaw)
    return ((np.asarray(centre) + R @ c_box, half, R),)
