r"""Parameter identification of the analytic model from measured trajectories (DESIGN §9).

The model is the one the observer propagates (θ_s held, hand fixed; :mod:`yoyo.observer.analytic.compiled`),
started fully wound at rest at the release time :math:`t_0`. Its outputs are compared with the
measured channels:

=========  =====================================================================================
channel    model output
=========  =====================================================================================
``y``      height of the yo-yo centre relative to the fingertip [m] (0 before the release)
``x``      horizontal position of the centre relative to the fingertip [m] (r_s before it)
``force``  string tension at the hand [N]; the weight :math:`m g` while held before the release;
           through the string's elastic mode (:func:`string_filter`) when ``f_s`` is fitted or set
=========  =====================================================================================

and the chosen parameters (any of ``m, r, l, l_w, J, e``, the release time ``t0`` and the
string mode ``f_s``, ``zeta_s``) minimise

.. math::  \chi^2(p) = \sum_c \sum_{i \in c} \left(\frac{\hat y_{c}(t_i; p) - y_{c,i}}{\sigma_c}
           \right)^2

with each channel weighted by its own noise level :math:`\sigma_c`, estimated from the fit's
residuals (:math:`\sigma_c^2 = \sum_{i\in c} r_i^2 / (n_c - \sum_{i \in c} h_{ii})`, h the
leverages of the whitened Jacobian, so that the p degrees of freedom the fit absorbs are shared
among the channels that fix them). The parameters are scaled by their first guesses (the solver
works on :math:`z_i = p_i / p_{i,0}`, and on :math:`(t_0 - t_{0,0}) / 1\,\mathrm{ms}`) and
bounded (a factor :data:`BOUND_FACTOR` either way; t0 within :data:`T0_BOUND` s).

Real logs (the MuJoCo plant's, a robot's) differ from the model, and least squares on a pulse
train has a minimum wherever the model's pulses line up with some of the data's: the fit grows
its horizon (:data:`CONTINUATION_BOTTOMS`), from the first bottoms seen in the data
(:func:`data_bottoms`) to all, each stage started from the last. A force log that rings after the
release (an elastic string let go unstretched, :func:`ringing_end`) has the ringing left out and
the string mode fitted, first guessed from that ringing (:func:`string_mode_guess`).

Uncertainty: the covariance :math:`(J_w^T J_w)^{-1}` of the whitened residuals at the optimum
(central differences), 95% intervals :math:`\pm 1.96\,\sigma`, the correlation matrix. A
parameter is flagged as not determined by the data when its 95% half-width exceeds
:data:`FLAG_REL_HALF_WIDTH` of its value (:data:`FLAG_T0_HALF_WIDTH` s for t0), or when it
takes part (component above :data:`NULL_COMPONENT`) in a near-null direction of the
normalised Fisher information (eigenvalue below :data:`NULL_EIGENVALUE` of the largest).
:func:`profile_interval` gives the profile-likelihood interval (:math:`\Delta\chi^2 \le 3.84`)
of one parameter, the others re-fitted, for the flagged or strongly correlated ones.

From the height alone m cancels (only J/m and e/m show), so ``m`` can only be fitted with a
force channel (:func:`identifiable_default`). The hand must be fixed: a moving hand is a limit
of this version (:func:`check_hand_fixed`).

This module does not import MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import signal
from scipy.optimize import brentq, least_squares

from yoyo.config import HandConfig, ModelConfig, YoyoParams
from yoyo.observer.analytic.compiled import simulate_fast
from yoyo.observer.analytic.dynamics import YoyoModel

__all__ = ["PARAMETERS", "UNITS", "Channel", "Problem", "FitResult", "predict", "fit",
           "identifiable_default", "first_guess", "detect_release", "check_hand_fixed",
           "profile_interval", "noise_from_differences", "FLAG_REL_HALF_WIDTH",
           "FLAG_T0_HALF_WIDTH", "NULL_EIGENVALUE", "NULL_COMPONENT", "HAND_FIXED_TOL",
           "bottoms_force", "bottoms_mocap", "data_bottoms", "ringing_end"]

#: Parameters that can be fitted, in the order they are reported.
PARAMETERS = ("m", "r", "l", "l_w", "J", "e", "t0", "f_s", "zeta_s")
#: Those of the yo-yo (``model.params.*``); t0 is the release, f_s and zeta_s the string's
#: elastic mode (force channel only, :func:`string_filter`).
PHYSICAL = ("m", "r", "l", "l_w", "J", "e")
#: The string's elastic mode, fitted when the force log shows it (:func:`string_mode_guess`).
STRING_MODE = ("f_s", "zeta_s")
#: Their SI units.
UNITS = {"m": "kg", "r": "m", "l": "m", "l_w": "m", "J": "kg m^2", "e": "N s/rad", "t0": "s",
         "f_s": "Hz", "zeta_s": "-"}
#: Units of the channels.
CHANNEL_UNITS = {"y": "m", "x": "m", "force": "N"}
#: Bounds: each positive parameter within [p0 / BOUND_FACTOR, p0 * BOUND_FACTOR] of its guess.
BOUND_FACTOR = 5.0
#: Bounds of the release time around its first guess [s].
T0_BOUND = 0.05
#: Scale of the release time in the solver's variables [s].
T0_SCALE = 1e-3
#: A parameter whose 95% half-width exceeds this fraction of its value is not determined.
FLAG_REL_HALF_WIDTH = 0.5
#: ... and the release time, if its 95% half-width exceeds this [s].
FLAG_T0_HALF_WIDTH = 0.01
#: Near-null direction: eigenvalue of the unit-diagonal Fisher information below this x largest.
NULL_EIGENVALUE = 1e-8
#: A parameter takes part in a near-null direction if its eigenvector component exceeds this.
NULL_COMPONENT = 0.3
#: A hand whose height spans more than this is moving [m] (unsupported: fixed hand only).
HAND_FIXED_TOL = 1e-4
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
#: Growing-horizon continuation (:func:`fit`): the fit is made first over the data up to the
#: 2nd measured bottom (the stage ends halfway to the next), then the 5th, 12th, ..., each stage
#: started from the last one's estimate, and last over all the data; a stage is left out when it
#: would span more than :data:`CONTINUATION_FRACTION` of the bottoms in the data.
CONTINUATION_BOTTOMS = (2, 5, 12, 30, 75, 200)
CONTINUATION_FRACTION = 0.8
#: Tolerance (xtol, ftol, gtol) of the continuation's stages before the last.
STAGE_TOL = 1e-8
#: First guesses of the string mode when the data show no ringing (``--fit f_s,zeta_s``).
DEFAULT_F_S = 30.0
DEFAULT_ZETA_S = 0.05
#: 95% two-sided normal quantile.
Z95 = 1.959963984540054
#: Finite-difference step of the covariance Jacobian (central differences), in the scaled
#: variables (relative to each parameter) [-]. The model's tension steps at each phase switch and
#: is sampled on the model.dt grid; a step this small keeps grid points from crossing a switch,
#: so the derivatives are those of the smooth part (larger steps pick up the steps).
COV_STEP = 1e-7


@dataclass
class Channel:
    """One measured signal.

    Attributes
    ----------
    name : str
        ``'y'``, ``'x'`` or ``'force'`` (see the module table).
    t : ndarray
        Sample times [s], strictly increasing.
    value : ndarray
        Samples [m or N].
    use : ndarray of bool, optional
        Samples taken into the fit (default all).
    """

    name: str
    t: np.ndarray
    value: np.ndarray
    use: np.ndarray | None = None

    def __post_init__(self):
        self.t = np.asarray(self.t, dtype=float)
        self.value = np.asarray(self.value, dtype=float)
        if self.use is None:
            self.use = np.ones(self.t.size, dtype=bool)

    @property
    def unit(self) -> str:
        return CHANNEL_UNITS[self.name]


@dataclass
class Problem:
    """What to fit: data, the model's configuration, the release.

    Attributes
    ----------
    channels : list of Channel
    params : YoyoParams
        Every parameter not fitted is taken from here (``Config.model_params``).
    model : ModelConfig
        Variant, left length, switch and step of the analytic model (θ_s is held whatever it says).
    hand : HandConfig
        Only ``x0``, ``y0`` are used (the hand is fixed).
    t0 : float
        Release time [s] (the first guess if ``'t0'`` is fitted).
    hold : bool
        The force log begins with the yo-yo held at rest (the force reads m g before t0).
    string : dict
        ``f_s`` [Hz], ``zeta_s`` [-] of the string's elastic mode when not fitted (absent: an
        inextensible string, no filter).
    """

    channels: list
    params: YoyoParams
    model: ModelConfig
    hand: HandConfig
    t0: float
    hold: bool = False
    string: dict = field(default_factory=dict)

    @property
    def t_end(self) -> float:
        return max(float(c.t[-1]) for c in self.channels)

    def channel(self, name: str) -> Channel | None:
        for c in self.channels:
            if c.name == name:
                return c
        return None


# ----------------------------------------------------------------------------------------------
# The forward model


def _yoyo_model(problem: Problem, values: dict) -> YoyoModel:
    phys = {k: v for k, v in values.items() if k in PHYSICAL}
    p = replace(problem.params, **phys) if phys else problem.params
    return YoyoModel(p, replace(problem.model, theta_s="held"), replace(problem.hand, mode="fixed"))


def simulate_release(problem: Problem, values: dict, duration: float | None = None):
    """The model's trajectory from the release (time origin at t0), for ``values``.

    Returns
    -------
    (YoyoModel, Trajectory)
        Trajectory times are relative to the release [s].
    """
    t0 = values.get("t0", problem.t0)
    ym = _yoyo_model(problem, values)
    dur = (problem.t_end - t0 if duration is None else duration) + 2.0 * problem.model.dt
    return ym, simulate_fast(ym, max(dur, 2.0 * problem.model.dt), dt=problem.model.dt)


def predict(problem: Problem, values: dict) -> list[np.ndarray]:
    """Model output at every sample of every channel (the module table), for ``values``.

    Parameters
    ----------
    problem : Problem
    values : dict
        Parameter name -> value (SI) for the fitted ones; the rest from ``problem.params``.

    Returns
    -------
    list of ndarray
        One array per channel, same length as its samples.
    """
    t0 = values.get("t0", problem.t0)
    ym, tr = simulate_release(problem, values)
    p = ym.params
    rel_y = tr.centre[:, 1] - tr.x[:, 3]
    rel_x = tr.centre[:, 0] - tr.x[:, 2]
    out = []
    for c in problem.channels:
        tau = c.t - t0
        before = tau < 0.0
        if c.name == "y":
            v = np.interp(tau, tr.t, rel_y)
            v[before] = 0.0
        elif c.name == "x":
            v = np.interp(tau, tr.t, rel_x)
            v[before] = ym.spool.r_s
        else:
            f_s = values.get("f_s", problem.string.get("f_s"))
            T = tr.tension if f_s is None else string_filter(
                tr.tension, problem.model.dt, f_s, values.get("zeta_s", problem.string.get("zeta_s", 0.0)))
            v = np.interp(tau, tr.t, T)
            v[before] = p.m * p.g
        out.append(v)
    return out


def string_filter(tension: np.ndarray, dt: float, f_s: float, zeta_s: float) -> np.ndarray:
    r"""The tension an elastic string passes on to the hand, from the inextensible model's [N].

    A string of stiffness k carrying the yo-yo is a spring-mass mode: the tension at the hand
    follows the inextensible string's tension :math:`T` through

    .. math::  \ddot T_h + 2 \zeta_s \omega_s \dot T_h + \omega_s^2 T_h = \omega_s^2 T,
               \qquad \omega_s = 2 \pi f_s

    (the tension rings at f_s after a step; a pulse is delayed and reshaped). Discretised by the
    bilinear transform on the model's uniform grid of step ``dt`` [s], started at rest at
    ``tension[0]``.

    Parameters
    ----------
    tension : ndarray
        Inextensible tension on a uniform grid [N].
    dt : float
        Grid step [s].
    f_s : float
        Natural frequency of the string mode [Hz].
    zeta_s : float
        Its damping ratio [-].
    """
    w = 2.0 * math.pi * f_s
    b, a = signal.bilinear([w * w], [1.0, 2.0 * zeta_s * w, w * w], fs=1.0 / dt)
    out, _ = signal.lfilter(b, a, tension, zi=signal.lfilter_zi(b, a) * tension[0])
    return out


# ----------------------------------------------------------------------------------------------
# Data checks and first guesses


def noise_from_differences(v: np.ndarray) -> float:
    """Noise level of a sampled signal from its third differences (robust, MAD) [its unit].

    For white noise of standard deviation σ the third difference has variance 20 σ²; a smooth
    signal's part of it is the third derivative times dt³, small where the motion is smooth, and
    the median ignores the few samples where it is not.
    """
    d3 = np.diff(np.asarray(v, dtype=float), 3)
    if d3.size < 3:
        return float("nan")
    return float(1.4826 * np.median(np.abs(d3 - np.median(d3))) / math.sqrt(20.0))


def check_hand_fixed(y_t: np.ndarray | None, what: str) -> None:
    """Raise ValueError if the hand height spans more than :data:`HAND_FIXED_TOL`."""
    if y_t is None:
        return
    span = float(np.ptp(y_t))
    if span > HAND_FIXED_TOL:
        raise ValueError(f"{what}: column y_t moves by {span * 1e3:.3g} mm; identify models a "
                         f"fixed hand only (allowed span <= {HAND_FIXED_TOL * 1e3:g} mm): a moving "
                         f"hand is a limit of this version")


def detect_release(t: np.ndarray, force: np.ndarray) -> tuple[float, bool]:
    """Release time from a force log that may begin with the yo-yo held at rest.

    The held yo-yo reads its weight F_0 (median of the first samples); released, the tension
    drops at once to about F_0 J / (J + m r_s²) (a few to ten percent lower). The release is the
    first drop (3-sample running median) below F_0 by more than 3% of F_0 and 6 noise levels
    before the first rise above F_0 by as much (a bottom pulse): midway between that sample and
    the one before. If there is none, the log starts at the release.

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


