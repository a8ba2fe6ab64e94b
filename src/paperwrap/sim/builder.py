"""Build the MuJoCo cell with ``mujoco.MjSpec``: table, box, UR3e, Hand-E, wrist F/T, paper.

The UR3e's links are built from the published DH table (paperwrap.kinematics), so the
simulated flange is exactly where our FK says; link masses are Universal Robots' figures. The
arm links do not collide (the controller's safety layer keeps them clear; collision geometry
would cost contacts every step); the fingertips, box, table and paper do.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from paperwrap.config import CellConfig
from paperwrap.config.hardware import GRASP_HANG, TCP_OFFSET
from paperwrap.kinematics import ur3e
from paperwrap.sim.scene import PatchGeometry, patch_geometry

__all__ = [
    "FINGER_STROKE",
    "GRASP_HANG",
    "HAND_LENGTH",
    "LINK_MASSES",
    "PAD_WIDTH",
    "TCP_OFFSET",
    "CellModel",
    "build_cell",
]

# UR3e link masses [kg], Universal Robots.
LINK_MASSES = (1.98, 3.4445, 1.437, 0.871, 0.805, 0.261)
# Robotiq Hand-E: 25 mm stroke per finger (its fingertip frame: config.hardware.TCP_OFFSET).
FINGER_STROKE = 0.025
HAND_LENGTH = 0.099  # body length (Ø75 × 99 mm)
GRASP_STIFFNESS = 1e6  # direct solref stiffness of the grasp and hold constraints
GRASP_DAMPING = 2e3
PAD_HALF = (0.004, 0.010, 0.0125)  # pad half sizes: thickness, width, height [m]
PAD_WIDTH = 2 * PAD_HALF[1]  # m, width over which a pad pinches the sheet
GRIPPER_KP = 3000.0  # N/m, the fingers' position servo
PAD_CLEARANCE = 0.0005  # m, each pad's face short of the centre line with the fingers shut
# The pinch's squeeze under the pressing crease model (`_add_pinch_squeeze`): the pads meet
# through the sheet this far apart, two layers of its collision shell (2 r each).
PINCH_STACK_LAYERS = 2
# One count of the Hand-E's position request, per finger: 0-255 spans its 50 mm stroke
# (Robotiq Hand-E instruction manual, register "position request").
HAND_E_POSITION_STEP = 0.050 / 255 / 2
HAND_E_MAX_SPEED = 0.150  # m/s, both fingers together (Robotiq Hand-E specifications)
FINGER_MASS = 0.05  # kg per finger (part of the 1.06 kg hand)
FINGER_DAMPING = 2.0  # N·s/m, a finger slide's joint damping (position grip)

# Tool orientation used by every scene: tool z down, fingers closing along world y.
TOOL_DOWN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


@dataclass
class CellModel:
    """A compiled cell and the indices the simulator needs."""

    cfg: CellConfig
    kind: str
    model: mujoco.MjModel
    patch: PatchGeometry
    arm_qpos: np.ndarray  # qpos addresses of the six arm joints
    arm_dof: np.ndarray
    finger_qpos: np.ndarray
    arm_act: np.ndarray
    finger_act: np.ndarray
    ft_force_adr: int
    ft_torque_adr: int
    hand_body: int
    tcp_site: int
    ft_site: int
    vert_body: np.ndarray  # body id per paper vertex
    free_vert: np.ndarray  # indices of free (non-pinned) vertices
    vert_qpos: np.ndarray  # (nvert, 3) qpos address of each free vertex's slides, -1 if pinned
    grasp_eq: list[int] = field(default_factory=list)  # equality ids, one per grasped vertex
    tape_eq: list[int] = field(default_factory=list)  # equality ids, one per tape vertex
    base_pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    hand_subtree_mass: float = 0.0

    @property
    def nvert(self) -> int:
        return len(self.vert_body)


def _quat_yaw(yaw: float) -> list[float]:
    return [float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2))]


def _add_table_and_box(spec: mujoco.MjSpec, cfg: CellConfig) -> None:
    wb = spec.worldbody
    wb.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[1.0, 1.0, 0.01],
        rgba=[0.55, 0.57, 0.6, 1],
        friction=[0.4, 0.005, 0.0001],
        # Frictionless against the sheet (its priority wins over the paper's): the flap on the
        # table weighs ~3 g, so table friction could hold at most ~0.015 N while the fold peels
        # it up, and a frictionless contact costs one constraint row instead of four (measured:
        # fold physics step 1.05 → 0.71 ms).
        condim=1,
        priority=3,
    )
    L, W, H = cfg.scene_box.size
    box = wb.add_body(
        name="box", pos=[*cfg.scene_box.position, H / 2], quat=_quat_yaw(cfg.scene_box.yaw)
    )
    box.add_geom(
        name="box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[L / 2, W / 2, H / 2],
        rgba=[0.62, 0.45, 0.28, 1],
        friction=[cfg.scene_box.friction, 0.005, 0.0001],
    )
    wb.add_light(pos=[0.2, 0.2, 1.5], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8])
    wb.add_camera(
        name="overview", pos=[0.45, -0.35, 0.55], xyaxes=[0.62, 0.78, 0, -0.45, 0.36, 0.82]
    )


def _add_arm(spec: mujoco.MjSpec, cfg: CellConfig) -> mujoco.MjsBody:
    """UR3e from DH frames: body k is DH frame k−1 turned by q_k about its local z."""
    rb = cfg.robot
    base = spec.worldbody.add_body(
        name="ur_base", pos=list(rb.base_position), quat=_quat_yaw(rb.base_yaw)
    )
    base.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.064, 0.045],
        pos=[0, 0, 0.045],
        rgba=[0.3, 0.3, 0.33, 1],
        contype=0,
        conaffinity=0,
        mass=2.0,
    )
    frames = ur3e.dh_link_frames()
    parent = base
    kp = rb.servo_kp
    for k in range(6):
        pos, quat = (np.zeros(3), np.array([1.0, 0, 0, 0])) if k == 0 else frames[k - 1]
        body = parent.add_body(name=f"link{k + 1}", pos=pos.tolist(), quat=quat.tolist())
        body.gravcomp = 1.0  # the UR controller compensates gravity
        lo, hi = ur3e.JOINT_LIMITS_RAD[k]
        body.add_joint(
            name=f"joint{k + 1}",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, 1],
            range=[lo, hi],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            armature=0.05,
            damping=0.5,
        )
        nxt = frames[k][0]
        radius = 0.045 if k < 3 else 0.035
        if np.linalg.norm(nxt) > 1e-6:
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0, 0, 0, *nxt.tolist()],
                size=[radius, 0, 0],
                rgba=[0.7, 0.72, 0.75, 1],
                contype=0,
                conaffinity=0,
                mass=LINK_MASSES[k],
            )
        else:
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[radius, 0, 0],
                contype=0,
                conaffinity=0,
                mass=LINK_MASSES[k],
                rgba=[0.7, 0.72, 0.75, 1],
            )
        act = spec.add_actuator(
            name=f"servo{k + 1}", target=f"joint{k + 1}", trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        # Position servo with critical-ish damping; torque limited to the UR3e's peak torques.
        act.set_to_position(kp=kp * (1.0 if k < 3 else 0.3), dampratio=rb.servo_damping_ratio)
        act.forcerange = [-rb.joint_torque_limits[k], rb.joint_torque_limits[k]]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [lo, hi]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        parent = body
    return parent


def force_grip(kind: str) -> bool:
    """Whether the fingers of scene ``kind`` shut with the Hand-E's force setting: the pinch
    under the pressing crease model (sim/crease.py). Elsewhere a shut command is a position."""
    if kind != "pinch":
        return False
    from paperwrap.sim.crease import crease_model

    return crease_model() == "pressing"


def press_crease_zone(cfg: CellConfig) -> float:
    """Half-width [m] of the crease zone about the fold line whose tool contacts load it
    (sim/paper_state.py): a fingertip radius plus one fine element, since the elements beside
    the fold hinge carry a fingertip's load to it."""
    return PAD_HALF[0] + cfg.sheet.spacing_fine


