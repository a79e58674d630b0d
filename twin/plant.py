r"""The MuJoCo yo-yo plant: a thin Physics-like wrapper (in the spirit of dm_control).

:class:`Plant` builds the model from a config (:mod:`yoyo.twin.model`), resets to the fully
wound rest state, steps, switches the spool's phase equalities at run time and reads the state
by name, in the analytic model's conventions (:mod:`yoyo.observer.model`): θ is the unwinding
(spin) angle relative to the string, θ_b the fully unwound angle; phase 0 right (θ < θ_b),
1 transition (θ_b <= θ < θ_b + π), 2 left; the bottom is θ = θ_b + π/2.

In the chain θ = ψ + φ (spin hinge + pivot hinge). A phase switch sets ``eq_active`` and remaps
the chain's joint positions and velocities onto the new phase's constraint manifold with θ and
every other coordinate kept; θ̇ is scaled so that the spin kinetic energy
½(J + m|∂c/∂θ|²)θ̇² is continuous (the centre's velocity map has an O(l_w/2π) kink there; this
is the analytic model's ``model.switch=smooth`` for the 1-DOF case).

Stepping is event driven: between events (phase boundaries, the bottom, θ̇ = 0) the plant
advances several steps per call of ``mj_step(m, d, nstep)``, and steps singly only when θ is
within reach of an event angle, so the per-step Python cost stays small.

MuJoCo warnings (``data.warning``) raise :class:`PlantError` naming the warning and, for a
diverging degree of freedom, the effect and its config keys (:mod:`yoyo.twin.stability`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from yoyo.config import Config
from yoyo.twin.model import PHASE_EQUALITIES, build_model

__all__ = ["Plant", "PlantError", "Sensor", "TILT_LIMIT"]

_WARNING_NAMES = {int(getattr(mujoco.mjtWarning, n)): n for n in dir(mujoco.mjtWarning)
                  if n.startswith("mjWARN_")}
_last_warning_text: list[str] = []


def _warning_handler(msg: str) -> None:
    """Keep MuJoCo's warning text (instead of printing it) for :class:`PlantError`."""
    _last_warning_text.append(str(msg).strip())
    del _last_warning_text[:-5]


mujoco.set_mju_user_warning(_warning_handler)


#: largest tilt of the spin axis the plant models [rad] (the string winds between the discs;
#: ``plant.initial_tilt`` has the same range): beyond it the wobble has left its valid range
TILT_LIMIT = 0.5


class PlantError(RuntimeError):
    """The plant is no longer trustworthy: MuJoCo raised a warning while stepping it (the
    message names the warning and, for a diverging DOF, the effect out of its stable range)."""


class SignalPath:
    """The deterministic part of the force sensor: sampling at ``sensor.rate`` (zero-order hold),
    a first-order low-pass (``sensor.lowpass`` Hz; 0: off) and a transport delay
    (``sensor.delay`` s; the output is 0 until the delay has filled). The robot knows this part,
    so the closed loop also runs its predicted tension through one (``tools/closed_loop.py``).
    """

    def __init__(self, sensor_cfg):
        self.period = 1.0 / sensor_cfg.rate
        self.lowpass = sensor_cfg.lowpass
        self.delay_samples = int(round(sensor_cfg.delay * sensor_cfg.rate))
        self._a = 1.0 - math.exp(-2.0 * math.pi * self.lowpass * self.period) if self.lowpass else 1.0
        self.reset()

    def reset(self) -> None:
        self._next = 0.0
        self._buffer: list[float] = []
        self._filtered: float | None = None
        self.output = 0.0

    def due(self, t: float) -> bool:
        """Whether a sample is due at time t (and, if so, schedule the next one)."""
        if t + 1e-12 < self._next:
            return False
        self._next = (math.floor(t / self.period + 1e-9) + 1) * self.period
        return True

    def push(self, raw: float) -> float:
        """Take one sample: low-pass, delay; returns (and holds) the output."""
        if self.lowpass > 0.0:
            if self._filtered is None:
                self._filtered = raw
            self._filtered += self._a * (raw - self._filtered)
            raw = self._filtered
        if self.delay_samples:
            buf = self._buffer
            buf.append(raw)
            if len(buf) > self.delay_samples + 1:
                del buf[0]
            raw = buf[0] if len(buf) > self.delay_samples else 0.0
        self.output = raw
        return raw

    def update(self, t: float, value: float) -> float:
        """Sample ``value`` if a sample is due at t; return the held output."""
        if self.due(t):
            self.push(value)
        return self.output


