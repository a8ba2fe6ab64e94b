"""`paperwrap robot` against the test doubles (--ip sim)."""

import json

from typer.testing import CliRunner

from paperwrap.cli import app
from paperwrap.robot.calibration import RobotCalibration


def test_robot_check_measures_and_stores_the_calibration(tmp_path):
    cal = tmp_path / "cal.json"
    res = CliRunner().invoke(app, ["robot", "check", "--ip", "sim", "--calibration", str(cal)])
    assert res.exit_code == 0, res.output
    stored = RobotCalibration.load(cal)
    assert stored.ft.sign == 1 and abs(stored.ft.measured_n - 10.4) < 0.2
    assert "F/T sign +1" in res.output


def _stale_override() -> list[str]:
    """The committed policy matches this tree, unless a behaviour change marked it stale
    (scripts/mark_stale.py) before its retrain: then it runs with the override."""
    from paperwrap.rl.evaluate import default_policy_dir
    from paperwrap.rl.policy_file import load_policy
    from paperwrap.rl.stale import stale_reason

    meta = load_policy(default_policy_dir() / "FT-stage2" / "policy.pt").meta
    return ["--allow-mismatch"] if stale_reason(meta) else []


def test_robot_run_one_episode_json(tmp_path):
    args = ["robot", "run", "--ip", "sim", "--subtask", "FT-1", "--json", "--out", str(tmp_path)]
    res = CliRunner().invoke(app, args + _stale_override())
    assert res.exit_code == 0, res.output
    last = json.loads(res.output.strip().splitlines()[-1])
    assert set(last) == {"backend", "subtask", "outcome", "steps", "faults"}
    assert last["backend"] == "ur@sim" and last["subtask"] == "FT-1"
    assert last["outcome"] in ("success", "tear", "wrinkle", "no_crease", "not_reached")
    assert last["steps"] > 10 and last["faults"] == []
    (record,) = tmp_path.glob("*.json")
    assert len(json.loads(record.read_text())["steps"]) == last["steps"]


def test_robot_run_dry_run_sends_nothing(tmp_path):
    args = ["robot", "run", "--ip", "sim", "--dry-run", "--json"]
    res = CliRunner().invoke(app, [*args, "--out", str(tmp_path), *_stale_override()])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    servo = [x for x in lines if x.startswith("would send servoJ(")]
    # Whole cell periods of 5 controller periods each (the start move, one policy step).
    assert len(servo) >= 25 and len(servo) % 5 == 0
    assert len(set(servo)) > 1  # the commands move on, though nothing moves the arm
    assert any(x.startswith("would send setTcp([0.00000, 0.00000, 0.15650") for x in lines)
    assert json.loads(lines[-1])["outcome"] == "dry_run"
    tcps = [s["tcp"] for s in json.loads(next(tmp_path.glob("*.json")).read_text())["steps"]]
    assert len(tcps) == 1


def test_robot_run_refuses_a_policy_of_another_env_before_connecting(tmp_path):
    import torch

    from paperwrap.rl.evaluate import default_policy_dir

    state = torch.load(default_policy_dir() / "FT-stage2" / "policy.pt", weights_only=False)
    state["meta"]["hashes"] = {**state["meta"]["hashes"], "env": "0000000000000000"}
    bad = tmp_path / "policy.pt"
    torch.save(state, bad)
    args = ["robot", "run", "--ip", "sim", "--policy", str(bad), "--out", str(tmp_path)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code != 0
    assert "env (0000000000000000" in res.output and "nothing was sent" in res.output
    assert not list(tmp_path.glob("*.json"))  # no episode ran