def identifiable_default(problem: Problem) -> list[str]:
    """The parameters the data can identify: r, l_w, J, e; with a force channel also m; t0
    when a force log begins with a hold (the release is then only known to a sample); and the
    string's elastic mode f_s, zeta_s when the force rings after the release
    (:func:`string_mode_guess`) and ``problem.string`` does not fix it."""
    names = ["r", "l_w", "J", "e"]
    fc = problem.channel("force")
    if fc is not None:
        names = ["m"] + names
        if problem.hold:
            names.append("t0")
        if not problem.string and string_mode_guess(fc, problem.t0) is not None:
            names += list(STRING_MODE)
    return names


def _parabola_peak(t: np.ndarray, v: np.ndarray, k: int) -> float:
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
    out = np.asarray(v, dtype=float).copy()
    if out.size >= 3:
        out[1:-1] = np.median(np.stack([v[:-2], v[1:-1], v[2:]]), axis=0)
    return out


def bottoms_mocap(c: Channel, t0: float, l: float) -> np.ndarray:
    """Times of the bottoms in a height record: the minimum of y in each stretch below -0.8 l
    (stretches closer than 0.1 s merged) after ``t0`` [s]."""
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


def ringing_end(c: Channel, t0: float, sigma: float) -> float:
    """End of the ringing of an elastic string after the release, in a force log [s].

    A real string released at rest is unstretched at first, so the tension rings about the fall
    level (string stiffness against the yo-yo's mass) for a while; the analytic model's string is
    inextensible. Moving from ``t0`` + :data:`RELEASE_GUARD` in windows of :data:`RING_WINDOW`
    s, the ringing has ended at the first window whose RMS about its own straight line is below
    :data:`RING_FACTOR` noise levels ``sigma`` [N] (at once for an inextensible string: white
    noise of n samples has an RMS about a line of σ √((n-2)/n)); at most :data:`RING_MAX` s.
    """
    start = t0 + RELEASE_GUARD
    k = start
    while k < t0 + RING_MAX:
        sel = (c.t >= k) & (c.t < k + RING_WINDOW)
        n = int(np.count_nonzero(sel))
        if n < 6:
            return start if k == start else k
        tt, vv = c.t[sel], c.value[sel]
        res = vv - np.polyval(np.polyfit(tt - tt[0], vv, 1), tt - tt[0])
        if math.sqrt(float(np.mean(res * res))) < RING_FACTOR * sigma:
            return k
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
    s = noise_from_differences(c.value)
    t1 = ringing_end(c, t0, s if math.isfinite(s) else 0.0)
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


