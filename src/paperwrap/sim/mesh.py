"""Fold-aligned triangle meshes for the paper sheet.

A uniform coarse grid cannot wrap a sharp 90° box edge: a triangle cuts the corner and a pressing
fingertip touches the box instead of the paper (measured: on a uniform 14 × 8 grid over 0.30 ×
0.15 m, 60-75 % of press samples touched the box at about 0 N on the paper). So the sheet patch
is a structured grid whose rows are aligned with the fold lines of the subtask and refined around
them, coarse elsewhere. Coordinates are the sheet's own (u along the fold lines, v across them).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

__all__ = ["SheetMesh", "fold_refined_axis", "fold_refined_mesh", "grid_mesh"]


@dataclass(frozen=True)
class SheetMesh:
    """A triangulated rectangular patch in sheet coordinates.

    Attributes:
        u: node coordinates along the fold lines (nu,).
        v: node coordinates across the fold lines (nv,).
        uv: vertex coordinates (nu*nv, 2), vertex index = iu * nv + iv.
        triangles: counter-clockwise vertex triples (ntri, 3).
        fold_rows: index into ``v`` of each fold line along u.
        fold_cols: index into ``u`` of each fold line along v (the whole sheet's box-end
            lines; the patches have none).
    """

    u: np.ndarray
    v: np.ndarray
    uv: np.ndarray
    triangles: np.ndarray
    fold_rows: tuple[int, ...]
    fold_cols: tuple[int, ...] = ()

    @property
    def nu(self) -> int:
        return len(self.u)

    @property
    def nv(self) -> int:
        return len(self.v)

    def index(self, iu: int, iv: int) -> int:
        return iu * self.nv + iv

    def vertices_on_row(self, iv: int) -> np.ndarray:
        return np.arange(self.nu) * self.nv + iv

    def vertex_areas(self) -> np.ndarray:
        """Lumped area per vertex (one third of each adjacent triangle), for mass by area."""
        areas = np.zeros(len(self.uv))
        p = self.uv[self.triangles]
        a = 0.5 * np.abs(
            (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
            - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1])
        )
        for k in range(3):
            np.add.at(areas, self.triangles[:, k], a / 3.0)
        return areas


def fold_refined_axis(
    length: float, folds: tuple[float, ...], fine: float, coarse: float, band: float
) -> tuple[np.ndarray, tuple[int, ...]]:
    """Node coordinates on [0, length] with a node exactly on every fold line.

    Spacing is ``fine`` within ``band`` of a fold line and ``coarse`` elsewhere; each interval
    between breakpoints is split evenly so no element is much smaller than asked.
    """
    if length <= 0 or fine <= 0 or coarse < fine or band < 0:
        raise ValueError(
            f"mesh axis needs length > 0 and 0 < fine <= coarse, band >= 0; got length={length}, "
            f"fine={fine}, coarse={coarse}, band={band}"
        )
    for f in folds:
        if not 0.0 <= f <= length:
            raise ValueError(f"fold line at {f} m lies outside the patch [0, {length}] m")
    # Breakpoints: the ends, each fold, and the edges of each fold's fine band.
    marks = {0.0, length}
    for f in folds:
        marks.update({f, max(0.0, f - band), min(length, f + band)})
    marks_sorted = sorted(marks)
    nodes = [0.0]
    for a, b in itertools.pairwise(marks_sorted):
        mid = 0.5 * (a + b)
        near = any(abs(mid - f) <= band + 1e-12 for f in folds)
        step = fine if near else coarse
        n = max(1, round((b - a) / step))
        nodes.extend(np.linspace(a, b, n + 1)[1:].tolist())
    axis = np.array(nodes)
    fold_idx = tuple(int(np.argmin(np.abs(axis - f))) for f in folds)
    return axis, fold_idx


def fold_refined_mesh(
    size_u: float,
    size_v: float,
    folds_v: tuple[float, ...],
    spacing_u: float,
    fine: float,
    coarse: float,
    band: float,
) -> SheetMesh:
    """Structured triangle mesh of a ``size_u`` × ``size_v`` patch, rows refined at ``folds_v``.

    Diagonals alternate between neighbouring cells so the membrane has no preferred shear
    direction (a one-way diagonal grid is stiffer in one shear sense).
    """
    nu_int = max(1, round(size_u / spacing_u))
    u = np.linspace(0.0, size_u, nu_int + 1)
    v, fold_rows = fold_refined_axis(size_v, folds_v, fine, coarse, band)
    return grid_mesh(u, v, fold_rows)


def grid_mesh(
    u: np.ndarray,
    v: np.ndarray,
    fold_rows: tuple[int, ...] = (),
    diagonal_lines: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = (),
) -> SheetMesh:
    """Structured triangle mesh on the node axes ``u`` and ``v``.

    Diagonals alternate between neighbouring cells so the membrane has no preferred shear
    direction (a one-way diagonal grid is stiffer in one shear sense). A cell whose diagonal
    lies on one of ``diagonal_lines`` (segments ((u0, v0), (u1, v1)) in sheet coordinates) takes
    that diagonal instead, so the segment is a line of mesh edges the sheet can fold along (the
    whole sheet's 45° creases at the box's top corners; the patches pass none and keep the
    alternating pattern).
    """
    nu, nv = len(u), len(v)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    uv = np.stack([uu.ravel(), vv.ravel()], axis=1)
    forced = _forced_diagonals(u, v, diagonal_lines)
    tris = []
    for iu in range(nu - 1):
        for iv in range(nv - 1):
            a = iu * nv + iv
            b = (iu + 1) * nv + iv
            c = (iu + 1) * nv + iv + 1
            d = iu * nv + iv + 1
            rising = forced.get((iu, iv), (iu + iv) % 2 == 0)  # diagonal a-c (+u, +v)
            if rising:
                tris += [(a, b, c), (a, c, d)]
            else:
                tris += [(a, b, d), (b, c, d)]
    return SheetMesh(u=u, v=v, uv=uv, triangles=np.array(tris, dtype=int), fold_rows=fold_rows)


def _forced_diagonals(
    u: np.ndarray, v: np.ndarray, lines: tuple, tol: float = 1e-9
) -> dict[tuple[int, int], bool]:
    """Cell (iu, iv) → True for the rising diagonal a-c, False for b-d, where a line asks."""

    def on(p: tuple[float, float], seg) -> bool:
        (u0, v0), (u1, v1) = seg
        du, dv = u1 - u0, v1 - v0
        n2 = du * du + dv * dv
        t = ((p[0] - u0) * du + (p[1] - v0) * dv) / n2
        cross = abs((p[0] - u0) * dv - (p[1] - v0) * du) / np.sqrt(n2)
        return cross < tol and -tol <= t <= 1 + tol

    forced: dict[tuple[int, int], bool] = {}
    for seg in lines:
        (u0, v0), (u1, v1) = seg
        if abs(u1 - u0) < tol or abs(v1 - v0) < tol:
            raise ValueError(f"diagonal line {seg} runs along a node line, not across cells")
        ius = np.flatnonzero((u >= min(u0, u1) - tol) & (u <= max(u0, u1) + tol))
        ivs = np.flatnonzero((v >= min(v0, v1) - tol) & (v <= max(v0, v1) + tol))
        found = 0
        for iu in ius[:-1]:
            for iv in ivs[:-1]:
                rising = None
                if on((u[iu], v[iv]), seg) and on((u[iu + 1], v[iv + 1]), seg):
                    rising = True
                elif on((u[iu + 1], v[iv]), seg) and on((u[iu], v[iv + 1]), seg):
                    rising = False
                if rising is None:
                    continue
                if forced.get((iu, iv), rising) != rising:
                    raise ValueError(
                        f"diagonal line {seg} crosses another inside the cell at "
                        f"({u[iu]:.4f}, {v[iv]:.4f}): a cell has one diagonal"
                    )
                forced[(iu, iv)] = rising
                found += 1
        steps = max(len(ius), len(ivs)) - 1
        if found != steps or len(ius) != len(ivs):
            raise ValueError(
                f"diagonal line {seg} is not a chain of cell diagonals ({found} of {steps} cells): "
                "the node spacing must be equal in u and v along it"
            )
    return forced
