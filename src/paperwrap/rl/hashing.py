"""Hashes of what a policy was trained on: physics (cell), env settings, the IL nominal.

A checkpoint and a policy file store the three parts; `rl eval` recomputes them and refuses a
policy whose parts differ, naming the part, so that a table is never made with a policy trained
on another cell.
"""

from __future__ import annotations

import hashlib
import json

__all__ = ["PolicyMismatch", "check_hashes", "config_hashes"]


class PolicyMismatch(RuntimeError):
    pass


def _h(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _il_hash(nominal: str) -> str:
    if nominal != "il":
        return f"none ({nominal} nominal)"
    from paperwrap.rl.envs import make_nominal_source

    src = make_nominal_source("il")
    for attr in ("config_hash", "hash", "weights_hash"):
        value = getattr(src, attr, None)
        if value is not None:
            return str(value() if callable(value) else value)
    return "il (no hash exposed)"


def config_hashes(paper: str, nominal: str, env_overrides: dict | None = None) -> dict[str, str]:
    """{"physics", "env", "il"}: the cell for this paper, EnvConfig (without fixed dims), IL."""
    from paperwrap.config import CellConfig
    from paperwrap.config.env import EnvConfig

    cell = CellConfig().model_copy(update={"material": paper}).model_dump(mode="json")
    env = EnvConfig(**(env_overrides or {})).model_dump(mode="json")
    env.pop("fixed_actions", None)  # the policy's own property, stored beside the hashes
    return {"physics": _h(cell), "env": _h(env), "il": _il_hash(nominal)}


def check_hashes(stored: dict[str, str], current: dict[str, str], what: str) -> None:
    changed = [k for k in ("physics", "env", "il") if stored.get(k) != current.get(k)]
    if changed:
        detail = ", ".join(f"{k} ({stored.get(k)} -> {current.get(k)})" for k in changed)
        raise PolicyMismatch(
            f"{what} was trained on another configuration: {detail} changed. Retrain it with the "
            "command stored in its metadata (docs/rl.md), or pass --allow-mismatch to evaluate "
            "it anyway"
        )
