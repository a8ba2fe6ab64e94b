"""Calibration of the paper model's thresholds from physics, on the cell's own mesh.

Two numbers per material and mesh are not published anywhere and are therefore measured here,
by `scripts/calibrate_paper.py`, which writes `paperwrap/data/calibration.json`:

- **Bending yield.** MuJoCo's shell plasticity bounds a hinge's bending strain by the flex's
  yield value, but its discrete curvature is not the θ/h of a fold spread over one element of
  width h (measured on the 8 mm fold band: the medium paper's ε_y = 0.3 % puts the onset at
  θ* = 30.6° by θ/h, which MuJoCo reaches with a yield value of 1.6e-3, about half). So we
  bisect on MuJoCo's yield value until a single hinge of the fold band (element width =
  ``spacing_fine``) starts to yield at the dihedral angle θ* where the outer-fibre strain of a
  fold of that width equals the paper's published elastic limit: t/2 · θ*/h = ε_y.
- **Tear tension.** A uniaxial strip test on the same mesh: a strip clamped at one end is pulled
  at the other by a line load equal to the material's published tensile strength; the peak
  tension that `paperwrap.sim.paper_state` reads off that strip is the tear threshold. A
  detector reading above it means a local line tension that a real strip of that paper does not
  survive.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources

import mujoco
import numpy as np

from paperwrap.config import PaperMaterial

__all__ = [
    "CALIBRATION_FILE",
    "Calibration",
    "bend_onset_angle",
    "calibrate_bend_yield",
    "calibrate_stretch_yield",
    "load_calibration",
    "strip_strain",
    "strip_test_peak_tension",
]

CALIBRATION_FILE = "calibration.json"
SCHEMA_VERSION = 1


def _key(mat: PaperMaterial, spacing: float) -> str:
    return (
        f"t={mat.thickness:.3e},E={mat.young:.3e},nu={mat.poisson:.3f},"
        f"ey={mat.yield_strain:.4e},h={spacing:.4f}"
    )


@dataclass(frozen=True)
class Calibration:
    bend: dict[str, float]
    tear_factor: dict[str, float]

    def bend_yield(self, mat: PaperMaterial, spacing: float) -> float:
        key = _key(mat, spacing)
        if key not in self.bend:
            # A user-defined material or mesh: calibrate now (a few seconds) and keep it.
            self.bend[key] = calibrate_bend_yield(mat, spacing)
        return self.bend[key]

    def tear_tension(self, mat: PaperMaterial, spacing: float) -> float:
        """Detector threshold [N/m] for tearing this material on this mesh."""
        key = _key(mat, spacing)
        factor = self.tear_factor.get(key)
        if factor is None:
            factor = strip_test_peak_tension(mat, spacing) / mat.tensile_strength
            self.tear_factor[key] = factor
        return factor * mat.tensile_strength


@lru_cache(maxsize=1)
def load_calibration() -> Calibration:
    """The committed calibration; missing entries are computed on first use."""
    try:
        text = resources.files("paperwrap.data").joinpath(CALIBRATION_FILE).read_text()
    except FileNotFoundError:
        return Calibration(bend={}, tear_factor={})
    data = json.loads(text)
    if data.get("schema_version") != SCHEMA_VERSION:
        raise RuntimeError(
            f"{CALIBRATION_FILE} has schema {data.get('schema_version')}, expected "
            f"{SCHEMA_VERSION}: run `python scripts/calibrate_paper.py` to rebuild it"
        )
    return Calibration(bend=dict(data["bend_yield"]), tear_factor=dict(data["tear_factor"]))


def _hinge_model(mat: PaperMaterial, spacing: float, yield_value: float) -> mujoco.MjModel:
    """Two triangles sharing one hinge edge; one flap fixed, the other's tip driven."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.gravity = [0, 0, 0]
    length = 0.045
    pts = [(0, 0, 0), (length, 0, 0), (length / 2, -spacing, 0), (length / 2, spacing, 0)]
    names = []
    for i, p in enumerate(pts):
        body = spec.worldbody.add_body(name=f"v{i}", pos=list(p))
        if i == 3:
            for axis in np.eye(3):
                body.add_joint(type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis.tolist())
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[0.001, 0, 0],
                mass=1e-4,
                contype=0,
                conaffinity=0,
            )
        names.append(f"v{i}")
    flex = spec.add_flex()
    flex.dim = 2
    flex.radius = 0.0005
    flex.vertbody = names
    flex.vert = [0.0] * 12
    flex.elem = [0, 1, 3, 1, 0, 2]
    flex.young = mat.young
    flex.poisson = mat.poisson
    flex.thickness = mat.thickness
    flex.elastic2d = 1
    flex.stressyield = [0.0, yield_value]
    flex.contype = 0
    flex.conaffinity = 0
    return spec.compile()


def bend_onset_angle(mat: PaperMaterial, spacing: float, yield_value: float) -> float:
    """Dihedral angle [rad] at which a fold-band hinge starts to yield (π if it never does)."""
    model = _hinge_model(mat, spacing, yield_value)
    data = mujoco.MjData(model)
    rest = np.array([0.045 / 2, spacing, 0.0])
    steps = 340
    for k in range(steps + 1):
        angle = math.radians(170.0) * k / steps
        target = np.array([0.045 / 2, spacing * math.cos(angle), spacing * math.sin(angle)])
        data.qpos[:] = target - rest
        data.qvel[:] = 0
        mujoco.mj_step(model, data)
        if np.any(np.abs(data.plastic) > 1e-9):
            return angle
    return math.pi


