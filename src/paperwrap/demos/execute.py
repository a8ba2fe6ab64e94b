"""Run a demonstration in the simulated cell: does it wrap without tearing, can the arm follow it?

Only three paper scenes exist (paperwrap.sim: the fold of the near long flap, the press along the
near top edge, the pinch of a standing ridge), so a demo is run in the paper scene that models it
and checked for a tear off the simulated sheet; every other demo is run in the robot-only cell
(no sheet, the box turned by the turntable) and checked for reach (IK all along), the UR3e's
joint speed limits and that the servos track it. The check a demo passed is stored with it.
"""

from __future__ import annotations

import numpy as np

from paperwrap.config import CellConfig
from paperwrap.demos.paths import ReferencePath, subtask_cell_config
from paperwrap.demos.poses import pose7_to_world
from paperwrap.kinematics.ur3e import JOINT_SPEED_LIMITS_RAD_S

__all__ = ["PAPER_SCENES", "TRACK_TOL_M", "follow", "run_check"]

#: Demos that a paper scene models (at turntable yaw 0), and which scene.
PAPER_SCENES = {
    "FT-1": "fold",
    "scene-fold": "fold",
    "CT1-2": "press",
    "scene-press": "press",
    "scene-pinch": "pinch",
}
#: The servos must keep the TCP this close to the demo [m].
TRACK_TOL_M = 0.015


def _interp_pose(P: np.ndarray, f: float) -> np.ndarray:
    """Pose at fractional sample index ``f`` (linear in position and quaternion)."""
    i = min(int(f), len(P) - 2)
    a = f - i
    return (1 - a) * P[i] + a * P[i + 1]


def follow(
    cell, world_poses: np.ndarray, fps: float, *, blend_s: float = 0.0
) -> tuple[bool, str, float]:
    """Follow world poses (T, 4, 4) sampled at ``fps`` with IK at the physics rate.

    Returns (ok, reason, max tracking error [m]); reason is "ok", "ik", "joint-speed",
    "tracking" or "blow-up".
    """
    from paperwrap.demos.poses import matrix_to_quat, quat_to_matrix
    from paperwrap.sim import PhysicsBlowUp

    dt = cell.cfg.physics.timestep
    P = np.hstack([world_poses[:, :3, 3], matrix_to_quat(world_poses[:, :3, :3])])
    for i in range(1, len(P)):  # one hemisphere along the demo, so that lerping is sound
        if P[i, 3:] @ P[i - 1, 3:] < 0:
            P[i, 3:] *= -1
    q = cell.arm_q()
    limits = np.asarray(JOINT_SPEED_LIMITS_RAD_S)
    worst = 0.0
    T0 = cell.tcp_pose()
    P0 = np.r_[T0[:3, 3], matrix_to_quat(T0[:3, :3])]
    if P0[3:] @ P[0, 3:] < 0:
        P0[3:] *= -1
    n_blend = round(blend_s / dt)
    n = round((len(P) - 1) / fps / dt)
    try:
        for k in range(n_blend + n + 1):
            if k < n_blend:
                a = k / max(n_blend, 1)
                a = a**3 * (10 - 15 * a + 6 * a * a)
                # Blend position and orientation from where the arm is to the demo's start.
                p = (1 - a) * P0 + a * P[0]
                T = np.eye(4)
                T[:3, :3] = quat_to_matrix(p[3:])
                T[:3, 3] = p[:3]
            else:
                p = _interp_pose(P, (k - n_blend) * dt * fps)
                T = np.eye(4)
                T[:3, :3] = quat_to_matrix(p[3:])
                T[:3, 3] = p[:3]
            q_new = cell.ik(T, q)
            if q_new is None:
                return False, "ik", worst
            if np.any(np.abs(q_new - q) / dt > limits):
                return False, "joint-speed", worst
            q = q_new
            cell.command_joints(q)
            cell.step(1)
            if k >= n_blend:
                worst = max(worst, float(np.linalg.norm(cell.tcp_pose()[:3, 3] - T[:3, 3])))
                if worst > TRACK_TOL_M:
                    return False, "tracking", worst
    except PhysicsBlowUp:
        return False, "blow-up", worst
    return True, "ok", worst


def _release(cell) -> None:
    """Let go (the fold opens its grasp and lifts) and let the sheet settle."""
    dt = cell.cfg.physics.timestep
    q = cell.arm_q()
    if cell.kind == "fold":
        cell.set_grasp(False)
    T = cell.tcp_pose()
    for j in range(round(0.5 / dt)):
        lift = T.copy()
        s = j * dt / 0.5
        lift[2, 3] += 0.03 * s**3 * (10 - 15 * s + 6 * s * s)
        q_new = cell.ik(lift, q)
        if q_new is not None:
            q = q_new
            cell.command_joints(q)
        cell.step(1)
    cell.step(round(cell.cfg.physics.settle_time / dt))


def run_check(
    cfg: CellConfig, ref: ReferencePath, pose7: np.ndarray, fps: float, check: str, seed: int = 0
) -> tuple[bool, str]:
    """Execute a demo (box-frame poses) and say whether it passed and which check it passed.

    Returns (True, "paper:<scene>" | "robot-only" | "none") or (False, "<why>:<where>").
    """
    from paperwrap.sim import PaperCell, PhysicsBlowUp
    from paperwrap.sim.scripted import pinch_preamble

    if check == "none":
        return True, "none"
    world = np.array([pose7_to_world(p, ref.box_pose) for p in pose7])
    scene = PAPER_SCENES.get(ref.subtask)
    if check == "paper" and scene is not None and abs(ref.turntable_yaw) < 1e-9:
        cell = PaperCell(cfg, scene)
        try:
            cell.reset(seed=seed)
            if scene == "pinch":
                pinch_preamble(cell, opening=0.0)
            ok, why, _ = follow(cell, world, fps, blend_s=0.3)
            if not ok:
                return False, f"{why}:paper-{scene}"
            _release(cell)
        except PhysicsBlowUp:
            return False, f"blow-up:paper-{scene}"
        finally:
            cell.close()
        if cell.torn:
            return False, f"torn:paper-{scene}"
        return True, f"paper:{scene}"
    robot_cfg = subtask_cell_config(cfg, ref.turntable_yaw)
    if ref.subtask.startswith("scene"):  # the scene's box as the environment presents it
        robot_cfg = robot_cfg.model_copy(
            update={"presented": ref.presented, "press_edge": ref.press_edge}
        )
    cell = PaperCell(robot_cfg, ref.kind, paper=False)
    q0 = cell.ik(world[0], cell.start_q() if ref.subtask.startswith("scene") else None)
    if q0 is None:
        from paperwrap.task import HOME_Q

        q0 = cell.ik(world[0], HOME_Q.copy())
    if q0 is None:
        return False, "ik:robot-only"
    cell.reset(seed=seed, q=q0)
    ok, why, _ = follow(cell, world, fps)
    cell.close()
    return (True, "robot-only") if ok else (False, f"{why}:robot-only")
