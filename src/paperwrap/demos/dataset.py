"""The demonstration dataset: one HDF5 file, schema version 1 (documented in docs/il.md).

Layout::

    /                       attrs: format = "paperwrap-demos", schema_version = 1, n_demos
    /demos/000000/pose      (T, 7) float32: TCP position [m] + unit quaternion (w, x, y, z),
                            box frame (paperwrap.demos.poses), sampled at ``fps``
    /demos/000000           attrs: phase ("FT", "CT1", "CT2"), subtask ("FT-1", "scene-fold", …),
                            source ("synthetic", "video"), fps, box_size (3,), box_pose (4, 4)
                            world pose of the box frame, check (what the demo was executed in:
                            "paper:<scene>" = in a paper scene, not torn; "robot-only" = reach,
                            joint limits and speed in the cell without paper; "none" = not run),
                            orientation_source ("demonstrator", "hand", "nominal")

`load_dataset` validates everything and raises `DatasetError` saying what is wrong and where.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "FORMAT",
    "PHASES",
    "SCHEMA_VERSION",
    "DatasetError",
    "Demo",
    "load_dataset",
    "save_dataset",
]

FORMAT = "paperwrap-demos"
SCHEMA_VERSION = 1
PHASES = ("FT", "CT1", "CT2")
_REQUIRED_ATTRS = (
    "phase",
    "subtask",
    "source",
    "fps",
    "box_size",
    "box_pose",
    "check",
    "orientation_source",
)


class DatasetError(ValueError):
    """A demonstration file that cannot be used; the message says what is wrong and what to do."""


@dataclass
class Demo:
    """One demonstration of one subtask: a TCP pose trajectory in the box frame."""

    pose: NDArray[np.float64]  # (T, 7) position + quaternion (w, x, y, z), box frame
    phase: str
    subtask: str
    source: str
    fps: float
    box_size: tuple[float, float, float]
    box_pose: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    check: str = "none"
    orientation_source: str = "demonstrator"

    @property
    def duration(self) -> float:
        return (len(self.pose) - 1) / self.fps


def save_dataset(path: str | Path, demos: list[Demo], *, note: str = "") -> Path:
    """Write ``demos`` to an HDF5 file (overwrites)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as f:
        f.attrs["format"] = FORMAT
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["n_demos"] = len(demos)
        f.attrs["note"] = note
        g = f.create_group("demos")
        for i, d in enumerate(demos):
            _check_demo(d, f"demo {i}")
            h = g.create_group(f"{i:06d}")
            h.create_dataset(
                "pose", data=np.asarray(d.pose, np.float32), compression="gzip", shuffle=True
            )
            h.attrs["phase"] = d.phase
            h.attrs["subtask"] = d.subtask
            h.attrs["source"] = d.source
            h.attrs["fps"] = float(d.fps)
            h.attrs["box_size"] = np.asarray(d.box_size, float)
            h.attrs["box_pose"] = np.asarray(d.box_pose, float)
            h.attrs["check"] = d.check
            h.attrs["orientation_source"] = d.orientation_source
    return path


