"""Region against whole sheet: does simulating only a subtask's region agree with the sheet?

Each subtask asked for runs with the scripted expert twice from the same start (what the
subtasks before it left, on regions): on its region of the whole sheet (sim/wrap_region.py, the
rest held where it lies) and on the whole sheet (every vertex not clamped under the box free).
Reported per subtask: the fold angle at its fold line at the end and the retained fold angle
(springback read), their differences (goal ≤ 5°), whether tear / crease / wrinkle read the same,
and the cost (wall time, physics steps, ms per step, free vertices). The fold patch scene of
today's cell (sim/scene.py) runs once as the cost baseline. An end subtask (the vertical-edge
presses CT1-5…8) runs on the ends' mesh, remeshed before the first; ``--start`` takes a saved
state (`scripts/wrap_long_sides.py --save`) and runs on from the subtasks it records.

    python benchmarks/wrap_region_vs_whole.py [--json] [--subtasks FT-1,CT1-1]
    python benchmarks/wrap_region_vs_whole.py --start long.npz --subtasks CT1-5

``--json`` prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from paperwrap.config import CellConfig
from paperwrap.sim.cell import PaperCell
from paperwrap.sim.scripted import run_scripted
from paperwrap.sim.wrap_run import json_safe, on_its_mesh, run_subtask, sheet_for_state
from paperwrap.sim.wrap_sheet import WrapSheet
from paperwrap.task import make_plan

GOAL_DEG = 5.0


def _patch_baseline(cfg: CellConfig) -> dict:
    cell = PaperCell(cfg, "fold")
    t0 = time.perf_counter()
    run_scripted(cell, seed=0)
    wall = time.perf_counter() - t0
    steps = cell.steps + round(cfg.physics.settle_time / cfg.physics.timestep)
    out = {"wall_s": wall, "physics_steps": steps, "ms_per_step": 1e3 * wall / steps}
    out["n_free"] = len(cell.cm.free_vert)
    cell.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--subtasks", default="FT-1", help="comma-separated plan ids")
    ap.add_argument("--material", default="medium")
    ap.add_argument("--start", default="", help="a saved sheet state to run on from")
    args = ap.parse_args()
    cfg = CellConfig(material=args.material)
    plan = make_plan(cfg)
    wanted = [s.strip() for s in args.subtasks.split(",") if s.strip()]
    order = plan.ids
    rows = []
    done = 0
    if args.start:
        from pathlib import Path

        from paperwrap.sim.wrap_starts import read_state

        state = read_state(Path(args.start))
        sheet = sheet_for_state(cfg, state)
        done = max((order.index(h) + 1 for h in state.history), default=0)
    else:
        sheet = WrapSheet.for_cell(cfg)
        state = sheet.initial_state()

    for sid in sorted(wanted, key=order.index):
        # The start: every subtask before it in plan order, on regions.
        for pid in order[done : order.index(sid)]:
            sheet, state, _ = on_its_mesh(cfg, sheet, state, plan.by_id(pid))
            state, _ = run_subtask(cfg, sheet, state, plan.by_id(pid), seed=order.index(pid))
        done = order.index(sid)
        sub = plan.by_id(sid)
        sheet, state, _ = on_its_mesh(cfg, sheet, state, sub)
        seed = order.index(sid)
        _, reg = run_subtask(cfg, sheet, state, sub, seed=seed)
        _, whole = run_subtask(cfg, sheet, state, sub, seed=seed, whole=True)
        row = {
            "id": sid,
            "region": reg.as_dict(),
            "whole": whole.as_dict(),
            "fold_angle_diff_deg": abs(reg.fold_angle_deg - whole.fold_angle_deg),
            "retained_diff_deg": abs(reg.retained_fold_deg - whole.retained_fold_deg),
            "same_tear": reg.torn == whole.torn,
            "same_crease": reg.crease_formed == whole.crease_formed,
            "same_wrinkle": reg.wrinkled == whole.wrinkled,
            "cost_ratio": whole.wall_s / max(reg.wall_s, 1e-9),
        }
        row["within_goal"] = max(row["fold_angle_diff_deg"], row["retained_diff_deg"]) <= GOAL_DEG
        rows.append(row)
        if not args.json:
            print(
                f"{sid}: fold {reg.fold_angle_deg:.1f}° region / {whole.fold_angle_deg:.1f}° "
                f"whole (Δ {row['fold_angle_diff_deg']:.1f}°), retained "
                f"{reg.retained_fold_deg:.1f}° / {whole.retained_fold_deg:.1f}° "
                f"(Δ {row['retained_diff_deg']:.1f}°); tear {reg.torn}/{whole.torn}, crease "
                f"{reg.crease_formed}/{whole.crease_formed}, wrinkle {reg.wrinkled}/"
                f"{whole.wrinkled}; {reg.ms_per_step:.1f} / {whole.ms_per_step:.1f} ms per step "
                f"({reg.n_free} / {whole.n_free} free vertices)"
            )
    base = _patch_baseline(cfg)
    if not args.json:
        print(
            f"patch fold scene (today's cell): {base['ms_per_step']:.1f} ms per step, "
            f"{base['n_free']} free vertices"
        )
    result = {
        "paper": cfg.paper.name,
        "goal_deg": GOAL_DEG,
        "subtasks": rows,
        "patch_fold": base,
        "all_within_goal": all(r["within_goal"] for r in rows),
        "all_same_reads": all(
            r["same_tear"] and r["same_crease"] and r["same_wrinkle"] for r in rows
        ),
    }
    if args.json:
        print(json.dumps(json_safe(result)))


if __name__ == "__main__":
    main()
