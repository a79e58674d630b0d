r"""The identification problem: the measured channels, the model's prediction of them, and the
whitened residuals the solver minimises.

The model is the one the observer propagates (θ_s held, hand fixed;
:mod:`yoyo.observer.analytic.compiled`), started fully wound at rest at the release time
:math:`t_0`. Its outputs are compared with the measured channels:

=========  =====================================================================================
channel    model output
=========  =====================================================================================
``y``      height of the yo-yo centre relative to the fingertip [m] (0 before the release)
``x``      horizontal position of the centre relative to the fingertip [m] (r_s before it)
``force``  string tension at the hand [N]; the weight :math:`m g` while held before the release;
           through the string's elastic mode (:func:`string_filter`) when ``f_s`` is fitted or set
=========  =====================================================================================

The solver works on scaled variables (:class:`ScaledParameters`): :math:`z_i = p_i / p_{i,0}`
(the first guesses), and :math:`(t_0 - t_{0,0}) / 1\,\mathrm{ms}`, bounded a factor
:data:`BOUND_FACTOR` either way (t0 within :data:`T0_BOUND` s). The residuals are whitened by
each channel's noise level :math:`\sigma_c` (:func:`whitened_residuals`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import signal

from yoyo.config import HandConfig, ModelConfig, YoyoParams
from yoyo.observer.analytic.compiled import simulate_fast
from yoyo.observer.analytic.dynamics import YoyoModel, propagated

__all__ = ["PARAMETERS", "PHYSICAL", "STRING_MODE", "UNITS", "CHANNEL_UNITS", "BOUND_FACTOR",
           "T0_BOUND", "T0_SCALE", "HAND_FIXED_TOL", "IdentifyError", "Channel", "Problem",
           "analytic_model", "simulate_release", "predict", "string_filter", "noise_from_differences",
           "check_hand_fixed", "ScaledParameters", "whitened_residuals", "bias", "sensor_lowpass"]

#: Parameters that can be fitted, in the order they are reported.
PARAMETERS = ("m", "r", "l", "l_w", "J", "e", "t0", "f_s", "zeta_s")
#: Those of the yo-yo (``model.params.*``); t0 is the release, f_s and zeta_s the string's
#: elastic mode (force channel only, :func:`string_filter`).
PHYSICAL = ("m", "r", "l", "l_w", "J", "e")
#: The string's elastic mode, fitted when the force log shows it
#: (:func:`yoyo.observer.identify.guess.string_mode_guess`).
STRING_MODE = ("f_s", "zeta_s")
#: Their SI units.
UNITS = {"m": "kg", "r": "m", "l": "m", "l_w": "m", "J": "kg m^2", "e": "N s/rad", "t0": "s",
         "f_s": "Hz", "zeta_s": "-"}
#: Units of the channels.
CHANNEL_UNITS = {"y": "m", "x": "m", "force": "N"}
#: Bounds: each positive parameter within [p0 / BOUND_FACTOR, p0 * BOUND_FACTOR] of its guess.
BOUND_FACTOR = 5.0
#: whitened residual [-] that stands for a non-finite prediction (:func:`whitened_residuals`)
NOT_FINITE_RESIDUAL = 1e6
#: Bounds of the release time around its first guess [s].
T0_BOUND = 0.05
#: Scale of the release time in the solver's variables [s].
T0_SCALE = 1e-3
#: A hand whose height spans more than this is moving [m] (unsupported: fixed hand only).
HAND_FIXED_TOL = 1e-4


class IdentifyError(ValueError):
    """A bad argument to the identification: names the argument, says what is allowed.

    Parameters
    ----------
    argument : str
        The argument at fault (``'names'``, ``'loss'``, ``'optimizer'``).
    reason : str
        What was wrong with it and what is allowed (one line).

    The message is ``'<argument>: <reason>'``.
    """

    def __init__(self, argument: str, reason: str):
        super().__init__(f"{argument}: {reason}")
        self.argument = argument
        self.reason = reason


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
        """Unit of the samples (:data:`CHANNEL_UNITS`)."""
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
    lowpass : float
        Cut-off of the force sensor's first-order low-pass [Hz] (``sensor.lowpass``, from its
        data sheet; 0: none), applied to the predicted force at the channel's own samples as the
        sensor applies it. A transport delay needs no model: it shifts the whole log, release
        included, and the release time takes it.
    held_level : float or None
        The force read while the yo-yo was held at rest [N], m g + b. Given, the sensor's bias
        is the one the mass implies, b = held_level - m g (:func:`bias`), added to every
        predicted force sample: the held samples then fit whatever m is, and m is set by the
        fall's level, m g J/(J + m R²) + b, and the pulses. None: no bias.
    """

    channels: list
    params: YoyoParams
    model: ModelConfig
    hand: HandConfig
    t0: float
    hold: bool = False
    string: dict = field(default_factory=dict)
    lowpass: float = 0.0
    held_level: float | None = None

    @property
    def t_end(self) -> float:
        """Time of the last sample of any channel [s]."""
        return max(float(c.t[-1]) for c in self.channels)

    def channel(self, name: str) -> Channel | None:
        """The channel called ``name``, or None."""
        for c in self.channels:
            if c.name == name:
                return c
        return None


