r"""On-line re-identification of the spin friction from the robot's own closed-loop log
(``observer.online = window``).

The drop calibration pins e once, before the trick; a real yo-yo's bearing warms and its string
frays, and e moves while it plays. Every ``observer.online_every`` accepted bottoms the robot
refits e to its last ``observer.online_window`` half cycles:

- **Data** (all the robot has): each accepted bottom's measured time t_i and the virtual state
  the ILO corrected to there, x_i⁺; the force command of every tick (what the observer's model
  is driven with; the hand's encoder is in x_i⁺ through the ILO's reset of y_t).
- **Model**: the observer's own compiled model (:class:`~yoyo.observer.analytic.compiled.FastModel`),
  started at (t_i, x_i⁺) and driven by the logged commands; its next bottom t̂_{i+1}(e).
- **Fit**: :func:`scipy.optimize.least_squares` (multiple shooting, :func:`fit_window`) on
  z = ln(e / e_belief) and the half cycles' start speeds, of the whitened residuals
  (t̂_{i+1}(e) − t_{i+1}) / σ_t, σ_t = ``observer.gap_timing_noise``; the interval from the
  Jacobian with the residuals' own variance (not below the stated noise).

Each half cycle's start speed is an unknown of its own (the ILO's estimate there is biased by the
e it believed), so its bottom time alone can always be met; what pins e is where half cycles
meet: the model's speed arriving at a bottom must be the next half cycle's start speed, within
``observer.online_speed_noise`` (the model's own error over a half cycle). A first version that
started each half cycle at the ILO's speed and fitted the times alone believed about twice the
effective e after a doubling on the analytic-equivalent plant, and then refused every later
window.

The refit runs on a fixed schedule (every ``observer.online_every`` bottoms), not on a trend of
the innovations: the cost stays flat and the numbers deterministic, and the ageing already lets
a changed e in.

Only half cycles bounded by two corrected bottoms with none missed between enter. The half cycle
is what e acts on: the friction torque e R θ̇ takes energy out of every climb and fall, so a
wrong e makes the model's next bottom early or late by an amount that grows with the gap.

**Belief.** What the robot believes is a scalar Gaussian (e_b, P_b): the drop calibration's
value and variance at first. It *ages*: P_b grows by (w e_b)² per second (a relative random
walk, w = ``observer.online_walk``), so after the drop's 0.06 % a later window can still be
believed. A fit passes the guard when it converged inside its bounds, covers at least half the
window and its rms whitened residual (times and speed links) is at most
``observer.online_guard``; it is then fused with
the aged belief (a Kalman update). A refused fit leaves the belief (and its ageing) as it is.

**Determinism.** A fit started at bottom k runs in a worker thread and is believed at bottom
k + ``observer.online_delay``, waiting for it there if it is not done: the same seed gives the
same numbers, whatever the machine's load.

**What it cannot fit: the string length.** The spool's lever arm and every event angle depend on
θ − θ_b only (``MujocoPlant.set_string_length``), so a half cycle's duration does not depend on l
(exactly so for the observer's θ_s-held model; the full plant's string swing depends on it
weakly). l is identified by the drop (the fall from fully wound), not by the trick.
"""

from __future__ import annotations

import math
import time
from bisect import bisect_left
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from yoyo.config import Config
from yoyo.observer.analytic.compiled import FastModel
from yoyo.observer.analytic.dynamics import STATE_NAMES, YoyoModel

__all__ = ["OnlineFriction", "WindowFit", "fit_window", "Z_BOUND", "Z95", "PRIOR"]

#: the fit's bound on |ln(e / e_belief)| (a factor e^1.6 ≈ 5 either way)
Z_BOUND = math.log(5.0)
#: the two-sided 95 % quantile of the normal distribution
Z95 = 1.959963984540054
THETA_DOT = STATE_NAMES.index("theta_dot")
#: the first belief's relative standard deviation when no calibration gave one [-]
PRIOR = 0.05
#: the model is run this far past the measured next bottom, to find its own [s]
OVERRUN = 0.25


@dataclass
class WindowFit:
    """One window's fit of e."""

    e: float                 # fitted spin friction [N s/rad]
    std: float               # its standard deviation [N s/rad]
    rms: float               # rms whitened residual at the fit (times and speed links) [-]
    n: int                   # half cycles used
    ok: bool                 # converged inside the bounds, with enough half cycles
    reason: str = ""
    cpu: float = 0.0         # CPU time of the fit (its thread's) [s]


