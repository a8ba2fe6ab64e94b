"""The premise, out of the physics: tear, crease and wrinkle move with force and geometry.

Each test runs the real cell (the same mesh, dt and contacts the robot learns in) on a short
scripted scene and reads the outcome off the simulated sheet.

`PAPERWRAP_PREMISE_CELL` (a JSON object of CellConfig fields) runs the same checks on another
mesh or time step, e.g. '{"sheet": {"spacing_along_fold": 0.09}}' or '{"physics": {"timestep":
0.025}}', for the speed study of docs/cell.md. Only the default mesh is calibrated, so the
calibration checks fail on any other `spacing_fine`.
"""

import json
import math
import os

import pytest

from paperwrap.config import MATERIAL_PRESETS, CellConfig
from paperwrap.sim import PaperCell, ScriptedParams, run_scripted
from paperwrap.sim.calibration import _key, bend_onset_angle, load_calibration

CELL = json.loads(os.environ.get("PAPERWRAP_PREMISE_CELL", "{}"))
SHEET = CellConfig(**CELL).sheet


def _cells(kind):
    cache = {}

    def get(material):
        if material not in cache:
            cache[material] = PaperCell(CellConfig(**{**CELL, "material": material}), kind)
        return cache[material]

    return get


fold_cell = _cells("fold")
press_cell = _cells("press")


def test_committed_calibration_matches_a_fresh_measurement():
    cal = load_calibration()
    spacing = SHEET.spacing_fine
    mat = MATERIAL_PRESETS["medium"]
    onset = bend_onset_angle(mat, spacing, cal.bend[_key(mat, spacing)])
    target = 2 * mat.yield_strain * spacing / mat.thickness
    assert abs(onset - target) < math.radians(1.5)


def test_thick_paper_yields_at_a_smaller_fold_angle_than_thin():
    cal = load_calibration()
    spacing = SHEET.spacing_fine
    onsets = {
        k: bend_onset_angle(m, spacing, cal.bend[_key(m, spacing)])
        for k, m in MATERIAL_PRESETS.items()
    }
    assert onsets["thick"] < onsets["medium"] < onsets["thin"]


def test_tear_threshold_tracks_published_strength():
    cal = load_calibration()
    spacing = SHEET.spacing_fine
    thr = {k: cal.tear_tension(m, spacing) for k, m in MATERIAL_PRESETS.items()}
    assert thr["thin"] < thr["medium"] < thr["thick"]
    for k, m in MATERIAL_PRESETS.items():
        assert 0.8 < thr[k] / m.tensile_strength < 1.3


@pytest.mark.slow
def test_pulling_beyond_reach_tears_thin_paper_before_thick():
    def torn(material, offset):
        run = run_scripted(fold_cell(material), ScriptedParams(reach_offset=offset))
        return run.paper[-1].torn

    assert not torn("thin", 0.008) and not torn("thick", 0.008)
    assert torn("thin", 0.016), "16 mm beyond reach must tear the thin paper"
    assert not torn("thick", 0.016), "the thick paper carries the same pull"


@pytest.mark.slow
def test_misaligned_fold_tears_sooner():
    cell = fold_cell("medium")
    aligned = run_scripted(cell, ScriptedParams(reach_offset=0.008))
    assert not aligned.paper[-1].torn
    skewed = run_scripted(cell, ScriptedParams(reach_offset=0.008, lateral_offset=0.02))
    assert skewed.paper[-1].torn


@pytest.mark.slow
@pytest.mark.parametrize("material", ["thin", "medium"])
def test_too_little_pressing_leaves_no_crease_and_pressing_creases(material):
    """The scripted top-edge press under the pressing crease model. Measured (kept fraction
    of the fold): thin 0.01 at 0.3 N, 0.10 at 3 N, 0.62 at 6 N, torn from 10 N; medium 0.00
    at 0.3 and 3 N, 0.44 at 6 N, 0.79 at 10 N, torn at 15 N. (Thick's stand-alone press
    layout, a 90 deg fold with no set, tears as it springs open in the first steps; the
    environments chain the press from the fold instead.)"""
    cell = press_cell(material)
    run_scripted(cell, ScriptedParams(press_force=0.3))
    light, light_frac = cell.monitor.crease_formed(cell.data)
    firm_run = run_scripted(cell, ScriptedParams(press_force=6.0))
    firm, firm_frac = cell.monitor.crease_formed(cell.data)
    assert not light, f"a 0.3 N press kept {light_frac:.0%} of the fold"
    assert firm and firm_frac > light_frac
    assert not firm_run.paper[-1].torn


@pytest.mark.slow
@pytest.mark.parametrize("material", ["medium", "thick"])
def test_slack_in_the_fold_wrinkles(material):
    cell = fold_cell(material)
    taut = run_scripted(cell, ScriptedParams(reach_offset=0.0)).paper[-1]
    slack = run_scripted(cell, ScriptedParams(reach_offset=-0.03)).paper[-1]
    # Measured under the pressing crease model: medium 6.3 deg taut, 11.9 slack (the
    # visible-wrinkle line is 12 deg); thick 5.5 taut, 23.5 slack.
    assert not taut.wrinkled
    assert slack.wrinkle_dihedral_rms_deg > 1.5 * taut.wrinkle_dihedral_rms_deg
    if material == "thick":  # prone to wrinkling: slack crosses the visible-wrinkle line
        assert slack.wrinkled


@pytest.mark.slow
def test_thin_paper_resists_wrinkling_more_than_thick():
    slack = ScriptedParams(reach_offset=-0.03)
    thin = run_scripted(fold_cell("thin"), slack).paper[-1]
    thick = run_scripted(fold_cell("thick"), slack).paper[-1]
    assert thin.wrinkle_dihedral_rms_deg < thick.wrinkle_dihedral_rms_deg


@pytest.mark.slow
def test_over_tension_from_a_point_grasp_wrinkles_thick_paper(monkeypatch):
    """Under the geometric crease model (the committed policies' physics). Under pressing
    the uncreased fold springs open and the over-pull reads 5.7 deg against 5.5 taut: no
    wrinkle (docs/cell.md, a finding of issue 24)."""
    monkeypatch.setenv("PAPERWRAP_CREASE", "geometric")
    cell = PaperCell(CellConfig(**{**CELL, "material": "thick"}), "fold")
    taut = run_scripted(cell, ScriptedParams(reach_offset=0.0)).paper[-1]
    pulled = run_scripted(cell, ScriptedParams(reach_offset=0.016)).paper[-1]
    # measured: 4.2° taut, 12.4° pulled 16 mm (the visible-wrinkle line is 12°)
    assert pulled.wrinkled and not taut.wrinkled
    assert pulled.wrinkle_dihedral_rms_deg > 2 * taut.wrinkle_dihedral_rms_deg


@pytest.mark.slow
def test_pinching_the_standing_fold_creases_it(cfg):
    cell = PaperCell(cfg, "pinch")
    run_scripted(cell, seed=0)
    formed, frac = cell.monitor.crease_formed(cell.data)
    assert formed and frac > 0.25
