"""Scripted motions of the three scenes: fold (FT), press (CT1), pinch (CT2).

These are the cell's own demonstrations and the premise tests' probes: a TCP path of
minimum-jerk segments, followed through the UR3e's analytic IK at the physics rate. Pressing
uses a small admittance loop on the wrist F/T reading so the press force is what is asked; the
learned hybrid controller of paperwrap.control replaces it in the environments.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from paperwrap.sim.builder import (
    FINGER_STROKE,
    GRASP_HANG,
    TOOL_DOWN,
    fingertip_offset,
    force_grip,
    press_crease_zone,
    tool_down_pose,
)
from paperwrap.sim.crease import crease_model
from paperwrap.sim.scene import PINCH_FIN_HEIGHT, PRESS_BULGE, press_frame
from paperwrap.task.plan import tool_tilted, touch_offset

__all__ = [
    "ScriptedParams",
    "ScriptedResult",
    "min_jerk",
    "press_edge_offset",
    "press_normal_force",
    "press_tool",
    "press_touch_down",
    "run_scripted",
    "start_pose",
]


PRESS_APPROACH_SPEED = 0.005  # m/s: contact is approached slowly (a fast one spikes the force)
PRESS_ADMITTANCE_SPEED = 0.001  # m/s near the target force
PRESS_EDGE_OFFSET = 0.012  # m from the top edge: the 17 mm-wide closed pads clear the corner
# Top edge under the pressing crease model: the outer fingertip's contact line this far inside
# the crease zone (press_edge_offset). Authored, not sourced.
PRESS_ZONE_MARGIN = 0.0005
# Touch-down of the press reset: free-air speed until this far above the face, where the sheet
# lies on the box (a bulge above it gives way), then the approach speed; contact is declared at
# TOUCH_FORCE, 5 σ of the filtered F/T noise (0.5 N per sample at 100 Hz through a 10 Hz filter).
PRESS_FREE_AIR_SPEED = 0.015  # m/s
PRESS_SLOW_ZONE = 0.005  # m above the face
TOUCH_FORCE = 1.0  # N
# The fingers have stalled on the sheet below this closing speed [m/s] (a force grip's pinch).
PINCH_STALL_SPEED = 0.001


def min_jerk(s: float) -> float:
    """Minimum-jerk time scaling on [0, 1] (Flash & Hogan)."""
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s)


@dataclass(frozen=True)
class ScriptedParams:
    """Knobs of the scripted motions (the premise tests turn them)."""

    reach_offset: float = 0.0  # m, fold: radius beyond the flap's reach (+ pulls, − slack)
    lateral_offset: float = 0.0  # m, fold: end point shifted along the edge (misalignment)
    press_force: float = 3.0  # N, press: normal force held while sliding
    pinch_opening: float = 0.0  # m per finger, pinch: finger opening while sliding (0 = shut)
    speed: float = 1.0  # time scale (> 1 faster)
    release: bool = True  # open / lift off at the end and let the sheet settle


@dataclass
class ScriptedResult:
    """What a scripted run measured, one entry per policy step."""

    paper: list = field(default_factory=list)
    wrench: list = field(default_factory=list)
    tcp: list = field(default_factory=list)
    frames: list = field(default_factory=list)
    ik_failures: int = 0
    slipped: bool = False


def press_tool(cell) -> np.ndarray:
    """World TCP orientation of a press: straight down onto the top face; into a vertical face
    and down by the plan's 45° (task.plan.VERTICAL_FACE_TILT), as the plan's CT1 poses."""
    frame = press_frame(cell.cfg)
    if frame.edge == "top":
        return TOOL_DOWN.copy()
    return tool_tilted(cell.cfg.scene_box.rotation @ frame.normal)


def press_normal_force(cell, backend=None) -> float:
    """The press force into the face [N] off the wrist reading: along the tool axis where the
    tool is the face's normal (the top face), else the world reading projected on the normal.

    ``backend``: read it there (paperwrap.backend.CellBackend, the robot) instead of the cell.
    """
    frame = press_frame(cell.cfg)
    if frame.edge == "top":
        return float((backend or cell).wrench()[2])
    n_world = cell.cfg.scene_box.rotation @ frame.normal
    world = cell.wrench_world() if backend is None else backend.applied_wrench()[:3]
    return float(-n_world @ world)


def press_edge_offset(cell) -> float:
    """How far from the edge the press stroke runs, along face B [m] (the TCP's c_y).

    PRESS_EDGE_OFFSET, except under the pressing crease model (sim/crease.py), where a crease
    needs the tool's load on the fold line:
    - bottom edge: at 12 mm the 45° tool's leading fingertip meets the side face 17 mm up,
      out of the crease zone. The stroke runs as low as the trailing fingertip allows: its
      lowest point (task.plan.touch_offset along the table's normal) clears the sheet on the
      table (2 r up) by the sheet's contact thickness 2 r again;
    - top edge: at 12 mm the fingertips ride 7.5 and 16.5 mm in from the edge and only the
      first is in the 12 mm crease zone. The stroke runs with the outer fingertip
      PRESS_ZONE_MARGIN inside the zone; the inner one then rides 2.5 mm in from the edge, its
      rounded tip over the corner but not on it (a tip on the corner itself, 5 mm, stopped
      thick paper on the force limit: docs/notes/2026-12-22-top-edge-press.md).
    The geometric model keeps 12 mm (the committed policies were trained on it).
    """
    frame = press_frame(cell.cfg)
    if crease_model() == "pressing":
        if frame.edge == "bottom":
            up = cell.cfg.scene_box.rotation @ frame.R[:, 1]
            r = cell.cfg.physics.paper_radius
            return touch_offset(press_tool(cell), up) + 4.0 * r
        if frame.edge == "top":
            return press_crease_zone(cell.cfg) - fingertip_offset() - PRESS_ZONE_MARGIN
    return PRESS_EDGE_OFFSET


def _press_geometry(cell) -> tuple:
    """Frame, stroke ends along the edge and TCP heights off face B (canonical coordinates)."""
    frame = press_frame(cell.cfg)
    r = cell.cfg.physics.paper_radius
    # The TCP stands this far off the face when the leading fingertip touches it.
    standoff = touch_offset(press_tool(cell), cell.cfg.scene_box.rotation @ frame.normal)
    margin = min(0.025, 0.15 * frame.edge_length)  # the plan's EDGE_END_MARGIN rule
    x0 = -frame.edge_length / 2 + margin
    z_face = standoff + 2 * r
    # Start above the unpressed sheet's bulge (PRESS_BULGE off the face at most).
    z_start = standoff + PRESS_BULGE + 0.005
    return frame, x0, -x0, z_face, z_start


def start_pose(cell) -> np.ndarray:

    _L, W, H = cell.cfg.scene_box.size
    r = cell.cfg.physics.paper_radius
    flap = cell.cfg.flap_length
    if cell.kind == "fold":
        p = np.array([0.0, -W / 2 - r - flap, r + GRASP_HANG])
    elif cell.kind == "press":
        # Above the unpressed sheet's bulge, in from the edge so the pads clear the corner;
        # behind the standing wing where the press tucks it first.
        frame, x0, _x1, _z_face, z_start = _press_geometry(cell)
        c = np.array([x0, press_edge_offset(cell), z_start])
        if _tucks(cell):
            c = _tuck_path(cell)[0][0][1]
        T = np.eye(4)
        T[:3, :3] = press_tool(cell)
        T[:3, 3] = cell.cfg.scene_box.to_world(frame.to_box(c))
        return T
    else:
        p = np.array([-0.075 + 0.012, -W / 2 + 0.06, H + PINCH_FIN_HEIGHT + 0.03])
    return tool_down_pose(cell.cfg.scene_box.to_world(p))


# The tuck (whole sheet, the ends' vertical-edge presses): the wing beyond the end face stands
# in face A's plane, out of face B. The tool comes in behind it and swings on a circle of
# TUCK_RADIUS about the edge, at the middle of the edge, from TUCK_BEHIND outside face A down
# onto face B (turning the wing about the edge: pushed on a straight line, the wing slid off
# the pads' ends and sprang back), slides back to the stroke's offset and along the edge to
# the stroke's start, where the force-guarded press takes over. Canonical press coordinates
# (scene.PressFrame) [m], [s].
TUCK_RADIUS = 0.035
TUCK_AT = 0.0  # the swing's place along the edge (c_x; the middle of the edge, + is lower)
TUCK_BEHIND = math.radians(30.0)  # the swing starts this far round behind face A's plane
TUCK_TIMES = (1.0, 3.0, 1.0, 1.0)  # hold behind the wing, swing, back to the offset, to the start


def _tucks(cell) -> bool:
    patch = getattr(getattr(cell, "cm", None), "patch", None)
    return bool(getattr(patch, "tuck", False)) and cell.kind == "press"


def _tuck_path(cell) -> tuple[list, float]:
    """Waypoints (t, canonical TCP position) of the tuck and its duration."""
    _frame, x0, _x1, z_face, _z_start = _press_geometry(cell)
    low = z_face + 0.003  # just off the face: the guarded descent finds it
    hold, swing, back, along = TUCK_TIMES
    out = []
    n = 12
    for k in range(n + 1):
        beta = -TUCK_BEHIND + (math.pi / 2 + TUCK_BEHIND) * k / n  # from +c_z towards +c_y
        off_b = max(TUCK_RADIUS * math.cos(beta), low)
        c = np.array([TUCK_AT, TUCK_RADIUS * math.sin(beta), off_b])
        out.append((hold + swing * k / n, c))
    out.insert(0, (0.0, out[0][1]))
    t = hold + swing
    out.append((t + back, np.array([TUCK_AT, press_edge_offset(cell), low])))
    out.append((t + back + along, np.array([x0, press_edge_offset(cell), low])))
    return out, t + back + along


def _fold_path(cell, prm: ScriptedParams) -> tuple[list, float]:
    """Waypoints (t, local TCP position, gripper opening) of the fold around the top edge."""
    _L, W, H = cell.cfg.scene_box.size
    r = cell.cfg.physics.paper_radius
    flap = cell.cfg.flap_length
    R = flap - H - r + prm.reach_offset  # radius about the top edge that keeps the flap taut
    y_face = -W / 2
    hang = GRASP_HANG
    # Over a layer already on the face the edge is laid on that layer, not pushed through it.
    layer = 2 * r * getattr(cell, "layers_under", 0)  # a plan's stand-in: none
    pts = [(0.0, np.array([0.0, y_face - r - flap, r + hang]))]
    # Lift to the height of the top edge, then swing over it on a circle of radius R.
    pts.append((1.5, np.array([0.0, y_face - R, H + hang + 0.01])))
    n_arc = 12
    # Over a layer the arc ends that much higher on the same radius (the taut flap has no
    # millimetre to spare: lifted 1 mm straight up, FT-2's flap tore at the box's corner).
    phi_end = math.asin(min(layer / R, 1.0))
    for k in range(1, n_arc + 1):
        phi = math.pi * (1 - k / n_arc) + phi_end * k / n_arc  # bit-exact without a layer
        lat = prm.lateral_offset * k / n_arc
        p = np.array([lat, y_face + R * math.cos(phi), H + R * math.sin(phi) + hang + 2 * r])
        pts.append((1.5 + 3.0 * k / n_arc, p))
    end = pts[-1][1].copy()
    pts.append((5.0, end + np.array([0.0, 0.0, layer - 0.002])))  # lay the edge on the face
    return pts, 5.5


def _interp(pts: list, t: float) -> np.ndarray:
    """Piecewise minimum-jerk between waypoints."""
    if t <= pts[0][0]:
        return pts[0][1]
    for (t0, p0), (t1, p1) in itertools.pairwise(pts):
        if t <= t1:
            return p0 + (p1 - p0) * min_jerk((t - t0) / (t1 - t0))
    return pts[-1][1]


def _arc_interp(pts: list, t: float) -> np.ndarray:
    """Linear in time between dense arc waypoints (min-jerk only on the lift)."""
    if t <= pts[1][0]:
        return _interp(pts[:2], t)
    for (t0, p0), (t1, p1) in itertools.pairwise(pts):
        if t <= t1:
            return p0 + (p1 - p0) * (t - t0) / (t1 - t0)
    return pts[-1][1]


def run_scripted(
    cell,
    params: ScriptedParams | None = None,
    *,
    record_every: int = 0,
    on_policy_step: Callable | None = None,
    seed: int | None = 0,
    sheet=None,
) -> ScriptedResult:
    """Reset ``cell`` and run its scene's scripted motion; returns per-policy-step readings.

    ``sheet``: a `SheetState` to start from (a predecessor's end, see paperwrap.sim.chain).
    """

    prm = params or ScriptedParams()
    cell.reset(seed=seed, sheet=sheet)
    res = ScriptedResult()
    dt = cell.cfg.physics.timestep
    sub = cell.cfg.physics.substeps
    _L, W, H = cell.cfg.scene_box.size
    q = cell.arm_q()
    T0 = cell.start_tcp()
    p_start_local = cell.cfg.scene_box.to_local(T0[:3, 3])
    if cell.kind == "fold":
        pts, duration = _fold_path(cell, prm)

        def target(t: float, state: dict) -> tuple[np.ndarray, float]:
            return _arc_interp(pts, t), 0.0
    elif cell.kind == "press":
        frame, x0, x1, _z_face, _z_start = _press_geometry(cell)
        c_start = frame.to_canonical(p_start_local)
        t_tuck = 0.0
        if _tucks(cell):
            tuck_pts, t_tuck = _tuck_path(cell)
            c_start = tuck_pts[-1][1].copy()
        t_down, t_slide = 5.0, 4.0
        duration = t_tuck + t_down + t_slide + 1.0
        # Lift-off backs out along the tool axis, as the environments' release does: straight
        # off a vertical face, the tilted pads drag the sheet up with them (measured: 48.6°
        # RMS wrinkle after the vertical-edge press).
        axis_box = cell.cfg.scene_box.rotation.T @ press_tool(cell)[:, 2]
        back_c = frame.to_canonical(-axis_box) - frame.to_canonical(np.zeros(3))

        def target(t: float, state: dict) -> tuple[np.ndarray, float]:
            if t < t_tuck:
                return frame.to_box(_interp(tuck_pts, t)), 0.0
            t -= t_tuck
            c = c_start.copy()
            z = state.setdefault("z", c_start[2])
            f_meas = state.get("f_n", 0.0)  # the press force into face B
            if t < t_down + t_slide:
                # Force-guarded descent, then admittance: the speed follows the force error,
                # fast in free air and slow near the target so that one 10 ms step against
                # the arm's ≈3e4 N/m Cartesian stiffness changes the force by < 1 N.
                # Far below the target (free air) or far above it (a ripple): move fast.
                fast = f_meas < 0.5 * prm.press_force or f_meas > 2.0 * prm.press_force + 1.0
                v_max = PRESS_APPROACH_SPEED if fast else PRESS_ADMITTANCE_SPEED
                err = prm.press_force - f_meas
                z -= dt * v_max * math.tanh(err / max(prm.press_force, 0.5))
                state["z"] = z
                c[2] = z
                if t > t_down:
                    c[0] = x0 + (x1 - x0) * min_jerk((t - t_down) / t_slide)
                return frame.to_box(c), 0.0
            c[0] = x1
            c[2] = state["z"]
            c += 0.03 * min_jerk(t - t_down - t_slide) * back_c
            return frame.to_box(c), 0.0

    else:
        y0 = -W / 2 + 0.06
        z_pinch = H + PINCH_FIN_HEIGHT - 0.010
        x0, x1 = -0.075 + 0.012, 0.075 - 0.012
        duration = 1.0 + 0.7 + 3.0 + 0.7 + 1.0

        def target(t: float, state: dict) -> tuple[np.ndarray, float]:
            p = np.array([x0, y0, z_pinch])
            if t < 1.0:
                p[2] = p_start_local[2] + (z_pinch - p_start_local[2]) * min_jerk(t)
                return p, FINGER_STROKE
            if t < 1.7:
                s = min_jerk((t - 1) / 0.7)
                return p, FINGER_STROKE + (prm.pinch_opening - FINGER_STROKE) * s
            if t < 4.7:
                p[0] = x0 + (x1 - x0) * min_jerk((t - 1.7) / 3.0)
                return p, prm.pinch_opening
            p[0] = x1
            if t < 5.4:
                s = min_jerk((t - 4.7) / 0.7)
                return p, prm.pinch_opening + (FINGER_STROKE - prm.pinch_opening) * s
            p[2] = z_pinch + 0.04 * min_jerk(t - 5.4)
            return p, FINGER_STROKE

    orientation = press_tool(cell) if cell.kind == "press" else TOOL_DOWN
    duration /= prm.speed
    n_policy = math.ceil(duration / cell.cfg.physics.policy_dt)
    state: dict = {}
    for k in range(n_policy):
        for _ in range(sub):
            t = cell.steps * dt * prm.speed
            p_local, grip = target(t, state)
            T = np.eye(4)
            T[:3, :3] = orientation
            T[:3, 3] = cell.cfg.scene_box.to_world(p_local)
            q_new = cell.ik(T, q)
            if q_new is None:
                res.ik_failures += 1
            else:
                q = q_new
                cell.command_joints(q)
            cell.command_gripper(grip)
            cell.step(1)
            if cell.kind == "press":
                state["f_n"] = press_normal_force(cell)
        _record(cell, res, k, record_every, on_policy_step)
    if prm.release:
        if cell.kind == "fold":
            cell.apply_tape()  # a no-op unless the patch names tape vertices
            cell.set_grasp(False)
            T = cell.tcp_pose()
            lift = T.copy()
            lift[2, 3] += 0.04
            for j in range(round(0.5 / dt)):
                blend = T.copy()
                blend[2, 3] += 0.04 * min_jerk(j * dt / 0.5)
                q_new = cell.ik(blend, q)
                if q_new is not None:
                    q = q_new
                    cell.command_joints(q)
                cell.step(1)
        # Let the released sheet settle before wrinkles are read.
        for k in range(round(cell.cfg.physics.settle_time / cell.cfg.physics.policy_dt)):
            cell.step(sub)
            _record(cell, res, n_policy + k, record_every, on_policy_step)
    res.slipped = cell.slipped
    return res


def _record(cell, res: ScriptedResult, k: int, record_every: int, cb: Callable | None) -> None:
    res.paper.append(cell.paper_state())
    res.wrench.append(cell.wrench_mean())
    res.tcp.append(cell.tcp_pose()[:3, 3].copy())
    if record_every and k % record_every == 0:
        res.frames.append(cell.render())
    if cb is not None:
        cb(cell, res)


@dataclass(frozen=True)
class NominalPath:
    """The scene's nominal TCP path (world frame), tool pointing down: what a person would do."""

    duration: float  # s
    waypoints: tuple[tuple[float, np.ndarray], ...]  # (t, world position)
    orientation: np.ndarray  # 3×3 TCP orientation held along the path
    # What a learned nominal source needs to work in the box frame: the box's world pose (4×4),
    # its size (L, W, H) and the scene kind ("fold", "press", "pinch") the path belongs to.
    box_pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    box_size: tuple[float, float, float] = (0.27, 0.23, 0.05)
    kind: str = "fold"
    subtask: str = ""  # the plan's id the scene stands for (set by the environment)

    def position(self, t: float) -> np.ndarray:
        """Position at time ``t`` (linear between dense waypoints, clamped at the ends)."""
        pts = self.waypoints
        if t <= pts[0][0]:
            return pts[0][1].copy()
        for (t0, p0), (t1, p1) in itertools.pairwise(pts):
            if t <= t1:
                return p0 + (p1 - p0) * (t - t0) / max(t1 - t0, 1e-9)
        return pts[-1][1].copy()

    @property
    def goal(self) -> np.ndarray:
        return self.waypoints[-1][1].copy()


def nominal_path(
    cell,
    params: ScriptedParams | None = None,
    n: int = 60,
    start: np.ndarray | None = None,
) -> NominalPath:
    """The contact phase of the scene's scripted motion as a time-parametrised TCP path.

    fold: the lift and the swing over the top edge; press: descend onto the face 12 mm in from
    the edge and slide along it; pinch: slide along the ridge with the fingers shut (the
    approach and the closing of the fingers belong to the reset).
    ``start``: the world TCP position the press starts from when it is not the scene's start
    pose (after `press_touch_down` the tool is on the face and the descent shrinks with it).
    """
    prm = params or ScriptedParams()
    _L, W, H = cell.cfg.scene_box.size
    if cell.kind == "fold":
        pts, duration = _fold_path(cell, prm)
        duration = pts[-1][0]

        def local(t: float) -> np.ndarray:
            return _arc_interp(pts, t)
    elif cell.kind == "press":
        frame, x0, x1, z_face, z_start = _press_geometry(cell)
        p0 = start_pose(cell)[:3, 3] if start is None else np.asarray(start, dtype=float)
        c0 = frame.to_canonical(cell.cfg.scene_box.to_local(p0))
        # 1.5 s from the scene's start height; less from lower down, none from the face.
        drop = max(c0[2] - z_face, 0.0) / max(z_start - z_face, 1e-6)
        t_down, t_slide = 1.5 * min(drop, 1.0), 4.0
        duration = t_down + t_slide

        def local(t: float) -> np.ndarray:
            c = c0.copy()
            if t_down > 0:
                c[2] = c0[2] + (z_face - c0[2]) * min_jerk(t / t_down)
            c[0] = x0 + (x1 - x0) * min_jerk((t - t_down) / t_slide)
            return frame.to_box(c)
    else:
        y0, z_pinch = -W / 2 + 0.06, H + PINCH_FIN_HEIGHT - 0.010
        x0, x1 = -0.075 + 0.012, 0.075 - 0.012
        duration = 3.0

        def local(t: float) -> np.ndarray:
            return np.array([x0 + (x1 - x0) * min_jerk(t / duration), y0, z_pinch])

    times = np.linspace(0.0, duration, n)
    waypoints = tuple((float(t), cell.cfg.scene_box.to_world(local(float(t)))) for t in times)
    box_pose = np.eye(4)
    box_pose[:3, :3] = cell.cfg.scene_box.rotation
    box_pose[:3, 3] = cell.cfg.scene_box.centre
    return NominalPath(
        duration=duration,
        waypoints=waypoints,
        orientation=press_tool(cell) if cell.kind == "press" else TOOL_DOWN.copy(),
        box_pose=box_pose,
        box_size=tuple(cell.cfg.scene_box.size),
        kind=cell.kind,
    )


def pinch_preamble(cell, opening: float = 0.0, backend=None) -> None:
    """Bring the open fingers down around the standing fold and shut them (pinch reset).

    ``backend``: move the arm there (paperwrap.backend.CellBackend, the robot); the geometry
    is the cell's model of the box.
    """
    bk = backend or cell
    W, H = cell.cfg.scene_box.size[1], cell.cfg.scene_box.size[2]
    dt = cell.cfg.physics.timestep
    p_start = cell.cfg.scene_box.to_local(bk.tcp_pose()[:3, 3])
    p_pinch = np.array([-0.075 + 0.012, -W / 2 + 0.06, H + PINCH_FIN_HEIGHT - 0.010])
    q = bk.arm_q()
    steps = round(1.7 / dt)
    for k in range(steps):
        t = k * dt
        p = p_start + (p_pinch - p_start) * min_jerk(t / 1.0)
        grip = (
            FINGER_STROKE
            if t < 1.0
            else FINGER_STROKE + (opening - FINGER_STROKE) * min_jerk((t - 1.0) / 0.7)
        )
        q_new = bk.ik(tool_down_pose(cell.cfg.scene_box.to_world(p)), q)
        if q_new is not None:
            q = q_new
            bk.command_joints(q)
        bk.command_gripper(grip)
        bk.step(1)
    if opening <= 0.0 and force_grip(cell.kind):
        # A force grip closes at its own (geared) speed: wait until the fingers stall on the
        # sheet, as the Hand-E reports object detection, at most 1 s.
        last = bk.gripper_opening()
        for _ in range(round(1.0 / dt)):
            bk.step(1)
            now = bk.gripper_opening()
            if abs(now - last) < PINCH_STALL_SPEED * dt:
                break
            last = now


def press_touch_down(
    cell,
    touch_force: float = TOUCH_FORCE,
    backend=None,
    *,
    search: float = 0.0,
) -> float:
    """Lower the press tool onto the sheet until it touches (press reset); returns the force.

    The contact phase of a press starts at touch, as the fold's starts with the edge in the
    fingers: the tool moves along the face normal (its orientation held), fast in free air and
    slowly over the last PRESS_SLOW_ZONE, and stops when the wrist reads ``touch_force`` into
    the face, or 2 mm below the nominal face height if it never does. ``backend``: move and
    read there (the robot: the real face is found by force); the geometry is the cell's model.
    ``search`` [m]: how far the model's face may be from the real one (an estimate's error
    bound): the slow zone starts that much higher and the search goes that much deeper.
    """
    bk = backend or cell
    frame, _x0, _x1, z_face, _z_start = _press_geometry(cell)
    box = cell.cfg.scene_box
    dt = cell.cfg.physics.timestep
    T = bk.tcp_pose()
    c = frame.to_canonical(box.to_local(T[:3, 3]))
    q = bk.arm_q()
    f_n = 0.0
    for _ in range(round(6.0 / dt)):  # at most 6 s
        f_n = press_normal_force(cell, backend)
        if f_n >= touch_force or c[2] <= z_face - 0.002 - search:
            break
        slow = c[2] <= z_face + PRESS_SLOW_ZONE + search
        speed = PRESS_APPROACH_SPEED if slow else PRESS_FREE_AIR_SPEED
        c[2] -= speed * dt
        T[:3, 3] = box.to_world(frame.to_box(c))
        q_new = bk.ik(T, q)
        if q_new is not None:
            q = q_new
            bk.command_joints(q)
        bk.step(1)
    return f_n
