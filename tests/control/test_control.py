"""Tests for the robot-agnostic hybrid force/position control in ``paperwrap.control``."""

from __future__ import annotations

import functools
import math
import operator
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from paperwrap.control import (
    SAFETY_FLAGS,
    HybridController,
    HybridGains,
    Phase,
    SafetyCode,
    SafetyLog,
    SafetyMonitor,
    check_command,
    desired_force,
    desired_force_direction,
    force_error,
    integrate_twist,
    matrix_to_rotvec,
    pose_error,
    rotvec_to_matrix,
    safe_joint_command,
    selection_matrix,
    task_selection,
)
from paperwrap.kinematics.ur3e import JOINT_SPEED_LIMITS_RAD_S, forward

FUZZ = settings(max_examples=200, deadline=None)
FUZZ_FEW = settings(max_examples=60, deadline=None)

# --------------------------------------------------------------------------- fixtures

TOOL = np.eye(4)
TOOL[2, 3] = 0.1565
# A well-conditioned arm pose (away from wrist, elbow and shoulder singularities).
Q0 = np.array([0.3, -1.2, 1.4, -1.8, -1.57, 0.2])


def _base_pose() -> np.ndarray:
    c, s = math.cos(0.4), math.sin(0.4)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = (-0.28, 0.19, 0.05)
    return T


T_BASE = _base_pose()
T_TCP0 = T_BASE @ forward(Q0, TOOL)
BOUNDS = np.stack([T_TCP0[:3, 3] - 0.3, T_TCP0[:3, 3] + 0.3])
DT = 0.002


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _safe(v, *, q=Q0, T=T_TCP0, dt=DT, force_norm=1.0, f_max=20.0, bounds=BOUNDS):
    return safe_joint_command(
        v,
        T,
        q,
        dt,
        T_world_base=T_BASE,
        tool=TOOL,
        force_norm=force_norm,
        f_max=f_max,
        workspace_bounds=bounds,
    )


# --------------------------------------------------------------------------- desired force


def _arc(center, u, w, r, theta):
    return center + r * (math.cos(theta) * u + math.sin(theta) * w)


ARC_C = np.array([0.1, 0.2, 0.3])
ARC_U = _unit([1.0, 0.2, 0.1])
ARC_W = _unit(np.cross(ARC_U, [0.0, 0.3, 1.0]))
ARC_W = _unit(ARC_W - (ARC_W @ ARC_U) * ARC_U)


@pytest.mark.parametrize(("t_prev", "t_curr"), [(0.6, 0.65), (1.0, 1.001), (2.0, 1.95)])
def test_desired_force_on_arc_is_radial_through_the_centre(t_prev, t_curr):
    # On a circle through p_init the P/Q intersection is the chord's perpendicular bisector,
    # i.e. the line from the chord midpoint through the centre.
    r = 0.12
    p_init = _arc(ARC_C, ARC_U, ARC_W, r, 0.0)
    p_prev = _arc(ARC_C, ARC_U, ARC_W, r, t_prev)
    p_curr = _arc(ARC_C, ARC_U, ARC_W, r, t_curr)
    mid = 0.5 * (p_prev + p_curr)
    inward = _unit(ARC_C - mid)
    plane_n = np.cross(ARC_U, ARC_W)
    # A fallback only roughly inward (tilted out of the plane) still selects the sign.
    d_in = desired_force_direction(p_init, p_curr, p_prev, inward + 0.8 * plane_n)
    np.testing.assert_allclose(d_in, inward, atol=1e-9)
    assert d_in @ (ARC_C - p_curr) > 0  # points toward the centre
    d_out = desired_force_direction(p_init, p_curr, p_prev, -inward - 0.8 * plane_n)
    np.testing.assert_allclose(d_out, -inward, atol=1e-9)
    assert abs(d_in @ (p_curr - p_prev)) < 1e-12  # in plane P
    assert abs(d_in @ plane_n) < 1e-9  # in plane Q
    assert math.isclose(np.linalg.norm(d_in), 1.0, rel_tol=1e-12)


def test_desired_force_matches_the_papers_formula_up_to_sign():
    p_init, p_prev, p_curr = np.zeros(3), np.array([0.0, 0.05, 0.01]), np.array([0, 0.06, 0.02])
    n_p = _unit(p_curr - p_prev)
    n_q = _unit(np.cross(p_curr - p_init, p_prev - p_init))
    expected = _unit(np.cross(n_q, n_p))
    for fb in (expected + np.array([0.0, 0.0, 0.1]), -expected):
        d = desired_force_direction(p_init, p_curr, p_prev, fb)
        np.testing.assert_allclose(d, math.copysign(1.0, fb @ expected) * expected, atol=1e-12)


