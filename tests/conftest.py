import os
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")
# Chained start states are cached on disk: keep the tests' cache out of the user's home.
os.environ.setdefault("PAPERWRAP_CACHE", tempfile.mkdtemp(prefix="paperwrap-cache-"))

import pytest

from paperwrap.config import CellConfig

# The base placement every scene test uses: beside the box's near long side.
BASE = (-0.28, 0.19, 0.0)


@pytest.fixture
def cfg() -> CellConfig:
    return CellConfig(robot={"base_position": BASE})


@pytest.fixture(scope="module")
def default_cfg() -> CellConfig:
    """The default cell (its box, sheet and robot base), built once a module."""
    return CellConfig()


@pytest.fixture(scope="module")
def whole_sheet(default_cfg: CellConfig):
    """The default cell's whole sheet (sim/wrap_sheet.py)."""
    from paperwrap.sim.wrap_sheet import WrapSheet

    return WrapSheet.for_cell(default_cfg)


@pytest.fixture
def tiny_rl_train():
    """`paperwrap rl train` of a 10-step CT2 stage 1 plus the given options: a flag that is
    ignored then fails its test fast instead of starting a full preset run."""
    from typer.testing import CliRunner

    from paperwrap.cli import app

    args = ["rl", "train", "--phase", "CT2", "--stage", "1", "--steps", "10", "--no-progress"]
    args += ["--nominal", "scripted", "--checkpoint-every", "1000"]
    return lambda *extra: CliRunner().invoke(app, [*args, *extra])
