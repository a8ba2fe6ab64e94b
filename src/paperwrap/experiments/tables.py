"""The reproduction's RL tables with paired outcomes: Tables I, II, IV and I-R (random boxes).

Table I's protocol (`rl eval`: 10 deterministic runs a subtask, seeds ``trial_seed(seed0,
subtask, run)``), with what the reproduction adds:

- every setting runs the *same* seeds, and the outcome of each seed is kept, so that each
  trained-vs-baseline comparison is an exact McNemar test (experiments.stats);
- best_fixed is the constant action searched on the selection seeds under the evaluation's
  own nominal (experiments.baselines), not the sweep's;
- Table I-R runs Table I on random boxes within Table III's ranges (length and width ±8 cm,
  height ±4 cm), one box a seed, shared by the three settings;
- Table IV's rows are the Table I policy (IL + RL), the linear nominal throughout (only RL) and
  the position gains learned with the force parameters at their untuned stage-1 values (only
  position control), each checked against that definition in its metadata.

Every policy is checked first: one marked stale (rl.stale) or whose behaviour hashes differ from
this tree is refused with the reason and the command that retrains it, unless ``allow_stale``
(a dry run: the result is marked "stale policies: not a result").
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

import numpy as np

from paperwrap.experiments.baselines import Candidate, action_of, grid, search_best_fixed
from paperwrap.experiments.episodes import Job, Outcome, run_jobs
from paperwrap.experiments.stats import paired
from paperwrap.rl import seeds
from paperwrap.rl.config import PHASES
from paperwrap.rl.envs import EnvSpec, phase_subtasks
from paperwrap.rl.evaluate import (
    OUTCOME_KEYS,
    PolicyMismatch,
    _policy_path,
    retrain_command,
    subtask_policies,
    trial_seed,
)

__all__ = [
    "SETTINGS",
    "StalePolicy",
    "best_fixed",
    "check_policy",
    "counts",
    "random_box",
    "table_four",
    "table_one",
]

SETTINGS = ("initial", "trained", "best_fixed")
#: Table III's box ranges (length, width, height around the default box), for Table I-R.
BOX_RANGES = (0.08, 0.08, 0.04)
# The best_fixed search's seeds: inside the selection range, apart from `rl select`'s.
SEARCH_SEED0 = seeds.SELECTION_SEED0 + 100_000_000


class StalePolicy(PolicyMismatch):
    """A committed policy that does not describe this tree: its reason and retrain command."""


def counts(outcomes: list[str]) -> dict[str, int]:
    """{"runs", "success", "tears", "wrinkles", "no_crease", "not_reached"} of outcomes."""
    c = {"runs": len(outcomes)}
    for outcome, key in OUTCOME_KEYS.items():
        c[key] = sum(o == outcome for o in outcomes)
    return c


@functools.lru_cache(maxsize=16)
def _current_hashes(paper: str, nominal: str, overrides: str) -> dict[str, str]:
    import json

    from paperwrap.rl.hashing import config_hashes

    return config_hashes(paper, nominal, json.loads(overrides))


def file_sha(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def check_policy(path: Path, allow_stale: bool) -> dict:
    """{"path", "sha256", "hashes", "phase", "stage", "paper", "nominal", "stale"} of a policy.

    Raises StalePolicy (reason and retrain command) for a policy marked stale or whose hashes
    differ from this tree's, unless ``allow_stale``; then "stale" holds the reason.
    """
    import json

    from paperwrap.rl.hashing import check_hashes
    from paperwrap.rl.policy_file import load_policy
    from paperwrap.rl.stale import retrain_for, stale_reason

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(
            f"no policy {path}: train it with `python scripts/train_policies.py`"
        )
    meta = load_policy(path).meta
    overrides = meta.get("env_overrides", {})
    reason = stale_reason(meta)
    if reason is None:
        current = _current_hashes(meta["paper"], meta["nominal"], json.dumps(overrides))
        try:
            check_hashes(
                meta["hashes"],
                current,
                f"policy {path}",
                paper=meta["paper"],
                env_overrides=overrides,
                retrain=retrain_for(meta),
            )
        except PolicyMismatch as exc:
            reason = str(exc).split(", or pass --allow-mismatch")[0]
    if reason and not allow_stale:
        raise StalePolicy(
            f"policy {path} does not describe this tree: {reason}. Retrain every policy with "
            f"`{retrain_for(meta)}` (or `paperwrap reproduce --train`); --allow-stale runs it "
            "anyway as a dry run, marked 'stale policies: not a result'"
        )
    return {
        "path": str(path),
        "sha256": file_sha(path),
        "hashes": meta["hashes"],
        "phase": meta.get("phase"),
        "stage": meta.get("stage"),
        "paper": meta.get("paper"),
        "nominal": meta.get("nominal"),
        "steps": meta.get("steps"),
        "command": retrain_command(meta),
        "train": {
            k: meta.get("train", {}).get(k)
            for k in ("init_from", "position_only", "nominal", "subtasks", "force_map")
        },
        "stale": reason,
    }


def random_box(seed: int) -> tuple[float, float, float]:
    """A box within Table III's ranges that the UR3e can wrap, drawn from ``seed``."""
    from paperwrap.config import ConfigError
    from paperwrap.demos.paths import DEFAULT_BOX, cell_config_for_box, reference_paths
    from paperwrap.task import PlanError

    rng = np.random.default_rng(seed)
    for _ in range(100):
        b = np.array(DEFAULT_BOX) + rng.uniform(-1, 1, 3) * np.array(BOX_RANGES)
        box = (float(b[0]), float(b[1]), float(b[2]))
        try:
            reference_paths(cell_config_for_box(box), scenes=False)
        except (ConfigError, PlanError, ValueError):
            continue
        return box
    raise RuntimeError(f"no wrappable box in 100 draws from seed {seed}")


