"""The variation the planner cannot see (issue 26): estimates, sensor and servo, material batch."""

import numpy as np
import pytest

from paperwrap.config.env import VARIATION_DRAWS, EnvConfig
from paperwrap.envs import PaperWrapEnv
from paperwrap.envs.variation import box_estimate_bound, sheet_margin
from paperwrap.envs.wrap_env import _Actuator
from paperwrap.sim.scripted import nominal_path

OFF = dict.fromkeys(VARIATION_DRAWS, 0.0)


def _only(**ranges) -> dict:
    """A variation config with every draw off but ``ranges``."""
    return {"variation": {**OFF, **ranges}}


def test_scale_zero_draws_nothing_and_leaves_the_other_draws_where_they_were():
    on = PaperWrapEnv("fold")
    off = PaperWrapEnv("fold", config={"variation": {"scale": 0.0}})
    try:
        _, a = on.reset(seed=11)
        _, b = off.reset(seed=11)
        # The variation's stream is its own: the box pose and material of the seed do not move.
        for key in ("box_shift_m", "box_yaw_rad", "young_scale", "strength_scale"):
            assert a["randomization"][key] == b["randomization"][key]
        d = b["randomization"]
        assert d["variation_scale"] == 0.0 and d["ft_bias_n"] == [0.0] * 3
        assert d["command_latency_s"] == 0.0 and d["thickness_scale"] == 1.0
        assert off.plan_cfg is off.cell_cfg  # planned on the cell itself
        assert a["randomization"]["ft_bias_n"] != [0.0] * 3
        assert on.plan_cfg is not on.cell_cfg
    finally:
        on.close()
        off.close()


def test_draws_repeat_per_seed_and_stay_within_their_ranges():
    env = PaperWrapEnv("fold", config={"variation": {"scale": 2.0}})
    var = env.cfg.variation
    try:
        _, a = env.reset(seed=3)
        _, b = env.reset(seed=3)
        _, c = env.reset(seed=4)
        assert a["randomization"] == b["randomization"] != c["randomization"]
        for info in (a, c):
            d = info["randomization"]
            assert max(map(abs, d["box_estimate_error_m"])) <= 2 * var.box_position
            assert abs(d["box_estimate_yaw_rad"]) <= 2 * var.box_yaw
            assert max(map(abs, d["ft_bias_n"])) <= 2 * var.ft_bias
            assert 0 <= d["command_latency_s"] <= 2 * var.command_latency + 1e-12
            assert abs(d["grammage_scale"] - 1) <= 2 * var.grammage
    finally:
        env.close()


def test_the_plan_is_made_on_the_estimate_and_judged_on_the_truth():
    env = PaperWrapEnv("fold", config=_only(box_position=0.004, box_yaw=0.02))
    try:
        _, info = env.reset(seed=5)
        d = info["randomization"]
        true_box, est_box = env.cell_cfg.box, env.plan_cfg.box
        np.testing.assert_allclose(
            np.subtract(est_box.position, true_box.position), d["box_estimate_error_m"]
        )
        assert est_box.yaw - true_box.yaw == pytest.approx(d["box_estimate_yaw_rad"])
        # The nominal source sees the estimated box, never the true one ...
        np.testing.assert_allclose(env.path.box_pose[:2, 3], est_box.position)
        assert not np.allclose(env.path.box_pose[:2, 3], true_box.position)
        # ... and the goal the outcome is judged on is the true cell's.
        truth = nominal_path(env.cell, _params(env))
        np.testing.assert_allclose(env._goal, truth.goal)
        assert np.linalg.norm(env.path.goal - truth.goal) > 1e-3
    finally:
        env.close()


def _params(env):
    from paperwrap.sim.scripted import ScriptedParams

    return ScriptedParams(
        lateral_offset=env.cfg.nominal_lateral_offset, reach_offset=env.cfg.nominal_reach_offset
    )


