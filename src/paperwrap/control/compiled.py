"""The inner control loop compiled with numba: one call per physics step.

A port of what :class:`paperwrap.control.loop.PythonInnerLoop` composes from the reference
modules (``rotations``, ``desired_force``, ``selection``, ``hybrid``, ``safety`` and the UR3e IK),
in the same order of operations, so that a replay of recorded inputs through both agrees to
round-off (``tests/control/test_compiled.py``). Python stays the reference: a change of behaviour is
made there first and ported here, and the replay test says whether the two still agree.

numba rather than a C extension: the arithmetic is small dense loops over 3- to 6-vectors that
numba compiles from the same Python text, caches on disk, and runs without a build step. The
kernels use no BLAS (numba's needs SciPy), so products are written out as loops.

Errors that the reference raises as ``ValueError`` (NaN input, a non-rotation) come back as a
negative status; the wrapper raises the same error.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from paperwrap.control.desired_force import COLLINEAR_TOL, MOTION_TOL_M
from paperwrap.control.hybrid import _BIG, _S_ENTRY_MAX
from paperwrap.control.rotations import _SMALL_ANGLE
from paperwrap.control.safety import SafetyCode
from paperwrap.kinematics.compiled import (
    POSE_OK,
    UR3E_C,
    _compose_inverse,
    inverse_nearest12,
    pose12,
)

__all__ = [
    "ERR_NONFINITE_FORCE",
    "ERR_NONFINITE_POSE",
    "ERR_NOT_ROTATION",
    "ERR_SELECTION",
    "MODE_FACE",
    "MODE_NONE",
    "MODE_PLANES",
    "safe_joint_command_kernel",
    "substep_kernel",
]

# Force-axis modes of the inner loop.
MODE_FACE = 0  # CT1: the face normal is the force axis
MODE_PLANES = 1  # FT with paper: f_idl from planes P and Q, the pull as fallback
MODE_NONE = 2  # CT2, FT without paper: position control on every axis

# Statuses for the ValueErrors of the reference.
ERR_NONFINITE_POSE = -1
ERR_NONFINITE_FORCE = -2
ERR_SELECTION = -3
ERR_NOT_ROTATION = -4

_IK_FAILED = int(SafetyCode.IK_FAILED)
_JOINT_SPEED = int(SafetyCode.JOINT_SPEED)
_FORCE_LIMIT = int(SafetyCode.FORCE_LIMIT)
_WORKSPACE = int(SafetyCode.WORKSPACE)
_NONFINITE = int(SafetyCode.NONFINITE)
_ORTHO_TOL = 1e-6


# ---------------------------------------------------------------------- small linear algebra
@njit(cache=True)
def _mat3(A, B):
    C = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
    return C


@njit(cache=True)
def _mat3_bt(A, B):
    """A @ B.T"""
    C = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[j, 0] + A[i, 1] * B[j, 1] + A[i, 2] * B[j, 2]
    return C


@njit(cache=True)
def _norm(v) -> float:
    s = 0.0
    for x in v:
        s += x * x
    return math.sqrt(s)


@njit(cache=True)
def _matvec(M, v):
    n = M.shape[0]
    out = np.empty(n)
    for i in range(n):
        s = 0.0
        for j in range(M.shape[1]):
            s += M[i, j] * v[j]
        out[i] = s
    return out


@njit(cache=True)
def _tmatvec(M, v):
    """M.T @ v"""
    n = M.shape[1]
    out = np.empty(n)
    for i in range(n):
        s = 0.0
        for j in range(M.shape[0]):
            s += M[j, i] * v[j]
        out[i] = s
    return out


@njit(cache=True)
def _matmul(A, B):
    n, m, p = A.shape[0], A.shape[1], B.shape[1]
    C = np.empty((n, p))
    for i in range(n):
        for j in range(p):
            s = 0.0
            for k in range(m):
                s += A[i, k] * B[k, j]
            C[i, j] = s
    return C


@njit(cache=True)
def _finite(a) -> bool:
    for x in a.ravel():  # noqa: SIM110  (numba compiles loops, not generators in all())
        if not math.isfinite(x):
            return False
    return True


@njit(cache=True)
def _spectral_norm_sym(D) -> float:
    """Largest singular value of a 6x6 matrix: sqrt of the largest eigenvalue of D^T D, by
    cyclic Jacobi rotations (numpy's ord=2 norm takes an SVD through LAPACK, which numba
    reaches only through SciPy). It decides only whether the force axis turned past
    reset_angle_deg, so round-off differences matter only on that boundary."""
    A = _matmul(D.T.copy(), D)
    n = 6
    for _ in range(60):
        off = 0.0
        for i in range(n):
            for j in range(i + 1, n):
                off += A[i, j] * A[i, j]
        if off < 1e-300:
            break
        for p in range(n):
            for q in range(p + 1, n):
                if A[p, q] == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * A[p, q])
                t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp, akq = A[k, p], A[k, q]
                    A[k, p] = c * akp - s * akq
                    A[k, q] = s * akp + c * akq
                for k in range(n):
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
    lam = 0.0
    for i in range(n):
        lam = max(lam, A[i, i])
    return math.sqrt(lam)


# ---------------------------------------------------------------------- rotations
@njit(cache=True)
def _skew(w):
    K = np.zeros((3, 3))
    K[0, 1], K[0, 2] = -w[2], w[1]
    K[1, 0], K[1, 2] = w[2], -w[0]
    K[2, 0], K[2, 1] = -w[1], w[0]
    return K


@njit(cache=True)
def rotvec_to_matrix(rv):
    theta = _norm(rv)
    R = np.eye(3)
    if theta < _SMALL_ANGLE:
        K = _skew(rv)
        KK = _mat3(K, K)
        for i in range(3):
            for j in range(3):
                R[i, j] += K[i, j] + 0.5 * KK[i, j]
        return R
    axis = rv / theta
    theta = np.fmod(theta, 2.0 * math.pi)
    K = _skew(axis)
    KK = _mat3(K, K)
    s, c1 = math.sin(theta), 1.0 - math.cos(theta)
    for i in range(3):
        for j in range(3):
            R[i, j] += s * K[i, j] + c1 * KK[i, j]
    return R


@njit(cache=True)
def matrix_to_rotvec(R):
    v = np.empty(3)
    v[0] = 0.5 * (R[2, 1] - R[1, 2])
    v[1] = 0.5 * (R[0, 2] - R[2, 0])
    v[2] = 0.5 * (R[1, 0] - R[0, 1])
    s = _norm(v)
    c = 0.5 * ((R[0, 0] + R[1, 1] + R[2, 2]) - 1.0)
    theta = math.atan2(s, c)
    if theta < _SMALL_ANGLE:
        return v
    if theta < math.pi - 1e-3:
        return v * (theta / s)
    B = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            B[i, j] = (0.5 * (R[i, j] + R[j, i]) - (c if i == j else 0.0)) / (1.0 - c)
    k = 0
    for i in range(1, 3):
        if B[i, i] > B[k, k]:
            k = i
    axis = B[:, k] / _norm(B[:, k])
    if axis[0] * v[0] + axis[1] * v[1] + axis[2] * v[2] < 0.0:
        axis = -axis
    return axis * theta


@njit(cache=True)
def integrate_twist(T, tw, dt):
    out = np.eye(4)
    Rn = _mat3(rotvec_to_matrix(tw[3:] * dt), T[:3, :3])
    out[:3, :3] = Rn
    for i in range(3):
        out[i, 3] = T[i, 3] + tw[i] * dt
    return out


@njit(cache=True)
def pose_error(Td, Tc):
    e = np.empty(6)
    for i in range(3):
        e[i] = Td[i, 3] - Tc[i, 3]
    e[3:] = matrix_to_rotvec(_mat3_bt(Td[:3, :3], Tc[:3, :3]))
    return e


@njit(cache=True)
def _is_rotation(R) -> bool:
    """ur3e._check_rotation_values' test (orthonormal within 1e-6, no reflection)."""
    worst = 0.0
    for i in range(3):
        for j in range(i, 3):
            g = R[0, i] * R[0, j] + R[1, i] * R[1, j] + R[2, i] * R[2, j]
            worst = max(worst, abs(g - (1.0 if i == j else 0.0)))
    if worst > _ORTHO_TOL:
        return False
    det = (
        R[0, 0] * (R[1, 1] * R[2, 2] - R[1, 2] * R[2, 1])
        - R[0, 1] * (R[1, 0] * R[2, 2] - R[1, 2] * R[2, 0])
        + R[0, 2] * (R[1, 0] * R[2, 1] - R[1, 1] * R[2, 0])
    )
    return det >= 0


