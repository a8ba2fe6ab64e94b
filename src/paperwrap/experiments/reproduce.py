"""`paperwrap reproduce`: every table and figure of the paper under one protocol.

Order: (optionally) retrain every policy (scripts/train_policies.py --resume); check every
policy (a stale one is refused with its reason and retrain command, unless ``allow_stale``);
search best_fixed per phase and paper on the selection seeds; Table I with its paired tests;
then Tables I-R, II, III and IV; the learning curves and force-tracking plots; report.md.

Each table's JSON goes to ``results/<name>.json`` with a reuse key: the sha256 of every policy
file, the behaviour hashes of every paper, the seed range, the runs scale and the nominal.
``quick`` reuses a committed table whose key equals this tree's and recomputes Table I.
The test range is read only on a tree without uncommitted changes (rl.seeds), and each reading
is logged; a dry run on stale policies (``allow_stale``) never reads it and never writes to
``results/``: its JSON goes to ``OUT/results`` and its report says "stale policies: not a
result".
"""

from __future__ import annotations

import datetime
import json
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from paperwrap.experiments.report import STALE_BANNER, curves, force_plots, write_report
from paperwrap.rl.config import PHASES

__all__ = ["ALL_TABLES", "Options", "ReproduceError", "final_line", "reproduce"]

ALL_TABLES = ("1", "1r", "2", "3", "4", "wrap")
WRAP_REASON = (
    "`paperwrap wrap` (the whole 16-subtask wrap with the learned policies) does not exist yet, "
    "so there is no whole-wrap success rate to report"
)


class ReproduceError(RuntimeError):
    """Refused before anything ran: the reason is the message."""


@dataclass
class Options:
    quick: bool = False
    train: bool = False
    out: Path = Path("runs/reproduce")
    results: Path = Path("results")
    runs_scale: float = 1.0
    allow_stale: bool = False
    seeds: str = "test"
    tables: tuple[str, ...] = ALL_TABLES
    workers: int = 2
    policy_dir: Path | None = None
    nominal: str = "il"
    command: str = "paperwrap reproduce"
    train_args: list[str] = field(default_factory=list)


def _n(base: int, scale: float, low: int = 1) -> int:
    return max(low, round(base * scale))


def _repo() -> Path:
    return Path(__file__).resolve().parents[3]


def _train(opts: Options) -> None:
    """scripts/train_policies.py --resume: finished stages are kept, an interrupted one goes on."""
    script = _repo() / "scripts" / "train_policies.py"
    cmd = [sys.executable, str(script), "--resume", *opts.train_args]
    if opts.runs_scale != 1.0:
        cmd += ["--scale", str(opts.runs_scale)]
    print("+", " ".join(cmd), flush=True)
    if subprocess.run(cmd, cwd=_repo()).returncode != 0:
        raise ReproduceError(
            f"{' '.join(cmd)} failed: run `paperwrap reproduce --train` again to resume"
        )


def _key(opts: Options, policies: dict, hashes: dict, table: str) -> dict:
    return {
        "table": table,
        "policies": {p: i["sha256"] for p, i in sorted(policies.items())},
        "hashes": hashes,
        "seeds": opts.seeds,
        "runs_scale": opts.runs_scale,
        "nominal": opts.nominal,
    }


def _reuse(path: Path, key: dict) -> dict | None:
    if not path.exists():
        return None
    data = json.loads(path.read_text())
    if data.get("key") != key or data.get("stale"):
        return None
    return data