def fingertip_offset() -> float:
    """Distance [m] of each fingertip's axis from the TCP along the closing direction, with
    the fingers shut."""
    return PAD_HALF[0] + PAD_CLEARANCE


def force_grip_travel(cfg: CellConfig, kind: str) -> float:
    """How far past shut [m] a force grip aims the finger servo: far enough that the servo
    saturates at the grip force wherever the sheet stops the fingers (0 without force grip)."""
    if not force_grip(kind):
        return 0.0
    return cfg.robot.grip_force / GRIPPER_KP + PAD_CLEARANCE


def _finger_damping(cfg: CellConfig, kind: str) -> float:
    """Finger joint damping [N·s/m]. A force grip (``force_grip``) is geared, as the Hand-E:
    at its grip force it closes no faster than the Hand-E's top speed, 150 mm/s for both
    fingers together (Robotiq Hand-E specifications), so it meets the sheet without a slam
    (undamped, a 100 N grip crossed the stack in one physics step on thick paper)."""
    if force_grip(kind):
        return cfg.robot.grip_force / (HAND_E_MAX_SPEED / 2.0)
    return FINGER_DAMPING


def _add_pinch_squeeze(spec: mujoco.MjSpec, cfg: CellConfig, kind: str) -> None:
    """Pad-to-pad contacts of a force grip that engage through the sheet (the pinch under the
    pressing crease model).

    A Hand-E shuts until the object stalls its fingers, then holds its force setting
    (Robotiq Hand-E manual: grip force 20-130 N). In the cell the sheet cannot stall them: its
    contacts with the pads hold milligram vertices, which MuJoCo's soft contact lets pass
    (measured on CT2-1, medium paper: the fingers closed to their stop whatever the servo
    gain, 2-10x, or the pads' clearance, and squeezed the fin with 1-1.5 N). So the pads meet
    each other through the paper: their contact engages ``PINCH_STACK_LAYERS`` sheet shells
    (2 r each) apart and carries the grip force, as a press's force goes through the paper
    into the box. The monitor counts it as the squeeze on the fold line where it lies within
    the crease zone (sim/paper_state.py). Pad-sheet contacts stay as they are (friction on
    the paper, its deflection against a closing finger)."""
    if not force_grip(kind):
        return
    stack = PINCH_STACK_LAYERS * 2.0 * cfg.physics.paper_radius
    for a in ("pad", "tip"):
        for b in ("pad", "tip"):
            pair = spec.add_pair(geomname1=f"{a}_left", geomname2=f"{b}_right")
            pair.condim = 1  # the pads do not rub on each other: the sheet lies between
            # Critically damped at MuJoCo's shortest safe time constant (2 dt); the contact
            # solref's 4 ms would be raised to it anyway. Measured on CT2-1: squeeze within
            # 20 % of the grip force on all three papers at 20 and 100 N, the fingers stopped
            # 0.36-0.42 mm short of shut (the stack engages at 0.5 mm).
            pair.solref = [2.0 * cfg.physics.timestep, 1.0]
            pair.solimp = [*cfg.physics.contact_solimp, 0.5, 2]
            pair.margin = stack
            pair.gap = 0.0