@pytest.mark.parametrize("reverse", [False, True])
def test_desired_force_sign_follows_fallback_whatever_the_travel_direction(reverse):
    # FT-1 of the paper pulls along +y and -z; reversing the travel flips n_Q x n_P, but the
    # returned direction stays in the fallback's half-space.
    pull = _unit([0.0, 1.0, -1.0])
    ts = (0.5, 0.52)
    c, u, w = np.zeros(3), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
    p_init = _arc(c, u, w, 0.1, 0.0 if not reverse else 1.0)
    p_prev, p_curr = (_arc(c, u, w, 0.1, t) for t in (ts[::-1] if reverse else ts))
    d = desired_force_direction(p_init, p_curr, p_prev, pull)
    assert d @ pull >= 0.0
    assert abs(d @ (p_curr - p_prev)) < 1e-12


@pytest.mark.parametrize(
    ("p_init", "p_curr", "p_prev", "why"),
    [
        ([0, 0, 0], [0, 0.02, 0], [0, 0.01, 0], "collinear straight stroke"),
        ([0, 0, 0], [0, 0.02, 1e-12], [0, 0.01, 0], "collinear within tolerance"),
        ([0, 0, 0], [0.1, 0.2, 0.0], [0.1, 0.2, 0.0], "standing still"),
        ([0, 0, 0], [0.1, 0.2, 0.0], [0.1, 0.2, 5e-10], "still within tolerance"),
        ([0.1, 0.2, 0], [0.1, 0.2, 0.0], [0.1, 0.19, 0.0], "back at the start"),
    ],
)
def test_desired_force_degenerate_cases_fall_back(p_init, p_curr, p_prev, why):
    press = [0.0, -2.0, 0.0]  # CT1-1 presses along -y; any length, normalised
    d = desired_force_direction(p_init, p_curr, p_prev, press)
    np.testing.assert_array_equal(d, [0.0, -1.0, 0.0], err_msg=why)


def test_desired_force_just_above_tolerance_is_not_the_fallback():
    d = desired_force_direction([0, 0, 0], [0, 0.02, 1e-5], [0, 0.01, 0], [1.0, 0.0, 0.0])
    assert abs(d[0]) < 1e-6  # perpendicular to the x fallback: computed, not fallen back
    # The raw direction was perpendicular to the fallback, so the sign is the formula's.
    assert math.isclose(np.linalg.norm(d), 1.0)


def test_desired_force_scales_with_f_r():
    args = ([0, 0, 0], [0, 0.06, 0.02], [0, 0.05, 0.01], [0, 0, -1])
    d = desired_force_direction(*args)
    np.testing.assert_allclose(desired_force(3.5, *args), 3.5 * d)
    np.testing.assert_array_equal(desired_force(0.0, *args), np.zeros(3))
    with pytest.raises(ValueError, match="magnitude"):
        desired_force(-1.0, *args)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("which", range(4))
def test_desired_force_rejects_nonfinite(bad, which):
    args = [[0.0, 0.0, 0.0], [0, 0.06, 0.02], [0, 0.05, 0.01], [0, 0, -1.0]]
    args[which] = list(args[which])
    args[which][1] = bad
    with pytest.raises(ValueError):
        desired_force_direction(*args)
    with pytest.raises(ValueError):
        desired_force(bad, *[[0, 0, 0], [0, 0.06, 0.02], [0, 0.05, 0.01], [0, 0, -1]])


def test_desired_force_rejects_zero_fallback():
    with pytest.raises(ValueError, match="fallback"):
        desired_force_direction([0, 0, 0], [0, 1, 0], [0, 0.5, 0], [0, 0, 0])


# --------------------------------------------------------------------------- selection

unit_axes = st.lists(st.floats(-10, 10), min_size=3, max_size=3).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)


