r"""The numba kernels of :mod:`yoyo.observer.analytic.compiled` (θ_s held, hand fixed or force).

The model's parameters travel as one float64 vector ``P`` (layout: the ``P_*`` indices; filled
from a :class:`~yoyo.observer.analytic.dynamics.YoyoModel` by ``compiled.FastModel``), the state as
an 8-tuple or an 8-array in the order of :data:`~yoyo.observer.analytic.dynamics.STATE_NAMES`.
Events come back as rows [kind (``EV_*``), t, a1, a2, x0..x7] of a float64 array, whole-run
samples as rows [t, x0..x7, tension, phase, centre x, centre y]; a run ends with a status ``ST_*``.
Units: SI (s, rad, m, kg, N).

Entry points (called from Python): :func:`phase_index`, :func:`accel`, :func:`jacobian`, :func:`run_tick`,
:func:`run_zoh` and :func:`run_simulate`. Every kernel of the propagator is in this one file on
purpose: numba's cache (``cache=True``, next to this file in ``__pycache__``) is invalidated only by
a change of the file a kernel is defined in, and a kernel carries compiled copies of the kernels it
calls, so a kernel calling one cached from another file could run stale code after an edit there.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["P_M", "P_MT", "P_J", "P_JS", "P_E", "P_C", "P_G", "P_R", "P_RS", "P_L", "P_KW", "P_TB",
           "P_TL", "P_TEND", "P_TBOT", "P_LEFT_PAPER", "P_FORCE", "P_FF", "P_KP", "P_KD", "P_Y0",
           "P_SMOOTH", "P_KC", "P_SWING", "P_SIZE", "EV_SWITCH", "EV_BOTTOM", "EV_APEX", "EV_STOP",
           "EV_EDGE", "EV_TICK", "EV_WIDTH",
           "SAMPLE_WIDTH", "ST_OK", "ST_REWOUND_RIGHT", "ST_REWOUND_LEFT", "ST_DEAD", "ST_FULL",
           "phase_index", "accel", "jacobian", "switch_velocity", "run_tick", "run_zoh", "run_replay",
           "run_simulate"]

# -- packed parameters (float64 vector P) --------------------------------------------------------
P_M, P_MT, P_J, P_JS, P_E, P_C, P_G = 0, 1, 2, 3, 4, 5, 6
P_R, P_RS, P_L, P_KW, P_TB, P_TL, P_TEND, P_TBOT = 7, 8, 9, 10, 11, 12, 13, 14
P_LEFT_PAPER, P_FORCE, P_FF, P_KP, P_KD, P_Y0, P_SMOOTH, P_KC = 15, 16, 17, 18, 19, 20, 21, 22
P_SWING = 23                # 1: theta_s free in the transition (model.theta_s = transition)
P_SIZE = 24

# -- event rows: [kind, t, a1, a2, x0..x7] -------------------------------------------------------
EV_SWITCH, EV_BOTTOM, EV_APEX, EV_STOP = 0, 1, 2, 3
#: rows of run_replay's log beside the events: a Φ piece edge reached, a tick's end
EV_EDGE, EV_TICK = 10, 11
EV_WIDTH = 12
# -- sample rows: [t, x0..x7, tension, phase, centre x, centre y] --------------------------------
SAMPLE_WIDTH = 13
# -- status ---------------------------------------------------------------------------------------
ST_OK, ST_REWOUND_RIGHT, ST_REWOUND_LEFT, ST_DEAD, ST_FULL = 0, 1, 2, 3, 4

# ================================================================================================
# Kernels (each mirrors the Python function named in its docstring). The hot path keeps the state
# in 8-tuples (registers, no array reference counting); error_model="numpy" drops the
# ZeroDivisionError checks (the divisors here are masses and step lengths, never zero) and
# changes no value. No fastmath: the operation order is that of the Python code, on purpose.

_jit = njit(cache=True, error_model="numpy")
_jit_inline = njit(cache=True, error_model="numpy", inline="always")
#: the entry points a Python caller runs for long (a tick, a horizon) release the GIL meanwhile,
#: so that the on-line re-identification's worker thread (observer/online.py) does not hold up
#: the robot's tick while it propagates (and the other way round); the numbers are the same
_jit_nogil = njit(cache=True, error_model="numpy", nogil=True)


@_jit_inline
def phase_index(P, th):
    """Spool.phase."""
    if th < P[P_TB]:
        return 0
    if th < P[P_TL]:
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
        a = ths - (th - P[P_TB])
        Nx, Ny = math.cos(a), math.sin(a)
        Px, Py = -Ny, Nx
        r, l = P[P_R], P[P_L]
        return (l * ux + r * Nx, l * uy + r * Ny,
                -r * Px, -r * Py,
                l * nx + r * Px, l * ny + r * Py,
                -r * Nx, -r * Ny,
                r * Nx, r * Ny,
                -l * ux - r * Nx, -l * uy - r * Ny, r)
    k = P[P_KW]
    if phase == 0:
        R = P[P_RS] - k * th
        L = P[P_RS] * th - 0.5 * k * th * th
        dL, dR, ddL = R, -k, -k
        sg = 1.0
    else:
        tl = th - P[P_TL]
        if P[P_LEFT_PAPER] != 0.0:
            L = P[P_L] - (P[P_R] * tl - 0.5 * k * tl * tl)
            R = P[P_R] + k * tl
            dL, dR, ddL = -P[P_R] + k * tl, k, k
        else:
            R = P[P_R] + k * tl
            L = P[P_L] - (P[P_R] * tl + 0.5 * k * tl * tl)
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
    m, kc = P[P_M], P[P_KC]
    Mout[0, 0] = P[P_J] + m * (ax * ax + ay * ay)
    Mout[0, 1] = -kc + m * (ax * sx + ay * sy)
    Mout[0, 2] = m * ax
    Mout[0, 3] = m * ay
    Mout[1, 1] = kc + P[P_JS] + m * (sx * sx + sy * sy)
    Mout[1, 2] = m * sx
    Mout[1, 3] = m * sy
    Mout[2, 2] = m + P[P_MT]
    Mout[2, 3] = 0.0
    Mout[3, 3] = m + P[P_MT]
    for i in range(4):
        for j in range(i):
            Mout[i, j] = Mout[j, i]


@_jit_inline
def _solve3(a, b, c, d, e, f, r0, r1, r2):
    """dynamics.solve3: the symmetric system [[a, b, c], [b, d, e], [c, e, f]] x = r (Cramer)."""
    m0, m1, m2 = d * f - e * e, b * f - c * e, b * e - c * d
    det = a * m0 - b * m1 + c * m2
    return ((r0 * m0 - b * (r1 * f - e * r2) + c * (r1 * e - d * r2)) / det,
            (a * (r1 * f - e * r2) - r0 * m1 + c * (b * r2 - c * r1)) / det,
            (a * (d * r2 - e * r1) - b * (b * r2 - c * r1) + r0 * m2) / det)


@_jit
def _f_swing(P, x, ax, ay, sx, sy, bx, by, gx, gy, M00, f0, u_y):
    """:func:`_f` in the transition with ``model.theta_s = transition``: θ_s free too
    (YoyoModel.free_in)."""
    m, g, kc = P[P_M], P[P_G], P[P_KC]
    ths, yt, thsd, ytd = x[1], x[3], x[5], x[7]
    M01 = -kc + m * (ax * sx + ay * sy)
    M11 = kc + P[P_JS] + m * (sx * sx + sy * sy)
    f1 = -P[P_C] * thsd + sx * gx + sy * gy
    a3 = 0.0
    if P[P_FORCE] != 0.0:
        M03, M13, M33 = m * ay, m * sy, m + P[P_MT]
        Fy = P[P_FF] + P[P_KP] * (P[P_Y0] - yt) - P[P_KD] * ytd + u_y
        f3 = Fy - P[P_MT] * g + gy
        a0, a1, a3 = _solve3(M00, M01, M03, M11, M13, M33, f0, f1, f3)
    else:
        det = M00 * M11 - M01 * M01
        a0 = (M11 * f0 - M01 * f1) / det
        a1 = (M00 * f1 - M01 * f0) / det
    px = ax * a0 + sx * a1 + bx
    py = ay * a0 + sy * a1 + a3 + by
    ten = m * (py + g) * math.cos(ths) - m * px * math.sin(ths)
    return (x[4], x[5], x[6], x[7], a0, a1, 0.0, a3), ten


@_jit_inline
def _f(P, x, phase, u_y):
    """YoyoModel.accelerations with θ (and, force hand, y_t) free: (dx/dt as an 8-tuple, tension).

    ``phase`` < 0: the phase θ lies in."""
    if phase < 0:
        phase = phase_index(P, x[0])
    th, ths, yt, thd, thsd, ytd = x[0], x[1], x[3], x[4], x[5], x[7]
    (_cx, _cy, ax, ay, sx, sy, aax, aay, asx, asy, ssx, ssy, R) = _centre(P, th, ths, phase)
    m, g = P[P_M], P[P_G]
    bx = aax * thd * thd + 2.0 * asx * thd * thsd + ssx * thsd * thsd
    by = aay * thd * thd + 2.0 * asy * thd * thsd + ssy * thsd * thsd
    gx, gy = -m * bx, -m * (g + by)
    M00 = P[P_J] + m * (ax * ax + ay * ay)
    f0 = -R * P[P_E] * thd + ax * gx + ay * gy
    if P[P_SWING] != 0.0 and phase == 1:
        return _f_swing(P, x, ax, ay, sx, sy, bx, by, gx, gy, M00, f0, u_y)
    a3 = 0.0
    if P[P_FORCE] != 0.0:
        M03 = m * ay
        M33 = m + P[P_MT]
        Fy = P[P_FF] + P[P_KP] * (P[P_Y0] - yt) - P[P_KD] * ytd + u_y
        f3 = Fy - P[P_MT] * g + gy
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
def accel(P, x, phase, u_y, out):
    """Array form of :func:`_f`: dx/dt into ``out``; returns the tension."""
    k, ten = _f_call(P, _tup(x), phase, u_y)
    _store(out, k)
    return ten


@_jit
def jacobian(P, x, phase, u_y, idx, A):
    """Propagator.jacobian's central differences, in one call: A[r, j] = ∂f_idx[r] / ∂x_idx[j] at
    x (array) with the phase pinned, into the top-left n x n block of A (n = len(idx)); the same
    steps, operations and order as the Python loop over :func:`accel`."""
    n = idx.shape[0]
    for j in range(n):
        i = idx[j]
        h = 1e-6 * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        fp = _f_call(P, _tup(xp), phase, u_y)[0]
        fm = _f_call(P, _tup(xm), phase, u_y)[0]
        for r in range(n):
            A[r, j] = (fp[idx[r]] - fm[idx[r]]) / (2 * h)


@_jit
def _solve_free(A, b, nf):
    """model._solve for the 1x1 / 2x2 free blocks."""
    if nf == 1:
        return b[0] / A[0, 0], 0.0
    a, bb, c, d = A[0, 0], A[0, 1], A[1, 0], A[1, 1]
    det = a * d - bb * c
    return (d * b[0] - bb * b[1]) / det, (a * b[1] - c * b[0]) / det


@_jit
def _quadratic_form(M, v, idx):
    """Σ v[i] M[i, j] v[j] over i, j in ``idx`` (summed in that order)."""
    acc = 0.0
    for i in idx:
        for j in idx:
            acc += v[i] * M[i, j] * v[j]
    return acc


@_jit
def _free_momenta(M, v, free, nf):
    """The momenta (M v)_i of the ``nf`` free coordinates i in ``free``."""
    pF = np.empty(nf)
    for a in range(nf):
        i = free[a]
        acc = 0.0
        for j in range(4):
            acc += M[i, j] * v[j]
        pF[a] = acc
    return pF


@_jit
def _free_block(M, v, pF, free, pres, nf):
    """(M_FF, p_F - M_FP v_P): the free block of M and the momenta left to the free velocities."""
    MFF = np.empty((nf, nf))
    for a in range(nf):
        for b in range(nf):
            MFF[a, b] = M[free[a], free[b]]
    rhs = np.empty(nf)
    for a in range(nf):
        i = free[a]
        acc = 0.0
        for j in pres:
            acc += M[i, j] * v[j]
        rhs[a] = pF[a] - acc
    return MFF, rhs


@_jit
def _energy_root(v0, w, qc, theta_dot):
    """The free velocities v0 + s w on T2 - T0 = h_b, s the root giving the θ̇ nearest
    ``theta_dot`` (``qc``: the constant term of that quadratic in s). Returns
    (found, v_F0, v_F1); not found when the quadratic has no real root."""
    qa = 0.5 * w[0]
    qb = v0[0]
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        return False, 0.0, 0.0
    sq = math.sqrt(disc)
    best0 = v0[0] + (-qb + sq) / (2 * qa) * w[0]
    best1 = v0[1] + (-qb + sq) / (2 * qa) * w[1]
    s2 = (-qb - sq) / (2 * qa)
    alt0 = v0[0] + s2 * w[0]
    if abs(alt0 - theta_dot) < abs(best0 - theta_dot):
        best0 = alt0
        best1 = v0[1] + s2 * w[1]
    return True, best0, best1


@_jit
def _kinetic_split(P, x):
    """YoyoModel.kinetic_split: (a, b, c), the kinetic energy a θ̇² + b θ̇ + c."""
    M = np.empty((4, 4))
    _mass(P, x, phase_index(P, x[0]), M)
    b = c = 0.0
    for i in range(1, 4):
        b += M[0, i] * x[4 + i]
        for j in range(1, 4):
            c += x[4 + i] * M[i, j] * x[4 + j]
    return 0.5 * M[0, 0], b, 0.5 * c


@_jit
def _switch_velocity(P, xb, theta_new, out):
    """YoyoModel.switch_velocity, with its exit from the transition when ``model.theta_s =
    transition`` (YoyoModel._leave_transition): the string angle back to 0, the held switch, θ̇
    set to the kinetic energy before."""
    if P[P_SWING] != 0.0 and phase_index(P, xb[0]) == 1:
        a, b, c = _kinetic_split(P, xb)
        kinetic = (a * xb[4] + b) * xb[4] + c
        x = xb.copy()
        x[1] = x[5] = 0.0
        _switch_velocity_held(P, x, theta_new, out)
        a, b, c = _kinetic_split(P, out)
        disc = b * b - 4.0 * a * (c - kinetic)
        if disc >= 0.0:
            r1, r2 = (-b + math.sqrt(disc)) / (2.0 * a), (-b - math.sqrt(disc)) / (2.0 * a)
            out[4] = r1 if abs(r1 - out[4]) <= abs(r2 - out[4]) else r2
        return
    _switch_velocity_held(P, xb, theta_new, out)


@_jit
def switch_velocity(P, xb, theta_new, out):
    """:func:`_switch_velocity` for a Python caller (the observer's saltation matrices): out =
    the state after the reset at a phase boundary, xb the state just before it."""
    _switch_velocity(P, xb, theta_new, out)


@_jit
def _switch_velocity_held(P, xb, theta_new, out):
    """YoyoModel.switch_velocity: out = the state after the reset at a phase boundary.

    ``smooth``: the momenta of the free coordinates other than θ and the Jacobi energy T2 - T0
    are kept across the switch (v_F = v0 + s w, s from a quadratic); ``continuous``: v kept."""
    for i in range(8):
        out[i] = xb[i]
    out[0] = theta_new
    if P[P_SMOOTH] == 0.0:
        return
    Mb = np.empty((4, 4))
    Ma = np.empty((4, 4))
    _mass(P, xb, phase_index(P, xb[0]), Mb)
    _mass(P, out, phase_index(P, out[0]), Ma)
    v = xb[4:8].copy()
    if P[P_FORCE] != 0.0:
        nf = 2
        free = np.array([0, 3])
        pres = np.array([1, 2])
    else:
        nf = 1
        free = np.array([0])
        pres = np.array([1, 2, 3])
    pF = _free_momenta(Mb, v, free, nf)
    h_b = 0.5 * _quadratic_form(Mb, v, free) - 0.5 * _quadratic_form(Mb, v, pres)
    MFF, rhs = _free_block(Ma, v, pF, free, pres, nf)
    rhs[0] = 0.0
    v00, v01 = _solve_free(MFF, rhs, nf)
    e0 = np.zeros(nf)
    e0[0] = 1.0
    w0, w1 = _solve_free(MFF, e0, nf)
    v0 = np.array([v00, v01])
    w = np.array([w0, w1])
    T0 = 0.5 * _quadratic_form(Ma, v, pres)
    qc = 0.5 * _quadratic_form(MFF, v0, np.arange(nf)) - T0 - h_b
    found, best0, best1 = _energy_root(v0, w, qc, v[0])
    if not found:
        return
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
    ph = phase_index(P, x[0])
    tr[ntr, 10] = ph
    c = _centre_call(P, x[0], x[1], ph)
    tr[ntr, 11] = c[0] + x[2]
    tr[ntr, 12] = c[1] + x[3]
    return tr, ntr + 1


@_jit
def _sample_tension(tr, ntr, t, ten):
    """:func:`_sample`'s time and tension only (the drop fit's force model needs no more)."""
    tr = _grow(tr, ntr)
    tr[ntr, 0] = t
    tr[ntr, 1] = ten
    return tr, ntr + 1


@_jit
def _run(P, xt, kt, t, t_end, dt, u_y, ev, nev, tr, ntr, rs, record, grow, full=True):
    """simulate._simulate_rk4 from (t, xt, kt = dx/dt at xt; 8-tuples) to t_end.

    Events go to ``ev`` (rows [kind, t, a1, a2, x]); with ``record`` every step is sampled into
    ``tr`` (rows of :func:`_sample`, or without ``full`` only [t, tension]) and the recorder
    state ``rs`` = [running peak tension in the transition, centre height at the last
    transition exit (NaN: none), row of the pending bottom (-1: none)] is kept as
    simulate.EventRecorder does: a bottom row gets its peak tension (a2) when its transition ends.
    Without ``grow`` the event buffer is never reallocated: the run returns ST_FULL before a step
    that might overflow it (the caller drains it and continues; that changes no value).
    Returns (t, xt, kt, nev, ntr, status, ev, tr).
    """
    # One piece on purpose (a numba kernel): this is the per-step loop of every propagation, and
    # the event buffer ``ev`` it may reallocate would have to go in and out of each helper it was
    # split into (re-step onto a boundary, the switch's recording, the in-step scan, the stop
    # test); compiled, that split (inline="always") added calls to the loop, for the same values.
    xa = np.empty(8)                  # array scratch for the (rare) velocity reset
    xb = np.empty(8)
    tb, TB, TL = P[P_TBOT], P[P_TB], P[P_TL]
    status = ST_OK
    while t < t_end - 1e-12:
        if not grow and nev + 3 > ev.shape[0]:
            status = ST_FULL
            break
        h = min(dt, t_end - t)
        phase = phase_index(P, xt[0])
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
            after = phase_index(P, x1[0])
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
                ph = phase_index(P, xe[0])
                c = _centre_call(P, xe[0], xe[1], ph)
                y = c[1] + xe[3]
                ev, nev = _push(ev, nev, EV_APEX, t + s * h, y, y - rs[1], xe)
                apex_dead = ph == 1
        t = t + h
        xt, kt = x1, k1n
        if record:
            if full:
                tr, ntr = _sample(P, tr, ntr, t, xt, ten)
            else:
                tr, ntr = _sample_tension(tr, ntr, t, ten)
            if phase_index(P, xt[0]) == 1:
                rs[0] = max(rs[0], ten)
        if xt[0] <= 0.0 and xt[4] <= 0.0:
            status = ST_REWOUND_RIGHT
        elif xt[0] >= P[P_TEND] and xt[4] >= 0.0:
            status = ST_REWOUND_LEFT
        elif apex_dead:
            status = ST_DEAD
        if status != ST_OK:
            ev, nev = _push(ev, nev, EV_STOP, t, status, 0.0, xt)
            break
    return t, xt, kt, nev, ntr, status, ev, tr


@_jit_nogil
def run_tick(P, x, t, t_end, dt, u_y, ev, rs):
    """The per-tick entry: x (array) advanced in place, k recomputed at the start with this
    tick's u_y, no recording, no allocation. Returns (t reached, events in ev, status)."""
    xt = _tup(x)
    kt = _f_call(P, xt, -1, u_y)[0]
    rs[0], rs[1], rs[2] = -np.inf, np.nan, -1.0
    t, xt, kt, nev, _, status, _, _ = _run(P, xt, kt, t, t_end, dt, u_y, ev, 0, ev, 0, rs,
                                           False, False)
    _store(x, xt)
    return t, nev, status


