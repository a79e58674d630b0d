r"""The fit: least squares of the analytic model to the data, in stages of a growing horizon.

The chosen parameters minimise

.. math::  \chi^2(p) = \sum_c \sum_{i \in c} \left(\frac{\hat y_{c}(t_i; p) - y_{c,i}}{\sigma_c}
           \right)^2

with each channel weighted by its own noise level :math:`\sigma_c`, estimated from the fit's
residuals (:math:`\sigma_c^2 = \sum_{i\in c} r_i^2 / (n_c - \sum_{i \in c} h_{ii})`, h the
leverages of the whitened Jacobian, so that the p degrees of freedom the fit absorbs are shared
among the channels that fix them), in the scaled, bounded variables of
:class:`~yoyo.observer.identify.problem.ScaledParameters`.

Real logs (the MuJoCo plant's, a robot's) differ from the model, and least squares on a pulse
train has a minimum wherever the model's pulses line up with some of the data's: the fit grows
its horizon (:data:`CONTINUATION_BOTTOMS`), from the first bottoms seen in the data
(:func:`~yoyo.observer.identify.guess.data_bottoms`) to all, each stage started from the last.
A force log that rings after the release (an elastic string let go unstretched,
:func:`~yoyo.observer.identify.guess.ringing_end`) has the ringing left out and the string mode
fitted. The uncertainty is :mod:`yoyo.observer.identify.intervals`'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares

from yoyo.observer.identify.guess import RELEASE_GUARD, data_bottoms, first_guess, ringing_end
from yoyo.observer.identify.intervals import (
    LOSSES,
    flag_undetermined,
    identifiable_default,
    irls_weights,
    jacobian,
    wald_intervals,
    whitened_jacobian,
)
from yoyo.observer.identify.problem import (
    PARAMETERS,
    STRING_MODE,
    T0_BOUND,
    Channel,
    IdentifyError,
    Problem,
    ScaledParameters,
    analytic_model,
    noise_from_differences,
    predict,
    whitened_residuals,
)

__all__ = ["CONTINUATION_BOTTOMS", "CONTINUATION_FRACTION", "STAGE_TOL", "OPTIMIZERS", "FitResult",
           "check_names", "fit"]

#: Growing-horizon continuation (:func:`fit`): the fit is made first over the data up to the
#: 2nd measured bottom (the stage ends halfway to the next), then the 5th, 12th, ..., each stage
#: started from the last one's estimate, and last over all the data; a stage is left out when it
#: would span more than :data:`CONTINUATION_FRACTION` of the bottoms in the data.
CONTINUATION_BOTTOMS = (2, 5, 12, 30, 75, 200)
CONTINUATION_FRACTION = 0.8
#: Tolerance (xtol, ftol, gtol) of the continuation's stages before the last.
STAGE_TOL = 1e-8
#: The solvers :func:`fit` can use.
OPTIMIZERS = ("scipy", "mujoco")


@dataclass
class FitResult:
    """Outcome of :func:`fit` (SI units; see the module doc for the rules).

    Attributes
    ----------
    names : list of str
        Fitted parameters, in :data:`~yoyo.observer.identify.problem.PARAMETERS` order.
    value, std : ndarray
        Estimates and their standard deviations.
    ci95 : ndarray, shape (p, 2)
        95% intervals (Wald, or profile likelihood where :attr:`ci95_method` says so).
    correlation, covariance : ndarray, shape (p, p)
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
    cost : float
        χ² at the estimate, with the final noise levels [-].
    nfev : int
        Model evaluations.
    message, optimizer, loss : str
        The solver's last message, the solver and the loss used.
    ci95_method : dict
        Name -> 'wald' or 'profile'.
    profile : dict
        Name -> profile likelihood (:func:`~yoyo.observer.identify.intervals.profile_interval`).
    sensor_sigma : dict
        Per channel: noise level from the data's third differences
        (:func:`~yoyo.observer.identify.problem.noise_from_differences`).
    stages : list of dict
        The continuation's stages before the last: ``bottoms``, ``t_end`` [s], ``values``,
        ``model_evaluations``.
    excluded : dict
        Channel -> [t_start, t_end] [s] left out (the ringing after the release).
    problem : Problem or None
        The problem as fitted: the caller's, with the samples left out (``Channel.use``) and the
        string mode held (``Problem.string``); what the predictions and profiles of this result
        are made on.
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
    problem: Problem | None = None

    def misfit(self) -> dict:
        """Per channel: noise level of the residuals / the sensor's own (third differences) [-];
        near 1 when the model explains the data to their noise."""
        return {c: self.sigma[c] / self.sensor_sigma[c] for c in self.sigma
                if self.sensor_sigma.get(c)}

    def values(self) -> dict:
        """Fitted parameter -> estimate (SI)."""
        return dict(zip(self.names, (float(v) for v in self.value)))

    def relative_std(self) -> dict:
        """Fitted parameter -> std / |value| [-] (nan for t0)."""
        return {n: (float(s / abs(v)) if n != "t0" and v != 0 else float("nan"))
                for n, v, s in zip(self.names, self.value, self.std)}