def data_bottoms(problem: Problem, t0: float | None = None) -> np.ndarray:
    """The bottoms seen in the data [s]: the force pulses if there is a force log (after the
    ringing), else the minima of y."""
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


def first_guess(problem: Problem, names: list[str]) -> tuple[dict, dict]:
    """Closed-form first guesses of the parameters in ``names`` (the rest from the config).

    - ``m``: the static weight while held, median force / g (without a hold: the config's m);
    - ``J``: the tension just after the release is m g J / (J + m r_s²) (DESIGN §9), so
      J = m r_s² T / (m g - T); from the height alone, the first fall's acceleration a
      (y = -a τ²/2 over its first 0.15 s) gives J = m r_s² (g / a - 1);
    - ``r``: every bottom is at y = -(l + r) (the string fully out, the centre below its end);
    - then J is adjusted so that the model's first bottom comes at the measured one (mocap:
      the first minimum of y; force: the peak of the first pulse), a 1-D root find.

    Returns
    -------
    (guess, notes)
        Parameter -> value, and parameter -> how it was obtained.
    """
    p = problem.params
    guess = {k: (problem.t0 if k == "t0" else getattr(p, k)) for k in names if k in PHYSICAL
             or k == "t0"}
    notes = {k: "config" for k in guess}
    if any(k in names for k in STRING_MODE):
        mode = None if problem.channel("force") is None else \
            string_mode_guess(problem.channel("force"), problem.t0)
        f_s, zeta_s = mode if mode is not None else (problem.string.get("f_s", DEFAULT_F_S),
                                                     problem.string.get("zeta_s", DEFAULT_ZETA_S))
        for k, v in zip(STRING_MODE, (f_s, zeta_s)):
            if k in names:
                guess[k] = v
                notes[k] = "ringing after the release" if mode is not None else "default"
    m, g = guess.get("m", p.m), p.g
    fc, mc = problem.channel("force"), problem.channel("y")
    t0 = problem.t0
    if "m" in names and fc is not None and problem.hold:
        held = fc.value[fc.t < t0 - RELEASE_GUARD]
        if held.size >= 3:
            m = guess["m"] = float(np.median(held)) / g
            notes["m"] = "static weight while held"
    if "r" in names and mc is not None:
        r = -float(np.min(mc.value[mc.t >= t0])) - p.l
        if p.r / BOUND_FACTOR < r < p.r * BOUND_FACTOR:
            guess["r"] = r
            notes["r"] = "depth of the bottoms, -(l + r)"
    geo = replace(p, **{k: v for k, v in guess.items() if k in ("r", "l", "l_w")})
    r_s = geo.r_s
    if fc is not None:
        sig = noise_from_differences(fc.value)
        t1 = ringing_end(fc, t0, sig if math.isfinite(sig) else 0.0)   # t0 + 2 ms if none
    if "J" in names:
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
        if J is not None and p.J / BOUND_FACTOR < J < p.J * BOUND_FACTOR:
            guess["J"] = J
        # first bottom time
        tb = None
        if fc is not None:
            lvl = float(np.median(fc.value[(fc.t > t1 + 0.001) & (fc.t < t1 + 0.1)])) \
                if np.count_nonzero((fc.t > t1 + 0.001) & (fc.t < t1 + 0.1)) else m * g
            tb = _first_bottom_force(fc, t1, lvl)
        elif mc is not None:
            tb = _first_bottom_mocap(mc, t0, geo.l)
        if tb is not None:
            def miss(J):
                vals = dict(guess, J=J)
                _, tr = simulate_release(problem, vals, duration=tb - t0 + 0.3)
                return (tr.bottoms[0]["t"] if tr.bottoms else 1e3) - (tb - t0)
            J0 = guess["J"]
            lo, hi = J0 / 2.0, J0 * 2.0
            try:
                if miss(lo) < 0.0 < miss(hi):
                    guess["J"] = brentq(miss, lo, hi, xtol=1e-4 * J0)
                    notes["J"] += ", then the first bottom time"
            except ValueError:
                pass
    return guess, notes