# ----------------------------------------------------------------------------------------------
# The forward model


def analytic_model(problem: Problem, values: dict) -> YoyoModel:
    """The analytic model (θ_s held or ``transition``, :func:`~yoyo.observer.analytic.dynamics.propagated`;
    hand fixed) with the physical parameters of ``values``
    (SI), the others from ``problem.params``."""
    phys = {k: v for k, v in values.items() if k in PHYSICAL}
    p = replace(problem.params, **phys) if phys else problem.params
    return YoyoModel(p, propagated(problem.model), replace(problem.hand, mode="fixed"))


def simulate_release(problem: Problem, values: dict, duration: float | None = None,
                     tension_only: bool = False):
    """The model's trajectory from the release (time origin at t0), for ``values``.

    Parameters
    ----------
    problem : Problem
    values : dict
        Parameter name -> value (SI); the rest from ``problem``.
    duration : float, optional
        Span simulated [s] (default: up to the last sample).
    tension_only : bool
        Sample only the time and the tension (:func:`simulate_fast`; the same values).

    Returns
    -------
    (YoyoModel, Trajectory)
        Trajectory times are relative to the release [s].
    """
    global _last_release
    t0 = values.get("t0", problem.t0)
    # the trajectory depends on the physical parameters and t0 only: a fit's Jacobian column
    # of the string mode (f_s, ζ_s) asks again for the trajectory it has just had
    key = (tuple((k, values[k]) for k in PHYSICAL if k in values), t0, duration, tension_only)
    last = _last_release
    if last is not None and last[0] is problem and last[1] == key:
        return last[2]
    ym = analytic_model(problem, values)
    dur = (problem.t_end - t0 if duration is None else duration) + 2.0 * problem.model.dt
    out = ym, simulate_fast(ym, max(dur, 2.0 * problem.model.dt), dt=problem.model.dt,
                            tension_only=tension_only)
    _last_release = (problem, key, out)
    return out


#: (problem, key, result) of the last :func:`simulate_release` (its callers do not modify it)
_last_release: tuple | None = None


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
        One array per channel, same length as its samples [m or N].
    """
    t0 = values.get("t0", problem.t0)
    force_only = all(c.name not in ("x", "y") for c in problem.channels)    # no geometry needed
    ym, tr = simulate_release(problem, values, tension_only=force_only)
    p = ym.params
    if not force_only:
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
            if problem.lowpass > 0.0:
                v = sensor_lowpass(v, c.t, problem.lowpass)
            if problem.held_level is not None:
                v = v + bias(problem, p.m)
        out.append(v)
    return out


def bias(problem: Problem, m: float) -> float:
    """The force sensor's bias that the mass ``m`` [kg] implies, held_level - m g [N] (0 without
    a held level)."""
    return 0.0 if problem.held_level is None else problem.held_level - m * problem.params.g


def sensor_lowpass(v: np.ndarray, t: np.ndarray, f_c: float) -> np.ndarray:
    """The force sensor's first-order low-pass over samples ``v`` at times ``t`` [s], cut-off
    ``f_c`` [Hz]: y_k = y_(k-1) + a (v_k - y_(k-1)), a = 1 - exp(-2π f_c Δt), settled on the
    first sample; the recursion of :class:`yoyo.observer.measurement.SignalPath`."""
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    a = 1.0 - math.exp(-2.0 * math.pi * f_c * dt)
    y, _ = signal.lfilter([a], [1.0, a - 1.0], v, zi=[(1.0 - a) * v[0]])
    return y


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
    b, a, zi = _string_design(float(f_s), float(zeta_s), float(dt))
    out, _ = signal.lfilter(b, a, tension, zi=zi * tension[0])
    return out


def bilinear_mode(w2: float, c: float, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.bilinear([w2], [1, c, w2], fs)``, the string mode's bilinear transform, bit
    for bit, in ~5 µs instead of ~0.7 ms (issue 20: ~300 designs per drop fit).

    scipy (1.17) builds it with numpy Polynomials: (z + 1) / √(2 fs) and (z − 1) √(2 fs), their
    powers and products (``np.convolve``) and the sum of the terms, then divides by the leading
    denominator coefficient. Every coefficient here is that same sequence of IEEE operations
    (two-term sums are exact to reorder); ``tests/observer/test_identify_plant.py`` asserts
    equality with scipy. Where scipy would warn of a badly conditioned numerator (|b| <= 1e-14),
    this is scipy's own call."""
    fac = math.sqrt(fs * 2)
    p, f = 1.0 / fac, fac
    pp = p * p
    pp2 = pp + pp                            # zp1**2 = [pp, 2pp, pp]; zm1**2 = [f², -2f², f²]
    ff = f * f
    cpf = (c * p) * f                        # c zp1 zm1 = [-cpf, 0, cpf]
    d0 = (w2 * pp + -cpf) + ff
    d1 = (w2 * pp2 + 0.0) + (-ff + -ff)
    d2 = (w2 * pp + cpf) + ff
    b = np.array([w2 * pp, w2 * pp2, w2 * pp]) / d2
    if np.any(np.abs(b) <= 1e-14) or not math.isfinite(d2) or d2 == 0.0:
        return signal.bilinear([w2], [1.0, c, w2], fs=fs)
    return b, np.array([d2, d1, d0]) / d2


