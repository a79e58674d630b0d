r"""First guesses: the release, the bottoms seen in the data, the string's ringing, and closed-form
guesses of the parameters the solver starts from.

- the release (:func:`detect_release`): the first drop of a held force below the weight;
- the bottoms (:func:`data_bottoms`): the tension pulses of a force log, or the minima of a
  height record;
- the ringing of an elastic string after the release (:func:`ringing_end`) and its mode
  (:func:`string_mode_guess`);
- the parameters (:func:`first_guess`): m from the static weight, r from the depth of the
  bottoms, J from the tension level or the acceleration after the release, then J matched to
  the first bottom's time.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.optimize import brentq, least_squares

from yoyo.observer.identify.problem import (
    BOUND_FACTOR,
    PHYSICAL,
    STRING_MODE,
    Channel,
    Problem,
    noise_from_differences,
    simulate_release,
)

__all__ = ["RELEASE_GUARD", "RING_WINDOW", "RING_FACTOR", "RING_MAX", "PULSE_RISE", "PULSE_MIN_WIDTH",
           "PULSE_MERGE", "DEFAULT_F_S", "DEFAULT_ZETA_S", "detect_release", "bottoms_mocap",
           "bottoms_force", "ringing_end", "string_mode_guess", "data_bottoms", "first_guess", "held_level",
           "held_mass", "FALL_WINDOW"]

#: Samples of the force this close to the release are left out when t0 is fitted [s]: the
#: modelled force steps there from m g to the fall tension, which no smooth fit can place
#: between two samples.
RELEASE_GUARD = 2e-3
#: Ringing after the release (elastic string, :func:`ringing_end`): window [s], threshold
#: (x the noise level), longest span left out [s].
RING_WINDOW = 0.05
RING_FACTOR = 3.0
RING_MAX = 0.5
#: Force pulses (:func:`bottoms_force`): rise above the fall tension [-], shortest pulse [s],
#: pulses closer than this are one [s].
PULSE_RISE = 0.15
PULSE_MIN_WIDTH = 0.01
PULSE_MERGE = 0.2
#: First guesses of the string mode when the data show no ringing [Hz], [-].
DEFAULT_F_S = 30.0
DEFAULT_ZETA_S = 0.05


# ----------------------------------------------------------------------------------------------
# The release and the bottoms


def detect_release(t: np.ndarray, force: np.ndarray) -> tuple[float, bool]:
    """Release time from a force log that may begin with the yo-yo held at rest.

    The held yo-yo reads its weight F_0 (median of the first samples); released, the tension
    drops at once to about F_0 J / (J + m r_s²) (a few to ten percent lower). The release is the
    first drop (3-sample running median) below F_0 by more than 3% of F_0 and 6 noise levels
    before the first rise above F_0 by as much (a bottom pulse): midway between that sample and
    the one before. If there is none, the log starts at the release.

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    force : ndarray
        Force at the hand [N].

    Returns
    -------
    (t0, hold)
        Release time [s] and whether the log begins with a hold.
    """
    n0 = max(5, min(50, t.size // 50))
    F0 = float(np.median(force[:n0]))
    sigma = noise_from_differences(force[: max(n0, 40)])
    thr = max(0.03 * abs(F0), 6.0 * (sigma if math.isfinite(sigma) else 0.0))
    med = force.copy()
    if force.size >= 3:
        med[1:-1] = np.median(np.stack([force[:-2], force[1:-1], force[2:]]), axis=0)
    low = np.flatnonzero(med < F0 - thr)
    high = np.flatnonzero(med > F0 + thr)
    if low.size == 0 or (high.size and high[0] < low[0]) or low[0] < 3:
        return float(t[0]), False
    k = int(low[0])
    return float(0.5 * (t[k - 1] + t[k])), True


def _parabola_peak(t: np.ndarray, v: np.ndarray, k: int) -> float:
    """Time of the vertex of the parabola through samples k-1, k, k+1 [s] (t[k] at an end)."""
    if 0 < k < v.size - 1:
        a, b, c = v[k - 1], v[k], v[k + 1]
        den = a - 2 * b + c
        if den != 0.0:
            return float(t[k] + 0.5 * (a - c) / den * (t[k + 1] - t[k]))
    return float(t[k])


def _runs(mask: np.ndarray, gap: int) -> list[tuple[int, int]]:
    """Index ranges [a, b) where ``mask`` holds, runs closer than ``gap`` samples merged."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    cut = np.flatnonzero(np.diff(idx) > gap)
    starts = np.concatenate([[idx[0]], idx[cut + 1]])
    ends = np.concatenate([idx[cut], [idx[-1]]]) + 1
    return list(zip(starts.tolist(), ends.tolist()))


