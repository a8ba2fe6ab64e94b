"""The whole sheet (sim/wrap_sheet.py) and its regions (sim/wrap_region.py): mesh lines on the
box edges, exact state round trips through a region, clear errors for a short sheet and for a
state of another mesh."""

from __future__ import annotations

import itertools
import math

import mujoco
import numpy as np
import pytest

from paperwrap.config import CellConfig
from paperwrap.sim.cell import PaperCell
from paperwrap.sim.mesh import grid_mesh
from paperwrap.sim.wrap_region import RegionScene
from paperwrap.sim.wrap_run import region_spec, working_config
from paperwrap.sim.wrap_sheet import WrapSheet, box_edge_lines, corner_creases
from paperwrap.task import make_plan
from paperwrap.task.plan import PlanError


@pytest.fixture(scope="module")
def cfg() -> CellConfig:
    return CellConfig()


@pytest.fixture(scope="module")
def sheet(cfg: CellConfig) -> WrapSheet:
    return WrapSheet.for_cell(cfg)


def test_every_projected_box_edge_is_a_line_of_mesh_edges(sheet: WrapSheet) -> None:
    mesh = sheet.mesh
    lines = box_edge_lines(sheet.box_size, sheet.size)
    assert len(lines) == 12
    for name, (axis, value, lo, hi) in lines.items():
        along = mesh.v if axis == "u" else mesh.u
        across = mesh.u if axis == "u" else mesh.v
        k = np.flatnonzero(np.abs(across - value) < 1e-12)
        assert len(k) == 1, f"{name}: no node line at {axis} = {value}"
        nodes = np.flatnonzero((along >= lo - 1e-12) & (along <= hi + 1e-12))
        assert abs(along[nodes[0]] - lo) < 1e-12 and abs(along[nodes[-1]] - hi) < 1e-12, name
        for a, b in itertools.pairwise(nodes):
            i, j = (
                (k[0] * mesh.nv + a, k[0] * mesh.nv + b)
                if axis == "u"
                else (a * mesh.nv + k[0], b * mesh.nv + k[0])
            )
            assert (min(i, j), max(i, j)) in sheet.edge_index, f"{name}: no mesh edge {i}-{j}"
    # Refined across the lines, coarse elsewhere: the sheet costs a few patches, not a fine grid.
    assert np.diff(mesh.v).min() >= 0.5 * 0.008 and np.diff(mesh.v).max() > 0.02
    assert sheet.nvert < 1000


def test_each_corner_crease_is_a_line_of_mesh_edges(cfg: CellConfig) -> None:
    """The ends fold along 45° lines from the box corners: the ends' mesh carries them."""
    sheet = WrapSheet.for_cell(cfg, ends=True)
    mesh = sheet.mesh
    creases = corner_creases(sheet.box_size, sheet.size)
    assert len(creases) == 12
    _L, W, H = sheet.box_size
    a = min(sheet.end, H, W / 2)
    for name, ((u0, v0), (u1, v1)) in creases.items():
        assert math.isclose(abs(u1 - u0), a) and math.isclose(abs(v1 - v0), a), name
        on = np.flatnonzero(
            np.abs((mesh.uv[:, 0] - u0) * (v1 - v0) - (mesh.uv[:, 1] - v0) * (u1 - u0)) < 1e-12
        )
        t = ((mesh.uv[on, 0] - u0) * (u1 - u0) + (mesh.uv[on, 1] - v0) * (v1 - v0)) / a**2 / 2
        chain = on[np.argsort(t)][(np.sort(t) > -1e-9) & (np.sort(t) < 1 + 1e-9)]
        assert len(chain) >= 6, f"{name}: {len(chain)} nodes on the crease"
        assert np.allclose(mesh.uv[chain[[0, -1]]], [(u0, v0), (u1, v1)]), name
        for i, j in itertools.pairwise(chain):
            assert (min(i, j), max(i, j)) in sheet.edge_index, f"{name}: no mesh edge {i}-{j}"
    # The box edges stay node lines, and the mesh stays a few patches' cost.
    for axis, value, _lo, _hi in box_edge_lines(sheet.box_size, sheet.size).values():
        assert np.min(np.abs((mesh.u if axis == "u" else mesh.v) - value)) < 1e-12
    assert sheet.nvert < 1200
    # The long sides' mesh has no such lines: its diagonals alternate there.
    plain = WrapSheet.for_cell(cfg)
    assert plain.digest != sheet.digest and not plain.ends


