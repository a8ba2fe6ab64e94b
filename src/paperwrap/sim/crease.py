"""Crease by pressing: a sub-grid model on the hinges of the fold line.

The mesh bends a fold over one 8 mm row of elements, so MuJoCo's bend plasticity alone keeps
any fold past a few tens of degrees, pressed or not: the crease came from geometry. Real paper
keeps a crease only where a line load drove a narrow zone of the fold to its plastic moment
(Beex & Peerlings, Int. J. Solids Struct. 46, 2009; Holmen Paper Academy, "Paperboard creasing
and folding"); a loose or taut fold springs back. So here a hinge may take up plastic bend
only in proportion to the crease that the line load pressed onto it:

- **Line load.** Each physics step, the normal forces of the tool's contacts (fingertips and
  pads, with the box or the sheet) that lie within `crease_zone` of the fold line, divided by
  the tool's contact length along the fold. The sheet is thinner than the contact resolution:
  where the tool meets the box over the sheet, that force goes through the paper. A pinch
  squeezes the paper from both sides, so there the load is half the sum.
- **Filter.** A first-order low-pass of `LOAD_TIME_CONSTANT` (one-step impulses of a contact
  snapping onto a milligram vertex set no crease); each hinge keeps the largest filtered load
  it has carried.
- **Crease fraction** φ(q) from a creasing model derived from sourced constants
  (docs/notes/2026-12-20-force-physics-sources.md §6): a crease zone of width s ≈ 4t in
  three-point bending goes plastic at q0 = σ_y t²/s = E ε_y t/4 and is fully pressed at
  q1 = σ_t t/4 = T_s/4; between them the loaded fold radius falls as a power law of the line
  load (ASME IDETC-CIE 2013, paper 55942: fold radius against rolling force) from the
  elastic-limit radius R_e = t/(2 ε_y) to R = t; elastic unloading at the initial modulus
  (Ramasubramanian & Wang, Int. J. Solids Struct. 44, 2007) keeps φ = 1 − 3 ε_y R / t of the
  fold (0 at q0, 0.99 at q1).
- **Crack.** q1 is also the most the crease zone carries: in the three-point bending above it
  takes the zone's section to its full plastic moment at the tensile strength, σ_t t²/4, and a
  larger line load breaks the outer fibres; the fold line cracks (the reverse-side cracking of
  over-creased board, Panek, Smith & Coffin, TAPPI J. 2020, rises steeply past a critical
  creasing severity). A press whose filtered line load on a fold hinge passes q1 tears the
  sheet there (`PaperMonitor`, latched as any tear). So the full crease is also the crack
  onset: the window lies between the load that keeps enough of the fold and q1.
- **Gate.** After each step the plastic bend MuJoCo integrated is accepted on a hinge only up
  to φ of its perfectly plastic value: |p| ← max(|p_before|, φ·|p_MuJoCo|). Off the fold line,
  or without a press, φ = 0 and no bend yields: a fold springs back.
- **Set.** A hinge under load keeps φ of its present bend θ, whether or not the element yields:
  the crease zone (4t wide) is bent far past its elastic limit where an 8 mm element is not (on
  thin paper an element yields only past 39°, and a fold over four hinges of 20-37° never
  would). Its plastic state becomes at least k tan(φ θ) (`hinge_bend_stiffness`, the measured
  map of MuJoCo's plastic bend state), φ from the present filtered load.

The crease then lives in MuJoCo's own plastic state, so the springback read
(`PaperMonitor.retained_fold_angle`), chaining and `get_state` carry it unchanged.

**The default** since 2026-12-22 (``PAPERWRAP_CREASE=geometric`` keeps MuJoCo's bend plasticity
alone, the model the committed policies were trained on; they are marked stale until the
retrain). The premise windows do not yet meet all of issue 24's goals (docs/cell.md: thick's top
edge never creases, the vertical press creases only at 15-20 N, and the windows move by several
newtons at +-50 % of the crease width), but under the geometric model force does not matter at
all (f_r = 0 creases every edge). The behaviour hash (paperwrap.rl.behaviour) keys its cache on
the model in force.
"""

from __future__ import annotations

import math
import os

import numpy as np

from paperwrap.config import PaperMaterial

__all__ = [
    "CREASE_MODELS",
    "CREASE_WIDTH_PER_THICKNESS",
    "LOAD_TIME_CONSTANT",
    "MAX_KEPT_BEND",
    "crack_line_load",
    "crease_constants",
    "crease_fraction",
    "crease_model",
    "full_crease_load",
    "hinge_bend_stiffness",
    "onset_line_load",
    "point_segment_distance",
]

# Crease zone width s in sheet thicknesses: creases are 0.1–1 mm wide (Beex & Peerlings 2009;
# Holmen Paper Academy), i.e. 1.4–14 t for 0.07–0.26 mm paper; s = 4t sits inside that range.
# Unsourced as one number: swept ±50 % in the sensitivity table (docs/cell.md).
CREASE_WIDTH_PER_THICKNESS = 4.0
# Creasing is a visco-plastic flow (Farain, Phys. Rev. Applied 13, 014031, 2020: within a given
# time no load folds below a minimum angle), so a load must last to crease. 30 ms: no published
# number; swept ±50 % in the sensitivity table.
LOAD_TIME_CONSTANT = 0.03  # s


CREASE_MODELS = ("geometric", "pressing")


