"""What the paper is doing, read off the simulated sheet: tear, crease, wrinkle.

- **Tear**: the St-Venant–Kirchhoff membrane tension of each triangle (the same constitutive law
  MuJoCo integrates), as the largest principal value of the plane-stress resultant in N/m, and
  the edge strain. A triangle above the calibrated tear tension (sim/calibration.py) or an edge
  beyond the paper's strain at break tears the sheet. MuJoCo has no fracture, so a tear latches
  for the rest of the episode.
- **Crease**: plastic bending on the fold line, set only by pressing (sim/crease.py: the tool's
  line load on the fold line gates MuJoCo's bend plasticity after every physics step). Every
  step reports the plastic bend state summed on the fold-line hinges; the outcome reads the
  *retained fold angle*: the sheet, with its plastic state, is released in a copy of the patch
  without gravity, contacts or tools and left to spring back; the fold angle that stays is the
  crease. A crease that springs back is not a crease.
- **Wrinkle**: off the fold bands, the RMS dihedral angle of the worked flap's hinges and the RMS
  stand-off of its vertices from the face it should lie on, measured after the tool released it
  and the sheet settled.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from paperwrap.config import CellConfig, PaperMaterial
from paperwrap.sim.contacts import contact_forces
from paperwrap.sim.crease import (
    MAX_KEPT_BEND,
    crack_line_load,
    crease_constants,
    crease_fraction,
    crease_model,
    full_crease_load,
    hinge_bend_stiffness,
    onset_line_load,
    point_segment_distance,
)
from paperwrap.sim.membrane import membrane_tension, rest_inverse, rest_triangles
from paperwrap.sim.scene import PatchGeometry
from paperwrap.step_path import step_path

__all__ = [
    "WRINKLE_DIHEDRAL_RMS_DEG",
    "WRINKLE_STANDOFF_RMS_M",
    "PaperMonitor",
    "PaperState",
    "dihedral_angles",
    "membrane_tension",
    "rest_inverse",
]

# Visible-wrinkle criterion. A taut folded flap has an RMS hinge angle of 3–4° off the fold
# bands (measured, all papers); slack of 1.5–3 cm in the fold raises it to 10–23°. A wave a
# person calls a wrinkle bends hinges by tens of degrees: 12° RMS defines "wrinkled".
WRINKLE_DIHEDRAL_RMS_DEG = 12.0
WRINKLE_STANDOFF_RMS_M = 0.004  # reported; see PaperState.wrinkled
# A crease is formed when the sheet, released, keeps at least this fraction of the fold angle.
CREASE_RETAINED_FRACTION = 0.25
TEAR_PERSISTENCE_STEPS = 2
# The springback read runs on until the fold angle moves less than SPRINGBACK_TOL_DEG over
# SPRINGBACK_CHECK_S, for at most SPRINGBACK_MAX_S (BS 6965-1 reads crease recovery after 15 s;
# the patches are still by 1.5 s, the whole sheet's regions by 3-6 s).
SPRINGBACK_CHECK_S = 0.5
SPRINGBACK_TOL_DEG = 0.1
SPRINGBACK_MAX_S = 6.0
FOLD_SIDE_WIDTH = 0.03  # m, strip beyond the fold band whose normal the fold angle reads


def dihedral_angles(x: np.ndarray, edges: np.ndarray, flaps: np.ndarray) -> np.ndarray:
    """Unsigned dihedral angle [rad] at each interior edge (0 = flat); NaN on boundary edges."""
    a, b = x[edges[:, 0]], x[edges[:, 1]]
    interior = (flaps[:, 0] >= 0) & (flaps[:, 1] >= 0)
    c = x[np.where(interior, flaps[:, 0], 0)]
    d = x[np.where(interior, flaps[:, 1], 0)]
    e = b - a
    n1 = np.cross(e, c - a)
    n2 = np.cross(d - a, e)
    denom = np.linalg.norm(n1, axis=1) * np.linalg.norm(n2, axis=1)
    cos = np.einsum("ij,ij->i", n1, n2) / np.maximum(denom, 1e-30)
    ang = np.arccos(np.clip(cos, -1.0, 1.0))
    return np.where(interior, ang, np.nan)


def signed_bends(
    x: np.ndarray, edges: np.ndarray, flaps: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(unsigned dihedral angle [rad], its sign) at interior hinges: the sign of
    (n1 × n2)·e on the edge and flap order, which is the sign MuJoCo gives a hinge's bend."""
    a, b, c, d = x[edges[:, 0]], x[edges[:, 1]], x[flaps[:, 0]], x[flaps[:, 1]]
    axis = b - a
    n1 = np.cross(axis, c - a)
    n2 = np.cross(d - a, axis)
    sign = np.sign(np.einsum("ij,ij->i", np.cross(n1, n2), axis))
    return dihedral_angles(x, edges, flaps), sign


