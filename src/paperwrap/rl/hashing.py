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


def _source_digest(package: str) -> str:
    """The source files of a package: a change to the physics or env code changes the hash."""
    from importlib import resources

    h = hashlib.sha256()
    root = resources.files(package)
    for name in sorted(p.name for p in root.iterdir() if p.name.endswith(".py")):
        h.update(name.encode())
        h.update(root.joinpath(name).read_bytes())
    return h.hexdigest()[:16]


def config_hashes(paper: str, nominal: str, env_overrides: dict | None = None) -> dict[str, str]:
    """{"physics", "env", "il"}.

    physics: the cell configuration for this paper, the calibration and the simulator's source
    (paperwrap.sim); env: EnvConfig (without the fixed dims) and the source of paperwrap.envs and
    paperwrap.control; il: the IL networks' file hash (or the nominal used instead).
    """
    from importlib import resources

    from paperwrap.config import CellConfig
    from paperwrap.config.env import EnvConfig

    cell = CellConfig().model_copy(update={"material": paper}).model_dump(mode="json")
    calibration = resources.files("paperwrap.data").joinpath("calibration.json").read_text()
    env = EnvConfig(**(env_overrides or {})).model_dump(mode="json")
    env.pop("fixed_actions", None)  # the policy's own property, stored beside the hashes
    physics = [cell, calibration, _source_digest("paperwrap.sim")]
    env_part = [env, _source_digest("paperwrap.envs"), _source_digest("paperwrap.control")]
    return {"physics": _h(physics), "env": _h(env_part), "il": _il_hash(nominal)}


def check_hashes(stored: dict[str, str], current: dict[str, str], what: str) -> None:
    changed = [k for k in ("physics", "env", "il") if stored.get(k) != current.get(k)]
    if changed:
        detail = ", ".join(f"{k} ({stored.get(k)} -> {current.get(k)})" for k in changed)
        raise PolicyMismatch(
            f"{what} was trained on another configuration: {detail} changed. Retrain it with the "
            "command stored in its metadata (docs/rl.md), or pass --allow-mismatch to evaluate "
            "it anyway"
        )
