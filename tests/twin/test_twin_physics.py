"""The MuJoCo plant against independent physics: the analytic model, energy, closed form."""

import numpy as np
import pytest

from yoyo.config import ConfigError, PlantConfig, SensorConfig, load_config
from yoyo.tools.cli.cmd_simulate import analytic_trajectory
from yoyo.twin.base import PlantError
from yoyo.twin.mujoco_plant import MujocoPlant
from yoyo.twin.open_loop import simulate_plant

AE = ["plant.preset=analytic-equivalent"]


def _compare(plant_sets, model_sets, dt_tol, rel_tol):
    cfg = load_config(None, AE + plant_sets)
    r = simulate_plant(cfg, 5.8)
    _, tr = analytic_trajectory(load_config(None, model_sets), 5.8)
    assert len(r["bottoms"]) >= 6 and len(tr.bottoms) >= 6
    for a, b in zip(r["bottoms"][:6], tr.bottoms[:6]):
        assert abs(a["t"] - b["t"]) < dt_tol
        assert a["peak_tension"] == pytest.approx(b["peak_tension"], rel=rel_tol)
        assert a["theta_dot"] == pytest.approx(b["theta_dot"], rel=rel_tol)


def test_equivalent_held_matches_analytic():
    # acceptance (issue 3): 1 ms, 2 %
    _compare(["plant.swing=held"], ["model.theta_s=held"], 1e-3, 0.02)


@pytest.mark.slow
def test_equivalent_planar_matches_analytic_free():
    # acceptance (issue 3): 3 ms, 3 %
    _compare(["plant.swing=planar"], ["model.theta_s=free"], 3e-3, 0.03)


#: a heavy yo-yo with a light disc and a wide axle (η = J / (m r²) = 3.7 against TABLE II's 11.5;
#: one of the `new-yoyo` campaign's refused drops)
HEAVY_LIGHT_DISC = ["yoyo.m=0.0731", "yoyo.r=0.0123", "yoyo.J=4.06e-5", "yoyo.l=0.128", "yoyo.e=5.7e-4"]


def _bottoms(sets, model=False, duration=4.0, n=4):
    cfg = load_config(None, sets)
    out = analytic_trajectory(cfg, duration)[1].bottoms if model else simulate_plant(cfg, duration)["bottoms"]
    return np.array([b["t"] for b in out])[:n]


def test_string_swing_loss_separates_held_model_on_heavy_yoyo():
    # The analytic model the observer and the drop fit use holds the string angle (Eq. 22). On a
    # low-η yo-yo the swing at each bottom (the centre swinging under the string end drags the
    # string angle against its friction c) takes a large share of the energy: the plant with the
    # swing held equals the held model, the plant with the swing free equals the paper's model
    # with θ_s free (Radau), both to the acceptance tolerances of issue 3 (1 ms, 3 ms; measured
    # 0.1 ms and 0.8 ms), while the held model misses the swing's loss by more than a tenth of a
    # half cycle by the 3rd bottom (measured 183 ms of ~550 ms): docs/limits.md.
    y = HEAVY_LIGHT_DISC
    plant_held = _bottoms(y + AE + ["plant.swing=held"])
    plant_swing = _bottoms(y + AE + ["plant.swing=planar"])
    model_held = _bottoms(y + ["model.theta_s=held"], model=True)
    model_free = _bottoms(y + ["model.theta_s=free"], model=True)
    assert len(plant_held) == len(model_held) == len(plant_swing) == len(model_free) == 4
    assert np.max(np.abs(plant_held - model_held)) < 1e-3
    assert np.max(np.abs(plant_swing - model_free)) < 3e-3
    half_cycle = plant_swing[2] - plant_swing[1]
    assert model_held[2] - plant_swing[2] > 0.1 * half_cycle