def test_a_crease_across_unequal_spacing_is_refused() -> None:
    u = np.array([0.0, 0.01, 0.02])
    with pytest.raises(ValueError, match="spacing must be equal"):
        grid_mesh(u, np.array([0.0, 0.01, 0.03]), diagonal_lines=(((0.0, 0.0), (0.02, 0.02)),))
    # Two creases crossing inside a cell cannot both be mesh lines (an odd count of cells).
    w = np.array([0.0, 0.01, 0.02, 0.03])
    with pytest.raises(ValueError, match="crosses another"):
        grid_mesh(w, w, diagonal_lines=(((0.0, 0.0), (0.03, 0.03)), ((0.03, 0.0), (0.0, 0.03))))
    # Equal spacing passes, and the cells on the line take its diagonal whatever the pattern.
    m = grid_mesh(u, u, diagonal_lines=(((0.02, 0.0), (0.0, 0.02)),))
    edges = {tuple(sorted(e)) for t in m.triangles for e in itertools.pairwise([*t, t[0]])}
    assert (m.index(0, 2), m.index(1, 1)) in {(min(p), max(p)) for p in edges}
    assert (min(m.index(1, 1), m.index(2, 0)), max(m.index(1, 1), m.index(2, 0))) in edges


def test_vertices_under_the_box_are_clamped(sheet: WrapSheet) -> None:
    p = sheet.mesh.uv - 0.5 * np.asarray(sheet.size)  # the footprint in (u, v), edges included
    L, W, _H = sheet.box_size
    inside = (np.abs(p[:, 0]) <= L / 2 + 1e-9) & (np.abs(p[:, 1]) <= W / 2 + 1e-9)
    assert np.array_equal(inside, sheet.clamped)


@pytest.mark.parametrize(("size", "short"), [((0.30, 0.59), "sheet x"), ((0.40, 0.50), "sheet y")])
def test_a_sheet_too_small_for_the_box_names_the_short_dimension(
    cfg: CellConfig, size: tuple[float, float], short: str
) -> None:
    with pytest.raises(PlanError, match=short) as exc:
        WrapSheet.for_cell(cfg, size=size)
    other = {"sheet x", "sheet y"} - {short}
    assert other.pop() not in str(exc.value)
    assert "Minimum sheet size" in str(exc.value)


def _load(cell: PaperCell, positions: np.ndarray, plastic: np.ndarray) -> None:
    """Put a sheet into the cell's state as `PaperCell.reset` does, without the settle."""
    patch = cell.cm.patch
    for i in cell.cm.free_vert:
        cell.data.qpos[cell.cm.vert_qpos[i]] = positions[i] - patch.flat_positions[i]
    adr = int(cell.model.flex_plasticadr[0])
    cell.data.plastic[adr : adr + len(plastic)] = plastic
    mujoco.mj_forward(cell.model, cell.data)


