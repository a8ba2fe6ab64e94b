"""Compiled reads of the sheet that run at the physics rate (numba).

The tear latch measures every triangle's membrane tension and every edge's strain at every
physics step; in numpy that is ~30 small array operations, about 100 µs a step on a 132-triangle
patch. :func:`tension_and_strain` is the same arithmetic in one loop (a port of
``paper_state.membrane_tension`` and ``PaperMonitor._measure``, which stay the reference;
``tests/control/test_compiled.py`` compares them).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "dihedral_rms_deg",
    "fold_line_force",
    "gate_plastic",
    "set_pressed_bend",
    "tension_and_strain",
    "waviness_deg",
]


@njit(cache=True)
def tension_and_strain(x, tris, dm_inv, k, nu, e0, e1, length0):
    """(largest principal SVK membrane tension [N/m], largest edge strain) of the sheet.

    Args:
        x: (nvert, 3) vertex positions; tris: (ntri, 3) vertex indices; dm_inv: (ntri, 2, 2)
        inverse rest edge matrices; k: E t / (1 - nu^2); e0, e1: edge end vertices;
        length0: rest edge lengths.
    """
    peak = -np.inf
    for t in range(tris.shape[0]):
        i0, i1, i2 = tris[t, 0], tris[t, 1], tris[t, 2]
        d00, d01, d10, d11 = dm_inv[t, 0, 0], dm_inv[t, 0, 1], dm_inv[t, 1, 0], dm_inv[t, 1, 1]
        f11 = f12 = f22 = 0.0
        for c in range(3):
            a1 = x[i1, c] - x[i0, c]
            a2 = x[i2, c] - x[i0, c]
            g1 = a1 * d00 + a2 * d10
            g2 = a1 * d01 + a2 * d11
            f11 += g1 * g1
            f22 += g2 * g2
            f12 += g1 * g2
        e11 = 0.5 * (f11 - 1.0)
        e22 = 0.5 * (f22 - 1.0)
        e12 = 0.5 * f12
        tr = e11 + e22
        a = k * ((1.0 - nu) * e11 + nu * tr)
        b = k * ((1.0 - nu) * e22 + nu * tr)
        cc = k * (1.0 - nu) * e12
        s = 0.5 * (a + b) + math.sqrt(0.25 * (a - b) ** 2 + cc**2)
        if s > peak:
            peak = s
    strain = -np.inf
    for j in range(e0.shape[0]):
        a, b = e0[j], e1[j]
        dx = x[a, 0] - x[b, 0]
        dy = x[a, 1] - x[b, 1]
        dz = x[a, 2] - x[b, 2]
        s = math.sqrt(dx * dx + dy * dy + dz * dz) / length0[j] - 1.0
        if s > strain:
            strain = s
    return peak, strain


@njit(cache=True)
def _hinge(x, a, b, c, d):
    """(unsigned dihedral angle [rad], sign of (n1 × n2)·e) of hinge a-b with flaps c, d."""
    ex, ey, ez = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1], x[b, 2] - x[a, 2]
    cx, cy, cz = x[c, 0] - x[a, 0], x[c, 1] - x[a, 1], x[c, 2] - x[a, 2]
    dx, dy, dz = x[d, 0] - x[a, 0], x[d, 1] - x[a, 1], x[d, 2] - x[a, 2]
    # n1 = e x (c - a), n2 = (d - a) x e
    n1x, n1y, n1z = ey * cz - ez * cy, ez * cx - ex * cz, ex * cy - ey * cx
    n2x, n2y, n2z = dy * ez - dz * ey, dz * ex - dx * ez, dx * ey - dy * ex
    den = math.sqrt(n1x * n1x + n1y * n1y + n1z * n1z) * math.sqrt(
        n2x * n2x + n2y * n2y + n2z * n2z
    )
    cos = (n1x * n2x + n1y * n2y + n1z * n2z) / max(den, 1e-30)
    ang = math.acos(min(1.0, max(-1.0, cos)))
    sx = n1y * n2z - n1z * n2y
    sy = n1z * n2x - n1x * n2z
    sz = n1x * n2y - n1y * n2x
    return ang, sx * ex + sy * ey + sz * ez


@njit(cache=True)
def dihedral_rms_deg(x, e0, e1, f0, f1) -> float:
    """RMS unsigned dihedral angle [deg] over interior hinges (edge e0-e1, flaps f0, f1): the
    wrinkle read of ``PaperMonitor._dihedral_rms`` (``paper_state.dihedral_angles``)."""
    n = e0.shape[0]
    if n == 0:
        return 0.0
    acc = 0.0
    for j in range(n):
        ang, _ = _hinge(x, e0[j], e1[j], f0[j], f1[j])
        acc += ang * ang
    return math.degrees(math.sqrt(acc / n))


@njit(cache=True)
def _point_segment_distance(px, py, pz, a, b) -> float:
    abx, aby, abz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    apx, apy, apz = px - a[0], py - a[1], pz - a[2]
    den = abx * abx + aby * aby + abz * abz
    s = (apx * abx + apy * aby + apz * abz) / max(den, 1e-30)
    s = min(1.0, max(0.0, s))
    dx, dy, dz = px - (a[0] + s * abx), py - (a[1] + s * aby), pz - (a[2] + s * abz)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def fold_line_force(
    geom, pos, frame, efc_address, dim, efc_force, is_tool, fold, hinge_a, hinge_b, zone, pinch,
    loaded,
) -> float:  # fmt: skip
    """The force [N] the tool puts on the fold line, and (in ``loaded``) the crease hinges it
    bears on: the port of ``PaperMonitor._update_line_load``'s contact read.

    Tool contacts (one side a geom with ``is_tool``, the other not) within ``zone`` of the
    ``fold`` polyline count: a press, the norm of their net force on the tool; a pinch, half
    the sum of their normal forces (squeezed from both sides), a pad-to-pad contact of a
    force grip twice (it squeezes both sides). ``loaded[j]`` is set where a
    counted contact lies within ``zone`` of hinge j (segment hinge_a[j]-hinge_b[j]).
    """
    nx = ny = nz = 0.0
    total = 0.0
    ntool = is_tool.shape[0]
    for j in range(loaded.shape[0]):
        loaded[j] = False
    for i in range(geom.shape[0]):
        adr = efc_address[i]
        if adr < 0:
            continue
        g0, g1 = geom[i, 0], geom[i, 1]
        t0 = 0 <= g0 < ntool and is_tool[g0]
        t1 = 0 <= g1 < ntool and is_tool[g1]
        both = t0 and t1  # a force grip's pads meeting through the sheet (pinch only)
        if t0 == t1 and not (pinch and both):
            continue
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        d = 1e30
        for s in range(fold.shape[0] - 1):
            d = min(d, _point_segment_distance(px, py, pz, fold[s], fold[s + 1]))
        if d > zone:
            continue
        rows = 2 * (dim[i] - 1) if dim[i] > 1 else 1
        f = 0.0
        for r in range(rows):
            f += efc_force[adr + r]
        if both:
            f *= 2.0  # it squeezes both sides of the sheet
        side = 1.0 if t0 else -1.0
        nx += side * f * frame[i, 0]
        ny += side * f * frame[i, 1]
        nz += side * f * frame[i, 2]
        total += f
        for j in range(loaded.shape[0]):
            if not loaded[j]:
                loaded[j] = _point_segment_distance(px, py, pz, hinge_a[j], hinge_b[j]) <= zone
    if pinch:
        return 0.5 * total
    return math.sqrt(nx * nx + ny * ny + nz * nz)


@njit(cache=True)
def gate_plastic(before, after, phi) -> None:
    """In place on ``after``: the crease gate of ``PaperMonitor.gate_plastic`` (new plastic
    bend kept only up to ``phi`` of MuJoCo's value; reductions stand)."""
    for j in range(after.shape[0]):
        b, a = before[j], after[j]
        if a == b:
            continue
        same = (a > 0.0) == (b > 0.0) or b == 0.0
        if same:
            if abs(a) > abs(b):
                after[j] = math.copysign(max(abs(b), phi[j] * abs(a)), a)
        else:
            after[j] = math.copysign(phi[j] * abs(a), a)


@njit(cache=True)
def waviness_deg(x, e0, e1, f0, f1) -> float:
    """√2 · min(RMS of the upward hinge bends, RMS of the downward ones) [deg]: the port of
    ``PaperMonitor._waviness_deg``."""
    n = e0.shape[0]
    if n == 0:
        return 0.0
    up = down = 0.0
    for j in range(n):
        ang, sg = _hinge(x, e0[j], e1[j], f0[j], f1[j])
        if sg > 0.0:
            up += ang * ang
        elif sg < 0.0:
            down += ang * ang
    return math.degrees(math.sqrt(2.0) * min(math.sqrt(up / n), math.sqrt(down / n)))


@njit(cache=True)
def set_pressed_bend(
    x, plastic, adr0, load, rows, hinges, e0, e1, f0, f1, k, q0, q1, t, ey, cap
) -> None:  # fmt: skip
    """In place on ``plastic``: the crease model's set (``PaperMonitor._set_pressed_bend``).

    Hinge j (global edge ``hinges[j]``, vertices e0/e1, flaps f0/f1, stiffness ``k[j]``)
    carries the filtered line load ``load[rows[j]]``; under load its plastic bend state is
    raised to k tan(min(φ θ, cap)) in the sign of its bend, φ = ``crease.crease_fraction``.
    """
    r_elastic = t / (2.0 * ey)
    full = q1 <= q0 or r_elastic <= t
    m = 0.0 if full else math.log(r_elastic / t) / math.log(q1 / q0)
    for j in range(hinges.shape[0]):
        q = load[rows[j]]
        if q <= q0:
            continue
        if full:
            phi = 1.0
        else:
            radius = min(max(r_elastic * (max(q, 1e-12) / q0) ** (-m), t), r_elastic)
            phi = min(max(1.0 - 3.0 * ey * radius / t, 0.0), 1.0)
        if phi <= 0.0:
            continue
        ang, sg = _hinge(x, e0[j], e1[j], f0[j], f1[j])
        if sg == 0.0:
            continue
        target = k[j] * math.tan(min(phi * ang, cap))
        i = adr0 + hinges[j]
        p = plastic[i]
        if (p == 0.0 or (p > 0.0) == (sg > 0.0)) and target > abs(p):
            plastic[i] = target if sg > 0.0 else -target
