r"""Calibrate the MuJoCo plant itself to a recording, through ``mujoco.sysid`` (issue 13).

:func:`calibrate` fits ``yoyo.*`` and ``plant.*`` config keys of the full plant
(:mod:`yoyo.tools.sysid.plant_keys`), as factors on their starting values, to a recording
(:mod:`yoyo.tools.sysid.plant_recording`) by :func:`mujoco.sysid.optimize` on the sysid problem
of :mod:`yoyo.tools.sysid.sysid_problem`. The intervals are sysid's own
(:func:`mujoco.sysid.calculate_intervals`, which pools one variance over all the residuals: each
channel's is whitened by its noise level), widened by a parametric bootstrap where it spreads
further; :func:`jacobian_identifiability` says what the whitened Jacobian says about each key.

Units: SI; factors and relative standard deviations are dimensionless.
"""

from __future__ import annotations

import contextlib
import io
import math
from dataclasses import dataclass, field

import numpy as np

from yoyo.config import Config
from yoyo.observer.identify import NULL_EIGENVALUE
from yoyo.tools.sysid.plant_keys import check_keys, key_value
from yoyo.tools.sysid.plant_recording import CalibrationError, Recording, WeightedChannel
from yoyo.tools.sysid.sysid_problem import FD_STEP, FD_STEP_T0, SysidProblem

__all__ = ["IDENTIFIABLE_HALF_WIDTH", "BOOTSTRAP_STREAM", "CORRELATION_WARN", "Calibration", "calibrate",
           "jacobian_identifiability"]

#: Identifiable: a 95% half-width at most this fraction of the value (the calibration issue's
#: acceptance bound; ``yoyo identify`` uses 50%) and no part in a near-null direction of the
#: normalised Fisher information (:data:`yoyo.observer.identify.NULL_EIGENVALUE`).
IDENTIFIABLE_HALF_WIDTH = 0.25
#: Stream of the bootstrap's noise in its seed sequence.
BOOTSTRAP_STREAM = 13
#: A pair correlated beyond this gets a note: the Monte Carlo of docs/calibrate.md found the
#: Wald intervals of such a pair narrower than the seed-to-seed spread.
CORRELATION_WARN = 0.9


@dataclass
class Calibration:
    """The result of :func:`calibrate` (values in the keys' SI units unless stated)."""

    keys: list[str]                 # fitted config keys (and 't0' last if the release is fitted)
    initial: dict                   # key -> starting value
    value: dict                     # key -> estimate
    std: dict                       # key -> standard deviation
    ci95: dict                      # key -> [lo, hi]
    rel_std: dict                   # key -> std / value (not for t0)
    identifiable: dict              # key -> bool
    flags: dict                     # key -> '' or why not identifiable
    correlation: np.ndarray
    singular_values: list           # of the whitened Jacobian in factor units
    sensitivity: dict               # key -> |column| of the whitened Jacobian (noise units per 100%)
    sigma: dict                     # channel -> noise σ used as weight
    rms_before: dict                # channel -> RMS of data - plant at the start
    rms_after: dict                 # channel -> RMS after
    chi2_per_dof: float             # the pooled variance of the whitened residuals
    nfev: int                       # plant runs
    message: str
    release: dict
    predictions: dict               # 'before' / 'after' -> list of arrays per channel
    report: object = None           # the sysid ReportBuilder (HTML) if asked
    notes: dict = field(default_factory=dict)   # key -> a caveat on its interval
    extras: dict = field(default_factory=dict)


def jacobian_identifiability(J: np.ndarray, names: list[str], s2: float = 1.0) -> dict:
    """What the whitened Jacobian ``J`` (columns in factor units) says about each parameter.

    Returns singular values, per-parameter relative std (joint fit) and alone (the others
    known), the correlation matrix, and near-null directions of the normalised Fisher
    information."""
    F = J.T @ J
    d = np.sqrt(np.diag(F))
    dn = np.where(d > 0, d, 1.0)
    Fn = F / np.outer(dn, dn)
    w, V = np.linalg.eigh(Fn)
    null = w < NULL_EIGENVALUE * max(float(w.max()), 1e-300)
    in_null = {n: bool(np.any(null & (np.abs(V[i]) > 0.1))) for i, n in enumerate(names)}
    try:
        cov = s2 * np.linalg.pinv(F, rcond=1e-14)
    except np.linalg.LinAlgError:
        cov = np.full(F.shape, np.inf)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    std = np.where(d > 0, std, np.inf)
    sd = np.where(std > 0, std, 1.0)
    corr = cov / np.outer(sd, sd)
    alone = np.where(d > 0, math.sqrt(s2) / dn, np.inf)
    return {"singular_values": np.linalg.svd(J, compute_uv=False).tolist(),
            "std": std, "std_alone": alone, "correlation": corr, "in_null": in_null,
            "sensitivity": d.tolist()}


