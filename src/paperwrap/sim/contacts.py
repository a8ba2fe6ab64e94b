"""Contact normal forces read as arrays: per contact, per sheet vertex, per geom pair.

MuJoCo's ``mj_contactForce`` answers one contact per call; at the physics rate and with 50-100
contacts that is a Python loop. The solver's constraint forces are already in
``data.efc_force``: with the pyramidal friction cone a contact of dimension d has 2(d - 1) rows
whose forces sum to its normal force (d = 1: one row, the normal force). So every contact's
normal force is a sum over its rows, read as one gather, and the loads on the sheet's vertices
are a bincount. (Not a difference of one cumulative sum: a box contact on a triangle whose
vertices are all pinned carries ~6e15 N that acts on nothing, and the sum's rounding then
wipes out every contact after it.) Used to measure the line load a tool puts on a fold line,
what the tool meets at first contact (docs/cell.md), and the sheet's push on the hand that
MuJoCo's wrist sensor leaves out (`flex_contact_wrench`).
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["ContactForces", "contact_forces", "flex_contact_wrench", "vertex_loads"]


class ContactForces:
    """The active contacts of one instant: their geoms, sheet sides and normal forces [N].

    A geom meets the sheet either at a vertex (``vert``) or on a triangle (``elem``, the
    geom-against-flex-element collisions); -1 where a side is not that kind.
    """

    def __init__(
        self,
        geom: np.ndarray,
        vert: np.ndarray,
        elem: np.ndarray,
        pos: np.ndarray,
        normal: np.ndarray,
        direction: np.ndarray | None = None,
    ) -> None:
        self.geom = geom  # (n, 2) geom ids, -1 for the sheet's side
        self.vert = vert  # (n, 2) flex vertex ids
        self.elem = elem  # (n, 2) flex element (triangle) ids
        self.pos = pos  # (n, 3) contact points, world
        self.normal = normal  # (n,) normal force, >= 0
        # (n, 3) unit contact normals, pointing from the first geom (side 0) to the second
        self.direction = np.zeros((len(normal), 3)) if direction is None else direction

    @property
    def sheet_side(self) -> np.ndarray:
        """(n, 2) whether each side of a contact is the sheet."""
        return (self.vert >= 0) | (self.elem >= 0)

    def between(self, geoms_a, geoms_b=None) -> float:
        """Total normal force of the contacts between a geom of ``geoms_a`` and one of
        ``geoms_b`` (``None``: the sheet)."""
        a = np.isin(self.geom, np.asarray(geoms_a))
        other = self.sheet_side if geoms_b is None else np.isin(self.geom, np.asarray(geoms_b))
        hit = (a[:, 0] & other[:, 1]) | (a[:, 1] & other[:, 0])
        return float(self.normal[hit].sum())


def contact_forces(model: mujoco.MjModel, data: mujoco.MjData) -> ContactForces:
    """Normal force of every active contact (those with constraint rows), as arrays.

    Raises:
        ValueError: for an elliptic friction cone, whose rows are not edge forces.
    """
    if model.opt.cone != mujoco.mjtCone.mjCONE_PYRAMIDAL:
        raise ValueError("contact_forces reads pyramidal cones only (model.opt.cone)")
    n = data.ncon
    con = data.contact
    adr = con.efc_address[:n]
    live = adr >= 0
    dim = con.dim[:n][live]
    rows = np.where(dim > 1, 2 * (dim - 1), 1)
    a = adr[live]
    normal = _row_sums(data.efc_force, a, rows)
    return ContactForces(
        con.geom[:n][live],
        con.vert[:n][live],
        con.elem[:n][live],
        con.pos[:n][live],
        normal,
        con.frame[:n][live][:, :3],
    )


def _row_sums(efc_force: np.ndarray, adr: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Per contact, the sum of its ``rows`` constraint forces from ``adr`` on."""
    if not len(adr):
        return np.zeros(0)
    k = np.arange(int(rows.max()))
    take = k[None, :] < rows[:, None]
    idx = np.where(take, adr[:, None] + k[None, :], 0)
    return np.where(take, efc_force[idx], 0.0).sum(axis=1)


