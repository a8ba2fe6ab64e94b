"""report.md of a reproduction: every table beside the paper's, with its figures.

Rates carry their Wilson 95 % interval, trained-vs-baseline rows their exact McNemar p-value
(paired seeds). Figures: success rates with their intervals beside the paper's (one PNG a
table), Table III's accuracies, the learning curves of every policy and the FT-1 / CT1-1
force-tracking plots.
"""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import numpy as np

from paperwrap.experiments.paper_tables import (
    PAPER_TABLE_I_COUNTS,
    PAPER_TABLE_II,
    PAPER_TABLE_II_F_IDL,
    PAPER_TABLE_IV,
)
from paperwrap.experiments.stats import wilson

__all__ = ["STALE_BANNER", "curves", "force_plots", "rate_plot", "write_report"]

STALE_BANNER = "stale policies: not a result"
_SETTINGS = ("initial", "trained", "best_fixed")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _cell(c: dict | None, key: str = "success") -> str:
    if not c:
        return "–"
    lo, hi = wilson(c[key], c["runs"])
    return f"{c[key]}/{c['runs']} [{lo:.2f}, {hi:.2f}]"


def _paper_cell(t: tuple[int, int, int, int] | None) -> str:
    return "–" if t is None else f"{t[0]}/{t[3]} ({t[1]} T, {t[2]} W)"


