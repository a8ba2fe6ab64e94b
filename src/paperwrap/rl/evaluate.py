"""`paperwrap rl eval`: the paper's Table I protocol (II for thin/thick, IV for the ablation).

Per phase: `runs` runs per subtask on the chosen paper, deterministic (mean) actions, seeds of
the validation range (from 2e9; training seeds stay below 1.1e9; ``validation=True`` takes the
selection seeds from 1.5e9, ``seed_range="test"`` the test range from 3e9: paperwrap.rl.seeds),
for

- ``initial``: the stage-1 policy (position gains learned without paper, force dims at the
  stage-1 constants),
- ``trained``: stage 2 (medium) or stage 3 (thin / thick),
- ``best_fixed``: the best constant setting of `paperwrap sweep` for the phase (best f_r for FT and
  CT1, best position-gain scale for CT2): most successes, then fewest tears + wrinkles.

Outcomes are the environment's (one per run). Counts go into the JSON; the printed table adds
95 % Wilson intervals beside the paper's Table I.
"""

from __future__ import annotations

import functools
import json
import math
import multiprocessing
import platform
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from paperwrap.rl import seeds
from paperwrap.rl.config import PHASES
from paperwrap.rl.envs import EnvSpec, phase_subtasks
from paperwrap.rl.hashing import PolicyMismatch, check_hashes, config_hashes
from paperwrap.rl.stale import stale_reason

__all__ = [
    "ABLATION_PHASES",
    "PAPER_TABLE_I",
    "VARIATION_SCALES",
    "VARIATION_SETTINGS",
    "VARIATION_SUBTASKS",
    "PolicyMismatch",
    "TableArgumentError",
    "ablation_table",
    "best_fixed_action",
    "default_policy_dir",
    "evaluate_table",
    "machine",
    "render_table",
    "variation_table",
    "wilson",
]

# The seed ranges are paperwrap.rl.seeds's: rl eval reads the validation range by default (the
# former evaluation range), --validation the selection range, --test the test range.


class TableArgumentError(ValueError):
    """A paper or phase that the table does not cover: the CLI reports it and exits 2."""


def trial_seed(seed0: int, subtask_index: int, run: int) -> int:
    """Seed of run ``run`` of a phase's subtask ``subtask_index``, counted from ``seed0``."""
    return seed0 + 1000 * subtask_index + run


OUTCOME_KEYS = {
    "success": "success",
    "tear": "tears",
    "wrinkle": "wrinkles",
    "no_crease": "no_crease",
    "not_reached": "not_reached",
}
# The paper's Table I success rates (initial → trained), for the printed comparison.
PAPER_TABLE_I = {"FT": 0.95, "CT1": 0.96, "CT2": 0.98}


def default_policy_dir() -> Path:
    return Path(__file__).resolve().parents[1] / "data" / "policies"


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k/n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def _counts(outcomes: list[str]) -> dict[str, int]:
    c = {"runs": len(outcomes)}
    for outcome, key in OUTCOME_KEYS.items():
        c[key] = sum(o == outcome for o in outcomes)
    return c


