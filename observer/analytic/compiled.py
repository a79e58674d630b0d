r"""Compiled fixed-step propagation of the analytic model with θ_s held.

This is :mod:`yoyo.observer.analytic.dynamics` and the ``'rk4'`` path of
:mod:`yoyo.observer.analytic.trajectory` ported operation for operation to
`numba <https://numba.pydata.org>`_, for the configurations the
observer propagates: string angle held (``model.theta_s=held``), hand ``fixed`` or ``force``
(holding servo :math:`F_y = F_{ff} + k_p (y_0 - y_t) - k_d \dot y_t + u_y`, the control pull
:math:`u_y` held constant over each call: zero-order hold per tick). The free coordinates are
θ (and y_t with the force-driven hand); the state stays the 8-vector of
:data:`~yoyo.observer.analytic.dynamics.STATE_NAMES` so that it is interchangeable with :class:`YoyoModel`.

Same physics as ``model.py``: the three phases (right Eq. 5-6, transition Eq. 8, left Eq. 7,
``thick``/``past`` spool, ``mirror``/``paper`` left length), spin friction
:math:`-R(\theta) e \dot\theta`, the ``smooth``/``continuous`` velocity reset at phase switches.
The ``coupling`` key (exact vs diagonal spin energy) only enters through :math:`\dot\theta_s`,
which is zero with θ_s held, so both give the same motion; it is still carried over faithfully.

Same integrator as ``simulate(..., method='rk4')``: classical RK4 with every stage pinned to the
phase of the step's start; a step that would cross θ_b or θ_b + π is re-stepped onto the boundary
(secant, then Newton on θ with θ̇), the velocity reset applied and θ moved 1e-12 rad across;
bottoms (θ = θ_b + π/2) and apexes (θ̇ = 0) inside a step by cubic Hermite interpolation.
With the same step the results agree with the Python code to round-off (``tests/test_fast.py``).

Entry points: :class:`FastModel` (``advance`` in place / ``propagate`` / ``step`` per observer
tick, ``propagate_zoh`` for many ticks at once, ``deriv``, ``tension``) and :func:`simulate_fast`
(a whole run, returning a :class:`~yoyo.observer.analytic.trajectory.Trajectory` like
:func:`~yoyo.observer.analytic.trajectory.simulate`).
The first call in a fresh environment compiles the kernels (about 30 s on these machines);
``cache=True`` stores them next to this file (``__pycache__``), so later processes only load
them (about 0.2 s; :func:`warm_up` does either and says how long it took; ``yoyo bench``
reports it as ``fast_jit_warmup``). A FastModel is not thread-safe (it owns one event buffer).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from yoyo.config import HandConfig, ModelConfig, YoyoParams
from yoyo.observer.analytic.dynamics import STATE_NAMES, Phase, YoyoModel
from yoyo.observer.analytic.trajectory import Trajectory

__all__ = ["FastModel", "Event", "simulate_fast", "warm_up"]

# -- packed parameters (float64 vector P) --------------------------------------------------------
_M, _MT, _J, _JS, _E, _C, _G = 0, 1, 2, 3, 4, 5, 6
_R, _RS, _L, _KW, _TB, _TL, _TEND, _TBOT = 7, 8, 9, 10, 11, 12, 13, 14
_LEFT_PAPER, _FORCE, _FF, _KP, _KD, _Y0, _SMOOTH, _KC = 15, 16, 17, 18, 19, 20, 21, 22
_NP = 23

# -- event rows: [kind, t, a1, a2, x0..x7] -------------------------------------------------------
EV_SWITCH, EV_BOTTOM, EV_APEX, EV_STOP = 0, 1, 2, 3
_EVW = 12
# -- sample rows: [t, x0..x7, tension, phase, centre x, centre y] --------------------------------
_TRW = 13
# -- status ---------------------------------------------------------------------------------------
ST_OK, ST_REWOUND_RIGHT, ST_REWOUND_LEFT, ST_DEAD, ST_FULL = 0, 1, 2, 3, 4

_REASONS = {
    ST_OK: ("ok", ""),
    ST_REWOUND_RIGHT: ("rewound", "the string wound up fully on the right: the yo-yo reached the hand"),
    ST_REWOUND_LEFT: ("rewound", "the string wound up fully on the left: the yo-yo reached the hand"),
    ST_DEAD: ("dead", "the yo-yo came to rest in the transition (died at the bottom)"),
}


def _pack(model: YoyoModel) -> np.ndarray:
    """The float64 parameter vector of a YoyoModel (θ_s held, hand fixed or force)."""
    if model.theta_s_free:
        raise ValueError("model.theta_s: the fast propagator covers 'held' only; with 'free' use "
                         "YoyoModel with simulate(method='Radau')")
    if model.hand_mode not in ("fixed", "force"):
        raise ValueError(f"hand.mode: the fast propagator covers 'fixed' and 'force', "
                         f"got {model.hand_mode!r}")
    p, s, h = model.params, model.spool, model.hand
    P = np.zeros(_NP)
    P[_M], P[_MT], P[_J], P[_JS], P[_E], P[_C], P[_G] = p.m, p.m_t, p.J, p.J_s, p.e, p.c, p.g
    P[_R], P[_RS], P[_L] = s.r, s.r_s, s.l
    P[_KW] = s.l_w / (2.0 * math.pi)          # as model.TWO_PI
    P[_TB], P[_TL], P[_TEND], P[_TBOT] = s.theta_b, s.theta_left, s.theta_end, s.theta_bottom
    P[_LEFT_PAPER] = 1.0 if s.left_paper else 0.0
    P[_FORCE] = 1.0 if model.hand_mode == "force" else 0.0
    P[_FF], P[_KP], P[_KD], P[_Y0] = model._ff, h.kp, h.kd, h.y0
    P[_SMOOTH] = 1.0 if model.smooth_switch else 0.0
    P[_KC] = p.J if model.exact else 0.0
    return P


# ================================================================================================
# Kernels (each mirrors the Python function named in its docstring). The hot path keeps the state
# in 8-tuples (registers, no array reference counting); error_model="numpy" drops the
# ZeroDivisionError checks (the divisors here are masses and step lengths, never zero) and
# changes no value. No fastmath: the operation order is that of the Python code, on purpose.

_jit = njit(cache=True, error_model="numpy")
_jit_inline = njit(cache=True, error_model="numpy", inline="always")


@_jit_inline
def _phase(P, th):
    """Spool.phase."""
    if th < P[_TB]:
        return 0
    if th < P[_TL]:
        return 1
    return 2


@_jit_inline
def _centre(P, th, ths, phase):
    """Spool.centre: (cx, cy, c_th, c_s, c_thth, c_ths, c_ss (x, y each), R)."""
    if ths == 0.0:             # θ_s held at 0: sin, cos exactly 0, 1 (saves two libm calls)
        s, co = 0.0, 1.0
    else:
        s, co = math.sin(ths), math.cos(ths)
    ux, uy = s, -co
    nx, ny = co, s
    if phase == 1:
        a = ths - (th - P[_TB])
        Nx, Ny = math.cos(a), math.sin(a)
        Px, Py = -Ny, Nx
        r, l = P[_R], P[_L]
        return (l * ux + r * Nx, l * uy + r * Ny,
                -r * Px, -r * Py,
                l * nx + r * Px, l * ny + r * Py,
                -r * Nx, -r * Ny,
                r * Nx, r * Ny,
                -l * ux - r * Nx, -l * uy - r * Ny, r)
    k = P[_KW]
    if phase == 0:
        R = P[_RS] - k * th
        L = P[_RS] * th - 0.5 * k * th * th
        dL, dR, ddL = R, -k, -k
        sg = 1.0
    else:
        tl = th - P[_TL]
        if P[_LEFT_PAPER] != 0.0:
            L = P[_L] - (P[_R] * tl - 0.5 * k * tl * tl)
            R = P[_R] + k * tl
            dL, dR, ddL = -P[_R] + k * tl, k, k
        else:
            R = P[_R] + k * tl
            L = P[_L] - (P[_R] * tl + 0.5 * k * tl * tl)
            dL, dR, ddL = -R, k, -k
        sg = -1.0
    return (L * ux + sg * R * nx, L * uy + sg * R * ny,
            dL * ux + sg * dR * nx, dL * uy + sg * dR * ny,
            L * nx - sg * R * ux, L * ny - sg * R * uy,
            ddL * ux, ddL * uy,
            dL * nx - sg * dR * ux, dL * ny - sg * dR * uy,
            -L * ux - sg * R * nx, -L * uy - sg * R * ny, R)


@_jit
def _centre_call(P, th, ths, phase):
    """:func:`_centre`, not inlined."""
    return _centre(P, th, ths, phase)


@_jit
def _mass(P, x, phase, Mout):
    """The reduced mass matrix of YoyoModel.mass_and_force into Mout (4x4)."""
    (_cx, _cy, ax, ay, sx, sy, _aax, _aay, _asx, _asy, _ssx, _ssy, _R) = _centre_call(P, x[0], x[1], phase)
    m, kc = P[_M], P[_KC]
    Mout[0, 0] = P[_J] + m * (ax * ax + ay * ay)
    Mout[0, 1] = -kc + m * (ax * sx + ay * sy)
    Mout[0, 2] = m * ax
    Mout[0, 3] = m * ay
    Mout[1, 1] = kc + P[_JS] + m * (sx * sx + sy * sy)
    Mout[1, 2] = m * sx
    Mout[1, 3] = m * sy
    Mout[2, 2] = m + P[_MT]
    Mout[2, 3] = 0.0
    Mout[3, 3] = m + P[_MT]
    for i in range(4):
        for j in range(i):
            Mout[i, j] = Mout[j, i]


@_jit_inline
def _f(P, x, phase, u_y):
    """YoyoModel.accelerations with θ (and, force hand, y_t) free: (dx/dt as an 8-tuple, tension).

    ``phase`` < 0: the phase θ lies in."""
    if phase < 0:
        phase = _phase(P, x[0])
    th, ths, yt, thd, thsd, ytd = x[0], x[1], x[3], x[4], x[5], x[7]
    (_cx, _cy, ax, ay, sx, sy, aax, aay, asx, asy, ssx, ssy, R) = _centre(P, th, ths, phase)
    m, g = P[_M], P[_G]
    bx = aax * thd * thd + 2.0 * asx * thd * thsd + ssx * thsd * thsd
    by = aay * thd * thd + 2.0 * asy * thd * thsd + ssy * thsd * thsd
    gx, gy = -m * bx, -m * (g + by)
    M00 = P[_J] + m * (ax * ax + ay * ay)
    f0 = -R * P[_E] * thd + ax * gx + ay * gy
    a3 = 0.0
    if P[_FORCE] != 0.0:
        M03 = m * ay
        M33 = m + P[_MT]
        Fy = P[_FF] + P[_KP] * (P[_Y0] - yt) - P[_KD] * ytd + u_y
        f3 = Fy - P[_MT] * g + gy
        det = M00 * M33 - M03 * M03
        a0 = (M33 * f0 - M03 * f3) / det
        a3 = (M00 * f3 - M03 * f0) / det
    else:
        a0 = f0 / M00
    px = ax * a0 + bx
    py = ay * a0 + a3 + by
    if ths == 0.0:             # the same value without the libm calls (cos 0 = 1, sin 0 = 0)
        ten = m * (py + g)
    else:
        ten = m * (py + g) * math.cos(ths) - m * px * math.sin(ths)
    return (x[4], x[5], x[6], x[7], a0, 0.0, 0.0, a3), ten


@_jit
def _f_call(P, x, phase, u_y):
    """:func:`_f`, not inlined (for the rare call sites: keeps compile time down)."""
    return _f(P, x, phase, u_y)


@_jit_inline
def _tup(a):
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7])


@_jit_inline
def _store(a, x):
    a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7] = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]


@_jit
def _accel(P, x, phase, u_y, out):
    """Array form of :func:`_f`: dx/dt into ``out``; returns the tension."""
    k, ten = _f_call(P, _tup(x), phase, u_y)
    _store(out, k)
    return ten


@_jit
def _solve_free(A, b, nf):
    """model._solve for the 1x1 / 2x2 free blocks."""
    if nf == 1:
        return b[0] / A[0, 0], 0.0
    a, bb, c, d = A[0, 0], A[0, 1], A[1, 0], A[1, 1]
    det = a * d - bb * c
    return (d * b[0] - bb * b[1]) / det, (a * b[1] - c * b[0]) / det


@_jit
def _switch_velocity(P, xb, theta_new, out):
    """YoyoModel.switch_velocity: out = the state after the reset at a phase boundary."""
    for i in range(8):
        out[i] = xb[i]
    out[0] = theta_new
    if P[_SMOOTH] == 0.0:
        return
    Mb = np.empty((4, 4))
    Ma = np.empty((4, 4))
    _mass(P, xb, _phase(P, xb[0]), Mb)
    _mass(P, out, _phase(P, out[0]), Ma)
    v = xb[4:8].copy()
    if P[_FORCE] != 0.0:
        nf = 2
        free = np.array([0, 3])
        pres = np.array([1, 2])
    else:
        nf = 1
        free = np.array([0])
        pres = np.array([1, 2, 3])
    pF = np.empty(nf)
    for a in range(nf):
        i = free[a]
        acc = 0.0
        for j in range(4):
            acc += Mb[i, j] * v[j]
        pF[a] = acc
    T2 = 0.0
    for i in free:
        for j in free:
            T2 += v[i] * Mb[i, j] * v[j]
    T0b = 0.0
    for i in pres:
        for j in pres:
            T0b += v[i] * Mb[i, j] * v[j]
    h_b = 0.5 * T2 - 0.5 * T0b
    MFF = np.empty((nf, nf))
    for a in range(nf):
        for b in range(nf):
            MFF[a, b] = Ma[free[a], free[b]]
    rhs = np.empty(nf)
    for a in range(nf):
        i = free[a]
        acc = 0.0
        for j in pres:
            acc += Ma[i, j] * v[j]
        rhs[a] = pF[a] - acc
    rhs[0] = 0.0
    v00, v01 = _solve_free(MFF, rhs, nf)
    e0 = np.zeros(nf)
    e0[0] = 1.0
    w0, w1 = _solve_free(MFF, e0, nf)
    v0 = np.array([v00, v01])
    w = np.array([w0, w1])
    T0 = 0.0
    for i in pres:
        for j in pres:
            T0 += v[i] * Ma[i, j] * v[j]
    T0 = 0.5 * T0
    qa = 0.5 * w[0]
    qb = v0[0]
    acc = 0.0
    for a in range(nf):
        for b in range(nf):
            acc += v0[a] * MFF[a, b] * v0[b]
    qc = 0.5 * acc - T0 - h_b
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        return
    sq = math.sqrt(disc)
    best0 = v0[0] + (-qb + sq) / (2 * qa) * w[0]
    best1 = v0[1] + (-qb + sq) / (2 * qa) * w[1]
    s2 = (-qb - sq) / (2 * qa)
    alt0 = v0[0] + s2 * w[0]
    if abs(alt0 - v[0]) < abs(best0 - v[0]):
        best0 = alt0
        best1 = v0[1] + s2 * w[1]
    out[4 + free[0]] = best0
    if nf == 2:
        out[4 + free[1]] = best1


@_jit_inline
def _axpy(x, a, k):
    """x + a k for 8-tuples."""
    return (x[0] + a * k[0], x[1] + a * k[1], x[2] + a * k[2], x[3] + a * k[3],
            x[4] + a * k[4], x[5] + a * k[5], x[6] + a * k[6], x[7] + a * k[7])


@_jit
def _rk4(P, x, h, k1, phase, u_y):
    """simulate._rk4: one classical RK4 step, every stage in ``phase`` (8-tuples in and out)."""
    hh = 0.5 * h
    k2 = _f(P, _axpy(x, hh, k1), phase, u_y)[0]
    k3 = _f(P, _axpy(x, hh, k2), phase, u_y)[0]
    k4 = _f(P, _axpy(x, h, k3), phase, u_y)[0]
    c = h / 6.0
    return (x[0] + c * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
            x[1] + c * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
            x[2] + c * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
            x[3] + c * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
            x[4] + c * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
            x[5] + c * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
            x[6] + c * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]),
            x[7] + c * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]))


@_jit
def _hermite(y0, y1, d0, d1, h, s):
    """simulate._hermite."""
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * h * d0
            + (-2 * s3 + 3 * s2) * y1 + (s3 - s2) * h * d1)


@_jit
def _hermite_root(y0, y1, d0, d1, h, target):
    """simulate._hermite_root (bisection)."""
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


@_jit
def _interp(x0, x1, k0, k1, h, s):
    """simulate._interp_state (8-tuples)."""
    return (_hermite(x0[0], x1[0], k0[0], k1[0], h, s), _hermite(x0[1], x1[1], k0[1], k1[1], h, s),
            _hermite(x0[2], x1[2], k0[2], k1[2], h, s), _hermite(x0[3], x1[3], k0[3], k1[3], h, s),
            _hermite(x0[4], x1[4], k0[4], k1[4], h, s), _hermite(x0[5], x1[5], k0[5], k1[5], h, s),
            _hermite(x0[6], x1[6], k0[6], k1[6], h, s), _hermite(x0[7], x1[7], k0[7], k1[7], h, s))


@_jit_inline
def _grow(a, n):
    """``a`` with at least one free row after ``n`` used rows (doubling)."""
    if n < a.shape[0]:
        return a
    b = np.empty((2 * a.shape[0] + 8, a.shape[1]))
    b[:n] = a[:n]
    return b


@_jit
def _push(ev, nev, kind, t, a1, a2, x):
    ev = _grow(ev, nev)
    ev[nev, 0], ev[nev, 1], ev[nev, 2], ev[nev, 3] = kind, t, a1, a2
    for i in range(8):
        ev[nev, 4 + i] = x[i]
    return ev, nev + 1


@_jit_inline
def _sample(P, tr, ntr, t, x, ten):
    tr = _grow(tr, ntr)
    tr[ntr, 0] = t
    for i in range(8):
        tr[ntr, 1 + i] = x[i]
    tr[ntr, 9] = ten
    ph = _phase(P, x[0])
    tr[ntr, 10] = ph
    c = _centre_call(P, x[0], x[1], ph)
    tr[ntr, 11] = c[0] + x[2]
    tr[ntr, 12] = c[1] + x[3]
    return tr, ntr + 1


@_jit
def _run(P, xt, kt, t, t_end, dt, u_y, ev, nev, tr, ntr, rs, record, grow):
    """simulate._simulate_rk4 from (t, xt, kt = dx/dt at xt; 8-tuples) to t_end.

    Events go to ``ev`` (rows [kind, t, a1, a2, x]); with ``record`` every step is sampled into
    ``tr`` and the recorder state ``rs`` = [running peak tension in the transition, centre height
    at the last transition exit (NaN: none), row of the pending bottom (-1: none)] is kept as
    simulate.EventRecorder does: a bottom row gets its peak tension (a2) when its transition ends.
    Without ``grow`` the event buffer is never reallocated: the run returns ST_FULL before a step
    that might overflow it (the caller drains it and continues; that changes no value).
    Returns (t, xt, kt, nev, ntr, status, ev, tr).
    """
    xa = np.empty(8)                  # array scratch for the (rare) velocity reset
    xb = np.empty(8)
    tb, TB, TL = P[_TBOT], P[_TB], P[_TL]
    status = ST_OK
    while t < t_end - 1e-12:
        if not grow and nev + 3 > ev.shape[0]:
            status = ST_FULL
            break
        h = min(dt, t_end - t)
        phase = _phase(P, xt[0])
        x1 = _rk4(P, xt, h, kt, phase, u_y)
        boundary = np.nan
        if (xt[0] < TB) != (x1[0] < TB):
            boundary = TB
        elif (xt[0] < TL) != (x1[0] < TL):
            boundary = TL
        apex_dead = False
        if not math.isnan(boundary):
            hs = h * (boundary - xt[0]) / (x1[0] - xt[0])
            xs = _rk4(P, xt, hs, kt, phase, u_y)
            for _ in range(6):
                if abs(xs[0] - boundary) < 1e-13 or xs[4] == 0.0:
                    break
                hs -= (xs[0] - boundary) / xs[4]
                xs = _rk4(P, xt, hs, kt, phase, u_y)
            direction = 1.0 if x1[0] > xt[0] else -1.0
            _store(xa, xs)
            xa[0] = boundary - direction * 1e-12
            _switch_velocity(P, xa, boundary + direction * 1e-12, xb)
            x1 = _tup(xb)
            h = hs
        k1n, ten = _f(P, x1, -1, u_y)
        if not math.isnan(boundary):
            after = _phase(P, x1[0])
            ev, nev = _push(ev, nev, EV_SWITCH, t + h, phase, after, x1)
            if record:
                if phase == 1:
                    pend = int(rs[2])
                    if pend >= 0:
                        ev[pend, 3] = max(rs[0], ev[pend, 2])
                        rs[2] = -1.0
                    c = _centre_call(P, x1[0], x1[1], after)
                    rs[1] = c[1] + x1[3]
                if after == 1:
                    rs[0] = -np.inf
        else:
            # simulate.scan_step: bottom and apex strictly inside the step
            if (xt[0] < tb) != (x1[0] < tb):
                s = _hermite_root(xt[0], x1[0], kt[0], k1n[0], h, tb)
                xe = _interp(xt, x1, kt, k1n, h, s)
                ten_b = _f_call(P, xe, -1, u_y)[1]
                ev, nev = _push(ev, nev, EV_BOTTOM, t + s * h, ten_b, np.nan, xe)
                if record:
                    rs[2] = nev - 1            # replaces an earlier pending bottom, as EventRecorder
            if (xt[4] > 0) != (x1[4] > 0) and xt[4] != 0.0:
                s = _hermite_root(xt[4], x1[4], kt[4], k1n[4], h, 0.0)
                xe = _interp(xt, x1, kt, k1n, h, s)
                ph = _phase(P, xe[0])
                c = _centre_call(P, xe[0], xe[1], ph)
                y = c[1] + xe[3]
                ev, nev = _push(ev, nev, EV_APEX, t + s * h, y, y - rs[1], xe)
                apex_dead = ph == 1
        t = t + h
        xt, kt = x1, k1n
        if record:
            tr, ntr = _sample(P, tr, ntr, t, xt, ten)
            if _phase(P, xt[0]) == 1:
                rs[0] = max(rs[0], ten)
        if xt[0] <= 0.0 and xt[4] <= 0.0:
            status = ST_REWOUND_RIGHT
        elif xt[0] >= P[_TEND] and xt[4] >= 0.0:
            status = ST_REWOUND_LEFT
        elif apex_dead:
            status = ST_DEAD
        if status != ST_OK:
            ev, nev = _push(ev, nev, EV_STOP, t, status, 0.0, xt)
            break
    return t, xt, kt, nev, ntr, status, ev, tr


@_jit
def _tick(P, x, t, t_end, dt, u_y, ev, rs):
    """The per-tick entry: x (array) advanced in place, k recomputed at the start with this
    tick's u_y, no recording, no allocation. Returns (t reached, events in ev, status)."""
    xt = _tup(x)
    kt = _f_call(P, xt, -1, u_y)[0]
    rs[0], rs[1], rs[2] = -np.inf, np.nan, -1.0
    t, xt, kt, nev, _, status, _, _ = _run(P, xt, kt, t, t_end, dt, u_y, ev, 0, ev, 0, rs,
                                           False, False)
    _store(x, xt)
    return t, nev, status