def _bootstrap(cfg: Config, recording: Recording, prob: SysidProblem, x: np.ndarray, predicted,
               optimizer: str, max_iter: int, n: int, seed: int) -> tuple[np.ndarray, int]:
    """Parametric bootstrap of the whole fit: ``n`` refits, each from the same starting point
    as the fit itself, to the plant's own prediction at the estimate plus fresh white noise of
    each channel's σ (seeded). (Refits started at the estimate stop closer to it than the fit
    did: the residual's event-timing steps hold them.)

    Returns the refitted values (n x parameters, the keys' units; t0 [s] last if fitted) and
    the plant runs they cost."""
    t0_hat = float(x[-1]) if prob.fit_t0 else prob.t0
    t0_start = float(prob.params["t0"].nominal[0]) if prob.fit_t0 else prob.t0
    rng = np.random.default_rng([seed, BOOTSTRAP_STREAM])
    out, nfev = [], 0
    for _ in range(n):
        chans = [WeightedChannel(c.name, c.t, p + rng.normal(0.0, c.sigma, c.t.size), sigma=c.sigma)
                 for c, p in zip(recording.channels, predicted)]
        pb = SysidProblem(cfg, Recording(chans, t0_start, "bootstrap", prob.fit_t0), prob.keys,
                      None if prob.fit_t0 else t0_hat, search_t0=False)
        opt, _ = _optimize(pb, optimizer, max_iter)
        v = opt.as_vector()
        out.append([v[j] * key_value(cfg, k) for j, k in enumerate(prob.keys)]
                   + ([float(v[-1])] if prob.fit_t0 else []))
        nfev += pb.nfev
    return np.array(out), nfev


def _optimize(prob: SysidProblem, optimizer: str, max_iter: int):
    """:func:`mujoco.sysid.optimize` from ``prob.params`` (quiet); (params, result or None)."""
    import logging as _logging

    if max_iter <= 0:
        return prob.params.copy(), None
    sysid = prob.sysid
    absl = _logging.getLogger("absl")
    level = absl.level
    absl.setLevel(_logging.ERROR)
    start = prob.params.copy()
    n = start.size
    try:
        with contextlib.redirect_stdout(io.StringIO()):   # scipy's backend prints each iteration
            if optimizer == "scipy":
                steps = np.array([FD_STEP] * len(prob.keys) + ([FD_STEP_T0 / max(1.0, abs(prob.t0))]
                                                               if prob.fit_t0 else []))
                return sysid.optimize(start, prob.residual_fn, optimizer="scipy", verbose=False,
                                      max_iters=max_iter * (n + 1), diff_step=steps, x_scale="jac",
                                      ftol=1e-10, xtol=1e-10, gtol=1e-10)
            if optimizer == "mujoco":
                return sysid.optimize(start, prob.residual_fn, optimizer="mujoco", verbose=False,
                                      max_iters=max_iter, eps=FD_STEP)
            raise CalibrationError(f"optimizer {optimizer!r}: allowed scipy, mujoco", "optimizer")
    finally:
        absl.setLevel(level)