class Sensor:
    """The force sensor at the hand: a real MuJoCo force sensor plus the ``sensor.*`` knobs.

    The true string tension (component of the sensor's force along the string) goes through the
    :class:`SignalPath` (sampling at ``rate`` Hz with zero-order hold, ``delay`` s, first-order
    low-pass at ``lowpass`` Hz), then gets a bias of ``bias`` N and white noise of standard
    deviation ``noise`` N from a seeded :class:`numpy.random.Generator`.
    """

    def __init__(self, plant: Plant, cfg: Config, seed: int | None = None):
        s = cfg.sensor
        self.plant = plant
        self.path = SignalPath(s)
        self.period = self.path.period
        self.noise = s.noise
        self.bias = s.bias
        self._seed = s.seed if s.seed is not None else (cfg.run.seed if seed is None else seed)
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self._seed)
        self._noise_block: list[float] = []      # drawn 4096 at a time (same numbers, less overhead)
        self._noise_i = 0
        self.path.reset()
        self._value = 0.0
        self.t_sample = -math.inf

    def update(self) -> float:
        """Take a sample if one is due at the plant's current time; return the held output [N]."""
        t = self.plant.time
        if not self.path.due(t):
            return self._value
        delayed = self.path.push(self.plant.tension())
        if self.noise > 0.0:
            if self._noise_i >= len(self._noise_block):
                self._noise_block = self.rng.normal(0.0, self.noise, 4096).tolist()
                self._noise_i = 0
            noise = self._noise_block[self._noise_i]
            self._noise_i += 1
        else:
            noise = 0.0
        self._value = delayed + self.bias + noise
        self.t_sample = t
        return self._value

    @property
    def value(self) -> float:
        """The last output sample [N]."""
        return self._value