# ----------------------------------------------------------------------------------------------
# The fit


@dataclass
class FitResult:
    """Outcome of :func:`fit` (SI units; see the module doc for the rules).

    Attributes
    ----------
    names : list of str
        Fitted parameters, in :data:`PARAMETERS` order.
    value, std : ndarray
        Estimates and their standard deviations.
    ci95 : ndarray, shape (p, 2)
        95% intervals (Wald, or profile likelihood where :attr:`ci95_method` says so).
    correlation : ndarray, shape (p, p)
    identifiable : dict
        Name -> bool (False: flagged, the data do not determine it).
    flags : dict
        Name -> reason it was flagged ('' if not).
    initial : dict
        First guesses; ``initial_notes`` says where they came from.
    fixed : dict
        Every parameter not fitted -> the value used.
    sigma, residual_rms, n_samples : dict
        Per channel: noise level estimated from the residuals, RMS of the residuals, samples.
    sensor_sigma : dict
        Per channel: noise level from the data's third differences (:func:`noise_from_differences`).
    stages : list of dict
        The continuation's stages before the last: ``bottoms``, ``t_end`` [s], ``values``,
        ``model_evaluations``.
    excluded : dict
        Channel -> [t_start, t_end] [s] left out (the ringing after the release).
    """

    names: list
    value: np.ndarray
    std: np.ndarray
    ci95: np.ndarray
    correlation: np.ndarray
    covariance: np.ndarray
    identifiable: dict
    flags: dict
    initial: dict
    initial_notes: dict
    fixed: dict
    sigma: dict
    residual_rms: dict
    n_samples: dict
    cost: float
    nfev: int
    message: str
    optimizer: str
    loss: str
    ci95_method: dict = field(default_factory=dict)
    profile: dict = field(default_factory=dict)
    sensor_sigma: dict = field(default_factory=dict)
    stages: list = field(default_factory=list)
    excluded: dict = field(default_factory=dict)

    def misfit(self) -> dict:
        """Per channel: noise level of the residuals / the sensor's own (third differences) [-];
        near 1 when the model explains the data to their noise."""
        return {c: self.sigma[c] / self.sensor_sigma[c] for c in self.sigma
                if self.sensor_sigma.get(c)}

    def values(self) -> dict:
        return dict(zip(self.names, (float(v) for v in self.value)))

    def relative_std(self) -> dict:
        return {n: (float(s / abs(v)) if n != "t0" and v != 0 else float("nan"))
                for n, v, s in zip(self.names, self.value, self.std)}


