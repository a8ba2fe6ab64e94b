"""The inner loop of one physics step: desired force, selection, hybrid law, leash, IK, safety.

Between two policy steps the environment runs this at the physics rate: from the measured TCP
pose and wrist wrench and the via-point of the nominal path to a joint target (or none, with the
safety code that withheld it). Two implementations with one interface:

- :class:`PythonInnerLoop`, the reference, composed of the documented functions of this package
  and of ``paperwrap.kinematics.ur3e``;
- :class:`CompiledInnerLoop`, the same arithmetic in one numba kernel
  (:mod:`paperwrap.control.compiled`), 10-20x cheaper a step.

:func:`make_inner_loop` picks one: the compiled path unless ``PAPERWRAP_CONTROL=python``. A
recorded replay through both agrees to round-off (``tests/control/test_compiled.py``), so
policies keep their behaviour hash whichever path runs them. Nothing here knows the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from paperwrap.control._arrays import FloatArray
from paperwrap.control.desired_force import desired_force_direction
from paperwrap.control.hybrid import HybridController, HybridGains, force_error
from paperwrap.control.rotations import integrate_twist, pose_error
from paperwrap.control.safety import SafetyCode, safe_joint_command
from paperwrap.control.selection import selection_matrix
from paperwrap.kinematics.ur3e import JOINT_SPEED_LIMITS_RAD_S, rotation_error
from paperwrap.step_path import step_path

__all__ = [
    "LEASH_M",
    "LEASH_RAD",
    "MODE_FACE",
    "MODE_NONE",
    "MODE_PLANES",
    "CompiledInnerLoop",
    "InnerLoopSpec",
    "PythonInnerLoop",
    "make_inner_loop",
    "pull_direction",
]

LEASH_M = 0.004  # m, how far the commanded TCP may lead the measured one
LEASH_RAD = 0.05

# Which axis the force loop controls (see InnerLoopSpec.mode).
MODE_FACE = 0
MODE_PLANES = 1
MODE_NONE = 2


@dataclass(frozen=True)
class InnerLoopSpec:
    """What stays fixed over an episode.

    Attributes:
        mode: MODE_FACE (CT1: the force axis is ``face_dir``), MODE_PLANES (FT: ``f_idl`` from
            planes P and Q, falling back to the pull across the top edge), MODE_NONE (CT2, and
            FT without paper: position control on every axis).
        face_dir: unit force direction into the pressed face, world frame (MODE_FACE).
        edge, along: a point of the folded-over top edge and its direction (MODE_PLANES).
        task_frame: blockdiag(R, R), the task frame's axes as world columns; gains are
            diagonal in it.
        base_pose, tool: robot base in the world, TCP in the flange (4x4).
        workspace: (2, 3) lower / upper corner of the TCP box, world frame.
        dt, f_max: physics step (s), force limit (N).
    """

    mode: int
    task_frame: FloatArray
    base_pose: FloatArray
    tool: FloatArray
    workspace: FloatArray
    dt: float
    f_max: float
    face_dir: FloatArray = field(default_factory=lambda: np.zeros(3))
    edge: FloatArray = field(default_factory=lambda: np.zeros(3))
    along: FloatArray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    leash_m: float = LEASH_M
    leash_rad: float = LEASH_RAD

    def __post_init__(self) -> None:
        if self.mode not in (MODE_FACE, MODE_PLANES, MODE_NONE):
            raise ValueError(f"mode must be MODE_FACE, MODE_PLANES or MODE_NONE, got {self.mode}")
        for name, shape in (
            ("task_frame", (6, 6)),
            ("base_pose", (4, 4)),
            ("tool", (4, 4)),
            ("workspace", (2, 3)),
            ("face_dir", (3,)),
            ("edge", (3,)),
            ("along", (3,)),
        ):
            a = np.array(getattr(self, name), dtype=np.float64)
            if a.shape != shape or not np.isfinite(a).all():
                raise ValueError(f"InnerLoopSpec.{name} must be finite with shape {shape}")
            object.__setattr__(self, name, a)
        if (self.workspace[0] > self.workspace[1]).any():
            raise ValueError("InnerLoopSpec.workspace: lower corner above the upper one")
        if not (self.dt > 0 and self.f_max > 0):
            raise ValueError("InnerLoopSpec: dt and f_max must be > 0")


def pull_direction(p_c: FloatArray, edge: FloatArray, along: FloatArray) -> FloatArray:
    """The fold's task-frame pull when planes P and Q are undefined: across the top edge it
    folds over, in the plane the flap swings in (tension)."""
    d = p_c - edge
    d -= (d @ along) * along
    n = np.linalg.norm(d)
    return d / n if n > 1e-9 else np.array([0.0, 1.0, 0.0])


def leash(T_cmd: FloatArray, T: FloatArray, leash_m: float, leash_rad: float) -> FloatArray:
    """Pull the commanded pose back to within the leash of the measured pose.

    The commanded pose integrates the velocity command; it may run at most the leash ahead of
    the measured TCP, else a lagging arm is jerked by its servo (the wrist reads that
    acceleration as contact force).
    """
    out = T_cmd.copy()
    d = out[:3, 3] - T[:3, 3]
    n = float(np.linalg.norm(d))
    if n > leash_m:
        out[:3, 3] = T[:3, 3] + d * (leash_m / n)
    if rotation_error(out[:3, :3], T[:3, :3]) > leash_rad:
        out[:3, :3] = T[:3, :3]
    return out


class PythonInnerLoop:
    """The reference inner loop (what PaperWrapEnv.step ran before the compiled path)."""

    def __init__(self, spec: InnerLoopSpec, controller: HybridController) -> None:
        self.spec = spec
        self.controller = controller
        self.T_cmd = np.eye(4)
        self.prev_pe = np.zeros(6)

    def reset(self, T_cmd: FloatArray, prev_pe: FloatArray) -> None:
        """Start of an episode: the command at the measured pose, the error's last value."""
        self.controller.reset()
        self.T_cmd = np.array(T_cmd, dtype=np.float64)
        self.prev_pe = np.array(prev_pe, dtype=np.float64)

    def step(
        self,
        T: FloatArray,
        R_ft: FloatArray,
        wrench: FloatArray,
        q: FloatArray,
        T_via: FloatArray,
        p_init: FloatArray,
        p_prev: FloatArray,
        gains: HybridGains,
        f_r: float,
    ) -> tuple[FloatArray | None, SafetyCode, FloatArray, FloatArray]:
        """One physics step: ``(joint target or None, safety code, f_idl (3), f_err (6))``.

        ``R_ft`` rotates the wrist reading ``wrench`` (sensor frame, the force the tool
        applies) into the world.
        """
        spec = self.spec
        dt = spec.dt
        p_c = T[:3, 3]
        pe = pose_error(T_via, T)
        pe_rate = (pe - self.prev_pe) / dt
        self.prev_pe = pe
        applied = np.concatenate([R_ft @ wrench[:3], R_ft @ wrench[3:]])
        if spec.mode == MODE_FACE:
            # CT1's stroke is straight along the edge, so P ∩ Q is undefined there (the points
            # are collinear) and ill-conditioned just off it: the face normal is the force axis.
            direction = spec.face_dir
        elif spec.mode == MODE_PLANES:
            direction = desired_force_direction(
                p_init, p_c, p_prev, pull_direction(p_c, spec.edge, spec.along)
            )
        if spec.mode == MODE_NONE:
            f_idl = np.zeros(3)
            S = selection_matrix(None)
        else:
            f_idl = f_r * direction
            S = selection_matrix(direction)
        f_desired = np.concatenate([f_idl, np.zeros(3)])
        f_err = force_error(f_desired, applied)
        # The gains are diagonal in the task frame (as Yoshikawa's hybrid control), so one gain
        # means the same motion on every subtask of the phase.
        B = spec.task_frame
        Bt = B.T
        cmd = B @ self.controller.step(
            Bt @ pe, Bt @ pe_rate, Bt @ f_err, Bt @ S @ B, gains, dt, f_desired=Bt @ f_desired
        )
        self.T_cmd = leash(self.T_cmd, T, spec.leash_m, spec.leash_rad)
        q_t, code = safe_joint_command(
            cmd,
            self.T_cmd,
            q,
            dt,
            T_world_base=spec.base_pose,
            tool=spec.tool,
            force_norm=float(np.linalg.norm(applied[:3])),
            f_max=spec.f_max,
            workspace_bounds=spec.workspace,
        )
        if q_t is not None:
            self.T_cmd = integrate_twist(self.T_cmd, cmd, dt)
        return q_t, code, f_idl, f_err