@njit(cache=True)
def rotation_error(R1, R2) -> float:
    Rr = _mat3(R1.T.copy(), R2)
    cos_a = 0.5 * ((Rr[0, 0] + Rr[1, 1] + Rr[2, 2]) - 1.0)
    w = np.empty(3)
    w[0] = Rr[2, 1] - Rr[1, 2]
    w[1] = Rr[0, 2] - Rr[2, 0]
    w[2] = Rr[1, 0] - Rr[0, 1]
    return math.atan2(0.5 * _norm(w), cos_a)


# ---------------------------------------------------------------------- desired force
@njit(cache=True)
def _cross(a, b):
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@njit(cache=True)
def desired_force_direction(pi, pc, pp, fallback):
    """desired_force.desired_force_direction with the default tolerances (unit fallback)."""
    fb = fallback / math.sqrt(fallback[0] ** 2 + fallback[1] ** 2 + fallback[2] ** 2)
    step = pc - pp
    step_len = math.sqrt(step[0] * step[0] + step[1] * step[1] + step[2] * step[2])
    chord = pc - pi
    chord_len = math.sqrt(chord[0] * chord[0] + chord[1] * chord[1] + chord[2] * chord[2])
    if step_len <= MOTION_TOL_M or chord_len <= MOTION_TOL_M:
        return fb
    n_p = step / step_len
    c = _cross(chord / chord_len, n_p)
    sin_angle = math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2])
    if sin_angle <= COLLINEAR_TOL:
        return fb
    n_q = -c / sin_angle
    d = _cross(n_q, n_p)
    d /= math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if d[0] * fb[0] + d[1] * fb[1] + d[2] * fb[2] < 0.0:
        d = -d
    return d


