"""``yoyo bench`` key ``identify_cost_in_simulations`` (issue 10, DESIGN §5).

The wall time of a 6 s motion-capture fit of four parameters (r, l_w, J, e; 60 fps, 0.5 mm
noise, data from a yo-yo 5-10% off the config, the fit started from the config with its
closed-form first guesses, covariance included) over the wall time of one simulation of the same
6 s by the model the fit uses (``observer.fast.simulate_fast``, θ_s held, hand fixed,
``model.dt``), interleaved, best of ``repeat`` each, one process: how many simulations a fit
costs.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from yoyo.config import Config

__all__ = ["bench_identify", "DURATION", "PERTURBATION"]

#: Span of the mocap record [s].
DURATION = 6.0
#: The data's yo-yo relative to the config's (factor per parameter).
PERTURBATION = {"r": 1.05, "l_w": 1.1, "J": 1.07, "e": 1.08}


def bench_identify(cfg: Config, repeat: int = 3) -> dict:
    from yoyo.observer import identify as idf
    from yoyo.observer.analytic.compiled import simulate_fast, warm_up
    from yoyo.observer.analytic.dynamics import YoyoModel
    from yoyo.tools.bench.registry import best_interleaved

    warm_up()
    model = replace(cfg.model, theta_s="held")
    hand = replace(cfg.hand, mode="fixed")
    base = cfg.model_params
    truth = replace(base, **{k: getattr(base, k) * f for k, f in PERTURBATION.items()})
    tr = simulate_fast(YoyoModel(truth, model, hand), DURATION + 0.01, dt=1e-4)
    t = np.arange(int(DURATION * 60)) / 60.0
    y = np.interp(t, tr.t, tr.centre[:, 1] - tr.x[:, 3])
    y = y + 5e-4 * np.random.default_rng(0).standard_normal(t.size)
    sim_model = YoyoModel(base, model, hand)

    def one_fit():
        prob = idf.Problem([idf.Channel("y", t, y)], base, model, hand, t0=0.0)
        return idf.fit(prob, ["r", "l_w", "J", "e"])

    def one_sim():
        return simulate_fast(sim_model, DURATION, dt=model.dt)

    t_fit, t_sim = best_interleaved(one_fit, one_sim, max(repeat, 3))
    res = one_fit()
    return {"ratios": {"identify_cost_in_simulations": t_fit / t_sim},
            "costs": {"identify_mocap_fit_6s": t_fit, "identify_simulation_6s": t_sim},
            "details": {"identify_cost_in_simulations": {
                "model_evaluations": res.nfev, "fitted": res.names,
                "relative_std": res.relative_std(), "optimizer": res.optimizer}}}
