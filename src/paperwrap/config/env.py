"""Settings of the learning environments: episode, action ranges, reward, randomisation.

Defaults follow the paper (20 Hz policy, 10 mm / 0.17 rad success tolerance) where it gives them;
the rest is documented here with why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from paperwrap.config.materials import GRAMMAGE_TOLERANCE, THICKNESS_TOLERANCE

__all__ = [
    "VARIATION_DRAWS",
    "ActionRanges",
    "EnvConfig",
    "RandomizationConfig",
    "RewardConfig",
    "VariationConfig",
    "VariationDraw",
    "draws_table",
]

# The UR3e wrist F/T sensor's range (±30 N): a force limit above it cannot be measured.
FT_RANGE_N = 30.0


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class ActionRanges(_Strict):
    """Physical ranges the normalised action [−1, 1] maps to.

    The hybrid controller outputs a TCP velocity: the position gain Kp_p is in 1/s (velocity per
    metre of error), the force gain Kp_f in m/(N·s) (velocity per newton of error). Gains map on
    a log scale. Kp_f's top end keeps Kp_f·K·dt < 1 against the arm's ≈3e4 N/m Cartesian
    stiffness at dt = 10 ms, so the force loop cannot be driven unstable by the policy alone.
    """

    kp_pos: tuple[float, float] = (0.5, 20.0)  # 1/s
    kp_force: tuple[float, float] = (1e-4, 3e-3)  # m/(N·s)
    kd_ratio: float = Field(default=0.05, ge=0, le=1.0)  # Kd_p = kd_ratio · Kp_p (s)
    ki_ratio: float = Field(default=2.0, ge=0, le=50.0)  # Ki_f = ki_ratio · Kp_f (1/s)

    @model_validator(mode="after")
    def _ordered(self) -> ActionRanges:
        for name in ("kp_pos", "kp_force"):
            lo, hi = getattr(self, name)
            if not 0 < lo < hi:
                raise ValueError(f"{name} range must satisfy 0 < low < high, got {(lo, hi)}")
        return self


class RewardConfig(_Strict):
    """r = ω1 H(‖p_eg‖/p_max) + ω2 H(‖f_e‖/f_max) + ω3 H(‖Δf_idl‖/f_range) + η (the paper's)."""

    w_position: float = Field(default=1.0, ge=0)
    w_force: float = Field(default=0.5, ge=0)
    w_force_change: float = Field(default=0.2, ge=0)
    p_max: float = Field(default=0.1, gt=0)  # m: distance to the goal that scores zero
    f_range: float = Field(default=2.0, gt=0)  # N: change of f_idl per policy step scoring zero
    success: float = Field(default=50.0, ge=0)  # η on success ...
    # ... plus this per unused step. None: the best step reward (ω1 + ω2 + ω3), so that ending
    # in success is never worth less than lingering at the goal until the episode is cut off
    # (with 0.2 and 400-step episodes, SAC learned to hover at the goal and never finish).
    success_per_step_saved: float | None = Field(default=None, ge=0)
    tear: float = Field(default=-50.0, le=0)
    ik_failure: float = Field(default=-5.0, le=0)
    joint_speed: float = Field(default=-5.0, le=0)
    force_limit: float = Field(default=-20.0, le=0)

    @property
    def bonus_per_step_saved(self) -> float:
        """Success bonus per unused step (``success_per_step_saved``, default ω1 + ω2 + ω3)."""
        if self.success_per_step_saved is not None:
            return self.success_per_step_saved
        return self.w_position + self.w_force + self.w_force_change


class RandomizationConfig(_Strict):
    """What a seed draws so that ten runs are ten trials (all within published tolerances)."""

    start_noise: float = Field(default=0.003, ge=0, le=0.02)  # m, TCP start offset per axis
    box_shift: float = Field(default=0.003, ge=0, le=0.02)  # m, box pose on the table
    box_yaw: float = Field(default=math.radians(1.0), ge=0, le=0.1)  # rad
    material_spread: float = Field(default=0.05, ge=0, le=0.3)  # relative E, strength spread
    ft_noise: bool = True


@dataclass(frozen=True)
class VariationDraw:
    """One draw of `VariationConfig`: what it varies, its unit, its source, its hard limit."""

    name: str
    what: str
    unit: str
    source: str
    estimate: bool  # True: no published number was found; the range is our estimate
    limit: float  # the most scale × range may be (cell-dependent limits: paperwrap.envs.variation)
    limit_why: str


# The draws of issue 26, each with its source (docs/notes/2026-12-20-force-physics-sources.md §7,
# UR3e and Robotiq Hand-E specifications). Ranges are ± half-widths of uniform draws at scale 1 (the
# latencies: the top of a draw from 0). `estimate=True` marks ranges for which no published number
# was found.
VARIATION_DRAWS: dict[str, VariationDraw] = {
    d.name: d
    for d in (
        VariationDraw(
            "box_position", "error of the estimated box position, per table axis", "m",
            "none found: a depth-camera plane fit on a known box is typically 2-5 mm "
            "(sources §7, estimate)", True, 0.02, "a box estimate off by more than 2 cm is lost",
        ),
        VariationDraw(
            "box_yaw", "error of the estimated box yaw", "rad",
            "none found: 1-2 deg for a plane fit (sources §7, estimate)", True, 0.1,
            "0.1 rad (5.7 deg) misplans every edge",
        ),
        VariationDraw(
            "box_size", "error of the estimated box length, width and height, each", "m",
            "none found: as the pose estimate, 2-5 mm (sources §7, estimate)", True, 0.02,
            "2 cm off a 5 cm height",
        ),
        VariationDraw(
            "sheet_placement", "error of the estimated sheet placement along the flap "
            "(where the plan thinks the grasped edge is)", "m",
            "none found: hand placement 2-5 mm (sources §7, estimate); the Hand-E's own "
            "0.02 mm repeatability (Robotiq, unverified) is below it", True, 0.02,
            "2 cm of a 0.18 m flap",
        ),
        VariationDraw(
            "ft_bias", "F/T force bias left after zeroing, per sensor axis", "N",
            "UR3e wrist F/T precision +-2 N (UR e-Series F/T specification, unverified for the "
            "e-Series; sources §7: precision ~1 N, accuracy ~3.5 N, M)", False, FT_RANGE_N,
            "the sensor's +-30 N range",
        ),
        VariationDraw(
            "repeatability", "static TCP offset of the commanded pose, per axis", "m",
            "UR3e pose repeatability +-0.03 mm, ISO 9283 (UR3e datasheet, sources §7)", False,
            0.005, "5 mm is a miscalibrated arm, not repeatability",
        ),
        VariationDraw(
            "command_latency", "delay of the joint command (servoJ), drawn in [0, range]", "s",
            "servoJ smooths with lookahead_time 0.03-0.2 s (ur_rtde, S); its latency of one "
            "2 ms RTDE cycle plus a smoothing lag: no published number (sources §7, estimate)",
            True, 0.2, "servoJ's largest lookahead_time, 0.2 s",
        ),
        VariationDraw(
            "ft_delay", "delay of the F/T reading the control loop gets, drawn in [0, range]",
            "s", "none found beyond the modelled 10 Hz filter (estimate)", True, 0.1,
            "0.1 s, the filter's own time constant ×6",
        ),
        VariationDraw(
            "grammage", "relative spread of the sheet's grammage (vertex masses)", "-",
            "+-5 % nominal-weight tolerance (US GPO JCP A70; sources §7)", False, 0.5,
            "half the paper",
        ),
        VariationDraw(
            "thickness", "spread of the sheet's thickness (membrane ∝ t, bending ∝ t³, "
            "strength ∝ t)", "m",
            "+-0.011-0.013 mm on 60-90 g/m² paper (US GPO JCP A70 / D10; sources §7)", False,
            0.5e-3, "0.5 mm; the material's own thickness is checked by the env",
        ),
    )
}  # fmt: skip


class VariationConfig(_Strict):
    """Trial-to-trial variation the planner cannot see (issue 26; docs/envs.md, "Variation").

    The plan and the nominal path are made from an *estimate* of the box and the sheet drawn
    around the truth the cell simulates; the sensor and the servo carry a bias, a static offset
    and delays; the sheet's grammage and thickness spread within their batch tolerances. Each
    range is the sourced one (VARIATION_DRAWS); ``scale`` multiplies them all (0 switches the
    whole variation off and the environment behaves as without it), a range of 0 switches one
    draw off. These draws come from their own random stream, apart from `RandomizationConfig`'s.
    """

    scale: float = 1.0
    box_position: float = 0.003  # m: 2-5 mm plane fit, estimate (VARIATION_DRAWS)
    box_yaw: float = math.radians(1.0)  # rad: 1-2 deg, estimate (the lower end: see docs/envs.md)
    box_size: float = 0.002  # m: estimate
    sheet_placement: float = 0.003  # m: 2-5 mm hand placement, estimate
    ft_bias: float = 2.0  # N: ±2 N precision (UR e-Series F/T specification)
    repeatability: float = 0.03e-3  # m: UR3e ±0.03 mm (ISO 9283)
    command_latency: float = 0.02  # s: one RTDE cycle + part of a 0.03 s lookahead, estimate
    ft_delay: float = 0.01  # s: one physics step, estimate
    grammage: float = GRAMMAGE_TOLERANCE  # relative: ±5 % (GPO JCP A70; config/materials.py)
    thickness: float = THICKNESS_TOLERANCE  # m: ±0.012 mm (GPO JCP A70 / D10; materials.py)

    @model_validator(mode="after")
    def _ranges(self) -> VariationConfig:
        if not (math.isfinite(self.scale) and 0 <= self.scale <= 4):
            raise ValueError(
                f"variation.scale = {self.scale}: it must lie in [0, 4] (0 switches the "
                "variation off, 1 is the sourced ranges)"
            )
        for name, d in VARIATION_DRAWS.items():
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(
                    f"variation.{name} = {v}: a range must be >= 0 {d.unit} (0 switches the "
                    f"draw '{name}' off)"
                )
            if self.scale * v > d.limit:
                raise ValueError(
                    f"variation.{name}: scale × range = {self.scale * v:g} {d.unit} exceeds its "
                    f"limit {d.limit:g} {d.unit} ({d.limit_why})"
                )
        return self

    def effective(self, name: str) -> float:
        """The range of draw ``name`` in effect: scale × range."""
        return self.scale * getattr(self, name)

    @property
    def active(self) -> bool:
        """Whether any draw is on."""
        return any(self.effective(n) > 0 for n in VARIATION_DRAWS)


class EnvConfig(_Strict):
    """One environment: which subtask kind, how long, which ranges, which reward."""

    # 20 s at 20 Hz: the paper plots FT-1 force tracking past step 360 of an episode, and the IL
    # nominal moves at the demonstrations' human pace (slower than the scripted expert).
    max_steps: int = Field(default=400, ge=10, le=5000)
    # "chained": start from the sheet the scripted predecessor leaves (CT1 presses the flap FT
    # folded); "scene": the scene's own start layout; "wrap": the subtask's region of the whole
    # sheet as the scripted wrap leaves it (sim/wrap_starts.py; the long sides so far).
    start: Literal["chained", "scene", "wrap"] = "chained"
    # start "wrap": how many start variants the episodes' seeds draw among (0: the expert's own)
    wrap_variants: int = Field(default=4, ge=1, le=64)
    n_il: int = Field(default=5, ge=1, le=100)  # the nominal via-point refreshes every n_IL steps
    f_max: float = Field(default=25.0, gt=0, le=FT_RANGE_N)  # N: the episode ends above it
    position_tolerance: float = Field(default=0.010, gt=0)  # m (the paper)
    rotation_tolerance: float = Field(default=0.17, gt=0)  # rad (the paper)
    max_linear_speed: float = Field(default=0.1, gt=0, le=0.5)  # m/s, approach contact slowly
    actions: ActionRanges = ActionRanges()
    reward: RewardConfig = RewardConfig()
    randomization: RandomizationConfig = RandomizationConfig()
    # What the planner cannot see (issue 26): estimates, sensor and servo, material batch.
    variation: VariationConfig = VariationConfig()
    # Action dimensions fixed to constants (normalised values), e.g. the force part for the
    # paper's "only position control" ablation and stage 1 of training: {index: value}.
    fixed_actions: dict[int, float] = Field(default_factory=dict)
    # Lateral offset of the nominal fold's end point along the box edge (misalignment probe).
    nominal_lateral_offset: float = Field(default=0.0, ge=-0.1, le=0.1)
    # The expert's fold path stays 1 cm inside the flap's reach: a person does not pull the
    # sheet taut by geometry, the hand's pull does; here that is the force loop's f_r.
    nominal_reach_offset: float = Field(default=-0.01, ge=-0.05, le=0.05)

    @model_validator(mode="after")
    def _mask(self) -> EnvConfig:
        for k, v in self.fixed_actions.items():
            if not 0 <= k < 13:
                raise ValueError(f"fixed_actions index {k} out of range: the action has 13 dims")
            if not -1.0 <= v <= 1.0:
                raise ValueError(f"fixed_actions[{k}] = {v} must be a normalised value in [-1, 1]")
        return self


# The draws RandomizationConfig made before issue 26: the truth the cell simulates (box pose,
# start pose, material) and the sensor noise. (field, what, unit, source, estimate)
TRUTH_DRAWS = (
    ("box_shift", "true box position on the table, per axis", "m",
     "none found: a box placed by hand, 2-5 mm (sources §7, estimate)", True),
    ("box_yaw", "true box yaw on the table", "rad",
     "none found: hand placement 2-5 deg (sources §7, estimate; 1 deg used)", True),
    ("start_noise", "TCP start offset per axis (z × 0.3)", "m",
     "none found: a trial never starts exactly at the same pose (estimate)", True),
    ("material_spread", "relative spread of Young's modulus and of the tensile strength", "-",
     "tensile strength CoV 3-8 % per test series (sources §7, M); ±5 %", False),
    ("ft_noise", "F/T white noise 0.5 N per sample and drift 0.05 N/√s (FTSensorConfig)", "-",
     "readings drift by a few N between zeroings (UR's advice to zero before contact); the "
     "noise level is an estimate", True),
)  # fmt: skip


def draws_table(env: EnvConfig) -> list[dict]:
    """Every draw an episode makes: what, range (at scale 1 and in effect), unit, source,
    whether its range is an estimate, whether it is on (docs/envs.md, "Variation")."""
    rows = []
    rnd = env.randomization
    for name, what, unit, source, est in TRUTH_DRAWS:
        value = getattr(rnd, name)
        rows.append({
            "draw": f"randomization.{name}", "what": what, "unit": unit,
            "range": float(value), "in_effect": float(value), "source": source,
            "estimate": est, "on": bool(value),
        })  # fmt: skip
    var = env.variation
    for name, d in VARIATION_DRAWS.items():
        rows.append({
            "draw": f"variation.{name}", "what": d.what, "unit": d.unit,
            "range": getattr(var, name), "in_effect": var.effective(name), "source": d.source,
            "estimate": d.estimate, "on": var.effective(name) > 0,
        })  # fmt: skip
    return rows