@njit(cache=True)
def _pull_direction(p_c, edge, along):
    """PaperWrapEnv._fallback_direction of the fold: across the top edge, in the flap's plane."""
    d = p_c - edge
    d = d - (d[0] * along[0] + d[1] * along[1] + d[2] * along[2]) * along
    n = _norm(d)
    if n > 1e-9:
        return d / n
    out = np.zeros(3)
    out[1] = 1.0
    return out


@njit(cache=True)
def selection_matrix(axis):
    S = np.eye(6)
    n = axis / _norm(axis)
    for i in range(3):
        for j in range(3):
            S[i, j] -= n[i] * n[j]
    return S


# ---------------------------------------------------------------------- hybrid law
@njit(cache=True)
def _mul(a, b):
    x = a * b
    return min(max(x, -_BIG), _BIG)


@njit(cache=True)
def hybrid_step(e_p, de_p, e_f, f_d, S, kp, kf, kd_ratio, ki_ratio, dt, limits, state, F_prev):
    """HybridController.step with ``f_desired = f_d``. ``limits``: max linear / angular speed,
    max linear / angular integral term, the reset distance. ``state``: [integral (6),
    integral_term (6), has_prev]; ``F_prev`` the last force projector (both updated in place).
    Returns (cmd, status)."""
    for i in range(6):
        e_p[i] = min(max(e_p[i], -_BIG), _BIG)
        de_p[i] = min(max(de_p[i], -_BIG), _BIG)
        e_f[i] = min(max(e_f[i], -_BIG), _BIG)
    smax = 0.0
    for i in range(6):
        for j in range(6):
            smax = max(smax, abs(S[i, j]))
    if smax > _S_ENTRY_MAX:
        return np.zeros(6), ERR_SELECTION
    F = np.eye(6) - S
    integral = state[0:6].copy()
    if state[12] > 0.5:
        equal = True
        for i in range(6):
            for j in range(6):
                if F[i, j] != F_prev[i, j]:
                    equal = False
        if not equal and _spectral_norm_sym(F - F_prev) > limits[4]:
            integral[:] = 0.0
    F_prev[:, :] = F
    state[12] = 1.0
    Fe = _matvec(F, e_f)
    Fi = _matvec(F, integral)
    fd = np.empty(6)
    for i in range(6):
        fd[i] = min(max(f_d[i], -_BIG), _BIG)
    Ffd = _matvec(F, fd)
    vmaxes = np.empty(2)
    for b in range(2):
        lo = 3 * b
        # The force passed its target: reset the block (Clegg's reset integrator).
        if Fe[lo] * Fi[lo] + Fe[lo + 1] * Fi[lo + 1] + Fe[lo + 2] * Fi[lo + 2] < 0.0:
            for i in range(lo, lo + 3):
                Fi[i] = 0.0
        # Bound: the proportional law's free-space speed |F Kp_f f_idl|.
        free = np.empty(3)
        for k in range(3):
            free[k] = _mul(kf[lo + k], Ffd[lo + k])
        vmaxes[b] = min(limits[2 + b], math.sqrt(free[0] ** 2 + free[1] ** 2 + free[2] ** 2))
    for i in range(6):
        integral[i] = min(max(Fi[i] + _mul(Fe[i], dt), -_BIG), _BIG)
    term = np.empty(6)
    for i in range(6):
        term[i] = _mul(_mul(kf[i], ki_ratio), integral[i])
    for b in range(2):
        lo = 3 * b
        vmax = vmaxes[b]
        n = math.sqrt(term[lo] ** 2 + term[lo + 1] ** 2 + term[lo + 2] ** 2)
        if n > vmax:
            for i in range(lo, lo + 3):
                integral[i] *= vmax / n
                term[i] *= vmax / n
    state[0:6] = integral
    state[6:12] = _matvec(F, term)
    pos = np.empty(6)
    force = np.empty(6)
    for i in range(6):
        pos[i] = min(max(_mul(kp[i], e_p[i]) + _mul(_mul(kp[i], kd_ratio), de_p[i]), -_BIG), _BIG)
        force[i] = min(max(_mul(kf[i], e_f[i]) + term[i], -_BIG), _BIG)
    cmd = _matvec(S, pos) + _matvec(F, force)
    for b in range(2):
        lo = 3 * b
        vmax = limits[b]
        n = math.sqrt(cmd[lo] ** 2 + cmd[lo + 1] ** 2 + cmd[lo + 2] ** 2)
        if n > vmax:
            for i in range(lo, lo + 3):
                cmd[i] *= vmax / n
    return cmd, 0