def _add_hand(spec: mujoco.MjSpec, link6: mujoco.MjsBody, cfg: CellConfig, kind: str) -> None:
    """Robotiq Hand-E on the flange: F/T site at the flange, two force-limited fingers."""
    fpos, fquat = ur3e.dh_link_frames()[5]
    hand = link6.add_body(name="hand", pos=fpos.tolist(), quat=fquat.tolist())
    hand.add_site(name="ft_site", pos=[0, 0, 0], size=[0.01, 0, 0])
    hand.add_geom(
        name="hand_body",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.0375, HAND_LENGTH / 2],
        pos=[0, 0, HAND_LENGTH / 2],
        rgba=[0.15, 0.15, 0.17, 1],
        contype=0,
        conaffinity=0,
        mass=cfg.robot.hand_mass - 2 * FINGER_MASS,
    )
    hand.add_site(name="tcp", pos=[0, 0, TCP_OFFSET], size=[0.004, 0, 0], rgba=[1, 0, 0, 1])
    pad_z = TCP_OFFSET - PAD_HALF[2]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        finger = hand.add_body(name=f"finger_{side}", pos=[0, 0, 0])
        finger.add_joint(
            name=f"finger_{side}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[sign, 0, 0],
            range=[0.0, FINGER_STROKE],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            armature=0.01,
            damping=_finger_damping(cfg, kind),
        )
        # Finger: a post down from the hand and a rubber pad at its tip (pads face each other).
        x_pad = sign * (PAD_HALF[0] + PAD_CLEARANCE)
        finger.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.006, 0.010, 0.02],
            pos=[sign * 0.0075, 0, HAND_LENGTH + 0.02],
            rgba=[0.2, 0.2, 0.22, 1],
            contype=0,
            conaffinity=0,
            mass=FINGER_MASS * 0.6,
        )
        finger.add_geom(
            name=f"pad_{side}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(PAD_HALF),
            pos=[x_pad, 0, pad_z],
            rgba=[0.1, 0.1, 0.1, 1],
            mass=FINGER_MASS * 0.4,
            friction=[cfg.robot.pad_friction, 0.005, 0.0001],
            priority=2,
            solref=list(cfg.physics.contact_solref),
            solimp=[*cfg.physics.contact_solimp, 0.5, 2],
        )
        # The fingertip's rounded lower edge (a capsule across the pad): a finger pressing and
        # sliding on the sheet rides over a ripple instead of ploughing into it.
        finger.add_geom(
            name=f"tip_{side}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[PAD_HALF[0], PAD_HALF[1], 0],
            pos=[x_pad, 0, TCP_OFFSET - PAD_HALF[0]],
            quat=[0.7071068, 0.7071068, 0, 0],
            rgba=[0.1, 0.1, 0.1, 1],
            mass=0.001,
            friction=[cfg.robot.pad_friction, 0.005, 0.0001],
            priority=2,
            solref=list(cfg.physics.contact_solref),
            solimp=[*cfg.physics.contact_solimp, 0.5, 2],
        )
        act = spec.add_actuator(
            name=f"grip_{side}", target=f"finger_{side}", trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        # Finger opening command in metres (0 = closed); grip force limited like the Hand-E.
        act.set_to_position(kp=GRIPPER_KP, dampratio=1.0)
        act.forcerange = [-cfg.robot.grip_force, cfg.robot.grip_force]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-force_grip_travel(cfg, kind), FINGER_STROKE]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    spec.add_sensor(
        name="ft_force",
        type=mujoco.mjtSensor.mjSENS_FORCE,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="ft_site",
    )
    spec.add_sensor(
        name="ft_torque",
        type=mujoco.mjtSensor.mjSENS_TORQUE,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="ft_site",
    )


