import numpy as np
import pytest

from paperwrap.envs import PaperWrapEnv
from paperwrap.robot.doubles import sim_backend_factory

# F/T noise off on both sides (the backend's filter never adds noise); the box stays put; no
# variation (a backend's env applies none: the real cell brings its own, envs/variation.py).
ENV_CFG = {
    "randomization": {"box_shift": 0.0, "box_yaw": 0.0, "ft_noise": False},
    "variation": {"scale": 0.0},
}
# A fixed action that completes FT-1 on the cell (success in 118 steps with seed 3).
ACTION = np.zeros(13, np.float32)
ACTION[:6] = 0.3
ACTION[12] = -0.5
SEED = 3


def run_episode(env, seed=SEED, action=ACTION, on_step=None):
    """(last info, TCP path (n, 3) from the simulated cell, measured wrench per step)."""
    env.reset(seed=seed)
    path, forces = [env.cell.tcp_pose()[:3, 3].copy()], []
    while True:
        _, _, term, trunc, info = env.step(action)
        path.append(env.cell.tcp_pose()[:3, 3].copy())
        forces.append(info["f_c"])
        if on_step is not None:
            on_step(env, info)
        if term or trunc:
            return info, np.array(path), np.array(forces)


@pytest.fixture(scope="module")
def cell_episode():
    env = PaperWrapEnv(subtask="FT-1", config=ENV_CFG)
    out = run_episode(env)
    env.close()
    return out


@pytest.fixture
def double_env():
    """FT-1 on URBackend(SimRTDE) with a controller that reports the opposite F/T sign."""
    made = {}

    def keep(sim, backend):
        made["sim"], made["backend"] = sim, backend

    env = PaperWrapEnv(
        subtask="FT-1",
        config=ENV_CFG,
        backend=sim_backend_factory(ft_sign=-1.0, on_create=keep),
    )
    yield env, made["sim"], made["backend"]
    env.close()
