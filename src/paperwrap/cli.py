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
app.add_typer(__import__("paperwrap.cli_cmds.rl", fromlist=["app"]).app, name="rl")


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
    scenes: str = typer.Option(",".join(SCENES), help="comma-separated scenes to run"),
    press_force: float = typer.Option(2.0, help="press scene: target normal force [N]"),
    chain: bool = typer.Option(True, help="press the flap the fold left (else the press scene)"),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """Run the scripted demo of the cell (fold, press, pinch): video, PNG and paper metrics."""
    from rich.console import Console
    from rich.table import Table
    from tqdm import tqdm

    from paperwrap.sim import PaperCell, ScriptedParams, run_scripted
    from paperwrap.sim.video import save_contact_sheet, save_video

    cfg = _cell_config(material, config)
    console = Console()
    out.mkdir(parents=True, exist_ok=True)
    summary = {}
    all_frames = []
    last_fold = None  # the fold's cell: the press starts from the sheet it left
    kinds = [s.strip() for s in scenes.split(",") if s.strip()]
    for kind in kinds:
        if kind not in SCENES:
            raise typer.BadParameter(f"unknown scene '{kind}': use {', '.join(SCENES)}")
    for kind in tqdm(kinds, desc="scenes", unit="scene"):
        cell = PaperCell(cfg, kind)
        sheet = None
        if chain and kind == "press" and last_fold is not None:
            sheet = last_fold.sheet_state(source="the demo's fold")
        res = run_scripted(
            cell, ScriptedParams(press_force=press_force), record_every=2, sheet=sheet
        )
        if kind == "fold":
            last_fold = cell
        crease, frac = cell.monitor.crease_formed(cell.data)
        last = res.paper[-1]
        forces = [float(abs(w[2])) for w in res.wrench]
        summary[kind] = {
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
        save_video(res.frames, out / f"{kind}.mp4", fps=1.0 / (2 * cfg.physics.policy_dt))
        save_contact_sheet(res.frames, out / f"{kind}.png")
        all_frames += res.frames
        if kind != "fold":
            cell.close()
    if last_fold is not None:
        last_fold.close()
    if all_frames:
        save_video(all_frames, out / "demo.mp4", fps=1.0 / (2 * cfg.physics.policy_dt))
    (out / "metrics.json").write_text(json.dumps(summary, indent=2))
    table = Table(title=f"paper metrics ({cfg.paper.name} paper)")
    for col in ("scene", "torn", "peak tear", "crease", "retained", "wrinkled", "max |F| N"):
        table.add_column(col)
    for kind, m in summary.items():
        table.add_row(
            kind,
            str(m["torn"]),
            f"{m['peak_tear_ratio']:.2f}",
            str(m["crease_formed"]),
            f"{m['crease_retained_fraction']:.2f}",
            str(m["wrinkled"]),
            f"{m['max_tool_force_n']:.1f}",
        )
    console.print(table)
    console.print(f"videos and PNGs in {out}/")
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
    subtasks: str = typer.Option("FT-1,CT1-1,CT2-1", help="comma-separated subtasks"),
    papers: str = typer.Option("thin,medium,thick", help="comma-separated papers"),
    levels: int = typer.Option(5, min=2, help="force levels (kp levels for CT2)"),
    runs: int = typer.Option(5, min=1, help="runs (seeds) per level"),
    offsets: str = typer.Option("0,20", help="FT lateral offsets of the fold end [mm]"),
    quick: bool = typer.Option(False, help="FT-1 and CT1-1, all papers, 5 levels x 5 runs"),
    workers: int = typer.Option(2, min=1, help="processes"),
    out: Path = typer.Option(Path("runs/sweep"), help="output folder (table, plot)"),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """The premise, measured: outcomes against the target force with fixed gains."""
    from rich.console import Console
    from rich.table import Table

    from paperwrap.config.env import EnvConfig
    from paperwrap.experiments.sweep import rows_json, run_sweep, save_plot

    subs = ["FT-1", "CT1-1"] if quick else [s.strip() for s in subtasks.split(",") if s.strip()]
    if quick:
        levels, runs = max(levels, 5), max(runs, 5)
    rows = run_sweep(
        subs,
        [p.strip() for p in papers.split(",") if p.strip()],
        levels,
        runs,
        [float(o) for o in offsets.split(",") if o.strip()],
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
            f"{r.offset_mm:.0f}",
            str(r.runs),
            f"{r.success:.2f}",
            f"{r.tear:.2f}",
            f"{r.wrinkle:.2f}",
            f"{r.no_crease:.2f}",
            f"{r.not_reached:.2f}",
        )
    Console().print(table)
    typer.echo(f"plot: {plot}")
    if json_out:
        print(text)


@app.command()
def plan(
    material: str = typer.Option("medium", help="paper: thin, medium, thick"),
    config: Path | None = typer.Option(None, help="JSON file with cell settings"),
    out: Path = typer.Option(Path("runs/plan"), help="output folder for the plot"),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """The 16-subtask wrap plan for the configured box and sheet, checked with IK."""
    import math

    from rich.console import Console
    from rich.table import Table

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
    Console().print(table)
    png = plot_plan(wrap, out / "plan.png")
    typer.echo(f"plot: {png}")
    if json_out:
        print(json.dumps({"subtasks": rows}))


@app.command("config")
def show_config(
    material: str = typer.Option("medium", help="paper: thin, medium, thick"),
    config: Path | None = typer.Option(None, help="JSON file with cell settings"),
) -> None:
    """Print the resolved cell configuration as JSON (all keys, with defaults)."""
    cfg = _cell_config(material, config)
    typer.echo(cfg.model_dump_json(indent=2))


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
