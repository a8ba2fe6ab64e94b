"""`paperwrap sweep`: the premise, measured with the real environments.

The scripted nominal trajectory is followed with fixed gains while the target force f_r is
spread over [0, f_max] (FT, CT1), or the position-gain scale over its range (CT2, which has no
force axis), per subtask and paper, several seeds each. Every row counts the outcomes the
environment read off the simulated sheet. A lateral offset of the fold's end point probes the
seed's other cause of tears (misalignment); every row carries `offset_mm`.

The force gain Kp_f is a second fixed axis (`force_gains`, normalised, rows carry `kf` and
`kp_force`): it sets how fast the force loop drives the tool, and so how hard a press meets the
face. `premise_bands` reads the seed's premise off the rows: the smallest f_r mostly fails
without a tear, the largest mostly tears or wrinkles (or hits the force limit), and some f_r in
between mostly succeeds; and each series' success window, the f_r range that mostly succeeds,
which is how the force a paper needs is compared across papers.
"""

from __future__ import annotations

import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from paperwrap.envs.subtasks import subtask_scene

__all__ = ["PremiseBand", "SweepRow", "premise_bands", "rows_json", "run_sweep", "save_plot"]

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
    kf: float  # normalised force gain of the row (fixed across its f_r levels)
    kp_force: float  # the same in m/(N·s)
    runs: int
    success: float
    tear: float
    wrinkle: float
    no_crease: float
    not_reached: float
    force_stop: float = 0.0  # of the runs: ended on the force limit (counted as not reached)


def _episode(args: tuple) -> tuple[str, bool]:
    subtask, paper, level, offset, seed, kp_axis, kf = args
    from paperwrap.envs import PaperWrapEnv

    env = PaperWrapEnv(subtask=subtask, material=paper, config={"nominal_lateral_offset": offset})
    try:
        env.reset(seed=seed)
        a = np.zeros(13, dtype=np.float32)
        a[:6] = level if kp_axis else KP_FIXED
        a[6:12] = kf
        a[12] = -1.0 if kp_axis else level
        while True:
            *_, terminated, truncated, info = env.step(a)
            if terminated or truncated:
                return info["outcome"], bool(info["force_stop"])
    finally:
        env.close()


def run_sweep(
    subtasks: list[str],
    papers: list[str],
    levels: int,
    runs: int,
    offsets_mm: list[float],
    *,
    force_gains: list[float] = (KF_FIXED,),
    workers: int = 2,
    seed: int = 1000,
    progress: bool = True,
) -> list[SweepRow]:
    """All combinations; returns one row per (subtask, paper, level, offset, force gain)."""
    from tqdm import tqdm

    from paperwrap.config.env import EnvConfig
    from paperwrap.envs.actions import ActionMap

    for kf in force_gains:
        if not -1.0 <= kf <= 1.0:
            raise ValueError(f"force gain {kf} must be a normalised action value in [-1, 1]")
    env_cfg = EnvConfig()
    f_max = env_cfg.f_max
    action_map = ActionMap(env_cfg)
    grid = np.linspace(-1.0, 1.0, levels)
    jobs, keys = [], []
    for subtask in subtasks:
        kind = subtask_scene(subtask).kind  # a clear error for unknown or unsimulated ids
        kp_axis = kind == "pinch"
        for paper in papers:
            for kf in [KF_FIXED] if kp_axis else force_gains:
                for level in grid:
                    for off in offsets_mm if kind == "fold" else [0.0]:
                        for r in range(runs):
                            job = (subtask, paper, float(level), off / 1e3, seed + r, kp_axis, kf)
                            jobs.append(job)
                            keys.append((subtask, paper, float(level), off, float(kf)))
    # Spawned workers: a caller may hold torch's thread pool, which a forked child can deadlock on.
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        outcomes = list(
            tqdm(pool.map(_episode, jobs), total=len(jobs), desc="sweep", disable=not progress)
        )
    rows: dict[tuple, list[tuple[str, bool]]] = {}
    for key, result in zip(keys, outcomes, strict=True):
        rows.setdefault(key, []).append(result)
    out = []
    for (subtask, paper, level, off, kf), results in rows.items():
        outs = [outcome for outcome, _ in results]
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
                kf=kf,
                kp_force=float(action_map.gains(np.full(13, kf))[0].kp_force[0]),
                runs=n,
                success=outs.count("success") / n,
                tear=outs.count("tear") / n,
                wrinkle=outs.count("wrinkle") / n,
                no_crease=outs.count("no_crease") / n,
                not_reached=outs.count("not_reached") / n,
                force_stop=sum(stop for _, stop in results) / n,
            )
        )
    return out