class _Scaled:
    """z <-> physical parameters, bounds."""

    def __init__(self, names, guess, params: YoyoParams):
        self.names = list(names)
        self.scale = np.array([T0_SCALE if n == "t0" else abs(guess[n])
                               or abs(getattr(params, n, 0.0)) or 1.0 for n in names])
        self.offset = np.array([guess["t0"] if n == "t0" else 0.0 for n in names])
        z0 = (np.array([guess[n] for n in names]) - self.offset) / self.scale
        lo, hi = [], []
        for n, z in zip(names, z0):
            if n == "t0":
                lo.append(-T0_BOUND / T0_SCALE)
                hi.append(T0_BOUND / T0_SCALE)
            else:
                lo.append(0.0 if n in ("l_w", "e", "zeta_s") else z / BOUND_FACTOR)
                hi.append(max(z, 1.0) * BOUND_FACTOR)        # z = 1 but for a zero guess
        self.z0 = z0
        self.lo, self.hi = np.array(lo), np.array(hi)

    def values(self, z) -> dict:
        p = self.offset + self.scale * np.asarray(z)
        return dict(zip(self.names, (float(v) for v in p)))


def _residuals(problem: Problem, sc: _Scaled, sigma: list[float], z) -> np.ndarray:
    pred = predict(problem, sc.values(z))
    return np.concatenate([((pv - c.value) / s)[c.use] for pv, c, s in zip(pred, problem.channels,
                                                                            sigma)])