def test_the_press_approaches_the_estimated_face_and_stops_on_the_real_one(monkeypatch):
    """A top-edge press whose estimate puts the top face 4 mm low or high still stops on the
    true sheet: the tool ends where it ends without the error, not at the estimate.

    On the geometric model's start sheet, which lies flat on the face: under pressing the
    uncreased flap arches, and the estimate's few millimetres along the face land the tool
    on another height of the arch (2.7 mm apart on seed 0), which is not what this tests."""
    monkeypatch.setenv("PAPERWRAP_CREASE", "geometric")
    heights = {}
    for name, cfg in (
        ("truth", {"variation": {"scale": 0.0}}),
        ("estimate", _only(box_size=0.004)),
        # A ±2 N bias would stop a guarded move on the raw reading in free air (or press 3 N):
        # the touch-down compares against the reading before the descent.
        ("biased", _only(box_size=0.004, ft_bias=2.0)),
    ):
        env = PaperWrapEnv(subtask="CT1-2", config=cfg)
        try:
            for seed in (0, 1):
                _, info = env.reset(seed=seed)
                z_tcp = env.cell.tcp_pose()[2, 3]
                heights[name, seed] = (z_tcp, info["randomization"]["box_estimate_size_m"][2])
                if name != "truth":
                    # The estimated top face is off by the drawn height error.
                    dz = env.plan_cfg.box.size[2] - env.cell_cfg.box.size[2]
                    assert dz == pytest.approx(heights[name, seed][1])
        finally:
            env.close()
    for seed in (0, 1):
        z_true, _ = heights["truth", seed]
        for name in ("estimate", "biased"):
            z_est, err = heights[name, seed]
            assert abs(err) > 5e-4  # the draw moved the estimated face ...
            assert abs(z_est - z_true) < 1e-3  # ... and the press found the real one


def test_the_ft_bias_is_what_the_zeroed_sensor_reads_on_top():
    base = PaperWrapEnv("fold", config={"variation": {"scale": 0.0}})
    biased = PaperWrapEnv("fold", config=_only(ft_bias=2.0))
    try:
        base.reset(seed=2)
        _, info = biased.reset(seed=2)
        b = np.array(info["randomization"]["ft_bias_n"])
        assert np.all(np.abs(b) <= 2.0) and np.any(np.abs(b) > 0.1)
        diff = biased.cell.ft.filtered[:3] - base.cell.ft.filtered[:3]
        np.testing.assert_allclose(diff, b, atol=1e-9)
    finally:
        base.close()
        biased.close()


def test_the_actuator_delays_commands_and_readings_by_whole_steps():
    act = _Actuator(np.full(6, 1e-4), delay=2, ft_delay=1)
    q = [np.full(6, float(k)) for k in range(4)]
    sent = [act.command(x) for x in q]
    assert sent[0] is None and sent[1] is None  # the servo holds its last command meanwhile
    np.testing.assert_allclose(sent[2], q[0] + 1e-4)
    np.testing.assert_allclose(sent[3], q[1] + 1e-4)
    readings = [act.delayed_reading(np.full(6, float(k))) for k in range(3)]
    np.testing.assert_array_equal(readings[0], np.zeros(6))
    np.testing.assert_array_equal(readings[2], np.full(6, 1.0))


def test_the_command_latency_slows_the_arm_response():
    """The same actions, with and without a 20 ms command delay: the delayed arm lags."""
    a = np.zeros(13, np.float32)
    tcp = {}
    for name, cfg in (
        ("none", {"variation": {"scale": 0.0}}),
        ("late", _only(command_latency=0.02)),
    ):
        env = PaperWrapEnv("fold", config=cfg)
        try:
            for seed in range(6):  # a seed that draws the full two steps
                _, info = env.reset(seed=seed)
                if name == "none" or info["randomization"]["command_latency_s"] == pytest.approx(
                    0.02
                ):
                    break
            else:
                pytest.fail("no seed of six drew the full delay")
            tcp[name] = [env.step(a)[0] for _ in range(3)]
        finally:
            env.close()
    assert not np.allclose(tcp["none"][0], tcp["late"][0])