def best_fixed(
    phase: str,
    paper: str,
    nominal: str,
    *,
    scale: float = 1.0,
    workers: int = 2,
    max_rounds: int = 4,
) -> dict:
    """The phase's best constant action on the selection seeds (experiments.baselines)."""
    from paperwrap.config.env import EnvConfig

    f_max = EnvConfig().f_max
    spec = EnvSpec(phase=phase, paper=paper, with_paper=True, nominal=nominal)
    subs = phase_subtasks(phase)

    def evaluate(cands: list[Candidate], rnd: int, runs: int) -> dict[Candidate, dict]:
        jobs, keys = [], []
        for c in cands:
            for si, sub in enumerate(subs):
                for r in range(runs):
                    seed = trial_seed(SEARCH_SEED0 + 1_000_000 * rnd, si, r)
                    jobs.append(Job(spec, sub, seed, tuple(action_of(c, phase, f_max))))
                    keys.append(c)
        out = run_jobs(jobs, workers, desc=f"best_fixed {phase} {paper} round {rnd}")
        by: dict[Candidate, list[str]] = {c: [] for c in cands}
        for c, o in zip(keys, out, strict=True):
            by[c].append(o.outcome)
        return {c: counts(v) for c, v in by.items()}

    cands = grid(phase, scale)
    res = search_best_fixed(cands, evaluate, max_rounds=max_rounds)
    best = Candidate(**res["best"])
    return {
        "phase": phase,
        "paper": paper,
        "nominal": nominal,
        "seeds": "selection",
        "grid_size": len(cands),
        "grid_scale": scale,
        "action": action_of(best, phase, f_max),
        **res,
    }


def _grouped(keys: list[tuple], results: list[Outcome]) -> dict:
    grouped: dict = {}
    for key, o in zip(keys, results, strict=True):
        grouped.setdefault(key, []).append(o)
    return grouped


def table_one(
    pdir: Path,
    *,
    paper: str = "medium",
    phases: tuple[str, ...] = tuple(PHASES),
    runs: int = 10,
    nominal: str = "il",
    seed_range: str = "validation",
    fixed: dict[str, list[float]],
    random_boxes: bool = False,
    workers: int = 2,
    allow_stale: bool = False,
) -> dict:
    """Table I (medium), II (thin / thick) or I-R (``random_boxes``), paired over seeds.

    ``fixed``: {phase: constant action} of best_fixed (from ``best_fixed``). Returns counts
    per setting and phase, the mean ‖f_idl‖, each seed's outcome, and the paired tests of
    trained against initial and against best_fixed.
    """
    seed0 = seeds.seed_range(seed_range)
    policies: dict[str, dict] = {}
    jobs, keys = [], []
    boxes: dict[int, tuple] = {}
    for phase in phases:
        init = _policy_path(pdir, phase, 1, paper)
        trained = _policy_path(pdir, phase, 2 if paper == "medium" else 3, paper)
        by_sub = subtask_policies(trained) if trained.exists() else {}
        for p in (init, trained, *by_sub.values()):
            policies[str(p)] = check_policy(p, allow_stale)
        spec = EnvSpec(phase=phase, paper=paper, with_paper=True, nominal=nominal)
        for si, sub in enumerate(phase_subtasks(phase)):
            for r in range(runs):
                seed = trial_seed(seed0, si, r)
                box = None
                if random_boxes:
                    box = boxes.setdefault(seed, random_box(seed))
                for name, actor in (
                    ("initial", str(init)),
                    ("trained", str(by_sub.get(sub, trained))),
                    ("best_fixed", tuple(fixed[phase])),
                ):
                    jobs.append(Job(spec, sub, seed, actor, box))
                    keys.append((name, phase, sub, seed))
    results = run_jobs(
        jobs, workers, desc=f"table {paper}{' random boxes' if random_boxes else ''}"
    )
    table: dict = {s: {} for s in SETTINGS}
    mean_f: dict = {s: {} for s in SETTINGS}
    outcomes: dict = {s: {} for s in SETTINGS}
    grouped = _grouped([(k[0], k[1]) for k in keys], results)
    for (name, phase), outs in grouped.items():
        table[name][phase] = counts([o.outcome for o in outs])
        mean_f[name][phase] = float(np.mean([o.mean_f_idl for o in outs]))
        outcomes[name][phase] = [o.outcome for o in outs]
    paired_p = {}
    for phase in phases:
        ok = {s: [o == "success" for o in outcomes[s][phase]] for s in SETTINGS}
        paired_p[phase] = {
            base: paired(ok["trained"], ok[base]).as_json() for base in ("initial", "best_fixed")
        }
    stale = sorted({p for p, info in policies.items() if info["stale"]})
    return {
        "paper": paper,
        "nominal": nominal,
        "seeds": seed_range,
        "runs_per_subtask": runs,
        "random_boxes": random_boxes,
        **table,
        "mean_f_idl": mean_f,
        "paired": paired_p,
        "outcomes": outcomes,
        "seed_list": sorted({k[3] for k in keys}),
        "boxes": {str(s): b for s, b in boxes.items()},
        "best_fixed_action": fixed,
        "policies": policies,
        "stale": stale,
    }


