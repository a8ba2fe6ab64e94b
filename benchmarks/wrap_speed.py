"""How long one wrap takes on one core: wall time against simulated time.

Runs `paperwrap wrap`'s work (experiments/wrap.run_wrap) once with video off, on the subtasks
that are on the whole sheet so far (the long sides), and prints per subtask its wall and
simulated seconds. The goal (issue 27): a whole wrap in ≤ 5 minutes of wall time.

    python benchmarks/wrap_speed.py [--setting scripted|learned|position-only] [--json]

``--json`` prints one JSON object as the last line: {"wall_s", "sim_s", "subtasks", ...}.
"""

from __future__ import annotations

import argparse
import json
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

from paperwrap.config import CellConfig
from paperwrap.experiments.wrap import SETTINGS, run_wrap


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--setting", default="scripted", choices=SETTINGS)
    ap.add_argument("--material", default="medium")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)  # one core, as the goal states
    res, _ = run_wrap(
        CellConfig(material=args.material), setting=args.setting, allow_stale=True,
        progress=False,
    )  # fmt: skip
    sim = sum(s.sim_s for s in res.subtasks)
    rows = [
        {"id": s.id, "outcome": s.outcome, "wall_s": s.wall_s, "sim_s": s.sim_s}
        for s in res.subtasks
    ]
    if not args.json:
        for r in rows:
            w, t = r["wall_s"], r["sim_s"]
            print(f"{r['id']:6s} {r['outcome']:16s} wall {w:6.1f} s  sim {t:5.1f} s")
        print(f"total: wall {res.wall_s:.1f} s, simulated {sim:.1f} s "
              f"({sim / res.wall_s:.2f}x realtime), {len(rows)} subtasks")  # fmt: skip
    if args.json:
        print(json.dumps({
            "wall_s": res.wall_s, "sim_s": sim, "subtasks": len(rows),
            "realtime_factor": sim / res.wall_s, "setting": args.setting,
            "paper": args.material, "per_subtask": rows,
        }))  # fmt: skip


if __name__ == "__main__":
    main()