def rate_plot(rows: list[tuple[str, dict, tuple | None]], title: str, path: Path) -> Path:
    """Bars of success rate with Wilson 95 % whiskers; the paper's rate as a black tick.

    ``rows``: (label, counts, the paper's (success, tears, wrinkles, runs) or None).
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(4.0, 0.6 * len(rows) + 1.5), 3.4))
    x = np.arange(len(rows))
    rate = [c["success"] / c["runs"] if c and c["runs"] else 0.0 for _, c, _ in rows]
    ci = [wilson(c["success"], c["runs"]) if c else (0.0, 0.0) for _, c, _ in rows]
    err = np.array(
        [
            [r - lo for r, (lo, _) in zip(rate, ci, strict=True)],
            [hi - r for r, (_, hi) in zip(rate, ci, strict=True)],
        ]
    )
    ax.bar(x, rate, yerr=err, capsize=3, color="C0", label="ours (Wilson 95 %)")
    px = [i for i, (_, _, p) in enumerate(rows) if p]
    py = [rows[i][2][0] / rows[i][2][3] for i in px]
    if px:
        ax.scatter(px, py, marker="_", s=400, color="k", label="paper", zorder=3)
    ax.set_xticks(x, [r[0] for r in rows], rotation=45, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def curves(policy_dir: Path, out: Path) -> list[dict]:
    """The learning curves of every policy folder: {"policy", "png", "source"}.

    Drawn here from the folder's ``episodes.csv`` (EMA of reward and of steps per episode, with
    the optimal and success-reward lines: rl.plots.learning_curves) where the folder keeps one;
    else the figure stored at training time is copied, and the source says so.
    """
    from paperwrap.rl.plots import learning_curves

    out.mkdir(parents=True, exist_ok=True)
    found = []
    for folder in sorted(p.parent for p in Path(policy_dir).rglob("policy.pt")):
        name = str(folder.relative_to(policy_dir)).replace("/", "_")
        dest = out / name
        dest.mkdir(parents=True, exist_ok=True)
        if (folder / "episodes.csv").exists():
            for f in ("episodes.csv", "selection.json"):
                if (folder / f).exists():
                    shutil.copy2(folder / f, dest / f)
            png = learning_curves(dest)
            with (folder / "episodes.csv").open() as fh:
                n = sum(1 for _ in csv.DictReader(fh))
            found.append(
                {"policy": name, "png": str(png), "source": f"episodes.csv ({n} episodes)"}
            )
        elif (folder / "learning_curves.png").exists():
            shutil.copy2(folder / "learning_curves.png", dest / "learning_curves.png")
            found.append(
                {
                    "policy": name,
                    "png": str(dest / "learning_curves.png"),
                    "source": "the figure stored at training time (no episodes.csv in the folder)",
                }
            )
    return found


def force_plots(policy_dir: Path, out: Path, nominal: str, seed: int) -> list[dict]:
    """FT-1 and CT1-1 force tracking (target f_idl against the wrist, world x, y, z)."""
    from paperwrap.rl.envs import EnvSpec
    from paperwrap.rl.plots import force_tracking
    from paperwrap.rl.policy_file import load_policy

    out.mkdir(parents=True, exist_ok=True)
    done = []
    for phase in ("FT", "CT1"):
        path = Path(policy_dir) / f"{phase}-stage2" / "policy.pt"
        if not path.exists():
            continue
        pol = load_policy(path)
        spec = EnvSpec(phase=phase, paper="medium", with_paper=True, nominal=nominal)
        png, outcome = force_tracking(
            pol, spec, out / f"force_{phase}-1.png", seed=seed, subtask=f"{phase}-1"
        )
        done.append({"subtask": f"{phase}-1", "png": str(png), "outcome": outcome})
    return done


def _rel(path: str | Path, base: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path)


def _table_rows(t: dict, phases: list[str], paper_counts: dict | None) -> list[str]:
    lines = [
        "| phase | setting | success [95 % CI] | tears | wrinkles | no crease | not reached "
        "| mean ‖f_idl‖ N | paired p vs trained | paper |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for phase in phases:
        for s in _SETTINGS:
            c = t.get(s, {}).get(phase)
            if not c:
                continue
            p = t.get("paired", {}).get(phase, {}).get(s, {}).get("p") if s != "trained" else None
            f = t.get("mean_f_idl", {}).get(s, {}).get(phase)
            paper = (paper_counts or {}).get(s, {}).get(phase)
            lines.append(
                f"| {phase} | {s} | {_cell(c)} | {c['tears']} | {c['wrinkles']} | "
                f"{c['no_crease']} | {c['not_reached']} | "
                f"{'–' if f is None or phase == 'CT2' else f'{f:.2f}'} | "
                f"{'–' if p is None else f'{p:.3g}'} | {_paper_cell(paper)} |"
            )
    return lines


def write_report(summary: dict, out: Path) -> Path:
    """report.md (and its PNGs) in ``out`` from a reproduction's summary."""
    out.mkdir(parents=True, exist_ok=True)
    figs = out / "figures"
    figs.mkdir(exist_ok=True)
    L: list[str] = ["# Reproduction of the paper's experiments", ""]
    if summary.get("stale"):
        L += [f"> **{STALE_BANNER}.** {summary['stale_note']}", ""]
    L += [
        f"Seed range: **{summary['seeds']}**; runs scale {summary['runs_scale']}; "
        f"nominal {summary['nominal']}; {'quick' if summary.get('quick') else 'full'} run.",
        "",
    ]
    tables = summary["tables"]
    for key, title, paper_counts in (
        ("table1", "Table I (medium paper)", PAPER_TABLE_I_COUNTS),
        ("table1_random_boxes", "Table I-R (random boxes within Table III's ranges)", None),
    ):
        t = tables.get(key, {})
        L += [f"## {title}", ""]
        if "unavailable" in t:
            L += [f"Not available: {t['unavailable']}", ""]
            continue
        L.append(f"Source: {t['source']}.")
        L += ["", *_table_rows(t["table"], list(t["table"]["trained"]), paper_counts), ""]
        rows = [
            (f"{ph} {s}", t["table"][s][ph], (paper_counts or {}).get(s, {}).get(ph))
            for ph in t["table"]["trained"]
            for s in _SETTINGS
        ]
        png = rate_plot(rows, title, figs / f"{key}.png")
        L += [f"![{title}]({_rel(png, out)})", ""]
    t2 = tables.get("table2", {})
    L += ["## Table II (thin, medium, thick)", ""]
    if "unavailable" in t2:
        L += [f"Not available: {t2['unavailable']}", ""]
    else:
        L.append(f"Source: {t2['source']}.")
        rows = []
        for paper, t in t2["table"].items():
            L += ["", f"### {paper}", ""]
            pc = {"trained": PAPER_TABLE_II.get(paper, {})}
            L += _table_rows(t, list(t["trained"]), pc)
            ours = t.get("mean_f_idl", {}).get("trained", {})
            theirs = PAPER_TABLE_II_F_IDL.get(paper, {})
            L += [
                "",
                "mean ‖f_idl‖ trained, ours / paper: "
                + ", ".join(
                    f"{ph} {ours[ph]:.2f} / {theirs[ph]:.2f} N" for ph in theirs if ph in ours
                ),
            ]
            rows += [
                (f"{paper} {ph}", t["trained"][ph], PAPER_TABLE_II.get(paper, {}).get(ph))
                for ph in t["trained"]
            ]
        png = rate_plot(rows, "Table II: trained success by paper", figs / "table2.png")
        L += ["", f"![Table II]({_rel(png, out)})", ""]
    t3 = tables.get("table3", {})
    L += ["## Table III (phase estimation on held-out boxes)", ""]
    if "unavailable" in t3:
        L += [f"Not available: {t3['unavailable']}", ""]
    else:
        r = t3["table"]
        L += [
            f"Source: {t3['source']}. {r['boxes_per_condition']} boxes a condition; leaks "
            f"(test boxes within 1 cm of a training box): {r['leaks']}.",
            "",
            "| condition | FT | CT1 | CT2 | boxes |",
            "|---|---|---|---|---|",
        ]
        for cond, acc in r["table3"].items():
            paper = r["paper"][cond]
            L.append(
                f"| {cond} | "
                + " | ".join(
                    f"{100 * acc[p]:.1f} % ({100 * paper[p]:.1f} %)" for p in ("FT", "CT1", "CT2")
                )
                + f" | {r['samples'][cond]['boxes']} |"
            )
        L.append("")
    t4 = tables.get("table4", {})
    L += ["## Table IV (ablation, FT-1 and CT1-1)", ""]
    if "unavailable" in t4:
        L += [f"Not available: {t4['unavailable']}", ""]
    else:
        r = t4["table"]
        L += [
            f"Source: {t4['source']}.",
            "",
            "| variant | subtask | success [95 % CI] | tears | wrinkles | paired p vs IL + RL "
            "| paper |",
            "|---|---|---|---|---|---|---|",
        ]
        rows = []
        for v in ("il_rl", "rl_only", "position_only"):
            for ph, c in r.get(v, {}).items():
                p = r["paired"].get(ph, {}).get(v, {}).get("p")
                L.append(
                    f"| {v} | {ph}-1 | {_cell(c)} | {c['tears']} | {c['wrinkles']} | "
                    f"{'–' if p is None else f'{p:.3g}'} | "
                    f"{_paper_cell(PAPER_TABLE_IV[v].get(ph))} |"
                )
                rows.append((f"{v} {ph}-1", c, PAPER_TABLE_IV[v].get(ph)))
        for k, why in {**r.get("missing", {}), **r.get("definition_not_met", {})}.items():
            L.append(f"\n- {k}: {why}")
        if rows:
            png = rate_plot(rows, "Table IV", figs / "table4.png")
            L += ["", f"![Table IV]({_rel(png, out)})"]
        L.append("")
    w = summary["wrap"]
    L += [
        "## Whole wrap",
        "",
        f"Not available: {w['reason']}"
        if not w.get("available")
        else f"Success rate {w['success_rate']:.2f}",
        "",
    ]
    L += ["## Learning curves", ""]
    for c in summary.get("curves", []):
        L += [
            f"**{c['policy']}** ({c['source']})",
            "",
            f"![{c['policy']}]({_rel(c['png'], out)})",
            "",
        ]
    L += ["## Force tracking", ""]
    for f in summary.get("force", []):
        L += [
            f"**{f['subtask']}** ({f['outcome']})",
            "",
            f"![{f['subtask']}]({_rel(f['png'], out)})",
            "",
        ]
    bf = summary.get("best_fixed", {})
    if bf:
        L += [
            "## best_fixed (searched on the selection seeds)",
            "",
            "| paper | phase | f_r N | kf | kp | success on selection seeds | candidates |",
            "|---|---|---|---|---|---|---|",
        ]
        for b in bf.values():
            c = b["counts"]
            L.append(
                f"| {b['paper']} | {b['phase']} | {b['best']['f_r']} | {b['best']['kf']} | "
                f"{b['best']['kp']} | {c['success']}/{c['runs']} | {b['grid_size']} |"
            )
        L.append("")
    L += [
        "## Provenance",
        "",
        f"- commit: {summary['commit']}",
        f"- command: `{summary['command']}`",
        f"- machine: {', '.join(f'{k} {v}' for k, v in summary['machine'].items())}",
        "- hashes (physics / env / il) per paper: "
        + "; ".join(
            f"{p}: {h['physics']} / {h['env']} / {h['il']}" for p, h in summary["hashes"].items()
        ),
        "- policies (sha256 of policy.pt, and the command that trained each):",
    ]
    for p, info in sorted(summary.get("policies", {}).items()):
        stale = f" — **stale**: {info['stale']}" if info.get("stale") else ""
        L.append(f"  - `{_rel(p, Path.cwd())}` {info['sha256']}: `{info['command']}`{stale}")
    L.append("")
    path = out / "report.md"
    path.write_text("\n".join(L))
    return path
