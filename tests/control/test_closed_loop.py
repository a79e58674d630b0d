"""Closed-loop smoke test: the blind gravity-pull with the shipped defaults on the MuJoCo plant.

Open loop the full plant loses ~11 % of its spin energy per half cycle (θ̇ at the bottoms falls
from ~39 to ~22 rad/s in 12 bottoms, see ``control/energy.py``); the closed loop must hold it.
"""

from __future__ import annotations

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.control.hooks import Hook
from yoyo.control.loop import ClosedLoop, run_closed_loop


@pytest.mark.slow
def test_closed_loop_sustains_the_full_plant():
    cfg = load_config()
    r = run_closed_loop(cfg, 14.0, plant="mujoco")
    assert r["status"] == "ok", r["reason"]
    b = [x for x in r["bottoms"] if x["theta_dot"] is not None]
    assert len(b) >= 14                       # ~0.8 s per half cycle at a ~5.4 cm climb
    w = np.abs([x["theta_dot"] for x in b])
    # open loop the 14th bottom would be below 0.6 of the 1st (39 -> 22 rad/s in 12 bottoms);
    # closed loop the spin settles where the energy loop puts it: the true spin energy of the
    # last bottoms within 8% of E_d (the ~1.5% estimation error doubles in E) and steady
    E_true = 0.5 * cfg.yoyo.J * w[-4:] ** 2
    assert np.all(np.abs(E_true / r["E_d"] - 1.0) < 0.08)
    assert np.ptp(w[-4:]) < 0.01 * w[-1]
    assert w[-1] > 0.7 * w[0]
    # the observer tracks the real spin rate, and every real bottom was used
    errs = np.abs([x["theta_dot_error"] for x in b[3:]])
    assert errs.max() < 0.05
    assert r["true_bottoms"] - len(b) <= 1
    # the apex heights after the transient stay together (the energy loop holds E_d)
    climbs = np.array([a["climb"] for a in r["apexes"]])[6:]
    assert np.all(np.abs(climbs / climbs.mean() - 1.0) < 0.05)


class _Kick(Hook):
    """Multiplies the observer's θ̇ by ``factor`` once, at time ``at`` [s]."""

    def __init__(self, at: float, factor: float):
        self.at, self.factor, self.done = at, factor, False

    def after_step(self, loop):
        obs = loop.robot.observer
        if not self.done and loop.plant.time >= self.at:
            obs.reinitialise(obs.x * np.where(np.arange(8) == 4, self.factor, 1.0))
            self.done = True


def test_observer_converges_from_a_20_percent_speed_error():
    """Observer only (no pull), analytic-equivalent plant: a +20% θ̇ error injected mid-fall
    (t = 0.3 s, θ̇ ≈ 25 rad/s) must contract at least as fast as the placed eigenvalues
    (spectral radius 0.45 per event): below 0.45 x 20% at the first bottom and below 1% from
    the second on (measured: 4.1%, then <= 0.9%). The observer's model is the plant's own
    (TABLE II, no self-calibration: the drop fit's θ_s-held model is not exactly the plant)."""
    cfg = load_config(overrides=["run.control=false", "plant.preset=analytic-equivalent",
                                 "observer.calibration=none"])
    r = ClosedLoop.from_config(cfg, "mujoco").run(6.0, hooks=[_Kick(0.3, 1.2)]).to_json()
    errs = np.abs([b["theta_dot_error"] for b in r["bottoms"]])
    assert len(errs) >= 5
    assert errs[0] < 0.45 * 0.2
    assert errs[1:].max() < 0.01