def save_plot(rows: list[SweepRow], path: Path) -> Path:
    """Outcome fractions against f_r (or kp scale), one panel per subtask, paper and kf."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(r.subtask, r.paper, r.kf) for r in rows if r.offset_mm == 0.0})
    ncol = min(len(panels), 6)
    nrow = -(-len(panels) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 3.0 * nrow), squeeze=False)
    for ax in axes.flat[len(panels) :]:
        ax.axis("off")
    for ax, (subtask, paper, kf) in zip(axes.flat, panels, strict=False):
        sel = sorted(
            (
                r
                for r in rows
                if (r.subtask, r.paper, r.kf) == (subtask, paper, kf) and r.offset_mm == 0
            ),
            key=lambda r: (r.f_r, r.kp_scale),
        )
        x = [r.kp_scale if subtask.startswith("CT2") else r.f_r for r in sel]
        for name in ("success", "tear", "wrinkle", "no_crease", "not_reached"):
            ax.plot(x, [getattr(r, name) for r in sel], marker="o", label=name)
        title = f"{subtask}, {paper}" + ("" if subtask.startswith("CT2") else f", kf {kf:+.1f}")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("kp scale" if subtask.startswith("CT2") else "f_r [N]")
        ax.set_ylim(-0.05, 1.05)
    axes[0][0].set_ylabel("fraction of runs")
    axes.flat[min(len(panels), ncol) - 1].legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


@dataclass
class PremiseBand:
    """The seed's premise read off one (subtask, paper, force gain) series of aligned rows."""

    subtask: str
    paper: str
    kf: float
    low_fails: bool  # smallest f_r: mostly (> ½) neither success nor tear (slack, no crease)
    high_damages: bool  # largest f_r: mostly tear, wrinkle or a stop on the force limit
    middle_succeeds: bool  # some f_r strictly between: mostly success
    best_f_r: float  # the f_r with the most successes
    best_success: float
    # The success window: the smallest and the largest f_r that mostly (> ½) succeed, None
    # where none does. Its low end is the force the paper needs (a thick end flap creases
    # only under a pull), its high end the force it takes.
    f_low: float | None = None
    f_high: float | None = None

    @property
    def band(self) -> bool:
        return self.low_fails and self.high_damages and self.middle_succeeds


def premise_bands(rows: list[SweepRow]) -> list[PremiseBand]:
    """One verdict per force series (FT and CT1 rows with offset 0)."""
    out = []
    aligned = [r for r in rows if r.offset_mm == 0.0 and not r.subtask.startswith("CT2")]
    for subtask, paper, kf in sorted({(r.subtask, r.paper, r.kf) for r in aligned}):
        sel = sorted(
            (r for r in aligned if (r.subtask, r.paper, r.kf) == (subtask, paper, kf)),
            key=lambda r: r.f_r,
        )
        if len(sel) < 3:
            continue
        low, high, middle = sel[0], sel[-1], sel[1:-1]
        best = max(sel, key=lambda r: r.success)
        window = [r.f_r for r in sel if r.success > 0.5]
        out.append(
            PremiseBand(
                subtask=subtask,
                paper=paper,
                kf=kf,
                low_fails=low.success + low.tear < 0.5,
                # At the largest force the tool tears, wrinkles, or stops on the force limit
                # before the end (the outcome then says not reached; the row counts the stops).
                high_damages=high.tear + high.wrinkle + high.force_stop > 0.5,
                middle_succeeds=any(r.success > 0.5 for r in middle),
                best_f_r=best.f_r,
                best_success=best.success,
                f_low=min(window) if window else None,
                f_high=max(window) if window else None,
            )
        )
    return out


def rows_json(rows: list[SweepRow], f_max: float) -> str:
    premise = [{**asdict(b), "band": b.band} for b in premise_bands(rows)]
    return json.dumps({"f_max": f_max, "rows": [asdict(r) for r in rows], "premise": premise})