def _median3(v: np.ndarray) -> np.ndarray:
    """3-sample running median (the end samples as they are)."""
    out = np.asarray(v, dtype=float).copy()
    if out.size >= 3:
        out[1:-1] = np.median(np.stack([v[:-2], v[1:-1], v[2:]]), axis=0)
    return out


def bottoms_mocap(c: Channel, t0: float, l: float) -> np.ndarray:
    """Times of the bottoms in a height record: the minimum of y in each stretch below -0.8 l
    (``l`` the string length [m]; stretches closer than 0.1 s merged) after ``t0`` [s]."""
    dt = float(np.median(np.diff(c.t))) if c.t.size > 1 else 1.0
    out = []
    for a, b in _runs((c.t >= t0) & (c.value < -0.8 * l), max(1, int(0.1 / dt))):
        k = a + int(np.argmin(c.value[a:b]))
        out.append(_parabola_peak(c.t, -c.value, k))
    return np.array(out)


def bottoms_force(c: Channel, t_from: float, level: float, sigma: float = 0.0) -> np.ndarray:
    """Times of the bottoms in a force log: the peak of each tension pulse after ``t_from`` [s].

    A pulse is a stretch of the 3-sample running median above ``level`` (the fall tension [N])
    by :data:`PULSE_RISE` of it and 6 noise levels ``sigma`` [N], at least
    :data:`PULSE_MIN_WIDTH` s long; stretches closer than :data:`PULSE_MERGE` s are one pulse.
    """
    dt = float(np.median(np.diff(c.t))) if c.t.size > 1 else 1.0
    med = _median3(c.value)
    thr = level + max(PULSE_RISE * level, 6.0 * sigma)
    out = []
    for a, b in _runs((c.t > t_from) & (med > thr), max(1, int(PULSE_MERGE / dt))):
        if c.t[b - 1] - c.t[a] < PULSE_MIN_WIDTH:
            continue
        k = a + int(np.argmax(med[a:b]))
        t = _parabola_peak(c.t, med, k)
        if out and t - out[-1] < PULSE_MERGE:
            continue
        out.append(t)
    return np.array(out)


def _first_bottom_mocap(c: Channel, t0: float, l: float) -> float | None:
    """Time of the first minimum of y after it has gone below -0.8 l [s]."""
    b = bottoms_mocap(c, t0, l)
    return float(b[0]) if b.size else None


def _first_bottom_force(c: Channel, t0: float, level: float) -> float | None:
    """Time of the peak of the first tension pulse (above 1.5 x the fall level) [s]."""
    above = np.flatnonzero((c.t > t0) & (c.value > 1.5 * level))
    if above.size == 0:
        return None
    k0 = int(above[0])
    below = np.flatnonzero(c.value[k0:] < 1.5 * level)
    k1 = k0 + (int(below[0]) if below.size else c.value.size - k0)
    k = k0 + int(np.argmax(c.value[k0:k1]))
    return _parabola_peak(c.t, c.value, k)


def data_bottoms(problem: Problem, t0: float | None = None) -> np.ndarray:
    """The bottoms seen in the data [s]: the force pulses if there is a force log (after the
    ringing), else the minima of y; ``t0`` the release [s] (default ``problem.t0``)."""
    t0 = problem.t0 if t0 is None else t0
    fc, mc = problem.channel("force"), problem.channel("y")
    if fc is not None:
        sigma = noise_from_differences(fc.value)
        sigma = sigma if math.isfinite(sigma) else 0.0
        t1 = ringing_end(fc, t0, sigma)
        win = (fc.t >= t1) & (fc.t < t1 + 0.1)
        if np.count_nonzero(win) < 3:
            return np.array([])
        return bottoms_force(fc, t1, float(np.median(fc.value[win])), sigma)
    if mc is not None:
        return bottoms_mocap(mc, t0, problem.params.l)
    return np.array([])


# ----------------------------------------------------------------------------------------------
# The string's ringing after the release