def check_names(problem: Problem, names) -> list[str]:
    """The parameters ``names`` to fit, checked against ``problem`` and in
    :data:`~yoyo.observer.identify.problem.PARAMETERS` order.

    Raises
    ------
    IdentifyError
        (argument ``names``) an unknown parameter, or ``m`` without a force channel.
    """
    for n in names:
        if n not in PARAMETERS:
            raise IdentifyError("names", f"unknown parameter {n!r}, allowed {', '.join(PARAMETERS)}")
    if "m" in names and problem.channel("force") is None:
        raise IdentifyError("names", "m cannot be identified from the yo-yo's motion alone (only J/m "
                                     "and e/m show in it): add a force channel or leave m out")
    return [n for n in PARAMETERS if n in names]


def _check_options(loss: str, optimizer: str) -> None:
    """Raise :class:`IdentifyError` for a loss or an optimizer :func:`fit` cannot use."""
    if optimizer not in OPTIMIZERS:
        raise IdentifyError("optimizer", f"unknown {optimizer!r}, allowed {', '.join(OPTIMIZERS)}")
    if loss not in LOSSES:
        raise IdentifyError("loss", f"unknown loss {loss!r}, allowed {', '.join(LOSSES)}")
    if optimizer == "mujoco" and loss != "linear":
        raise IdentifyError("loss", "the mujoco optimizer supports 'linear' only")


def fit(problem: Problem, names: list[str] | None = None, *, loss: str = "linear",
        optimizer: str = "scipy", guess: dict | None = None, horizon: bool = True,
        skip_ringing: bool = True) -> FitResult:
    """Least-squares fit of the analytic model to the data (see the module doc).

    Parameters
    ----------
    problem : Problem
        Left as it is: the fit works on a copy (:attr:`FitResult.problem`).
    names : list of str, optional
        Parameters to fit (subset of :data:`~yoyo.observer.identify.problem.PARAMETERS`);
        default :func:`~yoyo.observer.identify.intervals.identifiable_default`.
    loss : {'linear', 'soft_l1', 'huber', 'cauchy', 'arctan'}
        scipy's robust losses on the whitened residuals (f_scale = 1 noise level); with a robust
        loss the noise levels are estimated by the MAD of the residuals and the covariance uses
        the loss's IRLS weights (an approximation).
    optimizer : {'scipy', 'mujoco'}
        ``scipy.optimize.least_squares`` (trf, bounds) or ``mujoco.minimize.least_squares``.
    guess : dict, optional
        First guesses (default :func:`~yoyo.observer.identify.guess.first_guess`).
    horizon : bool
        Growing-horizon continuation (:data:`CONTINUATION_BOTTOMS`): fit over the first bottoms
        of the data first, then over more, then over all; False: over all the data at once.
    skip_ringing : bool
        Leave the force samples of the ringing after the release out
        (:func:`~yoyo.observer.identify.guess.ringing_end`).

    Returns
    -------
    FitResult

    Raises
    ------
    IdentifyError
        Bad names (:func:`check_names`), an unknown loss or optimizer, a robust loss with mujoco.
    """
    _check_options(loss, optimizer)
    problem = replace(problem, channels=[replace(c) for c in problem.channels],
                      string=dict(problem.string))
    names = check_names(problem, identifiable_default(problem) if names is None else list(names))
    guess, notes = first_guess(problem, names) if guess is None else (guess, {n: "given" for n in names})
    _hold_string_mode(problem, names)
    excluded = _leave_out(problem, names, guess, skip_ringing)
    sc = ScaledParameters(names, guess, problem.params)
    sigma = _sensor_noise(problem)
    sensor_sigma = {c.name: float(s) for c, s in zip(problem.channels, sigma)}
    z, nfev, stages = (_continuation(problem, sc, sigma, guess, loss, optimizer) if horizon
                       else (sc.z0.copy(), 0, []))
    z, n, message, sigma, Jw = _final_stage(problem, sc, sigma, z, loss, optimizer)
    value, std, ci, corr, cov, F = wald_intervals(Jw, sc, z)
    flags = flag_undetermined(names, value, std, F)
    rms, nsamp, chi2 = _residual_summary(problem, sc, sigma, z)
    return FitResult(
        names=names, value=value, std=std, ci95=ci, correlation=corr, covariance=cov,
        identifiable={n: not flags[n] for n in names}, flags=flags, initial=dict(guess),
        initial_notes=notes, fixed=_fixed(problem, names),
        sigma={c.name: float(s) for c, s in zip(problem.channels, sigma)},
        residual_rms=rms, n_samples=nsamp, cost=chi2, nfev=nfev + n, message=str(message),
        optimizer=optimizer, loss=loss, ci95_method={n: "wald" for n in names},
        sensor_sigma=sensor_sigma, stages=stages, excluded=excluded, problem=problem)