def calibrate(cfg: Config, recording: Recording, keys: list[str], *, optimizer: str = "scipy",
              max_iter: int = 30, report: bool = False, t0: float | None = None,
              bootstrap: int = 0, seed: int = 0) -> Calibration:
    """Fit ``keys`` of the MuJoCo plant to ``recording`` through :func:`mujoco.sysid.optimize`.

    Parameters
    ----------
    cfg : Config
        The starting plant (every key not fitted keeps its value).
    recording : Recording
        The channels and the release guess.
    keys : list of str
        Config keys to fit (:func:`~yoyo.tools.sysid.plant_keys.check_keys`).
    optimizer : {'scipy', 'mujoco'}
        The sysid backend.
    max_iter : int
        Optimizer iterations (0: analyse the starting point only).
    report : bool
        Also build the sysid HTML report (:func:`mujoco.sysid.default_report`, no videos).
    t0 : float, optional
        The release time [s], fixed (default: the recording's guess, fitted).
    bootstrap : int
        Refits of a parametric bootstrap (:func:`_bootstrap`); with 2 or more, a parameter's
        standard deviation is their spread and its 95% interval Student-t with n - 1 degrees
        of freedom around the estimate, where that is wider than the Wald interval (which
        stays in ``extras``).
    seed : int
        Seed of the bootstrap's noise.

    Returns
    -------
    Calibration
    """
    check_keys(cfg, keys, recording)
    prob = SysidProblem(cfg, recording, keys, t0)
    x0 = prob.params.as_vector()
    names = list(keys) + (["t0"] if prob.fit_t0 else [])
    before = prob.evaluate(x0)
    opt_params, opt_result = _optimize(prob, optimizer, max_iter)
    x = opt_params.as_vector()
    after = prob.evaluate(x)
    J, std, half, corr, s2, ide = _sysid_intervals(prob, x, names)
    nfev_boot, boot = 0, None
    if bootstrap >= 2 and max_iter > 0:
        boot, nfev_boot = _bootstrap(cfg, recording, prob, x, after, optimizer, max_iter, bootstrap, seed)
    table, wald = _parameter_table(cfg, names, x0, x, std, half, boot, ide["in_null"])
    rb = _report(prob, opt_params, opt_result, x, J) if report else None
    return Calibration(
        keys=names, **table, correlation=np.nan_to_num(corr), singular_values=ide["singular_values"],
        sensitivity=dict(zip(names, ide["sensitivity"])),
        sigma={c.name: c.sigma for c in recording.channels}, rms_before=_rms(recording, before),
        rms_after=_rms(recording, after), chi2_per_dof=s2, nfev=prob.nfev + nfev_boot,
        message="" if opt_result is None else str(getattr(opt_result, "message", "converged")),
        release={"t0": float(table["value"].get("t0", prob.t0)), "source": recording.t0_source,
                 "fitted": prob.fit_t0},
        predictions={"before": before, "after": after}, report=rb, notes=_correlation_notes(names, corr),
        extras=_extras(names, wald, boot, ide))


def _extras(names: list[str], wald: dict, boot, ide: dict) -> dict:
    """The Calibration's ``extras``: the Wald intervals, the bootstrap's refits (or None), how the
    intervals were made, the std of each parameter alone and from the pseudo-inverse."""
    return {"wald": wald, "bootstrap": None if boot is None else boot.tolist(),
            "ci95_method": ("wald (mujoco.sysid.calculate_intervals)" if boot is None else
                            f"parametric bootstrap, {boot.shape[0]} refits, Student t"),
            "std_alone": dict(zip(names, np.asarray(ide["std_alone"]).tolist())),
            "std_pinv": dict(zip(names, np.asarray(ide["std"]).tolist()))}


def _rms(recording: Recording, preds: list[np.ndarray]) -> dict:
    """Channel -> RMS of data - prediction [its unit]."""
    return {c.name: float(np.sqrt(np.mean((p - c.value) ** 2))) for c, p in zip(recording.channels, preds)}


def _report(prob: SysidProblem, opt_params, opt_result, x: np.ndarray, J: np.ndarray):
    """The sysid HTML report (:func:`mujoco.sysid.default_report`, no videos) of the fit."""
    return prob.sysid.default_report(
        prob.models_sequences, prob.params, opt_params, prob.residual_fn,
        opt_result if opt_result is not None else _no_result(x, J),
        title="yoyo calibrate: MuJoCo plant vs recording", build_model=prob.build_model,
        generate_videos=False)