def test_thickness_and_grammage_scale_the_sheet():
    base = PaperWrapEnv("fold", config={"variation": {"scale": 0.0}})
    env = PaperWrapEnv("fold", config=_only(thickness=0.012e-3, grammage=0.05))
    try:
        base.reset(seed=1)
        _, info = env.reset(seed=1)
        d = info["randomization"]
        ts, gs = d["thickness_scale"], d["grammage_scale"]
        assert ts != 1.0 and gs != 1.0 and abs(ts - 1) <= 0.012 / 0.09 + 1e-12
        m0, m1 = base.cell.model, env.cell.model
        np.testing.assert_allclose(m1.flex_bending, m0.flex_bending * ts**3, rtol=1e-12)
        np.testing.assert_allclose(m1.flex_stiffness, m0.flex_stiffness * ts, rtol=1e-12)
        assert env.cell.monitor.tear_threshold == pytest.approx(
            base.cell.monitor.tear_threshold * ts
        )
        # The reads follow the sheet: the set's bend stiffness and the crease loads, and the
        # springback copy bends as stiffly as the scaled sheet it reads.
        mon0, mon1 = base.cell.monitor, env.cell.monitor
        np.testing.assert_allclose(mon1._bend_k, mon0._bend_k * ts**3, rtol=1e-12)
        assert mon1.crack_load == pytest.approx(mon0.crack_load * ts)
        assert mon1._set_constants[0] == pytest.approx(mon0._set_constants[0] * ts)
        np.testing.assert_allclose(
            mon1._springback_model()[0].flex_bending, m1.flex_bending, rtol=1e-9
        )
        ids = m0.flex_vertbodyid
        np.testing.assert_allclose(m1.body_mass[ids], m0.body_mass[ids] * gs, rtol=1e-12)
        # A later episode draws afresh from the built masses, not from the last draw's.
        env.reset(seed=2)
        g2 = env.variation.grammage_scale
        m2 = env.cell.model  # rebuilt at the seed's box pose
        np.testing.assert_allclose(m2.body_mass[ids], m0.body_mass[ids] * g2, rtol=1e-12)
    finally:
        base.close()
        env.close()


@pytest.mark.parametrize("name", ["box_position", "ft_bias", "command_latency", "thickness"])
def test_a_negative_range_is_an_error_naming_the_draw(name):
    with pytest.raises(ValueError, match=rf"variation\.{name} = -0\.5: a range must be >= 0"):
        EnvConfig(variation={name: -0.5})


def test_a_range_beyond_its_limit_is_an_error_naming_the_draw_and_the_limit():
    with pytest.raises(ValueError, match=r"variation\.ft_bias: .* exceeds its limit 30 N"):
        EnvConfig(variation={"ft_bias": 20.0, "scale": 2.0})


def test_a_box_estimate_off_by_more_than_the_sheet_margin_is_refused():
    cfg = {"variation": {"scale": 4.0, "box_position": 0.004}}
    with pytest.raises(ValueError, match=r"more than the sheet's margin of 15\.0 mm"):
        PaperWrapEnv("fold", config=cfg)
    # Scale 2 of the sourced ranges fits.
    var = EnvConfig(variation={"scale": 2.0}).variation
    env = PaperWrapEnv("fold", config={"variation": {"scale": 2.0}})
    try:
        assert box_estimate_bound(var, env.cell_cfg) < sheet_margin(env.cell_cfg)
    finally:
        env.close()


def test_a_thickness_spread_past_half_the_paper_is_refused():
    with pytest.raises(ValueError, match=r"variation\.thickness: .* half the paper's thickness"):
        PaperWrapEnv("fold", material="thin", config={"variation": {"thickness": 0.04e-3}})


def test_the_press_starts_over_the_face_where_the_estimate_puts_it():
    """The cell's reset puts the arm over the true face; under the estimate the press moves
    over the estimated one first, so its offset from the edge is the estimate's."""
    from paperwrap.sim.scene import press_frame
    from paperwrap.sim.scripted import press_edge_offset

    cfg = {**_only(box_position=0.004), "randomization": {"start_noise": 0.0}}
    env = PaperWrapEnv(subtask="CT1-2", config=cfg)
    try:
        for seed in range(6, 20):  # a seed whose error lies across the face (world y)
            env.reset(seed=seed)
            if abs(env.variation.box_position[1]) > 1.5e-3:
                break
        p = env.cell.tcp_pose()[:3, 3]

        def offset(cell_cfg):
            frame = press_frame(cell_cfg)
            return frame.to_canonical(cell_cfg.scene_box.to_local(p))[1]

        stroke = press_edge_offset(env.cell)  # 7 mm in from the top edge under pressing
        assert abs(env.variation.box_position[1]) > 1.5e-3
        assert offset(env.plan_cfg) == pytest.approx(stroke, abs=5e-4)
        assert abs(offset(env.cell_cfg) - stroke) > 1e-3
    finally:
        env.close()