def calibrate_bend_yield(mat: PaperMaterial, spacing: float) -> float:
    """MuJoCo yield value whose onset angle matches t/2 · θ*/h = ε_y (bisection in log)."""
    target = min(2.0 * mat.yield_strain * spacing / mat.thickness, math.radians(165.0))
    lo, hi = math.log(1e-7), math.log(5e-2)
    for _ in range(22):
        mid = 0.5 * (lo + hi)
        if bend_onset_angle(mat, spacing, math.exp(mid)) < target:
            lo = mid
        else:
            hi = mid
    return math.exp(0.5 * (lo + hi))


def strip_test_peak_tension(mat: PaperMaterial, spacing: float) -> float:
    """Peak detector tension [N/m] of a strip loaded at its published tensile strength."""
    from paperwrap.sim.membrane import membrane_tension

    mesh, _model, data = _strip_pulled(mat, spacing, mat.tensile_strength)
    rest = mesh.uv[mesh.triangles]
    x = data.flexvert_xpos[mesh.triangles]
    tension = membrane_tension(rest, x, mat.young, mat.poisson, mat.thickness)
    # Read away from the loaded and clamped rows, where the line load is uniform.
    length = float(mesh.v.max())
    centre = np.abs(rest[:, :, 1].mean(axis=1) - length / 2) < length / 4
    return float(np.max(tension[centre]))


# The strip flows when it stretches this much more than the elastic strip does under the same
# load (an ideal plastic strip over its yield runs away: 13 % against 0.86 % at 1.1 × the
# strength on medium paper, docs/notes/2026-12-22-whole-sheet.md).
_FLOW_RATIO = 1.5


def strip_strain(mat: PaperMaterial, spacing: float, load: float, stretch_yield: float) -> float:
    """Mean strain of the strip under a held line load [N/m] with MuJoCo's stretch yield."""
    mesh, _model, data = _strip_pulled(mat, spacing, load, stretch_yield, hold=200)
    length = float(mesh.v.max())
    pulled = np.isclose(mesh.uv[:, 1], length)
    return float((data.flexvert_xpos[pulled, 1].mean() - length) / length)


@lru_cache(maxsize=16)
def calibrate_stretch_yield(mat: PaperMaterial, spacing: float, tol: float = 0.01) -> float:
    """MuJoCo's stretch yield value at which the strip's plateau is the tensile strength.

    MuJoCo yields on an equivalent strain, so the uniaxial strength σ_t / E is not its value
    (at 0.78 % the medium strip already flowed a little at 0.9 σ_t). Bisect for the smallest
    value at which a held load of (1 − tol) σ_t does not make the strip flow.
    """
    load = (1.0 - tol) * mat.tensile_strength
    elastic = strip_strain(mat, spacing, load, 0.0)
    eps_t = mat.tensile_strength / (mat.young * mat.thickness)
    lo, hi = 0.5 * eps_t, 2.0 * eps_t
    if strip_strain(mat, spacing, load, hi) > _FLOW_RATIO * elastic:
        raise RuntimeError(f"{mat.name}: the strip flows below its strength at any stretch yield")
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        if strip_strain(mat, spacing, load, mid) > _FLOW_RATIO * elastic:
            lo = mid
        else:
            hi = mid
    return hi


def _strip_pulled(
    mat: PaperMaterial, spacing: float, load: float, stretch_yield: float = 0.0, hold: int = 200
) -> tuple:
    """(mesh, model, data) of the strip test after the line load ``load`` [N/m] is ramped over
    2 s and held ``hold`` steps: clamped at one end, pulled at the other."""
    from paperwrap.sim.mesh import fold_refined_mesh

    width, length = 0.09, 0.12
    mesh = fold_refined_mesh(width, length, (length / 2,), 0.045, spacing, 0.03, 0.016)
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.01
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.gravity = [0, 0, 0]
    areas = mesh.vertex_areas()
    names = []
    pinned = np.isclose(mesh.uv[:, 1], 0.0)
    pulled = np.isclose(mesh.uv[:, 1], length)
    for i, (u, v) in enumerate(mesh.uv):
        body = spec.worldbody.add_body(name=f"s{i}", pos=[u, v, 0])
        if not pinned[i]:
            for axis in np.eye(3):
                body.add_joint(type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis.tolist(), damping=0.05)
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[0.001, 0, 0],
                mass=float(areas[i] * mat.grammage),
                contype=0,
                conaffinity=0,
            )
        names.append(f"s{i}")
    flex = spec.add_flex()
    flex.dim = 2
    flex.radius = 0.0005
    flex.vertbody = names
    flex.vert = [0.0] * (3 * len(names))
    flex.elem = mesh.triangles.ravel().tolist()
    flex.young = mat.young
    flex.poisson = mat.poisson
    flex.thickness = mat.thickness
    flex.damping = mat.damping
    flex.elastic2d = 3
    flex.contype = 0
    flex.conaffinity = 0
    if stretch_yield > 0:
        flex.stressyield = [stretch_yield, 0.0]
    model = spec.compile()
    data = mujoco.MjData(model)
    # Line load: each pulled vertex carries the load times its share of the edge length.
    u_pulled = np.sort(mesh.uv[pulled, 0])
    share = np.gradient(u_pulled) if len(u_pulled) > 1 else np.array([width])
    share = share / share.sum() * width
    order = np.argsort(mesh.uv[pulled, 0])
    pulled_idx = np.flatnonzero(pulled)[order]
    body_ids = [model.body(names[i]).id for i in pulled_idx]
    for k in range(200 + hold):
        ramp = min(1.0, k / 200)
        data.xfrc_applied[:] = 0
        for b, s in zip(body_ids, share, strict=True):
            data.xfrc_applied[b, 1] = ramp * load * s
        mujoco.mj_step(model, data)
    return mesh, model, data
