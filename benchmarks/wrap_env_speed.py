"""What training on the whole sheet costs: policy steps per second of the long-side subtasks
started from the wrap (their regions of the whole sheet, EnvConfig start "wrap") against the
same subtasks' patch scenes (start "chained"), in one run on one core.

Random actions, full paper physics, hybrid control, IK and safety; a new episode when one ends
(resets timed apart). The start states are built first (cached; minutes on a cold cache).

    python benchmarks/wrap_env_speed.py [--steps N] [--subtasks FT-1,CT1-2,FT-2] [--json]

``--json`` prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from paperwrap.envs import PaperWrapEnv

STILL = {"box_shift": 0.0, "box_yaw": 0.0}


def _rate(subtask: str, start: str, steps: int) -> dict:
    env = PaperWrapEnv(subtask=subtask, config={"start": start, "randomization": STILL})
    rng = np.random.default_rng(0)
    t_reset = t_step = 0.0
    n = 0
    t0 = time.perf_counter()
    env.reset(seed=0)
    t_reset += time.perf_counter() - t0
    while n < steps:
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        t_step += time.perf_counter() - t0
        n += 1
        if term or trunc:
            t0 = time.perf_counter()
            env.reset(seed=n)
            t_reset += time.perf_counter() - t0
    free = int((~env.cell.cm.patch.pinned & ~env.cell.cm.patch.held).sum())
    env.close()
    return {"steps_per_s": n / t_step, "reset_s": t_reset, "free_vertices": free}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--subtasks", default="FT-1,CT1-2,FT-2")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    rows = []
    for sid in args.subtasks.split(","):
        patch = _rate(sid, "chained", args.steps)
        whole = _rate(sid, "wrap", args.steps)
        row = {"subtask": sid, "patch": patch, "wrap": whole,
               "ratio": whole["steps_per_s"] / patch["steps_per_s"]}  # fmt: skip
        rows.append(row)
        if not args.json:
            print(
                f"{sid:6s} patch {patch['steps_per_s']:6.1f} steps/s ({patch['free_vertices']} "
                f"free vertices)  wrap region {whole['steps_per_s']:6.1f} steps/s "
                f"({whole['free_vertices']})  ratio {row['ratio']:.2f}",
                flush=True,
            )
    if args.json:
        print(json.dumps({"steps": args.steps, "rows": rows}))


if __name__ == "__main__":
    main()
