"""Stills of the whole sheet at a moment of the wrap: the box and the sheet as a state left it.

The wrap's subtasks simulate regions of the sheet (sim/wrap_region.py), so no one scene holds
the whole sheet; this builds a render-only MuJoCo model from a `WrapSheetState`: the box, the
table and the sheet as a static two-sided mesh at the state's positions (box frame), lit as the
cell is. Nothing is simulated.
"""

from __future__ import annotations

import mujoco
import numpy as np

from paperwrap.sim.wrap_sheet import WrapSheet, WrapSheetState

__all__ = ["sheet_still"]

# Camera views of the box frame (azimuth, elevation) [deg]: the near side and end, then the far.
VIEWS = ((-60.0, -35.0), (120.0, -35.0))


def _model(sheet: WrapSheet, state: WrapSheetState) -> mujoco.MjModel:
    sheet.check_state(state)
    L, W, H = sheet.box_size
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    wb = spec.worldbody
    wb.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1.0, 1.0, 0.01], rgba=[0.55, 0.57, 0.6, 1])
    wb.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=[L / 2, W / 2, H / 2], pos=[0, 0, H / 2],
        rgba=[0.62, 0.45, 0.28, 1],
    )  # fmt: skip
    wb.add_light(pos=[0.2, 0.2, 1.5], dir=[0, 0, -1], diffuse=[0.8, 0.8, 0.8])
    tri = sheet.mesh.triangles
    mesh = spec.add_mesh(name="sheet")
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # a flat sheet has no volume
    mesh.uservert = state.positions.ravel().tolist()
    # Both windings, so that the sheet shows from either side.
    mesh.userface = np.concatenate([tri, tri[:, ::-1]]).ravel().tolist()
    wb.add_geom(
        type=mujoco.mjtGeom.mjGEOM_MESH, meshname="sheet", rgba=[0.85, 0.2, 0.25, 1],
        contype=0, conaffinity=0,
    )  # fmt: skip
    return spec.compile()


def sheet_still(
    sheet: WrapSheet,
    state: WrapSheetState,
    *,
    views: tuple[tuple[float, float], ...] = VIEWS,
    width: int = 640,
    height: int = 480,
) -> np.ndarray:
    """RGB image (height, width · len(views), 3) of the sheet round the box, one panel a view."""
    model = _model(sheet, state)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [0.0, 0.0, 0.5 * sheet.box_size[2]]
    cam.distance = 1.1 * max(sheet.size)
    panels = []
    with mujoco.Renderer(model, height=height, width=width) as r:
        for az, el in views:
            cam.azimuth, cam.elevation = az, el
            r.update_scene(data, cam)
            panels.append(r.render().copy())
    return np.concatenate(panels, axis=1)
