import mujoco
import numpy as np
import pytest

from paperwrap.kinematics import ur3e
from paperwrap.sim import TOOL, PaperCell, PhysicsBlowUp, ScriptedParams, run_scripted
from paperwrap.sim.paper_state import dihedral_angles, membrane_tension


@pytest.fixture(scope="module")
def fold_cell():
    from paperwrap.config import CellConfig
    from tests.conftest import BASE

    return PaperCell(CellConfig(robot={"base_position": BASE}), "fold")


def test_simulated_flange_matches_dh_kinematics(fold_cell):
    rng = np.random.default_rng(1)
    m, d = fold_cell.model, fold_cell.data
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 6)
        d.qpos[fold_cell.cm.arm_qpos] = q
        mujoco.mj_forward(m, d)
        expected = fold_cell.cm.base_pose @ ur3e.forward(q, tool=TOOL)
        np.testing.assert_allclose(fold_cell.tcp_pose(), expected, atol=1e-9)


def test_reset_puts_tcp_at_scene_start(fold_cell):
    fold_cell.reset(seed=0)
    err = np.linalg.norm(fold_cell.tcp_pose()[:3, 3] - fold_cell.start_tcp()[:3, 3])
    assert err < 0.002
    assert fold_cell.grasp_active()


def test_ft_weight_is_compensated_in_any_orientation(fold_cell):
    fold_cell.reset(seed=0)
    fold_cell.set_grasp(False)
    for q in (fold_cell.arm_q(), fold_cell.arm_q() + np.array([0, 0.3, -0.4, 0.6, 0.5, 0.2])):
        fold_cell.data.qpos[fold_cell.cm.arm_qpos] = q
        fold_cell.command_joints(q)
        fold_cell.data.qvel[:] = 0
        for _ in range(30):
            fold_cell.step(1)
        raw = fold_cell._raw_wrench()
        # The 1.06 kg hand weighs 10.4 N: a missing or mis-rotated compensation shows here.
        assert np.linalg.norm(raw[:3]) < 0.5, raw