_ERRORS = {
    -1: "the TCP pose or the via-point contains NaN or inf",
    -2: "the wrist wrench contains NaN or inf",
    -3: "S must be a selection matrix (entries in [-1, 1])",
    -4: "a commanded or measured rotation is not orthonormal (max |R^T R - I| > 1e-06)",
}


class CompiledInnerLoop:
    """:class:`PythonInnerLoop` as one numba kernel call per physics step.

    The inputs that stay fixed over an episode, a policy step or between calls live in packed
    arrays (:mod:`paperwrap.control.compiled`), refilled only when the caller passes another
    object. The returned joint target and forces are views into a buffer that the next step
    reuses.
    """

    def __init__(self, spec: InnerLoopSpec, controller: HybridController) -> None:
        from paperwrap.control import compiled as kernels

        kernels.warm_up()
        self._kernel = kernels.substep_packed
        self.spec = spec
        self.controller = controller  # its limits; its state lives in the arrays below
        c = controller
        static = np.zeros(kernels.STATIC_SIZE)
        static[0] = spec.mode
        static[1:4], static[4:7], static[7:10] = spec.face_dir, spec.edge, spec.along
        static[10:46] = spec.task_frame.ravel()
        static[46:62] = spec.base_pose.ravel()
        static[62:78] = spec.tool.ravel()
        static[78:84] = spec.workspace.ravel()
        static[84:90] = JOINT_SPEED_LIMITS_RAD_S
        static[90:94] = (spec.dt, spec.f_max, spec.leash_m, spec.leash_rad)
        static[94:99] = (c.max_linear_speed, c.max_angular_speed, c.max_integral_linear,
                         c.max_integral_angular, c._reset_dist)  # fmt: skip
        self._static = static
        self._state = np.zeros(kernels.STATE_SIZE)
        self._via = np.zeros(kernels.VIA_SIZE)
        self._gains_buf = np.zeros(kernels.GAINS_SIZE)
        self._out = np.zeros(kernels.OUT_SIZE)
        self._q, self._f_idl, self._f_err = self._out[0:6], self._out[6:9], self._out[9:15]
        self._seen: tuple = (None, None, None, None, None)  # gains, f_r, T_via, p_init, p_prev

    @property
    def T_cmd(self) -> FloatArray:  # noqa: N802  (the reference loop's attribute name)
        """The commanded pose (a view of the loop's state)."""
        return self._state[49:65].reshape(4, 4)

    @property
    def prev_pe(self) -> FloatArray:
        return self._state[65:71]

    def reset(self, T_cmd: FloatArray, prev_pe: FloatArray) -> None:
        self._state[:] = 0.0
        self._state[49:65] = np.asarray(T_cmd, dtype=np.float64).ravel()
        self._state[65:71] = prev_pe
        self._seen = (None, None, None, None, None)

    def step(
        self,
        T: FloatArray,
        R_ft: FloatArray,
        wrench: FloatArray,
        q: FloatArray,
        T_via: FloatArray,
        p_init: FloatArray,
        p_prev: FloatArray,
        gains: HybridGains,
        f_r: float,
    ) -> tuple[FloatArray | None, SafetyCode, FloatArray, FloatArray]:
        g0, f0, v0, i0, p0 = self._seen
        if g0 is not gains or f0 != f_r:  # one gains object serves a policy step
            if not isinstance(gains, HybridGains):
                raise ValueError(f"gains must be HybridGains, got {type(gains).__name__}")
            b = self._gains_buf
            b[0:6], b[6:12] = gains.kp_pos, gains.kp_force
            b[12], b[13], b[14] = gains.kd_ratio, gains.ki_ratio, float(f_r)
        if v0 is not T_via or i0 is not p_init or p0 is not p_prev:
            v = self._via
            v[0:16], v[16:19], v[19:22] = np.ravel(T_via), p_init, p_prev
        # Held, so a new object is never taken for one already seen.
        self._seen = (gains, f_r, T_via, p_init, p_prev)
        code = self._kernel(
            T, R_ft, wrench, q, self._via, self._gains_buf, self._static, self._state, self._out
        )
        if code < 0:
            raise ValueError(_ERRORS[code])
        return (self._q if code == 0 else None), SafetyCode(code), self._f_idl, self._f_err

    @property
    def integral(self) -> FloatArray:
        return self._state[:6].copy()


def make_inner_loop(
    spec: InnerLoopSpec, controller: HybridController, path: str | None = None
) -> PythonInnerLoop | CompiledInnerLoop:
    """The inner loop of ``path`` (default: :func:`paperwrap.step_path.step_path`)."""
    path = path or step_path()
    if path == "python":
        return PythonInnerLoop(spec, controller)
    if path == "compiled":
        return CompiledInnerLoop(spec, controller)
    raise ValueError(f"unknown control path {path!r}: use 'compiled' or 'python'")
