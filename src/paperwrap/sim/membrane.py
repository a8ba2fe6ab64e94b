"""The St-Venant–Kirchhoff membrane read of the sheet: per-triangle principal tension.

The same constitutive law MuJoCo integrates for the flex's membrane. Used by the tear latch
(paperwrap.sim.paper_state) and by the calibration's bench tests (paperwrap.sim.calibration),
which is why it lives below both.
"""

from __future__ import annotations

import numpy as np

__all__ = ["membrane_tension", "rest_inverse", "rest_triangles"]


def rest_triangles(rest_positions: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(ntri, 3, 2) in-plane coordinates of each triangle of a flat rest layout given in 3D
    (congruent per triangle: vertex 0 at the origin, edge 0-1 along x). The largest principal
    tension is the same in any such frame."""
    t = np.asarray(rest_positions, dtype=float)[np.asarray(triangles)]
    e1 = t[:, 1] - t[:, 0]
    e2 = t[:, 2] - t[:, 0]
    a = np.linalg.norm(e1, axis=1)
    x_hat = e1 / a[:, None]
    b = np.einsum("ij,ij->i", e2, x_hat)
    c = np.linalg.norm(e2 - b[:, None] * x_hat, axis=1)
    out = np.zeros((len(t), 3, 2))
    out[:, 1, 0] = a
    out[:, 2, 0] = b
    out[:, 2, 1] = c
    return out


def rest_inverse(rest_uv: np.ndarray) -> np.ndarray:
    """Inverse rest edge matrices (ntri, 2, 2) of triangles given as (ntri, 3, 2) coordinates."""
    Dm = np.stack([rest_uv[:, 1] - rest_uv[:, 0], rest_uv[:, 2] - rest_uv[:, 0]], axis=2)
    return np.linalg.inv(Dm)


def membrane_tension(
    rest_uv: np.ndarray,
    x: np.ndarray,
    young: float,
    poisson: float,
    thickness: float,
    dm_inv: np.ndarray | None = None,
) -> np.ndarray:
    """Largest principal SVK membrane tension [N/m] of each triangle.

    Args:
        rest_uv: (ntri, 3, 2) rest coordinates of each triangle's vertices.
        x: (ntri, 3, 3) current world positions.
        dm_inv: `rest_inverse(rest_uv)`, precomputed when called every physics step.
    """
    if dm_inv is None:
        dm_inv = rest_inverse(rest_uv)
    e1 = x[:, 1] - x[:, 0]
    e2 = x[:, 2] - x[:, 0]
    # Deformation gradient columns f_j = Σ_i e_i · Dm⁻¹[i, j]; then the Green strain E.
    f1 = e1 * dm_inv[:, 0, 0, None] + e2 * dm_inv[:, 1, 0, None]
    f2 = e1 * dm_inv[:, 0, 1, None] + e2 * dm_inv[:, 1, 1, None]
    e11 = 0.5 * (np.einsum("ij,ij->i", f1, f1) - 1.0)
    e22 = 0.5 * (np.einsum("ij,ij->i", f2, f2) - 1.0)
    e12 = 0.5 * np.einsum("ij,ij->i", f1, f2)
    k = young * thickness / (1.0 - poisson**2)
    tr = e11 + e22
    a = k * ((1.0 - poisson) * e11 + poisson * tr)
    b = k * ((1.0 - poisson) * e22 + poisson * tr)
    c = k * (1.0 - poisson) * e12
    # Principal values of the symmetric 2×2 resultant.
    return 0.5 * (a + b) + np.sqrt(0.25 * (a - b) ** 2 + c**2)
