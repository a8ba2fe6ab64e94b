"""Hybrid position/force control law whose gains the RL policy sets.

At every physics step the controller turns a position error, its rate and a force error into
a Cartesian *velocity* command (an admittance law):

    cmd = S (Kp_p e_p + Kd_p de_p/dt) + (I - S) (Kp_f e_f + Ki_f int e_f dt)

``S`` is the position-selection matrix of :mod:`paperwrap.control.selection`.  The command is
a velocity twist ``[v (m/s), w (rad/s)]`` because the layer below (IK plus joint position
servos in the simulator, ``servoj``-style joint targets on a real UR3e) follows positions: a
velocity integrated over one step is a small, bounded position increment whatever the gains,
and the force loop becomes an admittance -- a force error makes the tool *move*, so against a
stiff box the contact force changes by stiffness x speed x dt per step, which the speed limit
bounds.

Units: ``kp_pos`` in 1/s (m/s per m, rad/s per rad), ``kd_ratio`` in s (so ``Kd_p = kd_ratio
Kp_p`` is dimensionless), ``kp_force`` in (m/s)/N and (rad/s)/(N m), ``ki_ratio`` in 1/s
(``Ki_f = ki_ratio Kp_f``).  Fixed ratios keep the policy's action space at two 6-vectors: the
seed paper learns stiffness-like gains and derives the damping and integral gains from them.

Sign of the force error.  Moving along ``+e_f`` must *increase* the force the tool applies in
that direction, so ``e_f = f_idl - f_applied``: desired minus measured, both as the force the
tool applies on its surroundings (:func:`force_error`).  The cell's weight-compensated wrist
F/T reading is that applied force (pressing down reads +z along the downward tool axis, see
``paperwrap.sim.scripted``).  Written with the environment's reaction on the tool,
``f_c = -f_applied``, and the desired reaction ``-f_idl``, the same vector is ``f_c - (-f_idl)``;
taking ``f_c - f_idl`` with both as applied forces would have the opposite sign and push the
tool away from the contact it should load (positive feedback).

Integral anti-windup: only the force-controlled part ``(I - S) e_f`` is integrated, the stored
integral is re-projected onto the current force subspace at every step, and it is clamped so
that ``|Ki_f int e_f|`` (Euclidean norm of the linear and of the angular block) never exceeds
``max_integral_linear`` / ``max_integral_angular``.  The clamp uses the gains of the current
step, so a policy raising ``Ki_f`` can never release more than that bound.  When the force
subspace turns by more than ``reset_angle_deg`` (default 30 deg) between steps -- a new
subtask, or ``f_idl`` swinging round -- the integral is reset: force accumulated along the old
axis says nothing about the new one.

Contact transitions (given ``f_desired``).  Pushing a yielding flap before it meets the box,
the error stays large for seconds; a free integral then winds up to several times the
proportional speed and the tool hits the face fast enough to overshoot to the force limit
(thick top-edge press at f_r = 8 N: 30 N, the integral at 14 mm/s over a 2.7 mm/s
proportional term).  Two standard remedies, both on the integral alone:

- the integral's term is bounded by the proportional law's own free-space speed
  ``|(I - S) Kp_f f_idl|`` per block, so the integral at most doubles the approach speed the
  gains choose (a bound set by the step's gains and target, not by a new constant);
- reset control (Clegg's reset integrator; Beker, Hollot and Chait, "Fundamental properties
  of reset control systems", Automatica 40, 2004): a block's integral is zeroed when the
  force error turns against it, i.e. when the force passes its target, so the wound-up
  approach speed does not carry on into the face.

Output: the linear and angular blocks are scaled down (direction kept, so clipping never adds
motion across the force axis) to ``max_linear_speed`` / ``max_angular_speed``.  Intermediate
products are bounded at ``1e100`` so that absurd gains or errors saturate instead of
overflowing to inf/NaN.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from paperwrap.control._arrays import FloatArray, as_finite, as_positive_scalar

__all__ = ["HybridController", "HybridGains", "force_error"]

_BIG = 1e100  # bound on intermediate products: squares stay finite in float64
_S_ENTRY_MAX = 1.0 + 1e-6  # entries of a projector (or 0..1 weights) lie in [-1, 1]


def _bounded(x: FloatArray) -> FloatArray:
    # Callers never form NaN (finite inputs; every product is bounded before it is summed),
    # so clipping +-inf from an overflow is all that is needed.
    return np.clip(x, -_BIG, _BIG)


def _mul(a: FloatArray, b: FloatArray) -> FloatArray:
    # Finite a, b: the product can only overflow to +-inf (never NaN), which is saturated.
    with np.errstate(over="ignore"):
        return np.clip(a * b, -_BIG, _BIG)


def _clip_norm(v: FloatArray, vmax: float) -> FloatArray:
    n = float(np.linalg.norm(v))
    return v * (vmax / n) if n > vmax else v


def force_error(f_desired: ArrayLike, f_applied: ArrayLike) -> FloatArray:
    """``f_desired - f_applied`` (6,): the force error with the sign the controller expects.

    Both wrenches are what the tool applies on its surroundings (``f_idl``; the cell's wrist
    F/T reading), in the controller's common frame.  See the module docstring for why this,
    and not measured minus desired, is the admittance sign.

    Raises:
        ValueError: on NaN/inf or shapes other than (6,).
    """
    return as_finite(f_desired, (6,), "f_desired") - as_finite(f_applied, (6,), "f_applied")


@dataclass(frozen=True)
class HybridGains:
    """Gains of one policy step (see the module docstring for units).

    Attributes:
        kp_pos: position gains per direction, shape (6,), ``>= 0``.
        kp_force: force gains per direction, shape (6,), ``>= 0``.
        kd_ratio: ``Kd_p = kd_ratio * kp_pos``, ``>= 0``.
        ki_ratio: ``Ki_f = ki_ratio * kp_force``, ``>= 0``.
    """

    kp_pos: FloatArray
    kp_force: FloatArray
    kd_ratio: float = 0.0
    ki_ratio: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kp_pos", "kp_force"):
            arr = as_finite(getattr(self, name), (6,), name)
            if (arr < 0.0).any():
                raise ValueError(f"{name} must be >= 0, got {arr!r}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        for name in ("kd_ratio", "ki_ratio"):
            v = float(as_finite(getattr(self, name), (), name))
            if v < 0.0:
                raise ValueError(f"{name} must be >= 0, got {v}")
            object.__setattr__(self, name, v)

    # Cached: one gains object serves all physics steps of a policy step.
    @functools.cached_property
    def kd_pos(self) -> FloatArray:
        """Derivative gains of the position loop, ``kd_ratio * kp_pos``."""
        out = _mul(self.kp_pos, np.full(6, self.kd_ratio))
        out.setflags(write=False)
        return out

    @functools.cached_property
    def ki_force(self) -> FloatArray:
        """Integral gains of the force loop, ``ki_ratio * kp_force``."""
        out = _mul(self.kp_force, np.full(6, self.ki_ratio))
        out.setflags(write=False)
        return out


class HybridController:
    """Stateful hybrid position/force law, stepped at the physics rate.

    The state is the force-error integral and the last force subspace; call :meth:`reset` at
    the start of every episode (and subtask, if the caller wants a clean integral).
    """

    def __init__(
        self,
        *,
        max_linear_speed: float = 0.1,
        max_angular_speed: float = 0.5,
        max_integral_linear: float = 0.02,
        max_integral_angular: float = 0.1,
        reset_angle_deg: float = 30.0,
    ) -> None:
        """Configure the limits.

        Args:
            max_linear_speed: bound on ``|cmd[:3]|``, m/s.
            max_angular_speed: bound on ``|cmd[3:]|``, rad/s.
            max_integral_linear: bound on ``|Ki_f int e_f|`` of the linear block, m/s.
            max_integral_angular: bound on ``|Ki_f int e_f|`` of the angular block, rad/s.
            reset_angle_deg: the integral is reset when the force subspace turns by more than
                this between two steps (in (0, 90]).

        Raises:
            ValueError: on non-positive or non-finite limits.
        """
        self.max_linear_speed = as_positive_scalar(max_linear_speed, "max_linear_speed")
        self.max_angular_speed = as_positive_scalar(max_angular_speed, "max_angular_speed")
        self.max_integral_linear = as_positive_scalar(max_integral_linear, "max_integral_linear")
        self.max_integral_angular = as_positive_scalar(max_integral_angular, "max_integral_angular")
        angle = as_positive_scalar(reset_angle_deg, "reset_angle_deg")
        if angle > 90.0:
            raise ValueError(f"reset_angle_deg must be in (0, 90], got {angle}")
        self.reset_angle_deg = angle
        # For orthogonal projectors of equal rank, ||P1 - P2||_2 = sin(largest principal
        # angle); a change of rank gives 1.  One threshold covers both.
        self._reset_dist = math.sin(math.radians(angle))
        self.reset()

    def reset(self) -> None:
        """Clear the force integral and forget the last selection."""
        self._integral = np.zeros(6)
        self._integral_term = np.zeros(6)
        self._force_proj: FloatArray | None = None

    @property
    def integral(self) -> FloatArray:
        """``int (I - S) e_f dt`` as stored (after clamping), shape (6,)."""
        return self._integral.copy()

    @property
    def integral_term(self) -> FloatArray:
        """``(I - S) Ki_f int e_f dt`` of the last step, in command units, shape (6,)."""
        return self._integral_term.copy()

    def _check_selection(self, S: ArrayLike) -> FloatArray:
        Sm = as_finite(S, (6, 6), "S")
        if float(np.max(np.abs(Sm))) > _S_ENTRY_MAX:
            raise ValueError("S must be a selection matrix (entries in [-1, 1])")
        return Sm

    def step(
        self,
        p_err: ArrayLike,
        p_err_rate: ArrayLike,
        f_err: ArrayLike,
        S: ArrayLike,
        gains: HybridGains,
        dt: float,
        f_desired: ArrayLike | None = None,
    ) -> FloatArray:
        """One physics step of the control law.

        Args:
            p_err: ``[p_d - p, rotation vector of R_d R^T]`` (m, rad), shape (6,)
                (:func:`paperwrap.control.rotations.pose_error`).
            p_err_rate: time derivative of ``p_err``, shape (6,).
            f_err: ``f_idl - f_applied`` (N, N m), shape (6,) (:func:`force_error`).
            S: position-selection matrix, 6x6, all in the same frame as the errors.
            gains: this policy step's gains.
            dt: physics time step, s.
            f_desired: ``f_idl`` (6,) in the errors' frame. Given, the integral is bounded
                by the proportional law's free-space speed and reset when the force passes
                its target (module docstring); ``None`` keeps the fixed clamps alone.

        Returns:
            Velocity twist ``[v (m/s), w (rad/s)]``, shape (6,), within the speed limits.

        Raises:
            ValueError: on NaN/inf, wrong shapes, ``dt <= 0``, or an ``S`` with entries
                outside ``[-1, 1]``.
        """
        if not isinstance(gains, HybridGains):
            raise ValueError(f"gains must be HybridGains, got {type(gains).__name__}")
        e_p = _bounded(as_finite(p_err, (6,), "p_err"))
        de_p = _bounded(as_finite(p_err_rate, (6,), "p_err_rate"))
        e_f = _bounded(as_finite(f_err, (6,), "f_err"))
        Sm = self._check_selection(S)
        dt = as_positive_scalar(dt, "dt")
        F = np.eye(6) - Sm

        prev = self._force_proj
        turned = (
            prev is not None
            and not np.array_equal(F, prev)
            and float(np.linalg.norm(F - prev, ord=2)) > self._reset_dist
        )
        if turned:
            self._integral = np.zeros(6)
        self._force_proj = F

        # Integrate only the force-controlled part, inside the current force subspace.
        Fe = F @ e_f
        stored = F @ self._integral
        bounds = [self.max_integral_linear, self.max_integral_angular]
        if f_desired is not None:
            free = _mul(gains.kp_force, F @ _bounded(as_finite(f_desired, (6,), "f_desired")))
            for b, block in enumerate((slice(0, 3), slice(3, 6))):
                if float(Fe[block] @ stored[block]) < 0.0:  # the force passed its target
                    stored[block] = 0.0
                bounds[b] = min(bounds[b], float(np.linalg.norm(free[block])))
        integral = _bounded(stored + _mul(Fe, np.full(6, dt)))
        ki = gains.ki_force
        term = _mul(ki, integral)
        for block, vmax in zip((slice(0, 3), slice(3, 6)), bounds, strict=True):
            n = float(np.linalg.norm(term[block]))
            if n > vmax:  # back-calculate: keep the integral where its term sits at the bound
                integral[block] *= vmax / n
                term[block] *= vmax / n
        self._integral = integral
        self._integral_term = F @ term

        pos = _bounded(_mul(gains.kp_pos, e_p) + _mul(gains.kd_pos, de_p))
        force = _bounded(_mul(gains.kp_force, e_f) + term)
        cmd = Sm @ pos + F @ force
        cmd[:3] = _clip_norm(cmd[:3], self.max_linear_speed)
        cmd[3:] = _clip_norm(cmd[3:], self.max_angular_speed)
        return cmd