def machine() -> dict[str, str]:
    """The CPU and the numeric libraries a table was computed with.

    On one machine a run is repeatable. Across machines the BLAS kernels numpy picks for the
    CPU round differently (OPENBLAS_CORETYPE=Prescott moves a CT1 trajectory here), and a run
    near the tear limit can change its outcome: the same policies and seeds gave CT1 49 / 66 of
    80 on one machine and 48 / 67 on another (docs/rl.md). Stored so that tables from two
    machines are not read as a change of policy.
    """
    import mujoco
    import torch

    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:  # not Linux: the platform module's name only
        info = ""
    fields: dict[str, str] = {}
    for line in info.splitlines():
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())  # the first processor's
    flags = set(fields.get("flags", "").split())
    cpu = fields.get("model name") or platform.processor() or platform.machine()
    isa = [f for f in ("avx2", "fma", "avx512f") if f in flags]
    return {
        "cpu": cpu,
        "isa": " ".join(isa),
        "platform": platform.platform(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "mujoco": mujoco.__version__,
    }


# ---------------------------------------------------------------------- episodes (workers)
@functools.lru_cache(maxsize=8)
def _policy(path: str):
    from paperwrap.rl.policy_file import load_policy

    return load_policy(Path(path))


_ENVS: dict = {}


def _episode(job: tuple) -> tuple[str, float, float]:
    """(outcome, mean ‖f_idl‖, mean measured ‖f‖) of one deterministic episode.

    The measured force is the wrist reading's norm (frame-free). It differs from the target
    where the position loop does the pulling: the stiff thick sheet pushes back at ≈ 15 N on
    the end flap while the target stays near 2 N.
    """
    spec_items, subtask, seed, actor = job
    spec = EnvSpec(**dict(spec_items))
    key = (repr(spec), subtask)
    if key not in _ENVS:
        _ENVS[key] = spec.make(subtask)
    env = _ENVS[key]
    obs, _ = env.reset(seed=seed)
    pol = _policy(actor) if isinstance(actor, str) else None
    const = None if pol else np.asarray(actor, np.float32)
    forces, measured = [], []
    t = 0
    while True:
        a = pol.act_at(t, obs) if pol else const  # held for the policy's action_repeat
        obs, _, term, trunc, info = env.step(a)
        t += 1
        forces.append(float(np.linalg.norm(info["f_idl"])))
        measured.append(float(np.linalg.norm(info["f_c"])))
        if term or trunc:
            return info["outcome"], float(np.mean(forces)), float(np.mean(measured))


def _spec_items(spec: EnvSpec) -> tuple:
    return tuple((k, v if not isinstance(v, dict) else dict(v)) for k, v in spec.__dict__.items())


def _run_jobs(jobs: list[tuple], workers: int) -> list[tuple[str, float, float]]:
    from tqdm import tqdm

    if workers <= 1:
        return [_episode(j) for j in tqdm(jobs, desc="eval", unit="run")]
    # Spawned, not forked: the parent holds torch's thread pool (the IL nets, the policies), and a
    # forked child that touches torch again can deadlock on a lock copied mid-use.
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init) as pool:
        return list(tqdm(pool.map(_episode, jobs), total=len(jobs), desc="eval", unit="run"))


def _worker_init() -> None:
    import torch

    torch.set_num_threads(1)  # one core per worker


# ---------------------------------------------------------------------- policies
def _checked(path: Path, allow_mismatch: bool, allow_stale: bool = False) -> dict:
    from paperwrap.rl.policy_file import load_policy

    meta = load_policy(path).meta
    overrides = meta.get("env_overrides", {})
    stale = stale_reason(meta)
    if stale and not (allow_mismatch or allow_stale):  # marked when behaviour changed (rl.stale)
        raise PolicyMismatch(f"policy {path} is {stale}, or pass --allow-mismatch")
    if stale:
        return meta  # allowed stale: its hashes are known to differ
    current = config_hashes(meta["paper"], meta["nominal"], overrides)
    if not allow_mismatch:
        check_hashes(
            meta["hashes"],
            current,
            f"policy {path}",
            paper=meta["paper"],
            env_overrides=overrides,
            retrain=retrain_command(meta),
        )
    return meta


def retrain_command(meta: dict) -> str | None:
    """The `paperwrap ...` command that trained a policy (its metadata), runnable from the repo."""
    cmd = meta.get("command")
    if not cmd:
        return None
    words = str(cmd).split()
    # The stored command names the interpreter's script path of the machine it ran on.
    if words and words[0].endswith("cli.py"):
        words[0] = "paperwrap"
    return " ".join(words)