def ringing_end(c: Channel, t0: float, sigma: float | None = None) -> float:
    """End of the ringing of an elastic string after the release, in a force log [s].

    A real string released at rest is unstretched at first, so the tension rings about the fall
    level (string stiffness against the yo-yo's mass) for a while; the analytic model's string is
    inextensible. Moving from ``t0`` + :data:`RELEASE_GUARD` in windows of :data:`RING_WINDOW`
    s, the ringing has ended at the first window whose RMS about its own straight line is below
    :data:`RING_FACTOR` noise levels ``sigma`` [N] (at once for an inextensible string: white
    noise of n samples has an RMS about a line of σ √((n-2)/n)), or whose RMS is larger than the
    window's before it; at most :data:`RING_MAX` s. A free ringing only decays, so a window that
    grows holds the first bottom's pulse: a heavy yo-yo's string mode is less damped
    (ζ ∝ 1/√m) and its first fall shorter, and its ringing has not decayed to the noise when
    the first pulse comes (m = 65 g: 0.42 s), which would otherwise be left out as "ringing".
    ``sigma`` defaults to the log's own (:func:`noise_from_differences`, 0 if it has none).
    """
    if sigma is None:
        s = noise_from_differences(c.value)
        sigma = s if math.isfinite(s) else 0.0
    start = t0 + RELEASE_GUARD
    k, before = start, math.inf
    while k < t0 + RING_MAX:
        sel = (c.t >= k) & (c.t < k + RING_WINDOW)
        n = int(np.count_nonzero(sel))
        if n < 6:
            return start if k == start else k
        tt, vv = c.t[sel], c.value[sel]
        res = vv - np.polyval(np.polyfit(tt - tt[0], vv, 1), tt - tt[0])
        rms = math.sqrt(float(np.mean(res * res)))
        if rms < RING_FACTOR * sigma or rms > before:
            return k
        before = rms
        k += RING_WINDOW
    return t0 + RING_MAX


def string_mode_guess(c: Channel, t0: float) -> tuple[float, float] | None:
    r"""Natural frequency [Hz] and damping ratio [-] of the ringing after the release, or None.

    Between ``t0`` + :data:`RELEASE_GUARD` and :func:`ringing_end`: a damped cosine
    :math:`a + e^{-\zeta \omega \tau}(b \cos \omega_d \tau + c \sin \omega_d \tau)`,
    :math:`\omega_d = \omega\sqrt{1-\zeta^2}`, fitted by least squares (a, b, c linear, f and
    ζ by ``least_squares`` from the peak of the zero-padded spectrum). None when the ringing is
    shorter than one window of :func:`ringing_end` or has fewer than four zero crossings (an
    inextensible string, or a mode too fast or too damped to see).
    """
    t1 = ringing_end(c, t0)
    sel = (c.t > t0 + RELEASE_GUARD) & (c.t < t1)
    if t1 < t0 + RELEASE_GUARD + RING_WINDOW or np.count_nonzero(sel) < 16:
        return None
    tau, v = c.t[sel] - t0, c.value[sel]
    dv = v - float(np.median(v))
    if np.count_nonzero(np.signbit(dv[:-1]) != np.signbit(dv[1:])) < 4:
        return None
    dt = float(np.median(np.diff(tau)))
    nfft = 8 * int(2 ** math.ceil(math.log2(tau.size)))
    spec = np.abs(np.fft.rfft(dv - dv.mean(), nfft))
    freq = np.fft.rfftfreq(nfft, dt)
    band = freq > 2.0 / (tau[-1] - tau[0])           # at least two periods in the window
    if not np.any(band):
        return None
    f0 = float(freq[band][np.argmax(spec[band])])

    def resid(q):
        w = 2.0 * math.pi * q[0]
        env = np.exp(-q[1] * w * tau)
        wd = w * math.sqrt(max(1.0 - q[1] ** 2, 1e-6))
        A = np.column_stack([np.ones_like(tau), env * np.cos(wd * tau), env * np.sin(wd * tau)])
        coef, *_ = np.linalg.lstsq(A, v, rcond=None)
        return A @ coef - v
    sol = least_squares(resid, [f0, 0.05], bounds=([f0 / 1.5, 1e-3], [f0 * 1.5, 0.5]),
                        x_scale=[f0, 0.05])
    return float(sol.x[0]), float(sol.x[1])


# ----------------------------------------------------------------------------------------------
# First guesses of the parameters