def _sysid_intervals(prob: SysidProblem, x: np.ndarray, names: list[str]):
    """sysid's own intervals at the estimate ``x`` (one pooled variance of the whitened
    residuals, :func:`mujoco.sysid.calculate_intervals`), and what the Jacobian says
    (:func:`jacobian_identifiability`).

    Returns
    -------
    (J, std, half, correlation, s2, identifiability)
        The whitened Jacobian; standard deviations and 95% half-widths in factor units (t0 [s]);
        the correlation matrix; the pooled variance of the whitened residuals [-].
    """
    r = prob.residual(x)
    J = prob.jacobian(x)
    cov, half = prob.sysid.calculate_intervals([r], J)
    dof = max(r.size - x.size, 1)
    s2 = float(r @ r) / dof
    ide = jacobian_identifiability(J, names, s2)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    sd = np.where(std > 0, std, 1.0)
    return J, std, half, cov / np.outer(sd, sd), s2, ide


def _parameter_table(cfg: Config, names: list[str], x0, x, std, half, boot, in_null: dict):
    """Per fitted name, in the keys' units (t0 [s]): the Calibration fields ``initial``,
    ``value``, ``std``, ``ci95``, ``rel_std``, ``identifiable``, ``flags``; and the Wald
    intervals {name: {std, ci95}} (``std``, ``half`` in factor units, ``boot`` the bootstrap's
    refits or None)."""
    if boot is not None:
        import scipy.stats

        t_mult = float(scipy.stats.t.ppf(0.975, boot.shape[0] - 1))
    table = {k: {} for k in ("value", "std", "ci95", "rel_std", "identifiable", "flags", "initial")}
    wald = {}
    for j, n in enumerate(names):
        scale = 1.0 if n == "t0" else key_value(cfg, n)
        v = float(x[j]) * scale
        s = float(std[j]) * abs(scale)
        h = float(half[j]) * abs(scale)
        wald[n] = {"std": s, "ci95": [v - h, v + h] if math.isfinite(h) else [None, None]}
        if boot is not None:
            # the bootstrap adds the spread the local curvature cannot see (the residual's
            # jumps); a few refits can also come out narrower than the curvature allows by
            # chance, or when the estimate sits near the start: never below the Wald interval
            sb = float(np.std(boot[:, j], ddof=1))
            if t_mult * sb > h or not math.isfinite(h):
                s, h = sb, t_mult * sb
        table["value"][n], table["std"][n] = v, s
        table["initial"][n] = float(x0[j]) * scale
        table["ci95"][n] = [v - h, v + h] if math.isfinite(h) else [None, None]
        table["rel_std"][n] = None if n == "t0" else (s / abs(v) if v else math.inf)
        why = _flag(n, v, h, in_null[n])
        table["identifiable"][n], table["flags"][n] = not why, why
    return table, wald


def _flag(name: str, v: float, h: float, in_null: bool) -> str:
    """Why the parameter ``name`` (estimate ``v``, 95% half-width ``h``, its units) is not
    identifiable ('' if it is): :data:`IDENTIFIABLE_HALF_WIDTH`, 5 ms for t0."""
    if in_null:
        return "takes part in a near-null direction of the Fisher information"
    if not math.isfinite(h):
        return "no information in the recording"
    if name == "t0":
        return "" if h <= 0.005 else f"95% half-width {h * 1e3:.3g} ms > 5 ms"
    if h > IDENTIFIABLE_HALF_WIDTH * abs(v):
        return f"95% half-width {h / abs(v):.0%} of the value > {IDENTIFIABLE_HALF_WIDTH:.0%}"
    return ""


def _correlation_notes(names: list[str], corr: np.ndarray) -> dict:
    """Name -> a caveat on its interval, for a parameter correlated beyond
    :data:`CORRELATION_WARN` with another."""
    notes = {}
    for j, n in enumerate(names):
        k = int(np.argmax(np.where(np.arange(len(names)) == j, 0.0, np.abs(np.nan_to_num(corr[j])))))
        if len(names) > 1 and abs(corr[j, k]) >= CORRELATION_WARN:
            notes[n] = (f"correlated {corr[j, k]:+.2f} with {names[k]}: along such a valley the "
                        f"residual's event-timing steps move the estimate more than the Wald "
                        f"interval says (docs/calibrate.md)")
    return notes

def _no_result(x, J):
    from scipy.optimize import OptimizeResult

    return OptimizeResult(x=x, jac=J, grad=np.zeros_like(x))
