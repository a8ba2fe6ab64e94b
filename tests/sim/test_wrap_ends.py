"""The ends on the whole sheet (sim/wrap_run.py, the ends' mesh): the vertical-edge presses'
scene frame sits on the plan's edge, the region reads the edge as its fold line, the tuck starts
behind the standing wing; what is not built yet says so."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from paperwrap.config import CellConfig
from paperwrap.config.cell import yaw_rotation
from paperwrap.sim.cell import PaperCell
from paperwrap.sim.scene import press_frame
from paperwrap.sim.scripted import _press_geometry, _tuck_path, press_edge_offset, start_pose
from paperwrap.sim.wrap_run import region_spec, subtask_region, working_config
from paperwrap.sim.wrap_sheet import WrapSheet
from paperwrap.task import make_plan


@pytest.fixture(scope="module")
def cfg() -> CellConfig:
    return CellConfig()


@pytest.fixture(scope="module")
def ends(cfg: CellConfig) -> WrapSheet:
    return WrapSheet.for_cell(cfg, ends=True)


@pytest.mark.parametrize("sid", ["CT1-5", "CT1-6", "CT1-7", "CT1-8"])
def test_the_scene_frame_of_an_end_press_sits_on_the_plans_edge(cfg: CellConfig, sid: str):
    sub = make_plan(cfg).by_id(sid)
    wcfg = working_config(cfg, sub)
    frame = press_frame(wcfg)
    assert wcfg.presented == "end" and frame.edge == "vertical"
    R = yaw_rotation(cfg.box.yaw + sub.turntable_yaw)
    edge_world = cfg.box.centre + sub.edge @ R.T  # the plan's edge, box frame → world
    mid = edge_world.mean(axis=0)
    assert np.allclose(wcfg.scene_box.to_world(frame.origin), mid, atol=1e-12)
    # The pressed face B is the worked end face: its outward normal along the box's ±x.
    sign = -1.0 if sub.side == "-x end" else 1.0
    n_world = wcfg.scene_box.rotation @ frame.normal
    assert np.allclose(n_world, R @ np.array([sign, 0.0, 0.0]), atol=1e-12)


def test_an_end_needs_the_ends_mesh_and_unbuilt_ends_say_so(cfg: CellConfig, ends) -> None:
    plan = make_plan(cfg)
    with pytest.raises(ValueError, match="ends' mesh"):
        region_spec(WrapSheet.for_cell(cfg), plan.by_id("CT1-6"))
    for sid in ("CT2-1", "FT-3"):
        with pytest.raises(NotImplementedError, match="vertical-edge presses"):
            region_spec(ends, plan.by_id(sid))


def _wing_standing(sheet: WrapSheet) -> np.ndarray:
    """The flat layout with the +y long flap turned straight up about its bottom edge line: the
    wings beyond the box's ends stand in the side face's plane, as the long sides leave them."""
    flat = sheet.flat_box()
    v_bottom = sheet.size[1] - sheet.flap
    y0 = v_bottom - sheet.size[1] / 2 + sheet.radius
    out = flat.copy()
    up = sheet.mesh.uv[:, 1] > v_bottom + 1e-9
    out[up, 1] = y0 + sheet.radius
    out[up, 2] = flat[up, 1] - y0 + sheet.radius
    return out


def test_ct1_6_reads_its_vertical_edge_and_the_tuck_starts_behind_the_wing(cfg, ends) -> None:
    sub = make_plan(cfg).by_id("CT1-6")
    state = ends.initial_state().with_update(positions=_wing_standing(ends))
    region, patch = subtask_region(cfg, ends, state, sub)
    spec = region.spec
    (u0, v0), (u1, v1) = spec.fold_line
    assert math.isclose(u0, ends.end) and math.isclose(u1, ends.end)  # the vertical edge's line
    assert math.isclose(v1 - v0, ends.box_size[2])
    assert patch.tuck and patch.self_collide
    cell = PaperCell(working_config(cfg, sub), sub.kind, patch=patch)
    try:
        cell.reset(sheet=region.start_sheet(cell, state))
        # The standing wing continues the side face: no fold about the vertical edge yet.
        assert abs(math.degrees(cell.monitor.fold_angle(cell.data.flexvert_xpos))) < 5.0
        assert not cell.monitor.crease_formed(cell.data)[0]
        frame = press_frame(cell.cfg)
        start = frame.to_canonical(cell.cfg.scene_box.to_local(start_pose(cell)[:3, 3]))
        assert start[1] < 0.0 < start[2]  # behind face A's plane, off face B: behind the wing
        pts, duration = _tuck_path(cell)
        _frame, x0, _x1, z_face, _z_start = _press_geometry(cell)
        assert np.allclose(pts[-1][1], [x0, press_edge_offset(cell), z_face + 0.003])
        assert pts[-1][0] == duration and all(b[0] >= a[0] for a, b in itertools.pairwise(pts))
    finally:
        cell.close()


def test_the_patch_scene_refuses_the_mirrored_vertical_edge() -> None:
    from paperwrap.sim.scene import patch_geometry

    cfg = CellConfig(presented="end", press_edge="vertical", press_end="+x")
    with pytest.raises(ValueError, match="press_end '-x'"):
        patch_geometry(cfg, "press")
