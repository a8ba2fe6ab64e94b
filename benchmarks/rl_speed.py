"""RL throughput: plain env loop, Ray actors (1 and 2), learner updates with PER, end to end.

- ``env_steps_per_s``: the FT env (medium paper) stepped in a plain loop in this process, random
  actions, resets and end-of-episode settling included;
- ``steps_per_s_1`` / ``steps_per_s_2``: environment steps per second collected by 1 and 2 Ray
  actors on the same env (one CPU and one torch thread each, policy inference and initial
  priorities included, learner idle), runs of ``--seconds`` each, median of ``--repeats``;
- ``ratio``: steps_per_s_2 / steps_per_s_1;
- ``updates_per_s``: PERSAC gradient updates per second (batch 256, 128×128 networks, PER).

Goal on the 2-core machine: ratio ≥ 1.8 and one actor at ≥ 70 % of the plain loop. The last
line is the JSON with exactly those five keys; the lines before it add the end-to-end rate with
the learner running (``--e2e-steps``, 0 to skip) and where the actors' time goes.

    python benchmarks/rl_speed.py [--json] [--seconds 60] [--repeats 3] [--e2e-steps 1500]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import torch

from paperwrap.rl.actor import make_policy, remote_collector
from paperwrap.rl.config import TrainConfig
from paperwrap.rl.envs import EnvSpec

NET = [128, 128]
SPEC = EnvSpec(phase="FT", paper="medium", with_paper=True, nominal="scripted")


def plain_loop(seconds: float) -> float:
    env = SPEC.make("FT-1")
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    n, ep = 0, 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        *_, term, trunc, _ = env.step(rng.uniform(-1, 1, 13).astype(np.float32))
        n += 1
        if term or trunc:
            ep += 1
            env.reset(seed=ep)
    rate = n / (time.perf_counter() - t0)
    env.close()
    return rate


def actors_rate(n: int, seconds: float, src: str) -> tuple[float, list[dict]]:
    import ray

    cls = remote_collector(src)
    state = make_policy(NET).state_dict()  # an untrained policy: the same cost as a trained one
    handles = [cls.remote(SPEC, 100 + i, NET, 0.99) for i in range(n)]
    ray.get([h.set_weights.remote(state, 0.1) for h in handles])
    ray.get([h.collect.remote(5, False) for h in handles])  # envs built, caches warm
    res = ray.get([h.collect_for.remote(seconds) for h in handles])
    for h in handles:
        ray.kill(h)
    return sum(r["steps"] / r["elapsed"] for r in res), res


def updates_rate(n_updates: int = 400) -> float:
    from stable_baselines3.common.logger import configure

    from paperwrap.rl.learner import _Spaces
    from paperwrap.rl.per import PrioritizedReplay
    from paperwrap.rl.sac import PERSAC

    torch.set_num_threads(1)
    m = PERSAC(
        "MlpPolicy",
        _Spaces(),
        buffer_size=1,
        batch_size=256,
        device="cpu",
        policy_kwargs={"net_arch": NET},
        seed=0,
    )
    m.set_logger(configure(None, [""]))
    rb = PrioritizedReplay(200_000, 31, 13)
    rng = np.random.default_rng(0)
    k = 20_000
    rb.add(
        rng.normal(size=(k, 31)).astype(np.float32),
        rng.uniform(-1, 1, (k, 13)),
        rng.normal(size=k),
        rng.normal(size=(k, 31)),
        np.zeros(k),
    )
    m.replay_buffer = rb
    m.train(20, 256)
    t0 = time.perf_counter()
    m.train(n_updates, 256)
    return n_updates / (time.perf_counter() - t0)


def end_to_end(steps: int, actors: int) -> dict:
    from paperwrap.rl.learner import Learner

    cfg = TrainConfig(
        phase="FT",
        stage=2,
        steps=steps,
        actors=actors,
        checkpoint_every=10**9,
        sac={"learning_starts": 200},
    )
    with tempfile.TemporaryDirectory() as d:
        return Learner(cfg, Path(d) / "run", progress=False).run()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", action="store_true", help="print one JSON object as the last line")
    ap.add_argument("--seconds", type=float, default=60.0, help="length of each actor run")
    ap.add_argument("--repeats", type=int, default=3, help="runs per setting (median)")
    ap.add_argument("--e2e-steps", type=int, default=1500, help="end-to-end run (0: skip)")
    args = ap.parse_args()
    import ray

    import paperwrap

    src = str(Path(paperwrap.__file__).resolve().parents[1])
    plain = statistics.median(plain_loop(args.seconds) for _ in range(args.repeats))
    print(f"plain loop: {plain:.1f} env steps/s")
    t0 = time.perf_counter()
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": {"PYTHONPATH": src, "OMP_NUM_THREADS": "1"}},
    )
    print(f"ray start: {time.perf_counter() - t0:.1f} s")
    rates = {}
    for n in (1, 2):
        runs = [actors_rate(n, args.seconds, src) for _ in range(args.repeats)]
        rates[n] = statistics.median(r for r, _ in runs)
        detail = runs[-1][1][0]
        tot = detail["elapsed"]
        print(
            f"{n} actor(s): {rates[n]:.1f} env steps/s; actor 0's time: env "
            f"{detail['env'] / tot:.0%}, policy {detail['policy'] / tot:.0%}, priorities "
            f"{detail.get('priorities', 0.0) / tot:.0%}"
        )
    ups = updates_rate()
    print(f"learner: {ups:.1f} PER-SAC updates/s (batch 256, {NET})")
    if args.e2e_steps:
        for n in (1,):
            s = end_to_end(args.e2e_steps, n)
            print(
                f"end to end, {n} actor + learner (UTD 1): {s['steps_per_s']:.1f} env steps/s, "
                f"{s['updates_per_s']:.1f} updates/s"
            )
    ray.shutdown()
    out = {
        "env_steps_per_s": plain,
        "steps_per_s_1": rates[1],
        "steps_per_s_2": rates[2],
        "ratio": rates[2] / rates[1],
        "updates_per_s": ups,
    }
    print(
        f"ratio {out['ratio']:.2f} (goal ≥ 1.8), one actor at {rates[1] / plain:.0%} of the "
        "plain loop (goal ≥ 70 %)"
    )
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