@pytest.mark.parametrize("sid", ["FT-1", "FT-2"])
def test_state_round_trips_through_a_region_exactly(
    cfg: CellConfig, sheet: WrapSheet, sid: str
) -> None:
    plan = make_plan(cfg)
    sub = plan.by_id(sid)
    rng = np.random.default_rng(3)
    state = sheet.initial_state()
    # A sheet something has happened to: free vertices off the table, plastic bends everywhere.
    pos = state.positions.copy()
    pos[~sheet.clamped, 2] += rng.uniform(0.0, 0.01, (~sheet.clamped).sum())
    state = state.with_update(positions=pos, edge_plastic=rng.normal(0, 1, len(sheet.edges)))
    region = RegionScene(sheet, region_spec(sheet, sub))
    yaw = cfg.box.yaw + sub.turntable_yaw
    patch = region.patch(state, cfg.box.centre, yaw)
    cell = PaperCell(working_config(cfg, sub), sub.kind, patch=patch)
    start = region.start_sheet(cell, state)
    _load(cell, start.positions, start.plastic)
    back = region.write_back(state, cell, cfg.box.centre, yaw, sid)
    np.testing.assert_allclose(back.positions, state.positions, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(back.edge_plastic, state.edge_plastic)
    # Now the scene moves its free vertices and bends its hinges: exactly that comes back.
    free = ~patch.pinned & ~patch.held
    moved = start.positions.copy()
    moved[free] += rng.normal(0, 1e-3, (free.sum(), 3))
    bent = rng.normal(0, 1, len(start.plastic))
    _load(cell, moved, bent)
    back = region.write_back(state, cell, cfg.box.centre, yaw, sid)
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    expect = (moved - cfg.box.centre) @ R
    np.testing.assert_allclose(back.positions[region.verts[free]], expect[free], atol=1e-12)
    untouched = np.ones(sheet.nvert, dtype=bool)
    untouched[region.verts[free]] = False
    assert untouched.sum() > 100
    np.testing.assert_array_equal(back.positions[untouched], state.positions[untouched])
    m = cell.model
    e = m.flex_edge.reshape(-1, 2)[: m.flex_edgenum[0]]
    flaps = m.flex_edgeflap.reshape(-1, 2)[: m.flex_edgenum[0]]
    hinge = (flaps >= 0).all(axis=1)
    g = np.sort(region.verts[e], axis=1)
    idx = np.array([sheet.edge_index[(int(a), int(b))] for a, b in g])
    np.testing.assert_array_equal(back.edge_plastic[idx[hinge]], bent[hinge])
    others = np.ones(len(sheet.edges), dtype=bool)
    others[idx[hinge]] = False
    np.testing.assert_array_equal(back.edge_plastic[others], state.edge_plastic[others])
    assert back.history == (sid,)
    cell.close()


def test_a_state_from_another_mesh_is_refused(cfg: CellConfig, sheet: WrapSheet) -> None:
    other = WrapSheet.for_cell(cfg, size=(0.42, 0.60))
    foreign = other.initial_state()
    sub = make_plan(cfg).by_id("FT-1")
    region = RegionScene(sheet, region_spec(sheet, sub))
    with pytest.raises(ValueError, match="does not belong to this sheet"):
        region.patch(foreign, cfg.box.centre, 0.0)
    with pytest.raises(ValueError, match="does not belong to this sheet"):
        sheet.world_positions(foreign, cfg.box.centre, 0.0)
    # A scene of another region does not map back into this one.
    far = RegionScene(sheet, region_spec(sheet, make_plan(cfg).by_id("FT-2")))
    own = sheet.initial_state()
    cell = PaperCell(cfg, "fold", patch=far.patch(own, cfg.box.centre, math.pi))
    with pytest.raises(ValueError, match="not this region"):
        region.write_back(own, cell, cfg.box.centre, 0.0, "FT-1")
    cell.close()


def test_the_sheet_round_the_footprint_lies_a_collision_radius_off_the_box(
    sheet: WrapSheet,
) -> None:
    """The edge rows and the sheet beyond them lie ``radius`` further out than their (u, v);
    inside the footprint the layout is the (u, v) one."""
    flat = sheet.flat_box()
    sx, sy = sheet.size
    L, W, _ = sheet.box_size
    uv = sheet.mesh.uv
    r = sheet.radius
    plain = np.c_[uv[:, 0] - sx / 2, uv[:, 1] - sy / 2]
    inside = (np.abs(plain[:, 0]) < L / 2 - 1e-9) & (np.abs(plain[:, 1]) < W / 2 - 1e-9)
    np.testing.assert_allclose(flat[inside, :2], plain[inside], atol=1e-15)
    on_edge = np.abs(np.abs(plain[:, 1]) - W / 2) < 1e-9
    np.testing.assert_allclose(np.abs(flat[on_edge, 1]), W / 2 + r, atol=1e-15)
    outside = np.abs(plain[:, 0]) > L / 2 + 1e-9
    np.testing.assert_allclose(np.abs(flat[outside, 0]), np.abs(plain[outside, 0]) + r, atol=1e-15)
    np.testing.assert_allclose(flat[:, 2], r)


@pytest.mark.parametrize("sid", ["FT-1", "FT-2"])
def test_the_box_does_not_push_the_flat_sheet_about(cfg: CellConfig, sheet: WrapSheet, sid: str):
    """At rest on the table, the box pushes no free vertex about (laid on the footprint's edge,
    the triangles of the edge row carried box contacts of 2.5e16 N and their free vertices
    sank 0.4 mm into the table within 3 steps), and the paper reads no tension: the monitor's
    rest shape is the flex's (read against (u, v), the rows laid off the box read 33 kN/m)."""
    from paperwrap.sim.contacts import contact_forces

    plan = make_plan(cfg)
    sub = plan.by_id(sid)
    region = RegionScene(sheet, region_spec(sheet, sub))
    state = sheet.initial_state()
    patch = region.patch(state, cfg.box.centre, cfg.box.yaw + sub.turntable_yaw)
    cell = PaperCell(working_config(cfg, sub), sub.kind, patch=patch)
    try:
        cell.reset(seed=0, sheet=region.start_sheet(cell, state))
        x0 = cell.data.flexvert_xpos.copy()
        for _ in range(20):
            cell.step(1)
        m, d = cell.model, cell.data
        free = ~patch.pinned & ~patch.held
        assert np.linalg.norm(d.flexvert_xpos - x0, axis=1)[free].max() < 5e-5
        cf = contact_forces(m, d)
        adr, n = int(m.flex_elemadr[0]), int(m.flex_elemnum[0])
        tri = m.flex_elem[3 * adr : 3 * (adr + n)].reshape(-1, 3)
        box = m.geom("box").id
        on_box = (cf.geom == box).any(axis=1)
        elem = cf.elem.max(axis=1)
        free_tri = ~patch.pinned[tri[elem]].all(axis=1)
        # Contacts just touching the edge row (distance 0) read up to 2 kN on its pinned
        # vertices' zero mass and move nothing; the laid-on-the-edge ones read 2.5e16 N.
        assert cf.normal[on_box & free_tri].max(initial=0.0) < 1e6
        assert not cell.monitor.torn
        assert cell.monitor.read(d).peak_tension < 50.0  # N/m; the tear reads 2987
    finally:
        cell.close()


def test_a_fold_over_a_layer_ends_on_its_radius_one_layer_higher(cfg: CellConfig) -> None:
    """The second long fold lays its edge on the first flap: the arc ends 2 paper radii higher
    on the same radius about the top edge (lifted 1 mm straight up, the taut flap tore at the
    box's corner), and the lay-down ends one layer higher."""
    from types import SimpleNamespace

    from paperwrap.sim.scripted import ScriptedParams, _fold_path

    sub = make_plan(cfg).by_id("FT-2")
    wcfg = working_config(cfg, sub)
    _L, W, H = wcfg.scene_box.size
    r = wcfg.physics.paper_radius
    prm = ScriptedParams()
    paths = [
        _fold_path(SimpleNamespace(cfg=wcfg, kind="fold", layers_under=n), prm)[0] for n in (0, 1)
    ]
    from paperwrap.config.hardware import GRASP_HANG

    # The arc's centre: the TCP over the top edge, the grasped edge hanging under it.
    centre = np.array([0.0, -W / 2, H + GRASP_HANG + 2 * r])
    for a, b in zip(paths[0][2:-1], paths[1][2:-1], strict=True):
        # Every arc point keeps its distance from the top edge (in y, z).
        ra, rb = (np.linalg.norm((p[1] - centre)[1:]) for p in (a, b))
        assert rb == pytest.approx(ra, rel=1e-12)
    arc_end0, arc_end1 = paths[0][-2][1], paths[1][-2][1]
    assert arc_end1[2] - arc_end0[2] == pytest.approx(2 * r, rel=1e-9)
    laid0, laid1 = paths[0][-1][1], paths[1][-1][1]
    assert laid1[2] - laid0[2] == pytest.approx(4 * r, rel=1e-9)  # the arc's 2r and the layer's


@pytest.fixture(scope="module")
def after_ft1(cfg: CellConfig, sheet: WrapSheet):
    from paperwrap.sim.wrap_run import run_subtask

    state, rec = run_subtask(cfg, sheet, sheet.initial_state(), make_plan(cfg).by_id("FT-1"))
    return state, rec


def test_the_fold_tapes_its_edge_where_it_lays_it_and_later_scenes_hold_it(
    cfg: CellConfig, sheet: WrapSheet, after_ft1
) -> None:
    state, rec = after_ft1
    assert rec.outcome == "fold held"
    grasp = int(np.argmin(np.linalg.norm(sheet.mesh.uv - [sheet.size[0] / 2, 0.0], axis=1)))
    assert np.flatnonzero(state.taped).tolist() == [grasp]
    _L, W, H = sheet.box_size
    r = sheet.radius
    p = state.positions[grasp]
    assert abs(p[1]) < W / 2 and -r < p[2] - (H + r) < 2 * r  # on the top face, after release
    plan = make_plan(cfg)
    for sid in ("CT1-1", "FT-2"):
        region = RegionScene(sheet, region_spec(sheet, plan.by_id(sid)))
        patch = region.patch(state, cfg.box.centre, cfg.box.yaw + plan.by_id(sid).turntable_yaw)
        k = region.local[grasp]
        assert k >= 0 and patch.held[k] and not patch.pinned[k], sid


def test_the_second_long_flap_lies_on_the_first(
    cfg: CellConfig, sheet: WrapSheet, after_ft1
) -> None:
    """FT-2 lands on FT-1's flap (self-collision; the old flap taped): not through it, not
    under it, and nothing tears."""
    from paperwrap.sim.wrap_run import run_subtask

    state, _ = after_ft1
    new, rec = run_subtask(cfg, sheet, state, make_plan(cfg).by_id("FT-2"), seed=1)
    assert rec.outcome == "fold held" and not rec.torn
    assert rec.self_collide
    assert 0.0 < rec.layer_gap_mm < 5.0  # over the first flap, within a few paper thicknesses
    assert new.taped.sum() == 2


def test_a_still_shows_the_sheet_where_the_state_puts_it(sheet: WrapSheet) -> None:
    from paperwrap.sim.wrap_view import sheet_still

    flat = sheet.initial_state()
    img = sheet_still(sheet, flat, width=160, height=120)
    assert img.shape == (120, 320, 3) and img.dtype == np.uint8
    red = (img[..., 0] > 150) & (img[..., 1] < 90) & (img[..., 2] < 90)
    assert red.mean() > 0.05  # the sheet is in the picture
    lifted = flat.positions.copy()
    lifted[~sheet.clamped, 2] += 0.05  # everything but the footprint 5 cm up
    moved = sheet_still(sheet, flat.with_update(positions=lifted), width=160, height=120)
    assert np.abs(moved.astype(int) - img.astype(int)).mean() > 5
    with pytest.raises(ValueError, match="does not belong"):
        sheet_still(sheet, flat.with_update(mesh_digest="other"))


def test_a_tape_vertex_off_the_face_is_not_taped(cfg: CellConfig, sheet: WrapSheet) -> None:
    """The fold's tape holds only what the fold laid on the face: at the start the grasped
    edge lies on the table, 5 cm under the top face, and nothing is taped."""
    sub = make_plan(cfg).by_id("FT-1")
    spec = region_spec(sheet, sub)
    region = RegionScene(sheet, spec)
    state = sheet.initial_state()
    patch = region.patch(state, cfg.box.centre, cfg.box.yaw + sub.turntable_yaw)
    assert len(patch.tape_vertices) == 1
    cell = PaperCell(working_config(cfg, sub), sub.kind, patch=patch)
    try:
        cell.reset(seed=0, sheet=region.start_sheet(cell, state))
        assert cell.apply_tape() == () and cell.taped == ()
    finally:
        cell.close()


def test_the_springback_read_runs_until_the_sheet_is_still(
    cfg: CellConfig, sheet: WrapSheet, after_ft1
) -> None:
    """A region of the whole sheet springs back for seconds: the read runs on until the angle
    is still (1.5 s over-read the top edge's retained angle by ~5°); a patch is still by 1.5 s,
    and there the read is the 1.5 s one, bit for bit."""
    state, _ = after_ft1
    sub = make_plan(cfg).by_id("CT1-2")
    region = RegionScene(sheet, region_spec(sheet, sub))
    patch = region.patch(state, cfg.box.centre, cfg.box.yaw + sub.turntable_yaw)
    cell = PaperCell(working_config(cfg, sub), sub.kind, patch=patch)
    try:
        cell.reset(seed=0, sheet=region.start_sheet(cell, state))
        mon = cell.monitor
        read = mon.retained_fold_angle(cell.data)
        early = mon.retained_fold_angle(cell.data, converge=False)
        late = mon.retained_fold_angle(cell.data, 6.0, converge=False)
        assert abs(read - late) < math.radians(0.3)
        assert early - read > math.radians(2.0)
    finally:
        cell.close()
    press = PaperCell(CellConfig(), "press")
    try:
        press.reset(seed=0)
        mon = press.monitor
        assert mon.retained_fold_angle(press.data) == mon.retained_fold_angle(
            press.data, converge=False
        )
    finally:
        press.close()


def test_a_saved_state_reads_back_and_a_corrupt_one_is_dropped(sheet: WrapSheet, tmp_path):
    from paperwrap.sim.wrap_starts import load_state, save_state

    state = sheet.initial_state()
    taped = state.taped.copy()
    taped[3] = True
    state = state.with_update(taped=taped, history=("FT-1",), torn=True)
    save_state(tmp_path / "s.npz", state)
    back = load_state(tmp_path / "s.npz", sheet)
    np.testing.assert_array_equal(back.positions, state.positions)
    np.testing.assert_array_equal(back.taped, taped)
    assert back.history == ("FT-1",) and back.torn and back.mesh_digest == sheet.digest
    (tmp_path / "bad.npz").write_bytes(b"not a state")
    assert load_state(tmp_path / "bad.npz", sheet) is None
    assert not (tmp_path / "bad.npz").exists()  # dropped, to be rebuilt


def test_a_users_saved_state_is_read_or_refused_but_never_deleted(cfg, sheet, tmp_path):
    """`--start FILE`: a state on either mesh is found; a corrupt or foreign file is named and
    left where it is (only the cache drops its entries)."""
    from paperwrap.sim.wrap_run import sheet_for_state
    from paperwrap.sim.wrap_starts import read_state, save_state

    ends = WrapSheet.for_cell(cfg, ends=True)
    save_state(tmp_path / "ends.npz", ends.initial_state())
    assert sheet_for_state(cfg, read_state(tmp_path / "ends.npz")).ends
    (tmp_path / "bad.npz").write_bytes(b"not a state")
    with pytest.raises(ValueError, match=r"bad\.npz is not a saved sheet state"):
        read_state(tmp_path / "bad.npz")
    assert (tmp_path / "bad.npz").exists()
    other = WrapSheet.for_cell(cfg, size=(sheet.size[0] + 0.02, sheet.size[1]))
    with pytest.raises(ValueError, match="neither mesh"):
        sheet_for_state(cfg, other.initial_state())


def test_a_remeshed_fold_rests_where_the_old_mesh_left_it(cfg: CellConfig, sheet, after_ft1):
    """FT-1's sheet carried onto the ends' mesh: in the next scene it lies as on the old mesh."""
    from paperwrap.sim.wrap_remesh import _rest_bend, remesh_state
    from paperwrap.sim.wrap_run import subtask_region

    state, _ = after_ft1
    ends = WrapSheet.for_cell(cfg, ends=True)
    moved, report = remesh_state(state, sheet, ends, cfg.paper)
    angle, _, _ = _rest_bend(cfg.paper, sheet, state.edge_plastic)
    length = np.linalg.norm(np.diff(sheet.mesh.uv[sheet.edges], axis=1)[:, 0], axis=1)
    assert report.new_nodes > 0 and report.dropped_bend < 0.2 * np.sum(np.abs(angle) * length)
    sub = make_plan(cfg).by_id("CT1-1")
    out = {}
    for sh, st in ((sheet, state), (ends, moved)):
        region, patch = subtask_region(cfg, sh, st, sub)
        cell = PaperCell(working_config(cfg, sub), sub.kind, patch=patch)
        try:
            cell.reset(sheet=region.start_sheet(cell, st))
            mujoco.mj_forward(cell.model, cell.data)
            x0 = cell.data.flexvert_xpos.copy()
            cell.step(100)
            x = cell.data.flexvert_xpos.copy()
        finally:
            cell.close()
        out[sh.nvert] = (patch.mesh.uv, x0, x)
    uv_a, _, xa = out[sheet.nvert]
    uv_b, x0b, xb = out[ends.nvert]
    # The remeshed sheet settles as little as the old one does (the rest bends carried) ...
    assert np.percentile(np.linalg.norm(xb - x0b, axis=1), 95) < 1e-3
    # ... and where both meshes have a node, both sheets are in the same place.
    key = {(round(u * 1e7), round(v * 1e7)): i for i, (u, v) in enumerate(uv_a)}
    pairs = [(key[k], j) for j, k in enumerate((round(u * 1e7), round(v * 1e7)) for u, v in uv_b)
             if k in key]  # fmt: skip
    ia, ib = np.array(pairs).T
    assert len(ia) > 100
    assert np.mean(np.linalg.norm(xa[ia] - xb[ib], axis=1)) < 1e-3