class Plant:
    """The MuJoCo yo-yo.

    Parameters
    ----------
    cfg : Config
        ``yoyo.*`` (physics), ``plant.*`` (effects, timestep), ``hand.*`` (servo), ``sensor.*``.
    hand_mode : {'fixed', 'force'}, optional
        Override ``cfg.hand.mode``: ``fixed`` clamps the hand at (x0, y0) (no hand joint);
        ``force`` puts it on a vertical slide of mass m_t with the holding servo.
    """

    def __init__(self, cfg: Config, hand_mode: str | None = None):
        self.cfg = cfg
        self.model, self.effects = build_model(cfg, hand_mode)
        self.data = mujoco.MjData(self.model)
        m = self.model
        y = cfg.yoyo
        self.theta_b = y.theta_b
        self._events = (y.theta_b, y.theta_b + 0.5 * math.pi, y.theta_b + math.pi)
        self._k = y.l_w / (2.0 * math.pi)
        # spin-energy factor at the transition boundaries (R = r there): see module doc
        self._f_enter = math.sqrt((y.J + y.m * (y.r ** 2 + self._k ** 2)) / (y.J + y.m * y.r ** 2))
        jq = {m.joint(i).name: int(m.jnt_qposadr[i]) for i in range(m.njnt)}
        jv = {m.joint(i).name: int(m.jnt_dofadr[i]) for i in range(m.njnt)}
        self._qadr, self._vadr = jq, jv
        self._q_spin, self._q_pivot = jq["spin"], jq["pivot"]
        self._q_len, self._q_lever = jq["length"], jq["lever"]
        self._v_spin, self._v_pivot = jv["spin"], jv["pivot"]
        self._v_len, self._v_lever = jv["length"], jv["lever"]
        self._v_twist = jv.get("twist")
        self._q_tilt = jq.get("tilt")
        self._v_swing = np.array([jv[n] for n in ("swing", "swing_out") if n in jv], dtype=int)
        self._eq_ids = [[m.equality(n).id for n in names] for names in PHASE_EQUALITIES]
        self._u_fric = m.actuator("spin_friction").id
        self._u_servo = m.actuator("hand_servo").id if self.effects.hand_free else None
        self._u_force = m.actuator("hand_force").id if self.effects.hand_free else None
        self._ff = (y.m + y.m_t) * y.g if cfg.hand.feedforward else 0.0
        self._s_force = m.sensor_adr[m.sensor("string_force").id]
        self._s_len = m.sensor_adr[m.sensor("string_length").id]
        self._site_top = m.site("string_top").id
        self._site_end = m.site("string_end").id
        self._site_centre = m.site("yoyo_centre").id
        self._body_yoyo = m.body("yoyo").id
        self._dt = m.opt.timestep
        self._twist_coupling = cfg.plant.twist_coupling if self.effects.twist else 0.0
        self._e = y.e
        self._qpos, self._qvel, self._ctrl = self.data.qpos, self.data.qvel, self.data.ctrl
        self._sensordata = self.data.sensordata
        self._eq_active = self.data.eq_active
        self._warning_number = self.data.warning.number      # a view: updated in place
        self._no_warning = bytes(self._warning_number.nbytes)
        self.hand_force_command = 0.0
        self.sensor = Sensor(self, cfg)
        self.reset()

    @classmethod
    def from_config(cls, cfg: Config, hand_mode: str | None = None) -> Plant:
        """Build the plant for ``cfg`` (see the class parameters)."""
        return cls(cfg, hand_mode)

    # -- state ----------------------------------------------------------------------------------

    def reset(self, theta_dot: float = 0.0, theta: float = 0.0) -> None:
        """Fully wound (θ = 0) at rest with the string vertical (optionally spinning at θ̇)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._phase = -1
        self._set_theta(theta, theta_dot)
        if self.effects.wobble and self.cfg.plant.preset == "full":
            d.qpos[self._qadr["tilt"]] = self.cfg.plant.initial_tilt
        if self.effects.hand_free:
            d.ctrl[self._u_servo] = self.cfg.hand.y0 - self.cfg.hand.y0   # joint is relative to y0
        self.set_hand_force(0.0)
        self._update_friction()
        mujoco.mj_forward(m, d)
        self.sensor.reset()
        self._bottoms: list[dict] = []
        self._apexes: list[dict] = []
        self._switches: list[dict] = []
        self._peak = -math.inf
        self._y_exit: float | None = None
        self._warned = 0

    def _set_theta(self, theta: float, theta_dot: float) -> None:
        """Put the chain on the constraint manifold of θ's phase with θ̇ (other joints kept)."""
        q, v = self._qpos, self._qvel
        tb, k = self.theta_b, self._k
        y = self.cfg.yoyo
        ph = 0 if theta < tb else (1 if theta < tb + math.pi else 2)
        if ph == 0:
            psi, phi = theta, 0.0
            L, rho = y.r_s * theta - 0.5 * k * theta * theta, y.r_s - k * theta
            dpsi, dphi, dL, drho = theta_dot, 0.0, rho * theta_dot, -k * theta_dot
        elif ph == 1:
            psi, phi, L, rho = tb, theta - tb, y.l, y.r
            dpsi, dphi, dL, drho = 0.0, theta_dot, 0.0, 0.0
        else:
            tl = theta - tb - math.pi
            psi, phi = theta - math.pi, math.pi
            rho = y.r + k * tl
            L = y.l - (y.r * tl + 0.5 * k * tl * tl)
            dpsi, dphi, dL, drho = theta_dot, 0.0, -rho * theta_dot, k * theta_dot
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

    # -- stepping -------------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.data.time

    @property
    def timestep(self) -> float:
        return self._dt

    def step(self, n: int = 1) -> None:
        """Advance ``n`` timesteps, switching phases and recording bottoms and apexes."""
        m, d = self.model, self.data
        q, v = self._qpos, self._qvel
        qs, qp, vs, vp = self._q_spin, self._q_pivot, self._v_spin, self._v_pivot
        dt = self._dt
        ev = self._events
        ctrl, u_fric, q_lever = self._ctrl, self._u_fric, self._q_lever
        twist = self._twist_coupling * self._e if self._twist_coupling else 0.0
        qfrc = self.data.qfrc_applied
        v_twist = self._v_twist if twist else 0
        t_start = d.time
        remaining = n
        while remaining > 0:
            th0 = q.item(qs) + q.item(qp)          # .item(): Python floats, cheaper arithmetic
            thd0 = v.item(vs) + v.item(vp)
            # steps that cannot reach an event angle (half the distance at the current rate,
            # and the distance reachable from rest at 100 rad/s^2, which bounds θ̈ here)
            e0, e1, e2 = ev
            if thd0 >= 0.0:
                dist = e0 - th0 if th0 < e0 else (e1 - th0 if th0 < e1 else (e2 - th0 if th0 < e2 else -1.0))
            else:
                dist = th0 - e2 if th0 > e2 else (th0 - e1 if th0 > e1 else (th0 - e0 if th0 > e0 else -1.0))
            if dist < 0.0:
                # no event ahead, but θ̇ may reverse (an apex) and bring one back: the time to
                # stop at 100 rad/s^2 plus the time to come back to the nearest event angle
                back = min(abs(th0 - e0), abs(th0 - e1), abs(th0 - e2))
                k = int((abs(thd0) * 0.01 + math.sqrt(back * 0.01)) / dt)
                k = 1 if k < 1 else (remaining if k > remaining else k)
            else:
                a = 0.5 * dist / (abs(thd0) * dt + 1e-300)
                b = math.sqrt(dist * 0.01) / dt
                k = int(a if a < b else b)
                k = 1 if k < 1 else (remaining if k > remaining else k)
            lever = q.item(q_lever)
            ctrl[u_fric] = lever                 # spin friction -e R(θ) θ̇: ctrl = R
            if twist:
                qfrc[v_twist] = twist * lever * thd0
            mujoco.mj_step(m, d, k)
            remaining -= k
            th1 = q.item(qs) + q.item(qp)
            thd1 = v.item(vs) + v.item(vp)
            if self._phase == 1:
                ten = self.tension()
                if ten > self._peak:
                    self._peak = ten
            lo, hi = (th0, th1) if th0 < th1 else (th1, th0)
            if lo < ev[2] and hi >= ev[0]:      # near or in the transition: check each event angle
                self._events_between(th0, th1, thd0, thd1, k)
            if (thd0 > 0.0) != (thd1 > 0.0) and thd0 != 0.0:
                s = thd0 / (thd0 - thd1)
                t = d.time - k * dt * (1.0 - s)
                self._apex(t)
        w = self._warning_number
        if w.tobytes() != self._no_warning:      # ~4x cheaper than w.any() per call
            self._raise_warning(w, t_start, n)
        if self._q_tilt is not None and abs(q.item(self._q_tilt)) > TILT_LIMIT:
            from yoyo.twin.stability import describe_invalid_tilt

            raise PlantError(describe_invalid_tilt(q.item(self._q_tilt), TILT_LIMIT, d.time, dt))

    def _events_between(self, th0, th1, thd0, thd1, k) -> None:
        d = self.data
        ev = self._events
        t1 = d.time
        dt = self._dt * k
        up = th1 > th0
        # bottom
        if (th0 < ev[1]) != (th1 < ev[1]):
            s = (ev[1] - th0) / (th1 - th0)
            self._pending_bottom = {"t": t1 - dt * (1.0 - s), "theta_dot": thd0 + s * (thd1 - thd0),
                                    "tension": self.tension()}
        # phase boundaries
        ph = 0 if th1 < ev[0] else (1 if th1 < ev[2] else 2)
        if ph != self._phase:
            before = self._phase
            f = self._f_enter if ph == 1 else 1.0 / self._f_enter
            e_before = self._mechanical_energy()
            p_before, _ = self._momenta()
            self._set_theta(th1, thd1 * f)
            self._match_energy(e_before, p_before)
            ts = t1 - dt * (1.0 - ((ev[0] if (before == 0 or ph == 0) else ev[2]) - th0) / (th1 - th0))
            self._switches.append({"t": ts, "from": before, "to": ph})
            if before == 1:
                pending = getattr(self, "_pending_bottom", None)
                if pending is not None:
                    pending["peak_tension"] = max(self._peak, pending["tension"])
                    self._bottoms.append(pending)
                    self._pending_bottom = None
                self._y_exit = float(d.site_xpos[self._site_centre, 2])
            if ph == 1:
                self._peak = -math.inf
            del up

    def _apex(self, t: float) -> None:
        y = float(self.data.site_xpos[self._site_centre, 2])
        climb = y - self._y_exit if self._y_exit is not None else None
        side = ("right", "transition", "left")[self._phase]
        self._apexes.append({"t": t, "y": y, "climb": climb, "theta": self.theta(), "side": side})

    def _raise_warning(self, w, t_start: float, n: int) -> None:
        # (MuJoCo resets mjData after a diverging step, so data.time is no longer the time)
        names = [_WARNING_NAMES.get(i, str(i)) for i in np.flatnonzero(w)]
        text = _last_warning_text[-1] if _last_warning_text else ""
        from yoyo.twin.stability import describe_instability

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

    def phase(self) -> int:
        """0 right, 1 transition, 2 left."""
        return self._phase

    def unwound_length(self) -> float:
        """Unwound string length L(θ) [m] (without the elastic stretch)."""
        return float(self._qpos[self._q_len])

    def lever_arm(self) -> float:
        """Lever arm R(θ) [m]."""
        return float(self._qpos[self._q_lever])

    def string_length(self) -> float:
        """Length of the string tendon, hand to where it leaves the axle [m] (tendon sensor)."""
        return float(self._sensordata[self._s_len])

    def tension(self) -> float:
        """True string tension at the hand [N]: the force sensor's component along the string.

        (The force the hand exerts on the string, pointing from the yo-yo to the hand; negative
        would mean the string pushes, which a tension-only string cannot.)"""
        return float(self._sensordata[self._s_force + 2])

    def hand_position(self) -> float:
        """Hand height y_t [m]."""
        if self.effects.hand_free:
            return float(self.cfg.hand.y0 + self._qpos[self._qadr["hand_y"]])
        return float(self.cfg.hand.y0)

    def hand_velocity(self) -> float:
        """Hand vertical velocity [m/s]."""
        return float(self._qvel[self._vadr["hand_y"]]) if self.effects.hand_free else 0.0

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

    @property
    def bottoms(self) -> list[dict]:
        return self._bottoms

    @property
    def apexes(self) -> list[dict]:
        return self._apexes

    @property
    def switches(self) -> list[dict]:
        return self._switches