def flex_contact_wrench(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    is_hand: np.ndarray,
    site_pos: np.ndarray,
    site_mat: np.ndarray,
) -> np.ndarray:
    """(6,) what the sheet's contacts on the hand add to a force/torque sensor at the site
    (force, then torque about the site; sensor frame ``site_mat`` (3, 3)).

    MuJoCo's force and torque sensors read the subtree's external forces from
    ``mj_rnePostConstraint``, which leaves out contacts with a flex: a tool pressing the sheet
    feels the sheet (the dynamics has it) while its wrist sensor reads only what the tool
    meets directly (measured: a 0.5 kg tip pressing a pinned flex with 3.15 N; the force
    sensor read its weight alone, 4.905 N). Each such contact's force on the hand is decoded
    from its pyramid rows (normal: their sum; tangent i: μ_i (f_2i − f_2i+1), MuJoCo's
    ``mju_decodePyramid``); the sensor reads the parent's force on the hand, so the contact
    force is subtracted. ``is_hand``: (ngeom,) the geoms of the sensor's subtree.
    """
    if model.opt.cone != mujoco.mjtCone.mjCONE_PYRAMIDAL:
        raise ValueError("flex_contact_wrench reads pyramidal cones only (model.opt.cone)")
    out = np.zeros(6)
    n = data.ncon
    if not n:
        return out
    con = data.contact
    geom = con.geom[:n]
    adr = con.efc_address[:n]
    g_hand = np.where(geom >= 0, is_hand[np.maximum(geom, 0)], False)
    flex = geom < 0
    # One side a hand geom, the other the sheet; the force on the hand is -F for the first
    # geom (MuJoCo's frame force is the first side's push on the second) and +F for the second.
    first = g_hand[:, 0] & flex[:, 1]
    second = g_hand[:, 1] & flex[:, 0]
    hit = (first | second) & (adr >= 0)
    if not hit.any():
        return out
    dim = con.dim[:n][hit]
    a = adr[hit]
    frame = con.frame[:n][hit].reshape(-1, 3, 3)
    mu = con.friction[:n][hit]
    f = data.efc_force
    local = np.zeros((len(a), 3))
    local[:, 0] = _row_sums(f, a, np.where(dim > 1, 2 * (dim - 1), 1))
    for i in (0, 1):
        has = dim > 1 + i
        local[has, 1 + i] = mu[has, i] * (f[a[has] + 2 * i] - f[a[has] + 2 * i + 1])
    world = np.einsum("nij,ni->nj", frame, local)
    on_hand = np.where(first[hit], -1.0, 1.0)[:, None] * world
    arm = con.pos[:n][hit] - site_pos
    force = on_hand.sum(axis=0)
    torque = np.cross(arm, on_hand).sum(axis=0)
    out[:3] = -(site_mat.T @ force)
    out[3:] = -(site_mat.T @ torque)
    return out


def vertex_loads(forces: ContactForces, x: np.ndarray, triangles: np.ndarray, geoms) -> np.ndarray:
    """(nvert,) normal force [N] on each sheet vertex from its contacts with ``geoms``.

    A contact on a triangle is shared among its three vertices by the barycentric coordinates
    of the contact point (projected onto the triangle, clipped to it); ``x`` are the vertex
    positions, ``triangles`` the flex's (ntri, 3) vertex ids.
    """
    g = np.isin(forces.geom, np.asarray(geoms))
    nvert = len(x)
    out = np.zeros(nvert)
    for side in (0, 1):  # the geom on one side, the sheet on the other
        other = 1 - side
        hit = g[:, side] & (forces.vert[:, other] >= 0)
        out += np.bincount(forces.vert[hit, other], forces.normal[hit], minlength=nvert)
        hit = g[:, side] & (forces.elem[:, other] >= 0)
        if hit.any():
            tri = triangles[forces.elem[hit, other]]
            a, b, c = x[tri[:, 0]], x[tri[:, 1]], x[tri[:, 2]]
            w = _barycentric(forces.pos[hit], a, b, c)
            for k in range(3):
                out += np.bincount(tri[:, k], w[:, k] * forces.normal[hit], minlength=nvert)
    return out


def _barycentric(p, a, b, c) -> np.ndarray:
    """(n, 3) barycentric weights of points p in triangles abc (clipped to >= 0, summing to 1)."""
    v0, v1, v2 = b - a, c - a, p - a
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    den = np.maximum(d00 * d11 - d01 * d01, 1e-30)
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    lam = np.clip(np.stack([1.0 - v - w, v, w], axis=1), 0.0, None)
    return lam / np.maximum(lam.sum(axis=1, keepdims=True), 1e-30)
