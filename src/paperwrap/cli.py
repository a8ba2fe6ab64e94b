"""The `paperwrap` command."""

from __future__ import annotations

import json
import os
from pathlib import Path

import typer

os.environ.setdefault("MUJOCO_GL", "egl")

app = typer.Typer(
    help="Robotic paper wrapping by learning force control: the simulated cell and tools.",
    no_args_is_help=True,
    add_completion=False,
)
SCENES = ("fold", "press", "pinch")

# Sub-command groups (each module imports its heavy dependencies lazily, inside the commands).
from paperwrap.cli_cmds import demos as _demos_cmd  # noqa: E402
from paperwrap.cli_cmds import il as _il_cmd  # noqa: E402
from paperwrap.cli_cmds import reproduce as _reproduce_cmd  # noqa: E402
from paperwrap.cli_cmds import rl as _rl_cmd  # noqa: E402
from paperwrap.cli_cmds import robot as _robot_cmd  # noqa: E402
from paperwrap.cli_cmds import wrap as _wrap_cmd  # noqa: E402

app.add_typer(_demos_cmd.app, name="demos")
app.add_typer(_il_cmd.app, name="il")
app.add_typer(_rl_cmd.app, name="rl")
app.add_typer(_robot_cmd.app, name="robot")
app.command("reproduce")(_reproduce_cmd.reproduce)
app.command("freeze")(_reproduce_cmd.freeze)
app.command("render-docs")(_reproduce_cmd.render_docs)
app.command("wrap")(_wrap_cmd.wrap)


def _cell_config(material: str, config: Path | None):
    from paperwrap.config import load_cell_config

    data = json.loads(config.read_text()) if config else {}
    data.setdefault("material", material)
    return load_cell_config(data)


