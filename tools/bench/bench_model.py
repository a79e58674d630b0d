"""Model benchmarks of ``yoyo bench``: the compiled propagation against solve_ivp, and the cost of Φ.

:func:`analytic_vs_solve_ivp` times the compiled fixed-step propagation
(:mod:`yoyo.observer.analytic.compiled`) against plain ``solve_ivp`` on the same model, and
checks its bottom times against a tight reference; :func:`phi_cost` times one transition
matrix of the observer. Both take the observer's model (θ_s held).
"""

from __future__ import annotations

import importlib
from dataclasses import replace

from yoyo.config import Config
from yoyo.tools.bench.registry import best_of

__all__ = ["analytic_vs_solve_ivp", "phi_cost"]

#: Simulated time of the model benchmarks [s] (about six bottoms with TABLE II).
DURATION = 6.0
#: Observer tick for the per-tick figures [s] (DESIGN §4: 1 kHz).
TICK = 1e-3
#: Tight reference for the bottom-time errors: DOP853 with these tolerances.
REF_RTOL, REF_ATOL = 1e-13, 1e-14
#: The plain solve_ivp baseline of issue 2 item 7: RK45 with events.
IVP_RTOL, IVP_ATOL = 1e-9, 1e-12
#: Bottoms compared (issue 2 item 7: the first five bottom times).
N_BOTTOMS = 5


def _bottom_error(bottoms, ref_bottoms, n: int = N_BOTTOMS) -> float:
    """max |t - t_ref| over the first n bottoms [s] (inf if either run has fewer)."""
    if len(bottoms) < n or len(ref_bottoms) < n:
        return float("inf")
    return max(abs(a["t"] - b["t"]) for a, b in zip(bottoms[:n], ref_bottoms[:n]))


def _held(cfg: Config, hand_mode: str) -> Config:
    """cfg with the string angle held and the given hand mode (the observer's propagation)."""
    return replace(cfg, model=replace(cfg.model, theta_s="held"), hand=replace(cfg.hand, mode=hand_mode))


def analytic_vs_solve_ivp(cfg: Config, repeat: int = 3) -> dict:
    """The compiled fixed-step propagation (``observer.analytic.compiled``) against plain solve_ivp.

    Same model (θ_s held, as the observer propagates it), same process, best of ``repeat``:

    - ``analytic_vs_solve_ivp``: hand fixed, whole run of ``simulate_fast`` at ``model.dt`` (every
      step sampled, events located) over the sim-seconds per second of
      ``simulate(model, method='RK45', rtol=1e-9, atol=1e-12)`` (which also samples every step
      it takes and locates the same events);
    - ``analytic_force_zoh_vs_solve_ivp``: hand force-driven (servo), 1 kHz zero-order-hold
      ticks in one compiled call (``FastModel.propagate_zoh``) against RK45 on that model;
    - ``analytic_force_per_tick_vs_solve_ivp``: the same ticks, one Python call each
      (``FastModel.advance``), as an observer written in Python would call it;
    - ``python_rk4_vs_solve_ivp``: the Python ``'rk4'`` path, for scale.

    ``errors``: the first five bottom times of each fixed-step run against DOP853 with
    rtol 1e-13; the RK45 baseline's own error for scale.
    """
    from yoyo.observer.analytic import compiled as fast

    warm = fast.warm_up()                 # compile or load the kernels: outside every timing
    out: dict = {"ratios": {}, "costs": {"fast_jit_warmup": warm}, "errors": {}}
    details = {"duration_s": DURATION, "dt_s": cfg.model.dt, "tick_s": TICK,
               "reference": f"DOP853 rtol {REF_RTOL:g} atol {REF_ATOL:g}",
               "baseline": f"solve_ivp RK45 with events, rtol {IVP_RTOL:g} atol {IVP_ATOL:g}",
               "fast_jit_warmup_note": "first calls of observer.fast in this process: a full numba "
                                       "compile (~30 s) without a cache, ~0.2 s with one"}
    for mode, bench in (("fixed", _fixed_hand), ("force", _force_hand)):
        c = _held(cfg, mode)
        part = bench(c, repeat)
        for key in ("ratios", "costs", "errors"):
            out[key].update(part[key])
        details[f"hand_{mode}"] = part["details"]
    out["details"] = {"analytic_vs_solve_ivp": details}
    return out


def _baseline(c: Config, repeat: int):
    """(YoyoModel, FastModel, RK45 time [s], RK45 run, tight reference run) for config c."""
    from yoyo.observer.analytic.compiled import FastModel
    from yoyo.observer.analytic.dynamics import YoyoModel
    from yoyo.observer.analytic.trajectory import simulate

    ym = YoyoModel(c.model_params, c.model, c.hand)
    fm = FastModel(c.model_params, c.model, c.hand)
    ref = simulate(ym, DURATION, method="DOP853", rtol=REF_RTOL, atol=REF_ATOL)
    t_ivp, ivp = best_of(lambda: simulate(ym, DURATION, method="RK45", rtol=IVP_RTOL, atol=IVP_ATOL),
                         repeat)
    return ym, fm, t_ivp, ivp, ref


