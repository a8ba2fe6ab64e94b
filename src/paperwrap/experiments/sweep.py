"""`paperwrap sweep`: the premise, measured with the real environments.

The scripted nominal trajectory is followed with fixed gains while the target force f_r is
spread over [0, f_max] (FT, CT1), or the position-gain scale over its range (CT2, which has no
force axis), per subtask and paper, several seeds each. Every row counts the outcomes the
environment read off the simulated sheet. A lateral offset of the fold's end point probes the
paper's other cause of tears (misalignment); every row carries `offset_mm`.

The force gain Kp_f is a second fixed axis (`force_gains`, normalised, rows carry `kf` and
`kp_force`): it sets how fast the force loop drives the tool, and so how hard a press meets the
face. `premise_bands` reads the paper's premise off the rows: the smallest f_r mostly fails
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

__all__ = [
    "PremiseBand",
    "SweepRow",
    "premise_bands",
    "premise_goals",
    "premise_json",
    "premise_windows",
    "rows_json",
    "run_sweep",
    "save_plot",
    "save_windows_plot",
]

# Fixed gains of the sweep, normalised: position gains at 3/4 of their log range, force gains
# at the middle. Chosen once, before any sweep was run, and not changed to shape a table.
KP_FIXED = 0.5
KF_FIXED = 0.0


# The premise sweep (`paperwrap sweep --premise`, issue 24's protocol): these subtasks on every
# paper, these target forces at each phase's middle gains (normalised 0), aligned, plus FT-1 at
# PREMISE_MISALIGNMENT_MM on every level.
PREMISE_SUBTASKS = ("FT-1", "FT-3", "CT1-1", "CT1-2", "CT1-5", "CT2-1")
PREMISE_F_R = (0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 11.0, 15.0, 20.0, 25.0)  # N
PREMISE_RUNS = 5
PREMISE_MISALIGNMENT_MM = 20.0
PREMISE_GAIN = 0.0  # normalised: the middle of the log range of Kp_p and of Kp_f
# Force tracking: the mean from this long after the first contact, the peak within it.
CONTACT_SETTLE_S = 0.3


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
    # Force tracking (see _episode): mean over the runs whose contact lasted CONTACT_SETTLE_S,
    # of the wrist force along the desired-force direction after that; None if none did.
    force_mean: float | None = None
    # Mean over the runs with contact of the largest wrist-force norm in its first
    # CONTACT_SETTLE_S; None without contact.
    force_peak: float | None = None
    short: int = 0  # runs whose contact lasted less than CONTACT_SETTLE_S (or never came)


def _episode(args: tuple) -> dict:
    """One episode at fixed gains: its outcome, whether it stopped on the force limit, and the
    force it held (read at every physics step of the control loop).

    First contact is the first physics step at which the grasp holds the sheet or a pad or
    fingertip geom touches anything (MuJoCo's contacts, read as one array); the force along
    the desired-force direction is the filtered wrist force in the world projected on f_idl's
    direction of the policy step (the task's fallback direction where f_r is 0).
    """
    subtask, paper, level, offset, seed, kp_axis, kf = args[:7]
    kp_fixed = args[7] if len(args) > 7 else KP_FIXED
    variation = args[8] if len(args) > 8 else None
    from paperwrap.envs import PaperWrapEnv

    config: dict = {"nominal_lateral_offset": offset}
    if variation is not None:
        config["variation"] = {"scale": variation}
    env = PaperWrapEnv(subtask=subtask, material=paper, config=config)
    try:
        env.reset(seed=seed)
        cell = env.cell
        tool = cell._pad_geoms
        dt = env.dt
        settle = round(CONTACT_SETTLE_S / dt)
        rec = {"t": 0, "limit": 0, "contact": None, "peak": 0.0, "sum": 0.0, "n": 0}
        direction = env._fallback_direction(cell.tcp_pose()[:3, 3])
        physics_step = cell.step

        def step(n: int = 1) -> None:
            physics_step(n)
            for _ in range(n):
                rec["t"] += 1
                if rec["t"] > rec["limit"]:
                    continue  # the release and settling after the episode, not the slide
                if rec["contact"] is None:
                    d = cell.data
                    if cell.grasp_active() or np.isin(d.contact.geom[: d.ncon], tool).any():
                        rec["contact"] = rec["t"]
                    else:
                        continue
                f = cell.wrench_world()
                since = rec["t"] - rec["contact"]
                if since < settle:
                    rec["peak"] = max(rec["peak"], float(np.linalg.norm(f)))
                else:
                    rec["sum"] += float(f @ direction)
                    rec["n"] += 1

        cell.step = step  # the env drives the cell through this attribute
        a = np.zeros(13, dtype=np.float32)
        a[:6] = level if kp_axis else kp_fixed
        a[6:12] = kf
        a[12] = -1.0 if kp_axis else level
        while True:
            rec["limit"] = rec["t"] + env.substeps
            *_, terminated, truncated, info = env.step(a)
            f_idl = np.asarray(info["f_idl"], dtype=float)
            norm = float(np.linalg.norm(f_idl))
            direction = (
                f_idl / norm if norm > 1e-9 else env._fallback_direction(cell.tcp_pose()[:3, 3])
            )
            if terminated or truncated:
                held = rec["contact"] is not None and rec["n"] > 0
                return {
                    "outcome": info["outcome"],
                    "force_stop": bool(info["force_stop"]),
                    "force_mean": rec["sum"] / rec["n"] if held else None,
                    "force_peak": rec["peak"] if rec["contact"] is not None else None,
                    "short": not held,
                }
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
    f_r_levels: list[float] | None = None,
    kp_fixed: float = KP_FIXED,
    offset_subtasks: tuple[str, ...] | None = None,
    variation_scale: float | None = None,
) -> list[SweepRow]:
    """All combinations; returns one row per (subtask, paper, level, offset, force gain).

    ``variation_scale``: the environments' EnvConfig.variation.scale (None: its default; the
    premise sweep uses 0, the paper's physics without what the planner cannot see).

    ``f_r_levels``: target forces [N] in place of ``levels`` evenly spaced ones (CT2 keeps
    ``levels`` over its kp scale). ``offset_subtasks``: the fold subtasks that also run the
    non-zero offsets (default: every fold subtask).
    """
    from tqdm import tqdm

    from paperwrap.config.env import EnvConfig
    from paperwrap.envs.actions import ActionMap

    for kf in force_gains:
        if not -1.0 <= kf <= 1.0:
            raise ValueError(f"force gain {kf} must be a normalised action value in [-1, 1]")
    env_cfg = EnvConfig()
    f_max = env_cfg.f_max
    action_map = ActionMap(env_cfg)
    kp_grid = np.linspace(-1.0, 1.0, levels)
    if f_r_levels is not None:
        for f in f_r_levels:
            if not 0.0 <= f <= f_max:
                raise ValueError(f"target force {f} N outside [0, f_max = {f_max} N]")
        f_grid = np.array([2.0 * f / f_max - 1.0 for f in f_r_levels])
    else:
        f_grid = kp_grid
    jobs, keys = [], []
    for subtask in subtasks:
        kind = subtask_scene(subtask).kind  # a clear error for unknown or unsimulated ids
        kp_axis = kind == "pinch"
        grid = kp_grid if kp_axis else f_grid
        offs = [0.0]
        if kind == "fold" and (offset_subtasks is None or subtask in offset_subtasks):
            offs = offsets_mm
        for paper in papers:
            for kf in [KF_FIXED] if kp_axis else force_gains:
                for level in grid:
                    for off in offs:
                        for r in range(runs):
                            job = (subtask, paper, float(level), off / 1e3, seed + r, kp_axis,
                                   kf, kp_fixed, variation_scale)  # fmt: skip
                            jobs.append(job)
                            keys.append((subtask, paper, float(level), off, float(kf)))
    # Spawned workers: a caller may hold torch's thread pool, which a forked child can deadlock on.
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        outcomes = list(
            tqdm(pool.map(_episode, jobs), total=len(jobs), desc="sweep", disable=not progress)
        )
    rows: dict[tuple, list[dict]] = {}
    for key, result in zip(keys, outcomes, strict=True):
        rows.setdefault(key, []).append(result)
    out = []
    for (subtask, paper, level, off, kf), results in rows.items():
        outs = [r["outcome"] for r in results]
        n = len(outs)
        kp_axis = subtask_scene(subtask).kind == "pinch"
        means = [r["force_mean"] for r in results if r["force_mean"] is not None]
        peaks = [r["force_peak"] for r in results if r["force_peak"] is not None]
        out.append(
            SweepRow(
                subtask=subtask,
                paper=paper,
                f_r=0.0 if kp_axis else round(0.5 * (level + 1.0) * f_max, 3),
                kp_scale=round(0.5 * (level + 1.0), 3)
                if kp_axis
                else round(0.5 * (kp_fixed + 1.0), 3),
                offset_mm=off,
                kf=kf,
                kp_force=float(action_map.gains(np.full(13, kf))[0].kp_force[0]),
                runs=n,
                success=outs.count("success") / n,
                tear=outs.count("tear") / n,
                wrinkle=outs.count("wrinkle") / n,
                no_crease=outs.count("no_crease") / n,
                not_reached=outs.count("not_reached") / n,
                force_stop=sum(r["force_stop"] for r in results) / n,
                force_mean=float(np.mean(means)) if means else None,
                force_peak=float(np.mean(peaks)) if peaks else None,
                short=sum(r["short"] for r in results),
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
    """The paper's premise read off one (subtask, paper, force gain) series of aligned rows."""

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


# ---------------------------------------------------------------------- the premise protocol
_ROW_KEYS = (
    "subtask",
    "paper",
    "offset_mm",
    "f_r",
    "runs",
    "success",
    "tear",
    "wrinkle",
    "no_crease",
    "not_reached",
    "force_stop",
    "force_mean",
    "force_peak",
    "short",
)


def premise_windows(rows: list[SweepRow]) -> list[dict]:
    """Per force subtask and paper, aligned rows: f_low, the smallest swept f_r whose success is
    above ½, and f_high the largest (both None where no level mostly succeeds)."""
    out = []
    aligned = [r for r in rows if r.offset_mm == 0.0 and not r.subtask.startswith("CT2")]
    for subtask, paper in sorted({(r.subtask, r.paper) for r in aligned}):
        ok = [
            r.f_r for r in aligned if (r.subtask, r.paper) == (subtask, paper) and r.success > 0.5
        ]
        out.append(
            {
                "subtask": subtask,
                "paper": paper,
                "f_low": min(ok) if ok else None,
                "f_high": max(ok) if ok else None,
            }
        )
    return out


def premise_json(rows: list[SweepRow], f_max: float) -> dict:
    """The premise sweep's JSON: f_max, the rows (issue 24's keys) and the windows."""
    return {
        "f_max": f_max,
        "rows": [{k: getattr(r, k) for k in (*_ROW_KEYS, "kp_scale")} for r in rows],
        "windows": premise_windows(rows),
    }


def premise_goals(rows: list[SweepRow]) -> list[tuple[str, bool, str]]:
    """Issue 24's goals read off the premise rows: (goal, met, what was measured)."""
    aligned = [r for r in rows if r.offset_mm == 0.0]
    win = {(w["subtask"], w["paper"]): w for w in premise_windows(rows)}

    def series(sub, paper):
        return sorted(
            (r for r in aligned if (r.subtask, r.paper) == (sub, paper)), key=lambda r: r.f_r
        )

    papers = [p for p in ("thin", "medium", "thick") if any(r.paper == p for r in rows)]
    ct1 = sorted({r.subtask for r in aligned if r.subtask.startswith("CT1")})
    goals = []
    for sub in ct1:
        zero = [series(sub, p)[0] for p in papers]
        goals.append(
            (
                f"{sub}: f_r = 0 mostly fails with no crease, every paper",
                all(z.f_r == 0 and z.no_crease >= 0.5 for z in zero),
                ", ".join(f"{z.paper} {z.no_crease:.0%}" for z in zero),
            )
        )
        lows = [win[(sub, p)]["f_low"] for p in papers]
        goals.append(
            (
                f"{sub}: some f_r mostly succeeds and f_low >= 1 N, every paper",
                all(f is not None and f >= 1.0 for f in lows),
                ", ".join(f"{p} {f}" for p, f in zip(papers, lows, strict=True)),
            )
        )
        ordered = (
            all(f is not None for f in lows)
            and lows == sorted(lows)
            and len(set(lows)) == len(lows)
        )
        goals.append((f"{sub}: f_low ordered thin < medium < thick", ordered, str(lows)))
        for p in ("thin", "medium"):
            if p in papers:
                dmg = [r for r in series(sub, p) if r.f_r <= 20 and r.tear + r.wrinkle > 0.5]
                goals.append(
                    (
                        f"{sub} {p}: some f_r <= 20 N mostly tears or wrinkles",
                        bool(dmg),
                        f"{dmg[0].f_r} N" if dmg else "none",
                    )
                )
        if "medium" in papers:
            w = win[(sub, "medium")]
            width = None if w["f_low"] is None else w["f_high"] - w["f_low"]
            goals.append(
                (
                    f"{sub} medium: window >= 4 N wide",
                    width is not None and width >= 4.0,
                    f"{width} N",
                )
            )
    ft = [series("FT-1", p)[-1] for p in papers if series("FT-1", p)]
    if ft:
        goals.append(
            (
                "FT-1: the 25 N row mostly tears or wrinkles, every paper",
                all(r.f_r == 25.0 and r.tear + r.wrinkle > 0.5 for r in ft),
                ", ".join(f"{r.paper} {r.tear + r.wrinkle:.0%}" for r in ft),
            )
        )
    for p in ("thin", "medium"):
        mis = [r for r in rows if r.subtask == "FT-1" and r.paper == p and r.offset_mm > 0]
        if mis:
            hit = [r for r in mis if r.tear > 0.5]
            goals.append(
                (
                    f"FT-1 {p}: misaligned rows mostly tear at some level",
                    bool(hit),
                    f"{hit[0].f_r} N" if hit else f"max tear {max(r.tear for r in mis):.0%}",
                )
            )
    track = [r for r in aligned if r.subtask.startswith("CT1") and 2.0 <= r.f_r <= 15.0]
    good = [
        r
        for r in track
        if r.force_mean is not None
        and r.force_peak is not None
        and abs(r.force_mean - r.f_r) <= 0.3 * r.f_r
        and r.force_peak <= 1.5 * r.f_r + 3.0
    ]
    goals.append(
        (
            "CT1 tracking: >= 80 % of rows with 2 <= f_r <= 15 N track (mean within 30 %, "
            "peak <= 1.5 f_r + 3 N)",
            bool(track) and len(good) >= 0.8 * len(track),
            f"{len(good)} of {len(track)} rows",
        )
    )
    return goals


def save_windows_plot(rows: list[SweepRow], path: Path) -> Path:
    """The success windows per subtask (rows) and paper (colours), with the paper's learned CT1
    forces marked for comparison (not a target)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    wins = premise_windows(rows)
    subs = sorted({w["subtask"] for w in wins})
    colours = {"thin": "tab:blue", "medium": "tab:green", "thick": "tab:red"}
    offset = {"thin": -0.25, "medium": 0.0, "thick": 0.25}
    fig, ax = plt.subplots(figsize=(8, 0.6 * len(subs) + 1.5))
    for i, sub in enumerate(subs):
        for w in (w for w in wins if w["subtask"] == sub):
            y = i + offset.get(w["paper"], 0.0)
            if w["f_low"] is None:
                ax.plot([0], [y], "x", color=colours.get(w["paper"], "k"))
            else:
                ax.plot(  # widened by 0.15 N so that a one-level window shows
                    [w["f_low"] - 0.15, w["f_high"] + 0.15],
                    [y, y],
                    lw=6,
                    solid_capstyle="butt",
                    color=colours.get(w["paper"], "k"),
                )
    for p, f in (("thin", 3.63), ("medium", 4.96), ("thick", 10.15)):
        ax.axvline(f, color=colours[p], ls=":", lw=1)
    ax.set_yticks(range(len(subs)), subs)
    ax.set_xlabel(
        "target force f_r [N] (bars: mostly succeeds; x: no level does; dotted: the "
        "paper's learned CT1 force)"
    )
    ax.set_xlim(-0.5, 25.5)
    for p, c in colours.items():
        ax.plot([], [], color=c, lw=6, label=p)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
