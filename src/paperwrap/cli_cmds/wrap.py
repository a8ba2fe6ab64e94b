"""`paperwrap wrap`: the wrap on one sheet, run by the learned system (experiments/wrap.py)."""

from __future__ import annotations

import json
from pathlib import Path

import typer


def _seeds(seed: int, seeds: str | None) -> list[int]:
    if not seeds:
        return [seed]
    try:
        a, b = (int(x) for x in seeds.split("-"))
    except ValueError:
        raise typer.BadParameter(f"--seeds {seeds!r}: give a range A-B, e.g. 0-9") from None
    if a < 0 or b < a:
        raise typer.BadParameter(f"--seeds {seeds!r}: need 0 <= A <= B")
    return list(range(a, b + 1))


def _box(box: str | None):
    if box is None:
        return None
    try:
        size = tuple(float(x) for x in box.split(","))
    except ValueError:
        raise typer.BadParameter(
            f"--box {box!r}: give L,W,H in metres, e.g. 0.27,0.23,0.05"
        ) from None
    if len(size) != 3 or min(size) <= 0:
        raise typer.BadParameter(f"--box {box!r}: give three positive lengths L,W,H in metres")
    return size


def _one(job: tuple) -> dict:
    """One wrap (a worker process): its JSON record; the video and still when asked."""
    cfg_json, setting, nominal, policies, seed, out, video, allow_stale, progress = job
    import imageio.v3 as iio
    import numpy as np

    from paperwrap.config import CellConfig
    from paperwrap.experiments.wrap import run_wrap
    from paperwrap.sim.wrap_run import sheet_for_state
    from paperwrap.sim.wrap_view import sheet_still

    cfg = CellConfig.model_validate_json(cfg_json)
    frames: list = []
    on_frame = None
    if video:
        from PIL import Image, ImageDraw

        def on_frame(img, sid, phase, info):
            im = Image.fromarray(img)
            ImageDraw.Draw(im).text(
                (8, 8),
                f"{sid}  phase {phase}  f_r {float(np.linalg.norm(info['f_idl'])):.1f} N  "
                f"force {float(np.linalg.norm(info['f_c'])):.1f} N",
                fill=(255, 255, 255),
            )
            frames.append(np.asarray(im))

    res, state = run_wrap(
        cfg, setting=setting, nominal=nominal, policies=policies, seed=seed,
        allow_stale=allow_stale, on_frame=on_frame, progress=progress,
    )  # fmt: skip
    d = res.as_dict()
    if out is not None:
        run_dir = Path(out) / str(seed) / setting
        run_dir.mkdir(parents=True, exist_ok=True)
        iio.imwrite(run_dir / "still.png", sheet_still(sheet_for_state(cfg, state), state))
        if frames:
            from paperwrap.sim.video import save_video

            save_video(frames, run_dir / "wrap.mp4", fps=round(1.0 / cfg.physics.policy_dt))
            d["video"] = str(run_dir / "wrap.mp4")
        d["still"] = str(run_dir / "still.png")
        (run_dir / "wrap.json").write_text(json.dumps(d, indent=1))
    return d


def _table(runs: list[dict]) -> None:
    from rich.console import Console
    from rich.table import Table

    for r in runs:
        t = Table(title=f"{r['setting']} wrap, seed {r['seed']}, {r['paper']} paper")
        for col in ("subtask", "outcome", "phase accuracy", "peak force", "steps", "wall"):
            t.add_column(col)
        for s in r["subtasks"]:
            acc = "—" if s["phase_accuracy"] is None else f"{100 * s['phase_accuracy']:.0f} %"
            peak = "—" if s["peak_force_n"] is None else f"{s['peak_force_n']:.1f} N"
            t.add_row(s["id"], s["outcome"], acc, peak, str(s["steps"]), f"{s['wall_s']:.0f} s")
        Console().print(t)
        faces = ", ".join(f"{k} {100 * v:.0f} %" for k, v in r["faces_covered"].items())
        typer.echo(
            f"faces covered: {faces}; torn: {r['torn']}; success: {r['success']}"
            + (f"; stopped: {r['stopped']}" if r["stopped"] else "")
        )
        for key in ("video", "still"):
            if key in r:
                typer.echo(f"{key}: {r[key]}")
    stale = sorted({s for r in runs for s in r["stale_policies"]})
    if stale:
        typer.echo("stale policies (trained on other physics), run anyway:")
        for s in stale:
            typer.echo(f"  {s}")