def best_fixed_action(phase: str, paper: str, sweep_json: Path | None, runs: int, workers: int):
    """(normalised constant action, the sweep row it came from).

    The sweep's subtask of the phase (FT-1, CT1-2 — the top-edge press, chained from the fold —
    and CT2-1), aligned rows; the best row has the most successes, then the fewest tears and
    wrinkles, then the most successful neighbours on the sweep axis (`_margin`), then the
    smaller f_r. Its force gain (`kf`, a sweep axis) is kept with it.
    """
    from paperwrap.config.env import EnvConfig
    from paperwrap.envs import DEFAULT_SUBTASK, KIND_PHASE
    from paperwrap.experiments.sweep import KF_FIXED, KP_FIXED, run_sweep

    sub = next(DEFAULT_SUBTASK[k] for k, p in KIND_PHASE.items() if p.name == phase)
    if sweep_json is not None:
        rows = [r for r in json.loads(Path(sweep_json).read_text())["rows"]]
    else:
        from dataclasses import asdict

        gains = [KF_FIXED] if phase == "CT2" else [-1.0, KF_FIXED]
        rows = [
            asdict(r)
            for r in run_sweep([sub], [paper], 5, runs, [0.0], force_gains=gains, workers=workers)
        ]
    rows = [r for r in rows if r["subtask"] == sub and r["paper"] == paper and r["offset_mm"] == 0]
    if not rows:
        raise FileNotFoundError(f"the sweep has no {sub} rows on {paper} paper: run it with them")
    axis = "kp_scale" if phase == "CT2" else "f_r"
    best = max(
        rows,
        key=lambda r: (
            r["success"],
            -(r["tear"] + r["wrinkle"]),
            _margin(r, rows, axis),
            -r["f_r"],
        ),
    )
    a = np.zeros(13, np.float32)
    a[6:12] = best.get("kf", KF_FIXED)
    if phase == "CT2":
        a[:6] = 2.0 * best["kp_scale"] - 1.0
        a[12] = -1.0
    else:
        a[:6] = KP_FIXED
        a[12] = 2.0 * best["f_r"] / EnvConfig().f_max - 1.0
    return a.tolist(), best


def _margin(row: dict, rows: list[dict], axis: str) -> float:
    """Mean success of ``row``'s two neighbours along the sweep ``axis`` (same force gain).

    Breaks ties between equally good rows toward the middle of the band that succeeds: a
    setting whose neighbours also succeed has margin. The end of the swept range counts as 0,
    since nothing beyond it was measured (without this, CT2's tie over kp scale 0–1 went to
    the lowest gain, the band's edge).
    """
    same = sorted((r for r in rows if r.get("kf") == row.get("kf")), key=lambda r: r[axis])
    i = next(k for k, r in enumerate(same) if r is row)
    left = same[i - 1]["success"] if i > 0 else 0.0
    right = same[i + 1]["success"] if i + 1 < len(same) else 0.0
    return 0.5 * (left + right)


def _policy_path(pdir: Path, phase: str, stage: int, paper: str, suffix: str = "") -> Path:
    name = f"{phase}-stage{stage}" + (f"-{paper}" if stage == 3 else "") + suffix
    return Path(pdir) / name / "policy.pt"


def subtask_policies(phase_policy: Path) -> dict[str, Path]:
    """{subtask: policy} of the policies that serve some of a phase policy's subtasks.

    They lie beside it as ``<its folder>+<tag>/policy.pt`` and were trained with
    ``rl train --subtasks`` (the subtasks are in their metadata); the phase policy serves
    the rest. The paper trained one policy per subtask: this is that cut, where one is needed.
    """
    from paperwrap.rl.policy_file import load_policy

    folder = Path(phase_policy).parent
    out: dict[str, Path] = {}
    for path in sorted(folder.parent.glob(f"{folder.name}+*/policy.pt")):
        subs = load_policy(path).meta.get("train", {}).get("subtasks")
        if not subs:
            raise TableArgumentError(
                f"{path} lies beside {folder.name} as a subtask policy, but was trained on "
                "every subtask: train it with `rl train --subtasks ...` or move it away"
            )
        for sub in subs:
            if sub in out:
                raise TableArgumentError(f"{sub} is served by both {out[sub]} and {path}")
            out[sub] = path
    return out