def _git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "-C", str(_repo()), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def reproduce(opts: Options) -> dict:
    """Run the reproduction; returns the summary (also written as OUT/summary.json)."""
    from paperwrap.experiments import tables as tabs
    from paperwrap.rl.evaluate import default_policy_dir, machine
    from paperwrap.rl.seeds import DirtyTree, log_test_reading, require_clean_tree, seed_range

    seed_range(opts.seeds)  # a bad name fails here
    bad = [t for t in opts.tables if t not in ALL_TABLES]
    if bad:
        raise ReproduceError(f"unknown table {', '.join(bad)}: use {', '.join(ALL_TABLES)}")
    if opts.allow_stale and opts.seeds == "test":
        raise ReproduceError(
            "a dry run on stale policies never reads the test range: pass --seeds validation "
            "with --allow-stale"
        )
    commit = None
    if opts.seeds == "test":
        try:
            commit = require_clean_tree()
        except DirtyTree as exc:
            raise ReproduceError(str(exc)) from None
    if opts.train:
        _train(opts)
    pdir = Path(opts.policy_dir or default_policy_dir())
    papers = ["medium"] + (["thin", "thick"] if "2" in opts.tables else [])
    # Every policy first: a stale one stops the run before anything is computed.
    policies: dict[str, dict] = {}
    for path in sorted(pdir.rglob("policy.pt")):
        info = tabs.check_policy(path, opts.allow_stale)
        policies[str(path)] = info
    if not policies:
        raise ReproduceError(f"no policies under {pdir}: `paperwrap reproduce --train`")
    hashes = {p: tabs._current_hashes(p, opts.nominal, "{}") for p in papers}
    stale = sorted(p for p, i in policies.items() if i["stale"])
    results_dir = opts.out / "results" if stale else opts.results
    results_dir.mkdir(parents=True, exist_ok=True)
    runs = _n(10, opts.runs_scale)
    summary: dict = {
        "seeds": opts.seeds,
        "runs_scale": opts.runs_scale,
        "quick": opts.quick,
        "nominal": opts.nominal,
        "stale": bool(stale),
        "stale_note": (
            f"{len(stale)} of {len(policies)} policies do not describe this tree "
            "(--allow-stale): the numbers below show that the pipeline runs, nothing about "
            "the method"
            if stale
            else ""
        ),
        "commit": commit or _git_commit(),
        "command": opts.command,
        "machine": machine(),
        "hashes": hashes,
        "policies": policies,
        "tables": {},
        "best_fixed": {},
    }
    stamp = {
        "commit": summary["commit"],
        "machine": summary["machine"],
        "command": opts.command,
        "time": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "stale": bool(stale),
        **({"note": STALE_BANNER} if stale else {}),
    }

    def save(name: str, table: dict, key: dict, source: str) -> dict:
        data = {"name": name, "key": key, "table": table, **stamp, "source": source}
        (results_dir / f"{name}.json").write_text(json.dumps(data, indent=2, default=str))
        return data

    def fixed(paper: str) -> dict[str, list[float]]:
        key = _key(opts, {}, {paper: hashes[paper]}, f"best_fixed_{paper}")
        got = _reuse(opts.results / f"best_fixed_{paper}.json", key) if opts.quick else None
        if got is None:
            found = {
                ph: tabs.best_fixed(
                    ph, paper, opts.nominal, scale=min(1.0, opts.runs_scale), workers=opts.workers
                )
                for ph in PHASES
            }
            got = save(f"best_fixed_{paper}", found, key, "computed")
        for ph, b in got["table"].items():
            summary["best_fixed"][f"{paper}/{ph}"] = b
        return {ph: b["action"] for ph, b in got["table"].items()}

    def table(name: str, compute, *, always: bool = False) -> dict:
        key = _key(opts, policies, hashes, name)
        got = None if always or not opts.quick else _reuse(opts.results / f"{name}.json", key)
        if got is not None:
            got["source"] = f"reused results/{name}.json (hashes match; {got['time']})"
            return got
        return save(name, compute(), key, f"computed now ({'quick' if opts.quick else 'full'})")

    def one(paper: str, random_boxes: bool = False):
        return lambda: tabs.table_one(
            pdir,
            paper=paper,
            runs=runs,
            nominal=opts.nominal,
            seed_range=opts.seeds,
            fixed=fixed(paper),
            random_boxes=random_boxes,
            workers=opts.workers,
            allow_stale=opts.allow_stale,
        )

    tb = summary["tables"]
    tb["table1"] = table("table1", one("medium"), always=True)
    if "1r" in opts.tables:
        tb["table1_random_boxes"] = table("table1_random_boxes", one("medium", True))
    if "2" in opts.tables:
        per = {"medium": tb["table1"]["table"]}
        for paper in ("thin", "thick"):
            per[paper] = table(f"table2_{paper}", one(paper))["table"]
        tb["table2"] = {"table": per, "source": "Table I for medium; thin and thick as listed"}
    if "3" in opts.tables:
        tb["table3"] = _table3(opts, hashes, table)
    if "4" in opts.tables:
        tb["table4"] = table(
            "table4",
            lambda: tabs.table_four(
                pdir,
                runs=_n(20, opts.runs_scale),
                nominal=opts.nominal,
                seed_range=opts.seeds,
                workers=opts.workers,
                allow_stale=opts.allow_stale,
            ),
        )
    for k in ("table1_random_boxes", "table2", "table3", "table4"):
        tb.setdefault(k, {"unavailable": "not asked for (--tables)"})
    summary["wrap"] = {"available": False, "success_rate": None, "reason": WRAP_REASON}
    figs = opts.out / "figures"
    summary["curves"] = curves(pdir, figs / "curves")
    summary["force"] = force_plots(pdir, figs, opts.nominal, seed_range(opts.seeds))
    if opts.seeds == "test":
        log_test_reading(
            {"what": f"paperwrap reproduce ({opts.command})", "result": final_line(summary)},
            commit or "",
        )
    summary["report"] = str(write_report(summary, opts.out))
    (opts.out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary


def _table3(opts: Options, hashes: dict, table) -> dict:
    from paperwrap.experiments.table3 import LeakyModel, run_table3
    from paperwrap.il.model import ILModel, ModelError

    try:
        model = ILModel.load(None)
    except ModelError as exc:
        return {"unavailable": f"no IL model: {exc}"}
    try:
        return table(
            "table3",
            lambda: run_table3(
                model, boxes=_n(20, opts.runs_scale, 2), allow_leak=opts.allow_stale
            ),
        )
    except LeakyModel as exc:
        raise ReproduceError(str(exc)) from None


def _strip(t: dict, phases: list[str]) -> dict:
    keys = ("runs", "success", "tears", "wrinkles", "no_crease", "not_reached")
    return {
        s: {ph: {k: t[s][ph][k] for k in keys} for ph in phases if ph in t[s]}
        for s in ("initial", "trained", "best_fixed")
    }


def final_line(summary: dict) -> dict:
    """The issue's JSON object: counts, Table III's accuracies, paired p-values, the report."""
    tb = summary["tables"]
    t1 = tb["table1"]["table"]
    phases = list(t1["trained"])
    out: dict = {"table1": _strip(t1, phases)}
    r = tb.get("table1_random_boxes", {})
    out["table1_random_boxes"] = _strip(r["table"], phases) if "table" in r else r
    t2 = tb.get("table2", {})
    if "table" in t2:
        out["table2"] = {}
        for paper, t in t2["table"].items():
            s = _strip(t, phases)
            for setting, per in s.items():
                for ph, c in per.items():
                    c["mean_f_idl"] = t["mean_f_idl"][setting][ph]
            out["table2"][paper] = s
    else:
        out["table2"] = t2
    t3 = tb.get("table3", {})
    out["table3"] = t3["table"]["table3"] if "table" in t3 else t3
    t4 = tb.get("table4", {})
    if "table" in t4:
        out["table4"] = {
            v: {f"{ph}-1": c for ph, c in t4["table"][v].items()}
            for v in ("il_rl", "rl_only", "position_only")
        }
    else:
        out["table4"] = t4
    out["paired_p"] = {
        ph: {b: t1["paired"][ph][b]["p"] for b in ("initial", "best_fixed")} for ph in phases
    }
    w = summary["wrap"]
    out["wrap"] = {
        "success_rate": w["success_rate"],
        **({} if w["available"] else {"reason": w["reason"]}),
    }
    out["report"] = summary.get("report")
    out["seeds"] = summary["seeds"]
    if summary.get("stale"):
        out["stale"] = STALE_BANNER
    return out