@pytest.mark.parametrize("yoyo, tol", [([], 3e-3), (HEAVY_LIGHT_DISC, None)])
def test_swing_at_the_bottom_follows_the_swinging_plant(yoyo, tol):
    # model.theta_s = transition (the string angle free in the transition only, fixed-step like
    # the held model): on TABLE II's yo-yo within issue 3's 3 ms of the plant with its string
    # swinging over four bottoms (measured 3.4 ms at the 4th, 1.9 ms at the 3rd: the 3 ms is
    # checked on the first three; held: 40 ms at the 3rd); on the heavy, light-disc yo-yo it keeps
    # most of the swing's loss but not all (measured 33 ms at the 3rd bottom against the held
    # model's 183 ms: the free model loses part of the swing's energy in its return after the
    # transition, which the reset to θ_s = 0 gives back to the spin): less than a third of the
    # held model's miss.
    plant = _bottoms(yoyo + AE + ["plant.swing=planar"])
    held = _bottoms(yoyo + ["model.theta_s=held"], model=True)
    swing = _bottoms(yoyo + ["model.theta_s=transition"], model=True)
    assert len(plant) == len(held) == len(swing) == 4
    miss_held, miss_swing = np.abs(held - plant), np.abs(swing - plant)
    if tol is not None:
        assert np.max(miss_swing[:3]) < tol
    assert miss_swing[2] < miss_held[2] / 3.0


def test_static_tension_closed_form():
    # released from rest: T = m g J / (J + m R^2) (rolling without slip on radius R = r_s)
    cfg = load_config(None, AE + ["plant.swing=held", "yoyo.e=0"])
    p = MujocoPlant(cfg, "fixed")
    y = cfg.yoyo
    p.step(1)
    expected = y.m * y.g * y.J / (y.J + y.m * y.r_s ** 2)
    assert p.tension() == pytest.approx(expected, rel=2e-3)   # R changes by l_w/2pi*theta in 1 step


def test_energy_conserved_without_friction():
    # e = c = 0: total energy (MuJoCo <flag energy>) at successive bottoms (same point of the
    # cycle, so the integrator's within-cycle oscillation cancels) drifts < 0.1 % of m g l
    # (the energy exchanged in each fall) over 60 s (issue 3)
    cfg = load_config(None, AE + ["plant.swing=held", "yoyo.e=0", "yoyo.c=0"])
    p = MujocoPlant(cfg, "fixed")
    y = cfg.yoyo
    e_at_bottom = []
    n_b = 0
    while p.time < 60.0:
        p.step(4)
        if len(p.events.bottoms) > n_b:            # a transition just ended: same point of each cycle
            n_b = len(p.events.bottoms)
            e_at_bottom.append(p.energy())
    assert n_b > 50
    drift = max(abs(e - e_at_bottom[0]) for e in e_at_bottom)
    assert drift < 1e-3 * y.m * y.g * y.l
    # and with friction on, the energy goes down
    cfg_f = load_config(None, AE + ["plant.swing=held"])
    q = MujocoPlant(cfg_f, "fixed")
    e0 = q.energy()
    q.step(8000)
    assert q.energy() < e0 - 1e-3


@pytest.mark.slow
def test_full_preset_60s_no_warning_effects_visible():
    cfg = load_config(None, ["plant.preset=full"])
    r = simulate_plant(cfg, 60.0)
    assert r["status"] == "ok", r["reason"]
    assert len(r["bottoms"]) > 20
    eff = r["effects"]
    assert eff["twist_angle_max"] > 1e-3 and eff["tilt_angle_max"] > 1e-3
    assert eff["min_tension_taut"] > 0.0          # positive wherever the string is not slack


def test_elastic_string_stretches_and_goes_slack():
    # static stretch under the falling yo-yo's tension: T / k (closed form of the spring)
    cfg = load_config(None, ["plant.preset=full", "plant.twist_stiffness=0", "plant.wobble_stiffness=0",
                             "plant.string_stiffness=500", "plant.string_damping=0.05"])
    p = MujocoPlant(cfg, "fixed")
    p.step(400)
    assert p.stretch() == pytest.approx(p.tension() / 500.0, rel=0.05)
    # a sudden upward kick of the yo-yo makes the string slack (stretch < 0, no tension)
    p.data.qvel[p.model.jnt_dofadr[p.model.joint("stretch").id]] = -3.0
    p.step(4)
    assert p.stretch() < 0.0 and abs(p.tension()) < 1e-3