def _next_bottom(fast: FastModel, x0, t0: float, t1: float, tick_t: np.ndarray, tick_u: np.ndarray,
                 dt: float) -> tuple[float, float]:
    """(time, θ̇) of the model's next bottom after (t0, x0), driven by the ticks' commands;
    (nan, nan) if none by t1 + OVERRUN."""
    j0 = int(np.searchsorted(tick_t, t0, side="right")) - 1
    if j0 < 0:
        return math.nan, math.nan
    x = np.array(x0, dtype=float)
    first_end = tick_t[j0] + dt
    events = list(fast.advance(x, t0, first_end, float(tick_u[j0])))
    j1 = min(int(np.searchsorted(tick_t, t1 + OVERRUN)), tick_t.size)
    if j1 > j0 + 1:
        _, ev = fast.propagate_zoh(x, first_end, dt, tick_u[j0 + 1:j1])
        events.extend(ev)
    t_min = t0 + 0.3 * (t1 - t0)          # not the bottom it starts on
    for ev in events:
        if ev.kind == "bottom" and ev.t > t_min:
            return ev.t, float(ev.x[THETA_DOT])
        if ev.kind == "stop":
            break
    return math.nan, math.nan


def fit_window(fast: FastModel, e_belief: float, segments: list, tick_t: np.ndarray,
               tick_u: np.ndarray, dt: float, sigma_t: float, sigma_speed: float,
               min_segments: int) -> WindowFit:
    """Fit e to the half cycles ``segments`` [(t_i, x_i⁺, t_{i+1}), ...] by multiple shooting.

    Unknowns: z = ln(e / e_belief) and each half cycle's start speed, θ̇_i = θ̇⁺_i (1 + w_i)
    (the ILO's own speed is biased by the e it believed). Residuals: each half cycle's next-bottom
    time against the measured one, over σ_t; where two half cycles meet, the model's arrival
    speed against the next one's start speed, over ``sigma_speed`` × |θ̇| (the model's own
    error over a half cycle). The Jacobian is sparse (a half cycle depends on z and its own w).
    """
    cpu0 = time.thread_time()
    n = len(segments)
    if n < min_segments:
        return WindowFit(e_belief, math.inf, math.nan, n, False, f"{n} half cycles")
    speeds = np.array([x0[THETA_DOT] for _, x0, _ in segments])
    links = [i for i in range(n - 1) if segments[i][2] == segments[i + 1][0]]

    def residuals(v):
        fast.friction = e_belief * math.exp(v[0])
        start = speeds * (1.0 + v[1:])
        timing = np.empty(n)
        arrive = np.empty(n)
        for i, (t0, x0, t1) in enumerate(segments):
            x = x0.copy()
            x[THETA_DOT] = start[i]
            tb, arrive[i] = _next_bottom(fast, x, t0, t1, tick_t, tick_u, dt)
            timing[i] = (tb - t1) / sigma_t if math.isfinite(tb) else 1e3
        link = [(arrive[i] - start[i + 1]) / (sigma_speed * abs(speeds[i + 1]))
                if math.isfinite(arrive[i]) else 1e3 for i in links]
        return np.concatenate([timing, link])

    sparsity = np.zeros((n + len(links), n + 1), dtype=bool)
    sparsity[:, 0] = True
    for i in range(n):
        sparsity[i, i + 1] = True
    for row, i in enumerate(links, start=n):
        sparsity[row, i + 1] = sparsity[row, i + 2] = True
    lo = np.r_[-Z_BOUND, np.full(n, -0.5)]
    sol = least_squares(residuals, np.zeros(n + 1), bounds=(lo, -lo), jac_sparsity=sparsity,
                        diff_step=1e-4, xtol=1e-8, ftol=1e-10, x_scale="jac")
    z = float(sol.x[0])
    r = sol.fun
    rms = float(np.sqrt(np.mean(r * r)))
    J = sol.jac.toarray() if hasattr(sol.jac, "toarray") else np.asarray(sol.jac)
    dof = max(r.size - (n + 1), 1)
    try:
        # the residuals' own variance, but not below the stated noise (σ_t, sigma_speed): a
        # window the model happens to fit closely is no evidence of a smaller noise
        cov = np.linalg.inv(J.T @ J) * max(2.0 * sol.cost / dof, 1.0)
        var_z = float(cov[0, 0])
    except np.linalg.LinAlgError:
        var_z = math.inf
    e = e_belief * math.exp(z)
    std = e * math.sqrt(var_z) if math.isfinite(var_z) and var_z >= 0 else math.inf
    at_bound = abs(z) > 0.999 * Z_BOUND
    ok = bool(sol.success) and not at_bound and math.isfinite(std)
    reason = "" if ok else ("at the bound" if at_bound else "no convergence")
    return WindowFit(e, std, rms, n, ok, reason, time.thread_time() - cpu0)