@FUZZ_FEW
@given(unit_axes)
def test_selection_is_a_complementary_projector_pair(axis):
    S = selection_matrix(axis)
    n = np.concatenate([_unit(axis), np.zeros(3)])
    Fm = np.eye(6) - S
    np.testing.assert_allclose(S @ S, S, atol=1e-12)
    np.testing.assert_allclose(S, S.T, atol=0)
    np.testing.assert_allclose(S @ Fm, np.zeros((6, 6)), atol=1e-12)
    np.testing.assert_allclose(S + Fm, np.eye(6), atol=0)
    np.testing.assert_allclose(S @ n, np.zeros(6), atol=1e-12)  # S n = 0
    np.testing.assert_allclose(Fm @ n, n, atol=1e-12)  # force branch keeps n
    assert np.linalg.matrix_rank(Fm, tol=1e-9) == 1  # exactly one force direction
    np.testing.assert_array_equal(S[3:, 3:], np.eye(3))  # rotations position-controlled
    np.testing.assert_array_equal(S[:3, 3:], np.zeros((3, 3)))
    m = np.concatenate([_unit(np.cross(n[:3], [0.3, -0.7, 0.2])), np.zeros(3)])
    np.testing.assert_allclose(S @ m, m, atol=1e-12)  # across the axis: position


def test_selection_ct2_is_position_only():
    np.testing.assert_array_equal(selection_matrix(None), np.eye(6))
    np.testing.assert_array_equal(task_selection(Phase.CT2, None), np.eye(6))
    np.testing.assert_array_equal(task_selection(Phase.CT2, [0, 1, 0]), np.eye(6))
    assert not Phase.CT2.has_force_axis and Phase.FT.has_force_axis


@pytest.mark.parametrize("phase", [Phase.FT, Phase.CT1])
def test_task_selection_force_phases(phase):
    S = task_selection(phase, [0.0, -3.0, 0.0])
    np.testing.assert_allclose(S, selection_matrix([0.0, 1.0, 0.0]))
    assert S[1, 1] == 0.0 and S[0, 0] == 1.0
    with pytest.raises(ValueError, match="force direction"):
        task_selection(phase, None)


@pytest.mark.parametrize("axis", [[0, 0, 0], [math.nan, 1, 0], [math.inf, 0, 0], [1, 0]])
def test_selection_rejects_bad_axes(axis):
    with pytest.raises(ValueError):
        selection_matrix(axis)


# --------------------------------------------------------------------------- hybrid


def _gains(kp=1.0, kf=0.01, kd=0.0, ki=0.0) -> HybridGains:
    return HybridGains(np.full(6, kp), np.full(6, kf), kd_ratio=kd, ki_ratio=ki)


def test_hybrid_pure_position_is_pd():
    ctl = HybridController()
    g = HybridGains(np.array([1.0, 2.0, 3.0, 0.5, 0.4, 0.3]), np.full(6, 0.1), 0.1, 2.0)
    e = np.array([0.01, -0.005, 0.002, 0.02, -0.01, 0.03])
    de = np.array([-0.01, 0.02, 0.0, 0.1, 0.0, -0.05])
    f_e = np.array([5.0, -3.0, 2.0, 0.1, 0.2, 0.3])  # ignored: nothing is force-controlled
    cmd = ctl.step(e, de, f_e, np.eye(6), g, DT)
    np.testing.assert_allclose(cmd, g.kp_pos * e + 0.1 * g.kp_pos * de, rtol=1e-12)
    np.testing.assert_array_equal(ctl.integral, np.zeros(6))


def test_hybrid_force_error_moves_along_the_force_axis_only():
    n = _unit([1.0, 2.0, -1.0])
    m = _unit(np.cross(n, [0.0, 0.0, 1.0]))
    S = selection_matrix(n)
    ctl = HybridController()
    f_e = np.concatenate([2.0 * n, np.zeros(3)])
    cmd = ctl.step(np.zeros(6), np.zeros(6), f_e, S, _gains(kf=0.01), DT)
    np.testing.assert_allclose(cmd[:3], 0.02 * n, atol=1e-15)
    assert abs(cmd[:3] @ m) < 1e-15 and abs(cmd[:3] @ np.cross(n, m)) < 1e-15
    np.testing.assert_array_equal(cmd[3:], np.zeros(3))
    # A force error across the axis and a position error along it are both ignored.
    ctl.reset()
    across = np.concatenate([5.0 * m, np.zeros(3)])
    along = np.concatenate([0.01 * n, np.zeros(3)])
    cmd = ctl.step(along, along, across, S, _gains(kd=0.5, ki=3.0), DT)
    np.testing.assert_allclose(cmd, np.zeros(6), atol=1e-15)
    np.testing.assert_allclose(ctl.integral, np.zeros(6), atol=1e-15)  # only (I - S) integrates


