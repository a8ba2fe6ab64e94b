import json
import subprocess
import sys

from typer.testing import CliRunner

from paperwrap.cli import app

runner = CliRunner()


def test_help_lists_the_subcommands():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for cmd in ("demo", "render", "config"):
        assert cmd in result.output


def test_config_shows_resolved_defaults():
    result = runner.invoke(app, ["config", "--material", "thick"])
    assert result.exit_code == 0
    data = json.loads(result.output)
    assert data["material"] == "thick"
    assert data["box"]["size"] == [0.27, 0.23, 0.05]


def _run_with_config(tmp_path, command: str, settings: dict) -> subprocess.CompletedProcess:
    """The real `paperwrap COMMAND --config FILE` in a subprocess (exit code and stderr)."""
    bad = tmp_path / "cell.json"
    bad.write_text(json.dumps(settings))
    return subprocess.run(
        [sys.executable, "-m", "paperwrap.cli", command, "--config", str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )


def test_wrong_config_key_is_a_clear_error(tmp_path):
    proc = _run_with_config(tmp_path, "config", {"box": {"hieght": 0.05}})
    assert proc.returncode == 2
    assert "box.hieght: unknown key" in proc.stderr


def test_demo_writes_video_png_and_metrics(tmp_path):
    out = tmp_path / "demo"
    result = runner.invoke(app, ["demo", "--out", str(out), "--subtasks", "CT2-3", "--json"])
    assert result.exit_code == 0, result.output
    assert (out / "CT2-3.mp4").stat().st_size > 10_000
    assert (out / "CT2-3.png").stat().st_size > 10_000
    metrics = json.loads(result.output.strip().splitlines()[-1])
    assert set(metrics) == {"CT2-3"}
    assert metrics["CT2-3"]["scene"] == "pinch"
    assert metrics["CT2-3"]["crease_formed"] is True


def test_demo_runs_each_press_on_its_own_edge(tmp_path):
    out = tmp_path / "demo"
    result = runner.invoke(app, ["demo", "--out", str(out), "--subtasks", "CT1-1", "--json"])
    assert result.exit_code == 0, result.output
    metrics = json.loads(result.output.strip().splitlines()[-1])
    assert metrics["CT1-1"]["press_edge"] == "bottom" and metrics["CT1-1"]["torn"] is False
    # The default press force lies in medium paper's window: the bottom edge creases.
    assert metrics["CT1-1"]["crease_formed"] is True


def test_demo_refuses_an_unknown_subtask(tmp_path):
    result = runner.invoke(app, ["demo", "--out", str(tmp_path), "--subtasks", "CT1-9"])
    assert result.exit_code == 2
    assert "unknown subtask 'CT1-9'" in result.output


def test_plan_prints_16_subtasks_and_saves_a_plot(tmp_path):
    result = runner.invoke(app, ["plan", "--out", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output.strip().splitlines()[-1])
    assert [s["id"] for s in data["subtasks"]][:4] == ["FT-1", "CT1-1", "CT1-2", "FT-2"]
    assert len(data["subtasks"]) == 16
    assert (tmp_path / "plan.png").stat().st_size > 20_000


def test_tables_stay_whole_when_output_goes_to_a_log(tmp_path, monkeypatch):
    # rich's 80 columns off a terminal wrapped each start and goal vector over two lines
    monkeypatch.delenv("COLUMNS", raising=False)
    result = runner.invoke(app, ["plan", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert any("[0.    0.035 0.003]" in line for line in lines)
    assert max(len(line) for line in lines) <= 140
    monkeypatch.setenv("COLUMNS", "100")  # the user's width still wins
    narrow = runner.invoke(app, ["plan", "--out", str(tmp_path)]).output.splitlines()
    assert max(len(line) for line in narrow) <= 100


def test_plan_for_an_impossible_sheet_is_a_clear_error(tmp_path):
    proc = _run_with_config(tmp_path, "plan", {"sheet": {"size": [0.40, 0.50]}})
    assert proc.returncode == 2
    assert "sheet.size[1]" in proc.stderr


def test_config_variation_shows_every_draw_with_its_source():
    from paperwrap.config.env import VARIATION_DRAWS

    result = runner.invoke(app, ["config", "--variation", "--scale", "0.5"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    rows = {d["draw"]: d for d in data["draws"]}
    assert {f"variation.{n}" for n in VARIATION_DRAWS} <= set(rows)
    assert {"randomization.box_shift", "randomization.material_spread"} <= set(rows)
    for name, row in rows.items():
        assert row["source"] and row["on"] == (row["in_effect"] > 0)
        if row["estimate"]:  # a range without a published number says so
            assert "estimate" in row["source"], name
        if name.startswith("variation."):
            assert row["in_effect"] == 0.5 * row["range"]
    assert not rows["variation.ft_bias"]["estimate"]  # the ±2 N precision has a source


def test_config_variation_refuses_a_box_estimate_beyond_the_sheet():
    result = runner.invoke(app, ["config", "--variation", "--scale", "3"])
    assert result.exit_code == 2 and "sheet's margin of 15.0 mm" in result.output