def load_dataset(path: str | Path) -> list[Demo]:
    """Read and validate a demonstration file.

    Raises:
        DatasetError: missing or unreadable (truncated) file, wrong format or schema version, a
            demo without a required field, a wrong shape, NaN/inf, an unknown phase.
    """
    path = Path(path)
    remake = (
        "re-create it with `paperwrap demos synth --out FILE` or `paperwrap demos record VIDEO ...`"
    )
    if not path.exists():
        raise DatasetError(f"{path}: no such dataset file; {remake}")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise DatasetError(
            f"{path}: not a readable HDF5 file (truncated or corrupt: {exc}); {remake}"
        ) from None
    with f:
        fmt = f.attrs.get("format")
        if fmt != FORMAT:
            raise DatasetError(
                f"{path}: attribute 'format' is {fmt!r}, expected {FORMAT!r}: "
                f"not a paperwrap demonstration file; {remake}"
            )
        version = f.attrs.get("schema_version")
        if version is None:
            raise DatasetError(f"{path}: no 'schema_version' attribute; {remake}")
        if int(version) != SCHEMA_VERSION:
            raise DatasetError(
                f"{path}: schema version {int(version)}, this paperwrap reads version "
                f"{SCHEMA_VERSION}; {remake}"
            )
        if "demos" not in f:
            raise DatasetError(f"{path}: no '/demos' group; {remake}")
        demos = []
        try:
            groups = list(f["demos"].items())
            for name, h in groups:
                where = f"{path}: /demos/{name}"
                demos.append(_read_demo(h, where))
        except DatasetError:
            raise
        except (OSError, KeyError, RuntimeError) as exc:
            raise DatasetError(
                f"{path}: cannot read a demo (truncated file? {exc}); {remake}"
            ) from None
        n = f.attrs.get("n_demos")
        if n is not None and int(n) != len(demos):
            raise DatasetError(
                f"{path}: the header says {int(n)} demos but the file holds "
                f"{len(demos)} (truncated write?); {remake}"
            )
    if not demos:
        raise DatasetError(f"{path}: holds no demos; {remake}")
    return demos


def _read_demo(h: h5py.Group, where: str) -> Demo:
    if "pose" not in h:
        raise DatasetError(f"{where}: missing field 'pose' ((T, 7) box-frame TCP poses)")
    missing = [a for a in _REQUIRED_ATTRS if a not in h.attrs]
    if missing:
        raise DatasetError(
            f"{where}: missing field(s) {', '.join(missing)} (schema "
            f"{SCHEMA_VERSION} needs {', '.join(_REQUIRED_ATTRS)})"
        )
    a = h.attrs
    d = Demo(
        pose=np.asarray(h["pose"][()], dtype=float),
        phase=str(a["phase"]),
        subtask=str(a["subtask"]),
        source=str(a["source"]),
        fps=float(a["fps"]),
        box_size=tuple(float(x) for x in np.asarray(a["box_size"]).ravel()),
        box_pose=np.asarray(a["box_pose"], dtype=float),
        check=str(a["check"]),
        orientation_source=str(a["orientation_source"]),
    )
    _check_demo(d, where)
    return d


def _check_demo(d: Demo, where: str) -> None:
    pose = np.asarray(d.pose)
    if pose.ndim != 2 or pose.shape[1] != 7:
        raise DatasetError(f"{where}: 'pose' has shape {pose.shape}, expected (T, 7)")
    if len(pose) < 2:
        raise DatasetError(f"{where}: 'pose' has {len(pose)} samples, a demo needs at least 2")
    bad = ~np.isfinite(pose)
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        raise DatasetError(
            f"{where}: 'pose' has NaN/inf in {len(rows)} samples (first at "
            f"sample {rows[0]}); drop the demo or re-record it"
        )
    norms = np.linalg.norm(pose[:, 3:], axis=1)
    if np.any(np.abs(norms - 1) > 1e-3):
        k = int(np.argmax(np.abs(norms - 1)))
        raise DatasetError(
            f"{where}: quaternion at sample {k} has norm {norms[k]:.4f}, "
            "expected a unit quaternion (w, x, y, z)"
        )
    if d.phase not in PHASES:
        raise DatasetError(f"{where}: phase {d.phase!r}, expected one of {', '.join(PHASES)}")
    if not (np.isfinite(d.fps) and d.fps > 0):
        raise DatasetError(f"{where}: fps {d.fps} must be a positive number")
    if len(d.box_size) != 3 or not all(np.isfinite(d.box_size)) or min(d.box_size) <= 0:
        raise DatasetError(f"{where}: box_size {d.box_size} must be three positive lengths [m]")
    bp = np.asarray(d.box_pose)
    if bp.shape != (4, 4) or not np.all(np.isfinite(bp)):
        raise DatasetError(f"{where}: box_pose must be a finite 4 × 4 pose, got shape {bp.shape}")
