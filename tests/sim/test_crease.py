"""Crease by pressing (sim/crease.py, PAPERWRAP_CREASE=pressing): the model and its gate."""

from __future__ import annotations

import numpy as np
import pytest

from paperwrap.config import CellConfig
from paperwrap.config.materials import MATERIAL_PRESETS
from paperwrap.sim.cell import PaperCell
from paperwrap.sim.crease import (
    crease_fraction,
    crease_model,
    full_crease_load,
    onset_line_load,
)

PAPERS = ("thin", "medium", "thick")


def _constant_press(subtask: str, f_r: float, material: str = "medium") -> tuple[str, float]:
    """One episode of ``subtask`` on ``material``, the physics alone (variation off), at the
    middle gains and target force ``f_r``: (outcome, largest kept line load on the fold)."""
    from paperwrap.envs import PaperWrapEnv

    env = PaperWrapEnv(subtask=subtask, material=material, config={"variation": {"scale": 0}})
    env.reset(seed=1000)
    a = np.zeros(env.action_space.shape, dtype=np.float32)
    a[12] = 2.0 * f_r / env.cfg.f_max - 1.0
    info = {}
    for _ in range(env.cfg.max_steps):
        *_, term, trunc, info = env.step(a)
        if term or trunc:
            break
    load = float(env.cell.monitor.crease_load_max.max())
    env.close()
    return info["outcome"], load


@pytest.fixture
def pressing(monkeypatch):
    monkeypatch.setenv("PAPERWRAP_CREASE", "pressing")


def test_crease_fraction_is_zero_below_onset_and_full_at_the_full_load():
    for name in PAPERS:
        mat = MATERIAL_PRESETS[name]
        q0, q1 = onset_line_load(mat), full_crease_load(mat)
        assert q0 < q1
        assert crease_fraction(0.0, mat) == 0.0
        assert crease_fraction(0.99 * q0, mat) == 0.0
        assert crease_fraction(q1, mat) > 0.98
        q = np.linspace(0.0, 2 * q1, 400)
        assert np.all(np.diff(crease_fraction(q, mat)) >= 0.0)


def test_creasing_needs_more_line_load_for_thicker_paper():
    onset = [onset_line_load(MATERIAL_PRESETS[n]) for n in PAPERS]
    assert onset[0] < onset[1] < onset[2]
    # The load that presses a quarter crease in, in the same order.
    q = np.linspace(0.0, 3000.0, 30001)
    quarter = [q[np.argmax(crease_fraction(q, MATERIAL_PRESETS[n]) >= 0.25)] for n in PAPERS]
    assert quarter[0] < quarter[1] < quarter[2]


def test_an_unknown_crease_model_is_refused(monkeypatch):
    monkeypatch.setenv("PAPERWRAP_CREASE", "pressed")
    with pytest.raises(ValueError, match="PAPERWRAP_CREASE"):
        crease_model()
    monkeypatch.delenv("PAPERWRAP_CREASE")
    assert crease_model() == "pressing"  # the default


@pytest.mark.parametrize(
    ("kind", "edge"),
    [("press", "top"), ("press", "bottom"), ("press", "vertical"), ("pinch", "top")],
)
def test_start_layouts_carry_no_crease(pressing, kind, edge):
    """The loose layouts bend the fold band past MuJoCo's onset; pressed by nothing, they keep
    no crease (under the geometric model they keep 14-100 % of the fold)."""
    cfg = CellConfig(material="medium", press_edge=edge)
    cell = PaperCell(cfg, kind)
    cell.reset(seed=0)
    formed, frac = cell.monitor.crease_formed(cell.data)
    assert not formed and frac < 0.1
    fold = cell.monitor.crease_edges
    bend = cell.data.plastic[
        cell.monitor.bend_adr : cell.monitor.bend_adr + len(cell.monitor.edges)
    ]
    assert np.abs(bend[fold]).sum() < 1e-6 * max(1.0, np.abs(bend).sum())


