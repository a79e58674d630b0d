"""The robot calibrates its yo-yo before it plays (``observer.calibration = drop``).

The robot locks its hand, holds the yo-yo fully wound at rest for ``observer.calibration_hold``
s, releases it and lets it bounce open loop for ``observer.calibration_time`` s, reading its own
force sensor (``sensor.*``: rate, noise, bias, path) the whole time. The log is fitted by the
analytic model exactly as ``yoyo identify --force`` does (:mod:`yoyo.observer.identify`), and the
observer's model then believes the identified m, r, l_w, J, e (``model.params.*``) instead of
what the config says. Whatever the config's model believes beforehand only seeds nothing: the
fit starts from its own closed-form first guesses, and the fixed parameters (l, m_t, g) come
from the config's model. With ``observer.calibration_model = best`` the model's structure is
tested too: when ``model.variant`` fits the drop poorly the other variant is fitted, and the
robot believes whichever leaves the smaller force residual.

The robot believes the fit only if it is evidence (:func:`yoyo.observer.identify.assess`: the
model explains the drop, no parameter on a search bound) and the identified yo-yo keeps the
config's rules; otherwise the calibration is refused and the robot believes its config. The
record says which (``status``: ``accepted`` / ``refused``, ``reason``).
"""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
from threadpoolctl import threadpool_limits

from yoyo.config import Config, ConfigError, ModelConfig

#: The model structures the self-calibration can choose from: every ``model.variant``.
MODEL_VARIANTS = next(f for f in fields(ModelConfig) if f.name == "variant").metadata["check"].spec["options"]

__all__ = ["drop_log", "self_calibrate", "MODEL_VARIANTS", "RESIDUAL_NOISE_FACTOR", "BIAS_TRIGGER",
           "BIAS_GAIN", "BIAS_MIN"]


def drop_log(cfg: Config, plant: str = "mujoco") -> dict[str, np.ndarray]:
    """The force log of the drop test on the real yo-yo (``cfg.yoyo``), hand locked.

    Returns
    -------
    dict
        ``t`` [s] from the start of the hold, ``force`` [N], ``y_t`` [m], ``u`` [N].
    """
    from yoyo.twin.sensor import force_log

    o = cfg.observer
    if plant == "mujoco":
        from yoyo.twin.open_loop import run_plant

        _, rec = run_plant(cfg, o.calibration_time, hand_mode="fixed", tension_only=True)
        s = rec["samples"]
        t, tension = s["t"], s["tension"]
    else:
        from yoyo.observer.analytic.compiled import simulate_fast
        from yoyo.observer.analytic.dynamics import YoyoModel

        model = YoyoModel(cfg.yoyo, replace(cfg.model, theta_s="held"), replace(cfg.hand, mode="fixed"))
        tr = simulate_fast(model, o.calibration_time, dt=cfg.model.dt)
        t, tension = tr.t, tr.tension
    return force_log(cfg, t, tension, o.calibration_hold)


#: The other model structures are fitted too when the configured one leaves a force residual
#: above this many times the sensor's noise (a right model leaves about the noise, plus the
#: plant's unmodelled effects; the threshold only saves the extra fits' time, the choice is
#: always the smallest residual).
RESIDUAL_NOISE_FACTOR = 2.0

#: The drop is fitted again with a sensor bias (the one the mass implies, b = held level - m g:
#: :attr:`~yoyo.observer.identify.Problem.held_level`) when the fit without one leaves a model
#: error above this fraction of the pulse height (a right model of TABLE II's drop leaves 1.1%,
#: a 0.2 N bias 3%), and the bias is kept when it brings the model error below BIAS_GAIN x what
#: it was. (Fitted on every drop, a bias takes up some of the plant's own model error, -3.6 mN
#: on TABLE II's yo-yo, and costs the nominal observer 0.5% -> 0.85% of θ̇ error.)
BIAS_TRIGGER = 0.02
BIAS_GAIN = 0.75
#: ... and only when the bias it finds is at least this large [N]: a smaller one is not separated
#: from the structure's own error (measured on TABLE II's yo-yo: ±0.2 N found within 5 mN, ±0.08 N
#: not: a wrong valley or a refusal, docs/limits.md), and on a yo-yo with no bias at all the bias
#: fit took up the model's error as b = -11 mN with m +2.9% (a 36 g yo-yo of the sweep).
BIAS_MIN = 0.1


