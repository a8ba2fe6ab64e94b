"""`paperwrap sweep`: the premise, measured with the real environments.

The scripted nominal trajectory is followed with fixed gains while the target force f_r is
spread over [0, f_max] (FT, CT1), or the position-gain scale over its range (CT2, which has no
force axis), per subtask and paper, several seeds each. Every row counts the outcomes the
environment read off the simulated sheet. A lateral offset of the fold's end point probes the
seed's other cause of tears (misalignment); every row carries `offset_mm`.
"""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from paperwrap.envs.subtasks import subtask_scene

__all__ = ["SweepRow", "run_sweep", "save_plot"]

# Fixed gains of the sweep, normalised: position gains at 3/4 of their log range, force gains
# at the middle. Chosen once, before any sweep was run, and not changed to shape a table.
KP_FIXED = 0.5
KF_FIXED = 0.0


@dataclass
class SweepRow:
    subtask: str
    paper: str
    f_r: float
    kp_scale: float
    offset_mm: float
    runs: int
    success: float
    tear: float
    wrinkle: float
    no_crease: float
    not_reached: float


def _episode(args: tuple) -> str:
    subtask, paper, level, offset, seed, kp_axis = args
    from paperwrap.envs import PaperWrapEnv

    env = PaperWrapEnv(subtask=subtask, material=paper, config={"nominal_lateral_offset": offset})
    try:
        env.reset(seed=seed)
        a = np.zeros(13, dtype=np.float32)
        a[:6] = level if kp_axis else KP_FIXED
        a[6:12] = KF_FIXED
        a[12] = -1.0 if kp_axis else level
        while True:
            *_, terminated, truncated, info = env.step(a)
            if terminated or truncated:
                return info["outcome"]
    finally:
        env.close()


def run_sweep(
    subtasks: list[str],
    papers: list[str],
    levels: int,
    runs: int,
    offsets_mm: list[float],
    *,
    workers: int = 2,
    seed: int = 1000,
    progress: bool = True,
) -> list[SweepRow]:
    """All combinations; returns one row per (subtask, paper, level, offset)."""
    from tqdm import tqdm

    from paperwrap.config.env import EnvConfig

    f_max = EnvConfig().f_max
    grid = np.linspace(-1.0, 1.0, levels)
    jobs, keys = [], []
    for subtask in subtasks:
        kind = subtask_scene(subtask).kind  # a clear error for unknown or unsimulated ids
        kp_axis = kind == "pinch"
        for paper in papers:
            for level in grid:
                for off in offsets_mm if kind == "fold" else [0.0]:
                    for r in range(runs):
                        jobs.append((subtask, paper, float(level), off / 1e3, seed + r, kp_axis))
                        keys.append((subtask, paper, float(level), off))
    with ProcessPoolExecutor(max_workers=workers) as pool:
        outcomes = list(
            tqdm(pool.map(_episode, jobs), total=len(jobs), desc="sweep", disable=not progress)
        )
    rows: dict[tuple, list[str]] = {}
    for key, outcome in zip(keys, outcomes, strict=True):
        rows.setdefault(key, []).append(outcome)
    out = []
    for (subtask, paper, level, off), outs in rows.items():
        n = len(outs)
        kp_axis = subtask_scene(subtask).kind == "pinch"
        out.append(
            SweepRow(
                subtask=subtask,
                paper=paper,
                f_r=0.0 if kp_axis else round(0.5 * (level + 1.0) * f_max, 3),
                kp_scale=round(0.5 * (level + 1.0), 3)
                if kp_axis
                else round(0.5 * (KP_FIXED + 1.0), 3),
                offset_mm=off,
                runs=n,
                success=outs.count("success") / n,
                tear=outs.count("tear") / n,
                wrinkle=outs.count("wrinkle") / n,
                no_crease=outs.count("no_crease") / n,
                not_reached=outs.count("not_reached") / n,
            )
        )
    return out


def save_plot(rows: list[SweepRow], path: Path) -> Path:
    """Outcome fractions against f_r (or kp scale), one panel per subtask and paper."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(r.subtask, r.paper) for r in rows if r.offset_mm == 0.0})
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.2), squeeze=False)
    for ax, (subtask, paper) in zip(axes[0], panels, strict=True):
        sel = sorted(
            (r for r in rows if (r.subtask, r.paper) == (subtask, paper) and r.offset_mm == 0),
            key=lambda r: (r.f_r, r.kp_scale),
        )
        x = [r.kp_scale if subtask.startswith("CT2") else r.f_r for r in sel]
        for name in ("success", "tear", "wrinkle", "no_crease", "not_reached"):
            ax.plot(x, [getattr(r, name) for r in sel], marker="o", label=name)
        ax.set_title(f"{subtask}, {paper}")
        ax.set_xlabel("kp scale" if subtask.startswith("CT2") else "f_r [N]")
        ax.set_ylim(-0.05, 1.05)
    axes[0][0].set_ylabel("fraction of runs")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def rows_json(rows: list[SweepRow], f_max: float) -> str:
    return json.dumps({"f_max": f_max, "rows": [asdict(r) for r in rows]})