def test_hybrid_force_sign_loads_the_contact():
    # CT1 presses into the face along -y; the sensor reads 2 N of the wanted 5 N: move into it.
    press = np.array([0.0, -1.0, 0.0])
    f_err = force_error(np.concatenate([5.0 * press, np.zeros(3)]), [0, -2.0, 0, 0, 0, 0])
    cmd = HybridController().step(
        np.zeros(6), np.zeros(6), f_err, task_selection(Phase.CT1, press), _gains(), DT
    )
    assert cmd[1] < 0 and cmd[0] == 0 and cmd[2] == 0
    # Overpressing (9 N read): back off.
    f_err = force_error(np.concatenate([5.0 * press, np.zeros(3)]), [0, -9.0, 0, 0, 0, 0])
    cmd = HybridController().step(
        np.zeros(6), np.zeros(6), f_err, task_selection(Phase.CT1, press), _gains(), DT
    )
    assert cmd[1] > 0


def test_hybrid_integral_anti_windup_and_reset():
    n = _unit([0.0, 1.0, -1.0])
    S = selection_matrix(n)
    f_e = np.concatenate([5.0 * n, np.zeros(3)])
    g = _gains(kf=0.01, ki=10.0)  # Ki_f = 0.1 (m/s)/(N s): the bound is reached in ~20 steps
    ctl = HybridController(max_integral_linear=0.02, max_linear_speed=1.0)
    for _ in range(2000):
        cmd = ctl.step(np.zeros(6), np.zeros(6), f_e, S, g, DT)
    term = ctl.integral_term
    assert np.linalg.norm(term[:3]) <= 0.02 * (1 + 1e-12)
    assert np.linalg.norm(term[:3]) == pytest.approx(0.02)  # saturated, not wound up
    np.testing.assert_allclose(cmd[:3], (0.05 + 0.02) * n, atol=1e-12)
    np.testing.assert_allclose(np.abs(ctl.integral[:3] * g.ki_force[:3]) @ np.abs(n), 0.02)
    # Reversing the error unwinds at once (a wound-up integral would keep pushing for ~1 s).
    for _ in range(40):
        cmd = ctl.step(np.zeros(6), np.zeros(6), -f_e, S, g, DT)
    assert cmd[:3] @ n < 0
    ctl.reset()
    np.testing.assert_array_equal(ctl.integral, np.zeros(6))
    np.testing.assert_array_equal(ctl.integral_term, np.zeros(6))
    cmd = ctl.step(np.zeros(6), np.zeros(6), f_e, S, g, DT)
    np.testing.assert_allclose(cmd[:3], (0.05 + 0.1 * 5.0 * DT) * n, atol=1e-15)


def _wind_up(ctl, n, steps=200):
    g = _gains(kf=0.01, ki=10.0)
    f_e = np.concatenate([5.0 * n, np.zeros(3)])
    for _ in range(steps):
        ctl.step(np.zeros(6), np.zeros(6), f_e, selection_matrix(n), g, DT)
    return g


@pytest.mark.parametrize(("angle_deg", "resets"), [(0.0, False), (20.0, False), (45.0, True)])
def test_hybrid_integral_resets_when_the_axis_turns(angle_deg, resets):
    ctl = HybridController(max_integral_linear=0.02)
    n1 = np.array([1.0, 0.0, 0.0])
    g = _wind_up(ctl, n1)
    a = math.radians(angle_deg)
    n2 = np.array([math.cos(a), math.sin(a), 0.0])
    ctl.step(np.zeros(6), np.zeros(6), np.zeros(6), selection_matrix(n2), g, DT)
    kept = np.linalg.norm(ctl.integral_term[:3])
    if resets:
        assert kept == 0.0
    else:  # projected onto the new axis: |term| cos(angle)
        assert kept == pytest.approx(0.02 * math.cos(a), rel=1e-9)


def test_hybrid_integral_resets_across_a_position_only_phase():
    ctl = HybridController()
    n = np.array([0.0, 0.0, -1.0])
    g = _wind_up(ctl, n)
    ctl.step(np.zeros(6), np.zeros(6), np.zeros(6), np.eye(6), g, DT)  # CT2: nothing integrates
    np.testing.assert_array_equal(ctl.integral_term, np.zeros(6))
    ctl.step(np.zeros(6), np.zeros(6), np.zeros(6), selection_matrix(n), g, DT)
    np.testing.assert_array_equal(ctl.integral, np.zeros(6))