def _hold_string_mode(problem: Problem, names: list[str]) -> None:
    """One of the string mode's pair fitted: the other is held in ``problem.string`` at the
    problem's value, or its first guess."""
    fitted_mode = [k for k in STRING_MODE if k in names]
    if fitted_mode and len(fitted_mode) < len(STRING_MODE):
        g = first_guess(problem, list(STRING_MODE))[0]
        problem.string = {k: problem.string.get(k, g[k]) for k in STRING_MODE if k not in names}


def _leave_out(problem: Problem, names: list[str], guess: dict, skip_ringing: bool) -> dict:
    """Leave force samples out of the fit (``Channel.use``): those at the release's step when
    t0 is fitted, and with ``skip_ringing`` the ringing of an elastic string after the release
    (none in an inextensible string's log). Returns channel -> [t_from, t_to] [s] of the
    ringing left out."""
    fc = problem.channel("force")
    excluded = {}
    if fc is None:
        return excluded
    if "t0" in names:
        fc.use = fc.use & (np.abs(fc.t - guess["t0"]) > RELEASE_GUARD)
    if skip_ringing:
        t0g = guess.get("t0", problem.t0)
        t1 = ringing_end(fc, t0g)
        if t1 > t0g + RELEASE_GUARD:
            # with the ringing left out, the release time is set by the pulse train; the held
            # samples it may move over (T0_BOUND) go too, or the few the model's step lands on
            # would pin it
            t_from = t0g - T0_BOUND if "t0" in names else t0g
            fc.use = fc.use & ~((fc.t > t_from) & (fc.t < t1))
            excluded["force"] = [float(t_from), float(t1)]
    return excluded


def _continuation(problem: Problem, sc: ScaledParameters, sigma: list[float], guess: dict,
                  loss: str, optimizer: str) -> tuple[np.ndarray, int, list]:
    """The growing horizon's stages before the last: (z, model evaluations, stages).

    A pulse train's χ² has a minimum wherever the model's pulses line up with some of the data's,
    so the horizon grows from the first bottoms, where the first guesses are close, each stage
    starting from the last estimate."""
    z, nfev, stages = sc.z0.copy(), 0, []
    bt = data_bottoms(problem, guess.get("t0", problem.t0))
    for k in CONTINUATION_BOTTOMS:
        if k >= bt.size or k > CONTINUATION_FRACTION * bt.size:
            break
        t_end = 0.5 * (bt[k - 1] + bt[k])
        sub = _truncated(problem, t_end)
        z, n, _ = _solve(lambda q, p=sub, s=sigma: whitened_residuals(p, sc, s, q), sc, z, loss,
                         optimizer, tol=STAGE_TOL)
        nfev += n
        stages.append({"bottoms": k, "t_end": float(t_end), "values": sc.values(z),
                       "model_evaluations": n})
    return z, nfev, stages


