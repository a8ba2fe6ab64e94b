"""Run the long sides of the wrap on one persistent sheet with the scripted expert.

FT-1 → CT1-1 → CT1-2 → (turntable) FT-2 → CT1-3 → CT1-4 on the whole sheet (sim/wrap_sheet.py),
each subtask on its region (sim/wrap_region.py), starting from what the previous one left.
``--ids`` may add the end subtasks built so far (the vertical-edge presses CT1-5…8): the sheet
is remeshed onto the ends' mesh before the first (sim/wrap_remesh.py); ``--start PATH`` starts
from a saved state (``--save``) instead of the flat sheet.
Prints one line per subtask (outcome, fold angle at its edge, retained fold, wall time, physics
steps); ``--json`` prints one JSON object as the last line. ``--save PATH`` keeps the final sheet
state (numpy .npz: positions in the box frame, plastic bend per hinge, tear latch, taped
vertices); ``--still PNG`` saves a picture of the sheet round the box from two sides.

    python scripts/wrap_long_sides.py [--material medium] [--ids FT-1,CT1-1] [--layers collide]
    python scripts/wrap_long_sides.py --start runs/long.npz --ids CT1-5 --still end.png
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")  # the still renders offscreen, as the CLI does


from paperwrap.config import CellConfig
from paperwrap.sim.wrap_run import LONG_SIDE_IDS, SubtaskRecord, json_safe, run_sequence
from paperwrap.task import make_plan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--material", default="medium")
    ap.add_argument("--ids", default=",".join(LONG_SIDE_IDS))
    ap.add_argument("--layers", default="collide", choices=("collide", "slab", "none"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", default="")
    ap.add_argument("--start", default="", help="a saved sheet state (--save) to start from")
    ap.add_argument("--still", default="", help="PNG of the final sheet from two sides")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    cfg = CellConfig(material=args.material)
    plan = make_plan(cfg)
    ids = tuple(s.strip() for s in args.ids.split(",") if s.strip())

    def show(r: SubtaskRecord) -> None:
        if not args.json:
            print(
                f"{r.id:6s} {r.outcome:10s} fold {r.fold_angle_deg:5.1f}° retained "
                f"{r.retained_fold_deg:5.1f}° lift {r.edge_lift_mm:5.0f} mm wrinkle "
                f"{r.wrinkle_dihedral_rms_deg:4.1f}° tear ratio {r.peak_tear_ratio:5.2f} "
                f"{r.wall_s:5.0f} s {r.physics_steps} steps ({r.n_free} free vertices"
                f"{', self-collision' if r.self_collide else ''})",
                flush=True,
            )

    def remeshed(r) -> None:
        if not args.json:
            print(
                f"remeshed onto the ends' mesh: {r.shared_nodes} nodes kept, {r.new_nodes} "
                f"placed on the sheet, {r.kept_hinges} hinges carry a rest bend, "
                f"{r.dropped_bend:.3f} rad·m of bend dropped",
                flush=True,
            )

    start = None
    if args.start:
        from pathlib import Path

        from paperwrap.sim.wrap_starts import read_state

        start = read_state(Path(args.start))
    t0 = time.perf_counter()
    state, records = run_sequence(
        cfg, plan, ids, seed=args.seed, layers=args.layers, state=start, on_record=show,
        on_remesh=remeshed,
    )  # fmt: skip
    if args.save:
        from pathlib import Path

        from paperwrap.sim.wrap_starts import save_state

        save_state(Path(args.save), state)
    if args.still:
        import imageio.v3 as iio

        from paperwrap.sim.wrap_run import sheet_for_state
        from paperwrap.sim.wrap_view import sheet_still

        iio.imwrite(args.still, sheet_still(sheet_for_state(cfg, state), state))
        if not args.json:
            print(f"still: {args.still}")
    if args.json:
        out = {
            "paper": cfg.paper.name,
            "layers": args.layers,
            "wall_s": time.perf_counter() - t0,
            "subtasks": [r.as_dict() for r in records],
            "torn": state.torn,
        }
        print(json.dumps(json_safe(out)))


if __name__ == "__main__":
    main()
