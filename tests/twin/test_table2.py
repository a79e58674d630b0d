"""TABLE II has one source, the config defaults (``yoyo/config.py``); the two files that restate
it are checked against them.

- ``yoyo/configs/table2.yaml``: every key it sets equals the default of that key.
- ``models/yoyo.xml``: every number ``twin/mjcf.py`` writes into it from the config (masses,
  inertias, the spool's polycoef, damping, stiffness, the servo, the solver settings) equals what
  the default config writes, exactly. :data:`WRITTEN` names each one with its config keys; the
  catch-all compiles the XML as is and the default build and finds every array of the two
  compiled models equal, so a number the table does not list cannot drift either.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import yaml

from yoyo.config import default_config_path, load_config
from yoyo.twin.mjcf import build_spec, model_path

#: the default config with every joint of the XML kept: spatial swing (swing_out), a free hand
#: (hand_y and its servo); every other effect is on by default (its joint kept)
KEEP_ALL = ["plant.swing=spatial"]
HAND = "force"

SPOOL = ("right_length", "right_lever", "right_pivot", "transition_length", "transition_lever",
         "transition_spin", "left_length", "left_lever", "left_pivot")

#: what twin/mjcf.py writes into models/yoyo.xml: (the XML element and attribute, the config
#: keys it comes from, how to read it from an MjSpec)
WRITTEN = [
    ("<option timestep>", "plant.timestep", lambda s: s.option.timestep),
    ("<option gravity> (MuJoCo's default)", "yoyo.g", lambda s: s.option.gravity),
    ("hand <body pos>", "hand.x0, hand.y0", lambda s: s.body("hand").pos),
    ("hand <inertial mass>", "yoyo.m_t", lambda s: s.body("hand").mass),
    ("swing <inertial diaginertia>", "yoyo.J_s", lambda s: s.body("swing").inertia),
    ("yoyo <inertial mass>", "yoyo.m", lambda s: s.body("yoyo").mass),
    ("yoyo <inertial diaginertia>", "yoyo.J, plant.transverse_inertia", lambda s: s.body("yoyo").inertia),
    ("yoyo <inertial pos>", "plant.mass_offset", lambda s: s.body("yoyo").ipos),
    ("hand_servo <position kp>", "hand.kp", lambda s: s.actuator("hand_servo").gainprm[:1]),
    ("hand_servo <position kp kv> (bias)", "hand.kp, hand.kd",
     lambda s: s.actuator("hand_servo").biasprm[:3]),
    ("swing <joint damping>", "yoyo.c", lambda s: s.joint("swing").damping),
    ("swing_out <joint damping>", "yoyo.c", lambda s: s.joint("swing_out").damping),
    ("twist <joint stiffness>", "plant.twist_stiffness", lambda s: s.joint("twist").stiffness),
    ("twist <joint damping>", "plant.twist_damping", lambda s: s.joint("twist").damping),
    ("stretch <joint solreflimit>", "plant.string_stiffness, plant.string_damping, yoyo.m",
     lambda s: s.joint("stretch").solref_limit),
    ("tilt <joint stiffness>", "plant.wobble_stiffness", lambda s: s.joint("tilt").stiffness),
    ("tilt <joint damping>", "plant.wobble_damping", lambda s: s.joint("tilt").damping),
    ("theta <fixed frictionloss>", "plant.coulomb_friction", lambda s: s.tendon("theta").frictionloss),
    ("spin_friction <general gainprm>", "yoyo.e", lambda s: s.actuator("spin_friction").gainprm[:3]),
    *[(f"{name} <equality polycoef>", "yoyo.r, yoyo.l, yoyo.l_w",
       lambda s, name=name: s.equality(name).data[:5]) for name in SPOOL],
    *[(f"{name} <equality solref>", "plant.equality_timeconst",
       lambda s, name=name: s.equality(name).solref) for name in SPOOL],
]


def _xml_spec() -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(str(model_path()))


def _default_spec() -> mujoco.MjSpec:
    return build_spec(load_config(overrides=KEEP_ALL), HAND)[0]


def test_table2_yaml_restates_the_defaults():
    raw = yaml.safe_load(default_config_path().read_text())
    cfg = load_config(default_config_path())
    bad = []
    for section, keys in raw.items():
        loaded = getattr(cfg, section)
        default = type(loaded)()                 # the dataclass defaults: the one source
        for key in keys:
            if getattr(loaded, key) != getattr(default, key):
                bad.append(f"{section}.{key}: table2.yaml sets {getattr(loaded, key)!r}, the default in "
                           f"yoyo/config.py is {getattr(default, key)!r}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("what, keys, read", WRITTEN, ids=[w[0] for w in WRITTEN])
def test_xml_number_is_the_config_default(what, keys, read):
    xml_spec, default_spec = _xml_spec(), _default_spec()    # alive while their arrays are read
    xml = np.array(read(xml_spec), dtype=float, ndmin=1)
    default = np.array(read(default_spec), dtype=float, ndmin=1)
    assert np.array_equal(xml, default), (
        f"models/yoyo.xml {what} is {xml.tolist()}, the default config ({keys}) writes "
        f"{default.tolist()}: write the default into the XML")


def test_xml_rest_key_is_fully_wound():
    """The rest keyframe (the lever arm at r_s, everything else 0); twin/mjcf.py deletes it, the
    XML alone loads with it."""
    r_s = load_config().yoyo.r_s
    m = mujoco.MjModel.from_xml_path(str(model_path()))
    want = np.zeros(m.nq)
    want[m.jnt_qposadr[m.joint("lever").id]] = r_s
    assert np.array_equal(m.key_qpos[m.key("rest").id], want), (
        f"models/yoyo.xml rest qpos {m.key_qpos[0].tolist()}: all 0 but the lever = yoyo.r_s = {r_s!r}")


def _object_names(m: mujoco.MjModel, field: str, rows) -> list[str]:
    kinds = {"body": mujoco.mjtObj.mjOBJ_BODY, "jnt": mujoco.mjtObj.mjOBJ_JOINT,
             "geom": mujoco.mjtObj.mjOBJ_GEOM, "site": mujoco.mjtObj.mjOBJ_SITE,
             "eq": mujoco.mjtObj.mjOBJ_EQUALITY, "tendon": mujoco.mjtObj.mjOBJ_TENDON,
             "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR, "sensor": mujoco.mjtObj.mjOBJ_SENSOR}
    prefix = field.split("_")[0]
    if prefix == "dof":
        return [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[i])) for i in rows]
    if prefix in kinds:
        return [mujoco.mj_id2name(m, kinds[prefix], int(i)) or str(i) for i in rows]
    return [str(i) for i in rows]


def test_xml_compiles_to_the_default_model():
    """The catch-all: the XML as is and the default build compile to the same model (the rest
    keyframe aside, which the build deletes)."""
    xml, built = _xml_spec(), _default_spec()
    xml.delete(xml.key("rest"))
    a, b = xml.compile(), built.compile()
    bad = []
    for field in dir(a):
        va = getattr(a, field)
        if field.startswith("_") or not isinstance(va, np.ndarray):
            continue
        vb = getattr(b, field)
        if va.shape != vb.shape:
            bad.append(f"{field}: shape {va.shape} in the XML, {vb.shape} built")
        elif not np.array_equal(va, vb, equal_nan=True):
            rows = np.unique(np.argwhere(va != vb)[:, 0]) if va.ndim else [0]
            bad.append(f"{field} of {_object_names(a, field, rows)}")
    for field in ("timestep", "gravity", "impratio", "tolerance", "iterations", "integrator", "cone",
                  "solver"):
        if not np.array_equal(getattr(a.opt, field), getattr(b.opt, field)):
            bad.append(f"opt.{field}")
    assert not bad, "models/yoyo.xml differs from the default config's model in: " + "; ".join(bad)