def test_a_line_load_on_the_fold_line_lets_the_fold_band_yield(pressing):
    """The gate: the same bend yields once the hinges carry a line load past the full crease."""
    cell = PaperCell(CellConfig(material="medium", press_edge="vertical"), "press")
    cell.reset(seed=0)
    mon = cell.monitor
    mon.crease_load_max[:] = 2 * full_crease_load(cell.cfg.paper)
    before = np.zeros(len(mon.edges))
    sl = slice(mon.bend_adr, mon.bend_adr + len(mon.edges))
    after = np.zeros(len(mon.edges))
    after[mon.crease_edges] = 5.0
    cell.data.plastic[sl] = after
    mon._tool = None  # no contacts to read: keep the load set above
    mon.gate_plastic(cell.data, before)
    assert np.allclose(cell.data.plastic[sl][mon.crease_edges], 5.0, rtol=0.02)
    mon.crease_load_max[:] = 0.0
    cell.data.plastic[sl] = after
    mon.gate_plastic(cell.data, before)
    assert np.all(cell.data.plastic[sl][mon.crease_edges] == 0.0)


@pytest.mark.parametrize(("f_r", "creased"), [(0.0, False), (15.0, True)])
def test_vertical_edge_press_creases_only_when_pressed(pressing, f_r, creased):
    """CT1-5 on thin paper, the physics alone (variation off): touching leaves no crease; a
    15 N press creases. (Before the press contact of sim/builder._add_press_contacts an 8 N
    press creased medium paper too, on the first-contact spike's 400–850 N/m; a steady 8 N puts
    about 200 N/m on the fold line, below the 270 N/m onset. With the contact's impedance rising
    from first touch, 15 N on medium paper keeps 333 N/m, above the onset but short of a crease
    (it kept 430 N/m on the last overshoot): medium paper has no CT1-5 window at ≤ 20 N.)"""
    outcome, load = _constant_press("CT1-5", f_r, "thin")
    assert (outcome == "success") is creased
    if not creased:
        assert outcome == "no_crease"
        assert load < onset_line_load(MATERIAL_PRESETS["thin"])


def test_sensitivity_scales_apply_and_bad_ones_are_refused(monkeypatch):
    from paperwrap.sim.crease import (
        CREASE_WIDTH_PER_THICKNESS,
        LOAD_TIME_CONSTANT,
        crease_constants,
    )

    monkeypatch.setenv("PAPERWRAP_CREASE_WIDTH_SCALE", "0.5")
    monkeypatch.setenv("PAPERWRAP_CREASE_TAU_SCALE", "1.5")
    width, tau = crease_constants()
    assert width == pytest.approx(0.5 * CREASE_WIDTH_PER_THICKNESS)
    assert tau == pytest.approx(1.5 * LOAD_TIME_CONSTANT)
    monkeypatch.setenv("PAPERWRAP_CREASE_TAU_SCALE", "-1")
    with pytest.raises(ValueError, match="PAPERWRAP_CREASE_TAU_SCALE"):
        crease_constants()
    monkeypatch.setenv("PAPERWRAP_CREASE_TAU_SCALE", "fast")
    with pytest.raises(ValueError, match="must be a number"):
        crease_constants()