def test_hybrid_integral_is_bounded_by_the_free_space_speed_of_the_target():
    # Pushing a yielding flap: 8 N wanted, 2 N felt, for seconds.
    n = _unit([0.0, 0.0, -1.0])
    S = selection_matrix(n)
    f_d = np.concatenate([8.0 * n, np.zeros(3)])
    f_e = np.concatenate([6.0 * n, np.zeros(3)])
    g = _gains(kf=1e-3, ki=10.0)
    bounded, free = HybridController(max_linear_speed=1.0), HybridController(max_linear_speed=1.0)
    for _ in range(2000):
        cmd = bounded.step(np.zeros(6), np.zeros(6), f_e, S, g, DT, f_desired=f_d)
        free.step(np.zeros(6), np.zeros(6), f_e, S, g, DT)
    # The integral adds at most Kp_f |f_idl| = 8 mm/s, not the fixed 20 mm/s clamp.
    assert np.linalg.norm(bounded.integral_term[:3]) == pytest.approx(8e-3)
    assert np.linalg.norm(free.integral_term[:3]) == pytest.approx(0.02)
    np.testing.assert_allclose(cmd[:3], (6e-3 + 8e-3) * n, atol=1e-12)
    # No target, no integral (f_r = 0 never winds up).
    ctl = HybridController()
    for _ in range(100):
        ctl.step(np.zeros(6), np.zeros(6), f_e, S, g, DT, f_desired=np.zeros(6))
    np.testing.assert_array_equal(ctl.integral_term, np.zeros(6))


def test_hybrid_integral_resets_when_the_force_passes_its_target():
    n = _unit([1.0, 0.0, -1.0])
    S = selection_matrix(n)
    f_d = np.concatenate([15.0 * n, np.zeros(3)])
    g = _gains(kf=1e-3, ki=10.0)
    ctl = HybridController(max_linear_speed=1.0)
    for _ in range(500):
        ctl.step(np.zeros(6), np.zeros(6), f_d * 0.8, S, g, DT, f_desired=f_d)
    assert ctl.integral_term[:3] @ n > 0.01  # wound up pushing towards the face
    # The face is met: 3 N over the target. The wound-up push is dropped in that step, and
    # the integral starts again from the new error alone.
    over = np.concatenate([-3.0 * n, np.zeros(3)])
    cmd = ctl.step(np.zeros(6), np.zeros(6), over, S, g, DT, f_desired=f_d)
    np.testing.assert_allclose(ctl.integral[:3], -3.0 * n * DT, atol=1e-15)
    assert cmd[:3] @ n < 0  # backs off at once
    # A plain integral keeps pushing into the face for many steps.
    plain = HybridController(max_linear_speed=1.0)
    for _ in range(500):
        plain.step(np.zeros(6), np.zeros(6), f_d * 0.8, S, g, DT)
    assert plain.step(np.zeros(6), np.zeros(6), over, S, g, DT)[:3] @ n > 0


def test_hybrid_rejects_a_nonfinite_target():
    with pytest.raises(ValueError, match="f_desired"):
        HybridController().step(
            np.zeros(6), np.zeros(6), np.zeros(6), np.eye(6), _gains(), DT,
            f_desired=np.full(6, math.nan),
        )  # fmt: skip


def test_hybrid_output_is_speed_clipped_keeping_direction():
    ctl = HybridController(max_linear_speed=0.1, max_angular_speed=0.5)
    g = _gains(kp=1e9, kf=1e9, kd=1e3, ki=1e6)
    e = np.array([0.3, -0.4, 0.0, 0.0, 0.0, 2.0])
    cmd = ctl.step(e, np.zeros(6), np.zeros(6), np.eye(6), g, DT)
    np.testing.assert_allclose(cmd[:3], 0.1 * _unit(e[:3]), rtol=1e-12)
    np.testing.assert_allclose(cmd[3:], [0.0, 0.0, 0.5], rtol=1e-12)
    huge = HybridGains(np.full(6, 1e300), np.full(6, 1e300), 1e300, 1e300)
    cmd = ctl.step(np.full(6, 1e300), np.full(6, -1e300), np.full(6, 1e300), np.eye(6), huge, DT)
    assert np.all(np.isfinite(cmd)) and np.linalg.norm(cmd[:3]) <= 0.1 * (1 + 1e-12)


@pytest.mark.parametrize("which", range(3))
def test_hybrid_rejects_nonfinite_errors(which):
    args = [np.zeros(6), np.zeros(6), np.zeros(6)]
    args[which][2] = math.nan
    with pytest.raises(ValueError):
        HybridController().step(*args, np.eye(6), _gains(), DT)


