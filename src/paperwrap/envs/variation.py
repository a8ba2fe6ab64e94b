"""What the planner cannot see: one episode's draws of `VariationConfig` (issue 26).

The cell simulates the truth; the plan, the nominal path, the touch-down and the pinch closure are
made from an *estimate* of the box (pose and size) and of the sheet (where the grasped edge is)
drawn around it; the F/T sensor keeps a bias after zeroing; the servo has a static offset (its
repeatability) and a command delay; the loop reads the F/T with a delay; the sheet's grammage and
thickness spread within their batch tolerances. Outcomes are judged on the truth.

The draws come from their own stream (`variation_rng`), so a scale of 0 leaves every other draw
of the episode where it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from paperwrap.config import CellConfig
from paperwrap.config.env import VariationConfig

__all__ = [
    "EpisodeVariation",
    "PlanModel",
    "box_estimate_bound",
    "check_variation",
    "draw_variation",
    "estimated_cell_config",
    "sheet_margin",
    "variation_rng",
]

# A salt that separates the variation's stream from the episode's (any fixed integer).
_STREAM = 26


def variation_rng(np_random: np.random.Generator) -> np.random.Generator:
    """A generator of its own for the variation, spawned from the episode's seed sequence.

    Spawning reads the seed sequence, not the generator's state: the episode's other draws
    (box pose, material, the cell's noise seed) come out as without the variation.
    """
    seq = getattr(np_random.bit_generator, "seed_seq", None)
    if seq is None:  # a generator built without a seed sequence: derive one from its state
        seq = np.random.SeedSequence(int(np_random.bit_generator.random_raw()))
    child = seq.spawn(1)[0]
    return np.random.default_rng(np.random.SeedSequence([_STREAM, *child.generate_state(4)]))


def sheet_margin(cell: CellConfig) -> float:
    """Sheet beyond what wrapping the box needs, per side [m]: the least of the ends' and the
    round's margin. A box estimate off by more than this plans folds off the sheet."""
    L, W, H = cell.box.size
    sx, sy = cell.sheet.size
    return min(0.5 * (sx - L - 2 * H), 0.5 * (sy - 2 * (W + H)))


def box_estimate_bound(var: VariationConfig, cell: CellConfig) -> float:
    """The farthest any point of the estimated box outline can lie from the true one along
    either table axis [m] (the sheet's margins are per axis): the position error on that axis,
    half the size error, and the yaw error swung over the half diagonal."""
    L, W, _H = cell.box.size
    half_diag = 0.5 * math.hypot(L, W)
    return (
        var.effective("box_position")
        + 0.5 * var.effective("box_size")
        + var.effective("box_yaw") * half_diag
    )


def check_variation(var: VariationConfig, cell: CellConfig) -> None:
    """Raise ValueError naming the draw and its limit when the cell cannot hold the variation."""
    margin = sheet_margin(cell)
    bound = box_estimate_bound(var, cell)
    if bound > margin:
        raise ValueError(
            f"variation: the box estimate (box_position {var.effective('box_position'):g} m, "
            f"box_size {var.effective('box_size'):g} m, box_yaw {var.effective('box_yaw'):g} rad "
            f"at scale {var.scale:g}) can be off by {bound * 1e3:.1f} mm, more than the sheet's "
            f"margin of {margin * 1e3:.1f} mm: lower the ranges or the scale"
        )
    if var.effective("sheet_placement") > margin:
        raise ValueError(
            f"variation.sheet_placement: {var.effective('sheet_placement') * 1e3:.1f} mm "
            f"exceeds the sheet's margin of {margin * 1e3:.1f} mm"
        )
    t = cell.paper.thickness
    if var.effective("thickness") >= 0.5 * t:
        raise ValueError(
            f"variation.thickness: {var.effective('thickness') * 1e3:.3f} mm must stay below "
            f"half the paper's thickness ({0.5 * t * 1e3:.3f} mm of '{cell.paper.name}')"
        )


@dataclass(frozen=True)
class EpisodeVariation:
    """One episode's draws. Box errors in the world frame (estimate − truth)."""

    scale: float
    box_position: tuple[float, float]
    box_yaw: float
    box_size: tuple[float, float, float]
    sheet_placement: float
    ft_bias: tuple[float, float, float]  # N, sensor frame, added to the zeroed reading
    repeatability: tuple[float, float, float]  # m, world TCP offset of every command
    command_delay_steps: int
    ft_delay_steps: int
    grammage_scale: float
    thickness_scale: float
    dt: float  # s, the physics step the delays count in

    @property
    def estimate_exact(self) -> bool:
        """Whether the estimate equals the truth (then the env plans on the cell itself)."""
        return (
            not any(self.box_position)
            and self.box_yaw == 0
            and not any(self.box_size)
            and self.sheet_placement == 0
        )

    def info(self) -> dict:
        """The draws as plain numbers, for ``info["randomization"]``."""
        return {
            "variation_scale": self.scale,
            "box_estimate_error_m": list(self.box_position),
            "box_estimate_yaw_rad": self.box_yaw,
            "box_estimate_size_m": list(self.box_size),
            "sheet_placement_error_m": self.sheet_placement,
            "ft_bias_n": list(self.ft_bias),
            "repeatability_m": list(self.repeatability),
            "command_latency_s": self.command_delay_steps * self.dt,
            "ft_delay_s": self.ft_delay_steps * self.dt,
            "grammage_scale": self.grammage_scale,
            "thickness_scale": self.thickness_scale,
        }


def draw_variation(
    var: VariationConfig, rng: np.random.Generator, dt: float, thickness: float
) -> EpisodeVariation:
    """One episode's draws of ``var`` (physics step ``dt`` [s], paper ``thickness`` [m]).

    A draw whose range is 0 takes no random numbers, and a scale of 0 none at all. The
    latencies are whole physics steps, drawn uniformly in [0, range].
    """

    def sym(name: str, n: int) -> np.ndarray:
        r = var.effective(name)
        return rng.uniform(-r, r, n) if r > 0 else np.zeros(n)

    def steps(name: str) -> int:
        top = math.floor(var.effective(name) / dt + 1e-9)
        return int(rng.integers(0, top + 1)) if top > 0 else 0

    pos = sym("box_position", 2)
    yaw = float(sym("box_yaw", 1)[0])
    size = sym("box_size", 3)
    sheet = float(sym("sheet_placement", 1)[0])
    bias = sym("ft_bias", 3)
    rep = sym("repeatability", 3)
    cmd = steps("command_latency")
    ftd = steps("ft_delay")
    gram = 1.0 + float(sym("grammage", 1)[0])
    thick = 1.0 + float(sym("thickness", 1)[0]) / thickness
    return EpisodeVariation(
        scale=var.scale,
        box_position=(float(pos[0]), float(pos[1])),
        box_yaw=yaw,
        box_size=(float(size[0]), float(size[1]), float(size[2])),
        sheet_placement=sheet,
        ft_bias=(float(bias[0]), float(bias[1]), float(bias[2])),
        repeatability=(float(rep[0]), float(rep[1]), float(rep[2])),
        command_delay_steps=cmd,
        ft_delay_steps=ftd,
        grammage_scale=gram,
        thickness_scale=thick,
        dt=dt,
    )


def estimated_cell_config(truth: CellConfig, v: EpisodeVariation) -> CellConfig:
    """The cell as the plan believes it: the box moved, turned and resized by the estimate's
    errors, the sheet's flap on the presented side longer by the placement error.

    Built with ``model_copy`` (no re-validation): an estimate is a belief, not a cell to build.
    """
    b = truth.box
    box = b.model_copy(
        update={
            "position": (b.position[0] + v.box_position[0], b.position[1] + v.box_position[1]),
            "yaw": b.yaw + v.box_yaw,
            "size": tuple(s + e for s, e in zip(b.size, v.box_size, strict=True)),
        }
    )
    sx, sy = truth.sheet.size
    # flap_length is half the sheet beyond the box on the presented axis: 2δ of sheet there.
    d = 2.0 * v.sheet_placement
    size = (sx + d, sy) if truth.presented == "end" else (sx, sy + d)
    sheet = truth.sheet.model_copy(update={"size": size})
    return truth.model_copy(update={"box": box, "sheet": sheet})


class PlanModel:
    """What the scripted motions read of a cell (its configuration and scene kind), for the
    estimate: `nominal_path`, `press_touch_down` and `pinch_preamble` plan on it and act, with
    ``backend=`` the real cell, on the truth."""

    def __init__(self, cfg: CellConfig, kind: str, has_paper: bool) -> None:
        self.cfg = cfg
        self.kind = kind
        self.has_paper = has_paper
