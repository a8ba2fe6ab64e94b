"""The whole wrap on one sheet, run by the learned system, a baseline or the scripted expert.

Each subtask of the plan runs on its region of the whole sheet (sim/wrap_region.py) from what
its predecessors left, the turntable turning between them (sim/wrap_run.working_config). With
a policy setting it runs as an environment episode (envs.PaperWrapEnv on the region): the IL
nominal's phase net estimates the phase every n_IL steps and its skill net gives the via-point;
the estimated phase picks the RL policy that acts (the plan's per-subtask policy where one
exists and the estimate names the subtask's own phase), so a misclassified phase acts as it
would on the robot. The control mode (the selection matrix) is the subtask's.

So far the long sides (`sim.wrap_run.LONG_SIDE_IDS`): the ends are not on the whole sheet yet
(docs/notes/2026-12-22-whole-sheet.md), and the wrap's success is read over those.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from paperwrap.config import CellConfig
from paperwrap.config.phases import PHASE_OF_KIND
from paperwrap.sim.wrap_run import (
    LONG_SIDE_IDS,
    json_safe,
    run_subtask,
    subtask_region,
    working_config,
)
from paperwrap.sim.wrap_sheet import WrapSheet, WrapSheetState
from paperwrap.task import make_plan
from paperwrap.task.plan import Subtask, WrapPlan

__all__ = [
    "SETTINGS",
    "SubtaskResult",
    "WrapError",
    "WrapResult",
    "face_coverage",
    "run_wrap",
    "wrap_policies",
]

SETTINGS = ("learned", "position-only", "scripted")
# Fraction of a face the sheet must cover for the face to count as covered.
COVERED = 0.95
# A face cell [m] is covered where the sheet passes through it no further than _COVER_GAP in
# front of the face (a flap standing a little off) nor _COVER_BEHIND behind it (the contact).
_CELL = 0.005
_COVER_GAP = 0.03
_COVER_BEHIND = 0.001


class WrapError(ValueError):
    """A wrap that cannot start: what is wrong and what to do."""


@dataclass(frozen=True)
class SubtaskResult:
    id: str
    phase: str
    outcome: str  # success, tear, wrinkle, no_crease, not_reached (the environments' words)
    success: bool
    phase_accuracy: float | None  # the phase net's estimates that name the subtask's phase
    peak_force_n: float  # largest measured wrist force over the subtask
    steps: int  # policy steps (0: the scripted expert)
    sim_s: float  # simulated time, settling included
    wall_s: float
    policy: str | None  # the file that acted in the subtask's own phase


@dataclass
class WrapResult:
    paper: str
    box: tuple[float, float, float]
    seed: int
    setting: str
    nominal: str
    subtasks: list[SubtaskResult] = field(default_factory=list)
    torn: bool = False
    faces_covered: dict[str, float] = field(default_factory=dict)
    stale_policies: list[str] = field(default_factory=list)
    stopped: str | None = None  # why the wrap stopped early (the state so far is kept)
    wall_s: float = 0.0

    @property
    def success(self) -> bool:
        return (
            self.stopped is None
            and bool(self.subtasks)
            and all(s.success for s in self.subtasks)
            and not self.torn
            and all(v >= COVERED for v in self.faces_covered.values())
        )

    def as_dict(self) -> dict:
        d = asdict(self)
        d["success"] = self.success
        return json_safe(d)


# ---------------------------------------------------------------------- policies
def wrap_policies(
    setting: str, paper: str, pdir: Path | None = None, *, allow_stale: bool = False
) -> tuple[dict[str, Path], dict[str, Path], list[str]]:
    """({phase: policy}, {subtask: policy}, stale) for a policy setting.

    "learned": the Table I/II policies (stage 2 on medium, stage 3 on thin / thick) and the
    per-subtask policies beside them; "position-only": Table IV's ablation policies (position
    gains learned, force parameters at their stage-1 values). Stale policies (trained on other
    physics) are refused unless ``allow_stale``, and named either way.
    """
    from paperwrap.rl.evaluate import (
        _checked,
        _policy_path,
        default_policy_dir,
        subtask_policies,
    )
    from paperwrap.rl.hashing import PolicyMismatch
    from paperwrap.rl.policy_file import load_policy
    from paperwrap.rl.stale import stale_reason

    pdir = Path(pdir) if pdir is not None else default_policy_dir()
    phases = ("FT", "CT1")  # the long sides' phases
    by_phase: dict[str, Path] = {}
    by_sub: dict[str, Path] = {}
    if setting == "learned":
        for ph in phases:
            by_phase[ph] = _policy_path(pdir, ph, 2 if paper == "medium" else 3, paper)
            by_sub.update(subtask_policies(by_phase[ph]))
    elif setting == "position-only":
        if paper != "medium":
            raise WrapError("the position-only policies are medium paper's (Table IV)")
        for ph in phases:
            by_phase[ph] = _policy_path(pdir / "ablation", ph, 2, "medium", "-position-only")
    else:
        raise WrapError(f"setting '{setting}' has no policies: use learned or position-only")
    stale = []
    for path in (*by_phase.values(), *by_sub.values()):
        if not path.is_file():
            raise WrapError(
                f"no policy at {path}: train it (`paperwrap rl train`) or pass --policies"
            )
        why = stale_reason(load_policy(path).meta)
        if why:
            stale.append(f"{path} ({why})")
        try:
            _checked(path, allow_mismatch=False, allow_stale=allow_stale)
        except PolicyMismatch as exc:
            msg = str(exc).replace("or pass --allow-mismatch", "or pass --allow-stale")
            raise WrapError(msg) from None
    return by_phase, by_sub, stale


# ---------------------------------------------------------------------- reads
def face_coverage(sheet: WrapSheet, state: WrapSheetState, faces=("-y", "+y", "top")) -> dict:
    """Fraction of each box face under the sheet: the face cut into 5 mm cells, each covered
    where the sheet passes through it within `_COVER_GAP` in front of the face (the sheet
    sampled at most half a cell apart over its triangles). A flap standing a little off its
    face still covers it; a part of the face the sheet has not reached does not count."""
    L, W, H = sheet.box_size
    tri = state.positions[sheet.mesh.triangles]
    # Samples per triangle side: at most half a cell apart on the largest triangle.
    flat = sheet.flat_box()[sheet.mesh.triangles]
    side = np.linalg.norm(flat - np.roll(flat, 1, axis=1), axis=2).max()
    k = max(int(np.ceil(side / (0.5 * _CELL))), 1)
    a, b = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
    keep = a + b <= k
    w1, w2 = a[keep] / k, b[keep] / k
    w = np.stack([1.0 - w1 - w2, w1, w2], axis=1)  # (samples, 3) barycentric weights
    pts = np.einsum("sk,tkd->tsd", w, tri).reshape(-1, 3)
    out = {}
    for name in faces:
        if name == "top":
            n, c, ax, ha, hb = np.array([0, 0, 1.0]), np.array([0, 0, H]), [0, 1], L / 2, W / 2
        elif name in ("-y", "+y"):
            s = -1.0 if name == "-y" else 1.0
            n, c = np.array([0, s, 0.0]), np.array([0, s * W / 2, H / 2])
            ax, ha, hb = [0, 2], L / 2, H / 2
        else:
            raise ValueError(f"unknown face '{name}': use -y, +y or top")
        d = (pts - c) @ n
        use = (d >= -_COVER_BEHIND) & (d <= _COVER_GAP)
        if name != "top":
            use &= pts[:, 2] > 2 * sheet.radius  # sheet lying on the table covers no side
        front = pts[use][:, ax] - c[ax]
        na, nb = max(round(2 * ha / _CELL), 1), max(round(2 * hb / _CELL), 1)
        hist, _, _ = np.histogram2d(
            front[:, 0], front[:, 1], bins=(na, nb), range=((-ha, ha), (-hb, hb))
        )
        out[name] = float((hist > 0).mean())
    return out


# ---------------------------------------------------------------------- the run
def _episode(
    cfg: CellConfig,
    sheet: WrapSheet,
    state: WrapSheetState,
    sub: Subtask,
    *,
    policies: tuple[dict, dict],
    nominal: str,
    seed: int,
    on_frame: Callable | None,
    progress: bool,
) -> tuple[WrapSheetState, SubtaskResult]:
    """``sub`` as an environment episode on its region, the learned parts in charge."""
    from paperwrap.envs import PaperWrapEnv
    from paperwrap.rl.envs import make_nominal_source
    from paperwrap.rl.evaluate import _policy

    by_phase, by_sub = policies
    phase = PHASE_OF_KIND[sub.kind]
    own = by_sub.get(sub.id, by_phase[phase])
    meta = _policy(str(own)).meta
    env_cfg = dict(meta.get("env_overrides", {}))
    rnd = dict(env_cfg.get("randomization", {}))
    rnd.update(box_shift=0.0, box_yaw=0.0)  # the box stays where the sheet lies under it
    env_cfg["randomization"] = rnd
    wcfg = working_config(cfg, sub)
    region, patch = subtask_region(cfg, sheet, state, sub)
    centre = cfg.box.centre
    yaw = cfg.box.yaw + sub.turntable_yaw
    source = make_nominal_source(nominal)
    t0 = time.perf_counter()
    env = PaperWrapEnv(
        subtask=sub.id, cell=wcfg, config=env_cfg, nominal=source, patch=patch,
        render_mode="rgb_array" if on_frame else None,
    )  # fmt: skip
    try:
        env.start_sheet = region.start_sheet(env.cell, state)
        obs, _ = env.reset(seed=seed)
        acting: dict[str, object] = {}
        peak, t, bar = 0.0, 0, None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=env.cfg.max_steps, desc=sub.id, unit="step", leave=False)
        while True:
            est = getattr(source, "phases", None)
            est_phase = est[-1] if est else phase
            path = own if est_phase == phase else by_phase.get(est_phase, own)
            pol = acting.setdefault(str(path), _policy(str(path)))
            obs, _, term, trunc, info = env.step(pol.act_at(t, obs))
            t += 1
            peak = max(peak, float(np.linalg.norm(info["f_c"])))
            if bar is not None:
                bar.update(1)
            if on_frame is not None:
                on_frame(env.render(), sub.id, est_phase, info)
            if term or trunc:
                break
        if bar is not None:
            bar.close()
        new = region.write_back(state, env.cell, centre, yaw, sub.id)
        sim_s = env.cell.steps * wcfg.physics.timestep
    finally:
        env.close()
    est = list(getattr(source, "phases", []))
    acc = float(np.mean([p == phase for p in est])) if est else None
    outcome = str(info["outcome"])
    res = SubtaskResult(
        id=sub.id, phase=phase, outcome=outcome, success=outcome == "success",
        phase_accuracy=acc, peak_force_n=peak, steps=t, sim_s=sim_s,
        wall_s=time.perf_counter() - t0,
        policy=str(own),
    )  # fmt: skip
    return new, res


def run_wrap(
    cfg: CellConfig,
    *,
    setting: str = "learned",
    nominal: str = "il",
    policies: Path | None = None,
    seed: int = 0,
    ids: tuple[str, ...] = LONG_SIDE_IDS,
    allow_stale: bool = False,
    on_frame: Callable | None = None,
    progress: bool = True,
    plan: WrapPlan | None = None,
) -> tuple[WrapResult, WrapSheetState]:
    """Run the wrap's subtasks ``ids`` in plan order on one sheet; (result, final sheet).

    ``seed``: the run's seed; its subtask k runs on seed + 1000·k.

    Bad input raises `WrapError` before anything runs (a setting without policies, a missing
    or stale policy, a sheet too small for the box: PlanError); a subtask that blows the
    physics up stops the wrap cleanly, with the subtasks so far and the sheet they left.
    """
    if setting not in SETTINGS:
        raise WrapError(f"unknown setting '{setting}': use {', '.join(SETTINGS)}")
    if nominal not in ("il", "scripted", "linear"):
        raise WrapError(f"unknown nominal '{nominal}': use il, scripted or linear")
    plan = plan or make_plan(cfg)
    sheet = WrapSheet.for_cell(cfg)  # PlanError: a sheet too small for the box
    order = [s.id for s in plan]
    unknown = [i for i in ids if i not in order]
    if unknown:
        raise WrapError(f"no subtask {', '.join(unknown)} in the plan ({', '.join(order)})")
    ids = tuple(sorted(ids, key=order.index))
    by = ({}, {})
    stale: list[str] = []
    if setting != "scripted":
        *pair, stale = wrap_policies(setting, cfg.paper.name, policies, allow_stale=allow_stale)
        by = (pair[0], pair[1])
    res = WrapResult(
        paper=cfg.paper.name, box=tuple(cfg.box.size), seed=seed, setting=setting,
        nominal=nominal if setting != "scripted" else "scripted", stale_policies=stale,
    )  # fmt: skip
    state = sheet.initial_state()
    t0 = time.perf_counter()
    from paperwrap.sim import PhysicsBlowUp

    for k, sid in enumerate(ids):
        sub = plan.by_id(sid)
        if state.torn:  # nothing more to do on a torn sheet: the rest is recorded as not run
            skipped = SubtaskResult(
                id=sid, phase=PHASE_OF_KIND[sub.kind], outcome="not run (torn)",
                success=False, phase_accuracy=None, peak_force_n=math.nan, steps=0,
                sim_s=0.0, wall_s=0.0, policy=None,
            )  # fmt: skip
            res.subtasks.append(skipped)
            continue
        # Subtask k of the run takes seed + 1000·k (rl.evaluate.trial_seed's count): runs
        # seed0 + i (i < 1000) of a seed range stay inside it and apart.
        sub_seed = seed + 1000 * k
        try:
            if setting == "scripted":
                t1 = time.perf_counter()
                state, rec = run_subtask(cfg, sheet, state, sub, seed=sub_seed)
                ok = rec.outcome in ("fold held", "crease")
                r = SubtaskResult(
                    id=sid, phase=PHASE_OF_KIND[sub.kind], outcome=rec.outcome,
                    success=ok, phase_accuracy=None, peak_force_n=math.nan, steps=0,
                    sim_s=rec.physics_steps * cfg.physics.timestep,
                    wall_s=time.perf_counter() - t1, policy=None,
                )  # fmt: skip
            else:
                state, r = _episode(
                    cfg, sheet, state, sub, policies=by, nominal=nominal, seed=sub_seed,
                    on_frame=on_frame, progress=progress,
                )  # fmt: skip
        except PhysicsBlowUp as exc:
            res.stopped = f"{sid}: the physics blew up ({exc}); the sheet before it is kept"
            break
        res.subtasks.append(r)
        res.torn = res.torn or state.torn
    res.faces_covered = face_coverage(sheet, state)
    res.wall_s = time.perf_counter() - t0
    return res, state
