r"""Build the MuJoCo model of the yo-yo from a config: ``models/yoyo.xml`` edited through MjSpec.

The XML holds every joint of the full plant with TABLE II numbers and loads as is. This module
writes the config's numbers into it (masses, inertias, the spool's polycoef, friction, solver
settings) and removes the joints of the effects that are switched off, so that the compiled
model of the ``analytic-equivalent`` preset has exactly the analytic model's freedoms.

Spool equalities (``<equality><joint polycoef>``; MuJoCo evaluates
:math:`q_1 - q_{1,0} = \sum_k a_k (q_2 - q_{2,0})^k`, and every reference position here is 0),
with :math:`k = l_w / 2\pi` and the unwinding angle :math:`\theta = \psi + \phi`:

=============  ================================  =================================  ============
phase          unwound length (``length``)       lever arm (``lever``)              third
=============  ================================  =================================  ============
right          :math:`r_s\psi - k\psi^2/2`       :math:`r_s - k\psi`                :math:`\phi = 0`
transition     :math:`l`                         :math:`r`                          :math:`\psi = \theta_b`
left           :math:`l - r\theta_l - k\theta_l^2/2`, :math:`\theta_l = \psi - \theta_b`
                                                 :math:`r + k\theta_l`              :math:`\phi = \pi`
=============  ================================  =================================  ============
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mujoco

from yoyo.config import Config

__all__ = ["model_path", "Effects", "effects", "build_spec", "build_model", "PHASE_EQUALITIES",
           "spool_coefficients"]

#: equality names of each phase (index = Phase value: 0 right, 1 transition, 2 left)
PHASE_EQUALITIES = (
    ("right_length", "right_lever", "right_pivot"),
    ("transition_length", "transition_lever", "transition_spin"),
    ("left_length", "left_lever", "left_pivot"),
)


def model_path() -> Path:
    """The shipped MJCF file ``yoyo/models/yoyo.xml``."""
    return Path(str(resources.files("yoyo.models") / "yoyo.xml"))


@dataclass(frozen=True)
class Effects:
    """Which extra effects the compiled plant has (after the preset is applied)."""

    swing: str                  # held | planar | spatial
    elastic: bool
    twist: bool
    wobble: bool
    coulomb: float              # N m
    contact: bool
    mass_offset: float          # m
    hand_free: bool             # hand slide joint present (hand.mode == force)


def effects(cfg: Config, hand_mode: str | None = None) -> Effects:
    """The effects of ``cfg.plant``; ``analytic-equivalent`` forces every extra effect off.

    In ``analytic-equivalent`` the swing is kept as asked but ``spatial`` becomes ``planar``
    (the analytic model is 2D).
    """
    p = cfg.plant
    mode = hand_mode or cfg.hand.mode
    if p.preset == "analytic-equivalent":
        return Effects(swing="planar" if p.swing == "spatial" else p.swing, elastic=False, twist=False,
                       wobble=False, coulomb=0.0, contact=False, mass_offset=0.0,
                       hand_free=mode == "force")
    return Effects(swing=p.swing, elastic=p.string_stiffness > 0.0, twist=p.twist_stiffness > 0.0,
                   wobble=p.wobble_stiffness > 0.0, coulomb=p.coulomb_friction, contact=p.hand_contact,
                   mass_offset=p.mass_offset, hand_free=mode == "force")


def _delete_joint(spec: mujoco.MjSpec, name: str) -> None:
    spec.delete(spec.joint(name))


def _delete_sensor(spec: mujoco.MjSpec, name: str) -> None:
    spec.delete(spec.sensor(name))


def build_spec(cfg: Config, hand_mode: str | None = None) -> tuple[mujoco.MjSpec, Effects]:
    """The MjSpec of the plant for ``cfg`` (numbers written, switched-off joints removed)."""
    y = cfg.yoyo
    p = cfg.plant
    fx = effects(cfg, hand_mode)
    spec = mujoco.MjSpec.from_file(str(model_path()))
    spec.option.timestep = p.timestep
    spec.option.gravity = [0.0, 0.0, -y.g]
    _set_bodies(spec, cfg, fx)
    _set_joints(spec, cfg, fx)
    _set_spool(spec, cfg)
    # rest keyframe: fully wound (lever = r_s), everything else 0
    spec.delete(spec.key("rest"))
    return spec, fx


def _set_bodies(spec: mujoco.MjSpec, cfg: Config, fx: Effects) -> None:
    """Masses and inertias of the hand, the string-angle link and the yo-yo."""
    y, p = cfg.yoyo, cfg.plant
    hand = spec.body("hand")
    hand.pos = [cfg.hand.x0, 0.0, cfg.hand.y0]
    hand.mass = y.m_t
    swing = spec.body("swing")
    # J_s is the string-angle inertia about the swing hinge (axis y); also about x for spatial swing
    swing.inertia = [max(y.J_s, 1e-12), max(y.J_s, 1e-12), 1e-12]
    body = spec.body("yoyo")
    body.mass = y.m
    Jt = p.transverse_inertia * y.J
    body.inertia = [Jt, y.J, Jt]
    body.ipos = [fx.mass_offset, 0.0, 0.0]


def _set_joints(spec: mujoco.MjSpec, cfg: Config, fx: Effects) -> None:
    """The hand servo, and each effect's joint: its values, or the joint removed when off."""
    y, p = cfg.yoyo, cfg.plant
    if not fx.hand_free:
        _delete_joint(spec, "hand_y")
        for name in ("hand_servo", "hand_force"):
            spec.delete(spec.actuator(name))
        for name in ("hand_pos", "hand_vel"):
            _delete_sensor(spec, name)
    else:
        servo = spec.actuator("hand_servo")
        servo.gainprm[0] = cfg.hand.kp
        servo.biasprm[1] = -cfg.hand.kp
        servo.biasprm[2] = -cfg.hand.kd
    if fx.swing == "held":
        _delete_joint(spec, "swing")
    else:
        _set_scalar(spec.joint("swing"), "damping", y.c)
    if fx.swing != "spatial":
        _delete_joint(spec, "swing_out")
    else:
        _set_scalar(spec.joint("swing_out"), "damping", y.c)
    if fx.twist:
        j = spec.joint("twist")
        _set_scalar(j, "stiffness", p.twist_stiffness)
        _set_scalar(j, "damping", p.twist_damping)
    else:
        _delete_joint(spec, "twist")
    if fx.elastic:
        j = spec.joint("stretch")
        # negative solref is mass-normalised by the constraint's diagonal (dof_invweight0 with the
        # tiny solimp d used here): force = -(stiffness k + damping v) / invweight, so scale by
        # the invweight that set_invweight() writes for this joint
        w = INVWEIGHT_SCALE / y.m
        j.solref_limit = [-p.string_stiffness * w, -p.string_damping * w]
    else:
        _delete_joint(spec, "stretch")
        _delete_sensor(spec, "string_elastic_tension")
    if fx.wobble:
        j = spec.joint("tilt")
        _set_scalar(j, "stiffness", p.wobble_stiffness)
        _set_scalar(j, "damping", p.wobble_damping)
    else:
        _delete_joint(spec, "tilt")
    spec.tendon("theta").frictionloss = fx.coulomb
    if not fx.contact:
        for name in ("hand_pad", "disc_left_collision", "disc_right_collision"):
            spec.delete(spec.geom(name))


