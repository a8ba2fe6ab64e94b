"""Typed, validated settings of the simulated cell: box, sheet, paper, physics, robot, sensor.

Every model forbids unknown keys, so a typo in a config file is an error that names the key
instead of a silently ignored setting.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from paperwrap.config.materials import PaperMaterial, resolve_material

__all__ = [
    "UR3E_REACH",
    "BoxConfig",
    "CellConfig",
    "ConfigError",
    "FTSensorConfig",
    "PhysicsConfig",
    "RobotConfig",
    "SheetConfig",
]

# UR3e working radius from the base axis, Universal Robots UR3e datasheet: 500 mm.
UR3E_REACH = 0.500


def yaw_rotation(yaw: float) -> np.ndarray:
    """3×3 rotation about the world z axis."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class ConfigError(ValueError):
    """A setting that cannot describe a real cell; the message names the key and the fix."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class BoxConfig(_Strict):
    """The box to wrap, lying on the table.

    The paper prints the box as "0,23 × 0.27 × 0.5 m"; a UR3e (0.5 m reach) cannot wrap a
    half-metre-tall box, and 0.05 m matches the paper's height variation (±0.04 m), so we read the
    height as 0.05 m. Size is (length along x, width along y, height along z).
    """

    size: tuple[float, float, float] = (0.27, 0.23, 0.05)
    position: tuple[float, float] = (0.0, 0.33)
    yaw: float = Field(default=0.0, ge=-math.pi, le=math.pi)
    friction: float = Field(default=0.45, gt=0, le=2)  # kraftliner surface, TAPPI T815 range

    @property
    def centre(self) -> np.ndarray:
        """World origin of the box frame: the centre of its footprint on the table."""
        return np.array([*self.position, 0.0])

    @property
    def rotation(self) -> np.ndarray:
        """World rotation of the box frame (x along the length, z up)."""
        return yaw_rotation(self.yaw)

    def to_world(self, p_local: np.ndarray) -> np.ndarray:
        """Box-frame point(s) (…, 3) to world coordinates."""
        return self.centre + np.asarray(p_local) @ self.rotation.T

    def to_local(self, p_world: np.ndarray) -> np.ndarray:
        """World point(s) (…, 3) to box-frame coordinates."""
        return (np.asarray(p_world) - self.centre) @ self.rotation

    @field_validator("size")
    @classmethod
    def _positive(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        for name, x in zip(("length", "width", "height"), v, strict=True):
            if not x > 0:
                raise ValueError(f"box {name} must be > 0 m, got {x}")
            if x > 0.6:
                raise ValueError(f"box {name} {x} m is larger than a UR3e cell can wrap (≤ 0.6 m)")
        return v


class SheetConfig(_Strict):
    """The wrapping sheet: size (along x, along y) and where its mesh is refined."""

    size: tuple[float, float] = (0.40, 0.59)
    spacing_along_fold: float = Field(default=0.045, gt=0.004, le=0.1)
    spacing_fine: float = Field(default=0.008, gt=0.002, le=0.05)
    spacing_coarse: float = Field(default=0.03, gt=0.004, le=0.1)
    fold_band: float = Field(default=0.016, ge=0, le=0.1)

    @field_validator("size")
    @classmethod
    def _positive(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not (v[0] > 0 and v[1] > 0):
            raise ValueError(f"sheet size must be > 0 m in both directions, got {v}")
        return v

    @model_validator(mode="after")
    def _spacing(self) -> SheetConfig:
        if self.spacing_fine > self.spacing_coarse:
            raise ValueError(
                f"spacing_fine ({self.spacing_fine}) must not exceed spacing_coarse "
                f"({self.spacing_coarse})"
            )
        return self


class PhysicsConfig(_Strict):
    """One physics configuration for every use: premise tests, benchmarks, learning.

    dt = 10 ms: the discrete integrator's cost per step barely depends on dt, so 5 physics steps
    per 20 Hz policy step is almost free speed (benchmarks/sim_speed.py). MuJoCo clamps
    contact time constants to 2·dt; the near-hard solimp keeps fingertips out of the sheet
    regardless (checked by tests at this dt).
    """

    timestep: float = Field(default=0.01, gt=0, le=0.025)
    policy_dt: float = Field(default=0.05, gt=0, le=0.5)
    tolerance: float = Field(default=1e-6, gt=0, le=1e-2)
    iterations: int = Field(default=50, ge=1, le=1000)
    ls_iterations: int = Field(default=20, ge=1, le=200)
    contact_solref: tuple[float, float] = (0.004, 1.0)
    contact_solimp: tuple[float, float, float] = (0.9999, 0.9999, 0.001)
    paper_radius: float = Field(default=0.0005, gt=0, le=0.005)
    settle_time: float = Field(default=0.5, ge=0, le=5.0)
    # The membrane yields in tension (MuJoCo's ideal stretch plasticity), an elastic–perfectly-
    # plastic idealisation through the paper's modulus and tensile strength: a strip carries at
    # most its strength and tears at its breaking strain, and a corner that the fold's geometry
    # over-strains flows instead of tearing in one triangle (sim/calibration.py
    # `calibrate_stretch_yield`). Off: the membrane is elastic up to the tear (the committed
    # policies' physics); docs/notes/2026-12-22-whole-sheet.md, seventh session.
    stretch_yield: bool = False

    @model_validator(mode="after")
    def _rates(self) -> PhysicsConfig:
        ratio = self.policy_dt / self.timestep
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"policy_dt ({self.policy_dt}) must be a whole multiple of timestep "
                f"({self.timestep})"
            )
        return self

    @property
    def substeps(self) -> int:
        return round(self.policy_dt / self.timestep)


class RobotConfig(_Strict):
    """UR3e + Robotiq Hand-E. Limits from Universal Robots and Robotiq datasheets."""

    # Beside the near long side of the default box, so one base pose reaches fold, press, pinch.
    base_position: tuple[float, float, float] = (-0.28, 0.19, 0.0)
    base_yaw: float = 0.0
    # 180 °/s base, shoulder, elbow; 360 °/s wrists (UR3e technical specifications).
    joint_speed_limits: tuple[float, ...] = (math.pi,) * 3 + (2 * math.pi,) * 3
    # Peak joint torques [N·m] (UR3e): 56, 56, 28, 12, 12, 12.
    joint_torque_limits: tuple[float, ...] = (56.0, 56.0, 28.0, 12.0, 12.0, 12.0)
    servo_kp: float = Field(default=3000.0, gt=0)
    servo_damping_ratio: float = Field(default=1.0, gt=0)
    # Hand-E: 20–130 N. A firm pinch (holds 2·0.9·100 = 180 N) so that over-pulling the sheet
    # tears it at the pads rather than slipping out, as the paper's folds tore.
    grip_force: float = Field(default=100.0, ge=20.0, le=130.0)
    pad_friction: float = Field(default=0.9, gt=0, le=2)  # rubber on uncoated paper 0.65–0.9
    hand_mass: float = Field(default=1.06, gt=0)  # Hand-E with coupler

    @property
    def base_pose(self) -> np.ndarray:
        """World pose (4×4) of the UR3e's DH base frame: the position, turned by the yaw."""
        T = np.eye(4)
        T[:3, :3] = yaw_rotation(self.base_yaw)
        T[:3, 3] = self.base_position
        return T

    @field_validator("joint_speed_limits", "joint_torque_limits")
    @classmethod
    def _six_positive(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if len(v) != 6 or not all(x > 0 for x in v):
            raise ValueError(f"needs six positive values, one per joint, got {v}")
        return v


class FTSensorConfig(_Strict):
    """Wrist force/torque sensor model: white noise, slow random-walk drift, causal filter.

    The UR3e sensor's precision is about ±2 N (unverified for the e-Series); readings drift by a
    few newtons over minutes. Noise is off by default here and on in training/evaluation presets.
    """

    noise: bool = False
    noise_std: float = Field(default=0.5, ge=0, le=5)  # N, per sample at the physics rate
    drift_rate: float = Field(default=0.05, ge=0, le=5)  # N/√s random walk
    filter_cutoff_hz: float = Field(default=10.0, gt=0, le=250)


SceneKind = Literal["fold", "press", "pinch"]


class CellConfig(_Strict):
    """Everything that defines a simulated cell."""

    box: BoxConfig = BoxConfig()
    sheet: SheetConfig = SheetConfig()
    material: str | PaperMaterial = "medium"
    physics: PhysicsConfig = PhysicsConfig()
    robot: RobotConfig = RobotConfig()
    ft_sensor: FTSensorConfig = FTSensorConfig()
    # Which side of the box the turntable presents to the robot for the scenes: a long side
    # (FT-1/2, CT1-2/4) or an end (FT-3/4, the ears CT2-1..4). The scenes always work on the
    # presented side; see `scene_box`.
    presented: Literal["long_side", "end"] = "long_side"
    # Which edge the press scene creases (sim/scene.py `press_frame`): the top edge onto the top
    # face (CT1-2/4), the bottom edge onto the presented side face (CT1-1/3), or a vertical edge
    # of the presented end onto that end face (the side triangles, CT1-5..8).
    press_edge: Literal["top", "bottom", "vertical"] = "top"
    # Which end of the presented face the vertical-edge press works at (scene frame): the
    # patch scene's is −x; the whole sheet's CT1-5 and CT1-7 are the mirror images of CT1-6
    # and CT1-8 and work at +x (sim/wrap_run.py; the patch scenes refuse +x).
    press_end: Literal["-x", "+x"] = "-x"

    @field_validator("material")
    @classmethod
    def _known_material(cls, v: str | PaperMaterial) -> str | PaperMaterial:
        resolve_material(v)
        return v

    @property
    def paper(self) -> PaperMaterial:
        return resolve_material(self.material)

    @property
    def scene_box(self) -> BoxConfig:
        """The box as the scenes see it: its frame's −y face is the side presented to the robot.

        A long side: the box itself. An end: the box turned a quarter turn on the turntable, so
        its length lies across the robot's view: size (W, L, H) at the same place and yaw.
        """
        if self.presented == "long_side":
            return self.box
        L, W, H = self.box.size
        return self.box.model_copy(update={"size": (W, L, H)})

    @property
    def flap_length(self) -> float:
        """Sheet beyond the presented side of the box: it rises up that face and over the top.

        Long side: (sheet y − W)/2; end: (sheet x − L)/2.
        """
        if self.presented == "end":
            return 0.5 * (self.sheet.size[0] - self.box.size[0])
        return 0.5 * (self.sheet.size[1] - self.box.size[1])

    @model_validator(mode="after")
    def _feasible(self) -> CellConfig:
        L, W, H = self.box.size
        sx, sy = self.sheet.size
        if sx < L + 2 * H:
            raise ValueError(
                f"sheet.size[0] = {sx} m cannot cover the box ends: needs ≥ box length + 2·height "
                f"= {L + 2 * H:.3f} m"
            )
        if sy < 2 * (W + H):
            raise ValueError(
                f"sheet.size[1] = {sy} m cannot go around the box: needs ≥ 2·(width + height) = "
                f"{2 * (W + H):.3f} m"
            )
        # The flap must end on the top face, not beyond the far edge.
        if self.presented == "long_side" and self.flap_length > H + W:
            raise ValueError(
                f"sheet.size[1] = {sy} m leaves flaps of {self.flap_length:.3f} m, longer than "
                f"height + width = {H + W:.3f} m: use a sheet ≤ {W + 2 * (H + W):.3f} m"
            )
        self._check_reach()
        return self

    def _check_reach(self) -> None:
        """Every point the scenes work on must lie within the UR3e's reach from its base."""
        base = np.array(self.robot.base_position[:2])
        for name, p in self.work_points().items():
            dist = float(np.linalg.norm(p[:2] - base))
            if dist > UR3E_REACH - 0.05:
                raise ValueError(
                    f"box.position {self.box.position} puts the {name} {dist:.3f} m from the UR3e "
                    f"base; it reaches {UR3E_REACH} m (keep work points within "
                    f"{UR3E_REACH - 0.05:.2f} m): move the box closer or robot.base_position"
                )

    def work_points(self) -> dict[str, np.ndarray]:
        """World points of the presented side that the fold, press and pinch scenes touch."""
        box = self.scene_box
        L, W, H = box.size
        on_top = self.flap_length - H
        local = {
            "free edge of the flap": np.array([0.0, -W / 2 - self.flap_length, 0.0]),
            "folded flap edge on top": np.array([0.0, -W / 2 + on_top, H]),
            "near top edge corner": np.array([L / 2, -W / 2, H]),
            "far end of the near top edge": np.array([-L / 2, -W / 2, H]),
        }
        return {k: box.to_world(v) for k, v in local.items()}


def validation_lines(exc, unknown: str = "unknown key") -> list[str]:
    """One ``key.path: what is wrong`` line per error of a pydantic ValidationError."""
    lines = []
    for err in exc.errors():
        loc = ".".join(str(x) for x in err["loc"]) or "(top level)"
        msg = unknown if err["type"] == "extra_forbidden" else err["msg"]
        lines.append(f"{loc}: {msg}")
    return lines


def load_cell_config(data: dict) -> CellConfig:
    """Validate a plain dict (e.g. parsed JSON); errors name the offending key."""
    from pydantic import ValidationError

    try:
        return CellConfig.model_validate(data)
    except ValidationError as exc:
        lines = validation_lines(
            exc, "unknown key (check the spelling; see `paperwrap config show`)"
        )
        raise ConfigError("invalid cell configuration:\n  " + "\n  ".join(lines)) from None