def _add_paper(spec: mujoco.MjSpec, cfg: CellConfig, patch: PatchGeometry) -> list[str]:
    """Raw flex shell with one body of three world-aligned slides per free vertex.

    World-aligned slides are the case MuJoCo's Newton solver assembles fastest, and they let us
    give each vertex its own mass by area (flexcomp splits mass equally, wrong on a refined mesh).
    """
    mat = cfg.paper
    ph = cfg.physics
    masses = patch.mesh.vertex_areas() * mat.grammage
    names = []
    # Bodies sit in the flat layout: MuJoCo takes the flex's rest shape from qpos0, and paper
    # at rest is flat. The scene's start shape is set through the slides at reset.
    for i, p in enumerate(patch.flat_positions):
        nm = f"pv{i}"
        body = spec.worldbody.add_body(name=nm, pos=p.tolist())
        if not patch.pinned[i]:
            for k, axis in enumerate(np.eye(3)):
                body.add_joint(
                    name=f"pv{i}_{'xyz'[k]}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis.tolist()
                )
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[ph.paper_radius, 0, 0],
                mass=float(masses[i]),
                contype=0,
                conaffinity=0,
                group=4,
            )
        names.append(nm)
    flex = spec.add_flex()
    flex.name = "paper"
    flex.dim = 2
    flex.radius = ph.paper_radius
    flex.vertbody = names
    flex.vert = [0.0] * (3 * len(names))
    flex.elem = patch.mesh.triangles.ravel().tolist()
    flex.young = mat.young
    flex.poisson = mat.poisson
    flex.thickness = mat.thickness
    flex.damping = mat.damping
    flex.elastic2d = 3  # membrane + bending
    flex.stressyield = [calibrated_stretch_yield(cfg), calibrated_bend_yield(cfg)]
    flex.selfcollide = mujoco.mjtFlexSelf.mjFLEXSELF_NONE
    if patch.self_collide:
        # Layers of one sheet do not pass through each other (elements sharing a vertex are
        # never tested); a bounding-volume tree keeps the far pairs cheap.
        flex.selfcollide = mujoco.mjtFlexSelf.mjFLEXSELF_BVH
    flex.contype = 1
    flex.conaffinity = 1
    flex.priority = 1
    flex.solref = list(ph.contact_solref)
    flex.solimp = [*ph.contact_solimp, 0.5, 2]
    flex.friction = [mat.friction, 0.005, 0.0001]
    flex.rgba = [0.85, 0.2, 0.25, 1]
    return names