def self_calibrate(cfg: Config, plant: str = "mujoco") -> tuple[Config, dict]:
    """Drop test, fit, and the config the robot then plays with.

    With ``observer.calibration_model = best`` the other ``model.variant`` is fitted as well when
    the configured one fits the drop poorly (:data:`RESIDUAL_NOISE_FACTOR`), and the robot
    believes the structure that fits best: a model bank of two, chosen by the data.

    Returns
    -------
    (Config, dict)
        ``cfg`` with ``model.params.*`` (and ``model.variant``) set to what the drop identified,
        and a record of the calibration: ``variant``, ``params`` {name: {value, std}}, ``alpha0``
        (rescaled so that α0 e stays as configured), ``residual_rms`` [N],
        ``residual_rms_by_variant`` {variant: [N]} (the structures fitted), ``n_samples``,
        ``release`` [s] (no wall time: the same seed gives the same record, byte for byte).
    """
    from yoyo.observer.identify import bias, detect_release

    log = drop_log(cfg, plant)
    t0, hold = detect_release(log["t"], log["force"])
    # one BLAS thread: the fit's algebra is (samples x 6); a second thread doubled the CPU it
    # used for the same wall time and the same bits (measured: 2.4 s wall, 4.5 s CPU -> 2.5 s)
    with threadpool_limits(limits=1, user_api="blas"):
        fits = _fit_variants(cfg, log, t0, hold)
    if not fits:
        return cfg, {"status": "refused", "reason": "no model structure could be fitted to the drop",
                     "n_samples": int(log["t"].size)}
    # the structure that fits best among those the guard accepts (a refused fit, e.g. one whose
    # mass does not carry the held weight, can still leave the smaller residual), else the best
    accepted = [v for v in fits if fits[v][2].accepted] or list(fits)
    best = min(accepted, key=lambda v: fits[v][0].residual_rms["force"])
    res, found, verdict = fits[best]
    overrides = {f"model.params.{n}": v for n, (v, _) in found.items()}
    overrides["model.variant"] = best
    offset = bias(res.problem, res.values().get("m", cfg.model_params.m))
    if offset:
        overrides["observer.force_offset"] = offset          # the robot tares its sensor
    if "e" in found and cfg.model_params.e > 0.0:
        # the push is alpha x the Eq. (23) bracket, which is proportional to e: keep alpha0 e,
        # the push the controller starts with, as it was tuned
        overrides["control.alpha0"] = cfg.control.alpha0 * cfg.model_params.e / found["e"][0]
    status, reason, calibrated = "refused", verdict.reason, cfg
    if verdict.accepted:
        try:
            status, calibrated = "accepted", cfg.with_overrides(overrides)
        except ConfigError as exc:      # the identified yo-yo breaks a rule of the config
            reason = f"the identified yo-yo breaks a config rule ({exc})"
    info = {"status": status, "reason": reason, "variant": best,
            "params": {n: {"value": v, "std": s} for n, (v, s) in found.items()},
            "alpha0": calibrated.control.alpha0, "force_offset": calibrated.observer.force_offset,
            "residual_rms": {k: float(v) for k, v in res.residual_rms.items()},
            "residual_rms_by_variant": {v: float(f[0].residual_rms["force"]) for v, f in fits.items()},
            "model_error": verdict.model_error, "pulse_height": verdict.pulse_height,
            "n_samples": int(log["t"].size), "release": float(res.values().get("t0", t0))}
    return calibrated, info