@functools.lru_cache(maxsize=64)
def _string_design(f_s: float, zeta_s: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The string mode's digital filter (b, a) and its unit step state ``lfilter_zi(b, a)``.

    Kept for the last few (f_s, ζ_s, dt): a fit's Jacobian varies one parameter at a time, so
    most residual calls ask for a design already made (scipy's ``bilinear`` cost ~0.7-2 ms a call,
    a third of the drop calibration's time before :func:`bilinear_mode`; issue 20). The same
    arrays as computing them again (read-only)."""
    w = 2.0 * math.pi * f_s
    b, a = bilinear_mode(w * w, 2.0 * zeta_s * w, 1.0 / dt)
    zi = signal.lfilter_zi(b, a)
    for arr in (b, a, zi):
        arr.setflags(write=False)
    return b, a, zi


# ----------------------------------------------------------------------------------------------
# The data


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
    """Raise ValueError if the hand height ``y_t`` [m] spans more than :data:`HAND_FIXED_TOL`;
    ``what`` names the data in the message."""
    if y_t is None:
        return
    span = float(np.ptp(y_t))
    if span > HAND_FIXED_TOL:
        raise ValueError(f"{what}: column y_t moves by {span * 1e3:.3g} mm; identify models a "
                         f"fixed hand only (allowed span <= {HAND_FIXED_TOL * 1e3:g} mm): a moving "
                         f"hand is a limit of this version")


# ----------------------------------------------------------------------------------------------
# The solver's variables and residuals


class ScaledParameters:
    """The solver's variables z of the fitted parameters, and their bounds.

    Parameters
    ----------
    names : list of str
        Fitted parameters.
    guess : dict
        Their first guesses (SI): the scales (t0: the offset, scale :data:`T0_SCALE`).
    params : YoyoParams
        Scale of a parameter whose guess is 0.

    Attributes
    ----------
    names : list of str
    scale, offset : ndarray
        p = offset + scale z (SI).
    z0 : ndarray
        The first guesses in z (1, and 0 for t0).
    lo, hi : ndarray
        Bounds on z.
    """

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
        """Parameter name -> value (SI) at z."""
        p = self.offset + self.scale * np.asarray(z)
        return dict(zip(self.names, (float(v) for v in p)))


def whitened_residuals(problem: Problem, scaled: ScaledParameters, sigma: list[float], z) -> np.ndarray:
    """(model - data) / σ_c of every used sample, channel after channel [-].

    Parameters
    ----------
    problem : Problem
    scaled : ScaledParameters
    sigma : list of float
        Noise level of each channel [its unit].
    z : array_like
        The solver's variables.

    A model that fails where the search wanders (a degenerate spool, l_w -> 0) gives non-finite
    predictions; they come back as :data:`NOT_FINITE_RESIDUAL`, a wall the solver turns away
    from, instead of NaNs that break its SVD.
    """
    pred = predict(problem, scaled.values(z))
    r = np.concatenate([((pv - c.value) / s)[c.use] for pv, c, s in zip(pred, problem.channels, sigma)])
    if not np.all(np.isfinite(r)):
        r = np.nan_to_num(r, nan=NOT_FINITE_RESIDUAL, posinf=NOT_FINITE_RESIDUAL,
                          neginf=-NOT_FINITE_RESIDUAL)
    return r