# ---------------------------------------------------------------------- safety
@njit(cache=True)
def _force_code(fn, fm) -> int:
    if math.isfinite(fn) and math.isfinite(fm) and fn > fm:
        return _FORCE_LIMIT
    return 0


@njit(cache=True)
def _workspace_code(p, wb) -> int:
    if not (_finite(p) and _finite(wb)):
        return 0
    for i in range(3):
        if p[i] < wb[0, i] or p[i] > wb[1, i]:
            return _WORKSPACE
    return 0


@njit(cache=True)
def safe_joint_command_kernel(v, T, qc, Tb, tool, dt, fn, fm, wb, lim, q_out):
    """safety.safe_joint_command (inputs already shape-checked, limits validated).

    Returns the SafetyCode as an int (0: ``q_out`` holds the target), or ERR_NOT_ROTATION when
    the reference's IK would raise on a non-rotation.
    """
    if not (_finite(v) and _finite(T) and _finite(qc) and _finite(Tb) and _finite(tool)):
        kin_ok = False
    else:
        kin_ok = math.isfinite(dt)
    T_target = np.empty((4, 4))
    if kin_ok:
        T_target = integrate_twist(T, v, dt)
    if not kin_ok or not (_finite(T_target) and math.isfinite(fn) and math.isfinite(fm)
                          and _finite(wb)):  # fmt: skip
        code = _NONFINITE | _force_code(fn, fm)
        if kin_ok:
            code |= _workspace_code(T_target[:3, 3], wb)
        return code
    Tb_inv = np.eye(4)
    for i in range(3):
        for j in range(3):
            Tb_inv[i, j] = Tb[j, i]
        Tb_inv[i, 3] = -(Tb[0, i] * Tb[0, 3] + Tb[1, i] * Tb[1, 3] + Tb[2, i] * Tb[2, 3])
    M = _matmul(Tb_inv, T_target)
    T12 = np.empty(12)
    tool12 = np.empty(12)
    if pose12(M, T12) != POSE_OK or pose12(tool, tool12) != POSE_OK:
        return ERR_NOT_ROTATION
    Tf = _compose_inverse(T12, tool12)
    found = inverse_nearest12(Tf, qc, UR3E_C, q_out)
    code = 0
    if not found:
        code |= _IK_FAILED
    else:
        for i in range(6):
            if abs(q_out[i] - qc[i]) > lim[i] * dt:
                code |= _JOINT_SPEED
                break
    code |= _force_code(fn, fm)
    code |= _workspace_code(T_target[:3, 3], wb)
    return code