def _fit_variants(cfg: Config, log: dict, t0: float, hold: float) -> dict:
    """{variant: (FitResult, believed {name: (value, std)}, Verdict)} of the structures fitted:
    ``model.variant``, and the others when it fits poorly (``observer.calibration_model =
    best``, :data:`RESIDUAL_NOISE_FACTOR`). A structure whose fit fails is left out."""

    def fit_variant(v: str) -> None:
        try:
            fits[v] = _fit_drop(cfg if v == cfg.model.variant else cfg.with_overrides({"model.variant": v}),
                                log, t0, hold)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):   # the fit failed: no evidence
            pass

    variant = cfg.model.variant
    fits: dict = {}
    fit_variant(variant)
    poor = (variant not in fits
            or fits[variant][0].residual_rms["force"] > RESIDUAL_NOISE_FACTOR * cfg.sensor.noise)
    if cfg.observer.calibration_model == "best" and poor:
        for other in (o for o in MODEL_VARIANTS if o != variant):
            fit_variant(other)
    return fits


def _fit_drop(cfg: Config, log: dict, t0: float, hold: float):
    """Fit the drop's force log with ``cfg.model``; (FitResult, {name: (value, std)} believed,
    Verdict)."""
    from yoyo.observer.identify import (
        FLAG_REL_HALF_WIDTH,
        PHYSICAL,
        Z95,
        Channel,
        Problem,
        assess,
        bias,
        fit,
        held_level,
        held_mass,
        identifiable_default,
    )

    problem = Problem([Channel("force", log["t"], log["force"])], cfg.model_params, cfg.model,
                      cfg.hand, t0=t0, hold=hold, lowpass=cfg.sensor.lowpass)
    names = identifiable_default(problem)
    res = fit(problem, names)
    verdict = assess(res, res.problem)
    level = held_level(problem.channels[0], t0) if hold else None
    if level is not None and verdict.model_error > BIAS_TRIGGER * verdict.pulse_height:
        # a sensor bias reads as weight while held (m g + b) and lifts the whole fall: fit again
        # with the bias the mass implies, and keep it if it explains the drop clearly better
        with_b = fit(replace(problem, held_level=level), names)
        verdict_b = assess(with_b, with_b.problem)
        b = bias(with_b.problem, with_b.values().get("m", problem.params.m))
        if verdict_b.model_error < BIAS_GAIN * verdict.model_error and abs(b) >= BIAS_MIN:
            res, verdict = with_b, verdict_b
    pinned = None
    if verdict.rule == "weight":
        # the fit moved m off the weight the hand felt, to line the pulses up (the structure's
        # own error, e.g. a heavy yo-yo's snapping string): the hold is a scale, so take m from
        # it and fit the rest again; believed only if that fit passes the guard in its own right
        pinned = held_mass(problem.channels[0], t0, problem.params.g)
        p_m = replace(problem, params=replace(problem.params, m=pinned[0]))
        res_m = fit(p_m, [n for n in names if n != "m"])
        verdict_m = assess(res_m, res_m.problem)
        if verdict_m.accepted:
            res, verdict = res_m, verdict_m
        else:
            pinned = None
    # believe what the log pins down: a 95% interval within FLAG_REL_HALF_WIDTH of the value.
    # (Not the fit's near-null-direction flag: r and e are strongly correlated in a drop, and
    # whether the normalised Fisher information's smallest eigenvalue falls under its threshold
    # depends on where the fit started, while their intervals stay ~0.1% wide.)
    found = {n: (float(v), float(s)) for n, v, s in zip(res.names, res.value, res.std)
             if n in PHYSICAL and np.isfinite(s) and Z95 * s <= FLAG_REL_HALF_WIDTH * abs(v)}
    if pinned is not None:
        found = {"m": pinned, **found}
    return res, found, verdict