def first_guess(problem: Problem, names: list[str]) -> tuple[dict, dict]:
    """Closed-form first guesses of the parameters in ``names`` (the rest from the config).

    - ``m``: the static weight while held, median force / g (without a hold: the config's m);
    - ``J``: the tension just after the release is m g J / (J + m r_s²) (DESIGN §9), so
      J = m r_s² T / (m g - T); from the height alone, the first fall's acceleration a
      (y = -a τ²/2 over its first 0.15 s) gives J = m r_s² (g / a - 1);
    - ``r``: every bottom is at y = -(l + r) (the string fully out, the centre below its end);
    - ``f_s``, ``zeta_s``: the ringing after the release (:func:`string_mode_guess`), else
      ``problem.string``, else :data:`DEFAULT_F_S`, :data:`DEFAULT_ZETA_S`;
    - then J is adjusted so that the model's first bottom comes at the measured one (mocap:
      the first minimum of y; force: the peak of the first pulse), a 1-D root find.

    Returns
    -------
    (guess, notes)
        Parameter -> value (SI), and parameter -> how it was obtained.
    """
    p = problem.params
    guess = {k: (problem.t0 if k == "t0" else getattr(p, k)) for k in names if k in PHYSICAL
             or k == "t0"}
    notes = {k: "config" for k in guess}
    if any(k in names for k in STRING_MODE):
        _guess_string_mode(problem, names, guess, notes)
    _guess_mass_and_radius(problem, names, guess, notes)
    if "J" in names:
        _guess_inertia(problem, guess, notes)
    return guess, notes


def _guess_string_mode(problem: Problem, names: list[str], guess: dict, notes: dict) -> None:
    """f_s, zeta_s into ``guess`` (those in ``names``): the ringing's, else the problem's or the
    defaults."""
    fc = problem.channel("force")
    mode = None if fc is None else string_mode_guess(fc, problem.t0)
    f_s, zeta_s = mode if mode is not None else (problem.string.get("f_s", DEFAULT_F_S),
                                                 problem.string.get("zeta_s", DEFAULT_ZETA_S))
    for k, v in zip(STRING_MODE, (f_s, zeta_s)):
        if k in names:
            guess[k] = v
            notes[k] = "ringing after the release" if mode is not None else "default"


def _held(c: Channel, t0: float) -> np.ndarray:
    """The samples read while the yo-yo hung held at rest: before t0 - :data:`RELEASE_GUARD`."""
    return c.value[c.t < t0 - RELEASE_GUARD]


def held_level(c: Channel, t0: float) -> float | None:
    """The force read while the yo-yo hung held at rest before the release ``t0`` [N]: the
    median of the samples before t0 - :data:`RELEASE_GUARD` (None with fewer than 3)."""
    held = _held(c, t0)
    return float(np.median(held)) if held.size >= 3 else None


def held_mass(c: Channel, t0: float, g: float) -> tuple[float, float]:
    """(m, std) [kg] that the force read while held weighs: :func:`held_level` / g, its std from
    the samples' spread over √n."""
    held = _held(c, t0)
    return held_level(c, t0) / g, float(np.std(held) / math.sqrt(held.size)) / g


def _guess_mass_and_radius(problem: Problem, names: list[str], guess: dict, notes: dict) -> None:
    """m from the static weight while held, r from the depth of the bottoms, into ``guess``."""
    p = problem.params
    fc, mc = problem.channel("force"), problem.channel("y")
    t0 = problem.t0
    if "m" in names and fc is not None and problem.hold:
        level = held_level(fc, t0)
        if level is not None:
            guess["m"] = level / p.g
            notes["m"] = "static weight while held"
    if "r" in names and mc is not None:
        r = -float(np.min(mc.value[mc.t >= t0])) - p.l
        if p.r / BOUND_FACTOR < r < p.r * BOUND_FACTOR:
            guess["r"] = r
            notes["r"] = "depth of the bottoms, -(l + r)"


#: The fall level after the ringing is read over this long [s]; a first bottom closer than this
#: after that window has its pulse in it.
FALL_WINDOW = 0.1