def evaluate_table(
    pdir: Path,
    *,
    paper: str = "medium",
    phases: list[str] = PHASES,
    runs: int = 10,
    nominal: str = "scripted",
    sweep_json: Path | None = None,
    sweep_runs: int = 5,
    workers: int = 2,
    allow_mismatch: bool = False,
    validation: bool = False,
    seed_range: str | None = None,
) -> dict:
    """Table I (medium) or II (thin / thick): counts per phase for the three settings.

    ``seed_range``: "validation" (default), "selection" (``validation=True``) or "test"
    (paperwrap.rl.seeds; the caller logs a test reading).
    """
    range_name = seed_range or ("selection" if validation else "validation")
    seed0 = seeds.seed_range(range_name)
    if paper not in ("thin", "medium", "thick"):
        raise TableArgumentError(f"unknown paper '{paper}': use thin, medium or thick")
    settings: dict[str, dict] = {"initial": {}, "trained": {}, "best_fixed": {}}
    jobs, keys = [], []
    details: dict = {"per_subtask": {}, "best_fixed_rows": {}, "policies": {}}
    for phase in phases:
        if phase not in PHASES:
            raise TableArgumentError(f"unknown phase '{phase}': use {', '.join(PHASES)}")
        init = _policy_path(pdir, phase, 1, paper)
        trained = _policy_path(pdir, phase, 2 if paper == "medium" else 3, paper)
        by_subtask = subtask_policies(trained)
        for p in (init, trained, *by_subtask.values()):
            meta = _checked(p, allow_mismatch)
            details["policies"][str(p)] = {k: meta[k] for k in ("steps", "seed", "command")}
        details.setdefault("trained_by_subtask", {})[phase] = {
            s: str(p) for s, p in by_subtask.items()
        }
        const, row = best_fixed_action(phase, paper, sweep_json, sweep_runs, workers)
        details["best_fixed_rows"][phase] = row
        spec = EnvSpec(phase=phase, paper=paper, with_paper=True, nominal=nominal)
        for si, sub in enumerate(phase_subtasks(phase)):
            for r in range(runs):
                seed = trial_seed(seed0, si, r)
                for name, actor in (
                    ("initial", str(init)),
                    ("trained", str(by_subtask.get(sub, trained))),
                    ("best_fixed", const),
                ):
                    jobs.append((_spec_items(spec), sub, seed, actor))
                    keys.append((name, phase, sub))
    results = _run_jobs(jobs, workers)
    grouped: dict = {}
    for (name, phase, sub), (outcome, f, fm) in zip(keys, results, strict=True):
        grouped.setdefault((name, phase), []).append((sub, outcome, f, fm))
    mean_f: dict = {}
    mean_fm: dict = {}
    # Per subtask too: one phase policy serves subtasks that need different forces (the thick
    # paper's short end flap creases only under a pull), which a phase mean averages away.
    mean_f_sub: dict = {}
    mean_fm_sub: dict = {}
    for (name, phase), rows in grouped.items():
        settings[name][phase] = _counts([r[1] for r in rows])
        per = details["per_subtask"].setdefault(name, {}).setdefault(phase, {})
        per_f = mean_f_sub.setdefault(name, {}).setdefault(phase, {})
        per_fm = mean_fm_sub.setdefault(name, {}).setdefault(phase, {})
        for sub in dict.fromkeys(r[0] for r in rows):
            mine = [r for r in rows if r[0] == sub]
            per[sub] = _counts([r[1] for r in mine])
            per_f[sub] = float(np.mean([r[2] for r in mine]))
            per_fm[sub] = float(np.mean([r[3] for r in mine]))
        mean_f.setdefault(name, {})[phase] = float(np.mean([r[2] for r in rows]))
        mean_fm.setdefault(name, {})[phase] = float(np.mean([r[3] for r in rows]))
    result = {"paper": paper, "nominal": nominal, **settings}
    if range_name != "validation":  # the default keeps Table I's JSON shape
        result["seeds"] = range_name
    if paper != "medium":
        result["mean_f_idl"] = mean_f
    details["mean_f_idl"] = mean_f
    details["mean_f_idl_per_subtask"] = mean_f_sub
    details["mean_f_measured"] = mean_fm
    details["mean_f_measured_per_subtask"] = mean_fm_sub
    details["machine"] = machine()
    result["_details"] = details
    return result


# The paper's Table IV: FT-1 and CT1-1.
ABLATION_PHASES = ("FT", "CT1")