def wrap(
    nominal: str = typer.Option("il", help="via-points from: il (the networks), scripted, linear"),
    policies: str = typer.Option(
        "learned",
        help="learned (the committed policies, or a folder of them), position-only (Table "
        "IV's ablation), scripted (the scripted expert, no policy)",
    ),
    material: str = typer.Option("medium", help="thin, medium or thick"),
    box: str | None = typer.Option(None, help="box size L,W,H [m] (default: the cell's)"),
    seed: int = typer.Option(0, help="one run's seed"),
    seeds: str | None = typer.Option(
        None, help="runs A-B (indices into the validation seed range), learned and baselines"
    ),
    workers: int = typer.Option(1, min=1, help="processes for --seeds"),
    video: bool = typer.Option(True, "--video/--no-video", help="runs/wrap/<seed>/wrap.mp4"),
    out: Path = typer.Option(Path("runs/wrap"), help="where runs go"),
    allow_stale: bool = typer.Option(
        False, help="run policies marked stale (trained on other physics), saying so"
    ),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """Wrap the box on one sheet: the long sides so far (the ends are not on the whole sheet
    yet), each subtask on its region of the sheet from what the one before left."""
    from paperwrap.config import load_cell_config
    from paperwrap.experiments.stats import paired
    from paperwrap.experiments.wrap import WrapError
    from paperwrap.rl.seeds import VALIDATION_SEED0
    from paperwrap.sim.wrap_sheet import WrapSheet
    from paperwrap.task.plan import PlanError

    data: dict = {"material": material}
    size = _box(box)
    if size is not None:
        data["box"] = {"size": size}
    try:
        cfg = load_cell_config(data)
        WrapSheet.for_cell(cfg)  # a sheet too small for the box: say so before anything runs
    except (PlanError, ValueError) as exc:
        raise typer.BadParameter(str(exc)) from None
    if policies == "best-fixed":
        raise typer.BadParameter(
            "--policies best-fixed needs the best constant action per phase on the whole "
            "sheet (issue 28's search), which is not built for the wrap yet: use learned, "
            "position-only or scripted"
        )
    setting, pdir = policies, None
    if policies not in ("learned", "position-only", "scripted"):
        setting, pdir = "learned", Path(policies)
        if not pdir.is_dir():
            raise typer.BadParameter(f"--policies {policies}: no such folder")
    # One run: its own seed; --seeds: indices into the validation range, every setting.
    run_seeds = [seed] if not seeds else [VALIDATION_SEED0 + i for i in _seeds(seed, seeds)]
    settings = [setting] if not seeds else list(dict.fromkeys([setting, "position-only"]))
    jobs = [
        (cfg.model_dump_json(), st, nominal, pdir, s, out, video and not seeds, allow_stale,
         workers == 1 and not json_out)
        for st in settings for s in run_seeds
    ]  # fmt: skip
    try:
        if workers > 1 and len(jobs) > 1:
            from multiprocessing import get_context

            with get_context("spawn").Pool(workers) as pool:
                runs = pool.map(_one, jobs)
        else:
            runs = [_one(j) for j in jobs]
    except WrapError as exc:
        raise typer.BadParameter(str(exc)) from None
    _table(runs)
    if not json_out:
        return
    mine = [r for r in runs if r["setting"] == setting]
    out_json: dict = {
        "paper": cfg.paper.name,
        "box": list(cfg.box.size),
        "subtasks_on_the_whole_sheet": [s["id"] for s in mine[0]["subtasks"]],
        "runs": [
            {
                "seed": r["seed"],
                "subtasks": [
                    {k: s[k] for k in ("id", "outcome", "phase_accuracy", "peak_force_n")}
                    for s in r["subtasks"]
                ],
                "faces_covered": r["faces_covered"],
                "torn": r["torn"],
                "success": r["success"],
            }
            for r in mine
        ],
        "success_rate": sum(r["success"] for r in mine) / len(mine),
    }
    if seeds:
        base = [r for r in runs if r["setting"] == "position-only"]
        out_json["baselines"] = {
            "position_only": sum(r["success"] for r in base) / len(base),
            "best_fixed": None,
        }
        p = paired([r["success"] for r in mine], [r["success"] for r in base])
        out_json["paired_p"] = {"position_only": p.p, "best_fixed": None}
    print(json.dumps(out_json))
