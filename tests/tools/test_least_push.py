"""The least push a half cycle needs (``yoyo.tools.least_push``), against the MuJoCo plant.

- The analytic-equivalent plant with the swing held is the analytic model built independently
  (MuJoCo equalities): its F_min = k_p ΔE / ΔT, from its own bottoms and tension, must be the
  tool's. Tolerance 0.5%: that plant's bottom speeds agree with the model's to ~1e-4 (issue 3's
  tests), and ΔE is ~10% of the energy, so ΔE carries ~10x that relative error; measured 0.02%.
- The full plant (string swing, elasticity, Coulomb friction, wobble) loses at least the model's
  ΔE: the tool's "least loss a plant can have" (measured 1.1x to 3.7x on these three yo-yos).
"""

from __future__ import annotations

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.tools.least_push import FALL_WINDOW, PEAK_WINDOW, least_push, main
from yoyo.twin.open_loop import simulate_plant

#: TABLE II; a light yo-yo with heavy discs and high friction (campaign new-yoyo #30's, lost);
#: a heavy one with light discs (the swing's, tests/twin/test_twin_physics.py)
YOYOS = {"table2": [],
         "light, high J": ["yoyo.m=0.039", "yoyo.r=0.0072", "yoyo.J=8.3e-5", "yoyo.e=0.00124",
                           "yoyo.l=0.094"],
         "heavy, light discs": ["yoyo.m=0.0731", "yoyo.r=0.0123", "yoyo.J=4.06e-5", "yoyo.l=0.128",
                                "yoyo.e=5.7e-4"]}


def _plant_pushes(cfg):
    s: dict = {}
    b = simulate_plant(cfg, 6.0, samples_out=s)["bottoms"]
    t, T = np.asarray(s["t"]), np.asarray(s["tension"])
    out = []
    for k in range(2):
        tb = b[k]["t"]
        level = np.median(T[(t > tb - FALL_WINDOW[0]) & (t < tb - FALL_WINDOW[1])])
        pulse = T[np.abs(t - tb) < PEAK_WINDOW].max() - level
        dE = 0.5 * cfg.yoyo.J * (b[k]["theta_dot"] ** 2 - b[k + 1]["theta_dot"] ** 2)
        out.append({"F_min": cfg.hand.kp * dE / pulse, "dE": dE})
    return out


@pytest.mark.parametrize("name", ["table2", "light, high J"])
def test_least_push_is_the_analytic_equivalent_plants(name):
    cfg = load_config(None, ["plant.preset=analytic-equivalent", "plant.swing=held"] + YOYOS[name])
    model, plant = least_push(cfg), _plant_pushes(cfg)
    for m, p in zip(model, plant):
        assert p["F_min"] == pytest.approx(m["F_min"], rel=5e-3)


@pytest.mark.parametrize("name", list(YOYOS))
def test_the_full_plant_loses_at_least_the_models_energy(name):
    cfg = load_config(None, YOYOS[name])
    for m, p in zip(least_push(cfg), _plant_pushes(cfg)):
        assert p["dE"] >= m["dE"]


def test_a_missing_campaign_is_one_line(tmp_path, capsys):
    assert main([str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("least_push: ") and "\n" not in err