# ---------------------------------------------------------------------- the fused substep
@njit(cache=True)
def substep_kernel(
    T, R_ft, wrench, qc, T_via, p_init, p_prev, kp, kf, gains_ratio, f_r,
    mode, face_dir, edge, along, B, Tb, tool, wb, lim, params, limits,
    state, F_prev, T_cmd, prev_pe, q_out, f_idl, f_err,
):  # fmt: skip
    """One physics step of PaperWrapEnv's inner loop; returns the SafetyCode (>= 0, with
    ``q_out`` valid when 0) or a negative status for the reference's ValueErrors.

    ``params``: dt, f_max, leash (m), leash (rad). ``gains_ratio``: kd_ratio, ki_ratio.
    ``T_cmd``, ``prev_pe``, ``state``, ``F_prev`` are updated in place; ``f_idl`` (3) and
    ``f_err`` (6) are written.
    """
    dt, f_max, leash_m, leash_rad = params[0], params[1], params[2], params[3]
    if not (_finite(T) and _finite(T_via)):
        return ERR_NONFINITE_POSE
    pe = pose_error(T_via, T)
    pe_rate = (pe - prev_pe) / dt
    prev_pe[:] = pe
    applied = np.empty(6)
    applied[:3] = _matvec(R_ft, wrench[:3])
    applied[3:] = _matvec(R_ft, wrench[3:])
    p_c = T[:3, 3].copy()
    if mode == MODE_FACE:
        direction = face_dir.copy()
    elif mode == MODE_PLANES:
        direction = desired_force_direction(p_init, p_c, p_prev, _pull_direction(p_c, edge, along))
    else:
        direction = np.zeros(3)
    if mode == MODE_NONE:
        f_idl[:] = 0.0
        S = np.eye(6)
    else:
        for i in range(3):
            f_idl[i] = f_r * direction[i]
        S = selection_matrix(direction)
    if not _finite(applied):
        return ERR_NONFINITE_FORCE
    for i in range(3):
        f_err[i] = f_idl[i] - applied[i]
        f_err[3 + i] = 0.0 - applied[3 + i]
    S_task = _matmul(_matmul(B.T.copy(), S), B)
    f_d = np.zeros(6)
    f_d[:3] = f_idl
    cmd_task, status = hybrid_step(
        _tmatvec(B, pe), _tmatvec(B, pe_rate), _tmatvec(B, f_err), _tmatvec(B, f_d), S_task,
        kp, kf, gains_ratio[0], gains_ratio[1], dt, limits, state, F_prev,
    )  # fmt: skip
    if status < 0:
        return status
    cmd = _matvec(B, cmd_task)
    # The leash (PaperWrapEnv._leash).
    d = T_cmd[:3, 3] - T[:3, 3]
    n = _norm(d)
    if n > leash_m:
        for i in range(3):
            T_cmd[i, 3] = T[i, 3] + d[i] * (leash_m / n)
    if not (_is_rotation(T_cmd[:3, :3]) and _is_rotation(T[:3, :3])):
        return ERR_NOT_ROTATION
    if rotation_error(T_cmd[:3, :3], T[:3, :3]) > leash_rad:
        T_cmd[:3, :3] = T[:3, :3]
    force_norm = math.sqrt(applied[0] ** 2 + applied[1] ** 2 + applied[2] ** 2)
    code = safe_joint_command_kernel(
        cmd, T_cmd, qc, Tb, tool, dt, force_norm, f_max, wb, lim, q_out
    )
    if code == 0:
        T_cmd[:, :] = integrate_twist(T_cmd, cmd, dt)
    return code