@dataclass(frozen=True)
class PaperState:
    """The paper's state at one instant (all read off the simulation)."""

    peak_tension: float  # N/m, largest triangle membrane tension
    tear_tension: float  # N/m, calibrated threshold
    max_strain: float  # largest edge strain
    torn: bool  # latched since the episode started
    fold_plastic: float  # MuJoCo plastic bend state summed on the fold line (raw units)
    wrinkle_dihedral_rms_deg: float
    wrinkle_standoff_rms_m: float

    @property
    def tear_ratio(self) -> float:
        return self.peak_tension / self.tear_tension

    @property
    def wrinkled(self) -> bool:
        """Waviness of the flap off the fold bands.

        The stand-off from the face is reported beside it but does not decide: a released flap
        that is not yet creased springs off its face smoothly (measured: 1–4 cm on every paper),
        which is springback, not a wrinkle.
        """
        return self.wrinkle_dihedral_rms_deg > WRINKLE_DIHEDRAL_RMS_DEG

    def as_dict(self) -> dict[str, float | bool]:
        d = asdict(self)
        d["wrinkled"] = self.wrinkled
        d["tear_ratio"] = self.tear_ratio
        return d


class PaperMonitor:
    """Computes PaperState for one compiled cell; holds the tear latch."""

    def __init__(self, cfg: CellConfig, model: mujoco.MjModel, patch: PatchGeometry) -> None:
        from paperwrap.sim.calibration import load_calibration  # below: calibration needs
        # only paperwrap.sim.membrane, not this module

        self.cfg = cfg
        self.model = model
        self.patch = patch
        mat = cfg.paper
        self.mat = mat
        self.tear_threshold = load_calibration().tear_tension(mat, cfg.sheet.spacing_fine)
        adr = model.flex_edgeadr[0]
        n = model.flex_edgenum[0]
        self.edges = model.flex_edge.reshape(-1, 2)[adr : adr + n].copy()
        self.flaps = model.flex_edgeflap.reshape(-1, 2)[adr : adr + n].copy()
        self.length0 = model.flexedge_length0[adr : adr + n].copy()
        mesh = patch.mesh
        # The flex's own rest shape: congruent to (u, v) on every patch, but the whole sheet
        # lays its edge rows out a collision radius off the box (WrapSheet.flat_box).
        self.rest_tri = rest_triangles(patch.flat_positions, mesh.triangles)
        self.dm_inv = rest_inverse(self.rest_tri)
        # The fold line as a segment in (u, v): a point's distance across it (`across`) and
        # its place along it (`along`). For a fold row both are exactly v - fold_v and u - lo.
        p0, p1 = patch.fold_segment()
        length = float(np.linalg.norm(p1 - p0))
        t = (p1 - p0) / length
        nrm = np.array([-t[1], t[0]])

        def across(u: np.ndarray, v: np.ndarray) -> np.ndarray:
            return (u - p0[0]) * nrm[0] + (v - p0[1]) * nrm[1]

        def along(u: np.ndarray, v: np.ndarray) -> np.ndarray:
            return (u - p0[0]) * t[0] + (v - p0[1]) * t[1]

        u, v = mesh.uv[:, 0], mesh.uv[:, 1]
        d_vert, s_vert = across(u, v), along(u, v)
        # The reads' extent along the fold (the segment; for a row, PatchGeometry.fold_span).
        span_vert = (s_vert >= -1e-9) & (s_vert <= length + 1e-9)
        span_edge = span_vert[self.edges].all(axis=1)
        self._span_tri = span_vert[mesh.triangles].all(axis=1)
        on_line = np.isclose(d_vert, 0.0)
        self.fold_edges = np.flatnonzero(on_line[self.edges].all(axis=1) & span_edge)
        # Triangle centroids across the fold line (fold_angle's sides).
        self._tri_across = across(
            mesh.uv[mesh.triangles, 0].mean(axis=1), mesh.uv[mesh.triangles, 1].mean(axis=1)
        )
        # Wrinkle hinges: interior edges of the face rows, away from every fold band.
        band = cfg.sheet.fold_band + 1e-9
        folds = mesh.v[list(mesh.fold_rows)]
        folds_u = mesh.u[list(mesh.fold_cols)]
        eu, ev = u[self.edges].mean(axis=1), v[self.edges].mean(axis=1)

        def away(pu: np.ndarray, pv: np.ndarray) -> np.ndarray:
            out = np.all(np.abs(pv[:, None] - folds[None, :]) > band, axis=1)
            if len(folds_u):
                out &= np.all(np.abs(pu[:, None] - folds_u[None, :]) > band, axis=1)
            return out

        def on_face(pu: np.ndarray, pv: np.ndarray) -> np.ndarray:
            if patch.face_region is not None:
                ulo, uhi, vlo, vhi = patch.face_region
                return (pu >= ulo) & (pu <= uhi) & (pv >= vlo) & (pv <= vhi)
            lo, hi = mesh.v[patch.face_rows[0]], mesh.v[patch.face_rows[1] - 1]
            return (pv >= lo) & (pv <= hi)

        interior = (self.flaps[:, 0] >= 0) & (self.flaps[:, 1] >= 0)
        self.wrinkle_edges = np.flatnonzero(away(eu, ev) & interior & on_face(eu, ev) & span_edge)
        self.face_verts = np.flatnonzero(
            away(u, v) & on_face(u, v) & ~patch.pinned & ~patch.held & span_vert
        )
        # The tear latch reads this at every physics step: compiled unless the reference path
        # is asked for (paperwrap.step_path).
        self._compiled = step_path() == "compiled"
        if self._compiled:
            from paperwrap.sim.sheet_kernels import tension_and_strain

            self._kernel = tension_and_strain
            self._tris = np.ascontiguousarray(mesh.triangles, dtype=np.int64)
            self._e0 = np.ascontiguousarray(self.edges[:, 0], dtype=np.int64)
            self._e1 = np.ascontiguousarray(self.edges[:, 1], dtype=np.int64)
            self.dm_inv = np.ascontiguousarray(self.dm_inv)
            self.length0 = np.ascontiguousarray(self.length0)
            from paperwrap.sim.sheet_kernels import dihedral_rms_deg

            self._dihedral = dihedral_rms_deg
            hinge = self.edges[self.wrinkle_edges]
            flap = self.flaps[self.wrinkle_edges]
            self._wrinkle_hinges = tuple(
                np.ascontiguousarray(a, dtype=np.int64)
                for a in (hinge[:, 0], hinge[:, 1], flap[:, 0], flap[:, 1])
            )
        self.plastic_adr = int(model.flex_plasticadr[0])
        self._stretch_plastic = bool(model.flex_plasticmode[0] & 2) and self.plastic_adr >= 0
        self._flat_tri = self.rest_tri.copy()
        # Squared flat rest length of each triangle's local edge e (opposite vertex e), the
        # lengths MuJoCo's plastic stretch state changes.
        f = self._flat_tri
        self._flat_sq = np.stack(
            [np.sum((f[:, a] - f[:, b]) ** 2, axis=1) for a, b in ((1, 2), (2, 0), (0, 1))],
            axis=1,
        )
        self._rest_moved = False
        self.bend_adr = self.plastic_adr + (
            3 * int(model.flex_elemnum[0]) if model.flex_plasticmode[0] & 2 else 0
        )
        # Crease hinges: the interior edges across which `fold_angle` reads this scene's fold
        # (the fold band and the strips beside it), so that every bend the reading sees is
        # under the crease model; the fold line itself: the fold row's vertices in order.
        reach = cfg.sheet.fold_band + FOLD_SIDE_WIDTH + 1e-9
        self.crease_edges = np.flatnonzero(interior & (np.abs(across(eu, ev)) <= reach) & span_edge)
        row = np.flatnonzero(on_line & span_vert)
        self.fold_verts = row[np.argsort(s_vert[row])]
        self.crease_width_per_t, self.load_time_constant = crease_constants()
        self._dt = float(model.opt.timestep)
        self._tool: tuple | None = None
        self.pressing = crease_model() == "pressing"
        self._phi = np.ones(len(self.edges))  # the gate's crease fraction per hinge (1 = free)
        self._loaded = np.zeros(len(self.crease_edges), dtype=np.bool_)
        interior_crease = (self.flaps[self.crease_edges] >= 0).all(axis=1)
        self._set_edges = self.crease_edges[interior_crease]  # the set's hinges (two flaps)
        self._set_rows = np.flatnonzero(interior_crease)  # their rows in crease_edges
        self._bend_k = hinge_bend_stiffness(
            mat, mesh.uv, self.edges[self._set_edges], self.flaps[self._set_edges]
        )
        self._set_hinges = (
            np.ascontiguousarray(self.edges[self._set_edges], dtype=np.int64),
            np.ascontiguousarray(self.flaps[self._set_edges], dtype=np.int64),
        )
        if self._compiled:
            from paperwrap.sim import sheet_kernels

            self._kernels = sheet_kernels
        self._nominal_material = mat
        self._nominal_tear = self.tear_threshold
        self._nominal_bend_k = self._bend_k.copy()
        self._derive_loads(mat)
        self.reset()

    def set_material_scales(
        self, young: float = 1.0, strength: float = 1.0, thickness: float = 1.0
    ) -> None:
        """Read the sheet as the nominal paper with its modulus, strength and thickness scaled
        (an episode's material spread, whose compiled stiffness the environment scales the same
        way): the tear threshold (strength per width ∝ strength · t, on the nominal
        calibration), the membrane tension read (∝ E t), the set's bend stiffness (∝ E t³) and
        the crease model's onset (∝ E t), full-crease and crack loads (∝ strength · t). Each
        call starts from the nominal paper, so scales do not compound."""
        for name, k in (("young", young), ("strength", strength), ("thickness", thickness)):
            if not (math.isfinite(k) and 0.5 <= k <= 2.0):
                raise ValueError(f"{name} scale {k} is outside 0.5-2 (a spread about the paper)")
        base = self._nominal_material
        self.mat = base.model_copy(
            update={
                "young": base.young * young,
                "thickness": base.thickness * thickness,
                "tensile_strength": base.tensile_strength * strength * thickness,
            }
        )
        self.tear_threshold = self._nominal_tear * strength * thickness
        self._bend_k = self._nominal_bend_k * young * thickness**3
        self._derive_loads(self.mat)

    def _derive_loads(self, mat: PaperMaterial) -> None:
        """What the reads take from the material: the membrane stiffness of the tension read,
        (q0, q1, t, ε_y) of crease.crease_fraction for the compiled set, and the crack load (a
        press's fold line cracks past the load that takes the crease zone's section to its full
        plastic moment at the tensile strength, sim/crease.crack_line_load)."""
        self._k = mat.young * mat.thickness / (1.0 - mat.poisson**2)
        self._set_constants = (
            onset_line_load(mat, self.crease_width_per_t),
            full_crease_load(mat, self.crease_width_per_t),
            mat.thickness,
            mat.yield_strain,
        )
        self.crack_load = crack_line_load(mat, self.crease_width_per_t)

    def attach_tool(self, tool_geoms: np.ndarray, pad_geoms: np.ndarray, zone: float) -> None:
        """The geoms that press the fold line (their contacts load it), the pad boxes whose
        extent along the fold is the contact length, and the crease zone's half-width [m]."""
        self._tool = (np.asarray(tool_geoms), np.asarray(pad_geoms), float(zone))
        self._is_tool = np.zeros(self.model.ngeom, dtype=np.bool_)
        self._is_tool[np.asarray(tool_geoms)] = True

    def reset(self) -> None:
        n = len(self.crease_edges)
        self.crease_load = np.zeros(n)  # N/m, filtered line load on each crease hinge
        self.crease_load_max = np.zeros(n)  # N/m, its largest value so far
        self.line_load = 0.0  # N/m, this step's line load on the fold line (unfiltered)
        self.torn = False
        self.torn_at_grasp = False
        self.cracked = False  # the torn latch set by a press cracking the fold line
        self._over = 0
        self.peak_since_read = 0.0
        self.strain_since_read = 0.0

    def plastic_before_step(self, data: mujoco.MjData) -> np.ndarray | None:
        """The bend plastic state before a physics step (for `gate_plastic` after it)."""
        if self.plastic_adr < 0 or not self.pressing:
            return None
        return data.plastic[self.bend_adr : self.bend_adr + len(self.edges)].copy()

    def gate_plastic(self, data: mujoco.MjData, before: np.ndarray | None) -> None:
        """After a physics step: measure the line load, then accept MuJoCo's new plastic bend
        on the fold band's hinges only up to the crease fraction the load has pressed
        (sim/crease.py)."""
        if before is None:
            return
        if self._tool is not None and self.patch.kind in ("press", "pinch"):
            self._update_line_load(data)
            if (
                self.patch.kind == "press"
                and len(self.crease_load)
                and self.crease_load.max() > self.crack_load
            ):
                # A pinch squeezes the fold's two leaves flat onto each other, which bounds
                # its curvature whatever the squeeze: only a press drives the fold line
                # against the box edge in the three-point bending of sim/crease.py.
                self.torn = self.cracked = True
        sl = slice(self.bend_adr, self.bend_adr + len(self.edges))
        after = data.plastic[sl]
        if self._compiled:  # the same gate in one loop, in place on MuJoCo's plastic state
            if len(self.crease_edges):
                self._phi[self.crease_edges] = crease_fraction(
                    self.crease_load_max, self.mat, self.crease_width_per_t
                )
            self._kernels.gate_plastic(before, after, self._phi)
        elif (after != before).any():
            self._gate_reference(before, after, sl, data)
        self._set_pressed_bend(data)

    def _gate_reference(
        self, before: np.ndarray, after: np.ndarray, sl: slice, data: mujoco.MjData
    ) -> None:
        """The numpy reference of sheet_kernels.gate_plastic."""
        # Off the fold band MuJoCo's plasticity stands (a buckle in thick paper kinks for good);
        # on it the mesh cannot resolve a fold's radius, and the crease model decides.
        phi = np.ones(len(self.edges))
        if len(self.crease_edges):
            phi[self.crease_edges] = crease_fraction(
                self.crease_load_max, self.mat, self.crease_width_per_t
            )
        a0, a1 = np.abs(before), np.abs(after)
        same = (np.sign(after) == np.sign(before)) | (before == 0.0)
        grow = same & (a1 > a0)
        flip = ~same
        gated = after.copy()
        gated[grow] = np.sign(after[grow]) * np.maximum(a0[grow], phi[grow] * a1[grow])
        gated[flip] = np.sign(after[flip]) * phi[flip] * a1[flip]
        data.plastic[sl] = gated

    def _set_pressed_bend(self, data: mujoco.MjData) -> None:
        """The crease model's set (sim/crease.py): each hinge under load keeps φ of its bend."""
        if not len(self._set_edges):
            return
        if self._compiled:
            e, f = self._set_hinges
            self._kernels.set_pressed_bend(
                data.flexvert_xpos, data.plastic, self.bend_adr, self.crease_load,
                self._set_rows, self._set_edges, e[:, 0], e[:, 1], f[:, 0], f[:, 1],
                self._bend_k, *self._set_constants, MAX_KEPT_BEND,
            )  # fmt: skip
            return
        phi = crease_fraction(self.crease_load[self._set_rows], self.mat, self.crease_width_per_t)
        on = phi > 0.0
        if not on.any():
            return
        idx = self._set_edges[on]
        bend, sign = signed_bends(data.flexvert_xpos, self.edges[idx], self.flaps[idx])
        target = self._bend_k[on] * np.tan(np.minimum(phi[on] * bend, MAX_KEPT_BEND))
        adr = self.bend_adr + idx
        p = data.plastic[adr]
        raise_it = ((np.sign(p) == sign) | (p == 0.0)) & (sign != 0.0) & (target > np.abs(p))
        data.plastic[adr] = np.where(raise_it, sign * target, p)

    def _update_line_load(self, data: mujoco.MjData) -> None:
        tool, pads, zone = self._tool
        x = data.flexvert_xpos
        q = 0.0
        loaded = np.zeros(len(self.crease_edges), dtype=bool)
        if data.ncon and self._compiled:
            n, con = data.ncon, data.contact
            fv = x[self.fold_verts]
            e = self.edges[self.crease_edges]
            force = self._kernels.fold_line_force(
                con.geom[:n], con.pos[:n], con.frame[:n], con.efc_address[:n], con.dim[:n],
                data.efc_force, self._is_tool, fv, x[e[:, 0]], x[e[:, 1]], zone,
                self.patch.kind == "pinch", self._loaded,
            )  # fmt: skip
            if force > 0.0:
                q = force / self._contact_length(data, pads, fv[-1] - fv[0])
                loaded = self._loaded
        elif data.ncon:
            cf = contact_forces(self.model, data)
            is_tool = np.isin(cf.geom, tool)
            hit = is_tool[:, 0] ^ is_tool[:, 1]
            if self.patch.kind == "pinch":
                # A force grip's pads meet through the sheet (sim/builder._add_pinch_squeeze):
                # that contact squeezes the paper from both sides at once.
                hit = hit | (is_tool[:, 0] & is_tool[:, 1])
            if hit.any():
                pos, force = cf.pos[hit], cf.normal[hit]
                if self.patch.kind == "pinch":
                    force = np.where(is_tool[hit, 0] & is_tool[hit, 1], 2.0 * force, force)
                fv = x[self.fold_verts]
                d_fold = point_segment_distance(pos, fv[:-1], fv[1:]).min(axis=1)
                near = d_fold <= zone
                if near.any():
                    length = self._contact_length(data, pads, fv[-1] - fv[0])
                    if self.patch.kind == "pinch":
                        # Squeezed from both sides: each side carries the load.
                        q = float(force[near].sum()) / (2.0 * length)
                    else:
                        # A press loads the fold with the net force the tool puts on it: a
                        # vertex caught between the shut pads is squeezed, not pressed, and
                        # its two contacts cancel.
                        side = np.where(is_tool[hit, 0], 1.0, -1.0)[near]
                        net = (side * force[near]) @ cf.direction[hit][near]
                        q = float(np.linalg.norm(net)) / length
                    e = self.edges[self.crease_edges]
                    d_hinge = point_segment_distance(pos[near], x[e[:, 0]], x[e[:, 1]])
                    loaded = (d_hinge <= zone).any(axis=0)
        self.line_load = q
        alpha = min(1.0, self._dt / self.load_time_constant)
        self.crease_load += alpha * (np.where(loaded, q, 0.0) - self.crease_load)
        np.maximum(self.crease_load_max, self.crease_load, out=self.crease_load_max)

    def _contact_length(self, data: mujoco.MjData, pads: np.ndarray, along: np.ndarray) -> float:
        """Extent [m] of the pad boxes along the fold direction (their union)."""
        f = along / max(float(np.linalg.norm(along)), 1e-12)
        lo, hi = np.inf, -np.inf
        for g in pads:
            R = data.geom_xmat[g].reshape(3, 3)
            c = float(data.geom_xpos[g] @ f)
            r = float(np.abs(R.T @ f) @ self.model.geom_size[g])
            lo, hi = min(lo, c - r), max(hi, c + r)
        return max(hi - lo, 1e-3)

    def _stretch_rest(self, data: mujoco.MjData) -> None:
        """Under the stretch yield, each triangle's rest shape from MuJoCo's plastic state.

        MuJoCo keeps per element and local edge (the edge opposite vertex 0, 1, 2) a change of
        the squared rest length; the tension read is the elastic part, against that rest.
        """
        n = len(self.patch.mesh.triangles)
        p = data.plastic[self.plastic_adr : self.plastic_adr + 3 * n].reshape(n, 3)
        flat = self._flat_tri  # (n, 3, 2)
        if not np.any(p):
            if self._rest_moved:  # a reset cleared the plastic state: back to the flat rest
                self.rest_tri = flat.copy()
                self.dm_inv[:] = rest_inverse(flat)
                self._rest_moved = False
            return
        self._rest_moved = True
        sq = self._flat_sq + p
        l0, l1, l2 = (np.sqrt(np.maximum(sq[:, k], 1e-18)) for k in range(3))
        # Vertex 0 at the origin, edge 0-1 (length l2) along x, vertex 2 from the other two.
        bx = (l2**2 + l1**2 - l0**2) / (2.0 * l2)
        by = np.sqrt(np.maximum(l1**2 - bx**2, 1e-18))
        rest = np.zeros((n, 3, 2))
        rest[:, 1, 0] = l2
        rest[:, 2, 0] = bx
        rest[:, 2, 1] = by
        self.rest_tri = rest
        self.dm_inv[:] = rest_inverse(rest)

    def _measure(self, x: np.ndarray) -> tuple[float, float]:
        if self._compiled:
            return self._kernel(
                x, self._tris, self.dm_inv, self._k, self.mat.poisson, self._e0, self._e1,
                self.length0,
            )  # fmt: skip
        tension = membrane_tension(
            self.rest_tri,
            x[self.patch.mesh.triangles],
            self.mat.young,
            self.mat.poisson,
            self.mat.thickness,
            self.dm_inv,
        )
        lengths = np.linalg.norm(x[self.edges[:, 0]] - x[self.edges[:, 1]], axis=1)
        return float(np.max(tension)), float(np.max(lengths / self.length0 - 1.0))

    def update_tear(self, data: mujoco.MjData) -> tuple[float, float]:
        """Check for a tear at the physics rate; returns (peak tension, max strain).

        A tear needs the limit exceeded on two consecutive physics steps: a one-step spike is
        the impulse of a contact snapping onto a milligram vertex, gone the next step.
        """
        if self._stretch_plastic:
            self._stretch_rest(data)
        peak, max_strain = self._measure(data.flexvert_xpos)
        if peak > self.tear_threshold or max_strain > self.mat.strain_at_break:
            self._over += 1
            if self._over >= TEAR_PERSISTENCE_STEPS:
                self.torn = True
        else:
            self._over = 0
        self.peak_since_read = max(self.peak_since_read, peak)
        self.strain_since_read = max(self.strain_since_read, max_strain)
        return peak, max_strain

    def read(self, data: mujoco.MjData) -> PaperState:
        """The paper's state now; tension and strain are the peaks since the last read."""
        x = data.flexvert_xpos
        if self.peak_since_read == 0.0:  # no physics step since the last read: read now
            self.peak_since_read, self.strain_since_read = self._measure(x)
        peak, max_strain = self.peak_since_read, self.strain_since_read
        self.peak_since_read = 0.0
        self.strain_since_read = 0.0
        fold_plastic = 0.0
        if self.plastic_adr >= 0:
            bend = data.plastic[self.bend_adr : self.bend_adr + len(self.edges)]
            fold_plastic = float(np.sum(np.abs(bend[self.fold_edges])))
        return PaperState(
            peak_tension=peak,
            tear_tension=self.tear_threshold,
            max_strain=max_strain,
            torn=self.torn,
            fold_plastic=fold_plastic,
            wrinkle_dihedral_rms_deg=self._dihedral_rms(x),
            wrinkle_standoff_rms_m=self._standoff_rms(x),
        )

    def _dihedral_rms(self, x: np.ndarray) -> float:
        if len(self.wrinkle_edges) == 0:
            return 0.0
        if self.pressing and self.patch.kind != "fold":
            # A fold holds its flap's end on the face, so a one-way bulge there is slack; past a
            # press's uncreased fold the flap springs off its face one way, which is no wrinkle.
            if self._compiled:
                return self._kernels.waviness_deg(x, *self._wrinkle_hinges)
            return self._waviness_deg(x)
        if self._compiled:
            return self._dihedral(x, *self._wrinkle_hinges)
        ang = dihedral_angles(x, self.edges[self.wrinkle_edges], self.flaps[self.wrinkle_edges])
        return float(np.degrees(np.sqrt(np.nanmean(ang**2))))

    def _waviness_deg(self, x: np.ndarray) -> float:
        """Two-signed RMS of the flap's hinge angles [deg]: √2 · min(RMS of the upward bends,
        RMS of the downward ones), signed on the mesh's consistent orientation.

        A wrinkle is a wave, bent both ways; an uncreased flap springing off its face curls
        one way (under the pressing crease model a thick flap does so over 20-30° per coarse
        hinge), which is springback and reads ~0 here. For a symmetric wave this equals the
        plain RMS, so the 12° threshold means the same.
        """
        ang, sign = signed_bends(x, self.edges[self.wrinkle_edges], self.flaps[self.wrinkle_edges])
        signed = np.nan_to_num(ang) * sign
        up = np.sqrt(np.mean(np.maximum(signed, 0.0) ** 2))
        down = np.sqrt(np.mean(np.maximum(-signed, 0.0) ** 2))
        return float(np.degrees(math.sqrt(2.0) * min(up, down)))

    def _standoff_rms(self, x: np.ndarray) -> float:
        if len(self.face_verts) == 0 or self.patch.kind == "pinch":
            return 0.0
        d = (x[self.face_verts] - self.patch.face_point) @ self.patch.face_normal
        return float(np.sqrt(np.mean(np.maximum(d, 0.0) ** 2)))

    def fold_angle(self, x: np.ndarray) -> float:
        """Fold angle [rad] at the fold line: between the sheet's mean normals on either side.

        The normals are area-weighted over the triangles just outside the fold band (within
        FOLD_SIDE_WIDTH of it), so the angle counts the bend across the whole band, 0 flat,
        π folded flat onto itself, whatever happens elsewhere in the flap.
        """
        mesh = self.patch.mesh
        band = self.cfg.sheet.fold_band
        cv = self._tri_across
        p = x[mesh.triangles]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])  # area-weighted normals
        below = (cv < -band) & (cv >= -band - FOLD_SIDE_WIDTH) & self._span_tri
        above = (cv > band) & (cv <= band + FOLD_SIDE_WIDTH) & self._span_tri
        # A short flap (an end flap only 1–2 cm over the top edge) may end inside the band:
        # then its outermost row of triangles is the side that is read.
        if not below.any() and cv.min() < 0:
            below = cv <= cv.min() + 1e-9
        if not above.any() and cv.max() > 0:
            above = cv >= cv.max() - 1e-9
        if not below.any() or not above.any():
            raise RuntimeError("the fold line has no sheet on one side")
        n1, n2 = n[below].sum(axis=0), n[above].sum(axis=0)
        cos = float(n1 @ n2 / (np.linalg.norm(n1) * np.linalg.norm(n2)))
        return math.acos(min(1.0, max(-1.0, cos)))

    def retained_fold_angle(
        self, data: mujoco.MjData, seconds: float = 1.5, *, converge: bool = True
    ) -> float:
        """Fold angle that stays when the sheet is released (springback test).

        The released copy springs back for ``seconds``, then on in steps of
        SPRINGBACK_CHECK_S until the angle moves less than SPRINGBACK_TOL_DEG over one (the
        angle before that step is the read) or SPRINGBACK_MAX_S have passed. A patch has
        sprung back by 1.5 s (the read equals the 6 s one to 0.01°); a region of the whole
        sheet springs on for seconds (1.5 s over-read its retained angle by ~5°).
        ``converge=False``: the read at ``seconds``, whatever it is.
        """
        model, sdata, qadr = self._springback_model()
        x = data.flexvert_xpos
        for i, adr in enumerate(qadr):
            if adr[0] >= 0:
                sdata.qpos[adr] = x[i] - self._sb_rest[i]
        sdata.plastic[:] = data.plastic[self.plastic_adr : self.plastic_adr + model.nplastic]
        mujoco.mj_forward(model, sdata)
        dt = model.opt.timestep
        for _ in range(round(seconds / dt)):
            mujoco.mj_step(model, sdata)
        angle = self.fold_angle(sdata.flexvert_xpos)
        if not converge:
            return angle
        t, tol = seconds, math.radians(SPRINGBACK_TOL_DEG)
        while t < SPRINGBACK_MAX_S - 1e-9:
            for _ in range(round(SPRINGBACK_CHECK_S / dt)):
                mujoco.mj_step(model, sdata)
            t += SPRINGBACK_CHECK_S
            after = self.fold_angle(sdata.flexvert_xpos)
            if abs(after - angle) < tol:
                return angle
            angle = after
        return angle

    def crease_formed(self, data: mujoco.MjData) -> tuple[bool, float]:
        retained = self.retained_fold_angle(data)
        frac = retained / self.patch.fold_angle
        return frac >= CREASE_RETAINED_FRACTION, frac

    _sb_cache: tuple | None = None

    def _springback_model(self) -> tuple[mujoco.MjModel, mujoco.MjData, np.ndarray]:
        """Paper-only copy of the sheet: same mesh, material (with this episode's scales) and
        plastic state."""
        key = (self.mat.young, self.mat.thickness)
        if self._sb_cache is not None and self._sb_cache[3] == key:
            model, data, qadr, _key = self._sb_cache
            mujoco.mj_resetData(model, data)
            return model, data, qadr
        mesh = self.patch.mesh
        v = mesh.uv[:, 1]
        # Nothing is held: without gravity and contacts the free sheet settles to the shape
        # its plastic state prescribes; the fold angle does not depend on where it floats.
        held = np.zeros(len(v), dtype=bool)
        spec = mujoco.MjSpec()
        spec.option.timestep = 0.005
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
        spec.option.gravity = [0, 0, 0]
        names = []
        x0 = self.patch.flat_positions
        areas = mesh.vertex_areas()
        for i in range(len(v)):
            body = spec.worldbody.add_body(name=f"s{i}", pos=x0[i].tolist())
            if not held[i]:
                for axis in np.eye(3):
                    # Heavy damping: we want the rest shape, not its oscillation.
                    body.add_joint(
                        name=f"s{i}_{axis.argmax()}",
                        type=mujoco.mjtJoint.mjJNT_SLIDE,
                        axis=axis.tolist(),
                        damping=2e-3,
                    )
                body.add_geom(
                    type=mujoco.mjtGeom.mjGEOM_SPHERE,
                    size=[0.001, 0, 0],
                    mass=float(areas[i] * self.mat.grammage),
                    contype=0,
                    conaffinity=0,
                )
            names.append(f"s{i}")
        flex = spec.add_flex()
        flex.dim = 2
        flex.radius = self.cfg.physics.paper_radius
        flex.vertbody = names
        flex.vert = [0.0] * (3 * len(names))
        flex.elem = mesh.triangles.ravel().tolist()
        flex.young = self.mat.young
        flex.poisson = self.mat.poisson
        flex.thickness = self.mat.thickness
        flex.damping = self.mat.damping
        flex.elastic2d = 3
        # Under the pressing crease model a released sheet unloads elastically: the copy keeps
        # the plastic state it is given, with a yield no springback reaches (sim/crease.py).
        # The stretch yield likewise: a plastic stretch stays, the copy does not flow further.
        stretch = 1e30 if self.model.flex_yield[0][0] > 0 else 0.0
        flex.stressyield = [stretch, 1e30] if self.pressing else list(self.model.flex_yield[0])
        flex.contype = 0
        flex.conaffinity = 0
        model = spec.compile()
        if model.nplastic != len(self.edges) + (self.bend_adr - self.plastic_adr):
            raise RuntimeError("springback copy of the sheet has a different plastic layout")
        data = mujoco.MjData(model)
        qadr = -np.ones((len(v), 3), dtype=int)
        for i in range(len(v)):
            if not held[i]:
                qadr[i] = [model.jnt_qposadr[model.joint(f"s{i}_{k}").id] for k in range(3)]
        self._sb_rest = x0.copy()
        self._sb_cache = (model, data, qadr, key)
        return model, data, qadr
