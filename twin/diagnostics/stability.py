"""Which plant effect a MuJoCo instability comes from: the config keys behind each joint.

MuJoCo reports a diverging simulation as a warning with the index of the offending degree of
freedom (``mjData.warning[i].lastinfo``: the DOF for ``mjWARN_BADQACC``, ``mjWARN_BADQVEL``,
``mjWARN_BADQPOS``). :func:`describe_instability` turns that index into the joint's name and
the ``plant.*`` / ``yoyo.*`` keys that set its dynamics, so that a
:class:`~yoyo.twin.mujoco_plant.PlantError` can say which effect is out of its stable range.
"""

from __future__ import annotations

import mujoco

__all__ = ["JOINT_EFFECTS", "describe_instability", "describe_invalid_tilt"]

#: joint of models/yoyo.xml -> (effect, the config keys that set its dynamics)
JOINT_EFFECTS = {
    "hand_y": ("the hand servo", "hand.kp, hand.kd, yoyo.m_t"),
    "swing": ("the string swing", "plant.swing, yoyo.c, yoyo.J_s"),
    "swing_out": ("the out-of-plane string swing", "plant.swing, yoyo.c, yoyo.J_s"),
    "twist": ("the string twist", "plant.twist_stiffness, plant.twist_damping, plant.twist_coupling"),
    "length": ("the spool equalities", "plant.equality_timeconst"),
    "stretch": ("the elastic string", "plant.string_stiffness, plant.string_damping"),
    "pivot": ("the spool equalities", "plant.equality_timeconst"),
    "lever": ("the spool equalities", "plant.equality_timeconst"),
    "tilt": ("the wobble", "plant.wobble_stiffness, plant.wobble_damping, plant.transverse_inertia, "
             "plant.initial_tilt"),
    "spin": ("the spin", "yoyo.J, yoyo.e, plant.coulomb_friction, plant.mass_offset"),
}

_DOF_WARNINGS = {int(mujoco.mjtWarning.mjWARN_BADQACC), int(mujoco.mjtWarning.mjWARN_BADQVEL),
                 int(mujoco.mjtWarning.mjWARN_BADQPOS)}


def describe_instability(model: mujoco.MjModel, data: mujoco.MjData, timestep: float) -> str:
    """'' if no DOF warning is set, else which effect diverged and the keys to change.

    Parameters
    ----------
    model, data : the plant's compiled model and its data after the failing step.
    timestep : float
        ``plant.timestep`` [s] (always a candidate: every effect's stable range shrinks with it).
    """
    for w in sorted(_DOF_WARNINGS):
        if data.warning[w].number == 0:
            continue
        dof = int(data.warning[w].lastinfo)
        if w == int(mujoco.mjtWarning.mjWARN_BADQPOS):
            jnt = next((j for j in range(model.njnt) if model.jnt_qposadr[j] == dof), -1)
        else:
            jnt = int(model.dof_jntid[dof]) if 0 <= dof < model.nv else -1
        name = model.joint(jnt).name if jnt >= 0 else f"dof {dof}"
        effect, keys = JOINT_EFFECTS.get(name, (f"joint {name}", "plant.*"))
        return (f"{effect} (joint {name}) is out of its stable range at plant.timestep = "
                f"{timestep:g} s: change {keys} or lower plant.timestep")
    return ""


def describe_invalid_tilt(tilt: float, limit: float, t: float, timestep: float) -> str:
    """The message for a spin axis tilted beyond what the plant models (the yo-yo turning over:
    an undamped wobble or string twist pumped by the axle friction, ``plant.twist_coupling``)."""
    return (f"the wobble (joint tilt) is out of its stable range at t = {t:.6f} s: |tilt| = "
            f"{abs(tilt):.3g} rad > {limit:g} rad (the yo-yo turns over): change "
            f"plant.wobble_stiffness, plant.wobble_damping, plant.twist_coupling, "
            f"plant.twist_damping or lower plant.timestep = {timestep:g} s")
