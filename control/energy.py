r"""The energy-based gravity-pull controller of Kojima & Iwase §IV (Eq. 22-25).

The controller sees only the observer's virtual yo-yo (subscript v): its unwinding angle
:math:`\theta_v`, spin rate :math:`\dot\theta_v` and phase. With

.. math::  E = \tfrac12 J \dot\theta_v^2, \qquad V = \tfrac12 (E - E_d)^2

it pushes on the hand only while the virtual yo-yo *falls* (right phase with
:math:`\dot\theta_v > 0`, left phase with :math:`\dot\theta_v < 0`; never in the transition,
never during a climb) and only while :math:`E < E_d`, with the force of Eq. (23)/(24) scaled by
:math:`\alpha`:

.. math::
    F_y^{right} = \alpha\Big(\frac{m + m_t}{m} e\dot\theta_v - \frac{l_w m_t \dot\theta_v^2}{2\pi}\Big),
    \qquad
    F_y^{left} = \alpha\Big(-\frac{m + m_t}{m} e\dot\theta_v - \frac{l_w m_t \dot\theta_v^2}{2\pi}\Big)

bounded by :math:`|F_y| \le` ``control.max_force``. Both are upward (positive y) during a fall.

:math:`\alpha` is updated at every bottom :math:`t_k` from :math:`\xi_k = V(t_k)` by Eq. (25),

.. math::
    \alpha = \alpha_0 + \sum_{k=1}^{n}\Big(K_p \Delta\xi_k + K_d \frac{\Delta\xi_k - \Delta\xi_{k-1}}
    {\Delta t_k} + K_i \sum_{j=1}^{k} \Delta\xi_j\Big), \qquad \Delta\xi_k = \xi_k - \xi_*

and clamped to :math:`\alpha \ge 1` as the paper requires (:math:`1 \le \alpha < \infty`).

Decisions on what the paper leaves open
---------------------------------------
- **The double sum of Eq. (25)** is read literally (``control.pid_form = incremental``): the
  outer sum runs over all bottoms so far, i.e. each bottom *adds* a PID increment to
  :math:`\alpha`, :math:`\alpha_n = \alpha_{n-1} + K_p\Delta\xi_n + K_d(\Delta\xi_n -
  \Delta\xi_{n-1})/\Delta t_n + K_i\sum_{j\le n}\Delta\xi_j`. ``positional`` drops the outer sum
  (the textbook PID, :math:`\alpha_n = \alpha_0 + K_p\Delta\xi_n + \dots`). At the first bottom
  there is no :math:`\Delta\xi_0`, :math:`\Delta t_1`: the derivative term is 0 there.
- **The clamp** :math:`\alpha \ge 1` is applied to the output only (the accumulated sum is kept),
  so a transient of negative derivative terms does not wind the sum up.
- **E_d** is ``control.E_d`` if set, else the energy at the first bottom (§V-B). Before that
  bottom there is no target and the force is zero (the throw and first fall are uncontrolled).
- :math:`\xi_*` is ``control.xi_target`` (default 0: V itself is driven to zero).
- **ξ in SI units.** V is in J²; at TABLE II's ~0.047 J a 10 % energy deficit is
  :math:`\xi \approx 10^{-5}` J², so with the paper's gains (K_p = 30, ...) the PID terms are
  ~1e-4 and :math:`\alpha \approx \alpha_0`: the gains carry units (K_p, K_i in 1/J², K_d in s/J²).
- **Direction on a servo-held hand** (``control.direction``): the paper's law is derived from
  Eq. (22), a hand that is *force driven* (no holding servo), where a steady pull accelerates the
  hand and the yo-yo with it. Our hand is held by a PD servo (DESIGN §4): a pull ``u`` only
  displaces it by :math:`u/k_p`, and the work it does on the yo-yo over a half cycle is
  :math:`\oint T\,dy_t` (the inertial part integrates to zero). Pulling up while the tension is
  ~m g J/(J + mR²) during the fall and being released at the start of the transition, while the
  tension rises to ~m(g + rθ̇²), *removes* energy. ``pull`` is the paper's sign; ``push`` applies
  the same magnitude downwards, so that the release at the transition lifts the hand while the
  string tension is high — Žlajpah's rule (hand moving up as the yo-yo reaches the bottom) on a
  held hand.

The shipped default: the shaped law (``control.law = shaped``)
-------------------------------------------------------------
The paper's law stays available (``yoyo run --config yoyo/configs/paper.yaml``). The default
changes five things; the measurements behind each are in docs/controller.md:

1. **Push** (``direction=push``), magnitude α × the Eq. (23)/(24) bracket at the current |θ̇_v|:
   it grows from zero at the apex with θ̇_v, so the hand sinks slowly while the tension is low.
2. **The E < E_d gate, smoothed** (``energy_gate``): instead of cutting the push mid-fall (a
   force step that rings the hand and string), reaching E_d starts the same raised-cosine fade
   as the release.
3. **Smooth release on the measured pulse** (``release_trigger=sensor``): the push fades out by
   a raised cosine over ``release_time`` from the moment the force sensor shows the bottom pulse
   has begun (:attr:`~yoyo.observer.detector.BottomDetector.onset`, armed only within
   ``release_width`` of the virtual bottom; without an onset the fade starts a quarter turn
   before the virtual bottom). The hand then rises through the high-tension part of the pulse.
   ``release_trigger=model`` fades by the virtual angle instead.
4. **Signed energy loop** (``xi=deficit``, ``pid_form=positional``): ξ_k = (E_d − E_k)/E_d and
   α = α0 + K_p ξ_k + K_i Σξ_j (+ K_d Δξ/Δt), with no integration while α is clamped at 1.
   V ≥ 0 loses the sign, so with ξ = V α can only grow; with the signed deficit the integral
   finds the α that balances the losses. It also integrates the throw's surplus while it decays
   (the first bottom has E_d / E_d_ratio): on TABLE II's yo-yo that lands α near its balance,
   on a slow one below it (docs/limits.md). ``startup=fit`` fits the decay's half cycles,
   E_k - E_k-1 = w α_k-1 - c E_k-1, and at the first bottom at or below E_d sets the integral so
   that α = c E_d / w, from :data:`FIT_MIN` half cycles of decay on (fewer: as ``integrate``).
5. **E_d = E_d_ratio × the energy at the first bottom**: the first bottom's energy is that of a
   fall from the fully wound state, so holding it means climbing back into the hand, and a
   biased virtual energy regulates the real yo-yo higher than meant.

The holding servo (``hand.kp``, ``hand.kd``) is soft enough that a push of ~2 N moves the hand
a few millimetres (the lift that does the work) and the hand/yo-yo mode is well damped.

References
----------
S. Kojima and M. Iwase, "Yo-yo Motion Control based on Impulsive Luenberger Observer", §IV.
"""

