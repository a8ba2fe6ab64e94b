"""Crease windows at ±50 % of each unsourced constant of the pressing crease model (issue 24).

The model (paperwrap.sim.crease) has two constants without a published number: the crease
width in sheet thicknesses and the time constant of the load filter. For each setting (both at
their values, then each at ×0.5 and ×1.5) this runs the premise sweep's episodes of the given
subtasks on thin, medium and thick paper at the premise sweep's target forces and gains (each
phase's middle gains, scripted nominal, variation off) under PAPERWRAP_CREASE=pressing, and
reports each window: f_low and f_high, the smallest and largest swept f_r whose success is
above 0.5, with the fractions that tore (the fold line cracks past the full-crease load, which
the crease width scales too).

    python scripts/crease_sensitivity.py [--subtasks CT1-1,CT1-2,CT1-5] [--runs 5] [--json]

The scales reach the sweep's worker processes as $PAPERWRAP_CREASE_WIDTH_SCALE and
$PAPERWRAP_CREASE_TAU_SCALE (paperwrap.sim.crease.crease_constants); about 20 minutes for the
three CT1 probes at 5 runs on two cores.
"""

from __future__ import annotations

import argparse
import json
import os
import time

PAPERS = ("thin", "medium", "thick")


SETTINGS = (  # name, crease width scale, load filter scale
    ("nominal", 1.0, 1.0),
    ("crease width x0.5", 0.5, 1.0),
    ("crease width x1.5", 1.5, 1.0),
    ("load filter x0.5", 1.0, 0.5),
    ("load filter x1.5", 1.0, 1.5),
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--subtasks", default="CT1-1,CT1-2,CT1-5", help="comma-separated CT1 subtasks")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    args = ap.parse_args()
    os.environ["PAPERWRAP_CREASE"] = "pressing"
    from tqdm import tqdm

    from paperwrap.experiments.sweep import (
        PREMISE_F_R,
        PREMISE_GAIN,
        premise_windows,
        run_sweep,
    )
    from paperwrap.sim.crease import crease_constants

    subtasks = args.subtasks.split(",")
    table = []
    t0 = time.time()
    for name, width_scale, tau_scale in tqdm(SETTINGS, desc="settings"):
        os.environ["PAPERWRAP_CREASE_WIDTH_SCALE"] = str(width_scale)
        os.environ["PAPERWRAP_CREASE_TAU_SCALE"] = str(tau_scale)
        width, tau = crease_constants()
        rows = run_sweep(
            subtasks, list(PAPERS), len(PREMISE_F_R), args.runs, [0.0], workers=args.workers,
            f_r_levels=list(PREMISE_F_R), kp_fixed=PREMISE_GAIN, progress=False,
            variation_scale=0.0,
        )  # fmt: skip
        for w in premise_windows(rows):
            mine = [r for r in rows if r.subtask == w["subtask"] and r.paper == w["paper"]]
            torn = [r.f_r for r in mine if r.tear > 0.5]
            w = {
                "setting": name, "crease_width_per_t": width, "load_time_constant": tau, **w,
                "f_tear": min(torn) if torn else None,
                "success": [round(r.success, 2) for r in mine],
            }  # fmt: skip
            table.append(w)
            tqdm.write(f"{name:20s} {w['subtask']} {w['paper']:6s} f_low {w['f_low']} f_high "
                       f"{w['f_high']} mostly tears from {w['f_tear']}")  # fmt: skip
    print(f"{time.time() - t0:.0f} s")
    if args.json:
        print(json.dumps({"f_r": list(PREMISE_F_R), "runs": args.runs, "windows": table}))


if __name__ == "__main__":
    main()
