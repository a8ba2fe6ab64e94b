"""`paperwrap reproduce`, `paperwrap freeze` and `paperwrap render-docs` (docs/reproduce.md)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer


def reproduce(
    quick: bool = typer.Option(
        False, help="reuse committed tables whose hashes match; recompute Table I"
    ),
    train: bool = typer.Option(
        False, help="first retrain every policy (scripts/train_policies.py --resume)"
    ),
    out: Path = typer.Option(Path("runs/reproduce"), help="folder of report.md and its PNGs"),
    results: Path = typer.Option(Path("results"), help="folder of the tables' JSON"),
    runs_scale: float = typer.Option(
        1.0, min=0.01, help="scale every run count (and the best_fixed grid below 1)"
    ),
    allow_stale: bool = typer.Option(
        False,
        help="dry run on stale policies: validation seeds only, marked 'stale policies: not a "
        "result', JSON under OUT/results",
    ),
    seeds: str | None = typer.Option(
        None, help="test (default) or validation (default with --allow-stale)"
    ),
    tables: str = typer.Option("1,1r,2,3,4,wrap", help="comma-separated: 1, 1r, 2, 3, 4, wrap"),
    workers: int = typer.Option(2, min=1, help="processes"),
    policy_dir: Path | None = typer.Option(None, help="policies (default: the committed ones)"),
    nominal: str = typer.Option("il", help="the nominal source of every table"),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object as the last line"),
) -> None:
    """Every table and figure of the paper, with Wilson intervals and paired tests."""
    from paperwrap.experiments.reproduce import Options, ReproduceError, final_line
    from paperwrap.experiments.reproduce import reproduce as run
    from paperwrap.experiments.table3 import LeakyModel
    from paperwrap.experiments.tables import StalePolicy

    opts = Options(
        quick=quick,
        train=train,
        out=out,
        results=results,
        runs_scale=runs_scale,
        allow_stale=allow_stale,
        seeds=seeds or ("validation" if allow_stale else "test"),
        tables=tuple(t.strip() for t in tables.split(",") if t.strip()),
        workers=workers,
        policy_dir=policy_dir,
        nominal=nominal,
        command="paperwrap reproduce " + " ".join(sys.argv[2:]),
    )
    try:
        summary = run(opts)
    except (StalePolicy, ReproduceError, LeakyModel, FileNotFoundError, ValueError) as exc:
        typer.echo(f"error: {exc}", err=True)
        raise SystemExit(2) from None
    if summary["stale"]:
        typer.echo(f"*** stale policies: not a result *** {summary['stale_note']}")
    typer.echo(f"report: {summary['report']}")
    if json_out:
        print(json.dumps(final_line(summary), default=str))


def freeze(
    results: Path = typer.Option(Path("results"), help="folder of freeze.md and freeze.json"),
    policy_dir: Path | None = typer.Option(None, help="policies (default: the committed ones)"),
) -> None:
    """Write results/freeze.md (and .json): every frozen choice, read from where it lives."""
    from paperwrap.experiments.freeze import write_freeze

    typer.echo(f"wrote {write_freeze(results, policy_dir)}")


def render_docs(
    results: Path = typer.Option(Path("results"), help="folder of the tables' JSON"),
    check: bool = typer.Option(False, help="only report files that differ (exit 1 if any)"),
) -> None:
    """Fill the <!-- results:NAME --> blocks of README.md and docs from results/*.json."""
    from paperwrap.experiments.render import DOCS, render_file

    changed = [d for d in DOCS if Path(d).exists() and render_file(Path(d), results, not check)]
    for d in changed:
        typer.echo(f"{'differs' if check else 'rendered'}: {d}")
    if check and changed:
        raise SystemExit(1)