# Packed layouts of substep_packed's arrays: one argument each, since unboxing an argument at
# the Python boundary costs about a microsecond and the loop runs at the physics rate.
VIA_SIZE = 22  # T_via (16), p_init (3), p_prev (3)
GAINS_SIZE = 15  # kp (6), kf (6), kd_ratio, ki_ratio, f_r
STATIC_SIZE = 99  # mode, face (3), edge (3), along (3), B (36), Tb (16), tool (16), wb (6),
# joint speed limits (6), dt, f_max, leash m, leash rad, controller limits (5)
STATE_SIZE = 71  # controller state (13), F_prev (36), T_cmd (16), prev_pe (6)
OUT_SIZE = 15  # q (6), f_idl (3), f_err (6)


@njit(cache=True)
def substep_packed(T, R_ft, wrench, qc, via, gains, static, state, out):
    """:func:`substep_kernel` with its inputs in the packed arrays above."""
    return substep_kernel(
        T, R_ft, wrench, qc, via[0:16].reshape((4, 4)), via[16:19], via[19:22],
        gains[0:6], gains[6:12], gains[12:14], gains[14], int(static[0]), static[1:4],
        static[4:7], static[7:10], static[10:46].reshape((6, 6)),
        static[46:62].reshape((4, 4)), static[62:78].reshape((4, 4)),
        static[78:84].reshape((2, 3)), static[84:90], static[90:94], static[94:99],
        state[0:13], state[13:49].reshape((6, 6)), state[49:65].reshape((4, 4)),
        state[65:71], out[0:6], out[6:9], out[9:15],
    )  # fmt: skip


# ---------------------------------------------------------------------- compilation
_WARM = {"done": False}