def test_hybrid_rejects_bad_configuration():
    with pytest.raises(ValueError):
        HybridGains(np.full(6, -1.0), np.ones(6))
    with pytest.raises(ValueError):
        HybridGains(np.ones(6), np.ones(6), kd_ratio=math.nan)
    with pytest.raises(ValueError):
        HybridGains(np.ones(5), np.ones(6))
    with pytest.raises(ValueError, match="selection"):
        HybridController().step(np.zeros(6), np.zeros(6), np.zeros(6), 5 * np.eye(6), _gains(), DT)
    with pytest.raises(ValueError, match="dt"):
        HybridController().step(np.zeros(6), np.zeros(6), np.zeros(6), np.eye(6), _gains(), 0.0)
    with pytest.raises(ValueError):
        HybridController(max_linear_speed=0.0)


# --------------------------------------------------------------------------- rotations

rotvecs = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array)


@FUZZ_FEW
@given(rotvecs, st.floats(0.0, math.pi - 1e-9))
def test_rotvec_roundtrip(direction, angle):
    if np.linalg.norm(direction) < 1e-3:
        direction = np.array([0.0, 0.0, 1.0])
    rv = _unit(direction) * angle
    R = rotvec_to_matrix(rv)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    back = matrix_to_rotvec(R)
    np.testing.assert_allclose(rotvec_to_matrix(back), R, atol=1e-9)
    if angle < math.pi - 1e-6:
        np.testing.assert_allclose(back, rv, atol=1e-8)


@pytest.mark.parametrize("angle", [math.pi - 1e-4, math.pi - 2e-3, math.pi])
@pytest.mark.parametrize("axis", [[0.3, -0.5, 0.8], [-1.0, 0.0, 0.0], [0.1, 0.9, -0.2]])
def test_rotvec_near_pi(angle, axis):
    rv = _unit(axis) * angle
    back = matrix_to_rotvec(rotvec_to_matrix(rv))
    if angle < math.pi:
        np.testing.assert_allclose(back, rv, atol=1e-9)
    else:  # +-axis * pi are the same rotation
        assert min(np.linalg.norm(back - rv), np.linalg.norm(back + rv)) < 1e-9


def test_twist_integration_and_pose_error_are_inverse():
    twist = np.array([0.02, -0.01, 0.03, 0.1, -0.2, 0.3])
    T1 = integrate_twist(T_TCP0, twist, 0.5)
    np.testing.assert_allclose(T1[:3, 3], T_TCP0[:3, 3] + 0.5 * twist[:3])
    np.testing.assert_allclose(T1[:3, :3], rotvec_to_matrix(0.5 * twist[3:]) @ T_TCP0[:3, :3])
    np.testing.assert_allclose(pose_error(T1, T_TCP0), 0.5 * twist, atol=1e-12)


# --------------------------------------------------------------------------- safety


def test_safe_joint_command_reaches_the_integrated_pose():
    v = np.array([0.05, -0.02, 0.03, 0.0, 0.0, 0.5])
    q, code = _safe(v, dt=0.01)
    assert code == SafetyCode.OK and q is not None
    T_reached = T_BASE @ forward(q, TOOL)
    T_want = integrate_twist(T_TCP0, v, 0.01)
    np.testing.assert_allclose(T_reached, T_want, atol=1e-9)
    assert np.all(np.abs(q - Q0) <= JOINT_SPEED_LIMITS_RAD_S * 0.01)


def test_safety_ik_failed():
    far = np.array([0.0, 0.0, 300.0, 0, 0, 0])  # 3 m up in 10 ms: out of reach
    big_box = np.stack([T_TCP0[:3, 3] - 10.0, T_TCP0[:3, 3] + 10.0])
    q, code = _safe(far, dt=0.01, bounds=big_box)
    assert q is None and code == SafetyCode.IK_FAILED
    code = check_command(Q0, None, DT, 0.0, 10.0, T_TCP0[:3, 3], BOUNDS)
    assert code == SafetyCode.IK_FAILED


@pytest.mark.parametrize("joint", range(6))
def test_safety_joint_speed(joint):
    step = np.zeros(6)
    step[joint] = JOINT_SPEED_LIMITS_RAD_S[joint] * DT
    p = T_TCP0[:3, 3]
    assert check_command(Q0, Q0 + 0.99 * step, DT, 0.0, 10.0, p, BOUNDS) == SafetyCode.OK
    assert check_command(Q0, Q0 - 1.01 * step, DT, 0.0, 10.0, p, BOUNDS) == SafetyCode.JOINT_SPEED


