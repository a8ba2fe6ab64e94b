"""The compiled step path reproduces the Python reference (paperwrap.control.compiled,
paperwrap.kinematics.compiled, paperwrap.sim.sheet_kernels)."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from paperwrap.control import SafetyCode, compiled, safe_joint_command
from paperwrap.control.replay import load_replay, run_replay
from paperwrap.kinematics import ur3e
from paperwrap.kinematics.compiled import UR3E_C, _compose_inverse, inverse_nearest12, pose12
from paperwrap.sim import TOOL


@pytest.fixture(scope="module")
def replay():
    data = load_replay()
    return data, run_replay(data, "python"), run_replay(data, "compiled")


def test_the_replay_covers_every_phase_and_safety_trip(replay):
    data, ref, _ = replay
    assert set(data["episode_mode"].tolist()) == {0, 1, 2}  # face, planes, position only
    codes = np.bitwise_or.reduce(ref["code"])
    for flag in ("IK_FAILED", "JOINT_SPEED", "FORCE_LIMIT", "WORKSPACE"):
        assert codes & SafetyCode[flag], flag
    # The wrist sweep flips the IK's nearest branch: a joint target jumps by > 1 rad.
    q = ref["q"]
    assert np.nanmax(np.abs(np.diff(q, axis=0))) > 1.0


def test_the_compiled_loop_reproduces_the_reference_replay(replay):
    _, ref, fast = replay
    np.testing.assert_array_equal(fast["code"], ref["code"])
    np.testing.assert_array_equal(np.isnan(fast["q"]), np.isnan(ref["q"]))
    for key in ("q", "f_idl", "f_err", "T_cmd"):
        diff = np.nanmax(np.abs(fast[key] - ref[key]))
        assert diff <= 1e-9, (key, diff)


def _ik_cases():
    q = st.lists(st.floats(-math.pi, math.pi), min_size=6, max_size=6)
    wrist = st.sampled_from([None, 0.0, 1e-11, -1e-9, math.pi])  # singular and near it
    shift = st.lists(st.floats(-0.5, 0.5), min_size=6, max_size=6)
    turns = st.lists(st.sampled_from([-1, 0, 1]), min_size=6, max_size=6)
    return st.tuples(q, wrist, shift, turns)


@settings(max_examples=400, deadline=None)
@given(_ik_cases())
def test_compiled_ik_is_the_reference_ik(case):
    q_list, wrist, shift, turns = case
    q = np.array(q_list)
    if wrist is not None:
        q[4] = wrist
    T = ur3e.forward(q, TOOL)
    qc = q + np.array(shift) + 2 * np.pi * np.array(turns)
    ref = ur3e.inverse_nearest(T, qc, tool=TOOL)
    T12, tool12, out = np.empty(12), np.empty(12), np.empty(6)
    assert pose12(T, T12) == 0 and pose12(TOOL, tool12) == 0
    found = inverse_nearest12(_compose_inverse(T12, tool12), qc, UR3E_C, out)
    assert found == (ref is not None)
    if ref is not None:  # the same branch, to the last bits
        assert np.max(np.abs(out - ref)) <= 1e-12


# The safety fuzz of tests/control/test_control.py, through both implementations.
Q0 = np.array([0.3, -1.4, 1.6, -1.7, -1.2, 0.5])
bad_value = st.sampled_from([math.nan, math.inf, -math.inf])


@settings(max_examples=300, deadline=None)
@given(
    v=st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6),
    dq=st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6),
    dt=st.floats(1e-4, 0.05),
    inject=st.one_of(st.none(), st.tuples(st.sampled_from(["v", "q", "T", "f"]), bad_value)),
    force_norm=st.floats(0.0, 100.0),
)
def test_fuzz_compiled_safety_agrees_and_never_sends_unsafe_targets(v, dq, dt, inject, force_norm):
    v = np.array(v)
    q = Q0 + np.array(dq)
    T = ur3e.forward(q, TOOL)
    bounds = np.stack([T[:3, 3] - 0.4, T[:3, 3] + 0.4])
    if inject is not None:
        where, bad = inject
        if where == "v":
            v[2] = bad
        elif where == "q":
            q[3] = bad
        elif where == "T":
            T[1, 3] = bad
        else:
            force_norm = bad
    kw = dict(T_world_base=np.eye(4), tool=TOOL, force_norm=force_norm, f_max=60.0,
              workspace_bounds=bounds)  # fmt: skip
    q_ref, code_ref = safe_joint_command(v, T, q, dt, **kw)
    q_fast, code_fast = compiled.safe_joint_command(v, T, q, dt, **kw)
    assert code_fast == code_ref
    assert (q_fast is None) == (q_ref is None) == (code_ref != SafetyCode.OK)
    if q_fast is not None:
        assert np.max(np.abs(q_fast - q_ref)) <= 1e-9
        assert np.all(np.abs(q_fast - q) <= ur3e.JOINT_SPEED_LIMITS_RAD_S * dt)
    if inject is not None:
        assert q_fast is None and code_fast & SafetyCode.NONFINITE


def test_compiled_safety_rejects_programming_errors_as_the_reference_does():
    T = ur3e.forward(Q0, TOOL)
    kw = dict(T_world_base=np.eye(4), tool=TOOL, force_norm=0.0, f_max=60.0)
    for bad in (np.zeros((2, 2)), np.array([[1.0] * 3, [0.0] * 3])):  # shape, lower > upper
        with pytest.raises(ValueError):
            compiled.safe_joint_command(np.zeros(6), T, Q0, 0.01, workspace_bounds=bad, **kw)
    skew = T.copy()
    skew[:3, :3] *= 1.01  # not a rotation: the reference's IK raises
    wb = np.array([[-2.0] * 3, [2.0] * 3])
    with pytest.raises(ValueError):
        safe_joint_command(np.zeros(6), skew, Q0, 0.01, workspace_bounds=wb, **kw)
    with pytest.raises(ValueError, match="orthonormal"):
        compiled.safe_joint_command(np.zeros(6), skew, Q0, 0.01, workspace_bounds=wb, **kw)


def test_the_tear_latch_kernel_is_the_reference_measure():
    from paperwrap.config import CellConfig
    from paperwrap.sim import PaperCell

    cell = PaperCell(CellConfig(), "fold")
    mon = cell.monitor
    assert mon._compiled
    rng = np.random.default_rng(0)
    x0 = cell.data.flexvert_xpos.copy()
    for scale in (0.0, 1e-4, 3e-3):
        x = x0 + rng.normal(0, scale, x0.shape)
        fast = mon._measure(x)
        mon._compiled = False
        ref = mon._measure(x)
        mon._compiled = True
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)
    cell.close()


def test_an_env_episode_runs_the_same_on_both_paths(monkeypatch):
    from paperwrap.envs import PaperWrapEnv

    obs = {}
    actions = np.random.default_rng(1).uniform(-0.5, 0.5, (25, 13))
    for path in ("python", "compiled"):
        monkeypatch.setenv("PAPERWRAP_CONTROL", path)
        env = PaperWrapEnv("fold")
        rows = [env.reset(seed=4)[0]]
        for a in actions:
            o, *_ = env.step(a)
            rows.append(o)
        obs[path] = np.array(rows)
        env.close()
    assert np.max(np.abs(obs["python"] - obs["compiled"])) < 1e-6


def test_a_bad_path_name_is_refused(monkeypatch):
    from paperwrap.step_path import step_path

    monkeypatch.setenv("PAPERWRAP_CONTROL", "fortran")
    with pytest.raises(ValueError, match="'compiled' or 'python'"):
        step_path()


def test_a_kernel_that_cannot_be_built_says_what_to_do(monkeypatch):
    def broken(*args):
        raise TypeError("no matching definition")

    monkeypatch.setitem(compiled._WARM, "done", False)
    monkeypatch.setattr(compiled, "substep_kernel", broken)
    with pytest.raises(RuntimeError, match=r"NUMBA_CACHE_DIR.*PAPERWRAP_CONTROL=python"):
        compiled.warm_up()


def test_kernels_are_cached_on_disk_and_loaded_by_the_next_process(tmp_path):
    """Compilation stays out of the episode: a second process loads the kernels from disk."""
    code = (
        "from paperwrap.control import compiled; compiled.warm_up(); "
        "print(sum(compiled.substep_kernel.stats.cache_hits.values()))"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    runs = [
        subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        for _ in range(2)
    ]
    assert [r.returncode for r in runs] == [0, 0], runs[0].stderr[-2000:]
    assert list(tmp_path.rglob("*.nbi"))  # numba's cache index
    assert int(runs[1].stdout.split()[-1]) > 0  # the second process hit the cache


def test_the_control_modules_stay_free_of_mujoco():
    code = (
        "import sys, paperwrap.control.loop, paperwrap.control.compiled, "
        "paperwrap.control.replay; sys.exit('mujoco' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_the_cell_kernels_are_the_reference_reads():
    """Wrist reading, grasp force and the wrinkle read agree with the numpy reference."""
    from paperwrap.config import CellConfig
    from paperwrap.sim import PaperCell

    cell = PaperCell(CellConfig(), "fold")
    cell.reset(seed=0)
    q = cell.arm_q()
    for k in range(40):  # pull the held edge so that the wrench and grasp force are not zero
        cell.command_joints(q + np.array([0.0, -0.002 * k, 0.0, 0.0, 0.0, 0.0]))
        cell.step(1)
        fast = (cell._raw_wrench(), cell.grasp_force(), cell.monitor._dihedral_rms(
            cell.data.flexvert_xpos))  # fmt: skip
        cell._compiled = cell.monitor._compiled = False
        ref = (cell._raw_wrench(), cell.grasp_force(), cell.monitor._dihedral_rms(
            cell.data.flexvert_xpos))  # fmt: skip
        cell._compiled = cell.monitor._compiled = True
        np.testing.assert_allclose(fast[0], ref[0], rtol=1e-12, atol=1e-12)
        assert fast[1] == pytest.approx(ref[1], rel=1e-12, abs=1e-12)
        assert fast[2] == pytest.approx(ref[2], rel=1e-10, abs=1e-10)
    assert cell.grasp_force() > 0 and np.abs(cell._raw_wrench()).max() > 0
    cell.close()


def test_the_fused_wrench_filter_is_the_reference_filter():
    """The compiled read-and-filter (noise and drift on) follows FTSensor.update exactly."""
    from paperwrap.config import CellConfig
    from paperwrap.sim import PaperCell
    from paperwrap.sim.cell_kernels import wrench_filter_update

    cfg = CellConfig()
    cfg = cfg.model_copy(update={"ft_sensor": cfg.ft_sensor.model_copy(update={"noise": True})})
    cell = PaperCell(cfg, "fold")
    cell.reset(seed=3)
    ref = type(cell.ft)(cfg.ft_sensor, cfg.physics.timestep)
    ref.reset(np.random.default_rng(11))
    cell.ft.reset(np.random.default_rng(11))
    d, cm = cell.data, cell.cm
    args = (d.sensordata, cm.ft_force_adr, cm.ft_torque_adr, d.site_xmat[cm.ft_site],
            d.subtree_com[cm.hand_body], d.site_xpos[cm.ft_site],
            -9.81 * cm.hand_subtree_mass, cell._flex_wrench)  # fmt: skip
    for _ in range(20):
        mujoco.mj_step(cell.model, d)
        cell._compiled = False
        ref.update(cell._raw_wrench())
        cell._compiled = True
        cell._sheet_wrench()  # in place on cell._flex_wrench
        cell.ft.apply(wrench_filter_update, *args)
        np.testing.assert_allclose(cell.ft.filtered, ref.filtered, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cell.ft.drift, ref.drift, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(cell.ft.pop_mean(), ref.pop_mean(), rtol=1e-12, atol=1e-12)
    assert np.abs(ref.drift).max() > 0  # the noise was on
    cell.close()