@_jit
def _zoh(P, x, t0, tick, u_seq, dt):
    """len(u_seq) ticks of length ``tick`` from t0, u_y = u_seq[i] on [t0 + i tick, t0 + (i+1)
    tick]: the same values as calling _tick once per tick. Returns (t, status, events)."""
    ev = np.empty((64, _EVW))
    rs = np.array([-np.inf, np.nan, -1.0])
    nev = 0
    t = t0
    status = ST_OK
    for i in range(u_seq.shape[0]):
        xt = _tup(x)
        kt = _f_call(P, xt, -1, u_seq[i])[0]
        t, xt, kt, nev, _, status, ev, _ = _run(P, xt, kt, t0 + i * tick, t0 + (i + 1) * tick, dt,
                                                u_seq[i], ev, nev, ev, 0, rs, False, True)
        _store(x, xt)
        if status != ST_OK:
            break
    return t, status, ev[:nev]


@_jit
def _simulate(P, x, t, t_end, dt, u_y, n_hint):
    """The whole run of simulate._simulate_rk4 with its recorder."""
    xt = _tup(x)
    kt, ten = _f_call(P, xt, -1, u_y)
    tr = np.empty((n_hint, _TRW))
    ev = np.empty((64, _EVW))
    tr, ntr = _sample(P, tr, 0, t, xt, ten)
    rs = np.array([-np.inf, np.nan, -1.0])
    if _phase(P, xt[0]) == 1:
        rs[0] = ten
    t, xt, kt, nev, ntr, status, ev, tr = _run(P, xt, kt, t, t_end, dt, u_y, ev, 0, tr, ntr, rs,
                                               True, True)
    _store(x, xt)
    pend = int(rs[2])
    if pend >= 0:                         # run ended inside a transition after the bottom
        ev[pend, 3] = max(rs[0], ev[pend, 2])
    return t, status, ev[:nev], tr[:ntr]