def spool_coefficients(y) -> dict[str, list[float]]:
    """The polycoef of each spool equality for the yo-yo ``y`` (``yoyo.*``: r, l, l_w), by
    equality name (the module docstring's table)."""
    k = y.l_w / (2.0 * math.pi)
    r, r_s, l, tb = y.r, y.r_s, y.l, y.theta_b
    # left: theta_l = psi - tb; L = l - r tl - k tl^2 / 2; rho = r + k tl, expanded in psi
    return {
        "right_length": [0.0, r_s, -0.5 * k, 0.0, 0.0],
        "right_lever": [r_s, -k, 0.0, 0.0, 0.0],
        "right_pivot": [0.0, 0.0, 0.0, 0.0, 0.0],
        "transition_length": [l, 0.0, 0.0, 0.0, 0.0],
        "transition_lever": [r, 0.0, 0.0, 0.0, 0.0],
        "transition_spin": [tb, 0.0, 0.0, 0.0, 0.0],
        "left_length": [l + r * tb - 0.5 * k * tb * tb, -r + k * tb, -0.5 * k, 0.0, 0.0],
        "left_lever": [r - k * tb, k, 0.0, 0.0, 0.0],
        "left_pivot": [math.pi, 0.0, 0.0, 0.0, 0.0],
    }


def _set_spool(spec: mujoco.MjSpec, cfg: Config) -> None:
    """The spool's phase equalities (polycoef, see the module docstring) and the spin friction."""
    y = cfg.yoyo
    tc = cfg.plant.equality_timeconst
    for name, c in spool_coefficients(y).items():
        eq = spec.equality(name)
        data = list(eq.data)
        data[:5] = c
        eq.data = data
        eq.solref = [tc, 1.0]
    # spin friction -e R theta_dot: affine gain -e * velocity, ctrl = R (set every step)
    fr = spec.actuator("spin_friction")
    fr.gainprm[2] = -y.e


def _is_seq(v) -> bool:
    return hasattr(v, "__len__")


def _set_scalar(obj, attr: str, value: float) -> None:
    cur = getattr(obj, attr)
    if _is_seq(cur):
        cur = list(cur)
        cur[0] = value
        setattr(obj, attr, cur)
    else:
        setattr(obj, attr, value)


def build_model(cfg: Config, hand_mode: str | None = None) -> tuple[mujoco.MjModel, Effects]:
    """Compile :func:`build_spec`."""
    spec, fx = build_spec(cfg, hand_mode)
    m = spec.compile()
    set_invweight(m, cfg)
    return m, fx


#: scale of the overwritten dof_invweight0 (constraint softness R = (1 - d)/d * invweight)
INVWEIGHT_SCALE = 1e-2


def set_invweight(m: mujoco.MjModel, cfg: Config) -> None:
    """Overwrite ``dof_invweight0`` of the chain joints with the yo-yo's physical inverse inertia.

    The compiled values come from the near-massless links (1e-8 kg, and up to 1e11 where the
    lever is parallel to the string) and make the spool equalities soft: the yo-yo then sinks
    by ~1 mm in the transition. With the yo-yo's own inverse mass / inertia (scaled by
    :data:`INVWEIGHT_SCALE`) the measured violations are ~1e-11 m (tests/test_twin_physics.py).
    """
    y = cfg.yoyo
    inv_m = INVWEIGHT_SCALE / y.m
    inv_j = INVWEIGHT_SCALE / (y.J + y.m * y.r ** 2)
    for name, val in (("length", inv_m), ("lever", inv_m), ("stretch", inv_m),
                      ("spin", inv_j), ("pivot", inv_j)):
        try:
            j = m.joint(name)
        except KeyError:
            continue
        m.dof_invweight0[m.jnt_dofadr[j.id]] = val
