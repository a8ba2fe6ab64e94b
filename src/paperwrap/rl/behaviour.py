"""A digest of what the step path *does*: the behaviour a policy was trained on.

A policy's hash (paperwrap.rl.hashing) must change when the cell, the environment or the
controller behave differently, and only then: a comment, a rename or a compiled copy of the same
arithmetic must keep every committed policy. So the hash covers reference outputs, not source:

- ``control``: a recorded replay of the inner loop's inputs (every phase; IK branch flips, safety
  trips, absurd gains) through the control law, IK and safety checks the environment uses;
- ``physics``: scripted episodes of each scene kind with paper, read as sheet state and paper
  metrics, and the first reset states of a few seeds per scene variant;
- ``env``: 200-step rollouts per scene kind with a fixed action sequence (observation, reward,
  outcome).

Every output is rounded to a quantum far above floating-point noise before it is digested (the
noise of other thread counts, BLAS kernels and of the compiled path against the Python one is
measured by ``benchmarks/behaviour_noise.py``). Rounding alone cannot make a digest immune to
noise (a value sitting on a rounding boundary flips), so the outputs behind each digest are kept
(``reference_outputs``) and :func:`same_behaviour` accepts a digest that differs only by such
flips: every value within two quanta of the reference.

Computing the outputs takes tens of seconds per paper, so they are cached on disk, keyed by the
source of every ``paperwrap`` module the step path imported, the data files, the configs and the
library versions: a cache hit means nothing the step path reads has changed. The cache is a memo,
never a hash input.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import sys
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = [
    "QUANTA",
    "behaviour_outputs",
    "digest",
    "quantize",
    "reference_path",
    "same_behaviour",
    "save_reference",
]

#: Rounding quantum of each output group, in its units. Floating-point noise measured on the
#: rollouts is below 1e-9 of these (benchmarks/behaviour_noise.py).
QUANTA: dict[str, float] = {
    "control": 1e-7,  # m/s, rad/s, rad, N: commands, joint targets, forces of the replay
    "sheet": 1e-4,  # m: sheet vertex positions
    "plastic": 1e-3,  # MuJoCo plastic bend state (rad-like units)
    "metric": 1e-3,  # paper metrics (N/m, strain x 1e3, degrees)
    "obs": 1e-3,  # normalised observation units (obs scales in envs/wrap_env.py)
    "reward": 1e-3,
}
ROLLOUT_STEPS = 200
# One scene variant per row of envs/subtasks.py: long-side and end folds, bottom, top and
# vertical presses, the pinch.
RESET_SUBTASKS = ("FT-1", "FT-3", "CT1-1", "CT1-2", "CT1-5", "CT2-1")
RESET_SEEDS = (0, 1)
ROLLOUT_SUBTASKS = ("FT-1", "CT1-2", "CT2-1")
SCRIPTED_KINDS = ("fold", "press", "pinch")


def quantize(x, quantum: float) -> np.ndarray:
    """``x`` as int64 multiples of ``quantum`` (NaN as a fixed sentinel)."""
    a = np.asarray(x, dtype=np.float64)
    q = np.where(np.isfinite(a), np.round(a / quantum), -(2**62))
    return np.clip(q, -(2**62), 2**62).astype(np.int64)


def digest(outputs: dict[str, np.ndarray]) -> str:
    """sha256 of quantised outputs (names and shapes included), 16 hex digits."""
    h = hashlib.sha256()
    for name in sorted(outputs):
        a = np.ascontiguousarray(outputs[name], dtype=np.int64)
        h.update(name.encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


# ---------------------------------------------------------------------- the outputs
def _action_sequence(steps: int, seed: int = 7) -> np.ndarray:
    """A smooth, fixed action sequence: mid gains, a slow swing of every dim (not random
    jumps, which end a fold in its first second and would leave most of the path untested)."""
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, 13)
    freq = rng.uniform(0.02, 0.08, 13)
    t = np.arange(steps)[:, None]
    return (0.6 * np.sin(2 * np.pi * freq * t + phase)).astype(np.float32)


def _env(subtask: str, paper: str, env_overrides: dict | None):
    from paperwrap.envs import PaperWrapEnv

    return PaperWrapEnv(subtask=subtask, material=paper, config=dict(env_overrides or {}))


def _rollout(subtask: str, paper: str, env_overrides: dict | None, steps: int) -> dict:
    env = _env(subtask, paper, env_overrides)
    actions = _action_sequence(steps)
    obs_rows, rewards, ends = [], [], []
    obs, _ = env.reset(seed=0)
    obs_rows.append(obs)
    episode = 0
    for k in range(steps):
        obs, r, term, trunc, info = env.step(actions[k])
        obs_rows.append(obs)
        rewards.append(r)
        if term or trunc:
            if term:
                # Nothing acts on a terminated episode's last observation, and it is read after
                # the release and lift-off: on the thin pinch that transient moved by 6 obs units
                # between two machines running the same code and library versions.
                obs_rows.pop()
            ends.append([k, _OUTCOMES.index(info["outcome"])])
            episode += 1
            obs, _ = env.reset(seed=episode)
            obs_rows.append(obs)
    env.close()
    q = QUANTA
    return {
        f"env/{subtask}/obs": quantize(np.array(obs_rows), q["obs"]),
        f"env/{subtask}/reward": quantize(np.array(rewards), q["reward"]),
        f"env/{subtask}/ends": np.array(ends, dtype=np.int64).reshape(-1, 2),
    }


_OUTCOMES = ("success", "tear", "wrinkle", "no_crease", "not_reached")


def _reset_states(paper: str, env_overrides: dict | None, subtasks, seeds) -> dict:
    out = {}
    for sub in subtasks:
        env = _env(sub, paper, env_overrides)
        for seed in seeds:
            obs, _ = env.reset(seed=seed)
            key = f"reset/{sub}/{seed}"
            out[key + "/obs"] = quantize(obs, QUANTA["obs"])
            if env.cell.has_paper:
                out[key + "/sheet"] = quantize(env.cell.data.flexvert_xpos, QUANTA["sheet"])
        env.close()
    return out


def _scripted(paper: str, kinds) -> dict:
    from paperwrap.config import CellConfig
    from paperwrap.sim import PaperCell, run_scripted

    out = {}
    cfg = CellConfig().model_copy(update={"material": paper})
    for kind in kinds:
        cell = PaperCell(cfg, kind)
        res = run_scripted(cell, seed=0)
        sheet = cell.sheet_state()
        state = cell.paper_state()
        q = QUANTA
        out[f"scripted/{kind}/sheet"] = quantize(sheet.positions, q["sheet"])
        out[f"scripted/{kind}/plastic"] = quantize(sheet.plastic, q["plastic"])
        out[f"scripted/{kind}/metrics"] = quantize(
            [
                state.peak_tension,
                1e3 * state.max_strain,
                state.fold_plastic,
                state.wrinkle_dihedral_rms_deg,
                float(state.torn),
                float(res.ik_failures),
                float(res.slipped),
            ],
            q["metric"],
        )
        cell.close()
    return out


def _control_replay() -> dict:
    from paperwrap.control.replay import load_replay, run_replay

    res = run_replay(load_replay())
    return {f"control/{k}": quantize(v, QUANTA["control"]) for k, v in res.items()}


def compute_outputs(
    paper: str,
    env_overrides: dict | None = None,
    *,
    steps: int = ROLLOUT_STEPS,
    reset_subtasks=RESET_SUBTASKS,
    rollout_subtasks=ROLLOUT_SUBTASKS,
    scripted_kinds=SCRIPTED_KINDS,
    control: bool = True,
) -> dict[str, dict[str, np.ndarray]]:
    """The quantised reference outputs, by part ("control", "physics", "env"); uncached.

    The keyword arguments shrink the set for tests; the policy hashes use the defaults.
    """
    physics = _scripted(paper, scripted_kinds)
    physics.update(_reset_states(paper, env_overrides, reset_subtasks, RESET_SEEDS))
    env: dict = {}
    for sub in rollout_subtasks:
        env.update(_rollout(sub, paper, env_overrides, steps))
    return {"control": _control_replay() if control else {}, "physics": physics, "env": env}


# ---------------------------------------------------------------------- the cache
def _cache_dir() -> Path:
    root = os.environ.get("PAPERWRAP_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "paperwrap"
    return base / "behaviour"


_ROOTS = ("paperwrap.envs", "paperwrap.rl.behaviour", "paperwrap.control.replay")


def step_path_modules() -> list[str]:
    """Every paperwrap module the step path can import: the closure of the import statements
    (at any depth, inside functions too) from the environments, this module and the replay,
    read with ``ast`` so that it does not depend on what a process happened to import."""
    import importlib.util

    from paperwrap.import_graph import imported_names

    seen: set[str] = set()
    todo = list(_ROOTS)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        try:
            spec = importlib.util.find_spec(name)
        except (ImportError, AttributeError, ValueError):  # a name, not a module
            continue
        if spec is None or not spec.origin or not spec.origin.endswith(".py"):
            continue
        seen.add(name)
        pkg = name if spec.origin.endswith("__init__.py") else name.rpartition(".")[0]
        for t in imported_names(Path(spec.origin), pkg):
            parts = t.split(".")
            for k in range(1, len(parts) + 1):  # a package's __init__ runs on import
                prefix = ".".join(parts[:k])
                if prefix.startswith("paperwrap"):
                    todo.append(prefix)
    return sorted(seen)


def _step_path_sources() -> str:
    """Digest of the source of every module of :func:`step_path_modules`, the data files the
    step path reads, and the versions of the libraries that compute it (the cache key)."""
    import importlib.util

    import mujoco
    import numba

    from paperwrap.sim.crease import crease_constants, crease_model

    h = hashlib.sha256()
    for name in step_path_modules():
        h.update(name.encode())
        h.update(Path(importlib.util.find_spec(name).origin).read_bytes())
    data = resources.files("paperwrap.data")
    h.update(data.joinpath("calibration.json").read_bytes())
    h.update(data.joinpath("behaviour").joinpath("control_replay.npz").read_bytes())
    for v in (mujoco.__version__, np.__version__, numba.__version__, sys.version):
        h.update(v.encode())
    h.update(os.environ.get("PAPERWRAP_CONTROL", "").encode())
    # The crease model and its constants as the cell resolves them (a default, not the raw
    # variables, so that an unset variable and its default name the same cache).
    h.update(crease_model().encode())
    h.update(repr(crease_constants()).encode())
    return h.hexdigest()


def _save_npz(path: Path, parts: dict[str, dict[str, np.ndarray]]) -> None:
    flat = {f"{part}:{k}": v for part, d in parts.items() for k, v in d.items()}
    buf = io.BytesIO()
    np.savez_compressed(buf, **flat)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    tmp.write_bytes(buf.getvalue())
    tmp.replace(path)  # atomic: a parallel worker never reads half a file


def _load_npz(path: Path) -> dict[str, dict[str, np.ndarray]]:
    out: dict[str, dict[str, np.ndarray]] = {"control": {}, "physics": {}, "env": {}}
    with np.load(path) as f:
        for key in f.files:
            part, name = key.split(":", 1)
            out.setdefault(part, {})[name] = f[key]
    return out


_MEMO: dict[str, dict] = {}


def behaviour_outputs(paper: str, *, use_cache: bool = True) -> dict[str, dict[str, np.ndarray]]:
    """:func:`compute_outputs` of ``paper`` with the defaults, cached in memory and on disk
    ($PAPERWRAP_CACHE/behaviour, default ~/.cache/paperwrap/behaviour).

    The rollouts run the default EnvConfig: a policy's own env settings enter its hash as
    values (paperwrap.rl.hashing), so the outputs are one set per paper.
    """
    from paperwrap.config import CellConfig

    cell = CellConfig().model_copy(update={"material": paper}).model_dump_json()
    key = hashlib.sha256(
        "|".join([_step_path_sources(), cell, json.dumps(QUANTA)]).encode()
    ).hexdigest()[:24]
    if key in _MEMO:
        return _MEMO[key]
    path = _cache_dir() / f"{paper}-{key}.npz"
    if use_cache and path.is_file():
        try:
            _MEMO[key] = _load_npz(path)
            return _MEMO[key]
        except (OSError, ValueError, KeyError) as exc:  # corrupt: say so, recompute
            print(f"behaviour cache {path} unreadable ({exc}); recomputing", file=sys.stderr)
            path.unlink(missing_ok=True)
    out = compute_outputs(paper)
    if use_cache:
        _save_npz(path, out)
    _MEMO[key] = out
    return out


# ---------------------------------------------------------------------- references
def reference_path(part: str, value: str) -> Path:
    """Where the outputs behind a digest are kept: paperwrap/data/behaviour for the committed
    policies' digests, else the cache (a training run keeps its own there)."""
    name = f"{part}-{value}.npz"
    committed = Path(str(resources.files("paperwrap.data"))) / "behaviour" / name
    return committed if committed.is_file() else _cache_dir() / "references" / name