def _add_colliders(spec: mujoco.MjSpec, cfg: CellConfig, patch: PatchGeometry) -> None:
    """Static boxes for sheet layers outside the simulated region (PatchGeometry.colliders)."""
    for k, (centre, half, R) in enumerate(patch.colliders):
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.asarray(R, dtype=float).ravel())
        spec.worldbody.add_geom(
            name=f"layer{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[float(x) for x in half],
            pos=[float(x) for x in centre],
            quat=quat.tolist(),
            rgba=[0.85, 0.35, 0.35, 1],
            friction=[cfg.paper.friction, 0.005, 0.0001],
        )


def _hold_rail(cfg: CellConfig, kind: str) -> tuple[int, np.ndarray] | None:
    """(world axis, unit direction) of a press's held-end rail, else None: the vertical
    edge, and the bottom and top edges under the pressing crease model (sim/crease.py).

    The held end may slide along face B away from the vertical edge. That direction is
    horizontal, so gravity does not pull the held end along it. The vertices' slides are
    world-aligned: the held end moves freely on the world slide closest to the direction
    (the returned axis), and the other two slides follow it along the exact direction. A box
    yawed off the world axes then still slides its held end along face B, not into the box or
    off it (with a bare world-axis rail, a yaw of −0.3° jammed it and the press wrinkled).
    """
    if kind != "press":
        return None
    if cfg.press_edge in ("bottom", "top"):
        # The bottom press's held end on the side face stands for the sheet that goes on up
        # the face and over the top edge: pressing the loose arc flat needs that sheet to
        # move, as on the vertical edge. Under the geometric model the fold band yielded
        # instead, so the committed policies' cell keeps the fixed end. The top press's held
        # end is the flap's free edge taped to the top face (scene.press_frame): the tape
        # holds it along the edge and on the face, and the flap the press lays flat pulls
        # through it.
        from paperwrap.sim.crease import crease_model

        if crease_model() != "pressing":
            return None
    from paperwrap.sim.scene import press_frame

    away = cfg.scene_box.rotation @ press_frame(cfg).R[:, 1]
    away = away / np.linalg.norm(away)
    return int(np.argmax(np.abs(away))), away