def ablation_table(
    pdir: Path,
    *,
    nominal: str = "scripted",
    runs: int = 20,
    workers: int = 2,
    allow_mismatch: bool = False,
    phases: tuple[str, ...] = ABLATION_PHASES,
) -> dict:
    """Table IV on FT-1 and CT1-1: IL + RL, only RL (linear nominal), only position control."""
    wrong = [p for p in phases if p not in ABLATION_PHASES]
    if wrong or not phases:
        raise TableArgumentError(
            f"the ablation (Table IV) covers the phases {', '.join(ABLATION_PHASES)}; "
            f"got {', '.join(phases) or 'none'}: pass --phases FT, CT1 or FT,CT1"
        )
    variants = {
        "il_rl": ("", nominal),
        "rl_only": ("-linear", "linear"),
        "position_only": ("-position-only", nominal),
    }
    jobs, keys, missing = [], [], {}
    for name, (suffix, nom) in variants.items():
        for phase in phases:
            path = _policy_path(pdir, phase, 2, "medium", suffix)
            if not path.exists():
                missing[f"{name}/{phase}"] = (
                    f"no {path}: paperwrap rl train --phase {phase} --stage 2"
                    + (" --nominal linear" if nom == "linear" else "")
                    + (" --position-only" if name == "position_only" else "")
                )
                continue
            _checked(path, allow_mismatch)
            spec = EnvSpec(phase=phase, paper="medium", with_paper=True, nominal=nom)
            for r in range(runs):
                seed = seeds.VALIDATION_SEED0 + r
                jobs.append((_spec_items(spec), f"{phase}-1", seed, str(path)))
                keys.append((name, phase))
    results = _run_jobs(jobs, workers)
    table: dict = {name: {} for name in variants}
    grouped: dict = {}
    for key, (outcome, *_) in zip(keys, results, strict=True):
        grouped.setdefault(key, []).append(outcome)
    for (name, phase), outs in grouped.items():
        table[name][phase] = _counts(outs)
    return {
        "paper": "medium",
        "nominal": nominal,
        "ablation": table,
        "missing": missing,
        "_details": {"machine": machine()},
    }


def _cell(c: dict | None, key: str) -> str:
    if not c:
        return "–"
    lo, hi = wilson(c[key], c["runs"])
    return f"{c[key]}/{c['runs']} [{lo:.2f}, {hi:.2f}]"


def render_table(result: dict):
    from rich.table import Table

    if "ablation" in result:
        t = Table(title="Table IV (ablation), FT-1 and CT1-1: success [95 % Wilson]")
        t.add_column("variant")
        for phase in ("FT", "CT1"):
            t.add_column(f"{phase} success")
            t.add_column(f"{phase} tear+wrinkle")
        for name, per in result["ablation"].items():
            row = [name]
            for phase in ("FT", "CT1"):
                c = per.get(phase)
                row.append(_cell(c, "success"))
                row.append("–" if not c else f"{c['tears'] + c['wrinkles']}/{c['runs']}")
            t.add_row(*row)
        return t
    t = Table(
        title=f"Table {'I' if result['paper'] == 'medium' else 'II'} ({result['paper']} "
        f"paper, {result['nominal']} nominal): counts [95 % Wilson of success]"
    )
    for col in (
        "phase",
        "setting",
        "success",
        "tears",
        "wrinkles",
        "no crease",
        "not reached",
        "mean ‖f_idl‖ / measured N",
        "paper success (trained)",
    ):
        t.add_column(col)
    mean_f = result.get("_details", {}).get("mean_f_idl", {})
    mean_fm = result.get("_details", {}).get("mean_f_measured", {})
    phases = list(result["trained"])
    for phase in phases:
        for name in ("initial", "trained", "best_fixed"):
            c = result[name].get(phase)
            if not c:
                continue
            f = mean_f.get(name, {}).get(phase)
            fm = mean_fm.get(name, {}).get(phase)
            force = "–" if f is None or phase == "CT2" else f"{f:.2f}"  # CT2: no force axis
            if fm is not None:
                force += f" / {fm:.2f}"
            t.add_row(
                phase,
                name,
                _cell(c, "success"),
                str(c["tears"]),
                str(c["wrinkles"]),
                str(c["no_crease"]),
                str(c["not_reached"]),
                force,
                f"{PAPER_TABLE_I[phase]:.2f}" if name == "trained" else "",
            )
    return t


# ---------------------------------------------------------------------- variation (issue 26)
#: The variation table: the issue's scales of the sourced ranges, subtasks and settings.
VARIATION_SCALES = (0.0, 0.5, 1.0, 2.0)
VARIATION_SUBTASKS = ("FT-1", "CT1-1")
VARIATION_SETTINGS = ("trained", "best_fixed", "position_only")