def _guess_inertia(problem: Problem, guess: dict, notes: dict) -> None:
    """J into ``guess``: closed form from the start of the fall, then matched to the first
    bottom's time."""
    p = problem.params
    m, g = guess.get("m", p.m), p.g
    fc, mc = problem.channel("force"), problem.channel("y")
    t0 = problem.t0
    geo = replace(p, **{k: v for k, v in guess.items() if k in ("r", "l", "l_w")})
    t1 = None if fc is None else ringing_end(fc, t0)                  # t0 + 2 ms if no ringing
    first = data_bottoms(problem, t0) if fc is not None else np.array([])
    if first.size and first[0] - FALL_WINDOW < t1 + FALL_WINDOW:
        # the first bottom comes within 2 FALL_WINDOW of the ringing's end, so the level window
        # runs into or near its pulse (a heavy yo-yo on a short string: 0.06 s, the level read
        # in the pulse gave J 3x; TABLE II's own drop: 0.18 s, where it also applies and moves the
        # fit by 3e-7 of J). Match J from the config's to the first bottom the data show instead
        # (the fall time is monotonic in J).
        notes["J"] = "config"
        _match_first_bottom(problem, guess, notes, float(first[0]))
        return
    J = _inertia_closed_form(problem, m, geo.r_s, t1, notes)
    if J is not None and p.J / BOUND_FACTOR < J < p.J * BOUND_FACTOR:
        guess["J"] = J
    tb = None
    if fc is not None:
        win = (fc.t > t1 + 0.001) & (fc.t < t1 + FALL_WINDOW)
        lvl = float(np.median(fc.value[win])) if np.count_nonzero(win) else m * g
        tb = _first_bottom_force(fc, t1, lvl)
    elif mc is not None:
        tb = _first_bottom_mocap(mc, t0, geo.l)
    if tb is not None:
        _match_first_bottom(problem, guess, notes, tb)


def _inertia_closed_form(problem: Problem, m: float, r_s: float, t1: float | None,
                         notes: dict) -> float | None:
    """J [kg m²] from the tension level after the ringing ``t1`` [s] (force), else from the
    first fall's acceleration (height); None if the data do not give it. Notes how in ``notes``."""
    fc, mc = problem.channel("force"), problem.channel("y")
    g, t0 = problem.params.g, problem.t0
    J = None
    if fc is not None:
        win = (fc.t > t1 + 0.001) & (fc.t < t1 + 0.058)
        if np.count_nonzero(win) >= 3:
            T = float(np.median(fc.value[win]))
            if 0.0 < T < m * g:
                J, notes["J"] = m * r_s ** 2 * T / (m * g - T), "tension level after release"
    elif mc is not None:
        win = (mc.t > t0) & (mc.t < t0 + 0.15)
        if np.count_nonzero(win) >= 3:
            tau2 = (mc.t[win] - t0) ** 2
            a = -2.0 * float(np.dot(tau2, mc.value[win]) / np.dot(tau2, tau2))
            if 0.0 < a < g:
                J, notes["J"] = m * r_s ** 2 * (g / a - 1.0), "acceleration of the first fall"
    return J


def _match_first_bottom(problem: Problem, guess: dict, notes: dict, tb: float) -> None:
    """J in ``guess`` moved so that the model's first bottom comes at the measured one, ``tb``
    [s]: within a factor 2 of the guess, else anywhere within the bounds (:func:`_j_bracket`);
    left as it is if no J there does.

    The closed-form guess from the tension level is ill-conditioned, J = m r_s² T / (m g - T)
    with T/(m g) near 0.9: 2% on the level is 20-40% on J (a heavy yo-yo's level, read late
    after its longer ringing, gave J twice the truth), while the fall time fixes η = J/(m r²)
    monotonically: more inertia, a later first bottom.
    """
    t0 = problem.t0

    def miss(J):
        vals = dict(guess, J=J)
        _, tr = simulate_release(problem, vals, duration=tb - t0 + 0.3)
        return (tr.bottoms[0]["t"] if tr.bottoms else 1e3) - (tb - t0)
    J0 = guess["J"]
    bracket = _j_bracket(miss, J0, problem.params.J)
    if bracket is not None:
        lo, hi, how = bracket
        guess["J"] = brentq(miss, lo, hi, xtol=1e-4 * J0)
        notes["J"] += how


def _j_bracket(miss, J0: float, J_config: float) -> tuple[float, float, str] | None:
    """(lo, hi, note) with miss(lo) < 0 < miss(hi): [J0/2, 2 J0] if it brackets, else the
    bracket nearest J0 on a log grid over the bounds (J_config / BOUND_FACTOR .. x BOUND_FACTOR,
    24 steps: the fall time is monotonic in J), else None."""
    lo, hi = J0 / 2.0, J0 * 2.0
    if miss(lo) < 0.0 < miss(hi):
        return lo, hi, ", then the first bottom time"
    grid = np.geomspace(J_config / BOUND_FACTOR, J_config * BOUND_FACTOR, 25)
    m = [miss(J) for J in grid]
    found = [(abs(math.log(a / J0)), a, b) for a, b, ma, mb in zip(grid, grid[1:], m, m[1:])
             if ma < 0.0 < mb]
    if not found:
        return None
    _, a, b = min(found)
    return a, b, ", then the first bottom time (searched over the bounds)"
