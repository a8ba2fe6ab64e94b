"""Carrying a whole-sheet state onto the ends' mesh (sim/wrap_remesh.py): the shape, the rest
bends and the tape survive; what cannot be carried is refused or reported."""

from __future__ import annotations

import math

import numpy as np
import pytest

from paperwrap.config import CellConfig
from paperwrap.sim.wrap_remesh import _rest_bend, remesh_state
from paperwrap.sim.wrap_sheet import WrapSheet


@pytest.fixture(scope="module")
def cfg() -> CellConfig:
    return CellConfig()


@pytest.fixture(scope="module")
def sheets(cfg: CellConfig) -> tuple[WrapSheet, WrapSheet]:
    return WrapSheet.for_cell(cfg), WrapSheet.for_cell(cfg, ends=True)


def _folded(sheet: WrapSheet, theta: float, line_v: float) -> np.ndarray:
    """The flat layout with the sheet below ``line_v`` turned up by ``theta`` about that row."""
    flat = sheet.flat_box()
    y0 = line_v - sheet.size[1] / 2
    out = flat.copy()
    below = sheet.mesh.uv[:, 1] < line_v
    dy, dz = flat[below, 1] - y0, flat[below, 2] - flat[0, 2]
    out[below, 1] = y0 + dy * math.cos(theta) - dz * math.sin(theta)
    out[below, 2] = flat[0, 2] + dy * math.sin(theta) + dz * math.cos(theta)
    return out


def _with_bend(cfg, sheet, state, row_v: float, theta: float):
    """``state`` with every hinge along the row v = row_v resting at ``theta``."""
    uv = sheet.mesh.uv
    on = (np.abs(uv[sheet.edges[:, 0], 1] - row_v) < 1e-9) & (
        np.abs(uv[sheet.edges[:, 1], 1] - row_v) < 1e-9
    )
    _, k, inner = _rest_bend(cfg.paper, sheet, state.edge_plastic)
    plastic = state.edge_plastic.copy()
    plastic[on & inner] = k[on & inner] * math.tan(theta)
    return state.with_update(edge_plastic=plastic), on & inner


def test_remeshing_onto_the_same_mesh_changes_nothing(cfg, sheets) -> None:
    a, _ = sheets
    state, _ = _with_bend(cfg, a, a.initial_state(), a.flap, 0.7)
    state = state.with_update(positions=_folded(a, 0.7, a.flap))
    out, report = remesh_state(state, a, a, cfg.paper)
    assert np.array_equal(out.positions, state.positions)
    assert np.allclose(out.edge_plastic, state.edge_plastic, rtol=1e-12, atol=0)
    assert report.dropped_bend == 0.0 and report.new_nodes == 0


def test_new_nodes_lie_on_the_folded_sheet_and_rest_bends_follow_their_rows(cfg, sheets) -> None:
    a, b = sheets
    theta = math.radians(60.0)
    # Folded about the bottom edge (a shared row) and creased on a band row that the ends'
    # mesh shifts: 172 mm there, 171.7 mm on the ends' mesh.
    band = float(a.mesh.v[np.argmin(np.abs(a.mesh.v - 0.172))])
    state, _ = _with_bend(cfg, a, a.initial_state(), a.flap, theta)
    state, _ = _with_bend(cfg, a, state, band, 0.3)
    state = state.with_update(positions=_folded(a, theta, a.flap))
    out, report = remesh_state(state, a, b, cfg.paper)
    # The shape: every node of the new mesh where the analytic fold puts it.
    assert np.allclose(out.positions, _folded(b, theta, b.flap), atol=1e-12)
    assert report.new_nodes > 0 and report.dropped_bend < 1e-12
    angle, _, inner = _rest_bend(cfg.paper, b, out.edge_plastic)
    uv = b.mesh.uv
    shifted = float(b.mesh.v[np.argmin(np.abs(b.mesh.v - band))])
    for row_v, want in ((b.flap, theta), (shifted, 0.3)):
        assert abs(row_v - band) < 1e-3 or row_v == b.flap
        on = (np.abs(uv[b.edges[:, 0], 1] - row_v) < 1e-9) & (
            np.abs(uv[b.edges[:, 1], 1] - row_v) < 1e-9
        )
        assert np.allclose(angle[on & inner], want, atol=1e-9), row_v
    # Nothing else rests bent.
    rows = {b.flap, float(b.mesh.v[np.argmin(np.abs(b.mesh.v - band))])}
    elsewhere = ~np.isin(np.round(uv[b.edges[:, 0], 1], 9), np.round(list(rows), 9))
    assert np.abs(angle[elsewhere & inner]).max() < 1e-9