def test_safety_joint_speed_via_cartesian_command():
    # 1 rad/s about the TCP's own axis is fine; 1000 rad/s for 2 ms is 2 rad of wrist spin.
    spin = np.concatenate([np.zeros(3), 1000.0 * T_TCP0[:3, 2]])
    q, code = _safe(spin)
    assert q is None and code & SafetyCode.JOINT_SPEED
    q, code = _safe(spin / 1000.0)
    assert code == SafetyCode.OK and q is not None


def test_safety_force_limit():
    p = T_TCP0[:3, 3]
    assert check_command(Q0, Q0, DT, 20.0, 20.0, p, BOUNDS) == SafetyCode.OK
    assert check_command(Q0, Q0, DT, 20.1, 20.0, p, BOUNDS) == SafetyCode.FORCE_LIMIT
    q, code = _safe(np.zeros(6), force_norm=25.0, f_max=20.0)
    assert q is None and code == SafetyCode.FORCE_LIMIT


@pytest.mark.parametrize("axis", range(3))
@pytest.mark.parametrize("side", [0, 1])
def test_safety_workspace(axis, side):
    p = T_TCP0[:3, 3].copy()
    p[axis] = BOUNDS[side, axis] + (1e-6 if side else -1e-6)
    assert check_command(Q0, Q0, DT, 0.0, 10.0, p, BOUNDS) == SafetyCode.WORKSPACE
    p[axis] = BOUNDS[side, axis]  # on the boundary is inside
    assert check_command(Q0, Q0, DT, 0.0, 10.0, p, BOUNDS) == SafetyCode.OK
    tight = BOUNDS.copy()
    tight[side, axis] = T_TCP0[axis, 3] + (-1e-3 if side else 1e-3)  # TCP just outside
    v = np.zeros(6)
    q, code = _safe(v, bounds=tight)
    assert q is None and code == SafetyCode.WORKSPACE


@pytest.mark.parametrize("which", range(7))
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_safety_nonfinite_check_command(which, bad):
    args = [Q0.copy(), Q0.copy(), DT, 1.0, 10.0, T_TCP0[:3, 3].copy(), BOUNDS.copy()]
    if isinstance(args[which], np.ndarray):
        args[which].flat[0] = bad
    else:
        args[which] = bad
    assert check_command(*args) & SafetyCode.NONFINITE


@pytest.mark.parametrize("target", ["v", "T", "q", "dt", "force", "f_max", "bounds"])
def test_safety_nonfinite_safe_joint_command(target):
    v, T, q = np.zeros(6), T_TCP0.copy(), Q0.copy()
    kw = {"dt": DT, "force_norm": 1.0, "f_max": 20.0, "bounds": BOUNDS.copy()}
    if target == "v":
        v[4] = math.nan
    elif target == "T":
        T[0, 3] = math.inf
    elif target == "q":
        q[2] = math.nan
    elif target == "bounds":
        kw["bounds"][1, 0] = math.nan
    else:
        kw[{"dt": "dt", "force": "force_norm", "f_max": "f_max"}[target]] = math.nan
    qt, code = _safe(v, q=q, T=T, **kw)
    assert qt is None and code & SafetyCode.NONFINITE


def test_safety_ors_every_violation_of_one_command():
    p = BOUNDS[1] + 1.0
    code = check_command(Q0, None, DT, 50.0, 20.0, p, BOUNDS)
    assert code == SafetyCode.IK_FAILED | SafetyCode.FORCE_LIMIT | SafetyCode.WORKSPACE


def test_safety_rejects_programming_errors():
    with pytest.raises(ValueError, match="dt"):
        check_command(Q0, Q0, 0.0, 0.0, 10.0, T_TCP0[:3, 3], BOUNDS)
    with pytest.raises(ValueError):
        check_command(Q0[:5], Q0, DT, 0.0, 10.0, T_TCP0[:3, 3], BOUNDS)
    with pytest.raises(ValueError, match="lower"):
        check_command(Q0, Q0, DT, 0.0, 10.0, T_TCP0[:3, 3], BOUNDS[::-1])


def test_safety_log_ors_and_counts_inner_steps():
    log = SafetyLog()
    F, J, W = SafetyCode.FORCE_LIMIT, SafetyCode.JOINT_SPEED, SafetyCode.WORKSPACE
    log.extend([SafetyCode.OK, F, SafetyCode.OK, J | W, F, SafetyCode.OK])
    assert log.code == F | J | W  # not only the last (OK) step
    assert (log.count(F), log.count(J), log.count(W), log.count(SafetyCode.IK_FAILED)) == (
        2,
        1,
        1,
        0,
    )
    assert log.steps == 6
    np.testing.assert_array_equal(log.counts_array(), [0, 1, 2, 1, 0])
    code, counts = log.pop()
    assert code == F | J | W and counts["FORCE_LIMIT"] == 2
    assert log.code == SafetyCode.OK and log.steps == 0 and sum(log.counts.values()) == 0
    with pytest.raises(ValueError):
        log.record(64)
    with pytest.raises(ValueError):
        log.count(F | J)


