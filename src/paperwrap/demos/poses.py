"""7-D TCP poses (position + unit quaternion w, x, y, z) in the box frame.

Demonstrations and the IL networks work in the box frame (origin at the centre of the box's
footprint, x along its length, z up; the turntable undone), so that one network serves every
turntable stop and box placement. Quaternions are kept on one hemisphere, the one of
``Q_REF``: the tool orientations of the wrap (tool down, tilted 45° into a face) all have
quaternions with w ≈ 0, where the usual "w ≥ 0" rule flips sign under a degree of noise; the
reference below keeps |q · Q_REF| ≥ 0.36 for every orientation of the plan.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Q_REF",
    "canonical",
    "matrix_to_quat",
    "pose7_to_world",
    "quat_to_matrix",
    "world_to_pose7",
]

FloatArray = NDArray[np.float64]

# Chosen numerically: maximises min |q · Q_REF| over the plan's box-frame tool orientations.
Q_REF: FloatArray = np.array([-0.10, -0.36, 0.92, -0.10])
Q_REF = Q_REF / np.linalg.norm(Q_REF)


def canonical(q: FloatArray) -> FloatArray:
    """Quaternion(s) (…, 4) flipped onto the hemisphere of ``Q_REF`` and normalised."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    s = np.where((q @ Q_REF) < 0, -1.0, 1.0)
    return q * s[..., None]


def matrix_to_quat(R: FloatArray) -> FloatArray:
    """Rotation matrix (…, 3, 3) to canonical quaternion (…, 4) (w, x, y, z)."""
    R = np.asarray(R, dtype=float)
    flat = R.reshape(-1, 3, 3)
    out = np.empty((len(flat), 4))
    for i, m in enumerate(flat):
        t = np.trace(m)
        if t > 0:
            s = 2.0 * np.sqrt(t + 1.0)
            out[i] = [
                0.25 * s,
                (m[2, 1] - m[1, 2]) / s,
                (m[0, 2] - m[2, 0]) / s,
                (m[1, 0] - m[0, 1]) / s,
            ]
        else:
            k = int(np.argmax(np.diag(m)))
            a, b = (k + 1) % 3, (k + 2) % 3
            s = 2.0 * np.sqrt(1.0 + m[k, k] - m[a, a] - m[b, b])
            q = np.empty(4)
            q[0] = (m[b, a] - m[a, b]) / s
            q[1 + k] = 0.25 * s
            q[1 + a] = (m[a, k] + m[k, a]) / s
            q[1 + b] = (m[b, k] + m[k, b]) / s
            out[i] = q
    return canonical(out).reshape(*R.shape[:-2], 4)


def quat_to_matrix(q: FloatArray) -> FloatArray:
    """Quaternion(s) (…, 4) (w, x, y, z; normalised here) to rotation matrices (…, 3, 3)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    R = np.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        axis=-1,
    )
    return R.reshape(*q.shape[:-1], 3, 3)


def world_to_pose7(T_world: FloatArray, box_pose: FloatArray) -> FloatArray:
    """World TCP pose(s) (…, 4, 4) to box-frame 7-D poses (…, 7)."""
    T = np.asarray(T_world, dtype=float)
    Rb, pb = box_pose[:3, :3], box_pose[:3, 3]
    p = (T[..., :3, 3] - pb) @ Rb
    R = Rb.T @ T[..., :3, :3]
    return np.concatenate([p, matrix_to_quat(R)], axis=-1)


def pose7_to_world(pose7: FloatArray, box_pose: FloatArray) -> FloatArray:
    """Box-frame 7-D pose (7,) to a world 4×4 pose."""
    pose7 = np.asarray(pose7, dtype=float)
    T = np.eye(4)
    T[:3, :3] = box_pose[:3, :3] @ quat_to_matrix(pose7[3:7])
    T[:3, 3] = box_pose[:3, :3] @ pose7[:3] + box_pose[:3, 3]
    return T