def test_a_one_way_curl_is_springback_and_a_wave_is_a_wrinkle(pressing):
    """Past a press's uncreased fold the flap curls one way: no wrinkle. A wave is one."""
    from paperwrap.sim.paper_state import dihedral_angles

    cell = PaperCell(CellConfig(material="medium", press_edge="top"), "press")
    mon, patch = cell.monitor, cell.cm.patch
    flat = patch.flat_positions
    tri = patch.mesh.triangles[0]
    n = np.cross(flat[tri[1]] - flat[tri[0]], flat[tri[2]] - flat[tri[0]])
    n /= np.linalg.norm(n)
    uv = patch.mesh.uv
    # flat = p0 + u·û + v·v̂ exactly (the rest layout is a plane laid out by arc length)
    A = np.column_stack([np.ones(len(uv)), uv])
    p0, u_hat, v_hat = np.linalg.lstsq(A, flat, rcond=None)[0]
    u, v = uv[:, :1], uv[:, 1:]
    R = 0.03  # a one-way curl of 3 cm radius
    curl = p0 + u * u_hat + R * np.sin(v / R) * v_hat + R * (1 - np.cos(v / R)) * n
    wave = flat + 0.01 * np.sin(2 * np.pi * v / 0.06) * n
    e, f = mon.edges[mon.wrinkle_edges], mon.flaps[mon.wrinkle_edges]
    plain = float(np.degrees(np.sqrt(np.nanmean(dihedral_angles(curl, e, f) ** 2))))
    assert plain > 12.0  # the plain RMS would call the curl a wrinkle
    assert mon._dihedral_rms(curl) < 0.1 * plain
    wave_plain = float(np.degrees(np.sqrt(np.nanmean(dihedral_angles(wave, e, f) ** 2))))
    assert mon._dihedral_rms(wave) > 0.5 * wave_plain > 6.0


def test_a_chained_sheet_is_kept_per_crease_model(monkeypatch):
    """A sheet chained under one crease model must not be reused under the other."""
    from paperwrap.sim import chain
    from paperwrap.sim.scripted import ScriptedParams

    cfg = CellConfig(material="medium")
    monkeypatch.delenv("PAPERWRAP_CREASE", raising=False)
    default = chain._key(cfg, "press", ScriptedParams(), 0)
    monkeypatch.setenv("PAPERWRAP_CREASE", "pressing")
    assert chain._key(cfg, "press", ScriptedParams(), 0) == default  # pressing is the default
    monkeypatch.setenv("PAPERWRAP_CREASE", "geometric")
    assert chain._key(cfg, "press", ScriptedParams(), 0) != default
    monkeypatch.setenv("PAPERWRAP_CREASE", "pressing")
    monkeypatch.setenv("PAPERWRAP_CREASE_WIDTH_SCALE", "1.5")
    assert chain._key(cfg, "press", ScriptedParams(), 0) != default


@pytest.mark.parametrize(
    ("subtask", "f_r", "material"),
    [("CT1-5", 6.0, "medium"), ("CT1-2", 8.0, "medium"), ("CT1-2", 8.0, "thin")],
)
def test_the_compiled_line_load_gate_and_waviness_reproduce_the_reference(
    pressing, monkeypatch, subtask, f_r, material
):
    """PAPERWRAP_CONTROL=python runs the numpy reference of sim/sheet_kernels' ports (the
    line load, the gate, the set and the waviness; the top-edge press at 8 N sets hinges, on
    thin paper where MuJoCo's own plastic update does not start)."""
    from paperwrap.envs import PaperWrapEnv

    runs = {}
    for path in ("python", "compiled"):
        monkeypatch.setenv("PAPERWRAP_CONTROL", path)
        env = PaperWrapEnv(subtask=subtask, material=material, config={"variation": {"scale": 0}})
        env.reset(seed=1000)
        a = np.zeros(env.action_space.shape, dtype=np.float32)
        a[12] = 2.0 * f_r / env.cfg.f_max - 1.0
        loads = []
        for _ in range(30):
            *_, term, trunc, _info = env.step(a)
            loads.append(env.cell.monitor.line_load)
            if term or trunc:
                break
        mon = env.cell.monitor
        x = env.cell.data.flexvert_xpos
        runs[path] = (np.array(loads), env.cell.data.plastic.copy(), mon._dihedral_rms(x))
        env.close()
    (lp, pp, wp), (lc, pc, wc) = runs["python"], runs["compiled"]
    assert lp.max() > 100.0  # the press does load its fold line
    np.testing.assert_allclose(lc, lp, rtol=1e-8, atol=1e-6)
    np.testing.assert_allclose(pc, pp, rtol=1e-8, atol=1e-6)
    assert wc == pytest.approx(wp, rel=1e-8, abs=1e-9)