@FUZZ
@given(st.lists(st.integers(0, 31), max_size=30))
def test_safety_log_or_property(codes):
    log = SafetyLog()
    log.extend(codes)
    assert int(log.code) == functools.reduce(operator.or_, codes, 0)
    for flag in SAFETY_FLAGS:
        assert log.count(flag) == sum(1 for c in codes if c & flag)


def test_safety_monitor_logs_every_check():
    mon = SafetyMonitor(f_max=20.0, workspace_bounds=BOUNDS, T_world_base=T_BASE, tool=TOOL)
    q, code = mon.joint_command(np.zeros(6), T_TCP0, Q0, DT, force_norm=1.0)
    assert code == SafetyCode.OK and q is not None
    mon.joint_command(np.zeros(6), T_TCP0, Q0, DT, force_norm=30.0)
    mon.check(Q0, None, DT, 1.0, T_TCP0[:3, 3])
    mon.joint_command(np.zeros(6), T_TCP0, Q0, DT, force_norm=1.0)
    assert mon.log.code == SafetyCode.FORCE_LIMIT | SafetyCode.IK_FAILED
    assert mon.log.steps == 4 and mon.log.count(SafetyCode.FORCE_LIMIT) == 1


# --------------------------------------------------------------------------- fuzzing

gain = st.one_of(st.floats(0.0, 10.0), st.floats(0.0, 1e300), st.sampled_from([0.0, 1e12]))
error = st.floats(-1e6, 1e6)
bad_value = st.sampled_from([math.nan, math.inf, -math.inf])


@FUZZ
@given(
    kp=st.lists(gain, min_size=6, max_size=6),
    kf=st.lists(gain, min_size=6, max_size=6),
    kd=gain,
    ki=gain,
    errs=st.lists(error, min_size=18, max_size=18),
    axis=st.one_of(st.none(), unit_axes),
    dq=st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6),
    dt=st.floats(1e-4, 0.05),
    raw_v=st.one_of(st.none(), st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6)),
    inject=st.one_of(st.none(), st.tuples(st.sampled_from(["v", "q", "T", "f"]), bad_value)),
    force_norm=st.floats(0.0, 100.0),
)
def test_fuzz_safe_joint_command_never_sends_unsafe_targets(
    kp, kf, kd, ki, errs, axis, dq, dt, raw_v, inject, force_norm
):
    gains = HybridGains(np.array(kp), np.array(kf), kd_ratio=kd, ki_ratio=ki)
    e = np.array(errs).reshape(3, 6)
    ctl = HybridController()
    S = selection_matrix(axis)
    v = ctl.step(e[0], e[1], e[2], S, gains, dt)
    assert np.all(np.isfinite(v))
    assert np.linalg.norm(v[:3]) <= ctl.max_linear_speed * (1 + 1e-9)
    assert np.linalg.norm(v[3:]) <= ctl.max_angular_speed * (1 + 1e-9)
    if raw_v is not None:  # commands from elsewhere: up to km/s
        v = np.array(raw_v)
    q = Q0 + np.array(dq)
    T = T_BASE @ forward(q, TOOL)
    if inject is not None:
        where, bad = inject
        if where == "v":
            v = v.copy()
            v[len(errs) % 6] = bad
        elif where == "q":
            q = q.copy()
            q[3] = bad
        elif where == "T":
            T = T.copy()
            T[1, 3] = bad
        else:
            force_norm = bad
    bounds = np.stack([T_TCP0[:3, 3] - 0.4, T_TCP0[:3, 3] + 0.4])
    q_t, code = _safe(v, q=q, T=T, dt=dt, force_norm=force_norm, f_max=60.0, bounds=bounds)
    assert (q_t is None) == (code != SafetyCode.OK)
    if inject is not None:
        assert q_t is None and code & SafetyCode.NONFINITE
    if q_t is not None:
        assert np.all(np.isfinite(q_t))
        assert np.all(np.abs(q_t - q) <= JOINT_SPEED_LIMITS_RAD_S * dt)
        assert force_norm <= 60.0


def test_control_does_not_import_the_simulator():
    # The control law sits above both MuJoCo and the real robot.
    code = "import sys, paperwrap.control; sys.exit('mujoco' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
