"""Contact normal forces read as arrays (paperwrap.sim.contacts) agree with MuJoCo's own."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from paperwrap.config import CellConfig
from paperwrap.sim import PaperCell
from paperwrap.sim.contacts import contact_forces, vertex_loads
from paperwrap.sim.scripted import press_touch_down

# One worker runs this module: its module fixture is built once, not once per worker.
pytestmark = pytest.mark.xdist_group("test_contacts")


@pytest.fixture(scope="module")
def pressed():
    cell = PaperCell(CellConfig(), "press")
    cell.reset(seed=0)
    press_touch_down(cell)
    for _ in range(10):
        cell.step(1)
    yield cell
    cell.close()


def test_normal_forces_are_mujocos_contact_forces(pressed):
    m, d = pressed.model, pressed.data
    cf = contact_forces(m, d)
    ref = []
    for i in range(d.ncon):
        if d.contact.efc_address[i] >= 0:
            f = np.zeros(6)
            mujoco.mj_contactForce(m, d, i, f)
            ref.append(f[0])
    assert len(ref) == len(cf.normal) > 10
    np.testing.assert_allclose(cf.normal, ref, atol=1e-9)


def test_vertex_loads_share_each_contact_among_the_sheet_vertices(pressed):
    m, d = pressed.model, pressed.data
    cf = contact_forces(m, d)
    box = [m.geom("box").id]
    loads = vertex_loads(cf, d.flexvert_xpos, pressed.cm.patch.mesh.triangles, box)
    assert loads.shape == (pressed.cm.nvert,) and (loads >= 0).all()
    assert loads.sum() == pytest.approx(cf.between(box), rel=1e-9)  # nothing lost or doubled
    tool = pressed._pad_geoms
    assert cf.between(tool) > 0  # the pads press the sheet
    assert cf.between(tool, box) >= 0 and cf.between([m.geom("table").id], tool) == 0.0


def test_an_elliptic_cone_is_refused(pressed):
    m = pressed.model
    old = m.opt.cone
    m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    try:
        with pytest.raises(ValueError, match="pyramidal"):
            contact_forces(m, pressed.data)
    finally:
        m.opt.cone = old


def test_normal_forces_survive_a_huge_force_before_them(pressed):
    # A box contact on a triangle of pinned vertices carries ~6e15 N (it acts on nothing); a
    # cumulative sum over the rows then rounds every later contact to 0.
    m, d = pressed.model, pressed.data
    live = np.flatnonzero(d.contact.efc_address[: d.ncon] >= 0)
    ref = np.zeros(6)
    loaded = []
    for k, i in enumerate(live[1:], start=1):  # k: the index among the live contacts
        mujoco.mj_contactForce(m, d, int(i), ref)
        if ref[0] > 0:
            loaded.append((k, ref[0]))
    assert loaded, "the pressed scene has no loaded contact after its first"
    last, f_last = loaded[-1]
    saved = d.efc_force.copy()
    try:
        a = d.contact.efc_address[live[0]]
        d.efc_force[a] = 6.2e15
        cf = contact_forces(m, d)
        assert cf.normal[last] == pytest.approx(f_last, rel=1e-9)
    finally:
        d.efc_force[:] = saved


def test_the_sheets_push_on_the_hand_is_mujocos_contact_force(pressed):
    from paperwrap.sim.cell_kernels import flex_contact_wrench as kernel
    from paperwrap.sim.contacts import flex_contact_wrench

    m, d, cm = pressed.model, pressed.data, pressed.cm
    site, R = d.site_xpos[cm.ft_site], d.site_xmat[cm.ft_site].reshape(3, 3)
    is_hand = pressed._is_hand
    force, torque, n = np.zeros(3), np.zeros(3), 0
    for i in range(d.ncon):
        c = d.contact[i]
        g0, g1 = c.geom
        if c.efc_address < 0 or not ((g0 >= 0 and is_hand[g0] and g1 < 0) or
                                     (g1 >= 0 and is_hand[g1] and g0 < 0)):  # fmt: skip
            continue
        f6 = np.zeros(6)
        mujoco.mj_contactForce(m, d, i, f6)
        world = c.frame.reshape(3, 3).T @ f6[:3]
        on_hand = -world if g0 >= 0 else world
        force += on_hand
        torque += np.cross(c.pos - site, on_hand)
        n += 1
    assert n > 0 and np.linalg.norm(force) > 0.05  # the fingertips press the sheet
    got = flex_contact_wrench(m, d, is_hand, site, R)
    np.testing.assert_allclose(got, -np.concatenate([R.T @ force, R.T @ torque]), atol=1e-9)
    out = np.zeros(6)
    con = d.contact
    k = d.ncon
    kernel(con.geom[:k], con.pos[:k], con.frame[:k], con.friction[:k], con.efc_address[:k],
           con.dim[:k], d.efc_force, is_hand, d.site_xmat[cm.ft_site], site, out)  # fmt: skip
    np.testing.assert_allclose(out, got, atol=1e-12)


_PRESSED_FLEX = """
<mujoco>
 <option timestep="0.002" cone="pyramidal"/>
 <worldbody>
  <geom name="floor" type="plane" size="1 1 .1"/>
  <body name="arm" pos="0 0 0.05">
   <joint name="z" type="slide" axis="0 0 1"/>
   <geom type="box" size=".01 .01 .01" mass="0.1" contype="0" conaffinity="0"/>
   <body name="hand" pos="0 0 -0.02">
    <site name="ft"/>
    <geom name="tip" type="sphere" size="0.01" mass="0.5" contype="2" conaffinity="2"/>
   </body>
  </body>
  <flexcomp name="sheet" type="grid" count="5 5 1" spacing="0.01 0.01 0.01" pos="0 0 0.001"
            radius="0.001" dim="2" mass="1">
   <contact condim="3" selfcollide="none" contype="3" conaffinity="3"/>
   <edge equality="true"/>
   <pin id="0 4 20 24"/>
  </flexcomp>
 </worldbody>
 <actuator><position joint="z" kp="2000" kv="50"/></actuator>
 <sensor><force site="ft"/></sensor>
</mujoco>"""


def test_a_wrist_sensor_reads_the_sheet_it_presses():
    """A tip on a slide presses a flex at rest: the parent's force on the hand, by the
    actuator's static balance, is the hand's weight less the sheet's push."""
    from paperwrap.sim.contacts import flex_contact_wrench

    m = mujoco.MjModel.from_xml_string(_PRESSED_FLEX)
    d = mujoco.MjData(m)
    d.ctrl[0] = -0.0185  # 0.5 mm into the sheet
    for _ in range(2000):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    hand = m.body("hand").id
    site = m.site("ft").id
    g = -m.opt.gravity[2]
    held = d.actuator_force[0] - m.body_mass[m.body("arm").id] * g  # the arm's push on the hand
    mujoco_reads = d.sensordata[2]
    assert mujoco_reads == pytest.approx(m.body_mass[hand] * g, rel=1e-6)  # it misses the sheet
    is_hand = m.geom_bodyid == hand
    extra = flex_contact_wrench(m, d, is_hand, d.site_xpos[site], d.site_xmat[site].reshape(3, 3))
    assert m.body_mass[hand] * g - held > 1.0  # the sheet carries a newton or more
    assert mujoco_reads + extra[2] == pytest.approx(held, abs=0.02)