# The press contact (pads and fingertips on the box, over the sheet), under the pressing crease
# model. It stands for a rubber pad pressing paper onto the box's board, not for metal on a
# rigid body; measured in docs/notes/2026-12-22-crease-by-pressing.md ("Press contact" and
# "The top-edge press").
# - Impedance rising from 0.01 at first touch to 0.85 over 0.5 mm of indentation (MuJoCo
#   solimp dmin, dmax, width): a rubber pad on paper on board carries no force at first touch
#   and stiffens as it is pressed in (a bonded layer's line contact, Gent & Lindley 1959;
#   docs/notes/2026-12-20-force-physics-sources.md §5.3: 10 N indents the rubber alone
#   0.02–0.15 mm). A constant impedance made the force jump from nothing to most of the arm's
#   push the step the pad entered the margin, so the top-edge press (CT1-2) rested on that
#   jump and chattered: contact open on 54 of the next 120 steps at 11 N on medium paper and
#   a stop on the 25 N limit. dmin 0.01 stands for "no force at touch" (0.05 and 0.1 still
#   stopped on thin paper); the 0.5 mm width is not sourced (0.25–1 mm measured alike).
# - Impedance 0.85 at depth: with the clamped 20 ms time constant the tool measured
#   4–5×10⁴ N/m against the face (CT1-5, 4–15 N, before the rising impedance), below a bonded
#   rubber pad's line contact alone (0.7–5×10⁵ N/m, Gent & Lindley 1959 with Shore 40–70A after
#   Gent 1958; §5.3), as a pad in series with paper and board must be. The board's share is
#   not sourced.
# - Damping ratio 4: paper and board do not give back a press (no rebound). MuJoCo's default 1
#   with the 2·dt clamp restores penetration at 25 (m/s)/m: the tool was kicked off the face
#   every 3–4 steps (10 ms) and came back at 20–35 mm/s, which was the first-contact spike.
#   Unsourced as a number; 3–10 measured alike.
PRESS_CONTACT_SOLIMP = (0.01, 0.85, 0.0005, 0.5, 2.0)
PRESS_CONTACT_DAMPRATIO = 4.0


def _add_press_contacts(spec: mujoco.MjSpec, cfg: CellConfig, kind: str) -> None:
    """Explicit pad/fingertip–box contacts of a press under the pressing crease model.

    Where a pad presses the sheet on the box, the force goes through the paper (the sheet is
    thinner than its contact can resolve, docs/cell.md). The sheet's collision surface is
    2·r thick, so the contact engages 2·r off the face (its margin): the pad rests on the
    paper's surface instead of squeezing milligram vertices into the box. Its friction is the
    paper's on the box (the interface that slips under a rubber pad, TAPPI T549 0.30–0.45
    against rubber on paper 0.65–0.90). Its impedance rises from near zero at first touch over
    0.5 mm of indentation, as a pad pressed into paper does (PRESS_CONTACT_SOLIMP). Pad–sheet
    contacts are unchanged. The geometric model
    keeps MuJoCo's default pairs (the committed policies were trained on them).
    """
    if kind != "press":
        return
    from paperwrap.sim.crease import crease_model

    if crease_model() != "pressing":
        return
    mu = cfg.paper.friction
    tc = cfg.physics.contact_solref[0]
    for side in ("left", "right"):
        spec.add_exclude(bodyname1=f"finger_{side}", bodyname2="box")
        for geom in (f"pad_{side}", f"tip_{side}"):
            pair = spec.add_pair(geomname1=geom, geomname2="box")
            pair.condim = 3
            pair.friction = [mu, mu, 0.005, 0.0001, 0.0001]
            pair.solref = [tc, PRESS_CONTACT_DAMPRATIO]
            pair.solimp = list(PRESS_CONTACT_SOLIMP)
            pair.margin = 2.0 * cfg.physics.paper_radius
            pair.gap = 0.0


