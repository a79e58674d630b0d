r"""The MuJoCo yo-yo plant: a thin Physics-like wrapper (in the spirit of dm_control).

:class:`MujocoPlant` builds the model from a config (:mod:`yoyo.twin.mjcf`), resets to the fully
wound rest state, steps, switches the spool's phase equalities at run time and reads the state
by name, in the analytic model's conventions (:mod:`yoyo.twin.base`). It satisfies the
:class:`~yoyo.twin.base.Plant` protocol.

In the chain θ = ψ + φ (spin hinge + pivot hinge). A phase switch sets ``eq_active`` and remaps
the chain's joint positions and velocities onto the new phase's constraint manifold with θ and
every other coordinate kept; θ̇ is scaled so that the spin kinetic energy ½(J + m|∂c/∂θ|²)θ̇²
is continuous (``plant.switch=spin``; the centre's velocity map has an O(l_w/2π) kink there), or
(``plant.switch=energy``) the chain's velocities are scaled and the string angle's set to keep
its momentum so that the total mechanical energy is continuous, as the analytic model's
``model.switch=smooth`` does.

Stepping is event driven: between events (phase boundaries, the bottom, θ̇ = 0) the plant
advances several steps per batch, and steps singly only when θ is within reach of an event
angle. The batches run compiled, MuJoCo's C ``mj_step`` called from numba
(:mod:`yoyo.twin.compiled_step`), and come back to Python only for the event logic;
:meth:`MujocoPlant.step_python` is the same loop in Python, its twin and fallback.

After every :meth:`MujocoPlant.step` the MuJoCo warning counters (``data.warning``) are compared
with their state before it, as dm_control's ``check_invalid_state()`` does; a new warning raises
:class:`~yoyo.twin.base.PlantError` naming it and, for a diverging degree of freedom, the effect
and its config keys (:mod:`yoyo.twin.diagnostics.stability`); so does a spin axis tilted beyond
:data:`TILT_LIMIT`. Building the first plant routes MuJoCo's warning
text into that error (``mujoco.set_mju_user_warning``) instead of stdout and ``MUJOCO_LOG.TXT``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np

from yoyo.config import Config
from yoyo.observer.analytic.compiled import entry_point
from yoyo.observer.analytic.dynamics import Phase, Spool
from yoyo.observer.analytic.events import EventRecorder
from yoyo.twin import compiled_step
from yoyo.twin.base import PlantError, Reading, servo_feedforward
from yoyo.twin.compiled_step import steps_clear_of_events
from yoyo.twin.mjcf import PHASE_EQUALITIES, build_model, spool_coefficients
from yoyo.twin.sensor import ForceSensor

__all__ = ["MujocoPlant", "PlantError", "TILT_LIMIT"]

_new_tuple = tuple.__new__

_WARNING_NAMES = {int(getattr(mujoco.mjtWarning, n)): n for n in dir(mujoco.mjtWarning)
                  if n.startswith("mjWARN_")}
_warning_text: list[str] = []
_handler_installed = False


def _keep_warning_text(msg: str) -> None:
    _warning_text.append(str(msg).strip())
    del _warning_text[:-5]


#: largest tilt of the spin axis the plant models [rad] (the string winds between the discs;
#: ``plant.initial_tilt`` has the same range): beyond it the wobble has left its valid range
TILT_LIMIT = 0.5


def spin_acceleration_bound(y) -> float:
    """The bound on |θ̈| [rad/s²] the plant batches its steps by: the free fall's
    θ̈ = m g R / (J + m R²) at its largest over the lever arms R in [r, r_s] (fully wound), and at
    least 100 rad/s² (TABLE II's yo-yo: 87; a heavy yo-yo with a light disc on a long string:
    ~210, past which a batch of steps could run over a phase switch)."""
    r_s = Spool.from_params(y).r_s
    R = min(max(math.sqrt(y.J / y.m), y.r), r_s)   # the maximiser (f is unimodal), clipped to [r, r_s]
    return max(100.0, y.m * y.g * R / (y.J + y.m * R * R))


def _route_warnings() -> None:
    global _handler_installed
    if not _handler_installed:
        mujoco.set_mju_user_warning(_keep_warning_text)
        _handler_installed = True


class MujocoPlant:
    """The MuJoCo yo-yo.

    Parameters
    ----------
    cfg : Config
        ``yoyo.*`` (physics), ``plant.*`` (effects, timestep), ``hand.*`` (servo), ``sensor.*``.
    hand_mode : {'fixed', 'force'}, optional
        Override ``cfg.hand.mode``: ``fixed`` clamps the hand at (x0, y0) (no hand joint);
        ``force`` puts it on a vertical slide of mass m_t with the holding servo.
    """

    name = "mujoco"

    def __init__(self, cfg: Config, hand_mode: str | None = None):
        _route_warnings()
        self.cfg = cfg
        self.model, self.enabled = build_model(cfg, hand_mode)
        self.spool = Spool.from_params(cfg.yoyo)
        self.data = mujoco.MjData(self.model)
        m = self.model
        y = cfg.yoyo
        sp = self.spool
        self.theta_b = sp.theta_b
        self._events = (sp.theta_b, sp.theta_bottom, sp.theta_left)   # the event angles [rad]
        self._step_c = 1.0 / spin_acceleration_bound(y)                # [s²/rad]
        self._k = y.l_w / (2.0 * math.pi)
        # spin-energy factor at the transition boundaries (R = r there): see module doc
        self._f_enter = math.sqrt((y.J + y.m * (y.r ** 2 + self._k ** 2)) / (y.J + y.m * y.r ** 2))
        jq = {m.joint(i).name: int(m.jnt_qposadr[i]) for i in range(m.njnt)}
        jv = {m.joint(i).name: int(m.jnt_dofadr[i]) for i in range(m.njnt)}
        self._qadr = jq
        self._q_spin, self._q_pivot = jq["spin"], jq["pivot"]
        self._q_len, self._q_lever = jq["length"], jq["lever"]
        self._v_spin, self._v_pivot = jv["spin"], jv["pivot"]
        self._v_len, self._v_lever = jv["length"], jv["lever"]
        self._v_twist = jv.get("twist")
        self._q_tilt = jq.get("tilt")
        self._q_hand = jq.get("hand_y") if self.enabled.hand_free else None
        self._hand_y0 = float(cfg.hand.y0)
        self._energy_switch = cfg.plant.switch == "energy"
        self._v_swing = np.array([jv[n] for n in ("swing", "swing_out") if n in jv], dtype=int)
        self._eq_ids = [[m.equality(n).id for n in names] for names in PHASE_EQUALITIES]
        self._u_fric = m.actuator("spin_friction").id
        self._u_servo = m.actuator("hand_servo").id if self.enabled.hand_free else None
        self._u_force = m.actuator("hand_force").id if self.enabled.hand_free else None
        self._ff = servo_feedforward(cfg)
        self._s_force = m.sensor_adr[m.sensor("string_force").id]
        self._site_top = m.site("string_top").id
        self._site_end = m.site("string_end").id
        self._site_centre = m.site("yoyo_centre").id
        self._body_yoyo = m.body("yoyo").id
        self._dt = m.opt.timestep
        self._twist_coupling = cfg.plant.twist_coupling if self.enabled.twist else 0.0
        self._e = y.e
        self._yoyo = y                       # the true yo-yo now (l changes with drift.string_rate)
        self._l_pending: float | None = None
        self._tendon_theta = m.tendon("theta").id
        self._coulomb0 = float(m.tendon_frictionloss[self._tendon_theta])
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        self._sensordata = self.data.sensordata
        self._eq_active = self.data.eq_active
        self._warning_number = self.data.warning.number      # a view: updated in place
        self._no_warning = bytes(self._warning_number.nbytes)
        self.hand_force_command = 0.0
        #: called with 'before' and 'after' around each phase switch's state remap (or None);
        #: :class:`yoyo.twin.diagnostics.energy_budget.WobbleAudit` books the remap's energy jump with it
        self.switch_hook = None
        self.sensor = ForceSensor(cfg)
        self._bind_kernel()
        self.reset()

    def _bind_kernel(self) -> None:
        """The compiled loop's buffers (MjData's addresses stay valid for its lifetime) and its
        compiled function for them (:func:`~yoyo.observer.analytic.compiled.entry_point`)."""
        self._ia, self._fa = compiled_step.kernel_buffers(self.model, self.data, (
            self._q_spin, self._q_pivot, self._v_spin, self._v_pivot, self._q_lever, self._u_fric,
            self._v_twist or 0, -1 if self._q_tilt is None else self._q_tilt))
        self._batches = None if not compiled_step.AVAILABLE else \
            entry_point(compiled_step.step_batches, self._ia, self._fa, 0, False)

    # -- state ----------------------------------------------------------------------------------

    def reset(self, theta: float = 0.0, theta_dot: float = 0.0) -> None:
        """At unwinding angle θ [rad] (default fully wound) with the string vertical, spinning
        at θ̇ [rad/s] (default at rest); the events, the sensor and the warnings start again."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._phase = -1
        # the config's yo-yo again, whatever a drift changed
        self.set_spin_friction(self.cfg.yoyo.e)
        self.set_coulomb_friction(self._coulomb0)
        self._l_pending = None
        if self._yoyo is not self.cfg.yoyo:
            self._use_spool(self.cfg.yoyo)
        self._set_theta(theta, theta_dot)
        if self.enabled.wobble and self.cfg.plant.preset == "full":
            d.qpos[self._qadr["tilt"]] = self.cfg.plant.initial_tilt
        if self.enabled.hand_free:
            d.ctrl[self._u_servo] = self.cfg.hand.y0 - self.cfg.hand.y0   # joint is relative to y0
        self.set_hand_force(0.0)
        self._update_friction()
        mujoco.mj_forward(m, d)
        self.sensor.reset()
        self.events = EventRecorder()

    def _set_theta(self, theta: float, theta_dot: float) -> None:
        """Put the chain on the constraint manifold of θ's phase with θ̇ (other joints kept)."""
        q, v = self._qpos, self._qvel
        tb = self.theta_b
        ph = self.spool.phase(theta)
        L, rho, dL, drho, _ = self.spool.length_radius(theta, ph)
        dL, drho = dL * theta_dot, drho * theta_dot
        if ph == Phase.RIGHT:
            psi, phi, dpsi, dphi = theta, 0.0, theta_dot, 0.0
        elif ph == Phase.TRANSITION:
            psi, phi, dpsi, dphi = tb, theta - tb, 0.0, theta_dot
        else:
            psi, phi, dpsi, dphi = theta - math.pi, math.pi, theta_dot, 0.0
        q[self._q_spin], q[self._q_pivot], q[self._q_len], q[self._q_lever] = psi, phi, L, rho
        v[self._v_spin], v[self._v_pivot], v[self._v_len], v[self._v_lever] = dpsi, dphi, dL, drho
        if ph != self._phase:
            ea = self._eq_active
            for p, ids in enumerate(self._eq_ids):
                for i in ids:
                    ea[i] = p == ph
            self._phase = ph

    def _mechanical_energy(self) -> tuple[float, float]:
        """(potential, kinetic) energy of the current qpos, qvel [J] (recomputed, not the
        value of the last step's forward pass)."""
        m, d = self.model, self.data
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_energyPos(m, d)
        mujoco.mj_energyVel(m, d)
        return float(d.energy[0]), float(d.energy[1])

    def _momenta(self) -> np.ndarray:
        """Generalised momenta M(q) v of the current state (positions forwarded)."""
        m, d = self.model, self.data
        mujoco.mj_fwdPosition(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        return M @ d.qvel, M

    def _match_energy(self, before: tuple[float, float], p_before: np.ndarray) -> None:
        """After a phase switch: keep the string angle's momentum and the total mechanical
        energy, as the analytic model's ``model.switch=smooth`` does (its other DOF, the hand,
        and the plant's extra effects keep their velocities).

        The remap (module doc) puts the chain on the new phase's manifold with θ̇ scaled by the
        1-DOF factor; the chain's velocities are then scaled by s and the swing velocities
        chosen so that their momenta (M v)_o are what they were before the switch,
        v_o(s) = M_oo⁻¹ (p_o − s M_oc c). The kinetic energy is quadratic in s; s solves
        KE(s) = E_before − PE_after (the root nearest 1). Without this the switch out of the
        transition gained up to ~1e-4 J with the string swinging or the yo-yo wobbling."""
        m, d = self.model, self.data
        _, M = self._momenta()
        mujoco.mj_energyPos(m, d)
        target = before[0] + before[1] - float(d.energy[0])
        chain = np.array([self._v_spin, self._v_pivot, self._v_len, self._v_lever])
        other = self._v_swing                  # the string angle(s): their momenta are kept
        v = d.qvel
        c = v[chain].copy()
        if other.size:
            Moo = M[np.ix_(other, other)]
            Moc_c = M[np.ix_(other, chain)] @ c
            p_o = p_before[other]
            try:
                a0 = np.linalg.solve(Moo, p_o)
                a1 = np.linalg.solve(Moo, Moc_c)
            except np.linalg.LinAlgError:
                a0, a1 = v[other].copy(), np.zeros(other.size)

        def velocities(s: float) -> np.ndarray:
            out = v.copy()
            out[chain] = s * c
            if other.size:
                out[other] = a0 - s * a1
            return out

        ke = [0.5 * float(u @ M @ u) for u in (velocities(0.0), velocities(1.0), velocities(-1.0))]
        qa, qb, qc = 0.5 * (ke[1] + ke[2]) - ke[0], 0.5 * (ke[1] - ke[2]), ke[0] - target
        disc = qb * qb - 4.0 * qa * qc
        scale = 1.0
        if qa > 0.0 and disc >= 0.0:
            roots = ((-qb + math.sqrt(disc)) / (2 * qa), (-qb - math.sqrt(disc)) / (2 * qa))
            scale = min(roots, key=lambda r: abs(r - 1.0))
            if not 0.0 < scale < 2.0:          # no same-direction solution: keep the 1-DOF factor
                scale = 1.0
        v[:] = velocities(scale)
        mujoco.mj_energyVel(m, d)                # data.energy: this state's, not a scratch value

    def _update_friction(self) -> None:
        self._ctrl[self._u_fric] = self._qpos[self._q_lever]       # R(θ): the lever arm
        if self._twist_coupling:
            thd = self._qvel[self._v_spin] + self._qvel[self._v_pivot]
            self.data.qfrc_applied[self._v_twist] = (self._twist_coupling * self._e
                                                     * self._qpos[self._q_lever] * thd)

    # -- inputs ---------------------------------------------------------------------------------

    def set_hand_force(self, force: float) -> None:
        """The controller's vertical pull on the hand beyond the holding servo [N] (force mode)."""
        self.hand_force_command = float(force)
        if self._u_force is not None:
            self._ctrl[self._u_force] = self._ff + self.hand_force_command

    def set_hand_feedforward(self, weight: float) -> None:
        """The static weight the holding servo carries [N] (the robot's belief)."""
        self._ff = float(weight)
        self.set_hand_force(self.hand_force_command)

    # -- the yo-yo changing in place (yoyo.control.drift) -------------------------------------------

    def params(self) -> dict[str, float]:
        """The true yo-yo's parameters that a drift can change, now (ground truth): the spin
        friction ``e`` [N s/rad], ``coulomb_friction`` [N m] and the string length ``l`` [m]."""
        return {"e": self._e, "coulomb_friction": float(self.model.tendon_frictionloss[self._tendon_theta]),
                "l": float(self._yoyo.l)}

    def set_spin_friction(self, e: float) -> None:
        """The spin friction e [N s/rad] from now (the friction actuator's velocity gain)."""
        self._e = float(e)
        self.model.actuator_gainprm[self._u_fric, 2] = -self._e
        self._sync_kernel()

    def set_coulomb_friction(self, torque: float) -> None:
        """The axle's Coulomb friction [N m] from now (the θ tendon's ``frictionloss``)."""
        self.model.tendon_frictionloss[self._tendon_theta] = float(torque)

    def set_string_length(self, l: float) -> None:
        """The string's length [m], from the next apex outside the transition on.

        The extra length goes to the unwound string: the wound string and the lever arm stay
        (θ − θ_b is kept), the unwound length grows by Δl, and the yo-yo, at rest in θ there,
        is set Δl lower with its velocities kept. The spool's equalities, its event angles and
        the step bound follow the new l. Since the spool's lever arm and every event angle
        depend on θ − θ_b only, the spin dynamics between bottoms do not change with l: what
        changes is where the yo-yo hangs (and the fully wound end it never reaches in play).
        """
        self._l_pending = float(l)

    def _use_spool(self, y) -> None:
        """Write the spool of the yo-yo ``y`` into the model (equalities) and the event angles."""
        m = self.model
        for name, c in spool_coefficients(y).items():
            m.eq_data[m.equality(name).id, :5] = c
        sp = Spool.from_params(y)
        self.spool, self.theta_b = sp, sp.theta_b
        self._events = (sp.theta_b, sp.theta_bottom, sp.theta_left)
        self._step_c = 1.0 / spin_acceleration_bound(y)
        self._yoyo = y
        self._sync_kernel()

    def _sync_kernel(self) -> None:
        """The compiled loop's parameters: the event angles, the step bound, the twist coupling."""
        twist = self._twist_coupling * self._e if self._twist_coupling else 0.0
        self._fa[:compiled_step.F_OUT] = (self._dt, self._step_c, *self._events, twist, TILT_LIMIT)

    def _apply_string_length(self) -> None:
        th, thd, tb = self.theta(), self.theta_dot(), self.theta_b
        self._use_spool(replace(self._yoyo, l=self._l_pending))
        self._l_pending = None
        self._set_theta(th + (self.theta_b - tb), thd)

    # -- stepping -------------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.data.time

    @property
    def timestep(self) -> float:
        return self._dt

    def step(self, n: int = 1) -> None:
        """Advance ``n`` timesteps, switching phases and recording bottoms and apexes.

        The batches of steps clear of events run compiled (:mod:`yoyo.twin.compiled_step`); the
        event logic after a batch that needs it is :meth:`_after_batch`, in Python. The same
        operations as :meth:`step_python`, in the same order."""
        if not compiled_step.AVAILABLE:
            return self.step_python(n)
        ia, fa, batches = self._ia, self._fa, self._batches
        t_start = self.data.time
        remaining = n
        while True:
            remaining = batches(ia, fa, remaining, self._phase == 1)
            if remaining < 0:
                break
            o = fa.tolist()[compiled_step.F_OUT:]
            self._after_batch(o[0], o[1], o[2], o[3], int(o[4]))
        if remaining != compiled_step.DONE:
            self._check(t_start, n)

    def _after_batch(self, th0: float, th1: float, thd0: float, thd1: float, k: int) -> None:
        """After ``k`` steps from (θ0, θ̇0) to (θ1, θ̇1): the transition's tension, the bottom and
        phase switches crossed, an apex."""
        if self._phase == 1:
            self.events.transition_tension(self._sensordata.item(self._s_force + 2))
        ev = self._events
        lo, hi = (th0, th1) if th0 < th1 else (th1, th0)
        if lo < ev[2] and hi >= ev[0]:      # near or in the transition: check each event angle
            self._events_between(th0, th1, thd0, thd1, k)
        if (thd0 > 0.0) != (thd1 > 0.0) and thd0 != 0.0:
            s = thd0 / (thd0 - thd1)
            self._apex(self.data.time - k * self._dt * (1.0 - s))

    def _check(self, t_start: float, n: int) -> None:
        """A new MuJoCo warning or a spin axis tilted over raises :class:`PlantError`."""
        w = self._warning_number
        if w.tobytes() != self._no_warning:      # ~4x cheaper than w.any() per call
            self._raise_warning(w, t_start, n)
        q_tilt = self._q_tilt
        if q_tilt is not None and not -TILT_LIMIT <= self._qpos.item(q_tilt) <= TILT_LIMIT:
            from yoyo.twin.diagnostics.stability import describe_invalid_tilt

            raise PlantError(describe_invalid_tilt(self._qpos.item(q_tilt), TILT_LIMIT, self.data.time,
                                                   self._dt))

    def step_python(self, n: int = 1) -> None:
        """:meth:`step` in Python with the binding's ``mj_step``: the compiled loop's twin."""
        m, d = self.model, self.data
        q, v = self._qpos, self._qvel
        qs, qp, vs, vp = self._q_spin, self._q_pivot, self._v_spin, self._v_pivot
        dt, ctrl, u_fric, q_lever = self._dt, self._ctrl, self._u_fric, self._q_lever
        twist = self._twist_coupling * self._e if self._twist_coupling else 0.0
        qfrc = self.data.qfrc_applied
        t_start = d.time
        remaining = n
        while remaining > 0:
            ev = self._events                    # a string length change at an apex moves them
            th0 = q.item(qs) + q.item(qp)
            thd0 = v.item(vs) + v.item(vp)
            k = steps_clear_of_events(th0, thd0, ev[0], ev[1], ev[2], remaining, dt, self._step_c)
            lever = q.item(q_lever)
            ctrl[u_fric] = lever                 # spin friction -e R(θ) θ̇: ctrl = R
            if twist:
                qfrc[self._v_twist] = twist * lever * thd0
            mujoco.mj_step(m, d, k)
            remaining -= k
            self._after_batch(th0, q.item(qs) + q.item(qp), thd0, v.item(vs) + v.item(vp), k)
        self._check(t_start, n)

    def _events_between(self, th0, th1, thd0, thd1, k) -> None:
        """The bottom and phase switches crossed by the last ``k`` steps (θ0 -> θ1)."""
        d = self.data
        ev = self._events
        t1 = d.time
        dt = self._dt * k
        if (th0 < ev[1]) != (th1 < ev[1]):
            s = (ev[1] - th0) / (th1 - th0)
            self.events.bottom(t1 - dt * (1.0 - s), thd0 + s * (thd1 - thd0), self.tension())
        ph = self.spool.phase(th1)
        if ph != self._phase:
            before = self._phase
            if self.switch_hook is not None:
                self.switch_hook("before")
            f = self._f_enter if ph == Phase.TRANSITION else 1.0 / self._f_enter
            if self._energy_switch:
                e_before = self._mechanical_energy()
                p_before, _ = self._momenta()
                self._set_theta(th1, thd1 * f)
                self._match_energy(e_before, p_before)
            else:
                self._set_theta(th1, thd1 * f)
            if self.switch_hook is not None:
                self.switch_hook("after")
            edge = ev[0] if Phase.RIGHT in (before, ph) else ev[2]
            ts = t1 - dt * (1.0 - (edge - th0) / (th1 - th0))
            self.events.switch(ts, before, ph, float(d.site_xpos[self._site_centre, 2]))

    def _apex(self, t: float) -> None:
        y = float(self.data.site_xpos[self._site_centre, 2])
        self.events.apex(t, y, self.theta(), self._phase)
        if self._l_pending is not None and self._phase != Phase.TRANSITION:
            self._apply_string_length()

    def _raise_warning(self, w, t_start: float, n: int) -> None:
        # (MuJoCo resets mjData after a diverging step, so data.time is no longer the time)
        names = [_WARNING_NAMES.get(i, str(i)) for i in np.flatnonzero(w)]
        text = _warning_text[-1] if _warning_text else ""
        from yoyo.twin.diagnostics.stability import describe_instability

        effect = describe_instability(self.model, self.data, self._dt)
        raise PlantError(f"MuJoCo warning {', '.join(names)} in t = {t_start:.6f}.."
                         f"{t_start + n * self._dt:.6f} s: "
                         + (f"{effect} ({text})" if effect else text))

    # -- read accessors (analytic model conventions, SI units) ---------------------------------

    def theta(self) -> float:
        """Unwinding (spin) angle θ relative to the string [rad]."""
        return float(self._qpos[self._q_spin] + self._qpos[self._q_pivot])

    def theta_dot(self) -> float:
        """Spin rate θ̇ [rad/s]."""
        return float(self._qvel[self._v_spin] + self._qvel[self._v_pivot])

    def phase(self) -> Phase:
        """The phase whose equalities are active."""
        return self._phase

    def unwound_length(self) -> float:
        """Unwound string length L(θ) [m] (without the elastic stretch)."""
        return float(self._qpos[self._q_len])

    def tension(self) -> float:
        """True string tension at the hand [N]: the force sensor's component along the string.

        (The force the hand exerts on the string, pointing from the yo-yo to the hand; negative
        would mean the string pushes, which a tension-only string cannot.)"""
        return float(self._sensordata[self._s_force + 2])

    def hand_position(self) -> float:
        """Hand height y_t [m]."""
        if self._q_hand is not None:
            return self._hand_y0 + self._qpos.item(self._q_hand)
        return self._hand_y0

    def centre(self) -> np.ndarray:
        """Yo-yo centre (on the spin axis) in the world, (x, y_side, z_up) [m]."""
        return self.data.site_xpos[self._site_centre].copy()

    def disc_quat(self) -> np.ndarray:
        """Orientation of the yo-yo body (w, x, y, z)."""
        return self.data.xquat[self._body_yoyo].copy()

    def string_points(self) -> tuple[np.ndarray, np.ndarray]:
        """(hand end, point where the string leaves the axle) in the world [m], for rendering."""
        return (self.data.site_xpos[self._site_top].copy(), self.data.site_xpos[self._site_end].copy())

    def joint(self, name: str) -> float:
        """Position of a named joint (0 if the effect is switched off)."""
        a = self._qadr.get(name)
        return 0.0 if a is None else float(self._qpos[a])

    def twist_angle(self) -> float:
        """String twist about its axis [rad]."""
        return self.joint("twist")

    def tilt_angle(self) -> float:
        """Tilt of the spin axis (wobble) [rad]."""
        return self.joint("tilt")

    def stretch(self) -> float:
        """Elastic stretch of the string [m] (negative: slack)."""
        return self.joint("stretch")

    def swing_angle(self) -> float:
        """String angle θ_s [rad]."""
        return self.joint("swing")

    def contact_count(self) -> int:
        """Active contacts (discs against the hand pad)."""
        return int(self.data.ncon)

    def energy(self) -> float:
        """Total mechanical energy from MuJoCo's ``<flag energy>`` (potential + kinetic) [J]."""
        return float(self.data.energy[0] + self.data.energy[1])

    def read(self) -> Reading:
        """The robot's view: the force sensor's output [N] and the hand encoder [m]."""
        t = self.data.time
        # tuple.__new__: the NamedTuple's own __new__ is a Python function, 3x the cost per tick
        return _new_tuple(Reading, (t, self.sensor.update(t, self._sensordata.item(self._s_force + 2)),
                                    self.hand_position()))

    def effects(self) -> dict[str, float]:
        """The effects the analytic model lacks, now (0 where an effect is switched off)."""
        return {"twist_angle": self.joint("twist"), "tilt_angle": self.joint("tilt"),
                "stretch": self.joint("stretch"), "swing_angle": self.joint("swing"),
                "contact_count": float(self.data.ncon)}