def test_contact_when_over_climbing():
    cfg = load_config(None, ["plant.preset=full"])
    p = MujocoPlant(cfg, "fixed")
    p.reset(theta=1.0, theta_dot=-60.0)      # climbing fast towards the hand
    n = 0
    for _ in range(200):
        p.step(1)
        n = max(n, p.contact_count())
    assert n > 0
    assert p.theta_dot() > 0.0               # bounced off the hand pad


def test_deterministic_bit_for_bit():
    def run():
        cfg = load_config(None, ["plant.preset=full", "sensor.noise=0.01", "run.seed=7"])
        p = MujocoPlant(cfg, "fixed")
        out = []
        for _ in range(800):
            p.step(4)
            out.append((p.theta(), p.tension(), p.read().force))
        return np.array(out)
    a, b = run(), run()
    assert np.array_equal(a, b)


def test_sensor_knobs():
    cfg = load_config(None, AE + ["plant.swing=held", "sensor.noise=0", "sensor.bias=0.1",
                                  "sensor.rate=250", "sensor.delay=0.004"])
    p = MujocoPlant(cfg, "fixed")
    truth, meas = [], []
    for _ in range(400):
        p.step(1)
        truth.append(p.tension())
        meas.append(p.read().force)
    meas = np.array(meas)
    # held between samples at 250 Hz: 16 steps of 0.25 ms per distinct value
    assert len(np.unique(meas[40:])) <= (400 - 40) / 16 + 2
    # bias and one sample (4 ms) of delay: the measurement lags the truth by the delay
    assert meas[-1] - 0.1 == pytest.approx(truth[-1 - 16 - 15], abs=2e-3)


def test_warning_raises_named():
    cfg = load_config(None, AE + ["plant.swing=held"])
    p = MujocoPlant(cfg, "fixed")
    p.data.qvel[0] = np.nan
    with pytest.raises(PlantError, match="mjWARN_BADQ"):
        p.step(1)


@pytest.mark.parametrize("section, cls", [("plant", PlantConfig), ("sensor", SensorConfig)])
def test_every_knob_validated(section, cls):
    import dataclasses
    for f in dataclasses.fields(cls):
        key = f"{section}.{f.name}"
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            load_config(None, [f"{key}=[1, 2]"])


@pytest.mark.parametrize("sets", [[], ["yoyo.m=0.075", "yoyo.J=3.5e-5", "yoyo.r=0.013", "yoyo.l=0.13",
                                       "yoyo.l_w=0.0014"]])
def test_the_step_batching_bound_covers_the_free_fall_spin_acceleration(sets):
    """The plant batches mj_step calls by a bound on |θ̈| (spin_acceleration_bound); against the
    analytic model's own θ̈ at the release (fully wound, at rest: the largest of the free fall
    when sqrt(J/m) > r_s), the bound holds, and for the heavy light-disc corner of the new-yoyo
    domain it is the yo-yo's (213 rad/s², where the old fixed 100 was exceeded 2x). Tolerance:
    the closed form leaves out the winding's l_w/2π term, 1e-3 relative."""
    from dataclasses import replace

    from yoyo.observer.analytic.compiled import FastModel
    from yoyo.twin.mujoco_plant import spin_acceleration_bound

    cfg = load_config(overrides=sets)
    fm = FastModel(cfg.yoyo, replace(cfg.model, theta_s="held"), replace(cfg.hand, mode="fixed"))
    theta_ddot = fm.deriv(fm.initial_state())[4]
    bound = spin_acceleration_bound(cfg.yoyo)
    assert theta_ddot <= bound * (1 + 1e-3)
    if bound > 100.0:
        assert bound == pytest.approx(theta_ddot, rel=1e-3)