@pytest.mark.parametrize(
    ("material", "f_r", "outcome"),
    [("medium", 6.0, "success"), ("thick", 6.0, "no_crease"), ("thick", 11.0, "no_crease"),
     ("thick", 15.0, "success")],
)  # fmt: skip
def test_thick_paper_needs_more_force_to_crease_the_bottom_edge(pressing, material, f_r, outcome):
    """CT1-1 (physics alone, middle gains): 6 N creases medium paper; thick paper keeps no
    crease at 6 or 11 N (its onset is 682 N/m, 13.6 N on the 20 mm pad) and creases at 15 N.
    The order the paper's Table II reports (the learned forces grow with thickness)."""
    got, load = _constant_press("CT1-1", f_r, material)
    assert got == outcome
    onset = onset_line_load(MATERIAL_PRESETS[material])
    assert bool(load > onset) is (outcome == "success")


@pytest.mark.parametrize(("f_r", "outcome"), [(0.0, "no_crease"), (4.0, "success")])
def test_bottom_edge_press_creases_only_when_pressed(pressing, f_r, outcome):
    """CT1-1 on medium paper (physics alone): the stroke runs low enough that the fingertips
    load the fold line, and the held end slides up the face, so a touch leaves no crease and
    a 4 N press creases without tearing (before: 0 N/m on the fold line, tears from 4 N).
    With the force loop's integral bounded and reset (issue 24), 2 and 3 N hold about half
    their target on the loose arc and leave no crease."""
    got, load = _constant_press("CT1-1", f_r)
    assert got == outcome
    onset = onset_line_load(MATERIAL_PRESETS["medium"])
    assert bool(load > onset) is (f_r > 0)


@pytest.mark.parametrize(("subtask", "material"), [("CT1-1", "medium"), ("CT1-2", "thin")])
def test_pressing_too_hard_cracks_the_fold_line(pressing, subtask, material):
    """Past the full-crease load the crease zone's section is at its plastic moment at the
    tensile strength: a press that loads the fold line beyond it tears there (sim/crease.py)."""
    from paperwrap.envs import PaperWrapEnv
    from paperwrap.sim.crease import crack_line_load

    env = PaperWrapEnv(subtask=subtask, material=material, config={"variation": {"scale": 0}})
    env.reset(seed=1000)
    a = np.zeros(env.action_space.shape, dtype=np.float32)
    a[12] = 2.0 * 15.0 / env.cfg.f_max - 1.0
    info = {}
    for _ in range(env.cfg.max_steps):
        *_, term, trunc, info = env.step(a)
        if term or trunc:
            break
    mon = env.cell.monitor
    env.close()
    assert info["outcome"] == "tear" and mon.cracked and not info["force_stop"]
    assert mon.crease_load_max.max() > crack_line_load(MATERIAL_PRESETS[material])


@pytest.mark.parametrize("edge", ["bottom", "top"])
def test_press_geometry_is_unchanged_under_the_geometric_model(monkeypatch, edge):
    """The geometric model keeps the committed cell: the 12 mm stroke and the fixed (bottom)
    or free (top) end. Under pressing both fingertips load the fold line and the end slides on
    its rail: on the top edge the flap's taped free edge."""
    from types import SimpleNamespace

    from paperwrap.config import CellConfig
    from paperwrap.sim.builder import _hold_rail, fingertip_offset, press_crease_zone
    from paperwrap.sim.scene import press_frame
    from paperwrap.sim.scripted import PRESS_EDGE_OFFSET, press_edge_offset

    cfg = CellConfig(press_edge=edge)
    cell = SimpleNamespace(cfg=cfg, kind="press")
    monkeypatch.setenv("PAPERWRAP_CREASE", "geometric")
    assert press_edge_offset(cell) == PRESS_EDGE_OFFSET
    assert _hold_rail(cfg, "press") is None
    assert press_frame(cfg).hold_end is (edge == "bottom")
    monkeypatch.setenv("PAPERWRAP_CREASE", "pressing")
    assert press_edge_offset(cell) < PRESS_EDGE_OFFSET - 0.004
    assert _hold_rail(cfg, "press") is not None
    assert press_frame(cfg).hold_end
    if edge == "top":  # the tool points straight down: its fingertips ride c ± tip offset
        c, tip, zone = press_edge_offset(cell), fingertip_offset(), press_crease_zone(cfg)
        assert c - tip > 0.0 and c + tip < zone


