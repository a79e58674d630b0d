"""Whether a fit is evidence: the guard between an identification and what the robot believes.

A fit is believed only if the model explains the data (DESIGN §11): a residual many times the
sensor's noise means the model, its first guess or its structure is wrong. The rule, checked by
:func:`assess` on a force log:

- every fitted value and every residual is finite;
- no physical parameter that the fit calls determined sits on a bound of the search
  (``BOUND_FACTOR`` x the starting value, or 0): the search ran out before the data placed it
  (one flagged not determined is only left out, :attr:`FitResult.flags`);
- the fitted mass carries the weight the sensor read while the hand held the yo-yo at rest:
  with no sensor bias fitted, |m g - held level| is at most :data:`WEIGHT_TOLERANCE` of the
  held level (the hold pins m to ~0.4% on a right fit; a fit in a wrong valley moves m to line
  the pulses up, e.g. +20% and +3.6% in the 32-yo-yo sweep, while its model error can stay
  small, 1.3% of the pulse for the second);
- the model error, the residual's RMS above the sensor's own noise in quadrature,
  √(rms² − σ²), is at most :data:`MODEL_ERROR_LIMIT` of the height of the bottom pulses (their
  median peak above the fall level). A pure multiple of the noise is the wrong form: the
  nominal yo-yo's own model error (the plant's string swing and elasticity) is ~7 mN, which is
  1.5σ at 5 mN of noise and 3.5σ at 2 mN; relative to the pulse, the force the observer lives
  on, it is one number for light and heavy yo-yos alike.

Units: N, s; the limit is a ratio.
"""

from __future__ import annotations

import math

import numpy as np

from yoyo.observer.identify.guess import FALL_WINDOW, data_bottoms, held_level, ringing_end
from yoyo.observer.identify.problem import BOUND_FACTOR, PHYSICAL, Problem

__all__ = ["MODEL_ERROR_LIMIT", "WEIGHT_TOLERANCE", "weight_mismatch", "Verdict", "assess", "pulse_height",
           "model_error"]

#: largest model error believed, as a fraction of the bottom pulses' height [-]. Derived from the
#: drops across the domain (docs/identify.md, "The guard"): right fits left up to 9.4% (heavy,
#: fast yo-yos whose string snaps at each bottom), the wrong ones 11.2-31%; checked on held-out
#: yo-yos (another seed of the sweep), not tuned on them.
MODEL_ERROR_LIMIT = 0.10
#: largest |m g - held level| / held level believed when no sensor bias is fitted [-] (the
#: identification's own tolerance on m)
WEIGHT_TOLERANCE = 0.01
#: a value within this relative distance of a search bound is "on the bound" [-]
ON_BOUND = 1e-3


class Verdict:
    """Outcome of :func:`assess`: ``accepted`` (bool), ``reason`` (one line, '' if accepted),
    ``model_error`` [N], ``pulse_height`` [N] (nan when there is no force channel), ``rule``
    (the rule that refused it: ``finite``, ``bound``, ``weight``, ``model error``; '' if
    accepted)."""

    def __init__(self, accepted: bool, reason: str, model_error: float, pulse: float, rule: str = ""):
        self.accepted, self.reason, self.rule = accepted, reason, rule
        self.model_error, self.pulse_height = model_error, pulse

    def as_dict(self) -> dict:
        return {"identified": self.accepted, "reason": self.reason,
                "model_error": self.model_error, "pulse_height": self.pulse_height}


def pulse_height(problem: Problem, t0: float) -> float:
    """Median height of the force log's bottom pulses above the fall level [N] (nan: none)."""
    fc = problem.channel("force")
    if fc is None:
        return math.nan
    t1 = ringing_end(fc, t0)
    fall = (fc.t > t1) & (fc.t < t1 + FALL_WINDOW)
    level = float(np.median(fc.value[fall])) if np.any(fall) else float(np.median(fc.value))
    peaks = [float(np.max(fc.value[np.abs(fc.t - tb) < 0.02])) for tb in data_bottoms(problem, t0)]
    return float(np.median(peaks)) - level if peaks else math.nan


def model_error(rms: float, sigma: float) -> float:
    """The residual's RMS above the sensor noise ``sigma``, in quadrature [N]."""
    return math.sqrt(max(rms * rms - sigma * sigma, 0.0))


def weight_mismatch(values: dict, problem: Problem, t0: float) -> float | None:
    """(m g - held level) / held level of a force log with a hold and no fitted bias (None
    otherwise: no hold, no m, or the bias is fitted and takes up the difference by definition)."""
    fc = problem.channel("force")
    if fc is None or not problem.hold or problem.held_level is not None:
        return None
    level = held_level(fc, t0)
    m = values.get("m", problem.params.m)
    return None if not level else (m * problem.params.g - level) / level


def assess(result, problem: Problem) -> Verdict:
    """Whether ``result`` (a :class:`~yoyo.observer.identify.solver.FitResult` of ``problem``)
    is to be believed; see the module doc for the rule."""
    values = result.values()
    t0 = values.get("t0", problem.t0)
    pulse = pulse_height(problem, t0)
    rms = result.residual_rms.get("force", math.nan)
    err = model_error(rms, result.sensor_sigma.get("force", 0.0)) if math.isfinite(rms) else math.nan
    bad = [n for n, v in values.items() if not math.isfinite(v)]
    if bad or not all(math.isfinite(v) for v in result.residual_rms.values()):
        return Verdict(False, f"the fit is not finite ({', '.join(bad) or 'residual'})", err, pulse,
                       "finite")
    for name in (n for n in result.names if n in PHYSICAL and not result.flags.get(n)):
        start = result.initial[name]
        v = values[name]
        for bound in (0.0 if name in ("l_w", "e") else start / BOUND_FACTOR, start * BOUND_FACTOR):
            if abs(v - bound) <= ON_BOUND * abs(start):
                return Verdict(False, f"{name} = {v:.4g} is on the search bound {bound:.4g}: the "
                                      f"search ran out before the data placed it", err, pulse, "bound")
    weight = weight_mismatch(values, problem, t0)
    if weight is not None and abs(weight) > WEIGHT_TOLERANCE:
        return Verdict(False, f"the fitted mass does not carry the held weight: m g is {weight:+.1%} of "
                              f"the force read while held (> {WEIGHT_TOLERANCE:.0%})", err, pulse, "weight")
    if "force" in result.residual_rms and math.isfinite(pulse) and pulse > 0.0:
        if err > MODEL_ERROR_LIMIT * pulse:
            return Verdict(False, f"the model does not explain the drop: model error {err * 1e3:.3g} mN "
                                  f"> {MODEL_ERROR_LIMIT:g} x the pulse height {pulse * 1e3:.4g} mN",
                           err, pulse, "model error")
    return Verdict(True, "", err, pulse)
