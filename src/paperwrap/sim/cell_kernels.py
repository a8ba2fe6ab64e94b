"""Compiled per-physics-step reads of the cell (numba): the wrist reading (with the sheet's
contacts on the hand, which MuJoCo's sensors leave out), the grasp's force, the divergence
check.

Each is a port of the numpy code in :mod:`paperwrap.sim.cell`, which stays the reference
(``PAPERWRAP_CONTROL=python``); at the physics rate numpy spends most of its time dispatching
3-vector operations.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["flex_contact_wrench", "grasp_force", "raw_wrench", "state_ok"]


@njit(cache=True)
def flex_contact_wrench(
    geom, pos, frame, friction, efc_address, dim, efc_force, is_hand, xmat, site, out
) -> None:
    """``paperwrap.sim.contacts.flex_contact_wrench`` into ``out`` (6,): what the sheet's
    contacts on the hand add to the wrist sensor (sensor frame)."""
    fx = fy = fz = tx = ty = tz = 0.0
    nhand = is_hand.shape[0]
    for i in range(geom.shape[0]):
        adr = efc_address[i]
        if adr < 0:
            continue
        g0, g1 = geom[i, 0], geom[i, 1]
        h0 = 0 <= g0 < nhand and is_hand[g0]
        h1 = 0 <= g1 < nhand and is_hand[g1]
        if h0 and g1 < 0:
            sign = -1.0  # the frame force is the first side's push on the second
        elif h1 and g0 < 0:
            sign = 1.0
        else:
            continue
        d = dim[i]
        rows = 2 * (d - 1) if d > 1 else 1
        fn = 0.0
        for r in range(rows):
            fn += efc_force[adr + r]
        t1 = friction[i, 0] * (efc_force[adr] - efc_force[adr + 1]) if d > 1 else 0.0
        t2 = friction[i, 1] * (efc_force[adr + 2] - efc_force[adr + 3]) if d > 2 else 0.0
        # world force = frame^T (fn, t1, t2), frame rows: normal, tangent 1, tangent 2
        wx = sign * (frame[i, 0] * fn + frame[i, 3] * t1 + frame[i, 6] * t2)
        wy = sign * (frame[i, 1] * fn + frame[i, 4] * t1 + frame[i, 7] * t2)
        wz = sign * (frame[i, 2] * fn + frame[i, 5] * t1 + frame[i, 8] * t2)
        ax, ay, az = pos[i, 0] - site[0], pos[i, 1] - site[1], pos[i, 2] - site[2]
        fx += wx
        fy += wy
        fz += wz
        tx += ay * wz - az * wy
        ty += az * wx - ax * wz
        tz += ax * wy - ay * wx
    # out = -R^T (force, torque), R = xmat (3, 3) row-major: (R^T v)_j = sum_k R[k, j] v_k
    for j in range(3):
        out[j] = -(xmat[j] * fx + xmat[3 + j] * fy + xmat[6 + j] * fz)
        out[3 + j] = -(xmat[j] * tx + xmat[3 + j] * ty + xmat[6 + j] * tz)


@njit(cache=True)
def raw_wrench(sensordata, f_adr, t_adr, xmat, com, site, w, flex, out):
    """``PaperCell._raw_wrench``: the F/T at the flange, sensor frame, the hand's weight ``w``
    (N, along world z) and its moment about the sensor removed, the sheet's contacts on the
    hand (``flex``, :func:`flex_contact_wrench`) added; written to ``out`` (6,)."""
    # R^T [0, 0, w] = w R[2, :]; the moment (com - site) x [0, 0, w] = [cy w, -cx w, 0], and
    # R^T [u, v, 0] = u R[0, :] + v R[1, :], R = xmat (3, 3) row-major.
    u = (com[1] - site[1]) * w
    v = -(com[0] - site[0]) * w
    for i in range(3):
        out[i] = sensordata[f_adr + i] + xmat[6 + i] * w + flex[i]
        out[3 + i] = sensordata[t_adr + i] + (xmat[i] * u + xmat[3 + i] * v) + flex[3 + i]


@njit(cache=True)
def grasp_force(efc_id, efc_force, ne, grasp_eq) -> float:
    """``PaperCell.grasp_force`` with the grasp active: the norm of the force the grasp's
    equality rows (the first three of each constraint) transmit."""
    tx = ty = tz = 0.0
    for eq in grasp_eq:
        k = 0
        rows = np.empty(3, dtype=np.int64)
        for r in range(ne):
            if efc_id[r] == eq:
                if k < 3:
                    rows[k] = r
                k += 1
        if k >= 3:
            tx += efc_force[rows[0]]
            ty += efc_force[rows[1]]
            tz += efc_force[rows[2]]
    return math.sqrt(tx * tx + ty * ty + tz * tz)


@njit(cache=True)
def state_ok(warnings, bad, qpos, qvel, max_speed) -> bool:
    """No instability warning, a finite state and no runaway speed (``PaperCell._physics_step``)."""
    for w in bad:
        if warnings[w] > 0:
            return False
    for v in qpos:
        if not math.isfinite(v):
            return False
    for v in qvel:  # noqa: SIM110  (numba compiles loops, not generators in all())
        if abs(v) > max_speed:  # as the reference: a NaN speed alone does not count
            return False
    return True


@njit(cache=True)
def wrench_filter_update(
    sensordata, f_adr, t_adr, xmat, com, site, w, flex, bias, drift, filtered, total, noise,
    noisy, drift_k, noise_std, alpha,
):  # fmt: skip
    """:func:`raw_wrench` then ``FTSensor.update`` in one call: zeroing, drift and noise (the
    12 normals drawn by the caller, drift then noise), the low-pass; ``drift``, ``filtered``
    and ``total`` (the policy-step sum) are updated in place."""
    raw = np.empty(6)
    raw_wrench(sensordata, f_adr, t_adr, xmat, com, site, w, flex, raw)
    for i in range(6):
        x = raw[i] - bias[i]
        if noisy:
            drift[i] += drift_k * noise[i]
            x = x + drift[i] + noise_std * noise[6 + i]
        filtered[i] = filtered[i] + alpha * (x - filtered[i])
        total[i] += filtered[i]