@pytest.mark.parametrize(
    ("material", "f_r", "outcome"),
    [("medium", 0.0, "no_crease"), ("medium", 8.0, "success"), ("thin", 8.0, "success")],
)
def test_top_edge_press_creases_only_when_pressed(pressing, material, f_r, outcome):
    """CT1-2 (physics alone): with the flap's free edge taped and both fingertips in the crease
    zone, a touch leaves no crease and an 8 N press creases. Before, the stroke dragged the
    loose flap round (the fold line 16-33 mm off the corner by the stroke's middle) and 8 N
    read no crease; thin paper read no crease at any force until the crease's set (its hinges,
    bent 20-37°, never reach the mesh's 39° yield)."""
    got, load = _constant_press("CT1-2", f_r, material)
    assert got == outcome
    assert bool(load > onset_line_load(MATERIAL_PRESETS[material])) is (f_r > 0)


def _two_triangle_hinge(mat, pts):
    import mujoco

    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.gravity = [0, 0, 0]
    names = []
    for i, p in enumerate(pts):
        body = spec.worldbody.add_body(name=f"v{i}", pos=list(p))
        if i == 3:  # the one free vertex
            for axis in np.eye(3):
                body.add_joint(type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis.tolist(), damping=0.05)
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.001, 0, 0], mass=0.01,
                          contype=0, conaffinity=0)  # fmt: skip
        names.append(f"v{i}")
    flex = spec.add_flex()
    flex.dim, flex.radius, flex.vertbody, flex.vert = 2, 0.0005, names, [0.0] * 12
    flex.elem = [0, 1, 3, 1, 0, 2]
    flex.young, flex.poisson, flex.thickness = mat.young, mat.poisson, mat.thickness
    flex.elastic2d = 1
    flex.stressyield = [0.0, 1e6]  # out of reach: the state set below is all there is
    flex.contype = flex.conaffinity = 0
    return spec.compile()


@pytest.mark.parametrize("material", PAPERS)
def test_the_set_writes_mujocos_plastic_state_for_the_bend_it_keeps(material):
    """A hinge whose plastic bend state is k tan θ (crease.hinge_bend_stiffness) rests at θ,
    with triangles of unequal height and a skewed apex (the sheet's diagonals)."""
    import math

    import mujoco

    from paperwrap.sim.crease import hinge_bend_stiffness

    mat = MATERIAL_PRESETS[material]
    pts = [(0, 0, 0), (0.04, 0, 0), (0.01, -0.008, 0), (0.03, 0.005, 0)]
    model = _two_triangle_hinge(mat, pts)
    data = mujoco.MjData(model)
    edges = model.flex_edge.reshape(-1, 2)
    flaps = model.flex_edgeflap.reshape(-1, 2)
    hinge = int(np.flatnonzero((flaps >= 0).all(axis=1))[0])
    uv = np.array(pts)[:, :2]
    k = hinge_bend_stiffness(mat, uv, edges[[hinge]], flaps[[hinge]])[0]
    keep = math.radians(30.0)
    data.plastic[hinge] = k * math.tan(keep)
    for _ in range(30000):
        mujoco.mj_step(model, data)
    from paperwrap.sim.paper_state import dihedral_angles

    bend = dihedral_angles(data.flexvert_xpos, edges[[hinge]], flaps[[hinge]])[0]
    assert math.degrees(bend) == pytest.approx(30.0, abs=0.1)