# Table IV's variants: (folder under the policy dir, nominal; None: the evaluation's).
TABLE_IV = {
    "il_rl": ("{phase}-stage2", None),
    "rl_only": ("ablation/{phase}-stage2-linear", "linear"),
    "position_only": ("ablation/{phase}-stage2-position-only", None),
}


def _definition(name: str, info: dict) -> str | None:
    """Why a Table IV policy does not match its row's definition, or None."""
    train = info.get("train") or {}
    if name == "rl_only":
        if info.get("nominal") != "linear":
            return f"trained under the {info.get('nominal')} nominal, not the linear one"
        init = str(train.get("init_from") or "")
        if init and "linear" not in init:
            return (
                f"its stage 1 ({init}) was not trained under the linear nominal: only RL uses "
                "the linear nominal throughout, its own stage 1 included"
            )
    if name == "position_only" and not train.get("position_only"):
        return "its force parameters were trained (not --position-only)"
    return None


def table_four(
    pdir: Path,
    *,
    runs: int = 20,
    nominal: str = "il",
    seed_range: str = "validation",
    phases: tuple[str, ...] = ("FT", "CT1"),
    workers: int = 2,
    allow_stale: bool = False,
) -> dict:
    """Table IV on <phase>-1: IL + RL (the Table I policy), only RL, only position control."""
    seed0 = seeds.seed_range(seed_range)
    jobs, keys, policies, definition, missing = [], [], {}, {}, {}
    for name, (folder, nom) in TABLE_IV.items():
        for phase in phases:
            path = Path(pdir) / folder.format(phase=phase) / "policy.pt"
            if name == "il_rl":  # the Table I policy, with its subtask policies
                path = subtask_policies(path).get(f"{phase}-1", path) if path.exists() else path
            if not path.exists():
                missing[f"{name}/{phase}"] = (
                    f"no {path}: train it with `python scripts/train_policies.py --phases {phase}`"
                )
                continue
            info = check_policy(path, allow_stale)
            policies[str(path)] = info
            why = _definition(name, info)
            if why:
                definition[f"{name}/{phase}"] = why
            spec = EnvSpec(phase=phase, paper="medium", with_paper=True, nominal=nom or nominal)
            for r in range(runs):
                jobs.append(Job(spec, f"{phase}-1", trial_seed(seed0, 0, r), str(path)))
                keys.append((name, phase))
    results = run_jobs(jobs, workers, desc="table IV")
    table: dict = {name: {} for name in TABLE_IV}
    ok: dict = {}
    for (name, phase), outs in _grouped(keys, results).items():
        table[name][phase] = counts([o.outcome for o in outs])
        ok[(name, phase)] = [o.success for o in outs]
    paired_p = {
        phase: {
            other: paired(ok[("il_rl", phase)], ok[(other, phase)]).as_json()
            for other in ("rl_only", "position_only")
            if ("il_rl", phase) in ok and (other, phase) in ok
        }
        for phase in phases
    }
    return {
        "paper": "medium",
        "nominal": nominal,
        "seeds": seed_range,
        "runs": runs,
        **table,
        "paired": paired_p,
        "missing": missing,
        "definition_not_met": definition,
        "policies": policies,
        "stale": sorted(p for p, i in policies.items() if i["stale"]),
    }