def _jacobian(fun, z, step=COV_STEP, lo=None) -> np.ndarray:
    """Central differences; one-sided (forward) for a parameter within a step of its lower
    bound ``lo`` (e.g. l_w or e fitted to 0: below it the model is not defined)."""
    cols = []
    f0 = None
    for i in range(z.size):
        h = step * max(1.0, abs(z[i]))
        zp, zm = z.copy(), z.copy()
        zp[i] += h
        if lo is not None and z[i] - h < lo[i]:
            f0 = fun(z) if f0 is None else f0
            cols.append((fun(zp) - f0) / h)
            continue
        zm[i] -= h
        cols.append((fun(zp) - fun(zm)) / (2.0 * h))
    return np.column_stack(cols)


def _solve(fun, sc: _Scaled, z0, loss: str, optimizer: str, tol: float = 1e-10):
    """Minimise |fun(z)|² within the bounds; returns (z, model evaluations, message)."""
    calls = [0]

    def counted(q):
        calls[0] += 1
        return fun(q)
    if optimizer == "mujoco":
        from mujoco import minimize  # only on request: observer code does not need MuJoCo

        if loss != "linear":
            raise ValueError("--loss: the mujoco optimizer supports 'linear' only")

        def vec(Z):
            return np.column_stack([counted(Z[:, k]) for k in range(Z.shape[1])])
        z, trace = minimize.least_squares(z0, vec, bounds=(sc.lo, sc.hi), verbose=0, eps=1e-6,
                                          xtol=tol, gtol=tol)
        return np.asarray(z).ravel(), calls[0], f"mujoco.minimize: {len(trace)} iterations"
    if optimizer != "scipy":
        raise ValueError(f"--optimizer: unknown {optimizer!r}, allowed scipy, mujoco")
    sol = least_squares(counted, z0, bounds=(sc.lo, sc.hi), method="trf", loss=loss, f_scale=1.0,
                        diff_step=1e-6, x_scale=1.0, xtol=tol, ftol=tol, gtol=tol, max_nfev=200)
    return sol.x, calls[0], sol.message


def _truncated(problem: Problem, t_end: float) -> Problem:
    """The problem with only the samples up to ``t_end`` [s]."""
    chans = []
    for c in problem.channels:
        k = c.t <= t_end
        chans.append(Channel(c.name, c.t[k], c.value[k], c.use[k]))
    return replace(problem, channels=chans)


