"""Identification of the analytic model's parameters from a force log or motion capture (DESIGN §9).

The model is the one the observer propagates (θ_s held, hand fixed), started fully wound at rest
at the release; the chosen parameters (any of ``m, r, l, l_w, J, e``, the release time ``t0``
and the string mode ``f_s``, ``zeta_s``) minimise the whitened least squares of its outputs
against the measured channels. By concept:

- :mod:`~yoyo.observer.identify.problem`: the data (:class:`Channel`, :class:`Problem`) and
  the model's prediction of them (:func:`predict`);
- :mod:`~yoyo.observer.identify.guess`: the release, the bottoms and the string's ringing in
  the data, and the closed-form first guesses (:func:`first_guess`);
- :mod:`~yoyo.observer.identify.solver`: the fit (:func:`fit`, returning :class:`FitResult`);
- :mod:`~yoyo.observer.identify.intervals`: the uncertainty (covariance, flags,
  :func:`profile_interval`) and what the data can identify (:func:`identifiable_default`);
- :mod:`~yoyo.observer.identify.verdict`: whether a fit is evidence (:func:`assess`).

The hand must be fixed: a moving hand is a limit of this version (:func:`check_hand_fixed`).
This package does not import MuJoCo (but for ``fit(..., optimizer='mujoco')``).
"""

from yoyo.observer.identify.guess import (
    RELEASE_GUARD,
    RING_WINDOW,
    bottoms_force,
    bottoms_mocap,
    data_bottoms,
    detect_release,
    first_guess,
    held_level,
    held_mass,
    ringing_end,
    string_mode_guess,
)
from yoyo.observer.identify.intervals import (
    FLAG_REL_HALF_WIDTH,
    FLAG_T0_HALF_WIDTH,
    NULL_COMPONENT,
    NULL_EIGENVALUE,
    Z95,
    identifiable_default,
    profile_interval,
)
from yoyo.observer.identify.problem import (
    HAND_FIXED_TOL,
    PARAMETERS,
    PHYSICAL,
    STRING_MODE,
    UNITS,
    Channel,
    IdentifyError,
    Problem,
    bias,
    check_hand_fixed,
    noise_from_differences,
    predict,
    sensor_lowpass,
    simulate_release,
    string_filter,
)
from yoyo.observer.identify.solver import FitResult, check_names, fit
from yoyo.observer.identify.verdict import (
    MODEL_ERROR_LIMIT,
    WEIGHT_TOLERANCE,
    Verdict,
    assess,
    pulse_height,
    weight_mismatch,
)

__all__ = ["PARAMETERS", "PHYSICAL", "STRING_MODE", "UNITS", "IdentifyError", "Channel", "Problem",
           "FitResult", "predict", "simulate_release", "string_filter", "sensor_lowpass", "bias", "fit",
           "check_names",
           "identifiable_default", "first_guess", "detect_release", "check_hand_fixed",
           "profile_interval", "noise_from_differences", "FLAG_REL_HALF_WIDTH", "FLAG_T0_HALF_WIDTH",
           "NULL_EIGENVALUE", "NULL_COMPONENT", "Z95", "HAND_FIXED_TOL", "RELEASE_GUARD",
           "RING_WINDOW", "bottoms_force", "bottoms_mocap", "data_bottoms", "ringing_end",
           "string_mode_guess", "held_level", "held_mass", "MODEL_ERROR_LIMIT", "WEIGHT_TOLERANCE",
           "Verdict", "assess", "pulse_height", "weight_mismatch"]
