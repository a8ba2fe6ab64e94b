"""The paper's reads along a fold line given as a segment in sheet coordinates
(PatchGeometry.fold_line, face_region): the ends of the whole sheet fold along columns and
45° ridges, not along mesh rows. A row given as a segment reads exactly what the row reads,
and the same sheet with u and v swapped (the fold now a column) reads the same."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from paperwrap.config import CellConfig
from paperwrap.sim import PaperCell
from paperwrap.sim.mesh import SheetMesh
from paperwrap.sim.paper_state import PaperMonitor

SETS = ("fold_edges", "crease_edges", "wrinkle_edges", "face_verts", "fold_verts")


@pytest.fixture(scope="module")
def press():
    """The top-edge press scene at its start: the flap bent about 90° over the top edge."""
    cell = PaperCell(CellConfig(), "press")
    cell.reset(seed=0)
    yield cell
    cell.close()


def _reads(mon: PaperMonitor, x: np.ndarray) -> tuple:
    return tuple(getattr(mon, k).copy() for k in SETS), mon.fold_angle(x)


def test_a_row_given_as_a_segment_reads_what_the_row_reads(press: PaperCell) -> None:
    patch = press.cm.patch
    mesh = patch.mesh
    fold_v = float(mesh.v[patch.fold_row])
    seg = dataclasses.replace(
        patch,
        fold_line=((float(mesh.u.min()), fold_v), (float(mesh.u.max()), fold_v)),
        face_region=(
            -1.0,
            1.0,
            float(mesh.v[patch.face_rows[0]]),
            float(mesh.v[patch.face_rows[1] - 1]),
        ),
    )
    x = press.data.flexvert_xpos.copy()
    row_sets, row_angle = _reads(press.monitor, x)
    seg_sets, seg_angle = _reads(PaperMonitor(press.cfg, press.model, seg), x)
    for name, a, b in zip(SETS, row_sets, seg_sets, strict=True):
        np.testing.assert_array_equal(a, b, err_msg=name)
    assert seg_angle == row_angle
    assert 1.0 < row_angle < 2.5  # the flap stands bent over the edge: a real read


def test_a_fold_along_a_column_reads_as_the_same_fold_along_a_row(press: PaperCell) -> None:
    patch = press.cm.patch
    mesh = patch.mesh
    fold_v = float(mesh.v[patch.fold_row])
    # The same sheet in the world, its sheet coordinates swapped: the fold line is a column.
    swapped = SheetMesh(
        u=mesh.v.copy(), v=mesh.u.copy(), uv=mesh.uv[:, ::-1].copy(), triangles=mesh.triangles,
        fold_rows=(), fold_cols=mesh.fold_rows,
    )  # fmt: skip
    col = dataclasses.replace(
        patch,
        mesh=swapped,
        fold_line=((fold_v, float(mesh.u.min())), (fold_v, float(mesh.u.max()))),
        face_region=(
            float(mesh.v[patch.face_rows[0]]),
            float(mesh.v[patch.face_rows[1] - 1]),
            -1.0,
            1.0,
        ),
    )
    x = press.data.flexvert_xpos.copy()
    row_sets, row_angle = _reads(press.monitor, x)
    col_sets, col_angle = _reads(PaperMonitor(press.cfg, press.model, col), x)
    for name, a, b in zip(SETS, row_sets, col_sets, strict=True):
        np.testing.assert_array_equal(np.sort(a), np.sort(b), err_msg=name)
    assert len(row_sets[0]) > 5 and len(row_sets[2]) > 5  # fold edges and wrinkle hinges exist
    np.testing.assert_array_equal(col_sets[4], row_sets[4])  # the fold line in the same order
    assert col_angle == pytest.approx(row_angle, abs=1e-12)


def test_a_fold_line_of_no_length_is_refused(press: PaperCell) -> None:
    bad = dataclasses.replace(press.cm.patch, fold_line=((0.1, 0.1), (0.1, 0.1)))
    with pytest.raises(ValueError, match="no length"):
        PaperMonitor(press.cfg, press.model, bad)
