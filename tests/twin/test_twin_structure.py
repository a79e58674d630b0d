"""Structural golden values of the MuJoCo plant (models/yoyo.xml + twin/mjcf.py).

The expected counts follow from the chain described in models/yoyo.xml, not from running it:
hand_y, swing, swing_out, twist, length, stretch, tilt, pivot, lever, spin (10 joints, all 1-DOF),
9 spool equalities (3 phases x 3), and each switched-off effect removes exactly its joint.
"""

import mujoco
import pytest

from yoyo.config import load_config
from yoyo.twin.mjcf import PHASE_EQUALITIES, build_model, model_path

CHAIN = ["length", "pivot", "lever", "spin"]


def test_xml_loads_as_is():
    m = mujoco.MjModel.from_xml_path(str(model_path()))
    assert (m.nq, m.nv, m.neq, m.nu) == (10, 10, 9, 3)
    names = [m.joint(i).name for i in range(m.njnt)]
    assert names == ["hand_y", "swing", "swing_out", "twist", "length", "stretch", "tilt", "pivot",
                     "lever", "spin"]
    assert [m.equality(i).name for i in range(m.neq)] == [n for ph in PHASE_EQUALITIES for n in ph]
    assert m.nkey == 1 and m.key(0).name == "rest"
    for kind, n in ((mujoco.mjtObj.mjOBJ_SENSOR, m.nsensor), (mujoco.mjtObj.mjOBJ_SITE, m.nsite),
                    (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu), (mujoco.mjtObj.mjOBJ_TENDON, m.ntendon)):
        assert all(mujoco.mj_id2name(m, kind, i) for i in range(n)), kind


@pytest.mark.parametrize("sets, hand, joints", [
    (["plant.preset=analytic-equivalent", "plant.swing=held"], "fixed", CHAIN),
    (["plant.preset=analytic-equivalent", "plant.swing=planar"], "fixed", ["swing"] + CHAIN),
    # analytic-equivalent forces the effects off whatever their values, and spatial -> planar
    (["plant.preset=analytic-equivalent", "plant.swing=spatial", "plant.twist_stiffness=1"], "force",
     ["hand_y", "swing"] + CHAIN),
    (["plant.preset=full", "plant.swing=planar"], "fixed",
     ["swing", "twist", "length", "stretch", "tilt", "pivot", "lever", "spin"]),
    (["plant.preset=full", "plant.swing=spatial"], "force",
     ["hand_y", "swing", "swing_out", "twist", "length", "stretch", "tilt", "pivot", "lever", "spin"]),
    (["plant.preset=full", "plant.string_stiffness=0", "plant.twist_stiffness=0",
      "plant.wobble_stiffness=0"], "fixed", ["swing"] + CHAIN),
])
def test_presets_remove_exactly_their_joints(sets, hand, joints):
    m, _ = build_model(load_config(None, sets), hand)
    assert [m.joint(i).name for i in range(m.njnt)] == joints
    assert m.nq == m.nv == len(joints)
    assert m.neq == 9


def test_config_numbers_are_written():
    cfg = load_config(None, ["yoyo.m=0.06", "yoyo.J=7e-5", "plant.timestep=1e-4"])
    m, _ = build_model(cfg, "fixed")
    assert m.body("yoyo").mass[0] == pytest.approx(0.06)
    assert m.body("yoyo").inertia[1] == pytest.approx(7e-5)
    assert m.opt.timestep == pytest.approx(1e-4)
    # right-phase polycoef: L = r_s psi - l_w psi^2 / 4 pi
    y = cfg.yoyo
    d = m.eq_data[m.equality("right_length").id]
    assert d[1] == pytest.approx(y.r_s) and d[2] == pytest.approx(-y.l_w / (4 * 3.141592653589793))
    contact = load_config(None, ["plant.preset=analytic-equivalent"])
    m2, _ = build_model(contact, "fixed")
    assert m2.ngeom < m.ngeom        # collision geoms removed with contact off