def warm_up() -> float:
    """Compile (or load from numba's on-disk cache) every kernel, once per process; returns
    the seconds it took. Called when the first compiled inner loop is made, so that no
    episode pays for compilation.

    Raises:
        RuntimeError: when numba can neither load nor compile the kernels, with what to do.
    """
    import time

    if _WARM["done"]:
        return 0.0
    t0 = time.perf_counter()
    try:
        T = np.eye(4)
        T[:3, 3] = (0.3, 0.1, 0.3)
        T[:3, :3] = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        B = np.eye(6)
        wb = np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 1.0]])
        lim = np.ones(6)
        q = np.array([0.0, -1.5, 1.5, -1.5, -1.5, 0.0])
        for mode in (MODE_FACE, MODE_PLANES, MODE_NONE):
            substep_kernel(
                T, np.eye(3), np.zeros(6), q, T.copy(), T[:3, 3].copy(), T[:3, 3].copy(),
                np.ones(6), np.full(6, 1e-3), np.array([0.05, 2.0]), 1.0, mode,
                np.array([0.0, 0.0, -1.0]), np.zeros(3), np.array([1.0, 0.0, 0.0]), B,
                np.eye(4), np.eye(4), wb, lim, np.array([0.01, 25.0, 0.004, 0.05]),
                np.array([0.1, 0.5, 0.02, 0.1, 0.5]), np.zeros(13), np.zeros((6, 6)),
                T.copy(), np.zeros(6), np.zeros(6), np.zeros(3), np.zeros(6),
            )  # fmt: skip
        safe_joint_command_kernel(
            np.zeros(6), T, q, np.eye(4), np.eye(4), 0.01, 0.0, 1.0, wb, lim, np.zeros(6)
        )
        static = np.zeros(STATIC_SIZE)
        static[10:46] = np.eye(6).ravel()
        static[46:62] = static[62:78] = np.eye(4).ravel()
        static[78:84] = wb.ravel()
        static[84:90] = 1.0
        static[90:94] = (0.01, 25.0, 0.004, 0.05)
        static[94:99] = (0.1, 0.5, 0.02, 0.1, 0.5)
        via = np.concatenate([T.ravel(), T[:3, 3], T[:3, 3]])
        state = np.zeros(STATE_SIZE)
        state[49:65] = T.ravel()
        substep_packed(
            T, np.eye(3), np.zeros(6), q, via, np.zeros(GAINS_SIZE), static, state,
            np.zeros(OUT_SIZE),
        )  # fmt: skip
    except Exception as exc:  # numba raises many types; all mean the same to the user
        raise RuntimeError(
            f"the compiled control loop could not be built ({type(exc).__name__}: {exc}). "
            "If numba's cache is unusable, point NUMBA_CACHE_DIR at a writable folder; to run "
            "without it, set PAPERWRAP_CONTROL=python (the reference path, same results, "
            "slower)"
        ) from exc
    _WARM["done"] = True
    return time.perf_counter() - t0


def safe_joint_command(
    v_cmd,
    T_world_tcp,
    q_current,
    dt: float,
    *,
    T_world_base,
    tool,
    force_norm: float,
    f_max: float,
    workspace_bounds,
    speed_limits=None,
):
    """:func:`paperwrap.control.safety.safe_joint_command` through the compiled kernel: the
    same arguments, checks, errors and result (for the fuzz tests and callers outside the
    inner loop)."""
    from paperwrap.control._arrays import as_array
    from paperwrap.control.safety import _check_bounds, _check_dt, _check_speed_limits
    from paperwrap.kinematics.ur3e import JOINT_SPEED_LIMITS_RAD_S

    v = as_array(v_cmd, (6,), "v_cmd")
    T = as_array(T_world_tcp, (4, 4), "T_world_tcp")
    qc = as_array(q_current, (6,), "q_current")
    Tb = as_array(T_world_base, (4, 4), "T_world_base")
    tl = np.eye(4) if tool is None else as_array(tool, (4, 4), "tool")
    dt_a = as_array(dt, (), "dt")
    fn = as_array(force_norm, (), "force_norm")
    fm = as_array(f_max, (), "f_max")
    wb = as_array(workspace_bounds, (2, 3), "workspace_bounds")
    lim = _check_speed_limits(JOINT_SPEED_LIMITS_RAD_S if speed_limits is None else speed_limits)
    _check_dt(dt_a)
    _check_bounds(wb)
    warm_up()
    q = np.zeros(6)
    code = safe_joint_command_kernel(
        v, T, qc, Tb, tl, float(dt_a), float(fn), float(fm), wb, np.ascontiguousarray(lim), q
    )
    if code == ERR_NOT_ROTATION:
        raise ValueError("T rotation is not orthonormal (max |R^T R - I| > 1e-06) or a reflection")
    return (q, SafetyCode.OK) if code == 0 else (None, SafetyCode(code))