def fit(problem: Problem, names: list[str] | None = None, *, loss: str = "linear",
        optimizer: str = "scipy", guess: dict | None = None, horizon: bool = True,
        skip_ringing: bool = True) -> FitResult:
    """Least-squares fit of the analytic model to the data (see the module doc).

    Parameters
    ----------
    problem : Problem
    names : list of str, optional
        Parameters to fit (subset of :data:`PARAMETERS`); default :func:`identifiable_default`.
    loss : {'linear', 'soft_l1', 'huber', 'cauchy', 'arctan'}
        scipy's robust losses on the whitened residuals (f_scale = 1 noise level); with a robust
        loss the noise levels are estimated by the MAD of the residuals and the covariance uses
        the loss's IRLS weights (an approximation).
    optimizer : {'scipy', 'mujoco'}
        ``scipy.optimize.least_squares`` (trf, bounds) or ``mujoco.minimize.least_squares``.
    guess : dict, optional
        First guesses (default :func:`first_guess`).
    horizon : bool
        Growing-horizon continuation (:data:`CONTINUATION_BOTTOMS`): fit over the first bottoms
        of the data first, then over more, then over all; False: over all the data at once.
    skip_ringing : bool
        Leave the force samples of the ringing after the release out (:func:`ringing_end`).

    Returns
    -------
    FitResult

    Raises
    ------
    ValueError
        An unknown parameter, or ``m`` without a force channel.
    """
    names = identifiable_default(problem) if names is None else list(names)
    for n in names:
        if n not in PARAMETERS:
            raise ValueError(f"--fit: unknown parameter {n!r}, allowed {', '.join(PARAMETERS)}")
    if "m" in names and problem.channel("force") is None:
        raise ValueError("--fit: m cannot be identified from the yo-yo's motion alone (only J/m "
                         "and e/m show in it): add a --force log or leave m out")
    names = [n for n in PARAMETERS if n in names]
    if guess is None:
        guess, notes = first_guess(problem, names)
    else:
        notes = {n: "given" for n in names}
    fitted_mode = [k for k in STRING_MODE if k in names]
    if fitted_mode and len(fitted_mode) < len(STRING_MODE):
        # one of the pair fitted: the other is the problem's, or its first guess
        g = first_guess(problem, list(STRING_MODE))[0]
        problem.string = {k: problem.string.get(k, g[k]) for k in STRING_MODE if k not in names}
    # when t0 is fitted, leave the force samples at the step out of the fit; and the ringing
    # of an elastic string after the release (none in an inextensible string's log)
    fc = problem.channel("force")
    excluded = {}
    if fc is not None:
        if "t0" in names:
            fc.use = fc.use & (np.abs(fc.t - guess["t0"]) > RELEASE_GUARD)
        if skip_ringing:
            s = noise_from_differences(fc.value)
            t0g = guess.get("t0", problem.t0)
            t1 = ringing_end(fc, t0g, s if math.isfinite(s) else 0.0)
            if t1 > t0g + RELEASE_GUARD:
                # with the ringing left out, the release time is set by the pulse train; the
                # held samples it may move over (T0_BOUND) go too, or the few the model's step
                # lands on would pin it
                t_from = t0g - T0_BOUND if "t0" in names else t0g
                fc.use = fc.use & ~((fc.t > t_from) & (fc.t < t1))
                excluded["force"] = [float(t_from), float(t1)]
    sc = _Scaled(names, guess, problem.params)
    sigma = []
    for c in problem.channels:
        s = noise_from_differences(c.value[c.use])
        sigma.append(s if math.isfinite(s) and s > 0 else 1.0)
    sensor_sigma = {c.name: float(s) for c, s in zip(problem.channels, sigma)}
    z = sc.z0.copy()
    nfev = 0
    message = ""
    # growing-horizon continuation: a pulse train's χ² has a minimum wherever the model's pulses
    # line up with some of the data's, so the horizon grows from the first bottoms, where the
    # first guesses are close, each stage starting from the last estimate
    stages = []
    if horizon:
        bt = data_bottoms(problem, guess.get("t0", problem.t0))
        for k in CONTINUATION_BOTTOMS:
            if k >= bt.size or k > CONTINUATION_FRACTION * bt.size:
                break
            t_end = 0.5 * (bt[k - 1] + bt[k])
            sub = _truncated(problem, t_end)
            z, n, _ = _solve(lambda q, p=sub, s=sigma: _residuals(p, sc, s, q), sc, z, loss,
                             optimizer, tol=STAGE_TOL)
            nfev += n
            stages.append({"bottoms": k, "t_end": float(t_end), "values": sc.values(z),
                           "model_evaluations": n})
    for _ in range(3):
        z, n, message = _solve(lambda q, s=sigma: _residuals(problem, sc, s, q), sc, z, loss, optimizer)
        nfev += n
        new_sigma, res_parts, J, w = _noise_update(problem, sc, sigma, z, loss)
        nfev += 2 * z.size
        ratio = np.array(new_sigma) / np.array(sigma)
        sigma_old, sigma = sigma, new_sigma
        # one channel: the weights do not move the optimum; several: refit if they moved
        if len(sigma) == 1 or np.max(ratio) / np.min(ratio) < 1.02:
            break
    # whitened Jacobian with the final noise levels
    scale_rows = np.concatenate([np.full(np.count_nonzero(c.use), so / sn) for c, so, sn in
                                 zip(problem.channels, sigma_old, sigma)])
    Jw = J * (scale_rows * np.sqrt(w))[:, None]
    F = Jw.T @ Jw
    cov_z = np.linalg.pinv(F)
    S = np.diag(sc.scale)
    cov = S @ cov_z @ S
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    value = sc.offset + sc.scale * z
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    ci = np.column_stack([value - Z95 * std, value + Z95 * std])
    flags = _flags(names, value, std, F)
    pred = predict(problem, sc.values(z))
    rms, nsamp = {}, {}
    for c, pv in zip(problem.channels, pred):
        r = (pv - c.value)[c.use]
        rms[c.name] = float(np.sqrt(np.mean(r * r)))
        nsamp[c.name] = int(np.count_nonzero(c.use))
    fixed = {k: getattr(_yoyo_model(problem, {}).params, k) for k in ("m", "r", "l", "l_w", "J", "e",
                                                                       "m_t", "g") if k not in names}
    if "t0" not in names:
        fixed["t0"] = problem.t0
    fixed.update({k: float(v) for k, v in problem.string.items() if k not in names})
    chi2 = float(np.sum(_residuals(problem, sc, sigma, z) ** 2))
    return FitResult(
        names=names, value=value, std=std, ci95=ci, correlation=corr, covariance=cov,
        identifiable={n: not flags[n] for n in names}, flags=flags, initial=dict(guess),
        initial_notes=notes, fixed=fixed, sigma={c.name: float(s) for c, s in zip(problem.channels, sigma)},
        residual_rms=rms, n_samples=nsamp, cost=chi2, nfev=nfev, message=str(message),
        optimizer=optimizer, loss=loss, ci95_method={n: "wald" for n in names},
        sensor_sigma=sensor_sigma, stages=stages, excluded=excluded)


def _noise_update(problem, sc, sigma, z, loss):
    """Noise levels from the residuals at z (leverage-corrected), the whitened Jacobian there
    (with the old noise levels) and the robust-loss weights."""
    def fun(q):
        return _residuals(problem, sc, sigma, q)
    r = fun(z)
    J = _jacobian(fun, z, lo=sc.lo)
    if loss == "linear":
        w = np.ones(r.size)
    else:
        w = _loss_weights(loss, r)
    Q, _ = np.linalg.qr(J * np.sqrt(w)[:, None])
    lev = np.sum(Q * Q, axis=1)
    new, k = [], 0
    for c, s in zip(problem.channels, sigma):
        n = int(np.count_nonzero(c.use))
        rc = r[k:k + n] * s
        if loss == "linear":
            dof = max(n - float(np.sum(lev[k:k + n])), 1.0)
            new.append(float(math.sqrt(np.sum(rc * rc) / dof)))
        else:
            new.append(float(1.4826 * np.median(np.abs(rc))))
        k += n
    return new, r, J, w