def _fixed_hand(c: Config, repeat: int) -> dict:
    from yoyo.observer.analytic.compiled import simulate_fast
    from yoyo.observer.analytic.trajectory import simulate

    ym, fm, t_ivp, ivp, ref = _baseline(c, repeat)
    dt = c.model.dt
    t_fast, tr = best_of(lambda: simulate_fast(fm, DURATION, dt=dt), repeat)
    t_py, py = best_of(lambda: simulate(ym, DURATION, method="rk4", dt=dt), repeat)
    return {
        "ratios": {"analytic_vs_solve_ivp": t_ivp / t_fast, "python_rk4_vs_solve_ivp": t_ivp / t_py},
        "costs": {},
        "errors": {"analytic_vs_solve_ivp_bottom_error_s": _bottom_error(tr.bottoms, ref.bottoms),
                   "python_rk4_bottom_error_s": _bottom_error(py.bottoms, ref.bottoms),
                   "solve_ivp_rk45_fixed_bottom_error_s": _bottom_error(ivp.bottoms, ref.bottoms)},
        "details": {"solve_ivp_rk45_sim_s_per_s": DURATION / t_ivp,
                    "fast_sim_s_per_s": DURATION / t_fast,
                    "python_rk4_sim_s_per_s": DURATION / t_py,
                    "bottoms_ref": [b["t"] for b in ref.bottoms[:N_BOTTOMS]],
                    "bottoms_fast": [b["t"] for b in tr.bottoms[:N_BOTTOMS]]},
    }


def _force_hand(c: Config, repeat: int) -> dict:
    import numpy as np

    _, fm, t_ivp, ivp, ref = _baseline(c, repeat)
    dt = c.model.dt
    n_ticks = round(DURATION / TICK)
    x0, u = fm.initial_state(), np.zeros(n_ticks)
    t_zoh, (_, ev_zoh) = best_of(lambda: fm.propagate_zoh(x0, 0.0, TICK, u, dt), repeat)

    def per_tick():
        x, events = x0.copy(), []
        for i in range(n_ticks):
            ev = fm.advance(x, i * TICK, (i + 1) * TICK, 0.0, dt)
            if ev:
                events.extend(ev)
        return events
    t_tick, ev_tick = best_of(per_tick, repeat)

    def bottoms(events):
        return [{"t": e.t} for e in events if e.kind == "bottom"]
    return {
        "ratios": {"analytic_force_zoh_vs_solve_ivp": t_ivp / t_zoh,
                   "analytic_force_per_tick_vs_solve_ivp": t_ivp / t_tick},
        "costs": {"fast_advance_per_tick": t_tick / n_ticks},
        "errors": {"analytic_force_zoh_bottom_error_s": _bottom_error(bottoms(ev_zoh), ref.bottoms),
                   "analytic_force_per_tick_bottom_error_s": _bottom_error(bottoms(ev_tick),
                                                                          ref.bottoms),
                   "solve_ivp_rk45_force_bottom_error_s": _bottom_error(ivp.bottoms, ref.bottoms)},
        "details": {"solve_ivp_rk45_sim_s_per_s": DURATION / t_ivp,
                    "fast_zoh_sim_s_per_s": DURATION / t_zoh,
                    "fast_per_tick_sim_s_per_s": DURATION / t_tick,
                    "bottoms_ref": [b["t"] for b in ref.bottoms[:N_BOTTOMS]]},
    }


def phi_cost(cfg: Config, repeat: int = 3) -> dict:
    """Cost of one Φ (``observer.linearize.transition_matrix``) over a 1 s interval.

    The observer's model (θ_s held, hand force-driven), from fully wound at rest, so the interval
    holds the right phase and the first switch into the transition; ``observer.partitions``
    partitions, RK4 step ``model.dt``.
    """
    name = "phi_1s"
    try:
        linearize = importlib.import_module("yoyo.observer.analytic.linearize")
        transition_matrix = linearize.transition_matrix
    except (ImportError, AttributeError) as exc:
        return {"skipped": {name: f"linearize.transition_matrix not available ({exc})"}}
    from yoyo.observer.analytic.dynamics import YoyoModel

    c = _held(cfg, "force")
    ym = YoyoModel(c.model_params, c.model, c.hand)
    x0 = ym.initial_state()
    try:
        t, (Phi, _) = best_of(lambda: transition_matrix(ym, x0, 0.0, 1.0, n=c.observer.partitions,
                                                        dt=c.model.dt), repeat)
    except Exception as exc:  # a broken Φ is reported, not hidden
        return {"skipped": {name: f"transition_matrix failed: {type(exc).__name__}: {exc}"}}
    return {"costs": {name: t},
            "details": {name: {"partitions": c.observer.partitions, "dt_s": c.model.dt,
                               "shape": list(Phi.shape), "hand": "force", "theta_s": "held"}}}
