r"""Uncertainty of the fitted parameters: covariance, flags, profile likelihood, and which
parameters the data can identify.

The covariance is :math:`(J_w^T J_w)^{-1}` of the whitened residuals at the optimum (central
differences, :func:`jacobian`), the 95% intervals :math:`\pm 1.96\,\sigma`, the correlation
matrix (:func:`wald_intervals`). A parameter is flagged as not determined by the data
(:func:`flag_undetermined`) when its 95% half-width exceeds :data:`FLAG_REL_HALF_WIDTH` of its
value (:data:`FLAG_T0_HALF_WIDTH` s for t0), or when it takes part (component above
:data:`NULL_COMPONENT`) in a near-null direction of the normalised Fisher information
(eigenvalue below :data:`NULL_EIGENVALUE` of the largest). :func:`profile_interval` gives the
profile-likelihood interval (:math:`\Delta\chi^2 \le 3.84`) of one parameter, the others
re-fitted, for the flagged or strongly correlated ones.

From the height alone m cancels (only J/m and e/m show), so ``m`` can only be fitted with a
force channel (:func:`identifiable_default`).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import least_squares

from yoyo.observer.identify.guess import string_mode_guess
from yoyo.observer.identify.problem import (
    PHYSICAL,
    STRING_MODE,
    IdentifyError,
    Problem,
    ScaledParameters,
    whitened_residuals,
)

if TYPE_CHECKING:
    from yoyo.observer.identify.solver import FitResult

__all__ = ["FLAG_REL_HALF_WIDTH", "FLAG_T0_HALF_WIDTH", "NULL_EIGENVALUE", "NULL_COMPONENT", "Z95",
           "COV_STEP", "LOSSES", "identifiable_default", "jacobian", "irls_weights",
           "whitened_jacobian", "wald_intervals", "flag_undetermined", "profile_interval"]

#: A parameter whose 95% half-width exceeds this fraction of its value is not determined.
FLAG_REL_HALF_WIDTH = 0.5
#: ... and the release time, if its 95% half-width exceeds this [s].
FLAG_T0_HALF_WIDTH = 0.01
#: Near-null direction: eigenvalue of the unit-diagonal Fisher information below this x largest.
NULL_EIGENVALUE = 1e-8
#: A parameter takes part in a near-null direction if its eigenvector component exceeds this.
NULL_COMPONENT = 0.3
#: 95% two-sided normal quantile.
Z95 = 1.959963984540054
#: Finite-difference step of the covariance Jacobian (central differences), in the scaled
#: variables (relative to each parameter) [-]. The model's tension steps at each phase switch and
#: is sampled on the model.dt grid; a step this small keeps grid points from crossing a switch,
#: so the derivatives are those of the smooth part (larger steps pick up the steps).
COV_STEP = 1e-7
#: scipy's losses (:func:`irls_weights`).
LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")


def identifiable_default(problem: Problem) -> list[str]:
    """The parameters the data can identify: r, l_w, J, e; with a force channel also m; t0
    when a force log begins with a hold (the release is then only known to a sample); and the
    string's elastic mode f_s, zeta_s when the force rings after the release
    (:func:`~yoyo.observer.identify.guess.string_mode_guess`) and ``problem.string`` does not
    fix it."""
    names = ["r", "l_w", "J", "e"]
    fc = problem.channel("force")
    if fc is not None:
        names = ["m"] + names
        if problem.hold:
            names.append("t0")
        if not problem.string and string_mode_guess(fc, problem.t0) is not None:
            names += list(STRING_MODE)
    return names


# ----------------------------------------------------------------------------------------------
# Covariance


def jacobian(fun, z: np.ndarray, step: float = COV_STEP, lo: np.ndarray | None = None) -> np.ndarray:
    """Finite-difference Jacobian of ``fun`` at ``z``, one column per variable.

    Central differences of step ``step`` x max(1, |z_i|); one-sided (forward) for a variable
    within a step of its lower bound ``lo`` (e.g. l_w or e fitted to 0: below it the model is
    not defined).

    Parameters
    ----------
    fun : callable
        z -> residual vector.
    z : ndarray
        Where [the variables' units].
    step : float
        Relative step [-].
    lo : ndarray, optional
        Lower bounds of the variables (default none).
    """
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


def irls_weights(loss: str, r: np.ndarray) -> np.ndarray:
    """IRLS weights rho'(r²) of scipy's losses (f_scale 1) at the whitened residuals ``r`` [-]
    (``loss`` one of :data:`LOSSES` but linear)."""
    z = r * r
    if loss == "soft_l1":
        return 1.0 / np.sqrt(1.0 + z)
    if loss == "huber":
        return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0)))
    if loss == "cauchy":
        return 1.0 / (1.0 + z)
    if loss == "arctan":
        return 1.0 / (1.0 + z * z)
    raise IdentifyError("loss", f"unknown loss {loss!r}, allowed {', '.join(LOSSES)}")


def whitened_jacobian(problem: Problem, J: np.ndarray, w: np.ndarray, sigma_j: list[float],
                      sigma: list[float]) -> np.ndarray:
    """The Jacobian ``J`` of the residuals whitened by the noise levels ``sigma_j``, re-whitened
    by ``sigma`` (per channel [its unit]) and weighted by the IRLS weights ``w``."""
    scale_rows = np.concatenate([np.full(np.count_nonzero(c.use), so / sn) for c, so, sn in
                                 zip(problem.channels, sigma_j, sigma)])
    return J * (scale_rows * np.sqrt(w))[:, None]


def wald_intervals(Jw: np.ndarray, scaled: ScaledParameters, z: np.ndarray):
    """Estimates and their Wald statistics from the whitened Jacobian ``Jw`` at ``z``.

    Returns
    -------
    (value, std, ci95, correlation, covariance, fisher)
        In the parameters' SI units; ``fisher`` the information :math:`J_w^T J_w` in the
        solver's variables.
    """
    F = Jw.T @ Jw
    cov_z = np.linalg.pinv(F)
    S = np.diag(scaled.scale)
    cov = S @ cov_z @ S
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    value = scaled.offset + scaled.scale * z
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    ci = np.column_stack([value - Z95 * std, value + Z95 * std])
    return value, std, ci, corr, cov, F


def flag_undetermined(names, value, std, F) -> dict:
    """Name -> why the data do not determine it ('' if they do; the module doc's rules), from
    the estimates ``value``, their standard deviations ``std`` (SI) and the Fisher information
    ``F`` (:func:`wald_intervals`)."""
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


# ----------------------------------------------------------------------------------------------
# Profile likelihood


def profile_interval(problem: Problem, result: FitResult, name: str, *, n_side: int = 4,
                     span: float = 3.0) -> dict:
    """Profile likelihood of one parameter: χ² with it held on a grid, the others re-fitted.

    The grid runs ±``span`` Wald standard deviations in ``n_side`` steps each side; the interval
    is where :math:`\\chi^2 - \\chi^2_{min} \\le 3.84` (the 95% quantile of χ²₁), from
    :math:`\\Delta\\chi^2 \\approx a_\\pm (p - \\hat p)^2` fitted to each side's grid points
    (exact for a linear model; two sides for asymmetry). The noise levels stay those of the fit.

    Parameters
    ----------
    problem : Problem
        The problem as fitted (:attr:`FitResult.problem`: the samples the fit used).
    result : FitResult
    name : str
        The parameter (one of ``result.names``).

    Returns
    -------
    dict
        ``grid`` (values), ``delta_chi2``, ``ci95`` ([lo, hi], None where the grid did not reach
        3.84).
    """
    k = result.names.index(name)
    sigma = [result.sigma[c.name] for c in problem.channels]
    grid, dchi = [], []
    for side in (-1, 1):
        start = result.values()
        for j in range(1, n_side + 1):
            v = result.value[k] + side * span * result.std[k] * j / n_side
            start, c2 = _profile_point(problem, result.names, name, v, start, sigma)
            grid.append(v)
            dchi.append(c2 - result.cost)
    order = np.argsort(grid)
    g = np.array([grid[i] for i in order])
    d = np.array([dchi[i] for i in order])
    lo, hi = _profile_edges(g, d, float(result.value[k]))
    return {"grid": [float(v) for v in g], "delta_chi2": [float(v) for v in d], "ci95": [lo, hi]}


def _profile_point(problem: Problem, names: list[str], name: str, v: float, start: dict,
                   sigma: list[float]) -> tuple[dict, float]:
    """χ² with ``name`` held at ``v``, the other ``names`` re-fitted from ``start``; and the
    values there (the next grid point's start)."""
    others = [n for n in names if n != name]
    held = dict(start, **{name: v})
    if not others:
        sc = ScaledParameters([name], held, problem.params)
        return start, float(np.sum(whitened_residuals(problem, sc, sigma, sc.z0) ** 2))
    sc = ScaledParameters(others, held, problem.params)
    phys = {name: v} if name in PHYSICAL else {}
    mode = {name: v} if name in STRING_MODE else {}
    sub = replace(problem, params=replace(problem.params, **phys),
                  t0=v if name == "t0" else problem.t0,
                  string=dict(problem.string, **mode))
    sol = least_squares(lambda q, p=sub, c=sc: whitened_residuals(p, c, sigma, q), sc.z0,
                        bounds=(sc.lo, sc.hi), method="trf", diff_step=1e-6,
                        xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=60)
    return dict(sc.values(sol.x), **{name: v}), float(np.sum(sol.fun ** 2))


def _profile_edges(g: np.ndarray, d: np.ndarray, v0: float) -> tuple[float | None, float | None]:
    """The 95% interval's ends from the profile's grid ``g`` and Δχ² ``d`` about the estimate
    ``v0`` (None on a side whose Δχ² does not rise)."""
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
    return lo, hi
