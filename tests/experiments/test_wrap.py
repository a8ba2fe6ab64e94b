"""The wrap on one sheet (experiments/wrap.py, `paperwrap wrap`): the learned parts run on the
whole sheet's regions, the faces' coverage is read off the sheet, bad input is refused."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from paperwrap.cli import app
from paperwrap.config import CellConfig
from paperwrap.experiments.wrap import WrapError, face_coverage, run_wrap
from paperwrap.sim.wrap_sheet import WrapSheet


def test_coverage_reads_where_the_sheet_lies(whole_sheet: WrapSheet) -> None:
    sheet = whole_sheet
    flat = sheet.initial_state()
    assert face_coverage(sheet, flat) == {"-y": 0.0, "+y": 0.0, "top": 0.0}
    _L, W, H = sheet.box_size
    over = flat.positions.copy()
    over[:, 2] = H + sheet.radius  # the whole sheet laid over the top
    assert face_coverage(sheet, flat.with_update(positions=over))["top"] == 1.0
    half = flat.positions.copy()
    near = sheet.mesh.uv[:, 1] < sheet.size[1] / 2
    half[near, 2] = H + sheet.radius  # only the −y half of the sheet over the top
    top = face_coverage(sheet, flat.with_update(positions=half))["top"]
    # Half the width, less the one coarse row (30 mm) whose triangles slope down to the table.
    assert 0.3 < top < 0.5
    wall = flat.positions.copy()
    wall[:, 1] = -W / 2 - 0.005  # a sheet standing 5 mm off the −y side covers it
    wall[:, 2] = sheet.mesh.uv[:, 1] / sheet.size[1] * H  # spread over the face's height
    assert face_coverage(sheet, flat.with_update(positions=wall))["-y"] > 0.9
    with pytest.raises(ValueError, match="unknown face"):
        face_coverage(sheet, flat, faces=("bottom",))


def test_bad_settings_and_subtasks_are_refused_before_anything_runs(
    default_cfg: CellConfig,
) -> None:
    cfg = default_cfg
    with pytest.raises(WrapError, match="unknown setting"):
        run_wrap(cfg, setting="best")
    with pytest.raises(WrapError, match="unknown nominal"):
        run_wrap(cfg, setting="scripted", nominal="human")
    with pytest.raises(WrapError, match="no subtask FT-9"):
        run_wrap(cfg, setting="scripted", ids=("FT-9",))


def test_stale_policies_are_refused_with_the_flag_that_runs_them(default_cfg, tmp_path) -> None:
    """A policy folder of stale policies: refused, naming why and --allow-stale; with the flag
    they are run and named. A folder without the policies: refused, naming the path."""
    import shutil

    import torch

    from paperwrap.experiments.wrap import wrap_policies
    from paperwrap.rl.evaluate import default_policy_dir

    cfg = default_cfg
    for name in ("FT-stage2", "CT1-stage2"):
        (tmp_path / name).mkdir()
        shutil.copy(default_policy_dir() / name / "policy.pt", tmp_path / name / "policy.pt")
    for name in ("FT-stage2", "CT1-stage2"):  # marked stale, for a reason of this test's
        path = tmp_path / name / "policy.pt"
        state = torch.load(path, map_location="cpu", weights_only=False)
        state["meta"]["stale"] = {"since": "today", "why": f"{name} test", "retrain": "retrain"}
        torch.save(state, path)
    with pytest.raises(WrapError, match=r"FT-stage2 test.*--allow-stale"):
        wrap_policies("learned", "medium", tmp_path)
    *_, stale = wrap_policies("learned", "medium", tmp_path, allow_stale=True)
    said = " ".join(stale)
    assert len(stale) == 2 and "FT-stage2 test" in said and "CT1-stage2 test" in said
    with pytest.raises(WrapError, match="no policy at"):
        run_wrap(cfg, ids=("FT-1",), policies=tmp_path / "empty")


def test_the_learned_system_runs_a_fold_on_the_whole_sheet(default_cfg: CellConfig) -> None:
    """FT-1 as an environment episode on its region, the IL networks estimating the phase:
    every estimate names FT; a tear stops the wrap, and what follows is recorded as not run."""
    cfg = default_cfg
    res, state = run_wrap(cfg, ids=("FT-1", "CT1-1"), allow_stale=True, progress=False)
    ft1, ct11 = res.subtasks
    assert ft1.id == "FT-1" and ft1.steps > 10 and ft1.phase_accuracy == 1.0
    assert ft1.outcome in ("success", "tear", "wrinkle", "no_crease", "not_reached")
    assert np.isfinite(ft1.peak_force_n) and ft1.peak_force_n > 0
    if state.torn:
        assert ct11.outcome == "not run (torn)" and ct11.steps == 0 and not res.success
    else:
        assert ct11.steps > 0
    assert state.history[0] == "FT-1"
    assert res.stale_policies  # said, not hidden
    moved = np.linalg.norm(state.positions - WrapSheet.for_cell(cfg).flat_box(), axis=1)
    assert moved.max() > 0.05  # the flap was lifted off the table


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--box", "0.5,0.3,0.1"], "cannot cover"),
        (["--box", "1,2"], "three positive lengths"),
        (["--seeds", "5-2"], "0 <= A <= B"),
        (["--policies", "best-fixed"], "not built for the wrap yet"),
        (["--policies", "/no/such/folder"], "no such folder"),
    ],
)
def test_the_command_refuses_bad_input_with_what_to_do(args, says) -> None:
    res = CliRunner().invoke(app, ["wrap", "--no-video", *args])
    assert res.exit_code == 2
    assert says in " ".join(res.output.replace("│", " ").split())


def test_an_environment_starts_from_the_wrap_on_its_region(monkeypatch, tmp_path) -> None:
    """start "wrap": CT1-1 simulates its region of the whole sheet as the scripted wrap's FT-1
    leaves it (cached, rebuilt when missing); the seed draws the start variant."""
    from paperwrap.envs import PaperWrapEnv
    from paperwrap.sim.wrap_starts import wrap_start_state

    monkeypatch.setenv("PAPERWRAP_CACHE", str(tmp_path))
    cfg = {"start": "wrap", "wrap_variants": 1, "randomization": {"box_shift": 0, "box_yaw": 0}}
    env = PaperWrapEnv(subtask="CT1-1", config=cfg)
    try:
        assert len(list(tmp_path.glob("wrap-FT-1-*.npz"))) == 1  # FT-1's end, cached
        _sheet, state = wrap_start_state(env._wrap_cfg, "CT1-1")
        assert state.history == ("FT-1",) and state.taped.sum() == 1
        patch = env.cell.cm.patch
        assert len(patch.positions) > 200  # the region, not the 77-vertex patch
        obs, _ = env.reset(seed=3)
        assert np.isfinite(obs).all()
        x = env.cell.data.flexvert_xpos
        # The flap stands folded over the top where FT-1 left it, not flat on the table.
        assert x[:, 2].max() > env.cell_cfg.scene_box.size[2]
        for _ in range(3):
            obs, r, *_ = env.step(np.zeros(13, dtype=np.float32))
        assert np.isfinite(obs).all() and np.isfinite(r)
    finally:
        env.close()


def test_start_from_the_wrap_refuses_what_it_cannot_do() -> None:
    from paperwrap.envs import PaperWrapEnv

    with pytest.raises(ValueError, match="box_shift"):
        PaperWrapEnv(subtask="FT-1", config={"start": "wrap"})  # the default draws a box shift
    with pytest.raises(ValueError, match="only the long sides"):
        PaperWrapEnv(
            subtask="CT1-5",
            config={"start": "wrap", "randomization": {"box_shift": 0, "box_yaw": 0}},
        )


def test_a_start_variant_the_scripted_wrap_tore_is_never_drawn(monkeypatch) -> None:
    """Of the scripted wrap's start variants only intact sheets start an episode; a torn
    nominal variant refuses the environment."""
    import paperwrap.sim.wrap_starts as ws
    from paperwrap.envs import PaperWrapEnv
    from paperwrap.envs.wrap_env import TornStartError
    from paperwrap.sim.wrap_sheet import WrapSheet

    torn = {1, 2}

    def fake(cfg, subtask, variant=0, *, use_cache=True):
        sheet = WrapSheet.for_cell(cfg)
        state = sheet.initial_state().with_update(torn=variant in torn, history=("FT-0",))
        return sheet, state

    monkeypatch.setattr(ws, "wrap_start_state", fake)
    cfg = {"start": "wrap", "wrap_variants": 4, "randomization": {"box_shift": 0, "box_yaw": 0}}
    env = PaperWrapEnv(subtask="FT-1", config=cfg)
    try:
        drawn = set()
        for seed in range(12):
            env.reset(seed=seed)
            drawn.add(env._variant)
        assert drawn == {0, 3}
    finally:
        env.close()
    torn.add(0)
    with pytest.raises(TornStartError, match="variant 0 tears the sheet before FT-1"):
        PaperWrapEnv(subtask="FT-1", config=cfg)