# ================================================================================================
# Python API


class Event(NamedTuple):
    """One event of a propagation.

    ``kind``: ``'switch'`` (``data``: ``before``, ``after`` as :class:`Phase`; ``x`` after the
    velocity reset), ``'bottom'`` (θ = θ_b + π/2; ``data``: ``tension`` [N] there), ``'apex'``
    (θ̇ = 0; ``data``: ``y``, the centre height [m], ``side``) or ``'stop'`` (``data``:
    ``status``, ``reason`` as in :class:`~yoyo.observer.analytic.trajectory.Trajectory`). Units: s, rad, m.
    """

    kind: str
    t: float
    x: np.ndarray
    data: dict


_F64 = np.dtype(np.float64)


def _state(x, copy: bool = False) -> np.ndarray:
    a = np.array(x, dtype=float) if copy else np.ascontiguousarray(x, dtype=float)
    if a.shape != (8,):
        raise ValueError(f"x: expected the 8-vector state {STATE_NAMES}, got shape {a.shape}")
    return a


def _events(rows: np.ndarray, P: np.ndarray) -> tuple[Event, ...]:
    out = []
    for row in rows:
        kind, t, a1, a2, x = int(row[0]), float(row[1]), float(row[2]), float(row[3]), row[4:].copy()
        if kind == EV_SWITCH:
            out.append(Event("switch", t, x, {"before": Phase(int(a1)), "after": Phase(int(a2))}))
        elif kind == EV_BOTTOM:
            out.append(Event("bottom", t, x, {"tension": a1}))
        elif kind == EV_APEX:
            side = Phase(int(_phase(P, x[0]))).name.lower()
            out.append(Event("apex", t, x, {"y": a1, "side": side}))
        else:
            status, reason = _REASONS[int(a1)]
            out.append(Event("stop", t, x, {"status": status, "reason": reason}))
    return tuple(out)


