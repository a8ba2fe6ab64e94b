"""The simulated wrapping cell: one compiled scene, stepped at the physics rate.

`PaperCell` owns the MuJoCo model and data, the paper monitor, the F/T sensor model and the
grasp. It knows nothing of learning; `paperwrap.envs` drives it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from paperwrap.backend import BackendFault
from paperwrap.backend.ft_filter import FTSensor
from paperwrap.config import CellConfig
from paperwrap.config.hardware import HOME_Q, TOOL
from paperwrap.kinematics import ur3e
from paperwrap.sim.builder import (
    FINGER_STROKE,
    HAND_E_POSITION_STEP,
    PAD_WIDTH,
    CellModel,
    build_cell,
    force_grip_travel,
    press_crease_zone,
)
from paperwrap.sim.contacts import flex_contact_wrench
from paperwrap.sim.paper_state import PaperMonitor, PaperState
from paperwrap.sim.scene import PatchGeometry
from paperwrap.step_path import step_path

__all__ = ["HOME_Q", "TOOL", "CellState", "PaperCell", "PhysicsBlowUp", "SheetState"]

PAD_CLEARANCE = 0.03  # m from the TCP to the nearest sheet vertex before pad contacts return
# A vertex counts as lying on a face when it is within this of its rest there [m]: a tape vertex
# further off is not where a hand lays tape (sim/wrap_region reads a layer on the top so too).
ON_FACE_TOL = 0.003
_MAX_SPEED = 50.0  # m/s or rad/s in any dof: far beyond anything physical in this cell
_BAD_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)
_BAD_INDEX = np.array([int(w) for w in _BAD_WARNINGS])
_EYE4 = np.eye(4)


class PhysicsBlowUp(BackendFault):
    """The simulation diverged (NaN, runaway velocity, or a MuJoCo instability warning).

    Environments turn this into a clean episode end; the state before the blow-up is lost.
    """


@dataclass(frozen=True)
class SheetState:
    """The sheet alone: where its vertices are and what it remembers (plastic state, tear).

    Carries the end of one subtask into the next (CT1 presses the flap that FT folded), between
    scenes that share the same mesh.
    """

    positions: np.ndarray  # (nvert, 3) world positions
    plastic: np.ndarray  # the flex's mjData.plastic entries
    torn: bool
    source: str = ""


@dataclass
class CellState:
    """Everything needed to put a cell back exactly where it was."""

    physics: np.ndarray  # mj_getState with the full physics spec, plastic state included
    torn: bool
    grasp_active: np.ndarray
    ft: dict
    time_steps: int


class PaperCell:
    """A compiled scene with its physics, paper monitor, wrist F/T sensor and grasp."""

    STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION | mujoco.mjtState.mjSTATE_PLASTIC

    def __init__(
        self,
        cfg: CellConfig,
        kind: str,
        *,
        paper: bool = True,
        patch: PatchGeometry | None = None,
    ) -> None:
        """Compile the scene ``kind``; ``paper=False`` leaves the sheet out (the paper's stage 1,
        learned in Gazebo without a deformable sheet). ``patch``: build this sheet instead of
        the scene's patch (a region of the whole sheet, sim/wrap_region.py)."""
        self.cfg = cfg
        self.kind = kind
        self.has_paper = paper
        self.cm: CellModel = build_cell(cfg, kind, with_paper=paper, patch=patch)
        self.model = self.cm.model
        self.data = mujoco.MjData(self.model)
        self.monitor = PaperMonitor(cfg, self.model, self.cm.patch) if paper else None
        self.ft = FTSensor(cfg.ft_sensor, cfg.physics.timestep)
        self.grip_limit = 2.0 * cfg.robot.pad_friction * cfg.robot.grip_force
        self._grip_travel = force_grip_travel(cfg, kind) if paper else 0.0
        self.steps = 0
        self.slipped = False
        self.peak_grasp_force = 0.0
        self._base_inv = np.linalg.inv(self.cm.base_pose)
        self._pads_wait_clear = False
        self._pad_geoms = np.array(
            [self.model.geom(n).id for n in ("pad_left", "pad_right", "tip_left", "tip_right")]
        )
        if self.monitor is not None:
            # The fingertips and pads load the fold line within the crease zone.
            pads = self._pad_geoms[:2]
            self.monitor.attach_tool(self._pad_geoms, pads, press_crease_zone(cfg))
        # The geoms the wrist sensor carries: the sheet's contacts on them are added to its
        # reading, which MuJoCo's sensor leaves out (sim/contacts.flex_contact_wrench).
        in_hand = np.zeros(self.model.nbody, dtype=bool)
        in_hand[self.cm.hand_body] = True
        for b in range(self.cm.hand_body + 1, self.model.nbody):  # MuJoCo lists parents first
            in_hand[b] = in_hand[self.model.body_parentid[b]]
        self._is_hand = in_hand[self.model.geom_bodyid]
        self._flex_wrench = np.zeros(6)
        self._renderer = None
        self._grasp_idx = np.array(self.cm.grasp_eq, dtype=np.int64)
        # The per-step reads run compiled unless the reference path is asked for.
        self._compiled = step_path() == "compiled"
        if self._compiled:
            from paperwrap.sim import cell_kernels

            self._state_ok = cell_kernels.state_ok
            self._grasp_kernel = cell_kernels.grasp_force
            self._wrench_kernel = cell_kernels.raw_wrench
            self._ft_kernel = cell_kernels.wrench_filter_update
            self._flex_kernel = cell_kernels.flex_contact_wrench
            self._grasp_eq = np.array(self.cm.grasp_eq, dtype=np.int64)

    # ------------------------------------------------------------------ kinematics
    def tcp_pose(self) -> np.ndarray:
        """World pose (4×4) of the TCP from the simulation."""
        T = _EYE4.copy()  # copying a constant is cheaper than np.eye at the physics rate
        T[:3, :3] = self.data.site_xmat[self.cm.tcp_site].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self.cm.tcp_site]
        return T

    def ik(self, T_world: np.ndarray, q_ref: np.ndarray | None = None) -> np.ndarray | None:
        """Joint angles that put the TCP at ``T_world``, nearest to ``q_ref`` (None: none)."""
        q_ref = self.arm_q() if q_ref is None else q_ref
        return ur3e.inverse_nearest(self._base_inv @ T_world, q_ref, tool=TOOL)

    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self.cm.arm_qpos].copy()

    def arm_qd(self) -> np.ndarray:
        return self.data.qvel[self.cm.arm_dof].copy()

    # ------------------------------------------------------------------ commands
    def command_joints(self, q: np.ndarray) -> None:
        if not np.isfinite(q).all():
            raise ValueError(f"joint command must be finite, got {q}")
        self.data.ctrl[self.cm.arm_act] = q

    def command_gripper(self, opening: float) -> None:
        """Opening per finger in metres, 0 (closed) to 0.025 (open)."""
        if not np.isfinite(opening):
            raise ValueError(f"gripper opening must be finite, got {opening}")
        ctrl = float(np.clip(opening, 0.0, FINGER_STROKE))
        if ctrl < HAND_E_POSITION_STEP and self._grip_travel > 0.0:
            # Below one position count the Hand-E is told to shut: it closes on the sheet
            # and holds its force setting (builder.force_grip).
            ctrl = -self._grip_travel
        self.data.ctrl[self.cm.finger_act] = ctrl

    def set_grasp(self, active: bool) -> None:
        """Hold (or let go of) the grasped edge between the pads.

        While held, the sheet sits between the pads and the grasp constraint carries it; pad
        contacts with that same sheet would fight the constraint, so they are off until release.
        """
        for eq in self.cm.grasp_eq:
            self.data.eq_active[eq] = bool(active)
        if self.cm.grasp_eq:
            if active:
                self._set_pad_contacts(False)
            else:
                # Let go: the sheet still lies between the pads, so their contacts come back
                # only once the hand is clear of it (else they would find it deep inside).
                self._pads_wait_clear = True

    def apply_tape(self) -> tuple[int, ...]:
        """Tape the patch's tape vertices (PatchGeometry.tape_vertices) where they lie now, if
        they lie on the face (within ON_FACE_TOL of their rest there: the patch's face, raised a
        paper thickness per layer already on it): each is held there from here on, on the face
        if the fold has pressed it in. Returns the vertices taped."""
        patch = self.cm.patch
        n = np.asarray(patch.face_normal, dtype=float)
        r = self.cfg.physics.paper_radius
        rest = float(n @ patch.face_point) + 2 * r * patch.layers_under
        taped = []
        for eq, vi in zip(self.cm.tape_eq, patch.tape_vertices, strict=True):
            x = self.data.xpos[self.cm.vert_body[vi]].copy()
            off = float(n @ x) - rest
            if abs(off) > ON_FACE_TOL:
                continue  # the fold did not lay it on the face: there is nothing to tape it to
            x -= min(off, 0.0) * n
            self.model.eq_data[eq, 0:3] = 0.0
            self.model.eq_data[eq, 3:6] = x
            self.data.eq_active[eq] = True
            taped.append(vi)
        return tuple(taped)

    @property
    def layers_under(self) -> int:
        """Sheet layers already where a fold lays its edge (PatchGeometry.layers_under)."""
        return self.cm.patch.layers_under

    @property
    def taped(self) -> tuple[int, ...]:
        """The patch vertices a tape holds now."""
        return tuple(
            vi
            for eq, vi in zip(self.cm.tape_eq, self.cm.patch.tape_vertices, strict=True)
            if self.data.eq_active[eq]
        )

    def _set_pad_contacts(self, on: bool) -> None:
        self.model.geom_contype[self._pad_geoms] = int(on)
        self.model.geom_conaffinity[self._pad_geoms] = int(on)
        self._pads_wait_clear = False

    def _pads_clear(self) -> bool:
        if not self.has_paper:
            return True
        tcp = self.data.site_xpos[self.cm.tcp_site]
        gap = np.min(np.linalg.norm(self.data.flexvert_xpos - tcp, axis=1))
        return gap > PAD_CLEARANCE

    def grasp_active(self) -> bool:
        # The array's own any(): np.any's dispatch costs more than the test at the physics rate.
        return bool(self.cm.grasp_eq) and bool(self.data.eq_active[self._grasp_idx].any())

    # ------------------------------------------------------------------ stepping
    def reset(
        self,
        seed: int | None = None,
        q: np.ndarray | None = None,
        sheet: SheetState | None = None,
    ) -> None:
        """Back to the scene's initial state, arm at ``q`` (default: over the start pose).

        ``sheet``: start the sheet from another subtask's end instead of the scene's layout.
        """
        mujoco.mj_resetData(self.model, self.data)
        self._set_pad_contacts(True)
        if self.monitor is not None:
            self.monitor.reset()
        self.ft.reset(np.random.default_rng(seed))
        self.steps = 0
        self.slipped = False
        self.peak_grasp_force = 0.0
        q0 = self.start_q() if q is None else q
        self.data.qpos[self.cm.arm_qpos] = q0
        self.command_joints(q0)
        self.command_gripper(FINGER_STROKE if self.kind == "pinch" else 0.0)
        self.data.qpos[self.cm.finger_qpos] = self.data.ctrl[self.cm.finger_act]
        patch = self.cm.patch
        start = patch.positions if sheet is None else self._check_sheet(sheet).positions
        for i in self.cm.free_vert:
            self.data.qpos[self.cm.vert_qpos[i]] = start[i] - patch.flat_positions[i]
        if sheet is not None:
            adr = int(self.model.flex_plasticadr[0])
            self.data.plastic[adr : adr + len(sheet.plastic)] = sheet.plastic
            if self.monitor is not None:
                self.monitor.torn = sheet.torn
        plastic = self.data.plastic.copy()
        mujoco.mj_forward(self.model, self.data)
        if self.monitor is not None and self.monitor.pressing:
            # mj_forward yields a layout bent past onset at once; under the pressing crease
            # model a crease comes only from pressing, so the start keeps the plastic it had.
            self.data.plastic[:] = plastic
        if self.kind == "fold":
            self.set_grasp(True)
        settle = round(self.cfg.physics.settle_time / self.cfg.physics.timestep)
        for _ in range(settle):
            self._physics_step()
        self.ft.zero(self._raw_wrench())  # the real sensor is zeroed before each contact phase
        self.steps = 0

    def sheet_state(self, source: str = "") -> SheetState:
        """The sheet now (positions, plastic state, tear latch)."""
        if self.monitor is None:
            raise RuntimeError("this cell has no paper (built with paper=False): no sheet state")
        adr = int(self.model.flex_plasticadr[0])
        n = self.model.nplastic
        return SheetState(
            positions=self.data.flexvert_xpos.copy(),
            plastic=self.data.plastic[adr : adr + n].copy() if adr >= 0 else np.zeros(0),
            torn=self.monitor.torn,
            source=source,
        )

    def _check_sheet(self, sheet: SheetState) -> SheetState:
        if self.monitor is None:
            raise ValueError("a cell without paper cannot take a sheet state")
        n_plastic = self.model.nplastic if self.model.flex_plasticadr[0] >= 0 else 0
        if sheet.positions.shape != (self.cm.nvert, 3) or len(sheet.plastic) != n_plastic:
            raise ValueError(
                f"sheet state ({sheet.source or 'unknown source'}) has "
                f"{sheet.positions.shape[0]} vertices and {len(sheet.plastic)} plastic entries; "
                f"the {self.kind} scene's mesh has {self.cm.nvert} and {n_plastic}: chain only "
                "scenes that share the mesh (fold → press)"
            )
        if not (np.all(np.isfinite(sheet.positions)) and np.all(np.isfinite(sheet.plastic))):
            raise ValueError(f"sheet state ({sheet.source}) contains NaN/inf")
        return sheet

    def start_tcp(self) -> np.ndarray:
        """World TCP pose at the start of this scene."""
        from paperwrap.sim.scripted import start_pose

        return start_pose(self)

    def start_q(self) -> np.ndarray:
        T = self.start_tcp()
        q = ur3e.inverse_nearest(self._base_inv @ T, HOME_Q, tool=TOOL)
        if q is None:
            raise ValueError(
                f"the UR3e cannot reach the {self.kind} scene's start pose {T[:3, 3].round(3)}: "
                "move the box (box.position) or the robot base (robot.base_position)"
            )
        return q

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps; raises PhysicsBlowUp on divergence."""
        for _ in range(n):
            self._physics_step()
            if self._compiled:  # the reading and the filter in one kernel call
                d, cm = self.data, self.cm
                self.ft.apply(
                    self._ft_kernel, d.sensordata, cm.ft_force_adr, cm.ft_torque_adr,
                    d.site_xmat[cm.ft_site], d.subtree_com[cm.hand_body],
                    d.site_xpos[cm.ft_site], -9.81 * cm.hand_subtree_mass, self._sheet_wrench(),
                )  # fmt: skip
            else:
                self.ft.update(self._raw_wrench())
            self._check_slip()
            if self.monitor is not None:
                self.monitor.update_tear(self.data)
            if self._pads_wait_clear and self._pads_clear():
                self._set_pad_contacts(True)
            if self.torn and self.grasp_active():
                self.set_grasp(False)  # a torn sheet is no longer held by its edge
            self.steps += 1

    def _physics_step(self) -> None:
        before = None if self.monitor is None else self.monitor.plastic_before_step(self.data)
        mujoco.mj_step(self.model, self.data)
        if before is not None:
            self.monitor.gate_plastic(self.data, before)
        d = self.data
        if self._compiled and self._state_ok(
            d.warning.number, _BAD_INDEX, d.qpos, d.qvel, _MAX_SPEED
        ):
            return
        counts = d.warning.number  # one array read, not a Python object per warning
        if (
            counts[_BAD_INDEX].any()
            or not np.isfinite(d.qpos).all()
            or np.abs(d.qvel).max() > _MAX_SPEED
        ):
            bad = [w for w in _BAD_WARNINGS if counts[int(w)] > 0]
            names = ", ".join(mujoco.mjtWarning(w).name for w in bad) or "runaway state"
            raise PhysicsBlowUp(
                f"physics diverged at step {self.steps} (t = {d.time:.3f} s): {names}; "
                "the commanded motion or contact was too violent for dt = "
                f"{self.model.opt.timestep} s"
            )

    def grasp_force(self) -> float:
        """Magnitude [N] of the force the grasp transmits to the sheet."""
        if not self.grasp_active():
            return 0.0
        d = self.data
        if self._compiled:
            return self._grasp_kernel(d.efc_id, d.efc_force, d.ne, self._grasp_eq)
        # Equality rows come first among the constraints; only their ids need a look.
        ids = d.efc_id[: d.ne]
        force = d.efc_force[: d.ne]
        total = np.zeros(3)
        for eq in self.cm.grasp_eq:
            rows = np.flatnonzero(ids == eq)
            if len(rows) >= 3:
                total += force[rows[:3]]
        return float(np.linalg.norm(total))

    def _check_slip(self) -> None:
        """The pinch tears the sheet or lets it slip, whichever its force reaches first.

        The pads carry the pull into the sheet across their width, so the line tension there is
        F / pad width; above the tear tension the sheet tears at the pads (the mesh, coarser than
        a pad, cannot resolve that concentration itself). A friction grasp holds at most
        2·μ·F_grip; beyond that the sheet slips out. Either way the grasp lets go.
        """
        force = self.grasp_force()
        if force == 0.0:
            return
        self.peak_grasp_force = max(self.peak_grasp_force, force)
        if force / PAD_WIDTH > self.monitor.tear_threshold:
            self.monitor.torn = True
            self.monitor.torn_at_grasp = True
            self.set_grasp(False)
        elif force > self.grip_limit:
            self.set_grasp(False)
            self.slipped = True

    # ------------------------------------------------------------------ sensing
    def _sheet_wrench(self) -> np.ndarray:
        """(6,) the sheet's contacts on the hand as the wrist sensor would read them (sensor
        frame); MuJoCo's sensor leaves contacts with a flex out (sim/contacts.py)."""
        d, cm = self.data, self.cm
        if not self.has_paper or not d.ncon:
            self._flex_wrench[:] = 0.0
            return self._flex_wrench
        if self._compiled:
            n, con = d.ncon, d.contact
            self._flex_kernel(
                con.geom[:n], con.pos[:n], con.frame[:n], con.friction[:n], con.efc_address[:n],
                con.dim[:n], d.efc_force, self._is_hand, d.site_xmat[cm.ft_site],
                d.site_xpos[cm.ft_site], self._flex_wrench,
            )  # fmt: skip
            return self._flex_wrench
        self._flex_wrench[:] = flex_contact_wrench(
            self.model, d, self._is_hand, d.site_xpos[cm.ft_site],
            d.site_xmat[cm.ft_site].reshape(3, 3),
        )  # fmt: skip
        return self._flex_wrench

    def _raw_wrench(self) -> np.ndarray:
        """F/T at the flange in the sensor frame, hand weight removed (as after setPayload),
        the sheet's contacts on the hand included."""
        d, cm = self.data, self.cm
        if self._compiled:
            out = np.empty(6)
            self._wrench_kernel(
                d.sensordata, cm.ft_force_adr, cm.ft_torque_adr, d.site_xmat[cm.ft_site],
                d.subtree_com[cm.hand_body], d.site_xpos[cm.ft_site],
                -9.81 * cm.hand_subtree_mass, self._sheet_wrench(), out,
            )  # fmt: skip
            return out
        f = d.sensordata[cm.ft_force_adr : cm.ft_force_adr + 3].copy()
        t = d.sensordata[cm.ft_torque_adr : cm.ft_torque_adr + 3].copy()
        R = d.site_xmat[cm.ft_site].reshape(3, 3)
        # The sensor carries the hand subtree: at rest it reads the weight pulling down.
        w = -9.81 * cm.hand_subtree_mass
        weight = np.array([0.0, 0.0, w])
        com = d.subtree_com[cm.hand_body] - d.site_xpos[cm.ft_site]
        f -= -(R.T @ weight)
        # com × weight for a weight along z (np.cross costs ~20 µs a call at the physics rate).
        t -= -(R.T @ np.array([com[1] * w, -com[0] * w, 0.0]))
        return np.concatenate([f, t]) + self._sheet_wrench()

    def wrench(self) -> np.ndarray:
        """Filtered F/T reading (6,), noise and drift included when enabled."""
        return self.ft.filtered.copy()

    def wrench_mean(self) -> np.ndarray:
        """Mean of the filtered reading since the last call (the policy step's average)."""
        return self.ft.pop_mean()

    def wrench_world(self) -> np.ndarray:
        """Filtered force (3,) rotated into the world frame."""
        R = self.data.site_xmat[self.cm.ft_site].reshape(3, 3)
        return R @ self.ft.filtered[:3]

    @property
    def torn(self) -> bool:
        return self.monitor is not None and self.monitor.torn

    def paper_state(self) -> PaperState:
        if self.monitor is None:
            raise RuntimeError("this cell has no paper (built with paper=False): nothing to read")
        return self.monitor.read(self.data)

    # ------------------------------------------------------------------ state
    def get_state(self) -> CellState:
        size = mujoco.mj_stateSize(self.model, self.STATE_SPEC)
        buf = np.empty(size)
        mujoco.mj_getState(self.model, self.data, buf, self.STATE_SPEC)
        return CellState(
            physics=buf,
            torn=self.torn,
            grasp_active=self.data.eq_active.copy(),
            ft=self.ft.get_state(),
            time_steps=self.steps,
        )

    def set_state(self, state: CellState) -> None:
        mujoco.mj_setState(self.model, self.data, state.physics, self.STATE_SPEC)
        self.set_grasp(
            bool(state.grasp_active[self.cm.grasp_eq].any()) if self.cm.grasp_eq else False
        )
        self.data.eq_active[:] = state.grasp_active
        if self.monitor is not None:
            self.monitor.torn = state.torn
        self.ft.set_state(state.ft)
        self.steps = state.time_steps
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ rendering
    def render(self, width: int = 640, height: int = 480, camera: str = "overview") -> np.ndarray:
        """RGB image (H, W, 3) uint8 from an offscreen renderer (MUJOCO_GL=egl)."""
        if self._renderer is None or self._renderer.width != width:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = mujoco.Renderer(self.model, height=height, width=width)
        self._renderer.update_scene(self.data, camera=camera)
        return self._renderer.render()

    # ------------------------------------------------------------------ backend protocol
    # The rest of paperwrap.backend.CellBackend (the real robot's backend implements it too).
    @property
    def period(self) -> float:
        return float(self.model.opt.timestep)

    def tcp_twist(self) -> np.ndarray:
        """TCP velocity (6,) in the world: angular then linear."""
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, self.cm.tcp_site, vel, 0
        )
        return vel

    def applied_wrench(self) -> np.ndarray:
        """Filtered wrench (6,) rotated from the sensor frame into the world."""
        R = self.data.site_xmat[self.cm.ft_site].reshape(3, 3)
        w = self.ft.filtered
        return np.concatenate([R @ w[:3], R @ w[3:]])

    def zero_ft(self) -> None:
        self.ft.zero(self._raw_wrench())

    def raw_wrench(self) -> np.ndarray:
        """Unfiltered, unzeroed F/T (6,) at the flange, sensor frame, hand weight removed."""
        return self._raw_wrench()

    def ft_site_pose(self) -> np.ndarray:
        """World pose (4×4) of the wrist F/T sensor (at the flange)."""
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self.cm.ft_site].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self.cm.ft_site]
        return T

    def hold(self) -> None:
        self.command_joints(self.arm_q())

    def gripper_opening(self) -> float:
        return float(self.data.qpos[self.cm.finger_qpos[0]])

    def simulated_world(self) -> PaperCell:
        return self

    def label_outcome(self, subtask: str, reached: bool) -> None:
        return None  # the simulated sheet decides

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
