"""Retrain every committed RL policy, in order, and write their READMEs.

    python scripts/train_policies.py [--root runs/rl-committed] [--nominal il] [--scale 1.0]
                                     [--phases FT,CT1,CT2] [--skip-ablation] [--reuse-stage1]
                                     [--resume]

The paper's stages for each phase (1: no paper, 2: medium, 3: thin and thick), then the Table IV
ablation variants. Every run but the ablation's is followed by `paperwrap rl select`: the
snapshot with the best outcomes on the validation seeds (medium paper; stage 3 on its own
paper) becomes its policy, the one the next stage starts from. A 3k-step stage 3 has one
snapshot, its final policy, so selection keeps it. The ablation variants are not selected:
Table IV compares them at one budget. All are trained with seed 0 and one Ray actor (the
top-edge policies in one process, SUBTASK_POLICIES), with the paper's budgets (stage 1: 50k FT
/ 30k CT1 / 30k CT2, stage 2: 40k / 30k / 30k, stage 3: 20k per paper); about 3 h on two
cores (FT and CT2 77 min, CT1 40 min, the top-edge policies about 50 min), selections
included.
``--resume`` (what `paperwrap reproduce --train` passes) goes on where an interrupted retrain
stopped: a run with a ``summary.json`` is finished and kept, one with ``checkpoints/last`` goes
on from there (`rl train --resume`), and a finished selection (``selection.json``) is kept.
Each policy, its learning curves, its force-tracking plot and its ``episodes.csv`` (the
learning curves' data, which `paperwrap reproduce` redraws) are copied to
src/paperwrap/data/policies/ (ablation/ for Table IV), and each folder's README lists the exact
command, the budget and the hashes the policy stored.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEST = REPO / "src" / "paperwrap" / "data" / "policies"
# Budgets [env steps]: stage 1, stage 2, stage 3 (each of thin and thick), the paper's for every
# phase. Earlier sets ran reduced budgets (FT 9k/40k/3k, CT1 6k/30k/3k, CT2 6k/12k/3k); CT1's
# move to the paper's stage 1 lifted its best stage-2 validation count from 61 to 71 of 80, and
# its stage 3 at 20k beat the 3k run on both papers (docs/rl.md).
STEPS = {"FT": (50000, 40000, 20000), "CT1": (30000, 30000, 20000), "CT2": (30000, 30000, 20000)}
# Stage 1 never sees paper, and how its gains carry the sheet is left to chance: one FT stage 1
# succeeded 12 of 12 validation runs on paper at 5k steps and 0 of 12 at its end (9k). Its
# snapshots (every STAGE1_CHECKPOINT_EVERY steps) are scored on the medium paper with the force
# constants applied, STAGE1_SELECT_RUNS validation runs per subtask, and the best is handed on.
STAGE1_CHECKPOINT_EVERY = 3000
STAGE1_SELECT_RUNS = 5
# Stage 2 holds the actor for its first 5k steps (rl.config.STAGE2_CRITIC_WARMUP): 4k after it.
# Table IV's variants fine-tune for the paper's 20k steps and are selected on the validation
# seeds like every other stage 2 (earlier sets: 9k steps, unselected). Only RL uses the linear
# nominal throughout: its own stage 1 (LINEAR_STAGE1) included.
ABLATION_STEPS = 20000
# Subtask policies (`rl train --subtasks`, served in Tables I and II by `rl eval` in place of the
# phase policy there): tag, subtasks, options that replace COMMON's in both stages, and those of
# stage 2 alone. Each is a stage 2 from the phase's selected stage 1, at the phase's stage-2
# budget, and its own stage 3 on each paper, each selected on its subtasks. The top-edge presses
# need f_r below 0.5 N where the other presses take more, and the observation does not tell the top
# edge from the bottom before the touch, so the CT1 policy cannot give each its force (docs/rl.md).
# Its recipe is the best on the validation seeds of seven stage-2 runs (linear map, seeds 0, 1, 2;
# quadratic, seeds 0, 1; quadratic at a third of the preset's learning rate, seeds 0, 1): the
# quadratic force map, one process, SAC learning rate 1e-4 in stage 2. Its stage 3 keeps the
# preset's rate: from the chosen stage 2 that scored 17 of 20 on thin and 17 on thick paper, 1e-4
# there 15 and 17.
TOP_EDGE = {"--force-map": "quadratic", "--actors": "0"}
SUBTASK_POLICIES = {"CT1": [("top", "CT1-2,CT1-4", TOP_EDGE, {"--learning-rate": "0.0001"})]}
COMMON = ["--seed", "0", "--actors", "1", "--no-progress", "--json"]


def _with(opts: list[str], flags: dict[str, str]) -> list[str]:
    """``opts`` with each flag's value replaced, or the flag appended where it is missing."""
    out = list(opts)
    for flag, value in flags.items():
        if flag in out:
            out[out.index(flag) + 1] = value
        else:
            out += [flag, value]
    return out