def test_nan_command_is_refused(fold_cell):
    fold_cell.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        fold_cell.command_joints(np.array([np.nan, 0, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="finite"):
        fold_cell.command_gripper(float("inf"))


def test_blow_up_is_a_typed_error(fold_cell):
    fold_cell.reset(seed=0)
    fold_cell.cm.vert_qpos[fold_cell.cm.free_vert[5]]
    fold_cell.data.qvel[
        fold_cell.model.jnt_dofadr[fold_cell.model.joint(f"pv{fold_cell.cm.free_vert[5]}_x").id]
    ] = 1e9
    with pytest.raises(PhysicsBlowUp, match="diverged"):
        fold_cell.step(3)


def test_grasp_slips_when_holding_force_exceeds_friction(fold_cell):
    fold_cell.reset(seed=0)
    assert fold_cell.grasp_active()
    limit = fold_cell.grip_limit
    try:
        fold_cell.grip_limit = 1e-4  # far below the sheet's weight: friction cannot hold it
        fold_cell.step(5)
        assert not fold_cell.grasp_active() and fold_cell.slipped
    finally:
        fold_cell.grip_limit = limit


def test_render_shows_the_paper(fold_cell):
    fold_cell.reset(seed=0)
    img = fold_cell.render(320, 240)
    assert img.shape == (240, 320, 3)

    def red(im):
        return ((im[..., 0] > 140) & (im[..., 1] < 90) & (im[..., 2] < 110)).mean()

    assert red(img) > 0.004, "the red paper sheet is not visible"
    alpha = fold_cell.model.flex_rgba[0, 3]
    fold_cell.model.flex_rgba[0, 3] = 0.0
    try:
        assert red(fold_cell.render(320, 240)) < 0.1 * red(img)  # the red pixels are the paper
    finally:
        fold_cell.model.flex_rgba[0, 3] = alpha


def test_state_restore_is_exact_including_plastic(cfg):
    cell = PaperCell(cfg, "pinch")
    res = run_scripted(cell, ScriptedParams(release=False), seed=3)
    assert res.paper[-1].fold_plastic > 0, "pinching must leave plastic bending"
    saved = cell.get_state()
    cell.step(20)
    after = cell.data.flexvert_xpos.copy()
    plastic = cell.data.plastic.copy()
    cell.set_state(saved)
    cell.step(20)
    np.testing.assert_array_equal(cell.data.flexvert_xpos, after)
    np.testing.assert_array_equal(cell.data.plastic, plastic)


def test_same_seed_same_trajectory(cfg):
    cfg = cfg.model_copy(update={"ft_sensor": cfg.ft_sensor.model_copy(update={"noise": True})})
    a = PaperCell(cfg, "pinch")
    r1 = run_scripted(a, seed=7)
    x1 = a.data.flexvert_xpos.copy()
    r2 = run_scripted(a, seed=7)
    np.testing.assert_array_equal(a.data.flexvert_xpos, x1)
    np.testing.assert_array_equal(np.array(r1.wrench), np.array(r2.wrench))
    r3 = run_scripted(a, seed=8)
    assert not np.array_equal(np.array(r1.wrench), np.array(r3.wrench))


def test_membrane_tension_of_uniaxial_stretch():
    rest = np.array([[[0, 0], [1, 0], [0, 1]]], dtype=float) * 0.01
    eps = 0.01
    x = np.array([[[0, 0, 0], [0.01 * (1 + eps), 0, 0], [0, 0.01, 0]]])
    E, nu, t = 4e9, 0.3, 9e-5
    green = eps + 0.5 * eps**2
    expected = E * t / (1 - nu**2) * green  # lateral strain held at zero
    np.testing.assert_allclose(membrane_tension(rest, x, E, nu, t), [expected], rtol=1e-9)


def test_rest_triangles_of_a_layout_in_3d_read_as_its_uv():
    """A flat rest layout anywhere in space (turned, shifted, mirrored) gives the tension its
    (u, v) gives."""
    from paperwrap.sim.membrane import rest_triangles

    rng = np.random.default_rng(0)
    uv = rng.uniform(0, 0.05, (3, 2))
    tri = np.array([[0, 1, 2]])
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    placed = np.c_[uv, np.zeros(3)] @ q.T + rng.normal(size=3)
    x = placed[tri] + rng.normal(0, 1e-4, (1, 3, 3))  # some deformation
    E, nu, t = 4e9, 0.3, 9e-5
    ref = membrane_tension(uv[tri], x, E, nu, t)
    got = membrane_tension(rest_triangles(placed, tri), x, E, nu, t)
    np.testing.assert_allclose(got, ref, rtol=1e-9)
    assert ref[0] > 1.0  # the deformation is read at all


def test_dihedral_angle_of_right_angle_fold():
    x = np.array([[0, 0, 0], [1, 0, 0], [0.5, -1, 0], [0.5, 0, 1]], dtype=float)
    ang = dihedral_angles(x, np.array([[0, 1]]), np.array([[2, 3]]))
    np.testing.assert_allclose(ang, [np.pi / 2], atol=1e-12)


def test_press_starts_from_the_fold_it_follows(cfg, tmp_path, monkeypatch):
    from paperwrap.sim import chain

    monkeypatch.setenv("PAPERWRAP_CACHE", str(tmp_path))
    calls = []
    real = chain.run_scripted
    monkeypatch.setattr(chain, "run_scripted", lambda *a, **k: calls.append(1) or real(*a, **k))
    sheet = chain.chained_sheet(cfg, "press")
    assert chain.chained_sheet(cfg, "pinch") is None
    assert np.abs(sheet.plastic).sum() > 0, "the fold leaves plastic bending"
    again = chain.chained_sheet(cfg, "press")
    assert len(calls) == 1, "the second call must come from the cache"
    np.testing.assert_array_equal(again.positions, sheet.positions)
    other = cfg.model_copy(update={"material": "thick"})
    chain.chained_sheet(other, "press")
    assert len(calls) == 2, "another paper is another start state"
    press = PaperCell(cfg, "press")
    press.reset(seed=0, sheet=sheet)
    adr = press.model.flex_plasticadr[0]
    # The press begins with the fold's plastic state (settling can only add to it).
    assert np.abs(press.data.plastic[adr:]).sum() >= 0.99 * np.abs(sheet.plastic).sum()


def test_sheet_from_another_mesh_is_refused(cfg):
    pinch = PaperCell(cfg, "pinch")
    fold = PaperCell(cfg, "fold")
    fold.reset(seed=0)
    with pytest.raises(ValueError, match="share the mesh"):
        pinch.reset(seed=0, sheet=fold.sheet_state())


def test_corrupt_cache_entry_is_rebuilt(cfg, tmp_path, monkeypatch):
    from paperwrap.sim import chain

    monkeypatch.setenv("PAPERWRAP_CACHE", str(tmp_path))
    sheet = chain.chained_sheet(cfg, "press")
    (entry,) = tmp_path.glob("*.npz")
    entry.write_bytes(b"not an npz")
    again = chain.chained_sheet(cfg, "press")
    np.testing.assert_allclose(again.positions, sheet.positions)


def test_a_one_step_tension_spike_is_not_a_tear(fold_cell):
    from types import SimpleNamespace

    fold_cell.reset(seed=0)
    mon = fold_cell.monitor
    mon.reset()
    rest = fold_cell.data.flexvert_xpos.copy()
    stretched = rest.copy()
    v = fold_cell.cm.free_vert[10]
    stretched[v] += np.array([0.0, 0.0, 0.02])  # far beyond the strain at break
    ok, spike = SimpleNamespace(flexvert_xpos=rest), SimpleNamespace(flexvert_xpos=stretched)
    mon.update_tear(spike)
    mon.update_tear(ok)
    mon.update_tear(spike)
    assert not mon.torn, "isolated one-step spikes must not latch a tear"
    mon.update_tear(spike)
    assert mon.torn, "two consecutive steps over the limit are a tear"
    mon.update_tear(ok)
    assert mon.torn, "a tear stays torn"


def test_the_fold_angle_reads_a_short_end_flap():
    """The end flap reaches only 15 mm over the top edge, inside the fold band: the angle is read
    off its outermost triangles instead (before the fold: well short of the 90° fold)."""
    from paperwrap.config import CellConfig

    cfg = CellConfig(presented="end")
    cell = PaperCell(cfg, "fold")
    try:
        assert cfg.flap_length - cfg.box.size[2] < cfg.sheet.fold_band
        cell.reset(seed=0)
        angle = cell.monitor.fold_angle(cell.data.flexvert_xpos)
        assert 0.0 <= angle < np.pi / 4
    finally:
        cell.close()