@pytest.mark.parametrize(("subtask", "f_r"), [("CT1-5", 15.0), ("CT1-2", 4.0), ("CT1-2", 11.0)])
def test_press_contact_tracks_force_without_a_first_contact_spike(pressing, subtask, f_r):
    """Issue 24 item 3 on medium paper (one run, variation off, middle gains, the premise
    sweep's reading): the time-averaged force after the first 0.3 s of contact within 30 % of
    f_r, the largest force in those 0.3 s at most 1.5 f_r + 3 N, and no stop on the force
    limit. Before the press contact (sim/builder._add_press_contacts) the tool was kicked off
    the face every 3–4 physics steps: CT1-5 at 15 N stopped on the force limit (23.0 N peak,
    17.4 N mean) and CT1-2 at 4 N stopped too (5.7 N mean). With a constant contact impedance
    the top-edge press still chattered at the margin's edge and CT1-2 at 11 N stopped on the
    limit mid-slide (11.8 N mean, 56 N contact peaks); the impedance now rises from first touch."""
    from paperwrap.experiments.sweep import PREMISE_GAIN, _episode

    level = 2.0 * f_r / 25.0 - 1.0
    g = PREMISE_GAIN
    got = _episode((subtask, "medium", level, 0.0, 1000, False, g, g, 0.0))
    assert not got["short"]
    assert abs(got["force_mean"] - f_r) <= 0.3 * f_r
    assert got["force_peak"] <= 1.5 * f_r + 3.0
    assert not got["force_stop"]


@pytest.mark.parametrize(("opening", "creased"), [(0.0, True), (0.003, False)])
def test_a_force_grip_pinch_squeezes_with_its_setting_and_an_open_one_leaves_no_crease(
    pressing, opening, creased
):
    """CT2-1 on medium paper, the scripted pinch: shut, the Hand-E's force setting squeezes
    the fold line (the pads meet through the sheet, sim/builder._add_pinch_squeeze) and
    creases it; held 3 mm open per finger, the gripper is too far from the paper to crease."""
    from paperwrap.sim.scripted import ScriptedParams, run_scripted

    grip = 20.0
    cfg = CellConfig(material="medium", robot={"grip_force": grip})
    cell = PaperCell(cfg, "pinch")
    loads = []
    run_scripted(
        cell,
        ScriptedParams(pinch_opening=opening),
        on_policy_step=lambda c, _r: loads.append(c.monitor.line_load),
        seed=1000,
    )
    formed, _ = cell.monitor.crease_formed(cell.data)
    assert formed is creased and not cell.torn
    squeezed = np.array(loads)[np.array(loads) > 0]
    if creased:
        # The squeeze is the grip force over the pads' 20 mm, within 25 %.
        assert abs(np.median(squeezed) - grip / 0.020) <= 0.25 * grip / 0.020
    else:
        assert squeezed.size == 0 or squeezed.max() < 0.2 * grip / 0.020
    cell.close()


def test_material_scales_move_the_reads_and_do_not_compound():
    from paperwrap.config import CellConfig
    from paperwrap.sim import PaperCell
    from paperwrap.sim.crease import crack_line_load

    cell = PaperCell(CellConfig(), "press")
    try:
        mon = cell.monitor
        tear, k, mat = mon.tear_threshold, mon._bend_k.copy(), mon.mat
        for _ in range(2):  # twice: from the nominal paper each time
            mon.set_material_scales(young=1.1, strength=0.9, thickness=1.05)
        assert mon.tear_threshold == pytest.approx(tear * 0.9 * 1.05)
        np.testing.assert_allclose(mon._bend_k, k * 1.1 * 1.05**3, rtol=1e-12)
        assert mon.mat.young == pytest.approx(mat.young * 1.1)
        assert mon.crack_load == pytest.approx(crack_line_load(mat) * 0.9 * 1.05)
        assert mon._set_constants[0] == pytest.approx(onset_line_load(mat) * 1.1 * 1.05)
        mon.set_material_scales()
        assert mon.tear_threshold == pytest.approx(tear) and mon.mat.young == mat.young
        for bad in (0.0, float("nan"), 3.0):
            with pytest.raises(ValueError, match=r"outside 0\.5-2"):
                mon.set_material_scales(young=bad)
    finally:
        cell.close()