def _cli(args: list[str]) -> dict:
    """Run `python -m paperwrap.cli ARGS`; its last stdout line, parsed as JSON."""
    cmd = [sys.executable, "-m", "paperwrap.cli", *args]
    print("+", " ".join(cmd[1:]), flush=True)
    out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if out.returncode != 0:  # show why: the command's own error is in its stderr
        sys.exit(f"{' '.join(cmd[1:])} failed (exit {out.returncode}):\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _train(args: list[str]) -> dict:
    return _cli(["rl", "train", *args])


RESUME = False  # --resume: keep finished runs and selections, go on from checkpoints


def _select(run: Path, runs: int = 10) -> int:
    """Install the run's best snapshot on the validation seeds (`rl select`); its step."""
    if RESUME and (run / "selection.json").exists():
        return int(json.loads((run / "selection.json").read_text())["selected"])
    return int(_cli(["rl", "select", str(run), "--runs", str(runs), "--json"])["selected"])


def _train_run(args: list[str], run: Path) -> Path:
    """`rl train ARGS` into ``run``; with --resume a finished run is kept and an interrupted
    one goes on from its last checkpoint. The run dir."""
    if RESUME and (run / "summary.json").exists() and (run / "policy.pt").exists():
        print(f"= {run}: finished, kept (--resume)", flush=True)
        return run
    if RESUME and (run / "checkpoints" / "last").exists():
        args = [*args, "--resume"]
    return Path(_train(args).get("run_dir", run))


def _copy(run: Path, dest: Path) -> dict:
    dest.mkdir(parents=True, exist_ok=True)
    for name in (
        "policy.pt",
        "learning_curves.png",
        "force_tracking.png",
        "selection.json",
        "episodes.csv",
    ):
        if (run / name).exists():
            shutil.copy2(run / name, dest / name)
    return json.loads((run / "config.json").read_text())


def _row(name: str, options: list[str], steps: int | str, cfg: dict) -> str:
    h = cfg.get("hashes", {})
    hashes = " / ".join(str(h.get(k, "?")) for k in ("physics", "env", "il"))
    opts = " ".join(options)
    return f"| `{name}` | `{opts}` | {steps} | {cfg.get('nominal', '?')} | {hashes} |"


def _merged(readme: Path, rows: list[str]) -> list[str]:
    """``rows`` with the rows of phases not retrained now kept from an existing README.

    A run with ``--phases`` retrains only those phases; the README still lists every committed
    policy, each phase's rows in FT, CT1, CT2 order.
    """

    def name(row: str) -> str:
        return row.split("`")[1]

    old = (
        [r for r in readme.read_text().splitlines() if r.startswith("| `")]
        if readme.exists()
        else []
    )
    new = {name(r): r for r in rows}
    # Old rows in their place (replaced where retrained), then rows new to the README.
    merged = [new.pop(name(r), r) for r in old] + list(new.values())
    order = {p: i for i, p in enumerate(STEPS)}
    return sorted(merged, key=lambda r: order.get(name(r).split("-")[0], len(order)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path("runs/rl-committed"))
    ap.add_argument("--nominal", default="il", help="il (the default), scripted or linear")
    ap.add_argument("--scale", type=float, default=1.0, help="multiply every budget")
    ap.add_argument("--phases", default="FT,CT1,CT2")
    ap.add_argument("--skip-ablation", action="store_true")
    ap.add_argument(
        "--reuse-stage1",
        action="store_true",
        help="keep a finished <root>/<phase>-stage1 run instead of training it again",
    )
    ap.add_argument(
        "--resume",
        action="store_true",
        help="keep finished runs and selections, go on from an interrupted run's checkpoint",
    )
    a = ap.parse_args()
    global RESUME
    RESUME = a.resume
    root = a.root
    head = (
        "| policy | options | steps | nominal | hashes (physics / env / il) |\n"
        "|---|---|---|---|---|"
    )
    rows, abl_rows = [], []
    for phase in a.phases.split(","):
        s1, s2, s3 = (max(1, round(n * a.scale)) for n in STEPS[phase])
        base = [*COMMON, "--root", str(root), "--nominal", a.nominal, "--phase", phase]
        stages = ((1, s1, None), (2, s2, None), (3, s3, "thin"), (3, s3, "thick"))
        for stage, steps, paper in stages:
            opts = [*base, "--stage", str(stage), "--steps", str(steps)]
            name = f"{phase}-stage{stage}" + (f"-{paper}" if paper else "")
            if paper:
                opts += ["--paper", paper]
            if stage == 1:
                opts += ["--checkpoint-every", str(STAGE1_CHECKPOINT_EVERY)]
            run = root / name
            if not (a.reuse_stage1 and stage == 1 and (run / "policy.pt").exists()):
                run = _train_run(opts, run)
            budget = str(steps)
            if stage == 1:  # scored on paper before hand-over (fixed force constants applied)
                budget += f" (step {_select(run, STAGE1_SELECT_RUNS)} selected on paper)"
            else:  # early stopping: stage 3 and Tables I/II get the validated snapshot
                budget += f" (step {_select(run)} selected)"
            rows.append(_row(name, opts, budget, _copy(run, DEST / name)))
        for tag, subtasks, flags, stage2_flags in SUBTASK_POLICIES.get(phase, []):
            name = f"{phase}-stage2+{tag}"
            opts = [*base, "--stage", "2", "--steps", str(s2), "--subtasks", subtasks]
            opts = _with(opts, {**flags, **stage2_flags})
            opts += ["--init-from", str(root / f"{phase}-stage1" / "policy.pt")]
            opts += ["--out", str(root / name)]
            run = _train_run(opts, root / name)
            budget = f"{s2} (step {_select(run)} selected)"
            rows.append(_row(name, opts, budget, _copy(run, DEST / name)))
            for paper in ("thin", "thick"):  # its stage 3, from it, as the phase's from its
                name3 = f"{phase}-stage3-{paper}+{tag}"
                opts = _with([*base, "--stage", "3", "--paper", paper, "--steps", str(s3)], flags)
                opts += ["--subtasks", subtasks, "--init-from", str(run / "policy.pt")]
                opts += ["--out", str(root / name3)]
                run3 = _train_run(opts, root / name3)
                budget = f"{s3} (step {_select(run3)} selected)"
                rows.append(_row(name3, opts, budget, _copy(run3, DEST / name3)))
        if a.skip_ablation or phase == "CT2":
            continue
        stage1 = root / f"{phase}-stage1" / "policy.pt"
        n = max(1, round(ABLATION_STEPS * a.scale))
        # Only RL's own stage 1, under the linear nominal, at the phase's stage-1 budget.
        lin1 = root / "ablation" / f"{phase}-stage1-linear"
        opts = [*COMMON, "--stage", "1", "--steps", str(s1), "--phase", phase]
        opts += ["--nominal", "linear", "--checkpoint-every", str(STAGE1_CHECKPOINT_EVERY)]
        opts += ["--out", str(lin1)]
        lin1 = _train_run(opts, lin1)
        budget = f"{s1} (step {_select(lin1, STAGE1_SELECT_RUNS)} selected on paper)"
        abl_rows.append(
            _row(f"{phase}-stage1-linear", opts, budget, _copy(lin1, DEST / "ablation" / lin1.name))
        )
        for suffix, extra, init in (
            ("-linear", ["--nominal", "linear"], lin1 / "policy.pt"),
            ("-position-only", ["--nominal", a.nominal, "--position-only"], stage1),
        ):
            name = f"{phase}-stage2{suffix}"
            opts = [*COMMON, "--stage", "2", "--steps", str(n), "--phase", phase, *extra]
            opts += ["--init-from", str(init), "--out", str(root / "ablation" / name)]
            run = _train_run(opts, root / "ablation" / name)
            budget = f"{n} (step {_select(run)} selected)"
            abl_rows.append(_row(name, opts, budget, _copy(run, DEST / "ablation" / name)))
    cmd = "`python -m paperwrap.cli rl train` followed by the options listed"
    (DEST / "README.md").write_text(
        "# Committed policies\n\nTrained by `python scripts/train_policies.py` (seed 0, one Ray "
        "actor, the paper's budgets, see docs/rl.md): "
        f"each is {cmd}, in this order. Each stage-2 and stage-3 run is then `python -m "
        "paperwrap.cli rl select RUN_DIR`: its best snapshot on the validation seeds is the "
        "policy here (the steps column names it; `selection.json` beside it has every "
        "snapshot's counts). `rl eval` "
        "loads them from here by default. A `<policy>+<tag>` folder holds a policy trained on "
        "some of the phase's subtasks (`--subtasks`); `rl eval` uses it for those subtasks in "
        f"place of `<policy>`.\n\n{head}\n" + "\n".join(_merged(DEST / "README.md", rows)) + "\n"
    )
    if abl_rows:
        (DEST / "ablation").mkdir(parents=True, exist_ok=True)
        (DEST / "ablation" / "README.md").write_text(
            "# Committed ablation policies (Table IV)\n\nThe same budget of stage 2 on the medium "
            "paper for each variant, each selected on the validation seeds: only position control "
            "from the phase's stage-1 policy, only RL from its own stage 1 under the linear "
            "nominal (IL + RL is the Table I policy), trained by "
            f"`python scripts/train_policies.py`: each is {cmd}. `rl eval --ablation` loads "
            f"them from here by default.\n\n{head}\n"
            + "\n".join(_merged(DEST / "ablation" / "README.md", abl_rows))
            + "\n"
        )


if __name__ == "__main__":
    main()