def save_reference(
    part: str, value: str, outputs: dict[str, np.ndarray], config: str, path: Path | None = None
) -> Path:
    """Keep the outputs (and the config text hashed with them) behind ``value`` of ``part``."""
    path = path or reference_path(part, value)
    _save_npz(path, {part: {**outputs, "__config__": np.array(config)}})
    return path


def same_behaviour(
    part: str,
    stored: str,
    outputs: dict[str, np.ndarray],
    config: str,
    tolerance_quanta: int = 2,
) -> tuple[bool, str]:
    """Whether ``outputs`` are the behaviour behind the stored digest up to rounding flips:
    the same config text, every output within ``tolerance_quanta`` of the kept reference.

    Returns (same, why): why names the output that moved most, and by how many quanta.
    """
    path = reference_path(part, stored)
    if not path.is_file():
        return False, f"no reference outputs kept for {part} {stored}"
    ref = dict(_load_npz(path).get(part, {}))
    ref_config = str(ref.pop("__config__", ""))
    if ref_config != config:
        return False, f"the {part} configuration differs from the one hashed into {stored}"
    if set(ref) != set(outputs):
        missing = sorted(set(ref) ^ set(outputs))[:3]
        return False, f"the {part} outputs differ in what they hold ({', '.join(missing)})"
    worst, where = 0, ""
    for name, a in outputs.items():
        b = ref[name]
        if a.shape != b.shape:
            return False, f"{name} has shape {a.shape}, the reference {b.shape}"
        if a.size:
            d = int(np.max(np.abs(a.astype(np.int64) - b.astype(np.int64))))
            if d > worst:
                worst, where = d, name
    if worst <= tolerance_quanta:
        return True, f"within {worst} quanta of the reference"
    return False, f"{where} moved by {worst} quanta"
