"""One sheet for the whole wrap: a mesh in sheet coordinates and the state that persists.

The sheet lies flat on the table with the box in its middle (the plan's layout, task/plan.py):
sheet coordinates (u, v) have their origin at the corner that lies at box (−sx/2, −sy/2), u along
the box x axis, v along y, so a flat-sheet point (u, v) is at box (u − sx/2, v − sy/2, r).

**Mesh.** A structured grid (sim/mesh.py's `SheetMesh`, index = iu·nv + iv) whose node lines
include the flat projection of all 12 box edges:

- u lines at e − H, e, sx − e, sx − e + H (e = (sx − L)/2 the end flap): the end faces' bottom
  edges (u = e, sx − e under the box), the top end edges on the end flaps (e − H, sx − e + H),
  and the vertical edges on the long flaps (u = e, sx − e between the bottom and top lines);
- v lines at f − H, f, sy − f, sy − f + H (f = (sy − W)/2 the long flap): the long bottom edges
  (f, sy − f) and the long top edges on the flaps.

Within ``sheet.fold_band`` of a line the spacing is ``sheet.spacing_fine`` across it; elsewhere
``spacing_along_fold`` along u and ``spacing_coarse`` along v (the patch scenes' spacings), and a
node column stands at u = sx/2 (the fold grasps there). Diagonals alternate as in the patches.

**State.** `WrapSheetState`: vertex positions in the box frame (the sheet turns with the box on
the turntable, so a turn maps it between box frames without touching it: `world_positions`),
the plastic bend state per hinge (keyed by the global edge list `WrapSheet.edges`, not by
MuJoCo's edge order, which differs between region scenes), the plastic membrane state per
triangle when MuJoCo keeps one, the tear latch, and a digest of the mesh so that a state is never
applied to another sheet. The vertices under the box footprint are *clamped* (box on table).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace

import numpy as np

from paperwrap.config import CellConfig
from paperwrap.config.cell import yaw_rotation
from paperwrap.sim.mesh import SheetMesh, fold_refined_axis, grid_mesh
from paperwrap.task.plan import PlanError, minimum_sheet_size

__all__ = [
    "WrapSheet",
    "WrapSheetState",
    "box_edge_lines",
    "check_sheet_covers",
    "corner_creases",
]


def check_sheet_covers(
    box_size: tuple[float, float, float], sheet_size: tuple[float, float]
) -> None:
    """Raise PlanError naming the short dimension if the sheet cannot wrap the box."""
    L, W, H = box_size
    sx, sy = sheet_size
    min_x, min_y = minimum_sheet_size((L, W, H))
    short = []
    if sx < min_x - 1e-12:
        short.append(
            f"sheet x ({sx:.3f} m, along the box length) is {min_x - sx:.3f} m short: the end "
            f"flaps must reach up the end faces, sheet x ≥ L + 2·H = {min_x:.3f} m"
        )
    if sy < min_y - 1e-12:
        short.append(
            f"sheet y ({sy:.3f} m, around the box) is {min_y - sy:.3f} m short: the long flaps "
            f"must go up both sides and overlap on the top, sheet y ≥ 2·(W + H) + overlap = "
            f"{min_y:.3f} m"
        )
    if short:
        raise PlanError(
            f"the sheet does not cover the box {L:.3f} × {W:.3f} × {H:.3f} m: "
            + "; ".join(short)
            + f". Minimum sheet size: ({min_x:.3f}, {min_y:.3f}) m"
        )


def box_edge_lines(
    box_size: tuple[float, float, float], sheet_size: tuple[float, float]
) -> dict[str, tuple[str, float, float, float]]:
    """The 12 box edges projected on the flat sheet: name → (axis, value, lo, hi).

    ``axis`` "u" is the line u = value for lo ≤ v ≤ hi, "v" the line v = value, lo ≤ u ≤ hi.
    """
    L, W, H = box_size
    sx, sy = sheet_size
    e, f = 0.5 * (sx - L), 0.5 * (sy - W)
    return {
        "bottom -y": ("v", f, e, sx - e),
        "bottom +y": ("v", sy - f, e, sx - e),
        "bottom -x": ("u", e, f, sy - f),
        "bottom +x": ("u", sx - e, f, sy - f),
        "top -y": ("v", f - H, e, sx - e),
        "top +y": ("v", sy - f + H, e, sx - e),
        "top -x": ("u", e - H, f, sy - f),
        "top +x": ("u", sx - e + H, f, sy - f),
        "vertical -x -y": ("u", e, f - H, f),
        "vertical +x -y": ("u", sx - e, f - H, f),
        "vertical -x +y": ("u", e, sy - f, sy - f + H),
        "vertical +x +y": ("u", sx - e, sy - f, sy - f + H),
    }


def corner_creases(
    box_size: tuple[float, float, float], sheet_size: tuple[float, float]
) -> dict[str, tuple[tuple[float, float], tuple[float, float]]]:
    """The 45° creases of the caramel ends on the flat sheet: name → ((u0, v0), (u1, v1)).

    At each top corner of the box the long flap's part beyond the end face meets the end face
    with 90° of sheet too much: the side wall's part and the top wall's part each lay a 45°
    sector on the end face, and the 90° between them stand out as the ear, a double layer whose
    ridge is the top long edge's line continued beyond the box (a mesh row). The two lines that
    bound the ear run from the corner (u = e, v = f − H at −x −y) at 45°, one into the top
    wall's part ("top") and one down the side wall's ("side"), over a = min(e, H, W/2), the
    ear's length (docs/wrap_plan.md, CT2). From the bottom corner of the same vertical edge a
    third runs up the side wall ("bottom"): the side wall pushed in lies on the end face as the
    triangle between "side" and "bottom" (the plan's side triangle, apex at mid-height), and
    its part below "bottom" goes with the end flap, as a hand-wrapped end's bottom flap.
    """
    L, W, H = box_size
    sx, sy = sheet_size
    e, f = 0.5 * (sx - L), 0.5 * (sy - W)
    a = min(e, H, 0.5 * W)
    out = {}
    for end, uc, du in (("-x", e, -1.0), ("+x", sx - e, 1.0)):
        for side, vc, dv in (("-y", f - H, 1.0), ("+y", sy - f + H, -1.0)):
            # dv points from the top corner down the side wall (towards the bottom edge).
            vb = vc + dv * H  # the bottom corner
            out[f"{end} {side} side"] = ((uc, vc), (uc + du * a, vc + dv * a))
            out[f"{end} {side} top"] = ((uc, vc), (uc + du * a, vc - dv * a))
            out[f"{end} {side} bottom"] = ((uc, vb), (uc + du * a, vb - dv * a))
    return out


def _axis(
    length: float,
    folds: tuple[float, ...],
    fine: float,
    coarse: float,
    band: float,
    uniform: tuple[tuple[float, float, float], ...] = (),
):
    """Node coordinates on [0, length], a node on every fold and at the middle (symmetric).

    Each ``uniform`` interval (lo, hi, step) on the lower half gets nodes ``step`` apart (the
    corner squares, where the 45° creases must run through cell corners).
    """
    half = 0.5 * length
    lo = tuple(x for x in folds if x <= half)
    left, _ = fold_refined_axis(half, lo, fine, coarse, band)
    for a, b, step in uniform:
        n = round((b - a) / step)
        inner = np.linspace(a, b, n + 1)
        keep = left[(left < a - 0.5 * fine) | (left > b + 0.5 * fine)]
        left = np.unique(np.concatenate([keep, inner]))
    nodes = np.concatenate([left, length - left[::-1][1:]])
    return nodes


@dataclass(frozen=True)
class WrapSheetState:
    """The whole sheet at one moment of the wrap (what carries from subtask to subtask)."""

    positions: np.ndarray  # (nvert, 3) in the box frame (turntable at 0)
    edge_plastic: np.ndarray  # (nedge,) plastic bend per global hinge (WrapSheet.edges)
    elem_plastic: np.ndarray  # (ntri, k) plastic membrane state per triangle (k = 0 if none)
    torn: bool
    mesh_digest: str
    # (nvert,) bool: vertices taped to the box where a fold laid them (held from then on)
    taped: np.ndarray
    history: tuple[str, ...] = ()  # the subtasks that made it, in order

    def with_update(self, **changes) -> WrapSheetState:
        return replace(self, **changes)


@dataclass(frozen=True, eq=False)
class WrapSheet:
    """The mesh of one whole sheet for a box, its flat layout and clamped vertices."""

    box_size: tuple[float, float, float]
    size: tuple[float, float]  # (sx, sy)
    mesh: SheetMesh
    edges: np.ndarray  # (nedge, 2) sorted vertex pairs, every triangle side once
    edge_index: dict  # (i, j) with i < j → row of `edges`
    clamped: np.ndarray  # (nvert,) bool: under the box footprint
    lines_u: tuple[float, ...]  # u of the node columns on box-edge lines
    lines_v: tuple[float, ...]
    radius: float  # the paper's contact radius (flat sheet at z = radius)
    ends: bool = False  # the ends' mesh: the corner creases are lines of mesh edges

    @staticmethod
    def for_cell(
        cfg: CellConfig, size: tuple[float, float] | None = None, ends: bool = False
    ) -> WrapSheet:
        """The sheet of ``cfg`` (``cfg.sheet.size`` unless ``size`` is given) round ``cfg.box``.

        ``ends``: the mesh the ends' subtasks fold (the wrap remeshes to it after the long
        sides, sim/wrap_remesh.py): equal spacing in u and v over the corner squares, each
        cell's diagonal there along the 45° creases (`corner_creases`). The long sides keep
        the mesh they were measured on: their taut folds sit at the tear margin at the box's
        corners, and the squares' sub-millimetre node shifts flip FT-2 to a tear
        (docs/notes/2026-12-22-whole-sheet.md, seventh session).

        Raises PlanError when the sheet is too small for the box (names the short dimension).
        """
        L, W, H = cfg.box.size
        sx, sy = size if size is not None else cfg.sheet.size
        check_sheet_covers((L, W, H), (sx, sy))
        sh = cfg.sheet
        e, f = 0.5 * (sx - L), 0.5 * (sy - W)
        lines_u = (e - H, e, sx - e, sx - e + H)
        lines_v = (f - H, f, sy - f, sy - f + H)
        squares_u: tuple[tuple[float, float, float], ...] = ()
        squares_v: tuple[tuple[float, float, float], ...] = ()
        creases: tuple = ()
        if ends:  # the corner squares of the 45° creases: equal spacing in u and v
            a = min(e, H, 0.5 * W)
            # Nearest the fine spacing, an even count: the side wall's two creases cross at a
            # node, not inside a cell (a cell has one diagonal).
            step = a / max(2, 2 * round(a / (2 * sh.spacing_fine)))
            squares_u = ((e - a, e, step),)
            squares_v = ((f - H - a, f - H, step), (f - H, f - H + min(a, H), step))
            creases = tuple(corner_creases((L, W, H), (sx, sy)).values())
        u = _axis(sx, lines_u, sh.spacing_fine, sh.spacing_along_fold, sh.fold_band, squares_u)
        v = _axis(sy, lines_v, sh.spacing_fine, sh.spacing_coarse, sh.fold_band, squares_v)
        # Snap the line nodes exactly (the halves are mirrored, so a float off by 1 ulp).
        for axis, lines in ((u, lines_u), (v, lines_v)):
            for x in lines:
                axis[int(np.argmin(np.abs(axis - x)))] = x
        mesh = grid_mesh(u, v, diagonal_lines=creases)
        edges = _edges(mesh.triangles)
        uu, vv = mesh.uv[:, 0], mesh.uv[:, 1]
        tol = 1e-9
        clamped = (uu >= e - tol) & (uu <= sx - e + tol) & (vv >= f - tol) & (vv <= sy - f + tol)
        return WrapSheet(
            box_size=(L, W, H),
            size=(sx, sy),
            mesh=mesh,
            edges=edges,
            edge_index={(int(a), int(b)): k for k, (a, b) in enumerate(edges)},
            clamped=clamped,
            lines_u=lines_u,
            lines_v=lines_v,
            radius=cfg.physics.paper_radius,
            ends=ends,
        )

    @property
    def nvert(self) -> int:
        return len(self.mesh.uv)

    @property
    def digest(self) -> str:
        """Identifies the mesh (node coordinates and triangles): states carry it."""
        h = hashlib.sha256()
        h.update(np.round(self.mesh.uv, 9).tobytes())
        h.update(self.mesh.triangles.astype(np.int64).tobytes())
        return h.hexdigest()[:16]

    @property
    def flap(self) -> float:
        """Length of each long flap from the bottom edge to the free edge (f)."""
        return 0.5 * (self.size[1] - self.box_size[1])

    @property
    def end(self) -> float:
        """Length of each end flap beyond the end face (e)."""
        return 0.5 * (self.size[0] - self.box_size[0])

    def flat_box(self) -> np.ndarray:
        """(nvert, 3) flat layout in the box frame: on the table, the box in the middle.

        The sheet on and outside the footprint's edge lines lies ``radius`` (its collision
        radius) further out than its (u, v), as it lies ``radius`` above the table: on the
        line itself, the triangles from the clamped edge row to the free sheet would sit
        ``radius`` inside the box's side, and the box's contacts on them (2.5e16 N, on
        triangles of one or two pinned vertices) push their free vertices about, as they did
        in the fold patch (docs/notes/2026-12-22-wrist-sensor.md). Inside the footprint the
        clamped sheet is pinned, and contacts on its all-pinned triangles act on nothing.
        """
        sx, sy = self.size
        L, W, _ = self.box_size
        e, f = (sx - L) / 2, (sy - W) / 2
        uu, vv = self.mesh.uv[:, 0], self.mesh.uv[:, 1]
        tol = 1e-9
        r = self.radius
        out = np.zeros((self.nvert, 3))
        out[:, 0] = uu - sx / 2 - r * (uu <= e + tol) + r * (uu >= sx - e - tol)
        out[:, 1] = vv - sy / 2 - r * (vv <= f + tol) + r * (vv >= sy - f - tol)
        out[:, 2] = r
        return out

    def initial_state(self, n_elem_plastic: int = 0) -> WrapSheetState:
        """The sheet flat under the box, nothing creased, not torn."""
        return WrapSheetState(
            positions=self.flat_box(),
            edge_plastic=np.zeros(len(self.edges)),
            elem_plastic=np.zeros((len(self.mesh.triangles), n_elem_plastic)),
            torn=False,
            mesh_digest=self.digest,
            taped=np.zeros(self.nvert, dtype=bool),
        )

    def check_state(self, state: WrapSheetState) -> WrapSheetState:
        """The state, if it belongs to this sheet; ValueError otherwise."""
        if state.mesh_digest != self.digest or state.positions.shape != (self.nvert, 3):
            raise ValueError(
                f"sheet state of mesh {state.mesh_digest} ({state.positions.shape[0]} vertices) "
                f"does not belong to this sheet (mesh {self.digest}, {self.nvert} vertices): "
                "a state maps only onto the sheet it was made on"
            )
        if state.taped.shape != (self.nvert,):
            raise ValueError(
                f"sheet state tapes {state.taped.shape} vertices, the mesh has {self.nvert}"
            )
        if len(state.edge_plastic) != len(self.edges):
            raise ValueError(
                f"sheet state has {len(state.edge_plastic)} hinge entries, the mesh "
                f"{len(self.edges)}"
            )
        return state

    def world_positions(self, state: WrapSheetState, centre: np.ndarray, yaw: float) -> np.ndarray:
        """The state's vertices in the world with the box frame at ``centre``, yawed ``yaw``."""
        self.check_state(state)
        return np.asarray(centre) + state.positions @ yaw_rotation(yaw).T

    def box_positions(self, world: np.ndarray, centre: np.ndarray, yaw: float) -> np.ndarray:
        """World vertex positions back to the box frame (inverse of `world_positions`)."""
        return (np.asarray(world) - np.asarray(centre)) @ yaw_rotation(yaw)

    def column(self, u: float) -> int:
        return int(np.argmin(np.abs(self.mesh.u - u)))

    def row(self, v: float) -> int:
        return int(np.argmin(np.abs(self.mesh.v - v)))


def _edges(triangles: np.ndarray) -> np.ndarray:
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    e = np.sort(e, axis=1)
    return np.unique(e, axis=0)
