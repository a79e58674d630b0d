"""Hybrid simulation of the analytic model: phase switches, bottoms, apexes, clean stops.

Two integrators share one event logic:

- :func:`simulate` with ``method='rk4'``: fixed-step classical Runge-Kutta (the propagation the
  observer uses). Phase switches are located by re-stepping to the switch (secant on θ), so no
  step straddles a switch; bottoms (θ = θ_b + π/2) and apexes (θ̇ = 0) are located inside a step
  by cubic Hermite interpolation, which is O(h⁴) like the integrator.
- ``method`` any :func:`scipy.integrate.solve_ivp` method (``'RK45'``, ``'Radau'``, ...): the
  reference and the stiff-safe path. θ_s free near full wind is stiff (the swing damping c acts
  on a mode whose inertia vanishes as L -> l_w/2π), so ``'Radau'`` is the default there.

The result (:class:`Trajectory`) holds every sample (time, state, phase, string tension, centre
position) and the events in the JSON contract of DESIGN §5.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from yoyo.observer.analytic.dynamics import Phase, YoyoModel
from yoyo.observer.analytic.events import EventRecorder

__all__ = ["Trajectory", "simulate", "default_method", "derivative", "rk4_advance", "scan_step"]


@dataclass
class Trajectory:
    """Samples and events of one run. Units: s, rad, m, N."""

    t: np.ndarray
    x: np.ndarray                  # (n, 8) states, see model.STATE_NAMES
    phase: np.ndarray              # (n,) Phase values
    tension: np.ndarray            # (n,) string tension [N]
    centre: np.ndarray             # (n, 2) yo-yo centre in the world [m]
    bottoms: list = field(default_factory=list)
    apexes: list = field(default_factory=list)
    switches: list = field(default_factory=list)
    status: str = "ok"
    reason: str = ""


def default_method(model: YoyoModel) -> str:
    """'rk4' where the model is not stiff, 'Radau' with θ_s free (see module doc)."""
    return "Radau" if model.theta_s_free else "rk4"


# ----------------------------------------------------------------------------------------------
# Event bookkeeping shared by both integrators


class _Samples:
    """The sampled trajectory of an offline run, with its events (:class:`EventRecorder`)."""

    def __init__(self, model: YoyoModel):
        self.model = model
        self.spool = model.spool
        self.events = EventRecorder()
        self.t: list[float] = []
        self.x: list[list[float]] = []
        self.tension: list[float] = []

    def sample(self, t: float, x, tension: float) -> None:
        self.t.append(t)
        self.x.append(list(x))
        self.tension.append(tension)
        if self.spool.phase(x[0]) == Phase.TRANSITION:
            self.events.transition_tension(tension)

    def switch(self, t: float, x, before: Phase, after: Phase) -> None:
        self.events.switch(t, before, after, self.model.centre_position(x)[1])

    def finish(self, status: str, reason: str) -> Trajectory:
        ev = self.events
        ev.finish()
        x = np.array(self.x)
        centre = np.array([self.model.centre_position(s) for s in self.x])
        phase = np.array([int(self.spool.phase(s[0])) for s in self.x])
        return Trajectory(t=np.array(self.t), x=x, phase=phase, tension=np.array(self.tension),
                          centre=centre, bottoms=ev.bottoms, apexes=ev.apexes,
                          switches=ev.switches, status=status, reason=reason)


def _boundary_between(spool, th0: float, th1: float) -> float | None:
    """The phase boundary crossed going from θ0 to θ1 (None if none)."""
    for b in (spool.theta_b, spool.theta_left):
        if (th0 < b) != (th1 < b):
            return b
    return None


def _hermite(y0, y1, d0, d1, h, s):
    """Cubic Hermite value at fraction s of a step of length h."""
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * d0
            + (-2 * s3 + 3 * s2) * y1 + (s3 - s2) * h * d1)


def _hermite_root(y0, y1, d0, d1, h, target):
    """Fraction s in [0, 1] where the Hermite cubic through (y0, d0), (y1, d1) hits target."""
    lo, hi = 0.0, 1.0
    flo = y0 - target
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        fm = _hermite(y0, y1, d0, d1, h, mid) - target
        if (fm < 0) == (flo < 0):
            lo, flo = mid, fm
        else:
            hi = mid
        if hi - lo < 1e-14:
            break
    return 0.5 * (lo + hi)


def _interp_state(x0, x1, k0, k1, h, s):
    return [_hermite(x0[i], x1[i], k0[i], k1[i], h, s) for i in range(8)]


# ----------------------------------------------------------------------------------------------


def simulate(model: YoyoModel, duration: float, *, x0=None, t0: float = 0.0, method: str | None = None,
             dt: float | None = None, rtol: float = 1e-9, atol: float = 1e-12,
             record_every: int = 1) -> Trajectory:
    """Run the hybrid model from ``x0`` (default: fully wound, at rest) for ``duration`` s.

    Parameters
    ----------
    model : YoyoModel
    duration : float
        Simulated time [s].
    method : {'rk4', 'RK45', 'Radau', 'LSODA', 'DOP853', ...}, optional
        Integrator; default :func:`default_method`.
    dt : float, optional
        Fixed step for 'rk4' [s] (default ``0.5 ms``); ignored by solve_ivp methods.
    rtol, atol : float
        Tolerances for the solve_ivp methods.

    Returns
    -------
    Trajectory
        With ``status`` 'ok' (ran the full duration), 'rewound' (the string wound up fully: the
        yo-yo reached the hand) or 'dead' (came to rest in the transition, at the bottom).
    """
    method = method or default_method(model)
    x = list(model.initial_state() if x0 is None else x0)
    if method == "rk4":
        return _simulate_rk4(model, x, t0, duration, dt or 5e-4, record_every)
    return _simulate_ivp(model, x, t0, duration, method, rtol, atol)


def _stop_reason(model: YoyoModel, x) -> tuple[str, str] | None:
    spool = model.spool
    th, thd = x[0], x[4]
    if th <= 0.0 and thd <= 0.0:
        return "rewound", "the string wound up fully on the right: the yo-yo reached the hand"
    if th >= spool.theta_end and thd >= 0.0:
        return "rewound", "the string wound up fully on the left: the yo-yo reached the hand"
    return None


def derivative(model: YoyoModel, t: float, x, phase: Phase | None = None) -> tuple[list, float]:
    """(dx/dt as a list of 8, string tension [N]) of the model at (t, x)."""
    a, ten = model.accelerations(t, x, phase)
    return [x[4], x[5], x[6], x[7], a[0], a[1], a[2], a[3]], ten


def _rk4(model, t, x, h, k1, phase):
    """One classical RK4 step with every stage in ``phase`` (no mixing across a boundary)."""
    x2 = [x[i] + 0.5 * h * k1[i] for i in range(8)]
    k2, _ = derivative(model, t + 0.5 * h, x2, phase)
    x3 = [x[i] + 0.5 * h * k2[i] for i in range(8)]
    k3, _ = derivative(model, t + 0.5 * h, x3, phase)
    x4 = [x[i] + h * k3[i] for i in range(8)]
    k4, _ = derivative(model, t + h, x4, phase)
    return [x[i] + h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]) for i in range(8)]


def rk4_advance(model: YoyoModel, t: float, x, k, h: float):
    """Advance one RK4 step of at most ``h`` without straddling a phase boundary.

    If the full step would cross a boundary, the step is shortened to land on it (secant, then
    Newton on θ with θ̇), the switch velocity reset is applied and the state is moved just across.

    Returns
    -------
    (h_taken, x_new, k_new, tension, switch)
        ``k_new`` is dx/dt at the new state (reused as the next step's first stage),
        ``switch`` is None or ``(before, after, boundary, direction, x_minus)``: the phases,
        the boundary angle, ±1, and the state landed on the boundary before the reset.
    """
    spool = model.spool
    phase = spool.phase(x[0])
    x1 = _rk4(model, t, x, h, k, phase)
    boundary = _boundary_between(spool, x[0], x1[0])
    if boundary is None:
        k1, ten = derivative(model, t + h, x1)
        return h, x1, k1, ten, None
    hs = h * (boundary - x[0]) / (x1[0] - x[0])
    xs = _rk4(model, t, x, hs, k, phase)
    for _ in range(6):
        if abs(xs[0] - boundary) < 1e-13 or xs[4] == 0.0:
            break
        hs -= (xs[0] - boundary) / xs[4]
        xs = _rk4(model, t, x, hs, k, phase)
    direction = 1.0 if x1[0] > x[0] else -1.0
    xs[0] = boundary - direction * 1e-12
    x_new = model.switch_velocity(t + hs, xs, boundary + direction * 1e-12)
    k1, ten = derivative(model, t + hs, x_new)
    return hs, x_new, k1, ten, (phase, spool.phase(x_new[0]), boundary, direction, xs)


def _simulate_rk4(model: YoyoModel, x, t0, duration, dt, record_every) -> Trajectory:
    rec = _Samples(model)
    t, t_end = t0, t0 + duration
    k, ten = derivative(model, t, x)
    rec.sample(t, x, ten)
    n = 0
    while t < t_end - 1e-12:
        h, x1, k1n, ten, switch = rk4_advance(model, t, x, k, min(dt, t_end - t))
        if switch is not None:
            rec.switch(t + h, x1, switch[0], switch[1])
        else:
            scan_step(model, rec.events, t, x, x1, k, k1n, h)
        t, x, k = t + h, x1, k1n
        n += 1
        if n % record_every == 0 or t >= t_end - 1e-12:
            rec.sample(t, x, ten)
        stop = _stop_reason(model, x)
        if stop is None and rec.events.last_apex_side == "transition":
            stop = ("dead", "the yo-yo came to rest in the transition (died at the bottom)")
        if stop:
            return rec.finish(*stop)
    return rec.finish("ok", "")


def scan_step(model: YoyoModel, events: EventRecorder, t: float, x, x1, k0, k1, h: float) -> None:
    """Record the bottom and apex events strictly inside one step from (t, x) to (t + h, x1)
    (no phase switch inside it); k0, k1 are dx/dt at both ends (cubic Hermite location)."""
    tb = model.spool.theta_bottom
    if (x[0] < tb) != (x1[0] < tb):
        s = _hermite_root(x[0], x1[0], k0[0], k1[0], h, tb)
        xe = _interp_state(x, x1, k0, k1, h, s)
        _, ten = model.accelerations(t + s * h, xe)
        events.bottom(t + s * h, xe[4], ten)
    if (x[4] > 0) != (x1[4] > 0) and x[4] != 0.0:
        s = _hermite_root(x[4], x1[4], k0[4], k1[4], h, 0.0)
        xe = _interp_state(x, x1, k0, k1, h, s)
        events.apex(t + s * h, model.centre_position(xe)[1], xe[0], model.spool.phase(xe[0]))


def _simulate_ivp(model: YoyoModel, x, t0, duration, method, rtol, atol) -> Trajectory:
    spool = model.spool
    rec = _Samples(model)
    t_end = t0 + duration

    def ev_bottom(t, y):
        return y[0] - spool.theta_bottom

    def ev_apex(t, y):
        return y[4]

    t = t0
    _, ten = derivative(model, t, x)
    rec.sample(t, x, ten)
    while t < t_end - 1e-12:
        phase = spool.phase(x[0])
        lo, hi = {Phase.RIGHT: (0.0, spool.theta_b),
                  Phase.TRANSITION: (spool.theta_b, spool.theta_left),
                  Phase.LEFT: (spool.theta_left, spool.theta_end)}[phase]

        def ev_lo(t, y, lo=lo):
            return y[0] - lo

        def ev_hi(t, y, hi=hi):
            return y[0] - hi
        ev_lo.terminal = ev_hi.terminal = True
        ev_lo.direction, ev_hi.direction = -1, 1
        events = [ev_lo, ev_hi, ev_apex] + ([ev_bottom] if phase == Phase.TRANSITION else [])

        def fun(t, y, phase=phase):
            return derivative(model, t, y, phase)[0]
        sol = solve_ivp(fun, (t, t_end), x, method=method, rtol=rtol, atol=atol, events=events)
        if not sol.success:
            return rec.finish("failed", f"integrator: {sol.message}")
        last = sol.t.size - (1 if sol.status == 1 else 0)     # a switch is recorded after reset
        for i in range(1, last):
            y = sol.y[:, i]
            rec.sample(sol.t[i], y, derivative(model, sol.t[i], y)[1])
        if phase == Phase.TRANSITION and sol.t_events[3].size:
            for te, ye in zip(sol.t_events[3], sol.y_events[3]):
                rec.events.bottom(te, ye[4], derivative(model, te, ye)[1])
        for te, ye in zip(sol.t_events[2], sol.y_events[2]):
            if te <= t:                          # starting at rest is not an apex
                continue
            if phase == Phase.TRANSITION:
                return rec.finish("dead", "the yo-yo came to rest in the transition (died at the bottom)")
            rec.events.apex(te, model.centre_position(ye)[1], ye[0], phase)
        t, x = sol.t[-1], list(sol.y[:, -1])
        if sol.status == 1:                      # hit a boundary
            crossed_hi = sol.t_events[1].size > 0
            boundary = hi if crossed_hi else lo
            if boundary in (0.0, spool.theta_end):
                return rec.finish("rewound", "the string wound up fully: the yo-yo reached the hand")
            direction = 1.0 if crossed_hi else -1.0
            before = phase
            x[0] = boundary - direction * 1e-12
            x = model.switch_velocity(t, x, boundary + direction * 1e-12)
            rec.switch(t, x, before, spool.phase(x[0]))
            rec.sample(t, x, derivative(model, t, x)[1])
    return rec.finish("ok", "")