def variation_table(
    pdir: Path,
    *,
    scales: tuple[float, ...] = VARIATION_SCALES,
    subtasks: tuple[str, ...] = VARIATION_SUBTASKS,
    runs: int = 20,
    nominal: str = "scripted",
    sweep_json: Path | None = None,
    sweep_runs: int = 5,
    workers: int = 2,
    allow_mismatch: bool = False,
    allow_stale: bool = False,
) -> dict:
    """Success against the variation's scale (EnvConfig.variation.scale; issue 26) for the
    trained stage-2 policy, best_fixed and the position-only ablation policy, on the validation
    seeds; every setting meets the same seeds at every scale (a paired comparison).

    ``pdir``: the Table I policies (the position-only policy from its ``ablation/`` folder).
    ``allow_stale``: evaluate policies marked stale (rl.stale) anyway; the result says so.
    """
    from paperwrap.envs import subtask_scene

    for s in scales:
        if not 0 <= s <= 4:
            raise TableArgumentError(f"variation scale {s} outside [0, 4]")
    phases = {}
    for sub in subtasks:
        phase = {"fold": "FT", "press": "CT1", "pinch": "CT2"}[subtask_scene(sub).kind]
        if phase == "CT2":
            raise TableArgumentError(f"{sub}: the variation table covers FT and CT1 subtasks")
        phases[sub] = phase
    seed0 = seeds.seed_range("validation")
    stale: dict[str, str] = {}
    actors: dict[tuple[str, str], object] = {}
    for sub, phase in phases.items():
        trained = _policy_path(pdir, phase, 2, "medium")
        trained = subtask_policies(trained).get(sub, trained)
        pos_only = _policy_path(Path(pdir) / "ablation", phase, 2, "medium", "-position-only")
        for name, path in (("trained", trained), ("position_only", pos_only)):
            if not path.exists():
                raise FileNotFoundError(f"no {path} for the {name} setting of {sub}")
            meta = _checked(path, allow_mismatch, allow_stale)
            why = stale_reason(meta)
            if why:
                stale[str(path)] = why
            actors[(sub, name)] = str(path)
        const, _row = best_fixed_action(phase, "medium", sweep_json, sweep_runs, workers)
        actors[(sub, "best_fixed")] = const
    jobs, keys = [], []
    for scale in scales:
        for sub, phase in phases.items():
            si = phase_subtasks(phase).index(sub)
            for name in VARIATION_SETTINGS:
                spec = EnvSpec(
                    phase=phase,
                    paper="medium",
                    with_paper=True,
                    nominal=nominal,
                    env_overrides={"variation": {"scale": float(scale)}},
                )
                for r in range(runs):
                    jobs.append(
                        (_spec_items(spec), sub, trial_seed(seed0, si, r), actors[sub, name])
                    )
                    keys.append((sub, float(scale), name))
    results = _run_jobs(jobs, workers)
    grouped: dict = {}
    for key, (outcome, *_rest) in zip(keys, results, strict=True):
        grouped.setdefault(key, []).append(outcome)
    rows = [
        {
            "subtask": sub,
            "scale": scale,
            "setting": name,
            "runs": len(outs),
            "success": sum(o == "success" for o in outs),
        }
        for (sub, scale, name), outs in grouped.items()
    ]
    return {
        "scales": [float(s) for s in scales],
        "rows": rows,
        "stale": stale,
        "_details": {
            "counts": {f"{k[0]}/{k[1]}/{k[2]}": _counts(v) for k, v in grouped.items()},
            "nominal": nominal,
            "machine": machine(),
        },
    }


def committed_stale_summary() -> str | None:
    """One line for the user when committed policies are stale: how many, why and the
    command that retrains them; None when every committed policy is current."""
    from paperwrap.rl.policy_file import load_policy

    paths = sorted(default_policy_dir().rglob("policy.pt"))
    stale = [load_policy(p).meta.get("stale") for p in paths]
    stale = [s for s in stale if s]
    if not stale:
        return None
    whys = sorted({s["why"] for s in stale})
    return (
        f"{len(stale)} of {len(paths)} committed policies are stale ({'; '.join(whys)}): "
        "`paperwrap rl eval` refuses them; retrain with "
        "`python scripts/train_policies.py --resume`"
    )