def _loss_weights(loss: str, r: np.ndarray) -> np.ndarray:
    """IRLS weights rho'(r²) of scipy's losses (f_scale 1)."""
    z = r * r
    if loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + z)
    if loss == "huber":
        return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0)))
    if loss == "cauchy":
        return 1.0 / (1.0 + z)
    if loss == "arctan":
        return 1.0 / (1.0 + z * z)
    raise ValueError(f"--loss: unknown loss {loss!r}, allowed linear, soft_l1, huber, cauchy, arctan")


def _flags(names, value, std, F) -> dict:
    flags = {}
    for n, v, s in zip(names, value, std):
        hw = Z95 * s
        if not math.isfinite(hw):
            flags[n] = "no information"
        elif n == "t0":
            flags[n] = f"95% half-width {hw:.3g} s > {FLAG_T0_HALF_WIDTH:g} s" \
                if hw > FLAG_T0_HALF_WIDTH else ""
        else:
            rel = hw / abs(v) if v != 0 else math.inf
            flags[n] = f"95% half-width {rel:.0%} of the value > {FLAG_REL_HALF_WIDTH:.0%}" \
                if rel > FLAG_REL_HALF_WIDTH else ""
    d = np.sqrt(np.maximum(np.diag(F), 1e-300))
    Fn = F / np.outer(d, d)
    evals, evecs = np.linalg.eigh(Fn)
    top = max(float(evals[-1]), 1e-300)
    for lam, vec in zip(evals, evecs.T):
        if lam < NULL_EIGENVALUE * top:
            for n, comp in zip(names, vec):
                if abs(comp) > NULL_COMPONENT and not flags[n]:
                    flags[n] = f"in a near-null direction of the Fisher information ({lam / top:.1e})"
    return flags


def profile_interval(problem: Problem, result: FitResult, name: str, *, n_side: int = 4,
                     span: float = 3.0) -> dict:
    """Profile likelihood of one parameter: χ² with it held on a grid, the others re-fitted.

    The grid runs ±``span`` Wald standard deviations in ``n_side`` steps each side; the interval
    is where :math:`\\chi^2 - \\chi^2_{min} \\le 3.84` (the 95% quantile of χ²₁), from
    :math:`\\Delta\\chi^2 \\approx a_\\pm (p - \\hat p)^2` fitted to each side's grid points
    (exact for a linear model; two sides for asymmetry). The noise levels stay those of the fit.

    Returns
    -------
    dict
        ``grid`` (values), ``delta_chi2``, ``ci95`` ([lo, hi], None where the grid did not reach
        3.84).
    """
    k = result.names.index(name)
    others = [n for n in result.names if n != name]
    sigma = [result.sigma[c.name] for c in problem.channels]
    best = result.values()
    chi2_min = result.cost
    grid, dchi = [], []
    for side in (-1, 1):
        start = dict(best)
        for j in range(1, n_side + 1):
            v = result.value[k] + side * span * result.std[k] * j / n_side
            held = dict(start, **{name: v})
            if others:
                sc = _Scaled(others, held, problem.params)
                phys = {name: v} if name in PHYSICAL else {}
                mode = {name: v} if name in STRING_MODE else {}
                sub = replace(problem, params=replace(problem.params, **phys),
                              t0=v if name == "t0" else problem.t0,
                              string=dict(problem.string, **mode))
                sol = least_squares(lambda q, p=sub, c=sc: _residuals(p, c, sigma, q), sc.z0,
                                    bounds=(sc.lo, sc.hi), method="trf", diff_step=1e-6,
                                    xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=60)
                start = dict(sc.values(sol.x), **{name: v})
                c2 = float(np.sum(sol.fun ** 2))
            else:
                sc = _Scaled([name], held, problem.params)
                c2 = float(np.sum(_residuals(problem, sc, sigma, sc.z0) ** 2))
            grid.append(v)
            dchi.append(c2 - chi2_min)
    order = np.argsort(grid)
    g = np.array([grid[i] for i in order])
    d = np.array([dchi[i] for i in order])
    v0 = float(result.value[k])
    edges = []
    for side in (g < v0, g > v0):
        # Δχ² ≈ a (v - v̂)² on each side (least squares through the grid points): smooths the
        # small-scale roughness of χ² (model samples straddling a data sample at the phase
        # switches, where the tension steps) and keeps the asymmetry of the two sides
        x2 = (g[side] - v0) ** 2
        a = float(np.dot(x2, d[side]) / np.dot(x2, x2)) if x2.size else 0.0
        edges.append(math.sqrt(3.84 / a) if a > 0.0 else None)
    lo = None if edges[0] is None else v0 - edges[0]
    hi = None if edges[1] is None else v0 + edges[1]
    return {"grid": [float(v) for v in g], "delta_chi2": [float(v) for v in d], "ci95": [lo, hi]}