class FastModel:
    """Compiled fixed-step propagator of the θ_s-held model (see module doc).

    Parameters
    ----------
    params : YoyoParams
        The yo-yo as the model believes it (``Config.model_params``).
    model : ModelConfig
        Must have ``theta_s='held'``; ``variant``, ``left_length``, ``switch`` are honoured and
        ``dt`` is the default step.
    hand : HandConfig
        ``mode`` ``'fixed'`` or ``'force'`` (holding servo plus the pull ``u_y`` of each call).

    Raises
    ------
    ValueError
        For ``theta_s='free'`` or a hand mode other than fixed/force.
    """

    def __init__(self, params: YoyoParams, model: ModelConfig, hand: HandConfig):
        self._bind(YoyoModel(params, model, hand), model.dt)

    @classmethod
    def from_model(cls, model: YoyoModel, dt: float = 5e-4) -> FastModel:
        """The fast twin of an existing :class:`YoyoModel` (same parameters and options)."""
        self = cls.__new__(cls)
        self._bind(model, dt)
        return self

    def _bind(self, model: YoyoModel, dt: float) -> None:
        self.model = model
        self.P = _pack(model)
        self.dt = float(dt)
        self._ev = np.empty((32, _EVW))   # per-tick event buffer (drained when full)
        self._rs = np.empty(3)
        self._k = np.empty(8)

    @property
    def spool(self):
        return self.model.spool

    def initial_state(self) -> np.ndarray:
        """Fully wound at rest, hand at its rest height (:meth:`YoyoModel.initial_state`)."""
        return np.array(self.model.initial_state(), dtype=float)

    def deriv(self, x, u_y: float = 0.0, phase: Phase | None = None) -> np.ndarray:
        """dx/dt (8 floats) at state x with the pull u_y [N]; ``phase`` pins the constraint set."""
        out = np.empty(8)
        _accel(self.P, _state(x), -1 if phase is None else int(phase), float(u_y), out)
        return out

    @property
    def friction(self) -> float:
        """The spin friction e the kernels use [N s/rad] (settable: an adaptive observer's
        estimate; the Python ``model`` keeps its own)."""
        return float(self.P[_E])

    @friction.setter
    def friction(self, e: float) -> None:
        self.P[_E] = float(e)

    def tension(self, x, u_y: float = 0.0) -> float:
        """String tension [N] at state x (what the hand's force sensor sees)."""
        return float(_accel(self.P, _state(x), -1, float(u_y), self._k))

    def advance(self, x: np.ndarray, t0: float, t1: float, u_y: float = 0.0,
                dt: float | None = None) -> tuple[Event, ...]:
        """Advance ``x`` (float64 array of 8, modified in place) from t0 to t1, pull u_y held.

        The observer's per-tick call, with the least overhead (no copy). Steps of at most
        ``dt`` (default ``model.dt``), shortened to land on phase switches. A ``'stop'`` event
        (string rewound fully, or dead at the bottom) ends the call early: its ``t`` is where
        ``x`` was left.

        Returns
        -------
        tuple of Event
            The events in time order (usually empty).
        """
        if not (type(x) is np.ndarray and x.dtype == _F64 and x.shape == (8,)):
            raise TypeError("x: expected a float64 numpy array of shape (8,) (use propagate() "
                            "for other sequences)")
        t, t1, dt, u_y = float(t0), float(t1), float(dt or self.dt), float(u_y)
        events: tuple[Event, ...] = ()
        while True:
            t, nev, status = _tick(self.P, x, t, t1, dt, u_y, self._ev, self._rs)
            if nev:
                events += _events(self._ev[:nev], self.P)
            if status != ST_FULL:
                return events

    def propagate(self, x, t0: float, t1: float, dt: float | None = None, u_y: float = 0.0
                  ) -> tuple[np.ndarray, tuple[Event, ...]]:
        """Propagate x from t0 to t1 with the pull u_y held (one tick, or more); x is not changed.

        Returns
        -------
        (x_new, events)
            The 8-vector at t1 (or where a ``'stop'`` event ended the run) and the events.
        """
        xn = _state(x, copy=True)
        return xn, self.advance(xn, t0, t1, u_y, dt)

    def propagate_zoh(self, x, t0: float, tick: float, u_seq, dt: float | None = None
                      ) -> tuple[np.ndarray, tuple[Event, ...]]:
        """``len(u_seq)`` ticks of length ``tick`` [s] from t0, the pull zero-order held:
        u_y = u_seq[i] on [t0 + i tick, t0 + (i + 1) tick]. The same numbers as calling
        :meth:`advance` tick by tick, in one compiled call (for feed-forward horizons and
        benchmarks)."""
        xn = _state(x, copy=True)
        u = np.ascontiguousarray(u_seq, dtype=float)
        _, _, ev = _zoh(self.P, xn, float(t0), float(tick), u, float(dt or self.dt))
        return xn, _events(ev, self.P)

    def step(self, x, t: float, h: float, u_y: float = 0.0) -> np.ndarray:
        """x after one RK4 step of length h from t (split where it crosses a phase switch, the
        reset applied; events dropped; a new array)."""
        return self.propagate(x, t, t + h, h, u_y)[0]

    def simulate(self, duration: float, *, x0=None, t0: float = 0.0, dt: float | None = None,
                 u_y: float = 0.0) -> Trajectory:
        """A whole run like ``simulate(model, duration, method='rk4', dt=dt)``, u_y constant."""
        return simulate_fast(self, duration, x0=x0, t0=t0, dt=dt, u_y=u_y)


