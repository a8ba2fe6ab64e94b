import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import paperwrap.envs
from paperwrap.config.env import EnvConfig
from paperwrap.control import SafetyCode
from paperwrap.envs import ENV_IDS, OBS_DIM, Outcome, PaperWrapEnv, classify, make_nominal
from paperwrap.envs.actions import ActionMap
from paperwrap.envs.reward import H, step_reward


@pytest.fixture(scope="module")
def fold_env():
    env = PaperWrapEnv("fold")
    yield env
    env.close()


@pytest.mark.parametrize("kind", sorted(ENV_IDS))
def test_registered_and_check_env_clean(kind):
    env = gym.make(ENV_IDS[kind])
    try:
        check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=1)
        assert obs.shape == (OBS_DIM,) and np.all(np.isfinite(obs))
        assert info["kind"] == kind
        assert info["subtask"] == paperwrap.envs.DEFAULT_SUBTASK[kind]
    finally:
        env.close()


def test_nan_action_is_a_clear_error_and_nothing_is_sent(fold_env):
    fold_env.reset(seed=0)
    q = fold_env.cell.arm_q()
    bad = np.zeros(13, dtype=np.float32)
    bad[3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fold_env.step(bad)
    np.testing.assert_array_equal(fold_env.cell.arm_q(), q)
    obs, *_ = fold_env.step(np.zeros(13, dtype=np.float32))
    assert np.all(np.isfinite(obs))


def test_same_seed_same_episode(fold_env):
    def run(seed):
        obs, _ = fold_env.reset(seed=seed)
        out = [obs]
        for k in range(6):
            a = np.full(13, 0.1 * k - 0.2, dtype=np.float32)
            out.append(fold_env.step(a)[0])
        return np.array(out)

    a, b, c = run(5), run(5), run(6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_reset_after_a_torn_episode_replays_a_fresh_env_step_for_step():
    """rl eval reuses one env per worker across runs, so nothing may carry over a reset."""
    const = np.zeros(13, dtype=np.float32)

    def replay(env):
        obs, _ = env.reset(seed=11)
        return np.array([obs] + [env.step(const)[0] for _ in range(25)])

    fresh, used = (PaperWrapEnv(subtask="FT-3", material="thin") for _ in range(2))
    try:
        # A sheet that tears at the first pull (this env's tear threshold cut to 5 N/m): the
        # next reset must bring the paper's reads back with the rest.
        used.reset(seed=2)
        used.cell.monitor.tear_threshold = 5.0
        rng = np.random.default_rng(2)
        for _ in range(60):
            *_, term, trunc, info = used.step(np.sign(rng.uniform(-1, 1, 13)).astype(np.float32))
            if term or trunc:
                break
        assert info["outcome"] == Outcome.TEAR.value, info["outcome"]
        np.testing.assert_array_equal(replay(used), replay(fresh))
    finally:
        fresh.close()
        used.close()


def test_action_map_ranges_and_mask():
    cfg = EnvConfig(fixed_actions={12: -1.0, 6: 1.0})
    amap = ActionMap(cfg)
    lo, _ = amap.gains(-np.ones(13))
    hi, f_hi = amap.gains(np.ones(13))
    np.testing.assert_allclose(lo.kp_pos, cfg.actions.kp_pos[0])
    np.testing.assert_allclose(hi.kp_force, cfg.actions.kp_force[1])
    assert f_hi == pytest.approx(cfg.f_max)
    masked = amap.apply_mask(np.zeros(13))
    assert masked[12] == -1.0 and masked[6] == 1.0 and masked[0] == 0.0
    _, f_r = amap.gains(masked)
    assert f_r == 0.0
    mid, _ = amap.gains(np.zeros(13))  # log scale: the middle is the geometric mean
    np.testing.assert_allclose(mid.kp_pos, np.sqrt(np.prod(cfg.actions.kp_pos)))


def test_env_config_rejects_bad_values():
    with pytest.raises(ValueError, match="13 dims"):
        EnvConfig(fixed_actions={13: 0.0})
    with pytest.raises(ValueError):
        EnvConfig(f_max=40.0)  # beyond the F/T sensor's ±30 N
    with pytest.raises(ValueError, match="extra"):
        EnvConfig(max_step=10)


def test_outcome_order():
    assert classify(torn=True, wrinkled=True, crease_or_fold_held=False, reached=False) is (
        Outcome.TEAR
    )
    assert classify(torn=False, wrinkled=True, crease_or_fold_held=False, reached=True) is (
        Outcome.WRINKLE
    )
    assert classify(torn=False, wrinkled=False, crease_or_fold_held=False, reached=True) is (
        Outcome.NO_CREASE
    )
    assert classify(torn=False, wrinkled=False, crease_or_fold_held=True, reached=False) is (
        Outcome.NOT_REACHED
    )
    assert classify(torn=False, wrinkled=False, crease_or_fold_held=True, reached=True) is (
        Outcome.SUCCESS
    )


def test_reward_terms_and_penalties():
    cfg = EnvConfig()
    assert H(-1) == 1.0 and H(0.25) == 0.75 and H(2) == 0.0
    base = dict(
        goal_err=0.0,
        f_err=0.0,
        f_idl_change=0.0,
        code=SafetyCode.OK,
        torn=False,
        force_stop=False,
        success=False,
        steps_left=0,
    )
    best = step_reward(cfg, **base)
    r = cfg.reward
    assert best == pytest.approx(r.w_position + r.w_force + r.w_force_change)
    far = step_reward(cfg, **{**base, "goal_err": 1.0})
    assert far == pytest.approx(best - r.w_position)
    fast = step_reward(cfg, **{**base, "success": True, "steps_left": 50})
    slow = step_reward(cfg, **{**base, "success": True, "steps_left": 5})
    assert fast > slow > best
    # Finishing is never worth less than hovering at the goal with the best step reward until
    # the episode is cut off: the success bonus pays at least that for every unused step.
    n = cfg.max_steps
    for k in (1, n // 3, n - 1):
        finish = best * (k - 1) + step_reward(cfg, **{**base, "success": True, "steps_left": n - k})
        assert finish > best * n
    # An explicit per-step bonus is used as given.
    small = EnvConfig(reward={"success_per_step_saved": 0.2})
    assert small.reward.bonus_per_step_saved == 0.2
    assert best * (n - 1) + step_reward(
        small, **{**base, "success": True, "steps_left": 1}
    ) == pytest.approx(best * n + small.reward.success + 0.2)
    assert step_reward(cfg, **{**base, "torn": True}) == pytest.approx(best + r.tear)
    both = SafetyCode.IK_FAILED | SafetyCode.JOINT_SPEED
    assert step_reward(cfg, **{**base, "code": both}) == pytest.approx(
        best + r.ik_failure + r.joint_speed
    )


def test_nominal_sources():
    with pytest.raises(ValueError, match="scripted"):
        make_nominal("spline")

    class Custom:
        def reset(self, path, policy_dt, n_il):
            self.path = path

        def via_point(self, step, tcp_pose):
            return tcp_pose

    custom = Custom()
    assert make_nominal(custom) is custom
    env = PaperWrapEnv("press", nominal="linear", config={"max_steps": 12})
    try:
        env.reset(seed=0)
        start, goal = env.path.position(0.0), env.path.goal
        vias = [env.nominal.via_point(k, None)[:3, 3] for k in range(0, 200, 10)]
        for p in vias:  # on the straight segment from start to goal
            d = np.cross(p - start, goal - start)
            assert np.linalg.norm(d) / np.linalg.norm(goal - start) < 1e-9
        steps = 0
        while True:
            *_, terminated, truncated, info = env.step(np.zeros(13, dtype=np.float32))
            steps += 1
            if terminated or truncated:
                break
        assert steps <= 12 and info["outcome"] in {o.value for o in Outcome}
    finally:
        env.close()


def test_step_after_end_is_refused():
    env = PaperWrapEnv("pinch", config={"max_steps": 10})
    try:
        env.reset(seed=0)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(13, dtype=np.float32))
            done = term or trunc
        with pytest.raises(RuntimeError, match="reset"):
            env.step(np.zeros(13, dtype=np.float32))
    finally:
        env.close()


def test_envs_import_no_learning_code():
    import subprocess
    import sys

    # A fresh interpreter: in this one, other tests may have imported the learning code.
    code = (
        "import sys, paperwrap.envs; "
        "print(sorted(m for m in sys.modules if m.startswith(('paperwrap.il', 'paperwrap.rl'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("kind", ["fold", "press"])
def test_cell_without_paper_for_stage_one(kind):
    env = PaperWrapEnv(kind, paper=False, config={"max_steps": 120})
    try:
        assert env.cell.model.nflex == 0
        check_env(env, skip_render_check=True)
        env.reset(seed=0)
        a = np.zeros(13, dtype=np.float32)
        a[:6] = 0.8  # stiff position gains follow the nominal path
        a[12] = -1.0  # f_r = 0: nothing to push against
        while True:
            *_, terminated, truncated, info = env.step(a)
            if terminated or truncated:
                break
        assert info["outcome"] in {"success", "not_reached"}
        assert not info["tear"] and info["wrinkle_deg"] == 0.0
        with pytest.raises(RuntimeError, match="no paper"):
            env.cell.paper_state()
    finally:
        env.close()


def test_fold_without_paper_has_no_force_axis():
    """Stage 1's fold: nothing answers the pull, so a target force must not drive the tool."""
    env = PaperWrapEnv("fold", paper=False, config={"max_steps": 200})
    try:
        env.reset(seed=0)
        a = np.zeros(13, dtype=np.float32)
        a[:6] = 0.5
        a[12] = 1.0  # f_r = f_max: with a force axis this winds up a drift along the pull
        while True:
            *_, terminated, truncated, info = env.step(a)
            assert np.all(info["f_idl"] == 0.0)
            if terminated or truncated:
                break
        assert info["outcome"] == "success", info["goal_error"]
    finally:
        env.close()


def test_position_gains_act_in_the_task_frame():
    """Kp_p[0] is the gain along the pressed edge, whichever way the edge runs in the world."""
    env = PaperWrapEnv(subtask="CT1-5", paper=False)  # a vertical edge: along it is world ±z
    try:
        env.reset(seed=0)
        R = env._task_frame[:3, :3]
        assert abs(R[2, 0]) > 0.99  # x_task is vertical
        progress = {}
        for axis in (0, 2):  # along the edge, then into the face
            env.reset(seed=0)
            a = np.full(13, -1.0, dtype=np.float32)
            a[3:6] = 0.5  # hold the orientation
            a[axis] = 1.0
            env.step(a)  # the next via-point refresh is n_IL steps away
            start = env.cell.tcp_pose()[:3, 3].copy()
            env.T_via = env.cell.tcp_pose()
            env.T_via[:3, 3] += 0.01 * R[:, 0]  # 1 cm further along the edge
            for _ in range(env.cfg.n_il - 1):
                env.step(a)
            progress[axis] = (env.cell.tcp_pose()[:3, 3] - start) @ R[:, 0]
        assert progress[0] > 3 * progress[2], progress
    finally:
        env.close()


def test_physics_blow_up_ends_the_episode_cleanly(fold_env):
    fold_env.reset(seed=0)
    fold_env.step(np.zeros(13, dtype=np.float32))
    cell = fold_env.cell
    joint = cell.model.joint(f"pv{cell.cm.free_vert[3]}_z").id
    cell.data.qvel[cell.model.jnt_dofadr[joint]] = 1e9  # a diverged vertex
    obs, reward, terminated, truncated, info = fold_env.step(np.zeros(13, dtype=np.float32))
    assert terminated and not truncated
    assert info["physics_blow_up"] and info["outcome"] == "not_reached"
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)


def test_task_frame_fallbacks(fold_env):
    # The box as the controller knows it: this episode's estimate (envs/variation.py).
    box = fold_env.plan_cfg.box
    edge = np.array([0.0, -box.size[1] / 2, box.size[2]])
    # FT: across the top edge, away from it, whatever the offset along it.
    p = box.to_world(edge + np.array([0.05, -0.03, 0.04]))
    d = fold_env._fallback_direction(p)
    assert d @ box.rotation[:, 0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(d, box.rotation @ np.array([0.0, -0.6, 0.8]), atol=1e-12)
    press = PaperWrapEnv("press", config={"max_steps": 10})
    try:
        np.testing.assert_array_equal(press._fallback_direction(p), [0.0, 0.0, -1.0])
    finally:
        press.close()


def test_every_subtask_of_the_plan_has_its_scene():
    from paperwrap.config import CellConfig
    from paperwrap.envs import SUBTASK_SCENES, SUBTASKS_BY_PHASE
    from paperwrap.task import make_plan

    plan = make_plan(CellConfig())
    listed = {s for ids in SUBTASKS_BY_PHASE.values() for s in ids}
    assert listed == set(plan.ids) == set(SUBTASK_SCENES)
    for phase, ids in SUBTASKS_BY_PHASE.items():
        assert ids and all(s.startswith(phase + "-") for s in ids)
        assert all(plan.by_id(s).phase.name == phase for s in ids)
    with pytest.raises(ValueError, match="unknown subtask 'FT-9'"):
        PaperWrapEnv(subtask="FT-9")
    with pytest.raises(ValueError, match="fold subtask, not press"):
        gym.make(ENV_IDS["press"], subtask="FT-3")


@pytest.mark.parametrize(("subtask", "normal"), [("CT1-1", [0, -1, 0]), ("CT1-6", [0, -1, 0])])
def test_vertical_face_presses(subtask, normal):
    """CT1-1/3 press the side face along the bottom edge, CT1-5..8 the end face along a vertical
    edge: the force axis is the face's inward normal and the tool comes in tilted as in the plan."""
    env = gym.make(ENV_IDS["press"], subtask=subtask).unwrapped
    try:
        _, info = env.reset(seed=0)
        cell = env.cell
        box = env.cell_cfg.scene_box
        n = cell.cm.patch.face_normal
        np.testing.assert_allclose(n, box.rotation @ np.array(normal, float), atol=1e-12)
        # The controller and the plan know the face by the box estimate (envs/variation.py).
        n_est = env.plan_cfg.scene_box.rotation @ np.array(normal, float)
        np.testing.assert_allclose(env._fallback_direction(np.zeros(3)), -n_est, atol=1e-12)
        tool_z = env.path.orientation[:, 2]
        assert tool_z @ -n_est == pytest.approx(np.cos(np.pi / 4), abs=1e-9)  # 45° into it
        patch = cell.cm.patch
        assert patch.held.any() and patch.pinned.any()  # held end, pinned start
        # The held end and the pinned start lie on either side of the crease line (the edge).
        edge_row = patch.mesh.v[patch.fold_row]
        v = patch.mesh.uv[:, 1]
        assert np.all(v[patch.held] > edge_row) and np.all(v[patch.pinned] <= edge_row + 1e-9)
        a = np.zeros(13, dtype=np.float32)
        a[6:12], a[12] = -1.0, -0.5
        for _ in range(5):
            obs, *_, info = env.step(a)
        assert np.all(np.isfinite(obs)) and not info["tear"]
        assert info["subtask"] == subtask
    finally:
        env.close()


def test_a_press_lifts_off_with_the_fingers_shut():
    env = PaperWrapEnv(subtask="CT1-2", config={"max_steps": 10})
    try:
        env.reset(seed=0)
        done = False
        while not done:
            *_, terminated, truncated, _info = env.step(np.zeros(13, dtype=np.float32))
            done = terminated or truncated
        assert env.cell.data.qpos[env.cell.cm.finger_qpos].max() < 1e-3
    finally:
        env.close()


def test_end_fold_works_on_the_box_turned_a_quarter_turn():
    env = gym.make(ENV_IDS["fold"], subtask="FT-3").unwrapped
    try:
        _, info = env.reset(seed=0)
        assert info["subtask"] == "FT-3" and env.path.subtask == "FT-3"
        L, W, H = env.cell_cfg.box.size
        # The scene's box is the real one turned: its presented face is an end (W wide), and
        # the flap is the end flap, (sheet x − L)/2.
        assert env.cell_cfg.scene_box.size == (W, L, H)
        assert env.cell_cfg.flap_length == pytest.approx(0.5 * (env.cell_cfg.sheet.size[0] - L))
        geom = env.cell.model.geom("box")
        np.testing.assert_allclose(2 * geom.size, (W, L, H))
        # The scripted path ends over the presented end's top edge, on the top face.
        goal = env.cell_cfg.scene_box.to_local(env.path.goal)
        assert -L / 2 < goal[1] < -L / 2 + env.cell_cfg.flap_length
        assert goal[2] > H
    finally:
        env.close()


def test_each_seed_draws_its_box_pose_and_material_within_the_configured_spread():
    rnd = {"box_shift": 0.003, "box_yaw": 0.0174, "material_spread": 0.05}
    env = PaperWrapEnv("press", config={"randomization": rnd})
    try:
        nominal_box = env.cell_cfg.box
        _, a = env.reset(seed=3)
        stiff_a = env.cell.model.flex_stiffness.copy()
        box_a = env.cell.model.body("box").pos.copy()
        tear_a = env.cell.monitor.tear_threshold
        _, b = env.reset(seed=3)
        _, c = env.reset(seed=4)
        assert a["randomization"] == b["randomization"] != c["randomization"]
        d = a["randomization"]
        assert all(abs(x) <= 0.003 for x in d["box_shift_m"]) and abs(d["box_yaw_rad"]) <= 0.0174
        assert abs(d["young_scale"] - 1) <= 0.05 and abs(d["strength_scale"] - 1) <= 0.05
        # The simulated box sits where the draw put it, and the stiffness/threshold follow it.
        expect = np.array(nominal_box.position) + np.array(d["box_shift_m"])
        np.testing.assert_allclose(box_a[:2], expect, atol=1e-12)
        env.reset(seed=3)
        np.testing.assert_array_equal(env.cell.model.flex_stiffness, stiff_a)
        assert env.cell.monitor.tear_threshold == tear_a
        # The chained sheet moved with the box: it still lies over the box's top face.
        pos = env.cell_cfg.scene_box.to_local(env.cell.data.flexvert_xpos)
        H = env.cell_cfg.box.size[2]
        assert np.max(pos[:, 2]) == pytest.approx(H, abs=0.03)
        assert not env.cell.torn
    finally:
        env.close()


def test_no_randomization_keeps_the_configured_cell():
    off = {"box_shift": 0.0, "box_yaw": 0.0, "material_spread": 0.0}
    env = PaperWrapEnv("fold", config={"randomization": off})
    try:
        cell = env.cell
        _, info = env.reset(seed=0)
        assert env.cell is cell and info["randomization"]["young_scale"] == 1.0
    finally:
        env.close()


@pytest.mark.parametrize("subtask", ["CT1-1", "CT1-2"])
def test_press_starts_touching_the_sheet(subtask):
    """The press episode starts at touch (reset lowers the tool onto the sheet, which may stand
    off the face), and the path runs along the edge, down only to the face."""
    from paperwrap.sim.scene import press_frame
    from paperwrap.sim.scripted import TOUCH_FORCE, _press_geometry, press_normal_force

    # The true face, the sensor zeroed exactly: the variation's touch-down (on the estimate,
    # with an F/T bias) is tests/envs/test_variation.py's.
    env = PaperWrapEnv(subtask=subtask, config={"variation": {"scale": 0.0}})
    try:
        env.reset(seed=3)
        cell = env.cell
        n = cell.cfg.scene_box.rotation @ press_frame(cell.cfg).normal
        assert press_normal_force(cell) > 0.5 * TOUCH_FORCE  # pressing, not hovering
        start = env.path.position(0.0)
        # where the tool touched (the start noise moves it a few mm along the edge)
        assert np.linalg.norm(start - cell.tcp_pose()[:3, 3]) < 0.006
        # The tool stopped where the wrist felt the sheet: on the face, or on the loose arc of
        # an uncreased fold standing off it (the wrist reads the sheet's push, sim/contacts.py).
        box = cell.cfg.scene_box
        frame, _x0, _x1, z_face, z_start = _press_geometry(cell)
        gap = frame.to_canonical(box.to_local(start))[2] - z_face
        assert -0.003 < gap < 0.025
        # The slide: along the edge, and down onto the face by that gap only.
        d = env.path.goal - start
        assert abs(abs(d @ n) - max(gap, 0.0)) < 0.003 < abs(d @ box.rotation[:, 0])
        # a 4 s slide, after a descent onto the face as long as the gap asks (none from it)
        t_down = 1.5 * min(max(gap, 0.0) / (z_start - z_face), 1.0)
        assert env.path.duration == pytest.approx(4.0 + t_down, abs=0.2)
    finally:
        env.close()


def test_press_touch_down_stops_in_free_air_below_the_face():
    """Without a sheet to touch, the touch-down gives up 2 mm below the nominal face height."""
    from paperwrap.sim import PaperCell
    from paperwrap.sim.scripted import _press_geometry, press_touch_down

    env = PaperWrapEnv(subtask="CT1-2")
    cell = PaperCell(env.cell_cfg, "press", paper=False)
    try:
        cell.reset(seed=0)
        f = press_touch_down(cell)
        frame, _x0, _x1, z_face, _zs = _press_geometry(cell)
        c = frame.to_canonical(cell.cfg.scene_box.to_local(cell.tcp_pose()[:3, 3]))
        assert c[2] < z_face and f < 5.0
    finally:
        cell.close()
        env.close()


@pytest.mark.parametrize("yaw_deg", [-0.5, 0.5])
def test_vertical_press_held_end_slides_along_the_face_only(yaw_deg, monkeypatch):
    """CT1-5's held end is the sheet beyond the patch: it follows the sheet away from the edge
    (so pressing the bulge flat does not buckle it) and stays put across that direction, also
    on a box yawed off the world axes (a bare world-axis rail jammed at −0.3° and wrinkled)."""
    from paperwrap.sim.builder import _hold_rail
    from paperwrap.sim.scene import press_frame

    env = PaperWrapEnv(
        subtask="CT1-5",
        cell={"box": {"yaw": math.radians(yaw_deg)}},
        config={"max_steps": 60, "randomization": {"box_yaw": 0.0}},
    )
    try:
        env.reset(seed=4)
        cell = env.cell
        axis, away = _hold_rail(cell.cfg, "press")
        assert np.allclose(away, cell.cfg.scene_box.rotation @ press_frame(cell.cfg).R[:, 1])
        assert 0.99 < abs(away[axis]) < 1.0  # the yaw tilts the rail off the world axis
        held = np.flatnonzero(cell.cm.patch.held)
        start = cell.cm.patch.positions[held]  # the layout, before the touch-down
        a = np.zeros(13, dtype=np.float32)
        a[12] = -0.5
        done = False
        while not done:
            _, _, term, trunc, info = env.step(a)
            done = term or trunc
        moved = cell.data.flexvert_xpos[held] - start
        along = moved @ away
        across = moved - np.outer(along, away)
        assert np.abs(across).max() < 5e-4  # held across the rail, which follows face B
        assert np.abs(along).max() > 1e-3  # the laid-flat bulge pushed it along
        assert info["outcome"] != "wrinkle"
    finally:
        env.close()
    # Top- and bottom-edge presses slide their held ends too under the pressing crease model,
    # and keep the fixed hold under the geometric one (the committed policies' cell).
    cfg = PaperWrapEnv(subtask="CT1-1").cell_cfg
    assert _hold_rail(cfg, "press") is not None
    monkeypatch.setenv("PAPERWRAP_CREASE", "geometric")
    assert _hold_rail(cfg, "press") is None