class OnlineFriction:
    """The robot's on-line belief in e (module docstring).

    Parameters
    ----------
    cfg : Config
        ``observer.online_*``, ``observer.gap_timing_noise``, ``model.*`` (the model it fits).
    model : YoyoModel
        The observer's model (θ_s held, hand force-driven).
    dt : float
        Control period [s].
    e0 : float
        The belief to start from [N s/rad] (the drop calibration's value).
    std0 : float, optional
        Its standard deviation [N s/rad] (the drop calibration's; default :data:`PRIOR` × e0).
    """

    def __init__(self, cfg: Config, model: YoyoModel, dt: float, e0: float, std0: float | None = None):
        o = cfg.observer
        self.every, self.window, self.delay = o.online_every, o.online_window, o.online_delay
        self.walk, self.guard, self.sigma_t = o.online_walk, o.online_guard, o.gap_timing_noise
        self.sigma_speed = o.online_speed_noise
        self.dt = dt
        self.fast = FastModel.from_model(model, cfg.model.dt)      # the worker's own copy
        self.e = float(e0)
        self.var = float(PRIOR * e0 if std0 is None else std0) ** 2
        self._t_belief = 0.0
        self._ticks_t: list[float] = []
        self._ticks_u: list[float] = []
        # the last window + 1 bottoms: (t_i, x_i⁺, corrected with none missed before it)
        self._bottoms: deque[tuple] = deque(maxlen=self.window + 1)
        self._k = -1                        # the index of the last bottom
        self._pending: list[tuple[int, Future]] = []
        self._pool: ThreadPoolExecutor | None = None
        self.record: dict[str, list] = {k: [] for k in (
            "t", "e", "e_lo", "e_hi", "fit_e", "fit_lo", "fit_hi", "fit_rms", "believed", "reason",
            "fit_cpu")}
        self._note(0.0, None)

    # -- the robot's calls ----------------------------------------------------------------------

    def tick(self, t: float, u: float) -> None:
        """The command u [N] held over the tick starting at t [s]."""
        self._ticks_t.append(t)
        self._ticks_u.append(u)

    def bottom(self, t: float, x_after: np.ndarray, single: bool) -> float | None:
        """An accepted bottom at t [s], corrected to ``x_after``; ``single``: corrected one half
        cycle after the last (none missed). Returns the new belief in e when one is taken now."""
        self._bottoms.append((t, np.array(x_after, dtype=float), single))
        self._k = k = self._k + 1
        new = None
        while self._pending and self._pending[0][0] <= k:
            _, fut = self._pending.pop(0)
            new = self._believe(t, fut.result())
        if k >= self.window and k % self.every == 0:
            self._pending.append((k + self.delay, self._submit()))
        self._trim()
        return new

    def close(self) -> None:
        """Stop the worker (fits not yet believed are dropped)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    # -- parts ----------------------------------------------------------------------------------

    def _submit(self) -> Future:
        b = self._bottoms
        segs = [(b[i - 1][0], b[i - 1][1], b[i][0]) for i in range(1, len(b)) if b[i][2]]
        tick_t = np.array(self._ticks_t)
        tick_u = np.array(self._ticks_u)
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="online-fit")
        return self._pool.submit(fit_window, self.fast, self.e, segs, tick_t, tick_u, self.dt,
                                 self.sigma_t, self.sigma_speed, max(3, self.window // 2))

    def _believe(self, t: float, fit: WindowFit) -> float | None:
        var = self.var + (self.walk * self.e) ** 2 * max(t - self._t_belief, 0.0)   # ageing
        reason = fit.reason
        if fit.ok and fit.rms > self.guard:
            reason = f"rms {fit.rms:.3g} > guard {self.guard:g}"
        believed = not reason
        self._t_belief = t
        if believed:
            r = fit.std ** 2
            k = var / (var + r)
            self.e += k * (fit.e - self.e)
            self.var = (1.0 - k) * var
        else:
            self.var = var
        self._note(t, fit, believed, reason)
        return self.e if believed else None

    def _note(self, t: float, fit: WindowFit | None, believed: bool = False, reason: str = "") -> None:
        s = math.sqrt(self.var)
        rec = self.record
        rec["t"].append(float(t))
        rec["e"].append(self.e)
        rec["e_lo"].append(self.e - Z95 * s)
        rec["e_hi"].append(self.e + Z95 * s)
        nan = math.nan
        rec["fit_e"].append(fit.e if fit else nan)
        rec["fit_lo"].append(fit.e - Z95 * fit.std if fit else nan)
        rec["fit_hi"].append(fit.e + Z95 * fit.std if fit else nan)
        rec["fit_rms"].append(fit.rms if fit else nan)
        rec["believed"].append(believed)
        rec["reason"].append(reason)
        rec["fit_cpu"].append(fit.cpu if fit else 0.0)

    def _trim(self) -> None:
        """Keep only the ticks the next window can need (from its first bottom on)."""
        j = bisect_left(self._ticks_t, self._bottoms[0][0] - 0.1)
        if j:
            del self._ticks_t[:j], self._ticks_u[:j]
