"""Deterministic evaluation episodes on a pool of processes, on the default box or on any box.

The reproduction's tables share one kind of job: one deterministic episode of a policy (a
``policy.pt`` path) or of a constant action (a list of 13 normalised numbers) on a subtask, a
seed, a paper and a nominal source, optionally on a box of another size (Table I-R: the box is
rebuilt with its sheet scaled to it, ``demos.paths.cell_config_for_box``). Each job returns its
outcome and the episode's mean ‖f_idl‖, in job order, so that settings that ran the same seeds
can be compared seed by seed.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from paperwrap.rl.envs import EnvSpec

__all__ = ["Job", "Outcome", "run_jobs"]


@dataclass(frozen=True)
class Job:
    spec: EnvSpec
    subtask: str
    seed: int
    actor: str | tuple[float, ...]  # a policy.pt path, or a constant normalised action
    box: tuple[float, float, float] | None = None  # None: the configured (default) box


@dataclass(frozen=True)
class Outcome:
    outcome: str
    mean_f_idl: float

    @property
    def success(self) -> bool:
        return self.outcome == "success"


_ENVS: dict = {}


def _make_env(job: Job):
    if job.box is None:
        key = (repr(job.spec), job.subtask)
        if key not in _ENVS:
            _ENVS[key] = job.spec.make(job.subtask)
        return _ENVS[key], False
    from paperwrap.demos.paths import cell_config_for_box
    from paperwrap.envs import PaperWrapEnv
    from paperwrap.rl.config import KIND_OF_PHASE
    from paperwrap.rl.envs import make_nominal_source

    # A CellConfig given to the env keeps its own material: set the paper here.
    cell = cell_config_for_box(job.box).model_copy(update={"material": job.spec.paper})
    env = PaperWrapEnv(
        KIND_OF_PHASE[job.spec.phase],
        subtask=job.subtask,
        material=job.spec.paper,
        config=job.spec.env_config(),
        nominal=make_nominal_source(job.spec.nominal),
        paper=job.spec.with_paper,
        cell=cell,
    )
    return env, True


def episode(job: Job) -> Outcome:
    """One deterministic episode (policy mean actions, or the constant action held)."""
    from paperwrap.rl.evaluate import _policy

    env, own = _make_env(job)
    try:
        obs, _ = env.reset(seed=job.seed)
        pol = _policy(job.actor) if isinstance(job.actor, str) else None
        const = None if pol else np.asarray(job.actor, np.float32)
        forces = []
        t = 0
        while True:
            a = pol.act_at(t, obs) if pol else const
            obs, _, term, trunc, info = env.step(a)
            t += 1
            forces.append(float(np.linalg.norm(info["f_idl"])))
            if term or trunc:
                return Outcome(str(info["outcome"]), float(np.mean(forces)))
    finally:
        if own:
            env.close()


def _worker_init() -> None:
    import torch

    torch.set_num_threads(1)  # one core per worker


def run_jobs(jobs: list[Job], workers: int, *, desc: str = "episodes") -> list[Outcome]:
    """The outcomes of ``jobs``, in their order (spawned workers: see rl.evaluate._run_jobs)."""
    from tqdm import tqdm

    if workers <= 1 or len(jobs) <= 1:
        return [episode(j) for j in tqdm(jobs, desc=desc, unit="run", leave=False)]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_init) as pool:
        it = pool.map(episode, jobs, chunksize=1)
        return list(tqdm(it, total=len(jobs), desc=desc, unit="run", leave=False))
