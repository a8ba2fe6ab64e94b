"""Carry a whole-sheet state onto another mesh of the same sheet (the wrap's switch to the ends).

The ends fold along 45° creases from the box's top corners, which the long sides' mesh does not
carry (sim/wrap_sheet.py, ``ends=True``). Refining the corner squares moves nodes of rows that
run the whole sheet's length, and the long sides' taut folds sit at their tear margin at the
box's corners: a sub-millimetre shift flips FT-2 to a tear. So the long sides run on their mesh
and, before the first end subtask, the sheet is remeshed, as adaptive cloth simulators do
between steps (Narain, Samii and O'Brien, "Adaptive anisotropic remeshing for cloth
simulation", ACM TOG 31(6), 2012). Both meshes are triangulations of the same flat rectangle,
each triangle flat in space, so:

- a new node takes the position of its flat (u, v) point on the deformed old surface
  (barycentric in the old triangle holding it): the sheet's shape is kept exactly, nodes the
  two meshes share keep their positions bit for bit, and each new triangle inside an old one
  has that old triangle's strain;
- a new hinge on an old hinge's line keeps that hinge's rest bend (the angle, converted with
  each hinge's own stiffness, `crease.hinge_bend_stiffness`); one inside an old triangle rests
  flat, as the old triangle did; a new hinge across old hinges obliquely (the corner creases)
  rests flat too: a bend the old mesh held there is dropped and reported
  (`RemeshReport.dropped_bend`);
- tape, the tear latch and the history carry over; a taped vertex must exist on the new mesh;
- a plastic stretch (the stretch yield's, per element edge) is refused: not carried yet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from paperwrap.config.materials import PaperMaterial
from paperwrap.sim.crease import MAX_KEPT_BEND, hinge_bend_stiffness
from paperwrap.sim.wrap_sheet import WrapSheet, WrapSheetState

__all__ = ["RemeshReport", "hinge_flaps", "remesh_state"]

_TOL = 1e-9
# A lumped bend may move this far to the nearest parallel hinge of the new mesh [m]: the ends'
# mesh shifts the long sides' band rows by 0.3-0.7 mm, an eighth of the 8 mm fine spacing.
MOVE_MAX = 1e-3
PARALLEL_COS = math.cos(math.radians(2.0))


@dataclass(frozen=True)
class RemeshReport:
    """What the remesh kept and dropped."""

    shared_nodes: int  # nodes at the same (u, v) on both meshes (positions copied)
    new_nodes: int  # nodes placed on the old surface
    kept_hinges: int  # new hinges that inherit an old hinge's rest bend
    dropped_bend: float  # Σ |rest bend| × length [rad·m] of old hinges no new hinge carries


def hinge_flaps(triangles: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(nedge, 2) the vertex opposite each edge in its two triangles; −1 on a boundary edge."""
    index = {(int(a), int(b)): k for k, (a, b) in enumerate(edges)}
    flaps = -np.ones((len(edges), 2), dtype=int)
    for tri in triangles:
        for k in range(3):
            a, b, c = int(tri[k]), int(tri[(k + 1) % 3]), int(tri[(k + 2) % 3])
            row = index[(min(a, b), max(a, b))]
            slot = 0 if flaps[row, 0] < 0 else 1
            flaps[row, slot] = c
    return flaps