def crease_model() -> str:
    """``"pressing"`` (default: the line-load gate of this module) or ``"geometric"``
    (MuJoCo's bend plasticity alone), from $PAPERWRAP_CREASE; read at each cell build."""
    model = os.environ.get("PAPERWRAP_CREASE", "pressing")
    if model not in CREASE_MODELS:
        raise ValueError(
            f"PAPERWRAP_CREASE must be one of {CREASE_MODELS}, got {model!r}: 'pressing' creases "
            "only where the tool presses the fold line"
        )
    return model


def crease_constants() -> tuple[float, float]:
    """(crease width per thickness, load time constant [s]) as the cell uses them: the values
    above, times $PAPERWRAP_CREASE_WIDTH_SCALE and $PAPERWRAP_CREASE_TAU_SCALE (default 1; for
    the sensitivity study, scripts/crease_sensitivity.py)."""
    scales = []
    for var in ("PAPERWRAP_CREASE_WIDTH_SCALE", "PAPERWRAP_CREASE_TAU_SCALE"):
        text = os.environ.get(var, "1")
        try:
            k = float(text)
        except ValueError:
            raise ValueError(f"{var} must be a number, got {text!r}") from None
        if not 0.1 <= k <= 10.0:
            raise ValueError(f"{var} = {k} is outside 0.1-10 (a scale of the nominal constant)")
        scales.append(k)
    return CREASE_WIDTH_PER_THICKNESS * scales[0], LOAD_TIME_CONSTANT * scales[1]


def onset_line_load(mat: PaperMaterial, width_per_t: float = CREASE_WIDTH_PER_THICKNESS) -> float:
    """Line load [N/m] at which the crease zone first yields: σ_y t² / s, σ_y = E ε_y."""
    return mat.young * mat.yield_strain * mat.thickness / width_per_t


def full_crease_load(mat: PaperMaterial, width_per_t: float = CREASE_WIDTH_PER_THICKNESS) -> float:
    """Line load [N/m] that presses the crease to R = t: σ_t t² / s, σ_t = T_s / t."""
    return mat.tensile_strength / width_per_t


def crack_line_load(mat: PaperMaterial, width_per_t: float = CREASE_WIDTH_PER_THICKNESS) -> float:
    """Line load [N/m] past which a press cracks the fold line: the crease zone's collapse load
    at the tensile strength, M = q s / 4 = σ_t t² / 4, i.e. the full-crease load."""
    return full_crease_load(mat, width_per_t)


def crease_fraction(
    q: np.ndarray | float,
    mat: PaperMaterial,
    width_per_t: float = CREASE_WIDTH_PER_THICKNESS,
) -> np.ndarray:
    """Fraction φ ∈ [0, 1] of a full crease that line load ``q`` [N/m] presses in."""
    q = np.asarray(q, dtype=float)
    q0 = onset_line_load(mat, width_per_t)
    q1 = full_crease_load(mat, width_per_t)
    t, ey = mat.thickness, mat.yield_strain
    r_elastic = t / (2.0 * ey)
    if q1 <= q0 or r_elastic <= t:
        # A paper that yields before it creases tight: any load past onset sets it fully.
        return np.where(q > q0, 1.0, 0.0)
    m = math.log(r_elastic / t) / math.log(q1 / q0)
    ratio = np.maximum(q, 1e-12) / q0
    radius = np.clip(r_elastic * ratio ** (-m), t, r_elastic)
    phi = 1.0 - 3.0 * ey * radius / t
    return np.where(q > q0, np.clip(phi, 0.0, 1.0), 0.0)


# MuJoCo's plastic bend state is a bending stress: a hinge whose plastic entry is p rests at the
# bend atan(|p| / k), k = 2 D / (h1 h2 (h1 + h2)), D = E t³ / 12 (1 − ν²), h1 and h2 the heights
# of its two triangles over the hinge edge (measured on two-triangle hinges: exact to 0.01° for
# 5-72°, for any edge length and apex position, on all three papers;
# docs/notes/2026-12-22-top-edge-press.md). A rest bend of 90° or more has no finite state, so a
# kept bend stops short of it.
MAX_KEPT_BEND = math.radians(85.0)


def hinge_bend_stiffness(
    mat: PaperMaterial, uv: np.ndarray, edges: np.ndarray, flaps: np.ndarray
) -> np.ndarray:
    """k [Pa] per hinge: |plastic bend state| = k tan(rest bend), from the flat layout ``uv``
    (n, 2), the hinge ``edges`` (m, 2) and their two flap vertices ``flaps`` (m, 2)."""
    d = mat.young * mat.thickness**3 / (12.0 * (1.0 - mat.poisson**2))
    a, b = uv[edges[:, 0]], uv[edges[:, 1]]
    length = np.linalg.norm(b - a, axis=1)

    def height(c: np.ndarray) -> np.ndarray:
        ab, ac = b - a, c - a
        return np.abs(ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]) / np.maximum(length, 1e-12)

    h1, h2 = height(uv[flaps[:, 0]]), height(uv[flaps[:, 1]])
    return 2.0 * d / np.maximum(h1 * h2 * (h1 + h2), 1e-18)


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, m) distances from points ``p`` (n, 3) to segments ``a``–``b`` (m, 3 each)."""
    ab = b - a
    ap = p[:, None, :] - a[None, :, :]
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-30)
    s = np.clip(np.einsum("nmj,mj->nm", ap, ab) / denom, 0.0, 1.0)
    closest = a[None, :, :] + s[..., None] * ab[None, :, :]
    return np.linalg.norm(p[:, None, :] - closest, axis=2)