@_jit_nogil
def run_zoh(P, x, t0, tick, u_seq, dt):
    """len(u_seq) ticks of length ``tick`` from t0, u_y = u_seq[i] on [t0 + i tick, t0 + (i+1)
    tick]: the same values as calling run_tick once per tick. Returns (t, status, events)."""
    ev = np.empty((64, EV_WIDTH))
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


@_jit_nogil
def run_replay(P, x, t, t_ends, us, t_edge, partition, dt):
    """The ILO's replay after a correction in one call: x (array, in place) to t_ends[i] with
    us[i] held, for each i, exactly as the propagator advances one tick at a time: each tick cut
    at the Φ piece edges (every ``partition`` from ``t_edge``), each cut the run_tick calls of
    FastModel.advance_unchecked. Returns (log, t_edge, status): rows [kind, t, a1, a2, x] in the
    order the propagator meets them (the events, EV_EDGE at a piece edge, EV_TICK at a tick's
    end); status != ST_OK: a stop event ended the replay there (the caller replays in Python)."""
    log = np.empty((64, EV_WIDTH))
    ev = np.empty((32, EV_WIDTH))            # run_tick's buffer, as FastModel's
    rs = np.empty(3)
    n = 0
    for i in range(t_ends.shape[0]):
        t_next, u = t_ends[i], us[i]
        while t < t_next - 1e-12:
            t_stop = min(t_next, t_edge)
            t_run, status = t, ST_FULL
            while status == ST_FULL:         # a full event buffer: taken, and run_tick goes on
                t_run, nev, status = run_tick(P, x, t_run, t_stop, dt, u, ev, rs)
                for k in range(nev):
                    log, n = _push(log, n, ev[k, 0], ev[k, 1], ev[k, 2], ev[k, 3], ev[k, 4:])
            if status != ST_OK:
                return log[:n], t_edge, status
            t = t_stop
            if t >= t_edge - 1e-12:
                log, n = _push(log, n, EV_EDGE, t, 0.0, 0.0, x)
                t_edge = t + partition
        log, n = _push(log, n, EV_TICK, t, 0.0, 0.0, x)
    return log[:n], t_edge, ST_OK


@_jit
def run_simulate(P, x, t, t_end, dt, u_y, n_hint, full=True):
    """The whole run of simulate._simulate_rk4 with its recorder; without ``full`` the samples
    are only [t, tension] (the same values: the drop fit's force model needs no more)."""
    xt = _tup(x)
    kt, ten = _f_call(P, xt, -1, u_y)
    tr = np.empty((n_hint, SAMPLE_WIDTH if full else 2))
    ev = np.empty((64, EV_WIDTH))
    if full:
        tr, ntr = _sample(P, tr, 0, t, xt, ten)
    else:
        tr, ntr = _sample_tension(tr, 0, t, ten)
    rs = np.array([-np.inf, np.nan, -1.0])
    if phase_index(P, xt[0]) == 1:
        rs[0] = ten
    t, xt, kt, nev, ntr, status, ev, tr = _run(P, xt, kt, t, t_end, dt, u_y, ev, 0, tr, ntr, rs,
                                               True, True, full)
    _store(x, xt)
    pend = int(rs[2])
    if pend >= 0:                         # run ended inside a transition after the bottom
        ev[pend, 3] = max(rs[0], ev[pend, 2])
    return t, status, ev[:nev], tr[:ntr]