def calibrated_bend_yield(cfg: CellConfig) -> float:
    """MuJoCo's bending yield value for this material and mesh (see sim/calibration.py)."""
    from paperwrap.sim.calibration import load_calibration

    return load_calibration().bend_yield(cfg.paper, cfg.sheet.spacing_fine)


def calibrated_stretch_yield(cfg: CellConfig) -> float:
    """MuJoCo's stretch yield value (0: none) under ``physics.stretch_yield``."""
    if not cfg.physics.stretch_yield:
        return 0.0
    from paperwrap.sim.calibration import calibrate_stretch_yield

    return calibrate_stretch_yield(cfg.paper, cfg.sheet.spacing_fine)


def _rigid(eq: mujoco.MjsEquality) -> mujoco.MjsEquality:
    """``eq`` made rigid. Paper vertices weigh milligrams: with a time-constant solref, even
    d = 0.9999 leaves a regularisation (1−d)/d·(1/m) that holds them like a weak spring
    (measured: 1 cm lag at 7 N). A direct stiffness (negative solref) makes the pinch rigid."""
    eq.solref = [-GRASP_STIFFNESS, -GRASP_DAMPING]
    eq.solimp = [0.9999, 0.9999, 0.001, 0.5, 2]
    return eq


def _connect(spec: mujoco.MjSpec, name: str, body1: str, body2: str = "world"):
    """A rigid connect of two bodies (a paper vertex to the world or the hand; its anchor is
    set after compile)."""
    eq = spec.add_equality(
        type=mujoco.mjtEq.mjEQ_CONNECT,
        name=name,
        name1=body1,
        name2=body2,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
    )
    return _rigid(eq)


def build_cell(
    cfg: CellConfig,
    kind: str,
    *,
    with_paper: bool = True,
    patch: PatchGeometry | None = None,
) -> CellModel:
    """Compile the cell for a scene ``kind`` in ``{"fold", "press", "pinch"}``.

    ``with_paper=False`` leaves the sheet out (robot-only baseline; the paper's stage 1).
    ``patch``: the sheet to build instead of the scene's patch (a region of the whole sheet,
    sim/wrap_region.py); the scene's motions and reads still follow ``kind``.
    """
    patch = patch_geometry(cfg, kind) if patch is None else patch
    ph = cfg.physics
    spec = mujoco.MjSpec()
    spec.modelname = f"paperwrap_{kind}"
    spec.compiler.degree = False  # all angles in radians
    spec.option.timestep = ph.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.tolerance = ph.tolerance
    spec.option.iterations = ph.iterations
    spec.option.ls_iterations = ph.ls_iterations
    spec.option.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    _add_table_and_box(spec, cfg)
    link6 = _add_arm(spec, cfg)
    _add_hand(spec, link6, cfg, kind)
    if not with_paper:
        return _cell_model(cfg, kind, spec.compile(), patch, [], [])
    names = _add_paper(spec, cfg, patch)
    _add_colliders(spec, cfg, patch)
    eq_names = []
    for j, vi in enumerate(patch.grasp_vertices):
        _connect(spec, f"grasp{j}", "hand", names[vi]).active = False
        eq_names.append(f"grasp{j}")
    for j, vi in enumerate(patch.tape_vertices):
        # Off until the fold lays the vertex down (PaperCell.apply_tape anchors it there).
        _connect(spec, f"tape{j}", names[vi]).active = False
    _add_press_contacts(spec, cfg, kind)
    _add_pinch_squeeze(spec, cfg, kind)
    rail = _hold_rail(cfg, kind) if patch.held_slides else None
    for i in np.flatnonzero(patch.held):
        if rail is not None:
            # The held end may slide along face B, away from the edge: the sheet beyond the
            # patch moves with it when the press lays the bulge flat (otherwise the bulge's
            # extra length has nowhere to go but into a buckle). Across that direction it is
            # held: each other slide k is tied to the free one r along the direction a,
            # q_k = d_k + (a_k / a_r)(q_r − d_r), with d the start offset from the flat layout.
            axis, away = rail
            d = patch.positions[i] - patch.flat_positions[i]
            for k in range(3):
                if k == axis:
                    continue
                slope = float(away[k] / away[axis])
                eq = spec.add_equality(
                    type=mujoco.mjtEq.mjEQ_JOINT,
                    name=f"hold{i}_{'xyz'[k]}",
                    name1=f"pv{i}_{'xyz'[k]}",
                    name2=f"pv{i}_{'xyz'[axis]}",
                    objtype=mujoco.mjtObj.mjOBJ_JOINT,
                )
                eq.data[0] = float(d[k] - slope * d[axis])
                eq.data[1] = slope
                _rigid(eq)
            continue
        _connect(spec, f"hold{i}", names[i])
    model = spec.compile()
    # Held vertices: anchored at their start position in the world, not at the flat layout.
    for i in np.flatnonzero(patch.held if rail is None else []):
        eid = model.equality(f"hold{i}").id
        model.eq_data[eid, 0:3] = 0.0
        model.eq_data[eid, 3:6] = patch.positions[i]
    # Connect anchors: the grasped vertex hangs GRASP_HANG below the fingertips (TCP). The
    # compiler would take the offset from qpos0, where the arm is stretched out far away.
    for n in eq_names:
        eid = model.equality(n).id
        model.eq_data[eid, 0:3] = [0.0, 0.0, TCP_OFFSET + GRASP_HANG]
        model.eq_data[eid, 3:6] = 0.0

    return _cell_model(cfg, kind, model, patch, names, eq_names)


