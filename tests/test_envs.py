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
        assert info["subtask"] == kind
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

    assert paperwrap.envs is not None
    # A fresh interpreter: other tests in this process may have imported il or rl themselves.
    code = (
        "import sys, paperwrap.envs; "
        "sys.exit(any(m.startswith(('paperwrap.il', 'paperwrap.rl')) for m in sys.modules))"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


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
    box = fold_env.cell_cfg.box
    edge = box.to_world(np.array([0.0, -box.size[1] / 2, box.size[2]]))
    # FT: across the top edge, away from it, whatever the offset along it.
    p = edge + np.array([0.05, -0.03, 0.04])
    d = fold_env._fallback_direction(p)
    assert d @ box.rotation[:, 0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(d, np.array([0.0, -0.6, 0.8]), atol=1e-12)
    press = PaperWrapEnv("press", config={"max_steps": 10})
    try:
        np.testing.assert_array_equal(press._fallback_direction(p), [0.0, 0.0, -1.0])
    finally:
        press.close()