@app.command()
def demo(
    out: Path = typer.Option(Path("runs/demo"), help="output folder for video, PNG and metrics"),
    material: str = typer.Option("medium", help="paper: thin, medium, thick"),
    config: Path | None = typer.Option(None, help="JSON file with cell settings"),
    subtasks: str = typer.Option(
        "all", help="comma-separated subtask ids, or 'all': every simulated one in plan order"
    ),
    scenes: str | None = typer.Option(
        None, help="comma-separated scene kinds instead (fold, press, pinch: FT-1, CT1-2, CT2-1)"
    ),
    # 6 N: medium paper's window under the pressing crease model (the scripted bottom- and
    # top-edge presses keep 0.44 of the fold at 6 N, none at 2-3 N, and the bottom edge
    # tears at 10 N); the vertical press creases at no force the scripted expert holds.
    press_force: float = typer.Option(6.0, help="press scene: target normal force [N]"),
    chain: bool = typer.Option(True, help="press the flap the fold left (else the press scene)"),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """Run the scripted wrap subtasks in plan order on the cell: video, PNG and paper metrics.

    Every subtask the cell simulates runs with the scripted expert; the turntable presents its
    side; each press starts from the sheet the fold before it left. Subtasks the cell does not
    simulate yet are listed and skipped.
    """
    from rich.table import Table
    from tqdm import tqdm

    from paperwrap.cli_cmds.console import table_console
    from paperwrap.envs.subtasks import DEFAULT_SUBTASK, UNSIMULATED, subtask_scene
    from paperwrap.sim import PaperCell, ScriptedParams, run_scripted
    from paperwrap.sim.video import save_contact_sheet, save_video
    from paperwrap.task import make_plan

    cfg = _cell_config(material, config)
    console = table_console()
    if scenes is not None:
        kinds = [s.strip() for s in scenes.split(",") if s.strip()]
        for kind in kinds:
            if kind not in SCENES:
                raise typer.BadParameter(f"unknown scene '{kind}': use {', '.join(SCENES)}")
        ids = [DEFAULT_SUBTASK[k] for k in kinds]
    elif subtasks == "all":
        ids = [s for s in make_plan(cfg).ids if s not in UNSIMULATED]
        skipped = [s for s in make_plan(cfg).ids if s in UNSIMULATED]
        if skipped:
            console.print(f"not simulated yet: {', '.join(skipped)}")
    else:
        ids = [s.strip() for s in subtasks.split(",") if s.strip()]
    for sid in ids:
        try:
            subtask_scene(sid)
        except ValueError as exc:
            raise typer.BadParameter(str(exc)) from None
    out.mkdir(parents=True, exist_ok=True)
    summary = {}
    all_frames = []
    last_fold: dict[str, PaperCell] = {}  # per presented side: the press presses what it left
    for k, sid in enumerate(tqdm(ids, desc="subtasks", unit="subtask")):
        scene = subtask_scene(sid)
        scene_cfg = scene.cell_config(cfg)
        cell = PaperCell(scene_cfg, scene.kind)
        sheet = None
        # Only the top-edge press shares the fold's mesh (sim/chain.py).
        top_press = scene.kind == "press" and scene.press_edge == "top"
        if chain and top_press and scene.presented in last_fold:
            sheet = last_fold[scene.presented].sheet_state(source="the demo's fold")
        res = run_scripted(
            cell, ScriptedParams(press_force=press_force), record_every=2, sheet=sheet, seed=k
        )
        crease, frac = cell.monitor.crease_formed(cell.data)
        last = res.paper[-1]
        forces = [float(abs(w[2])) for w in res.wrench]
        summary[sid] = {
            "scene": scene.kind,
            "presented": scene.presented,
            "press_edge": scene.press_edge if scene.kind == "press" else None,
            "torn": last.torn,
            "peak_tear_ratio": max(p.tear_ratio for p in res.paper),
            "crease_formed": crease,
            "crease_retained_fraction": frac,
            "wrinkled": last.wrinkled,
            "wrinkle_dihedral_rms_deg": last.wrinkle_dihedral_rms_deg,
            "wrinkle_standoff_rms_mm": 1e3 * last.wrinkle_standoff_rms_m,
            "max_tool_force_n": max(forces) if forces else 0.0,
            "ik_failures": res.ik_failures,
            "slipped": res.slipped,
        }
        save_video(res.frames, out / f"{sid}.mp4", fps=1.0 / (2 * cfg.physics.policy_dt))
        save_contact_sheet(res.frames, out / f"{sid}.png")
        all_frames += res.frames
        if scene.kind == "fold":
            if scene.presented in last_fold:
                last_fold[scene.presented].close()
            last_fold[scene.presented] = cell
        else:
            cell.close()
    for c in last_fold.values():
        c.close()
    if all_frames:
        save_video(all_frames, out / "demo.mp4", fps=1.0 / (2 * cfg.physics.policy_dt))
    (out / "metrics.json").write_text(json.dumps(summary, indent=2))
    table = Table(title=f"paper metrics ({cfg.paper.name} paper)")
    for col in ("subtask", "scene", "torn", "peak tear", "crease", "retained", "wrinkled"):
        table.add_column(col)
    table.add_column("max |F| N")
    for sid, m in summary.items():
        table.add_row(
            sid,
            f"{m['scene']} ({m['presented']})",
            str(m["torn"]),
            f"{m['peak_tear_ratio']:.2f}",
            str(m["crease_formed"]),
            f"{m['crease_retained_fraction']:.2f}",
            str(m["wrinkled"]),
            f"{m['max_tool_force_n']:.1f}",
        )
    console.print(table)
    console.print(f"videos and PNGs in {out}/")
    from paperwrap.rl.evaluate import committed_stale_summary

    stale = committed_stale_summary()
    if stale:
        console.print(stale)
    if json_out:
        print(json.dumps(summary))


@app.command()
def render(
    scene: str = typer.Argument("fold", help="fold, press or pinch"),
    out: Path = typer.Option(Path("runs/render"), help="output folder"),
    material: str = typer.Option("medium", help="paper: thin, medium, thick"),
    width: int = typer.Option(640, min=64, max=1280),
    height: int = typer.Option(480, min=64, max=960),
) -> None:
    """Render a scene's start state (PNG) and its scripted motion (MP4)."""
    import imageio.v2 as imageio

    from paperwrap.sim import PaperCell, run_scripted
    from paperwrap.sim.video import save_video

    if scene not in SCENES:
        raise typer.BadParameter(f"unknown scene '{scene}': use {', '.join(SCENES)}")
    cfg = _cell_config(material, None)
    cell = PaperCell(cfg, scene)
    cell.reset(seed=0)
    out.mkdir(parents=True, exist_ok=True)
    imageio.imwrite(out / f"{scene}.png", cell.render(width, height))
    res = run_scripted(cell, record_every=2)
    save_video(res.frames, out / f"{scene}.mp4", fps=1.0 / (2 * cfg.physics.policy_dt))
    typer.echo(f"wrote {out / (scene + '.png')} and {out / (scene + '.mp4')}")


@app.command()
def sweep(
    subtasks: str = typer.Option(
        "FT-1,CT1-2,CT2-1", help="comma-separated subtasks (simulated ids)"
    ),
    papers: str = typer.Option("thin,medium,thick", help="comma-separated papers"),
    levels: int = typer.Option(5, min=2, help="force levels (kp levels for CT2)"),
    runs: int = typer.Option(5, min=1, help="runs (seeds) per level"),
    offsets: str = typer.Option("0,20", help="FT lateral offsets of the fold end [mm]"),
    force_gains: str = typer.Option(
        "-1,0", help="fixed force gains Kp_f (normalised in [-1, 1]), one series each"
    ),
    quick: bool = typer.Option(False, help="FT-1 and CT1-2, all papers, 5 levels x 5 runs"),
    premise: bool = typer.Option(
        False,
        help="the premise protocol: FT-1, FT-3, CT1-1, CT1-2, CT1-5, CT2-1 on every paper at "
        "f_r 0 ... 25 N (12 levels) x 5 runs, middle gains, FT-1 also 20 mm misaligned; "
        "windows, force tracking and the goals (docs/cell.md)",
    ),
    workers: int = typer.Option(2, min=1, help="processes"),
    out: Path = typer.Option(Path("runs/sweep"), help="output folder (table, plot)"),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """The premise, measured: outcomes against the target force with fixed gains."""
    from rich.table import Table

    from paperwrap.cli_cmds.console import table_console
    from paperwrap.config.env import EnvConfig
    from paperwrap.experiments.sweep import premise_bands, rows_json, run_sweep, save_plot

    if premise:
        _premise_sweep(papers, workers, out, json_out)
        return

    subs = ["FT-1", "CT1-2"] if quick else [s.strip() for s in subtasks.split(",") if s.strip()]
    if quick:
        levels, runs = max(levels, 5), max(runs, 5)
    rows = run_sweep(
        subs,
        [p.strip() for p in papers.split(",") if p.strip()],
        levels,
        runs,
        [float(o) for o in offsets.split(",") if o.strip()],
        force_gains=[float(k) for k in force_gains.split(",") if k.strip()],
        workers=workers,
    )
    f_max = EnvConfig().f_max
    out.mkdir(parents=True, exist_ok=True)
    text = rows_json(rows, f_max)
    (out / "sweep.json").write_text(text)
    plot = save_plot(rows, out / "sweep.png")
    table = Table(title=f"premise sweep (f_max {f_max} N)")
    for col in (
        "subtask",
        "paper",
        "f_r",
        "kp",
        "kf",
        "offset mm",
        "runs",
        "success",
        "tear",
        "wrinkle",
        "no crease",
        "not reached",
    ):
        table.add_column(col)
    for r in rows:
        table.add_row(
            r.subtask,
            r.paper,
            f"{r.f_r:.1f}",
            f"{r.kp_scale:.2f}",
            f"{r.kf:+.1f}",
            f"{r.offset_mm:.0f}",
            str(r.runs),
            f"{r.success:.2f}",
            f"{r.tear:.2f}",
            f"{r.wrinkle:.2f}",
            f"{r.no_crease:.2f}",
            f"{r.not_reached:.2f}",
        )
    console = table_console()
    console.print(table)
    bands = Table(title="the premise: low f_r fails, high f_r damages, a middle f_r succeeds")
    for col in ("subtask", "paper", "kf", "low fails", "high damages", "middle succeeds"):
        bands.add_column(col)
    bands.add_column("best f_r (success)")
    bands.add_column("success window f_r")
    for b in premise_bands(rows):
        bands.add_row(
            b.subtask,
            b.paper,
            f"{b.kf:+.1f}",
            *("yes" if x else "no" for x in (b.low_fails, b.high_damages, b.middle_succeeds)),
            f"{b.best_f_r:.1f} ({b.best_success:.0%})",
            "none" if b.f_low is None else f"{b.f_low:.1f}–{b.f_high:.1f} N",
        )
    console.print(bands)
    typer.echo(f"plot: {plot}")
    if json_out:
        print(text)


def _premise_sweep(papers: str, workers: int, out: Path, json_out: bool) -> None:
    import json

    from rich.table import Table

    from paperwrap.cli_cmds.console import table_console
    from paperwrap.config.env import EnvConfig
    from paperwrap.experiments import sweep as sw

    f_max = EnvConfig().f_max
    rows = sw.run_sweep(
        list(sw.PREMISE_SUBTASKS),
        [p.strip() for p in papers.split(",") if p.strip()],
        len(sw.PREMISE_F_R),
        sw.PREMISE_RUNS,
        [0.0, sw.PREMISE_MISALIGNMENT_MM],
        force_gains=[sw.PREMISE_GAIN],
        kp_fixed=sw.PREMISE_GAIN,
        variation_scale=0.0,  # the physics alone (what the planner cannot see: issue 26)
        f_r_levels=list(sw.PREMISE_F_R),
        offset_subtasks=("FT-1",),
        workers=workers,
    )
    result = sw.premise_json(rows, f_max)
    out.mkdir(parents=True, exist_ok=True)
    (out / "premise.json").write_text(json.dumps(result))
    plot = sw.save_windows_plot(rows, out / "windows.png")
    sw.save_plot(rows, out / "premise.png")
    console = table_console()
    table = Table(title=f"premise sweep (f_max {f_max} N, middle gains, {sw.PREMISE_RUNS} runs)")
    cols = ("subtask", "paper", "offset", "f_r / kp", "success", "tear", "wrinkle", "no crease",
            "not reached", "force stop", "force mean", "force peak", "short")  # fmt: skip
    for col in cols:
        table.add_column(col)
    for r in rows:
        level = f"{r.kp_scale:.2f}" if r.subtask.startswith("CT2") else f"{r.f_r:.1f}"
        table.add_row(
            r.subtask, r.paper, f"{r.offset_mm:.0f}", level,
            *(f"{getattr(r, k):.2f}" for k in ("success", "tear", "wrinkle", "no_crease",
                                                "not_reached", "force_stop")),
            "-" if r.force_mean is None else f"{r.force_mean:.1f}",
            "-" if r.force_peak is None else f"{r.force_peak:.1f}",
            str(r.short),
        )  # fmt: skip
    console.print(table)
    wins = Table(title="success windows (f_r that mostly succeeds)")
    for col in ("subtask", "paper", "f_low", "f_high"):
        wins.add_column(col)
    for w in result["windows"]:
        wins.add_row(w["subtask"], w["paper"], str(w["f_low"]), str(w["f_high"]))
    console.print(wins)
    goals = Table(title="the premise's goals (issue 24)")
    for col in ("goal", "met", "measured"):
        goals.add_column(col)
    for goal, met, what in sw.premise_goals(rows):
        goals.add_row(goal, "yes" if met else "no", what)
    console.print(goals)
    typer.echo(f"windows: {plot}; rows and windows: {out / 'premise.json'}")
    if json_out:
        print(json.dumps(result))


@app.command()
def plan(
    material: str = typer.Option("medium", help="paper: thin, medium, thick"),
    config: Path | None = typer.Option(None, help="JSON file with cell settings"),
    out: Path = typer.Option(Path("runs/plan"), help="output folder for the plot"),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """The 16-subtask wrap plan for the configured box and sheet, checked with IK."""
    import math

    from rich.table import Table

    from paperwrap.cli_cmds.console import table_console
    from paperwrap.task import base_pose, make_plan
    from paperwrap.task.plot import plot_plan

    cfg = _cell_config(material, config)
    wrap = make_plan(cfg)
    wrap.validate_reach(base_pose(cfg))
    table = Table(title=f"wrap plan: box {cfg.box.size}, sheet {cfg.sheet.size}")
    for col in ("#", "id", "side", "turntable", "start [m]", "goal [m]", "what"):
        table.add_column(col)
    rows = []
    for s in wrap.subtasks:
        yaw = round(math.degrees(s.turntable_yaw))
        table.add_row(
            str(s.order),
            s.id,
            s.side,
            f"{yaw}°",
            str(s.start[:3, 3].round(3)),
            str(s.goal[:3, 3].round(3)),
            s.description,
        )
        rows.append(
            {
                "id": s.id,
                "kind": s.kind,
                "side": s.side,
                "turntable_deg": yaw,
                "start": s.start[:3, 3].round(4).tolist(),
                "goal": s.goal[:3, 3].round(4).tolist(),
            }
        )
    table_console().print(table)
    png = plot_plan(wrap, out / "plan.png")
    typer.echo(f"plot: {png}")
    if json_out:
        print(json.dumps({"subtasks": rows}))


@app.command("config")
def show_config(
    material: str = typer.Option("medium", help="paper: thin, medium, thick"),
    config: Path | None = typer.Option(None, help="JSON file with cell settings"),
    variation: bool = typer.Option(
        False,
        "--variation",
        help="print instead every draw an episode makes (what, range, source, on), as JSON",
    ),
    scale: float = typer.Option(
        1.0, help="--variation: the variation's scale (0 off, 1 the sourced ranges)"
    ),
) -> None:
    """Print the resolved cell configuration as JSON (all keys, with defaults); with
    --variation, the table of the episode draws (docs/envs.md, "Variation")."""
    cfg = _cell_config(material, config)
    if not variation:
        typer.echo(cfg.model_dump_json(indent=2))
        return
    from pydantic import ValidationError

    from paperwrap.config.env import EnvConfig, draws_table
    from paperwrap.envs.variation import check_variation

    try:
        env = EnvConfig(variation={"scale": scale})
        check_variation(env.variation, cfg)
    except (ValidationError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise SystemExit(2) from None
    typer.echo(json.dumps({"scale": scale, "draws": draws_table(env)}, indent=2))


def main() -> None:
    from paperwrap.config import ConfigError
    from paperwrap.sim import PhysicsBlowUp
    from paperwrap.task import PlanError

    try:
        app()
    except (ConfigError, PhysicsBlowUp, PlanError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