def _cell_model(
    cfg: CellConfig,
    kind: str,
    model: mujoco.MjModel,
    patch: PatchGeometry,
    vertex_bodies: list[str],
    grasp_names: list[str],
) -> CellModel:
    """Look up the indices the simulator needs; no sheet when ``vertex_bodies`` is empty."""

    def qadr(name: str) -> int:
        return int(model.jnt_qposadr[model.joint(name).id])

    vert_qpos = -np.ones((len(vertex_bodies), 3), dtype=int)
    for i in range(len(vertex_bodies)):
        if not patch.pinned[i]:
            vert_qpos[i] = [qadr(f"pv{i}_{a}") for a in "xyz"]
    hand = model.body("hand").id
    return CellModel(
        cfg=cfg,
        kind=kind,
        model=model,
        patch=patch,
        arm_qpos=np.array([qadr(f"joint{k}") for k in range(1, 7)]),
        arm_dof=np.array([model.jnt_dofadr[model.joint(f"joint{k}").id] for k in range(1, 7)]),
        finger_qpos=np.array([qadr("finger_left"), qadr("finger_right")]),
        arm_act=np.array([model.actuator(f"servo{k}").id for k in range(1, 7)]),
        finger_act=np.array([model.actuator("grip_left").id, model.actuator("grip_right").id]),
        ft_force_adr=int(model.sensor_adr[model.sensor("ft_force").id]),
        ft_torque_adr=int(model.sensor_adr[model.sensor("ft_torque").id]),
        hand_body=hand,
        tcp_site=model.site("tcp").id,
        ft_site=model.site("ft_site").id,
        vert_body=np.array([model.body(n).id for n in vertex_bodies], dtype=int),
        free_vert=np.flatnonzero(~patch.pinned) if vertex_bodies else np.zeros(0, dtype=int),
        vert_qpos=vert_qpos,
        grasp_eq=[model.equality(n).id for n in grasp_names],
        tape_eq=[model.equality(f"tape{j}").id for j in range(len(patch.tape_vertices))]
        if vertex_bodies
        else [],
        base_pose=cfg.robot.base_pose,
        hand_subtree_mass=float(model.body_subtreemass[hand]),
    )


def tool_down_pose(position: np.ndarray) -> np.ndarray:
    """TCP pose with the tool pointing down and the fingers closing along world y."""
    T = np.eye(4)
    T[:3, :3] = TOOL_DOWN
    T[:3, 3] = position
    return T