def _final_stage(problem: Problem, sc: ScaledParameters, sigma: list[float], z: np.ndarray,
                 loss: str, optimizer: str):
    """The fit over all the data from ``z``, re-made (up to 3 times) while the noise levels of
    several channels move by 2% or more.

    Returns
    -------
    (z, model evaluations, message, sigma, Jw)
        The estimate, the solver's message, the final noise levels, and the whitened Jacobian
        with them (:func:`~yoyo.observer.identify.intervals.whitened_jacobian`).
    """
    nfev = 0
    for _ in range(3):
        z, n, message = _solve(lambda q, s=sigma: whitened_residuals(problem, sc, s, q), sc, z, loss,
                               optimizer)
        nfev += n
        new_sigma, J, w = _noise_update(problem, sc, sigma, z, loss)
        nfev += 2 * z.size
        ratio = np.array(new_sigma) / np.array(sigma)
        sigma_old, sigma = sigma, new_sigma
        # one channel: the weights do not move the optimum; several: refit if they moved
        if len(sigma) == 1 or np.max(ratio) / np.min(ratio) < 1.02:
            break
    return z, nfev, message, sigma, whitened_jacobian(problem, J, w, sigma_old, sigma)


def _noise_update(problem: Problem, sc: ScaledParameters, sigma: list[float], z: np.ndarray,
                  loss: str):
    """Noise levels from the residuals at z (leverage-corrected; robust loss: MAD), the Jacobian
    there of the residuals whitened with the old noise levels ``sigma``, and the robust loss's
    IRLS weights."""
    def fun(q):
        return whitened_residuals(problem, sc, sigma, q)
    r = fun(z)
    J = jacobian(fun, z, lo=sc.lo)
    w = np.ones(r.size) if loss == "linear" else irls_weights(loss, r)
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
    return new, J, w


def _solve(fun, sc: ScaledParameters, z0, loss: str, optimizer: str, tol: float = 1e-10):
    """Minimise |fun(z)|² within the bounds; returns (z, model evaluations, message)."""
    calls = [0]

    def counted(q):
        calls[0] += 1
        return fun(q)
    if optimizer == "mujoco":
        from mujoco import minimize  # only on request: observer code does not need MuJoCo

        def vec(Z):
            return np.column_stack([counted(Z[:, k]) for k in range(Z.shape[1])])
        z, trace = minimize.least_squares(z0, vec, bounds=(sc.lo, sc.hi), verbose=0, eps=1e-6,
                                          xtol=tol, gtol=tol)
        return np.asarray(z).ravel(), calls[0], f"mujoco.minimize: {len(trace)} iterations"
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


def _sensor_noise(problem: Problem) -> list[float]:
    """Each channel's noise level from the third differences of its used samples [its unit]
    (1 if it has none): the first weights."""
    sigma = []
    for c in problem.channels:
        s = noise_from_differences(c.value[c.use])
        sigma.append(s if math.isfinite(s) and s > 0 else 1.0)
    return sigma


def _residual_summary(problem: Problem, sc: ScaledParameters, sigma: list[float],
                      z: np.ndarray) -> tuple[dict, dict, float]:
    """At z: per channel the RMS of the residuals of the used samples [its unit] and their
    count; and χ² with the noise levels ``sigma`` [-]."""
    rms, nsamp = {}, {}
    for c, pv in zip(problem.channels, predict(problem, sc.values(z))):
        r = (pv - c.value)[c.use]
        rms[c.name] = float(np.sqrt(np.mean(r * r)))
        nsamp[c.name] = int(np.count_nonzero(c.use))
    return rms, nsamp, float(np.sum(whitened_residuals(problem, sc, sigma, z) ** 2))


def _fixed(problem: Problem, names: list[str]) -> dict:
    """Every parameter not fitted -> the value the model used (SI)."""
    params = analytic_model(problem, {}).params
    fixed = {k: getattr(params, k) for k in ("m", "r", "l", "l_w", "J", "e", "m_t", "g")
             if k not in names}
    if "t0" not in names:
        fixed["t0"] = problem.t0
    fixed.update({k: float(v) for k, v in problem.string.items() if k not in names})
    return fixed