def test_a_bend_the_new_mesh_cannot_carry_is_reported(cfg, sheets) -> None:
    a, b = sheets
    # A diagonal hinge of the old mesh in a corner square: the ends' mesh has none there.
    uv = a.mesh.uv
    d = uv[a.edges[:, 1]] - uv[a.edges[:, 0]]
    mid = uv[a.edges].mean(axis=1)
    diag = np.flatnonzero(
        (np.abs(d[:, 0]) > 1e-9)
        & (np.abs(d[:, 1]) > 1e-9)
        & (mid[:, 0] < a.end)
        & (mid[:, 1] > a.flap - 0.05)
        & (mid[:, 1] < a.flap - 0.01)
    )[0]
    _, k, _ = _rest_bend(cfg.paper, a, a.initial_state().edge_plastic)
    plastic = np.zeros(len(a.edges))
    plastic[diag] = k[diag] * math.tan(0.5)
    state = a.initial_state().with_update(edge_plastic=plastic)
    _, report = remesh_state(state, a, b, cfg.paper)
    assert math.isclose(report.dropped_bend, 0.5 * np.linalg.norm(d[diag]), rel_tol=1e-9)


def test_tape_carries_over_and_a_taped_vertex_with_no_node_is_refused(cfg, sheets) -> None:
    a, b = sheets
    grasp = int(np.argmin(np.linalg.norm(a.mesh.uv - (a.size[0] / 2, 0.0), axis=1)))
    taped = np.zeros(a.nvert, dtype=bool)
    taped[grasp] = True
    out, _ = remesh_state(a.initial_state().with_update(taped=taped), a, b, cfg.paper)
    assert out.taped.sum() == 1
    assert np.allclose(b.mesh.uv[out.taped][0], a.mesh.uv[grasp])
    # A column the ends' mesh moves (u = 23 mm becomes 23.3 mm): its vertex cannot stay taped.
    gone = int(np.argmin(np.linalg.norm(a.mesh.uv - (0.023, 0.0), axis=1)))
    assert not np.any(np.all(np.abs(b.mesh.uv - a.mesh.uv[gone]) < 1e-9, axis=1))
    taped[gone] = True
    with pytest.raises(ValueError, match="taped vertices"):
        remesh_state(a.initial_state().with_update(taped=taped), a, b, cfg.paper)


def test_a_state_onto_another_sheet_is_refused(cfg, sheets) -> None:
    a, _ = sheets
    other = WrapSheet.for_cell(cfg, size=(a.size[0] + 0.02, a.size[1]), ends=True)
    with pytest.raises(ValueError, match="same sheet"):
        remesh_state(a.initial_state(), a, other, cfg.paper)
    with pytest.raises(ValueError, match="does not belong"):
        remesh_state(other.initial_state(), a, other, cfg.paper)


def test_a_plastic_stretch_is_refused(cfg, sheets) -> None:
    a, b = sheets
    state = a.initial_state(n_elem_plastic=3)
    elem = state.elem_plastic.copy()
    elem[5, 1] = 1e-7
    with pytest.raises(NotImplementedError, match="plastic stretch"):
        remesh_state(state.with_update(elem_plastic=elem), a, b, cfg.paper)
    out, _ = remesh_state(state, a, b, cfg.paper)  # an unstretched one carries over
    assert out.elem_plastic.shape == (len(b.mesh.triangles), 3)
