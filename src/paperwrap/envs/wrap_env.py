"""The Gymnasium environment of one wrapping subtask: the paper's learned hybrid force control.

Each policy step (20 Hz) the agent sets a = [Kp_p (6), Kp_f (6), f_r] ∈ [−1, 1]^13; between
policy steps the hybrid controller runs at the physics rate (100 Hz) on the via-point that the
nominal source gives every n_IL steps, through the UR3e IK and the safety checks, on the
simulated cell. Observation o = [p_e (6), ṗ_c (6), f_c (6), a_{t−1} (13)], normalised.

Scenes: ``fold`` (FT), ``press`` (CT1), ``pinch`` (CT2); each episode starts where the subtask's
contact phase starts (the fold holds the flap's edge, the pinch has shut its fingers round the
standing fold). At the end of an episode the tool lets go, the sheet settles and the outcome is
read off it (paperwrap.envs.outcome).
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from paperwrap.backend import BackendFault, CellBackend
from paperwrap.config import CellConfig, load_cell_config
from paperwrap.config.cell import yaw_rotation
from paperwrap.config.env import EnvConfig
from paperwrap.config.phases import PHASE_OF_KIND
from paperwrap.control import HybridController, Phase, SafetyCode, SafetyLog, pose_error
from paperwrap.control.loop import (
    MODE_FACE,
    MODE_NONE,
    MODE_PLANES,
    InnerLoopSpec,
    make_inner_loop,
    pull_direction,
)
from paperwrap.envs.actions import ACTION_DIM, ActionMap
from paperwrap.envs.nominal import NominalSource, make_nominal
from paperwrap.envs.outcome import Outcome, classify
from paperwrap.envs.reward import step_reward
from paperwrap.envs.subtasks import DEFAULT_SUBTASK, subtask_scene
from paperwrap.envs.variation import (
    EpisodeVariation,
    PlanModel,
    box_estimate_bound,
    check_variation,
    draw_variation,
    estimated_cell_config,
    variation_rng,
)
from paperwrap.kinematics.ur3e import rotation_error
from paperwrap.sim import TOOL, PaperCell, PhysicsBlowUp, tool_down_pose
from paperwrap.sim.builder import FINGER_STROKE
from paperwrap.sim.cell import SheetState
from paperwrap.sim.chain import chained_sheet
from paperwrap.sim.scene import PatchGeometry, press_frame
from paperwrap.sim.scripted import (
    TOUCH_FORCE,
    ScriptedParams,
    min_jerk,
    nominal_path,
    pinch_preamble,
    press_normal_force,
    press_touch_down,
    start_pose,
)

__all__ = ["KIND_PHASE", "OBS_DIM", "PaperWrapEnv", "TornStartError"]


class TornStartError(ValueError):
    """A start variant of the scripted wrap that tore the sheet before the subtask."""


KIND_PHASE = {kind: Phase(phase) for kind, phase in PHASE_OF_KIND.items()}
ENV_ID_OF = {
    "fold": "paperwrap/Fold-v0",
    "press": "paperwrap/Crease-v0",
    "pinch": "paperwrap/Pinch-v0",
}
OBS_DIM = 6 + 6 + 6 + ACTION_DIM
# Observation scales: errors of 5 cm / 0.5 rad, speeds of 0.1 m/s / 1 rad/s, forces of f_max.
_POS_SCALE, _ROT_SCALE, _LIN_SCALE, _ANG_SCALE = 0.05, 0.5, 0.1, 1.0
_OBS_CLIP = 10.0
_SETTLE_S = 0.5
_LIFT_M = 0.03
_EYE3 = np.eye(3)


class PaperWrapEnv(gym.Env):
    """One subtask of the wrap, with the paper's action, observation, reward and outcomes."""

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        kind: str | None = None,
        *,
        subtask: str | None = None,
        material: str = "medium",
        cell: CellConfig | dict | None = None,
        config: EnvConfig | dict | None = None,
        nominal: str | NominalSource = "scripted",
        render_mode: str | None = None,
        paper: bool = True,
        backend: CellBackend | Callable[[PaperCell], CellBackend] | None = None,
        patch: PatchGeometry | None = None,
    ) -> None:
        """``backend``: what the control loop drives (default: the simulated cell itself), or a
        factory given the simulated cell (a test double acts in it; on hardware it is only the
        plan's model of the cell).

        ``patch``: the sheet to simulate instead of the scene's patch (a region of the whole
        sheet, sim/wrap_region.py); ``cell`` is then the subtask's working configuration as
        it stands (sim/wrap_run.working_config: the box at its turntable angle), and episodes
        start from `start_sheet`, which the caller sets (the wrap's state there)."""
        if subtask is None:
            kind = kind or "fold"
            if kind not in KIND_PHASE:
                raise ValueError(f"unknown subtask kind '{kind}': use {sorted(KIND_PHASE)}")
            subtask = DEFAULT_SUBTASK[kind]
        scene = subtask_scene(subtask)
        if kind is not None and kind != scene.kind:
            raise ValueError(
                f"subtask '{subtask}' is a {scene.kind} subtask, not {kind}: use the "
                f"{ENV_ID_OF[scene.kind]} environment or leave out kind"
            )
        kind = scene.kind
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        cell_cfg = cell if isinstance(cell, CellConfig) else load_cell_config(cell or {})
        if cell is None or (isinstance(cell, dict) and "material" not in cell):
            cell_cfg = cell_cfg.model_copy(update={"material": material})
        self.cfg = config if isinstance(config, EnvConfig) else EnvConfig(**(config or {}))
        self._wrap_cfg: CellConfig | None = None  # start "wrap": the wrap's cell, box unturned
        self._variant = 0
        self._torn_variants: set[int] = set()  # start variants the scripted wrap tore
        self.subtask = subtask
        rnd = self.cfg.randomization
        if (patch is not None or self.cfg.start == "wrap") and (
            not paper or rnd.box_shift > 0 or rnd.box_yaw > 0
        ):
            raise ValueError(
                "a region of the whole sheet lies where the wrap left it, with the paper: "
                "set randomization.box_shift and randomization.box_yaw to 0 and keep paper"
            )
        if self.cfg.start == "wrap" and patch is None:
            self._wrap_cfg = cell_cfg
            patch, cell_cfg, wrap_sheet = self._wrap_region(0)
        # The turntable presents the subtask's side (envs/subtasks.py); a region's working
        # configuration already stands so.
        if patch is None:
            cell_cfg = scene.cell_config(cell_cfg)
        if self.cfg.randomization.ft_noise:
            ft = cell_cfg.ft_sensor.model_copy(update={"noise": True})
            cell_cfg = cell_cfg.model_copy(update={"ft_sensor": ft})
        self.kind = kind
        self.subtask = subtask
        self.phase = KIND_PHASE[kind]
        # The fold's force axis pulls on the sheet. In the cell without paper nothing answers
        # that pull, and the force loop only winds up a drift along it (stage 1 reached the
        # goal in 4 of 24 FT episodes so): there the fold runs position control on every axis,
        # as the paper's stage 1 learned position gains only. The press keeps its force axis:
        # the box face answers it with or without the sheet.
        self.force_axis = self.phase.has_force_axis and (paper or self.phase is Phase.CT1)
        self.render_mode = render_mode
        # paper=False: the cell without the sheet, the paper's stage 1 (position gains only).
        self.cell = PaperCell(cell_cfg, kind, paper=paper, patch=patch)
        # The sheet each episode starts from (None: the scene's own layout).
        self.start_sheet: SheetState | None = None
        if patch is None and paper and self.cfg.start == "chained":
            self.start_sheet = chained_sheet(cell_cfg, kind)
        if self._wrap_cfg is not None:
            self.start_sheet = wrap_sheet(self.cell)
        self.cell_cfg = cell_cfg
        self._base_cell_cfg = cell_cfg  # the configured cell; each episode draws around it
        self._nominal_stiffness: tuple | None = None
        self._nominal_masses: tuple | None = None
        self.episode_draws: dict = {}
        # The variation the planner cannot see (issue 26, envs/variation.py): on the simulated
        # cell only (a backend's real cell brings its own).
        self.variation: EpisodeVariation | None = None
        self.plan_cfg = cell_cfg  # the cell as the plan believes it (the estimate)
        self._actuate: _Actuator | None = None
        self.nominal = make_nominal(nominal)
        self.actions = ActionMap(self.cfg)
        self.controller = HybridController(max_linear_speed=self.cfg.max_linear_speed)
        self.safety = SafetyLog()
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(ACTION_DIM,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(
            -_OBS_CLIP, _OBS_CLIP, shape=(OBS_DIM,), dtype=np.float32
        )
        ph = cell_cfg.physics
        self.dt = ph.timestep
        self.substeps = ph.substeps
        self.metadata = {**self.metadata, "render_fps": round(1.0 / ph.policy_dt)}
        lo = np.array([*cell_cfg.scene_box.position, 0.0]) - 0.6
        self.workspace = np.array([lo, lo + np.array([1.2, 1.2, 0.8])])
        self.workspace[0, 2] = 0.0  # the TCP never goes below the table
        self._outcome: Outcome | None = None
        self.backend: CellBackend = self.cell
        self._backend_is_cell = backend is None
        if backend is not None:
            rnd = self.cfg.randomization
            if rnd.box_shift > 0 or rnd.box_yaw > 0:
                raise ValueError(
                    "a backend drives a cell whose box stays put: set randomization.box_shift "
                    "and randomization.box_yaw to 0"
                )
            self.backend = backend if isinstance(backend, CellBackend) else backend(self.cell)
        else:
            check_variation(self.cfg.variation, cell_cfg)
        # Whether the simulated cell is the world the backend acts in (itself or a test double):
        # then the sheet's state is there to read; on hardware an operator labels the outcome.
        self._sim_world = self.backend.simulated_world() is self.cell
        self.fault: BackendFault | None = None

    def _wrap_region(self, variant: int):
        """(patch, working cell config, start-sheet maker) of this subtask's region of the
        whole sheet, as variant ``variant`` of the scripted wrap leaves it."""
        from paperwrap.sim.wrap_run import subtask_region, working_config
        from paperwrap.sim.wrap_starts import wrap_start_state
        from paperwrap.task import make_plan

        cfg = self._wrap_cfg
        sheet, state = wrap_start_state(cfg, self.subtask, variant)
        if state.torn:
            # The scripted expert tore the sheet before this subtask in this variant (the
            # long sides' taut folds sit at their tear margin: of four variants 1 mm off the
            # middle, two tore FT-1; docs/notes/2026-12-22-whole-sheet.md): no start there.
            raise TornStartError(
                f"the scripted wrap's variant {variant} tears the sheet before {self.subtask} "
                f"(after {', '.join(state.history)}): it gives no start state"
            )
        sub = make_plan(cfg).by_id(self.subtask)
        region, patch = subtask_region(cfg, sheet, state, sub)
        return patch, working_config(cfg, sub), lambda cell: region.start_sheet(cell, state)

    def _draw_wrap_start(self) -> None:
        """Start "wrap": this episode's start variant, drawn by the episode's seed; the cell is
        rebuilt on its region when the variant changes."""
        # The first variant, in an order the seed draws, whose sheet is intact before this
        # subtask; the one in use is, so the draw ends there at the latest.
        for v in map(int, self.np_random.permutation(self.cfg.wrap_variants)):
            if v == self._variant:
                return
            if v in self._torn_variants:
                continue
            try:
                patch, cfg, start = self._wrap_region(v)
            except TornStartError:
                self._torn_variants.add(v)
                continue
            self.cell.close()
            self.cell = PaperCell(cfg, self.kind, paper=True, patch=patch)
            self.start_sheet = start(self.cell)
            self._variant = v
            return

    # ------------------------------------------------------------------ episode
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        var_cfg = self.cfg.variation
        var_on = self._backend_is_cell and var_cfg.active
        if not var_on:
            var_cfg = var_cfg.model_copy(update={"scale": 0.0})
        rng = variation_rng(self.np_random) if var_on else None
        v = draw_variation(var_cfg, rng, self.dt, self._base_cell_cfg.paper.thickness)
        self.variation = v
        if self._wrap_cfg is not None:
            self._draw_wrap_start()
        sheet = self._randomize_cell(v)
        cell = self.cell
        if self._backend_is_cell:  # the cell may have been rebuilt at the drawn box pose
            self.backend = cell
        cell.reset(seed=int(self.np_random.integers(2**31)), sheet=sheet)
        if any(v.ft_bias):
            # The zero is off by the sensor's precision: the settled reading carries the bias.
            b = np.asarray(v.ft_bias)
            cell.ft.bias[:3] -= b
            cell.ft.filtered[:3] += b
        self.fault = None
        if self.backend is not cell:
            self._backend_start()
        # The plan, the touch-down, the pinch closure and the nominal path work on the estimate
        # of the cell; the arm acts on (and the outcome is judged on) the truth.
        if v.estimate_exact:
            plan, self.plan_cfg = cell, self.cell_cfg
        else:
            self.plan_cfg = estimated_cell_config(self.cell_cfg, v)
            plan = PlanModel(self.plan_cfg, self.kind, cell.has_paper)
        # A press starts above the face where the estimate puts it (the cell's reset placed the
        # arm over the true one); the fold's start holds the real edge, the pinch's closure
        # goes to the estimate from wherever the arm is.
        plan_start = self.kind == "press" and plan is not cell
        noise = self.cfg.randomization.start_noise
        if noise > 0 or plan_start:
            # Start-pose noise: a few millimetres, as a real trial never starts exactly there.
            T = start_pose(plan) if plan_start else cell.start_tcp()
            if noise > 0:
                T[:3, 3] += self.np_random.uniform(-noise, noise, 3) * np.array([1.0, 1.0, 0.3])
            q = cell.ik(T, cell.arm_q())
            if q is not None:
                self._move_to(q, 0.3)
        bk = self.backend
        # Another backend (the robot, its doubles) moves the arm; so does the cell itself
        # when the plan is the estimate.
        act_on = None if (bk is cell and plan is cell) else bk
        if self.kind == "pinch":
            pinch_preamble(plan, opening=0.0, backend=act_on)
        elif self.kind == "press" and cell.has_paper:
            # The press starts at touch, as the fold starts holding the edge: an approach
            # through free air under force control only winds the force loop up. Under the
            # variation it approaches the estimated face and finds the real one by force,
            # against the reading before the descent (the guarded move's tare).
            if var_on:
                f0 = press_normal_force(plan, act_on)
                search = 0.0 if plan is cell else box_estimate_bound(var_cfg, self.cell_cfg)
                press_touch_down(plan, TOUCH_FORCE + f0, backend=act_on, search=search)
            else:
                press_touch_down(cell, backend=act_on)
        params = ScriptedParams(
            lateral_offset=self.cfg.nominal_lateral_offset,
            reach_offset=self.cfg.nominal_reach_offset,
        )
        start = bk.tcp_pose()[:3, 3] if self.kind == "press" else None
        self.path = nominal_path(plan, params, start=start)
        self.path = dataclasses.replace(self.path, subtask=self.subtask)
        truth = self.path if plan is cell else nominal_path(cell, params, start=start)
        self._goal, self._orientation = truth.goal, truth.orientation  # judged on these
        self._actuate = _Actuator.of(v, cell) if var_on else None
        self._task_frame = self._task_frame_6d()
        self.nominal.reset(self.path, self.cell_cfg.physics.policy_dt, self.cfg.n_il)
        self.safety.reset()
        self.t = 0
        T = bk.tcp_pose()  # the arm, where the start sequence left it
        self.p_init = T[:3, 3].copy()
        self.p_prev = self.p_init.copy()
        self.T_via = np.ascontiguousarray(self.nominal.via_point(0, T))
        self.prev_action = np.zeros(ACTION_DIM)
        self.prev_f_idl = np.zeros(3)
        # The physics-rate loop: desired force, selection, hybrid law, leash, IK and safety
        # (paperwrap.control.loop; compiled unless PAPERWRAP_CONTROL=python).
        self.loop = make_inner_loop(self._loop_spec(), self.controller)
        self.loop.reset(T, pose_error(self.T_via, T))
        self._outcome = None
        self.backend.wrench_mean()  # start the policy-step average afresh
        info = self._info(SafetyCode.OK, np.zeros(3), np.zeros(6))
        info["randomization"] = {**self.episode_draws, **v.info()}
        return self._observation(np.zeros(6)), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._outcome is not None:
            raise RuntimeError("step() after the episode ended: call reset() first")
        a = self.actions.apply_mask(self.actions.validate(action))
        gains, f_r = self.actions.gains(a)
        cell = self.cell
        bk = self.backend
        if self.t % self.cfg.n_il == 0:
            self.T_via = np.ascontiguousarray(self.nominal.via_point(self.t, bk.tcp_pose()))
        f_idl = np.zeros(3)
        f_err_sum = np.zeros(6)
        blew_up = False
        loop, record = self.loop, self.safety.record
        act = self._actuate
        if bk is cell:  # the simulated cell: its sensor frame (a view) and filtered reading
            R_ft = cell.data.site_xmat[cell.cm.ft_site].reshape(3, 3)
            ft = cell.ft
            wrench = lambda: ft.filtered  # noqa: E731
            if act is not None and act.ft_queue is not None:
                wrench = lambda: act.delayed_reading(ft.filtered)  # noqa: E731
        else:  # another backend gives the reading in the world
            R_ft = _EYE3
            wrench = bk.applied_wrench
        for _ in range(self.substeps):
            q, code, f_idl, f_err = loop.step(
                bk.tcp_pose(), R_ft, wrench(), bk.arm_q(), self.T_via,
                self.p_init, self.p_prev, gains, f_r,
            )  # fmt: skip
            f_err_sum += f_err
            record(code)
            if act is not None:
                q = act.command(q)
            if q is not None:
                bk.command_joints(q)
            try:
                bk.step(1)
            except BackendFault as e:  # a blow-up, a protective stop, a lost link
                self.fault = e
                blew_up = True
                break
            if cell.torn:
                break
        f_idl = f_idl.copy()
        self.t += 1
        # Plane Q goes through the initial, current and previous policy-step TCP positions.
        self.p_prev = bk.tcp_pose()[:3, 3].copy()
        code, _counts = self.safety.pop()
        wrench = bk.wrench_mean()
        f_err_mean = f_err_sum / self.substeps
        T = bk.tcp_pose()
        # Judged on the truth: the goal of the path planned on the true cell.
        goal_err = float(np.linalg.norm(self._goal - T[:3, 3]))
        rot_err = rotation_error(self._orientation, T[:3, :3])
        reached = goal_err < self.cfg.position_tolerance and rot_err < self.cfg.rotation_tolerance
        done_path = self.t * self.cell_cfg.physics.policy_dt >= self.path.duration
        force_stop = float(np.linalg.norm(wrench[:3])) > self.cfg.f_max
        torn = cell.torn
        terminated = torn or force_stop or blew_up or (reached and done_path)
        truncated = not terminated and self.t >= self.cfg.max_steps
        success = False
        if terminated or truncated:
            self._outcome = self._finish(reached=reached and not (force_stop or blew_up))
            success = self._outcome is Outcome.SUCCESS
        reward = step_reward(
            self.cfg,
            goal_err=goal_err,
            f_err=float(np.linalg.norm(f_err_mean[:3])),
            f_idl_change=float(np.linalg.norm(f_idl - self.prev_f_idl)),
            code=code,
            torn=torn,
            force_stop=force_stop,
            success=success,
            steps_left=self.cfg.max_steps - self.t,
        )
        self.prev_f_idl = f_idl.copy()
        self.prev_action = a.copy()
        obs = self._observation(wrench)
        info = self._info(code, f_idl, wrench)
        info.update(
            goal_error=goal_err,
            rotation_error=rot_err,
            physics_blow_up=blew_up,
            force_stop=force_stop,
            fault=None if self.fault is None else f"{type(self.fault).__name__}: {self.fault}",
        )
        return obs, float(reward), bool(terminated), bool(truncated), info

    # ------------------------------------------------------------------ helpers
    def _randomize_cell(self, v: EpisodeVariation):
        """Draw this episode's box pose and material spread (EnvConfig.randomization), and
        apply the variation's grammage and thickness (``v``).

        The box is moved by rebuilding the cell (≈ 20–50 ms) with the drawn pose; the chained
        start sheet moves rigidly with it. The material spread scales the compiled membrane and
        bending stiffness (both ∝ E) and the tear threshold (∝ strength) of the nominal paper,
        which keeps the calibration of the nominal material (sim/calibration.py) valid. The
        thickness scales the membrane stiffness (∝ t), the bending stiffness (∝ t³) and the
        tear threshold (strength per width ∝ t); the grammage the vertex masses. The paper's
        reads follow the same scales (``PaperMonitor.set_material_scales``: the tension read,
        the crease model's loads and the set's bend stiffness).
        Returns the start sheet for this episode.
        """
        rnd = self.cfg.randomization
        rng = self.np_random
        base = self._base_cell_cfg
        shift = rng.uniform(-rnd.box_shift, rnd.box_shift, 2)
        dyaw = float(rng.uniform(-rnd.box_yaw, rnd.box_yaw))
        e_scale, strength_scale = 1.0 + rng.uniform(-rnd.material_spread, rnd.material_spread, 2)
        sheet = self.start_sheet
        if rnd.box_shift > 0 or rnd.box_yaw > 0:
            box = base.box.model_copy(
                update={
                    "position": (base.box.position[0] + shift[0], base.box.position[1] + shift[1]),
                    "yaw": base.box.yaw + dyaw,
                }
            )
            cfg = base.model_copy(update={"box": box})
            self.cell.close()
            self.cell = PaperCell(cfg, self.kind, paper=self.cell.has_paper)
            self.cell_cfg = cfg
            if sheet is not None:
                old, new = base.scene_box, cfg.scene_box
                moved = new.to_world(old.to_local(sheet.positions))
                sheet = dataclasses.replace(sheet, positions=moved)
        m, mon = self.cell.model, self.cell.monitor
        if mon is not None:
            if (
                self._nominal_stiffness is None
                or self._nominal_stiffness[0].shape != m.flex_stiffness.shape
            ):
                self._nominal_stiffness = (m.flex_stiffness.copy(), m.flex_bending.copy())
            stiff, bend = self._nominal_stiffness
            ts = v.thickness_scale
            m.flex_stiffness[:] = stiff * e_scale * ts
            m.flex_bending[:] = bend * e_scale * ts**3
            # and the paper's reads follow: tear threshold, tension, the crease model's loads
            mon.set_material_scales(young=e_scale, strength=strength_scale, thickness=ts)
            self._scale_sheet_mass(v.grammage_scale)
        self.episode_draws = {
            "box_shift_m": shift.tolist(),
            "box_yaw_rad": dyaw,
            "young_scale": float(e_scale),
            "strength_scale": float(strength_scale),
        }
        return sheet

    def _scale_sheet_mass(self, scale: float) -> None:
        """Vertex masses of the sheet × ``scale`` (the grammage draw), from the built ones."""
        m = self.cell.model
        ids = m.flex_vertbodyid[m.flex_vertadr[0] : m.flex_vertadr[0] + m.flex_vertnum[0]]
        if self._nominal_masses is None or self._nominal_masses[0] is not m:
            self._nominal_masses = (m, ids, m.body_mass[ids].copy())
        _m, ids, mass = self._nominal_masses
        if scale != 1.0 or not np.array_equal(m.body_mass[ids], mass):
            m.body_mass[ids] = mass * scale

    def _face_normal(self) -> np.ndarray:
        """World normal of the pressed face as the plan believes it (the estimate's yaw)."""
        n = self.cell.cm.patch.face_normal
        dyaw = self.variation.box_yaw if self.variation is not None else 0.0
        return yaw_rotation(dyaw) @ n if dyaw else n

    def _fallback_direction(self, p_c: np.ndarray) -> np.ndarray:
        """Task-frame force direction when planes P and Q are undefined.

        FT: the pull along the flap, away from the top edge it folds over (tension); CT1: into
        the pressed face (−z for CT1-2/4 on the top face, +y into the presented side or end
        face for CT1-1/3 and CT1-5..8).
        """
        if self.phase is Phase.CT1:
            return -self._face_normal()  # into the pressed face
        return pull_direction(p_c, *self._top_edge())

    def _top_edge(self) -> tuple[np.ndarray, np.ndarray]:
        """A point of the top edge the fold goes over, and the edge's direction (world), on
        the estimate of the box."""
        box = self.plan_cfg.scene_box
        edge = box.to_world(np.array([0.0, -box.size[1] / 2, box.size[2]]))
        return edge, box.rotation[:, 0].copy()

    def _loop_spec(self) -> InnerLoopSpec:
        """This episode's fixed inputs of the physics-rate loop."""
        if self.phase is Phase.CT1:
            mode = MODE_FACE
        elif self.force_axis:
            mode = MODE_PLANES
        else:
            mode = MODE_NONE
        edge, along = self._top_edge()
        face = -self._face_normal() if self.phase is Phase.CT1 else np.zeros(3)
        return InnerLoopSpec(
            mode=mode,
            task_frame=self._task_frame,
            base_pose=self.cell.cm.base_pose,
            tool=TOOL,
            workspace=self.workspace,
            dt=self.dt,
            f_max=self.cfg.f_max,
            face_dir=face,
            edge=edge,
            along=along,
        )

    def _task_frame_6d(self) -> np.ndarray:
        """blockdiag(R, R), R = the task frame's axes as world columns (fixed per episode).

        Press (CT1): the press frame, x along the edge, y across the pressed face, z out of
        it (sim.scene.PressFrame); fold and pinch: the presented box's frame, x along the top
        edge being wrapped, z up.
        """
        box = self.plan_cfg.scene_box  # the controller knows the box by its estimate
        R = box.rotation
        if self.kind == "press":
            R = R @ press_frame(self.plan_cfg).R
        B = np.zeros((6, 6))
        B[:3, :3] = B[3:, 3:] = R
        return B

    def _applied_wrench(self) -> np.ndarray:
        """Force/torque the tool applies, world frame (the wrist reading rotated)."""
        return self.backend.applied_wrench()

    def _observation(self, wrench: np.ndarray) -> np.ndarray:
        T = self.backend.tcp_pose()
        pe = pose_error(self.T_via, T)
        vel = self.backend.tcp_twist()
        # Errors and velocity in the task frame, as the gains act (wrench: the sensor's frame).
        R = self._task_frame[:3, :3]
        pe = np.concatenate([R.T @ pe[:3], R.T @ pe[3:]])
        vel = np.concatenate([R.T @ vel[:3], R.T @ vel[3:]])
        f_max = self.cfg.f_max
        obs = np.concatenate(
            [
                pe[:3] / _POS_SCALE,
                pe[3:] / _ROT_SCALE,
                vel[3:] / _LIN_SCALE,
                vel[:3] / _ANG_SCALE,
                wrench[:3] / f_max,
                wrench[3:] / (0.1 * f_max),
                self.prev_action,
            ]
        )
        return np.clip(obs, -_OBS_CLIP, _OBS_CLIP).astype(np.float32)

    def _info(self, code: SafetyCode, f_idl: np.ndarray, wrench: np.ndarray) -> dict:
        paper = self.cell.paper_state() if self.cell.has_paper and self._sim_world else None
        return {
            "subtask": self.subtask,
            "kind": self.kind,
            "step": self.t,
            "safety": int(code),
            "ik_failed": bool(code & SafetyCode.IK_FAILED),
            "joint_speed": bool(code & SafetyCode.JOINT_SPEED),
            "tear": bool(paper and paper.torn),
            "tear_ratio": paper.tear_ratio if paper else 0.0,
            "wrinkle_deg": paper.wrinkle_dihedral_rms_deg if paper else 0.0,
            "fold_plastic": paper.fold_plastic if paper else 0.0,
            "f_idl": f_idl.copy(),
            "f_c": wrench[:3].copy(),
            "outcome": None if self._outcome is None else self._outcome.value,
            "is_success": self._outcome is Outcome.SUCCESS,
        }

    def _move_to(self, q: np.ndarray, seconds: float) -> None:
        q0 = self.backend.arm_q()
        n = max(1, round(seconds / self.dt))
        for k in range(1, n + 1):
            self.backend.command_joints(q0 + (q - q0) * min_jerk(k / n))
            self.backend.step(1)

    def _backend_start(self) -> None:
        """Bring a backend other than the cell to the episode's start; zero it with the cell."""
        bk = self.backend
        bk.hold()
        if not self._sim_world:  # the real arm is wherever the last episode left it
            q0 = self.cell.arm_q()
            far = float(np.max(np.abs(q0 - bk.arm_q())))
            self._move_to(q0, max(2.0, far / 0.2))  # 0.2 rad/s: slow enough to watch
        bk.zero_ft()

    def _finish_on_robot(self, *, reached: bool) -> Outcome:
        """Let go and lift off on the robot; the backend (an operator) labels the outcome."""
        bk = self.backend
        try:
            if self.kind != "press":  # a press lifts off with the fingers shut, as in the cell
                bk.command_gripper(FINGER_STROKE)
                bk.step(round(0.5 / self.dt))  # the Hand-E opens at its own speed meanwhile
            self._lift_off(bk.tcp_pose(), bk.arm_q())
        except BackendFault as e:
            self.fault = e
            return Outcome.NOT_REACHED
        return Outcome(bk.label_outcome(self.subtask, reached))

    def _lift_off(self, T: np.ndarray, q: np.ndarray) -> None:
        """Lift the tool _LIFT_M off over _SETTLE_S (the sheet settles meanwhile): a press backs
        off along its tool axis, out of the face; the others rise with the tool down."""
        bk = self.backend
        for k in range(1, round(_SETTLE_S / self.dt) + 1):
            up = _LIFT_M * min_jerk(k * self.dt / 0.3)
            if self.kind == "press":
                lift = T.copy()
                lift[:3, :3] = self.path.orientation
                lift[:3, 3] -= up * self.path.orientation[:, 2]
            else:
                lift = tool_down_pose(T[:3, 3] + np.array([0.0, 0.0, up]))
            q_new = bk.ik(lift, q)
            if q_new is not None:
                q = q_new
                bk.command_joints(q)
            bk.step(1)

    def _finish(self, *, reached: bool) -> Outcome:
        """Let go, lift off, let the sheet settle, and read the outcome off it."""
        cell = self.cell
        if self.fault is not None and not isinstance(self.fault, PhysicsBlowUp):
            return Outcome.NOT_REACHED  # the robot stopped: no further command
        if not self._sim_world:
            return self._finish_on_robot(reached=reached)
        bk = self.backend
        if not cell.has_paper:  # stage 1: only the trajectory can succeed or fail
            return classify(torn=False, wrinkled=False, crease_or_fold_held=True, reached=reached)
        fold_held = False
        if self.kind == "fold":
            vi = cell.cm.patch.grasp_vertices[0]
            edge = cell.data.flexvert_xpos[vi]
            H = self.cell_cfg.scene_box.size[2]
            fold_held = (
                cell.grasp_active()
                and float(np.linalg.norm(edge - self._goal)) < 0.02
                and edge[2] > H - 0.002
            )
        try:
            if cell.torn:
                return classify(torn=True, wrinkled=False, crease_or_fold_held=False, reached=False)
            if self.kind == "fold" and fold_held:
                cell.apply_tape()  # a no-op unless the patch names tape vertices (a region)
            cell.set_grasp(False)
            T = bk.tcp_pose()
            q = bk.arm_q()
            opening = bk.gripper_opening()
            # A press lifts off with the fingers shut: opening them on the sheet would drag it
            # apart under the pads (measured: tear ratio 12 on the bottom-edge press).
            open_steps = 0 if self.kind == "press" else round(0.5 / self.dt)
            for k in range(1, open_steps + 1):  # open gently: a snapping fin spikes the tension
                bk.command_gripper(opening + (FINGER_STROKE - opening) * min_jerk(k / open_steps))
                bk.step(1)
            self._lift_off(T, q)
            paper = cell.paper_state()
            if self.kind == "fold":
                formed = fold_held
            else:
                formed, _ = cell.monitor.crease_formed(cell.data)
            return classify(
                torn=paper.torn,
                wrinkled=paper.wrinkled,
                crease_or_fold_held=formed,
                reached=reached,
            )
        except BackendFault as e:
            self.fault = self.fault or e
            return Outcome.NOT_REACHED

    @property
    def outcome(self) -> Outcome | None:
        return self._outcome

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self.cell.render()
        return None

    def close(self) -> None:
        if self.backend is not self.cell:
            self.backend.close()
        self.cell.close()


class _Actuator:
    """The servo and the sensor of the real cell between the control loop and the arm: the
    UR3e's repeatability (a static offset of every joint command), the servo's command delay
    and the F/T reading's delay, in whole physics steps (envs/variation.py)."""

    def __init__(self, dq: np.ndarray, delay: int, ft_delay: int) -> None:
        self.dq = dq
        # Until the first delayed command arrives the servo holds the last one (None: none new).
        self.queue: deque | None = deque([None] * delay) if delay > 0 else None
        self.ft_queue: deque | None = None
        if ft_delay > 0:
            self.ft_queue = deque([np.zeros(6)] * ft_delay, maxlen=ft_delay + 1)

    @classmethod
    def of(cls, v: EpisodeVariation, cell: PaperCell) -> _Actuator | None:
        """The actuator of draw ``v`` on ``cell`` (where the arm is now), or None when the
        draw has no offset and no delays."""
        if not any(v.repeatability) and v.command_delay_steps == 0 and v.ft_delay_steps == 0:
            return None
        q0 = cell.arm_q()
        dq = np.zeros(6)
        if any(v.repeatability):
            T = cell.tcp_pose()
            T[:3, 3] += np.asarray(v.repeatability)
            q1 = cell.ik(T, q0)
            if q1 is not None:
                dq = q1 - q0
        return cls(dq, v.command_delay_steps, v.ft_delay_steps)

    def command(self, q: np.ndarray | None) -> np.ndarray | None:
        """The joint command that reaches the servo this physics step (None: none new)."""
        if q is not None:
            q = q + self.dq
        if self.queue is None:
            return q
        self.queue.append(q)
        return self.queue.popleft()

    def delayed_reading(self, filtered: np.ndarray) -> np.ndarray:
        """The F/T reading of ``ft_delay`` physics steps ago."""
        self.ft_queue.append(filtered.copy())
        return self.ft_queue[0]
