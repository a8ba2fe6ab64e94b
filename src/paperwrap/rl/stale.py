"""Stale policies: committed policies whose behaviour hashes no longer match this tree.

A change of behaviour (new physics, new variation) lands before the retrain that follows it
(about three hours). In between, each committed policy it touches is *marked stale* in its own
metadata (``meta["stale"]``: since when, why, and the command that retrains it), so that
``rl eval`` refuses it with that command and the test of the committed set accepts it, while
main stays green. A retrain writes a fresh policy without the mark.
"""

from __future__ import annotations

import datetime
import subprocess
from pathlib import Path

__all__ = ["mark_stale", "retrain_for", "stale_reason"]


def retrain_for(meta: dict) -> str:
    """The command that retrains a committed policy of ``meta``'s phase, with the others."""
    phase = meta.get("phase", "FT,CT1,CT2")
    return f"python scripts/train_policies.py --phases {phase}"


def stale_reason(meta: dict) -> str | None:
    """A sentence saying why and since when the policy is stale, with the command; or None."""
    s = meta.get("stale")
    if not s:
        return None
    return f"stale since {s['since']} ({s['why']}); retrain it with `{s['retrain']}`"


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        )
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown commit"


def mark_stale(path: Path, why: str, current: dict[str, str]) -> bool:
    """Mark the policy at ``path`` stale when its hashes differ from ``current``; returns
    whether it was marked. Weights and the rest of the metadata are kept as they are."""
    import torch

    if not why.strip():
        raise ValueError("say why the policies are stale (--why)")
    state = torch.load(path, map_location="cpu", weights_only=False)
    meta = state["meta"]
    changed = [k for k in ("physics", "env", "il") if meta["hashes"].get(k) != current.get(k)]
    if not changed:
        return False
    meta["stale"] = {
        "since": f"{datetime.date.today().isoformat()} {_commit()}",
        "why": f"{why.strip()}: {', '.join(changed)} hash changed",
        "retrain": retrain_for(meta),
        "hashes_now": {k: current[k] for k in changed},
    }
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    tmp.replace(path)  # atomic: an interrupted mark never leaves half a policy
    return True
