r"""Energy of the yo-yo's wobble (spin-axis tilt and string twist) and where it comes from.

:class:`WobbleAudit` steps a :class:`~yoyo.twin.mujoco_plant.MujocoPlant` one timestep at a time and
splits the change of the wobble energy

.. math::

    E_w = \tfrac12 v_w^\mathsf{T} M_{ww}(q)\, v_w + \tfrac12 k_\alpha \alpha^2 + \tfrac12 k_\beta \beta^2,
    \qquad v_w = (\dot\alpha, \dot\beta)

(α the ``tilt`` joint, β the ``twist`` joint, :math:`M_{ww}` their block of the mass matrix,
k their joint stiffnesses) into the work of each generalised force on those two rows of the
equations of motion :math:`M \dot v + c(q, v) = \tau`:

.. math::

    \dot E_w = -v_w^\mathsf{T} M_{wo} \dot v_o
               - v_w^\mathsf{T} (c_w - g_w) + \tfrac12 v_w^\mathsf{T} \dot M_{ww} v_w
               - v_w^\mathsf{T} g_w
               + v_w^\mathsf{T} (\tau_\mathrm{damper} + \tau_\mathrm{applied} + \tau_\mathrm{constraint})_w

(inertial per other DOF o, velocity terms, gravity g, the forces; the springs' work is the
change of their potential). The inertial term of the ``spin`` row is
the reaction of the spin's acceleration on a tilted axle: with the spin axis tilted by α, the
spin angular momentum J θ̇ has a component J θ̇ sin α along the string, so spinning the yo-yo
up or down exchanges energy with the twist. A phase switch changes the state at one instant;
its jump of :math:`E_w` is booked apart (``switch``).

Per step the terms are evaluated at the step's start (MuJoCo's forward pass) with the mean of the
velocities before and after it, which makes the sum close the discrete energy change to O(dt)
(``residual``; tests/test_twin_wobble.py checks it shrinks with the timestep).
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["WobbleAudit", "DOF_GROUPS"]

#: the other degrees of freedom, grouped by the effect they belong to
DOF_GROUPS = {"hand_y": "hand", "swing": "swing", "swing_out": "swing", "length": "string",
              "stretch": "string", "pivot": "spin", "spin": "spin", "lever": "lever"}


class WobbleAudit:
    """Book-keeping of the wobble energy :math:`E_w` [J] of a plant (module docstring).

    Parameters
    ----------
    plant : MujocoPlant
        A plant built with the wobble and the twist (``plant.wobble_stiffness`` and
        ``plant.twist_stiffness`` > 0). The audit installs itself as its ``switch_hook``.

    Attributes
    ----------
    work : dict of str to float
        Work done on the wobble since the audit began [J], per source: ``inertial:<group>`` (the
        groups of :data:`DOF_GROUPS`), ``velocity``, ``gravity``, ``damping``, ``applied``,
        ``constraint``, ``switch`` (the jumps at phase switches).
    switches : list of (float, int, int, float)
        (time [s], phase before, phase after, jump of E_w [J]) of every phase switch.
    """

    def __init__(self, plant):
        m = plant.model
        names = [m.joint(int(m.dof_jntid[i])).name for i in range(m.nv)]
        if "tilt" not in names or "twist" not in names:
            raise ValueError("WobbleAudit: the plant has no wobble or no twist joint (plant.preset "
                             "must be full with plant.wobble_stiffness > 0 and plant.twist_stiffness > 0)")
        self.plant, self.model, self.data = plant, m, plant.data
        self._plant_step = plant.step            # (so that plant.step = audit.step works)
        self._w = np.array([names.index("tilt"), names.index("twist")])
        self._o = np.array([i for i in range(m.nv) if i not in self._w])
        self._o_group = [DOF_GROUPS.get(names[i], names[i]) for i in self._o]
        self._qw = np.array([m.jnt_qposadr[m.joint(n).id] for n in ("tilt", "twist")])
        self._k = np.array([m.jnt_stiffness[m.joint(n).id] for n in ("tilt", "twist")])
        self._damping = m.dof_damping[self._w].copy()
        self._M0 = np.zeros((m.nv, m.nv))
        self._M1 = np.zeros((m.nv, m.nv))
        self._grav = np.zeros(m.nv)
        self.work = {f"inertial:{g}": 0.0 for g in sorted(set(self._o_group))}
        self.work.update(velocity=0.0, gravity=0.0, damping=0.0, applied=0.0, constraint=0.0, switch=0.0)
        self.switches: list[tuple[float, int, int, float]] = []
        self.E_start = self.energy()
        self._e_switch = 0.0
        self._v_before_switch = self.data.qvel.copy()
        plant.switch_hook = self._on_switch

    def energy(self) -> float:
        """The wobble energy E_w of the current state [J] (positions forwarded)."""
        m, d = self.model, self.data
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fullM(m, d, self._M0)
        return self._energy(self._M0)

    def _energy(self, M: np.ndarray) -> float:
        w, d = self._w, self.data
        v = d.qvel[w]
        q = d.qpos[self._qw]
        return float(0.5 * v @ M[np.ix_(w, w)] @ v + 0.5 * self._k @ (q * q))

    def _on_switch(self, stage: str) -> None:
        if stage == "before":
            self._v_before_switch = self.data.qvel.copy()
            self._e_switch = self.energy()
            self._phase = int(self.plant.phase())
        else:
            jump = self.energy() - self._e_switch
            self.work["switch"] += jump
            self.switches.append((float(self.data.time), self._phase, int(self.plant.phase()), jump))

    @property
    def residual(self) -> float:
        """E_w now − E_w at the start − the booked work [J] (the quadrature's error)."""
        return self.energy() - self.E_start - sum(self.work.values())

    def step(self, n: int = 1) -> None:
        """Advance the plant ``n`` timesteps, one :meth:`MujocoPlant.step` each, booking the work.

        It can stand in for the plant's own ``step`` (``plant.step = audit.step``), e.g. in a
        closed loop: tools/wobble_audit.py."""
        m, d = self.model, self.data
        w, o = self._w, self._o
        M0, M1, work = self._M0, self._M1, self.work
        dt = m.opt.timestep
        for _ in range(n):
            mujoco.mj_forward(m, d)             # the forces of the step's start (as mj_step computes)
            mujoco.mj_fullM(m, d, M0)
            qvel = d.qvel.copy()
            d.qvel[:] = 0.0                     # gravity alone: the bias at zero velocity
            mujoco.mj_comVel(m, d)
            mujoco.mj_rne(m, d, 0, self._grav)
            d.qvel[:] = qvel
            mujoco.mj_comVel(m, d)
            bias = d.qfrc_bias[w].copy()
            applied = d.qfrc_applied[w].copy()
            constraint = d.qfrc_constraint[w].copy()
            Mwo = M0[np.ix_(w, o)].copy()
            Mww0 = M0[np.ix_(w, w)].copy()
            switched = len(self.switches)
            self._plant_step(1)
            # the velocities the step made (before a phase switch's remap, which is booked apart)
            v_end = self._v_before_switch if len(self.switches) > switched else d.qvel
            qacc_o = (v_end[o] - qvel[o]) / dt
            v1 = v_end[w].copy()
            vm = 0.5 * (qvel[w] + v1)
            mujoco.mj_fwdPosition(m, d)
            mujoco.mj_fullM(m, d, M1)
            per_dof = -(vm @ Mwo) * qacc_o * dt
            for g, x in zip(self._o_group, per_dof):
                work["inertial:" + g] += float(x)
            dM = M1[np.ix_(w, w)] - Mww0
            work["velocity"] += float(-vm @ (bias - self._grav[w]) * dt + 0.5 * v1 @ dM @ v1)
            work["gravity"] += float(-vm @ self._grav[w] * dt)
            # the damping is implicit in MuJoCo's integrators: -D v at the step's end
            work["damping"] += float(-vm @ (self._damping * v1) * dt)
            work["applied"] += float(vm @ applied * dt)
            work["constraint"] += float(vm @ constraint * dt)
