"""The membrane's tensile yield (PhysicsConfig.stretch_yield): a strip carries its strength and
no more, the tension read is the elastic part, and off it changes nothing."""

from __future__ import annotations

import mujoco
import numpy as np

from paperwrap.config import CellConfig
from paperwrap.sim.calibration import calibrate_stretch_yield, strip_strain
from paperwrap.sim.cell import PaperCell


def test_the_calibrated_yield_puts_the_strips_plateau_at_its_strength() -> None:
    mat = CellConfig().paper
    y = calibrate_stretch_yield(mat, 0.008)
    below, above = 0.95 * mat.tensile_strength, 1.05 * mat.tensile_strength
    assert strip_strain(mat, 0.008, below, y) < 1.2 * strip_strain(mat, 0.008, below, 0.0)
    # Over the strength the ideal plastic strip runs away (the elastic one stretches 0.82 %).
    assert strip_strain(mat, 0.008, above, y) > 3.0 * strip_strain(mat, 0.008, above, 0.0)


def test_off_by_default_and_on_the_membrane_keeps_a_plastic_state() -> None:
    off = PaperCell(CellConfig(), "fold")
    on = PaperCell(CellConfig(physics={"stretch_yield": True}), "fold")
    try:
        assert off.model.flex_yield[0][0] == 0.0 and not off.monitor._stretch_plastic
        assert on.model.flex_yield[0][0] > 0.0 and on.monitor._stretch_plastic
        ntri = len(on.cm.patch.mesh.triangles)
        assert on.model.nplastic - off.model.nplastic == 3 * ntri
    finally:
        off.close()
        on.close()


def test_the_tension_read_is_the_elastic_part_of_a_plastic_stretch() -> None:
    cell = PaperCell(CellConfig(physics={"stretch_yield": True}), "fold")
    try:
        mon = cell.monitor
        flat = cell.cm.patch.flat_positions
        x = flat.copy()
        x[:, :2] = flat[:, :2].mean(axis=0) + 1.01 * (flat[:, :2] - flat[:, :2].mean(axis=0))
        elastic, _ = mon._measure(x)  # 1 % all round, read against the flat rest
        assert elastic > 1.0e3
        # The same 1 % as MuJoCo's plastic state (each rest edge's squared length grown by it).
        tri = cell.cm.patch.mesh.triangles
        n = len(tri)
        sq = np.stack(
            [np.sum((flat[tri[:, a]] - flat[tri[:, b]]) ** 2, axis=1)
             for a, b in ((1, 2), (2, 0), (0, 1))], axis=1,
        )  # fmt: skip
        cell.data.plastic[mon.plastic_adr : mon.plastic_adr + 3 * n] = (0.0201 * sq).ravel()
        mon._stretch_rest(cell.data)
        plastic, _ = mon._measure(x)
        assert plastic < 0.01 * elastic
        # A reset clears the plastic state, and the read goes back to the flat rest.
        mujoco.mj_resetData(cell.model, cell.data)
        mon._stretch_rest(cell.data)
        assert np.isclose(mon._measure(x)[0], elastic)
    finally:
        cell.close()