def _locate(src: WrapSheet, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For points ``uv`` (n, 2): the old triangle holding each and its barycentric weights."""
    mesh = src.mesh
    iu = np.clip(np.searchsorted(mesh.u, uv[:, 0], side="right") - 1, 0, mesh.nu - 2)
    iv = np.clip(np.searchsorted(mesh.v, uv[:, 1], side="right") - 1, 0, mesh.nv - 2)
    cell = iu * (mesh.nv - 1) + iv  # grid_mesh writes two triangles per cell, in cell order
    tri = np.stack([2 * cell, 2 * cell + 1], axis=1)
    best_t = np.zeros(len(uv), dtype=int)
    best_w = np.zeros((len(uv), 3))
    best_min = np.full(len(uv), -np.inf)
    for k in range(2):
        t = tri[:, k]
        p = mesh.uv[mesh.triangles[t]]  # (n, 3, 2)
        d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        r = uv - p[:, 0]
        w1 = (r[:, 0] * d2[:, 1] - r[:, 1] * d2[:, 0]) / det
        w2 = (d1[:, 0] * r[:, 1] - d1[:, 1] * r[:, 0]) / det
        w = np.stack([1.0 - w1 - w2, w1, w2], axis=1)
        better = w.min(axis=1) > best_min
        best_t[better], best_w[better] = t[better], w[better]
        best_min[better] = w.min(axis=1)[better]
    if np.any(best_min < -1e-6):
        raise ValueError("a node of the new mesh lies outside the old sheet: not the same sheet")
    return best_t, np.clip(best_w, 0.0, 1.0)


def _rest_bend(mat: PaperMaterial, sheet: WrapSheet, plastic: np.ndarray) -> tuple:
    """Per hinge: its rest bend [rad] from the plastic state, its stiffness k, and its flaps."""
    flaps = hinge_flaps(sheet.mesh.triangles, sheet.edges)
    inner = np.all(flaps >= 0, axis=1)
    k = np.zeros(len(sheet.edges))
    k[inner] = hinge_bend_stiffness(mat, sheet.mesh.uv, sheet.edges[inner], flaps[inner])
    angle = np.zeros(len(sheet.edges))
    angle[inner] = np.arctan(plastic[inner] / k[inner])
    return angle, k, inner


def remesh_state(
    state: WrapSheetState, src: WrapSheet, dst: WrapSheet, mat: PaperMaterial
) -> tuple[WrapSheetState, RemeshReport]:
    """``state`` of sheet ``src`` carried onto the mesh of ``dst`` (same box and sheet size)."""
    src.check_state(state)
    if src.box_size != dst.box_size or not np.allclose(src.size, dst.size, atol=_TOL):
        raise ValueError(
            f"remesh needs the same sheet round the same box: {src.size} m round {src.box_size} "
            f"against {dst.size} m round {dst.box_size}"
        )
    uv = dst.mesh.uv
    tri, w = _locate(src, uv)
    corners = src.mesh.triangles[tri]  # (n, 3)
    # A node both meshes share gets weights (1, 0, 0) exactly: its position is copied bit for bit.
    positions = np.einsum("nk,nkj->nj", w, state.positions[corners])
    src_key = {(round(a / _TOL), round(b / _TOL)): i for i, (a, b) in enumerate(src.mesh.uv)}
    twin = np.array([src_key.get((round(a / _TOL), round(b / _TOL)), -1) for a, b in uv])
    shared = twin >= 0
    taped = np.zeros(dst.nvert, dtype=bool)
    taped[shared] = state.taped[twin[shared]]
    if taped.sum() != state.taped.sum():
        lost = src.mesh.uv[state.taped & ~np.isin(np.arange(src.nvert), twin[shared])]
        raise ValueError(f"taped vertices at (u, v) {lost.tolist()} have no node on the new mesh")

    # Hinges: a new hinge takes the rest bend of the old hinges along it (parallel, within
    # MOVE_MAX, overlapping), weighted by the overlap; an old row that the new mesh shifted by
    # a fraction of a millimetre keeps its bend on the shifted row.
    src_angle, _, src_inner = _rest_bend(mat, src, state.edge_plastic)
    _, dst_k, dst_inner = _rest_bend(mat, dst, np.zeros(len(dst.edges)))
    overlap = _parallel_overlap(
        uv[dst.edges[:, 0]],
        uv[dst.edges[:, 1]],
        src.mesh.uv[src.edges[:, 0]],
        src.mesh.uv[src.edges[:, 1]],
    )  # (ndst, nsrc) shared length [m]
    overlap[~dst_inner] = 0.0
    overlap[:, ~src_inner] = 0.0
    dst_len = np.linalg.norm(uv[dst.edges[:, 1]] - uv[dst.edges[:, 0]], axis=1)
    dst_angle = (overlap @ src_angle) / dst_len
    src_len = np.linalg.norm(src.mesh.uv[src.edges[:, 1]] - src.mesh.uv[src.edges[:, 0]], axis=1)
    carried = np.minimum(overlap.sum(axis=0), src_len)
    dropped = float(np.sum(np.abs(src_angle) * (src_len - carried)))
    kept = int(np.count_nonzero(overlap.any(axis=1)))
    limit = math.tan(MAX_KEPT_BEND)
    edge_plastic = np.zeros(len(dst.edges))
    edge_plastic[dst_inner] = dst_k[dst_inner] * np.clip(
        np.tan(dst_angle[dst_inner]), -limit, limit
    )
    # Membrane plastic (the stretch yield's): MuJoCo keeps it per element edge, as changes of
    # squared rest lengths, which do not carry to other triangles by copying.
    if np.any(state.elem_plastic):
        raise NotImplementedError(
            "the sheet has a plastic stretch (PhysicsConfig.stretch_yield): the remesh does not "
            "carry one yet"
        )
    elem = np.zeros((len(dst.mesh.triangles), state.elem_plastic.shape[1]))
    new = WrapSheetState(
        positions=positions,
        edge_plastic=edge_plastic,
        elem_plastic=elem,
        torn=state.torn,
        mesh_digest=dst.digest,
        taped=taped,
        history=state.history,
    )
    report = RemeshReport(
        shared_nodes=int(shared.sum()),
        new_nodes=int((~shared).sum()),
        kept_hinges=kept,
        dropped_bend=dropped,
    )
    return dst.check_state(new), report


def _parallel_overlap(
    p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray, chunk: int = 256
) -> np.ndarray:
    """(n, m) length that segment p–q (rows of p, q) shares with a–b (rows of a, b) when the
    two are parallel (within 2°) and p–q lies within MOVE_MAX of a–b's line; 0 otherwise."""
    d = b - a
    length = np.linalg.norm(d, axis=1)
    t_hat = d / length[:, None]
    out = np.zeros((len(p), len(a)))
    for s0 in range(0, len(p), chunk):
        pp, qq = p[s0 : s0 + chunk], q[s0 : s0 + chunk]
        e = qq - pp
        e_len = np.linalg.norm(e, axis=1)
        cos = np.abs(e @ t_hat.T) / e_len[:, None]
        rel_p = pp[:, None, :] - a[None, :, :]
        rel_q = qq[:, None, :] - a[None, :, :]
        perp_p = np.abs(rel_p[..., 0] * t_hat[None, :, 1] - rel_p[..., 1] * t_hat[None, :, 0])
        perp_q = np.abs(rel_q[..., 0] * t_hat[None, :, 1] - rel_q[..., 1] * t_hat[None, :, 0])
        sp = np.einsum("nmj,mj->nm", rel_p, t_hat)
        sq = np.einsum("nmj,mj->nm", rel_q, t_hat)
        shared = np.minimum(np.maximum(sp, sq), length[None, :]) - np.maximum(
            np.minimum(sp, sq), 0.0
        )
        ok = (cos > PARALLEL_COS) & (perp_p < MOVE_MAX) & (perp_q < MOVE_MAX) & (shared > _TOL)
        out[s0 : s0 + chunk] = np.where(ok, shared, 0.0)
    return out
