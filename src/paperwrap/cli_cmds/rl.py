"""`paperwrap rl`: train the force-control policies (SAC + PER, Ape-X on Ray) and evaluate them."""

from __future__ import annotations

import json
from pathlib import Path

import typer

app = typer.Typer(
    help="Reinforcement learning of force control (docs/rl.md).", no_args_is_help=True
)


def _run_name(phase: str, stage: int, paper: str, position_only: bool, nominal: str) -> str:
    name = f"{phase}-stage{stage}"
    if stage == 3:
        name += f"-{paper}"
    if position_only:
        name += "-position-only"
    if nominal == "linear":
        name += "-linear"
    return name


@app.command()
def train(
    phase: str = typer.Option("FT", help="FT, CT1 or CT2 (one policy per phase)"),
    stage: int = typer.Option(1, min=1, max=3, help="1: no paper, 2: medium, 3: thin/thick"),
    paper: str | None = typer.Option(None, help="stage 3: thin or thick"),
    steps: int | None = typer.Option(None, min=1, help="env steps (default: the paper's preset)"),
    seed: int = typer.Option(0, help="training seed"),
    actors: int = typer.Option(0, min=0, help="Ray actors (0: collect in this process)"),
    ray_address: str | None = typer.Option(None, help="join a Ray cluster (`ray start --head`)"),
    nominal: str | None = typer.Option(None, help="il, scripted, linear (default: il if found)"),
    init_from: str | None = typer.Option(
        None,
        help="policy.pt or run dir to start from ('none': from scratch); default: the "
        "previous stage's run beside --out",
    ),
    position_only: bool = typer.Option(False, help="keep the force dims at the stage-1 constants"),
    subtasks: str | None = typer.Option(
        None, help="comma-separated subtasks of the phase to train on (default: all of them)"
    ),
    checkpoint_every: int | None = typer.Option(None, min=1, help="env steps between checkpoints"),
    force_map: str | None = typer.Option(
        None, help="linear (the env's) or quadratic: how the policy's f_r maps onto the env's"
    ),
    learning_rate: float | None = typer.Option(
        None, help="SAC learning rate of actor, critics and alpha (default: the preset's 3e-4)"
    ),
    config: Path | None = typer.Option(None, help="JSON with TrainConfig overrides (sac, per, …)"),
    root: Path = typer.Option(Path("runs/rl"), help="folder of the runs"),
    out: Path | None = typer.Option(None, help="run dir (default: ROOT/<phase>-stage<n>[-paper])"),
    resume: bool = typer.Option(False, help="go on from the run's checkpoints/last"),
    progress: bool = typer.Option(True, help="progress bar"),
    backend: str = typer.Option(
        "sim", help="sim: the simulated cell; ur: the UR3e at --ip (docs/robot.md)"
    ),
    ip: str | None = typer.Option(None, help="--backend ur: the controller, or 'sim' (doubles)"),
    robot_calibration: Path = typer.Option(
        Path("runs/robot/calibration.json"), help="--backend ur: from `paperwrap robot check`"
    ),
    robot_registration: Path = typer.Option(
        Path("runs/robot/cell_registration.json"), help="--backend ur: `paperwrap robot register`"
    ),
    episodes: int | None = typer.Option(
        None, min=1, help="--backend ur: end this session after N episodes (then --resume)"
    ),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """Train one phase's policy for one of the paper's stages."""
    if backend not in ("sim", "ur") or (backend == "ur") != (ip is not None):
        raise typer.BadParameter("use --backend sim, or --backend ur with --ip IP (or sim)")
    from paperwrap.rl.config import TrainConfig, preset
    from paperwrap.rl.envs import default_nominal
    from paperwrap.rl.learner import train as run_train

    try:
        base = preset(phase, stage, paper)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from None
    data = base.model_dump(mode="json")
    if config is not None:
        over = json.loads(config.read_text())
        for k, v in over.items():
            data[k] = {**data[k], **v} if isinstance(v, dict) else v
    nominal = nominal or default_nominal()
    data.update(seed=seed, actors=actors, nominal=nominal, position_only=position_only)
    if steps is not None:
        data["steps"] = steps
    if subtasks is not None:
        data["subtasks"] = [s.strip() for s in subtasks.split(",") if s.strip()]
    if checkpoint_every is not None:
        data["checkpoint_every"] = checkpoint_every
    if force_map is not None:  # a flag, so a committed policy's command is all of its recipe
        data["force_map"] = force_map
    if learning_rate is not None:  # a flag for the same reason
        data["sac"] = {**data["sac"], "learning_rate": learning_rate}
    run_dir = out or root / _run_name(phase, stage, base.paper, position_only, nominal)
    if init_from is None and stage > 1 and not resume:
        prev = run_dir.parent / _run_name(phase, stage - 1, "medium", position_only, nominal)
        if not (prev / "policy.pt").exists():
            raise typer.BadParameter(
                f"stage {stage} starts from stage {stage - 1}: no {prev / 'policy.pt'}; train "
                f"stage {stage - 1} first, pass --init-from PATH, or --init-from none"
            )
        init_from = str(prev / "policy.pt")
    data["init_from"] = None if init_from in (None, "none") else init_from
    try:
        cfg = TrainConfig(**data)
    except ValueError as exc:  # pydantic's ValidationError is one: a bad key or value
        raise typer.BadParameter(str(exc)) from None
    try:
        if backend == "ur":
            from paperwrap.robot.train import train_on_robot

            summary = train_on_robot(
                cfg,
                run_dir,
                ip=ip,
                calibration=robot_calibration,
                registration=robot_registration,
                resume=resume,
                episodes=episodes,
                progress=progress,
            )
        else:
            summary = run_train(
                cfg, run_dir, resume=resume, progress=progress, ray_address=ray_address
            )
    except (FileExistsError, FileNotFoundError, ValueError, RuntimeError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise SystemExit(2) from None
    if summary.get("stopped"):
        typer.echo(
            f"{cfg.phase} stage {cfg.stage} on {summary['backend']}: stopped at "
            f"{summary['steps']} steps ({summary['stopped']}); checkpointed: go on with --resume"
        )
        if json_out:
            print(json.dumps(summary))
        return
    typer.echo(
        f"{cfg.phase} stage {cfg.stage}: {summary['steps']} steps, "
        f"{summary['steps_per_s']:.1f} steps/s, {summary['updates_per_s']:.1f} updates/s, "
        f"actor restarts {summary['actor_restarts']}; policy {run_dir / 'policy.pt'}"
    )
    if json_out:
        print(json.dumps(summary))


@app.command("select")
def select(
    run_dir: Path = typer.Argument(..., help="a training run dir with snapshots/<step>/"),
    runs: int = typer.Option(10, min=1, help="validation runs per subtask of the phase"),
    workers: int = typer.Option(2, min=1, help="processes"),
    allow_mismatch: bool = typer.Option(False, help="select among policies whose hashes differ"),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """Choose the run's policy among its snapshots on the validation seeds (early stopping)."""
    from paperwrap.cli_cmds.console import table_console
    from paperwrap.rl.evaluate import PolicyMismatch
    from paperwrap.rl.select import render_selection, select_policy

    try:
        result = select_policy(run_dir, runs=runs, workers=workers, allow_mismatch=allow_mismatch)
    except (PolicyMismatch, FileNotFoundError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise SystemExit(2) from None
    table_console().print(render_selection(result))
    typer.echo(f"{run_dir / 'policy.pt'} is now the snapshot of step {result['selected']}")
    if json_out:
        print(json.dumps(result))


@app.command()
def plot(
    run_dir: Path = typer.Argument(..., help="a training run dir"),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """Learning curves and a force tracking plot of a run's policy."""
    from paperwrap.rl.envs import EnvSpec
    from paperwrap.rl.plots import force_tracking, learning_curves
    from paperwrap.rl.policy_file import load_policy

    curves = learning_curves(run_dir)
    pol = load_policy(run_dir / "policy.pt")
    m = pol.meta
    spec = EnvSpec(
        phase=m["phase"],
        paper=m["paper"],
        with_paper=m["stage"] != 1,
        nominal=m["nominal"],
        fixed_actions=m["fixed_actions"],
        env_overrides=m.get("env_overrides", {}),
    )
    force, outcome = force_tracking(pol, spec, run_dir / "force_tracking.png")
    typer.echo(f"wrote {curves} and {force} ({outcome})")
    if json_out:
        print(json.dumps({"learning_curves": str(curves), "force_tracking": str(force)}))


@app.command("eval")
def evaluate(
    paper: str = typer.Option("medium", help="medium (Table I), thin or thick (Table II)"),
    policy_dir: Path | None = typer.Option(
        None,
        help="folder with <phase>-stage<n>[-paper]/policy.pt (default: the committed ones; "
        "their ablation/ folder for --ablation)",
    ),
    phases: str | None = typer.Option(
        None, help="comma-separated phases (default: FT,CT1,CT2; FT,CT1 for --ablation)"
    ),
    runs: int = typer.Option(10, min=1, help="runs per subtask (the paper: 10)"),
    nominal: str | None = typer.Option(None, help="il, scripted (default: il if found)"),
    sweep_json: Path | None = typer.Option(
        None, "--sweep", help="a `paperwrap sweep --json` result for best_fixed (default: run one)"
    ),
    sweep_runs: int = typer.Option(5, min=1, help="runs per level of the best_fixed sweep"),
    ablation: bool = typer.Option(False, help="the paper's Table IV on FT-1 and CT1-1"),
    variation_table: bool = typer.Option(
        False,
        "--variation-table",
        help="success against the variation's scale (issue 26) on FT-1 and CT1-1: trained, "
        "best_fixed and position-only, 2 × --runs runs a cell, validation seeds",
    ),
    scales: str = typer.Option(
        "0,0.5,1,2", help="--variation-table: the scales of the sourced ranges"
    ),
    allow_stale: bool = typer.Option(
        False,
        "--allow-stale",
        help="--variation-table: evaluate policies marked stale (their behaviour changed since "
        "training); the output says so",
    ),
    workers: int = typer.Option(2, min=1, help="processes"),
    allow_mismatch: bool = typer.Option(False, help="evaluate policies whose hashes differ"),
    validation: bool = typer.Option(
        False,
        help="the selection seeds (from 1.5e9) instead of the validation range (from 2e9, the "
        "default): where rl select chooses snapshots",
    ),
    test: bool = typer.Option(
        False,
        help="the test range (from 3e9): only on a tree without uncommitted changes; every "
        "reading is appended to results/test_readings.jsonl",
    ),
    out: Path = typer.Option(Path("runs/rl/eval"), help="output folder"),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """The paper's Table I (II with --paper thin|thick, IV with --ablation), Wilson 95 % CIs."""
    from paperwrap.cli_cmds.console import table_console
    from paperwrap.rl.config import PHASES
    from paperwrap.rl.envs import default_nominal
    from paperwrap.rl.evaluate import (
        ABLATION_PHASES,
        PolicyMismatch,
        TableArgumentError,
        ablation_table,
        default_policy_dir,
        evaluate_table,
        render_table,
    )

    nominal = nominal or default_nominal()
    if variation_table and (ablation or validation or test):
        typer.echo(
            "error: --variation-table reads the validation seeds on FT-1 and CT1-1: "
            "without --ablation, --validation or --test",
            err=True,
        )
        raise SystemExit(2)
    if variation_table:
        _variation_table(
            policy_dir, scales, runs, nominal, sweep_json, sweep_runs, workers,
            allow_mismatch, allow_stale, out, json_out,
        )  # fmt: skip
        return
    if allow_stale:
        typer.echo("error: --allow-stale applies to --variation-table only", err=True)
        raise SystemExit(2)
    # The ablation's variants share one budget: they live apart from the Table I policies.
    pdir = policy_dir or (default_policy_dir() / "ablation" if ablation else default_policy_dir())
    sel = [p.strip() for p in phases.split(",") if p.strip()] if phases else None
    if ablation and (validation or test):
        flag = "--validation" if validation else "--test"
        typer.echo(f"error: {flag} applies to Tables I and II, not to --ablation", err=True)
        raise SystemExit(2)
    if validation and test:
        typer.echo("error: --validation and --test name two seed ranges: choose one", err=True)
        raise SystemExit(2)
    commit = None
    if test:
        from paperwrap.rl.seeds import DirtyTree, require_clean_tree

        try:
            commit = require_clean_tree()
        except DirtyTree as exc:
            typer.echo(f"error: {exc}", err=True)
            raise SystemExit(2) from None
    try:
        if ablation:
            result = ablation_table(
                pdir,
                nominal=nominal,
                runs=runs * 2,
                workers=workers,
                allow_mismatch=allow_mismatch,
                phases=tuple(sel) if sel is not None else ABLATION_PHASES,
            )
        else:
            result = evaluate_table(
                pdir,
                paper=paper,
                phases=sel if sel is not None else PHASES,
                runs=runs,
                nominal=nominal,
                sweep_json=sweep_json,
                sweep_runs=sweep_runs,
                workers=workers,
                allow_mismatch=allow_mismatch,
                validation=validation,
                seed_range="test" if test else None,
            )
    except (PolicyMismatch, FileNotFoundError, TableArgumentError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise SystemExit(2) from None
    if test:  # logged before anything else: a reading happened, whatever follows
        from paperwrap.rl.seeds import log_test_reading

        summary = {k: v for k, v in result.items() if not k.startswith("_")}
        log_test_reading({"what": f"rl eval --test: Table {'I' if paper == 'medium' else 'II'}"
                          f" ({paper}), phases {sel or 'all'}, {runs} runs",
                          "result": summary}, commit)  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    name = "ablation" if ablation else f"table_{paper}"
    (out / f"{name}.json").write_text(json.dumps(result, indent=2))
    table_console().print(render_table(result))
    for phase, by in result.get("_details", {}).get("trained_by_subtask", {}).items():
        for path in dict.fromkeys(by.values()):  # subtask policies (rl train --subtasks)
            subs = ", ".join(s for s, p in by.items() if p == path)
            typer.echo(f"trained {phase}: {subs} by {path}, the other subtasks by the phase's")
    if json_out:  # the shape; per-subtask counts and sweep rows are in the file
        print(json.dumps({k: v for k, v in result.items() if not k.startswith("_")}))


def _variation_table(
    policy_dir: Path | None,
    scales: str,
    runs: int,
    nominal: str,
    sweep_json: Path | None,
    sweep_runs: int,
    workers: int,
    allow_mismatch: bool,
    allow_stale: bool,
    out: Path,
    json_out: bool,
) -> None:
    """`rl eval --variation-table`: success against the variation's scale (issue 26)."""
    from rich.table import Table

    from paperwrap.cli_cmds.console import table_console
    from paperwrap.rl.evaluate import (
        PolicyMismatch,
        TableArgumentError,
        default_policy_dir,
        variation_table,
    )

    try:
        levels = tuple(float(x) for x in scales.split(",") if x.strip())
    except ValueError:
        typer.echo(f"error: --scales must be comma-separated numbers, got {scales!r}", err=True)
        raise SystemExit(2) from None
    try:
        result = variation_table(
            policy_dir or default_policy_dir(),
            scales=levels,
            runs=runs * 2,
            nominal=nominal,
            sweep_json=sweep_json,
            sweep_runs=sweep_runs,
            workers=workers,
            allow_mismatch=allow_mismatch,
            allow_stale=allow_stale,
        )
    except (PolicyMismatch, FileNotFoundError, TableArgumentError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise SystemExit(2) from None
    out.mkdir(parents=True, exist_ok=True)
    (out / "variation_table.json").write_text(json.dumps(result, indent=2))
    stale = result.get("stale") or {}
    title = "success against the variation's scale"
    if stale:
        title += " — STALE POLICIES (--allow-stale): not a result"
    table = Table(title=title)
    for col in ("subtask", "setting", *(f"×{s:g}" for s in result["scales"])):
        table.add_column(col)
    cells: dict = {}
    for r in result["rows"]:
        cells.setdefault((r["subtask"], r["setting"]), {})[r["scale"]] = r
    for (sub, setting), by in cells.items():
        table.add_row(
            sub,
            setting,
            *(f"{by[s]['success']}/{by[s]['runs']}" if s in by else "" for s in result["scales"]),
        )
    table_console().print(table)
    for path, why in stale.items():
        typer.echo(f"WARNING: stale policy evaluated (--allow-stale): {path}: {why}")
    if json_out:
        line = {"scales": result["scales"], "rows": result["rows"]}
        if stale:
            line["stale"] = sorted(stale)  # the policies behind these rows are stale
        print(json.dumps(line))