def simulate_fast(model: FastModel | YoyoModel, duration: float, *, x0=None, t0: float = 0.0,
                  dt: float | None = None, u_y: float | None = None) -> Trajectory:
    """The compiled counterpart of ``simulate(model, duration, method='rk4', dt=dt)``.

    Parameters
    ----------
    model : FastModel or YoyoModel
        θ_s held, hand fixed or force.
    duration : float
        Simulated time [s].
    x0 : sequence of 8 floats, optional
        Start state (default: fully wound, at rest).
    dt : float, optional
        Fixed step [s] (default: ``FastModel.dt``, 0.5 ms for a YoyoModel as in ``simulate``).
    u_y : float, optional
        Constant control pull [N] (force hand; default ``model.u_y`` of a YoyoModel, else 0).

    Returns
    -------
    Trajectory
        Samples at every step, ``bottoms``, ``apexes``, ``switches``, ``status`` and ``reason``,
        with the same content as the Python ``'rk4'`` path.
    """
    if isinstance(model, YoyoModel):
        ym, P, dt = model, _pack(model), dt or 5e-4
        u = model.u_y if u_y is None else u_y
    else:
        ym, P, dt = model.model, model.P, dt or model.dt
        u = 0.0 if u_y is None else u_y
    x = np.array(ym.initial_state() if x0 is None else x0, dtype=float)
    n_hint = int(duration / dt) + 64
    _, status, ev, tr = _simulate(P, x, float(t0), float(t0 + duration), float(dt), float(u), n_hint)
    bottoms, apexes, switches = [], [], []
    for row in ev:
        kind = int(row[0])
        if kind == EV_SWITCH:
            switches.append({"t": float(row[1]), "from": Phase(int(row[2])).name.lower(),
                             "to": Phase(int(row[3])).name.lower()})
        elif kind == EV_BOTTOM and not math.isnan(row[3]):
            bottoms.append({"t": float(row[1]), "theta_dot": float(row[8]), "tension": float(row[2]),
                            "peak_tension": float(row[3])})
        elif kind == EV_APEX:
            apexes.append({"t": float(row[1]), "y": float(row[2]),
                           "climb": None if math.isnan(row[3]) else float(row[3]), "theta": float(row[4]),
                           "side": Phase(int(_phase(P, row[4]))).name.lower()})
    st, reason = _REASONS[int(status)]
    return Trajectory(t=tr[:, 0].copy(), x=tr[:, 1:9].copy(), phase=tr[:, 10].astype(int),
                      tension=tr[:, 9].copy(), centre=tr[:, 11:13].copy(), bottoms=bottoms,
                      apexes=apexes, switches=switches, status=st, reason=reason)


def warm_up() -> float:
    """Compile (or load from the cache) every kernel; returns the seconds it took."""
    import time

    from yoyo.config import load_config

    t0 = time.perf_counter()
    for mode in ("fixed", "force"):
        cfg = load_config(overrides=["model.theta_s=held", f"hand.mode={mode}"])
        fm = FastModel(cfg.model_params, cfg.model, cfg.hand)
        fm.simulate(0.01)
        fm.propagate(fm.initial_state(), 0.0, 1e-3)
        fm.propagate_zoh(fm.initial_state(), 0.0, 1e-3, [0.0])
        fm.deriv(fm.initial_state())
        fm.tension(fm.initial_state())
    return time.perf_counter() - t0