from __future__ import annotations

import math

import numpy as np

from yoyo.config import ControlConfig, YoyoParams
from yoyo.observer.analytic.dynamics import Phase

__all__ = ["EnergyController", "FIT_MIN"]

#: ``startup=fit``: the fewest half cycles of the decay its fit is believed from (three, on the
#: fast-decaying yo-yos of the truth runs, put α at twice its balance: docs/limits.md)
FIT_MIN = 5


class EnergyController:
    r"""Energy-based gravity-pull controller (paper §IV).

    Parameters
    ----------
    control_cfg : ControlConfig
        Gains :math:`\alpha_0, K_p, K_i, K_d` (Eq. 25), ``max_force`` [N], ``E_d`` [J] (or None),
        ``xi_target`` [J²], ``pid_form``, ``direction``.
    params : YoyoParams
        The yo-yo as the model believes it (``Config.model_params``): m [kg], m_t [kg],
        e [N s/rad], l_w [m], J [kg m²].
    theta_bottom : float, optional
        The virtual bottom angle [rad] (the observer's); default the thick model's,
        :math:`\theta_b + \pi/2` of ``params``.

    Attributes
    ----------
    theta_bottom : float
        The virtual bottom angle [rad]: the shaped law's release and ``control.release = bottom``
        measure the fall from it.
    alpha : float
        Current :math:`\alpha` (>= 1).
    E_d : float or None
        Target spin energy [J]; None until the first bottom when not configured.
    history : list of dict
        One entry per bottom: {t, E, E_d, V, alpha}.
    """

    def __init__(self, control_cfg: ControlConfig, params: YoyoParams,
                 theta_bottom: float | None = None):
        c = control_cfg
        self.theta_bottom = params.theta_b + 0.5 * math.pi if theta_bottom is None else theta_bottom
        self._through = c.release == "bottom"
        self.cfg = c
        self.params = params
        self._half_J = 0.5 * params.J
        self._ce = (params.m + params.m_t) / params.m * params.e        # [N s/rad]
        self._cw = params.l_w * params.m_t / (2.0 * math.pi)            # [N s²/rad²]
        self._sign = 1.0 if c.direction == "pull" else -1.0
        self._max = c.max_force
        self._incremental = c.pid_form == "incremental"
        self.E_d = c.E_d
        self.alpha = max(1.0, c.alpha0)
        self._acc = 0.0               # outer sum of Eq. (25) (incremental form)
        self._sum_dxi = 0.0           # inner sum  sum_j dxi_j
        self._prev_dxi: float | None = None
        self._prev_t: float | None = None
        self.history: list[dict] = []
        self._shaped = c.law == "shaped"
        self._width = c.release_width
        self._deficit = c.xi == "deficit"
        self._sensor_trigger = c.release_trigger == "sensor"
        self._energy_gate = c.energy_gate
        self._fall_sign = 0.0
        self._t_release: float | None = None
        self._f_release = 0.0
        self._done = False
        # startup=fit: until the first bottom at or below E_d (the fit's data is self.history)
        self._fit_pending = c.startup == "fit" and self._deficit and not self._incremental

    def _shaped_force(self, theta_v: float, thd: float, t: float, onset: bool) -> float:
        """The shaped law: sign × α × bracket(|θ̇|) × a smooth fade (see the module docstring)."""
        if thd > 0.0:
            d = self.theta_bottom - theta_v
        elif thd < 0.0:
            d = theta_v - self.theta_bottom
        else:
            return 0.0
        w = self._width
        if self._sensor_trigger:
            sgn = 1.0 if thd > 0.0 else -1.0
            if sgn != self._fall_sign:           # past an apex: a new fall, re-arm
                self._fall_sign = sgn
                self._t_release = None
                self._done = False
            if self._done:
                return 0.0
            if self._t_release is None:
                gate = self._energy_gate and self._half_J * thd * thd >= self.E_d
                if d > 0.5 * math.pi and not (onset and d < w) and not gate:
                    return self._limit(self._sign * self.alpha * self.fall_bracket(thd))
                # the measured pulse has begun (or the model is well into its transition)
                self._t_release = t
                self._f_release = self._sign * self.alpha * self.fall_bracket(thd)
            s = (t - self._t_release) / self.cfg.release_time
            if s >= 1.0:
                self._done = True
                return 0.0
            return self._limit(self._f_release * 0.5 * (1.0 + math.cos(math.pi * s)))
        if d <= 0.0:                       # past the virtual bottom: climbing, no force
            return 0.0
        base = self.fall_bracket(thd)
        if d < w:
            base *= 0.5 * (1.0 - math.cos(math.pi * d / w))
        return self._limit(self._sign * self.alpha * base)

    def fall_bracket(self, theta_dot: float) -> float:
        r"""The bracket of Eq. (23)/(24) during a fall, i.e. :math:`|F_y| / \alpha` before the bound [N].

        Eq. (23) in a right fall (:math:`\dot\theta_v > 0`) and Eq. (24) in a left fall
        (:math:`\dot\theta_v < 0`) are one expression,
        :math:`\frac{m + m_t}{m} e |\dot\theta_v| - \frac{l_w m_t \dot\theta_v^2}{2\pi}`,
        with the factors of the yo-yo the model believes (``params``).

        Parameters
        ----------
        theta_dot : float
            Virtual spin rate :math:`\dot\theta_v` [rad/s].
        """
        return self._ce * abs(theta_dot) - self._cw * theta_dot * theta_dot

    def set_friction(self, e: float) -> None:
        """Believe the spin friction e [N s/rad] from now (the on-line re-identification)."""
        p = self.params
        self._ce = (p.m + p.m_t) / p.m * float(e)

    def _limit(self, f: float) -> float:
        mx = self._max
        return mx if f > mx else (-mx if f < -mx else f)

    def force(self, theta_v: float, theta_dot_v: float, phase_v: Phase, t: float = 0.0,
              onset: bool = False) -> float:
        r"""The control force on the hand beyond holding, :math:`F_y` [N] (zero-order hold).

        Parameters
        ----------
        theta_v : float
            Virtual unwinding angle [rad] (unused by the law; kept for the closed loop's call).
        theta_dot_v : float
            Virtual spin rate [rad/s].
        phase_v : Phase
            Virtual phase.

        Returns
        -------
        float
            :math:`F_y` [N], zero unless the virtual yo-yo falls and :math:`E < E_d`.
        """
        E_d = self.E_d
        if E_d is None:
            return 0.0
        thd = theta_dot_v
        if self._shaped:
            return self._shaped_force(theta_v, thd, t, onset)
        if phase_v == Phase.RIGHT:
            falling = thd > 0.0
        elif phase_v == Phase.LEFT:
            falling = thd < 0.0
        else:                              # the first half of the transition, still falling
            falling = self._through and ((thd > 0.0 and theta_v < self.theta_bottom)
                                         or (thd < 0.0 and theta_v > self.theta_bottom))
        if not falling or self._half_J * thd * thd >= E_d:
            return 0.0
        return self._limit(self._sign * self.alpha * self.fall_bracket(thd))

    def _fit_startup(self, E: float, xi: float, single: bool) -> float | None:
        """``startup=fit``: the α that balances the losses at E_d by the throw's decay, at the
        first bottom at or below E_d (None before it, and after it for good).

        Each half cycle of the decay gives E_k - E_k-1 = w α_k-1 - c E_k-1 (the push's work, the
        losses; α_k-1 the value set at the bottom before); a least-squares fit of w and c over at
        least :data:`FIT_MIN` of them gives α* = c E_d / w. Only the pairs whose later bottom was
        ``single`` (one half cycle on, corrected) are half cycles: across a missed bottom the
        difference is two pushes' work and two half cycles' losses, after a re-synchronisation
        the energy before is not the same yo-yo's. With fewer (a fast decay), a fit that is not
        positive, or no integral term, the PI goes on as it is."""
        c = self.cfg
        if xi < 0.0:
            return None
        self._fit_pending = False
        # every bottom before this one is the decay's: its energy, and the α set there for the next;
        # a pair is a half cycle when the later bottom of it was single
        later = self.history[1:] + [{"E": E, "single": single}]
        rows = [(h, k) for h, k in zip(self.history, later) if k["single"]]
        if len(rows) < FIT_MIN or c.ki <= 0.0:
            return None
        a = np.array([[h["alpha"], -h["E"]] for h, _ in rows])
        b = np.array([k["E"] - h["E"] for h, k in rows])
        (w, loss), *_ = np.linalg.lstsq(a, b, rcond=None)
        if not (w > 0.0 and loss > 0.0 and math.isfinite(w) and math.isfinite(loss)):
            return None
        return float(loss * self.E_d / w)

    def energy(self, theta_dot_v: float) -> float:
        """E = J θ̇_v² / 2 [J]."""
        return self._half_J * theta_dot_v * theta_dot_v

    def on_bottom(self, t: float, theta_dot_v: float, single: bool = True) -> dict:
        r"""Update :math:`\xi_k` and :math:`\alpha` at a bottom event (Eq. 25).

        Parameters
        ----------
        t : float
            Time of the bottom [s].
        theta_dot_v : float
            Virtual spin rate at the bottom (the observer's, after its correction) [rad/s].
        single : bool
            The bottom came one half cycle after the last accepted one (none missed) and was
            corrected, not re-synchronised: ``startup=fit`` fits only such half cycles.

        Returns
        -------
        dict
            ``V`` (= ξ_k) [J²], ``alpha`` (the new α), ``E`` [J], ``E_d`` [J].
        """
        c = self.cfg
        E = self.energy(theta_dot_v)
        if self.E_d is None:
            self.E_d = c.E_d_ratio * E
        V = 0.5 * (E - self.E_d) ** 2
        xi = min((self.E_d - E) / self.E_d, c.deficit_limit) if self._deficit else V
        dxi = xi - c.xi_target
        deriv = 0.0
        if self._prev_dxi is not None and t > self._prev_t:
            deriv = (dxi - self._prev_dxi) / (t - self._prev_t)
        self._sum_dxi += dxi
        fitted = self._fit_startup(E, xi, single) if self._fit_pending else None
        if fitted is not None:               # the integral that puts α at the fitted balance now
            self._sum_dxi = (fitted - c.alpha0 - c.kp * dxi - c.kd * deriv) / c.ki
        term = c.kp * dxi + c.kd * deriv + c.ki * self._sum_dxi
        if self._incremental:
            self._acc += term
            alpha = c.alpha0 + self._acc
        else:
            alpha = c.alpha0 + term
        if alpha < 1.0 and dxi < 0.0 and not self._incremental:
            self._sum_dxi -= dxi            # anti-windup: no integration while clamped at 1
        self.alpha = max(1.0, alpha)
        self._prev_dxi, self._prev_t = dxi, t
        out = {"t": t, "V": V, "xi": xi, "alpha": self.alpha, "E": E, "E_d": self.E_d}
        if fitted is not None:
            out["alpha_fitted"] = fitted
        self.history.append({**out, "single": single})
        return out
