"""The true yo-yo changing while it plays (``drift.*``, control/drift.py) and the robot
re-identifying it on line (``observer.online = window``, observer/online.py).

Each drift key is checked against an independent result: a parameter changed in place must give
the plant that was built with it (bit for bit: the same MuJoCo numbers), and a longer string must
leave the spin dynamics alone, since the spool's lever arm and every event angle depend on
θ − θ_b only (exact with the string angle held; the yo-yo hangs Δl lower).
"""

from __future__ import annotations

import numpy as np
import pytest

from yoyo.config import ConfigError, load_config
from yoyo.control.drift import drifted
from yoyo.control.loop import ClosedLoop
from yoyo.twin.mujoco_plant import MujocoPlant


def _bottoms(plant: MujocoPlant, seconds: float, change=None, at: int = 200) -> np.ndarray:
    """Bottom times of an open-loop fall from fully wound, hand fixed; ``change(plant)`` after
    ``at`` control ticks of 1 ms."""
    plant.reset()
    for i in range(int(seconds * 1000)):
        if change is not None and i == at:
            change(plant)
        plant.step(4)
    return np.array([b["t"] for b in plant.events.bottoms])


def test_the_schedule_is_the_documented_one():
    cfg = load_config(overrides=["drift.friction_rate=0.2", "drift.friction_step=0.5",
                                 "drift.friction_step_time=100", "drift.coulomb_step=3",
                                 "drift.coulomb_step_time=60", "drift.string_rate=0.006"])
    e0, c0, l0 = cfg.yoyo.e, cfg.plant.coulomb_friction, cfg.yoyo.l
    before, after = drifted(cfg, 59.9), drifted(cfg, 300.0)
    assert before["e"] == pytest.approx(e0 * (1 + 0.2 * 59.9 / 60), rel=1e-12)
    assert after["e"] == pytest.approx(e0 * 2.0 * 1.5, rel=1e-12)        # +100 % and the step
    assert before["coulomb_friction"] == c0 and after["coulomb_friction"] == pytest.approx(4 * c0)
    assert after["l"] == pytest.approx(l0 * 1.03, rel=1e-12)
    assert drifted(load_config(), 300.0) == {"e": e0, "coulomb_friction": c0, "l": l0}


@pytest.mark.parametrize("key, value, setter", [
    ("yoyo.e", 0.0013, "set_spin_friction"),
    ("plant.coulomb_friction", 8e-5, "set_coulomb_friction"),
])
def test_a_parameter_changed_in_place_is_the_plant_built_with_it(key, value, setter):
    """The full plant with e (or the Coulomb friction) changed before the release falls as the
    plant built with that value does, bit for bit; the unchanged plant does not."""
    built = _bottoms(MujocoPlant(load_config(overrides=[f"{key}={value}"]), "fixed"), 3.0)
    plant = MujocoPlant(load_config(), "fixed")
    changed = _bottoms(plant, 3.0, lambda p: getattr(p, setter)(value), at=0)
    unchanged = _bottoms(MujocoPlant(load_config(), "fixed"), 3.0)
    assert built.size >= 3 and np.array_equal(changed, built)
    assert not np.allclose(unchanged, built, atol=1e-4)
    assert plant.params()[{"yoyo.e": "e"}.get(key, "coulomb_friction")] == value


def test_a_longer_string_lowers_the_yoyo_and_leaves_its_spin_alone():
    """String angle held, analytic-equivalent plant: 3 mm more string, taken up at the first
    apex, leaves every bottom time as it was and the yo-yo 3 mm lower.

    Tolerance 1e-7 s: the new spool's step bound batches MuJoCo's steps differently, which moves
    the plant's linear interpolation of a bottom crossing by a few ns (3e-9 s measured over 4
    bottoms); with the string swinging the same 3 mm moves the bottoms by ms (8.6 ms after 5 s),
    so the test separates the two."""
    cfg = load_config(overrides=["plant.preset=analytic-equivalent", "plant.swing=held"])
    dl = 0.003
    ref, longer = MujocoPlant(cfg, "fixed"), MujocoPlant(cfg, "fixed")
    t_ref = _bottoms(ref, 4.0)
    t_long = _bottoms(longer, 4.0, lambda p: p.set_string_length(cfg.yoyo.l + dl))
    assert t_ref.size >= 4 and np.max(np.abs(t_long - t_ref)) < 1e-7
    assert longer.params()["l"] == pytest.approx(cfg.yoyo.l + dl, rel=1e-12)
    assert longer.centre()[2] - ref.centre()[2] == pytest.approx(-dl, abs=1e-8)
    assert longer.theta_b > ref.theta_b        # the string winds more turns


def test_the_string_length_waits_for_an_apex():
    cfg = load_config(overrides=["plant.preset=analytic-equivalent", "plant.swing=held"])
    plant = MujocoPlant(cfg, "fixed")
    plant.reset()
    plant.set_string_length(cfg.yoyo.l * 1.01)
    plant.step(400)                              # 0.1 s: falling, no apex yet
    assert plant.params()["l"] == cfg.yoyo.l
    while not plant.events.apexes:
        plant.step(4)
    assert plant.params()["l"] == pytest.approx(cfg.yoyo.l * 1.01)
    plant.reset()                                # the config's yo-yo again
    assert plant.params()["l"] == cfg.yoyo.l


def test_the_closed_loop_drifts_the_plant_and_records_it():
    cfg = load_config(overrides=["observer.calibration=none", "drift.friction_rate=2.0",
                                 "drift.coulomb_step=1.0", "drift.coulomb_step_time=2.0",
                                 "drift.string_rate=0.05"])
    loop = ClosedLoop.from_config(cfg)
    out = loop.run(5.0).to_json()
    d = out["drift"]
    now = loop.plant.params()
    assert now["e"] == pytest.approx(drifted(cfg, loop.plant.time)["e"], rel=1e-3)
    assert now["coulomb_friction"] == pytest.approx(2 * cfg.plant.coulomb_friction)
    assert cfg.yoyo.l < now["l"] <= drifted(cfg, loop.plant.time)["l"]
    assert d["t"] == sorted(d["t"]) and d["e"][0] == cfg.yoyo.e and d["e"][-1] == now["e"]
    assert out["truth_yoyo"]["e"] == cfg.yoyo.e        # the config's yo-yo, the drift beside it


def test_drift_needs_the_mujoco_plant():
    cfg = load_config(overrides=["observer.calibration=none", "drift.friction_rate=0.2"])
    with pytest.raises(ConfigError, match=r"^drift: the analytic plant .* only with the mujoco plant$"):
        ClosedLoop.from_config(cfg, "analytic").run(0.01)


def test_online_and_estimate_friction_exclude_each_other():
    with pytest.raises(ConfigError, match="observer.online"):
        load_config(overrides=["observer.online=window", "observer.estimate_friction=true"])
    assert load_config(overrides=["observer.online=off"]).observer.online == "off"


def _friction_step_run(online: str) -> dict:
    cfg = load_config(overrides=["plant.preset=analytic-equivalent", "drift.friction_step=1.0",
                                 "drift.friction_step_time=5", f"observer.online={online}"])
    return ClosedLoop.from_config(cfg).run(45.0).to_json()


@pytest.fixture(scope="module")
def stepped():
    return {online: _friction_step_run(online) for online in ("window", "off")}


def test_reidentification_follows_a_doubled_friction_and_off_does_not(stepped):
    """The spin friction doubles at 5 s. The tracked parameter separates the two: the robot that
    re-identifies believes, at its last update, within 10 % of the effective e of a drop fit on
    the plant as it is then (the drop calibration's own e on this plant is the reference, since
    the string swing's losses enter the analytic model's e); the robot that does not still
    believes the drop's value from before the step."""
    from yoyo.control.drop_test import self_calibrate

    cfg = load_config(overrides=["plant.preset=analytic-equivalent", "yoyo.e=0.0013"])
    effective = self_calibrate(cfg, "mujoco")[1]["params"]["e"]["value"]
    on, off = stepped["window"], stepped["off"]
    assert on["status"] == off["status"] == "ok"
    o = on["online"]
    assert sum(o["believed"]) >= 2
    assert abs(o["e"][-1] / effective - 1) < 0.10
    before = off["calibration"]["params"]["e"]["value"]
    assert abs(before / effective - 1) > 0.25 and "online" not in off
    # and the observer's spin speed is better for it over the last 10 bottoms
    late = lambda r: np.mean([abs(b["theta_dot_error"]) for b in r["bottoms"][-10:]])  # noqa: E731
    assert late(on) < late(off)


SHORT = ["observer.calibration=none", "drift.friction_rate=1.0", "observer.online=window",
         "observer.online_window=3", "observer.online_every=3", "observer.online_delay=1"]


def test_a_fit_is_believed_at_its_bottom_whatever_the_wall_clock(monkeypatch):
    """The same config gives the same numbers when the worker is slow: a fit started at bottom k
    is believed at bottom k + observer.online_delay (the loop waits for it there)."""
    import time

    from yoyo.observer import online

    cfg = load_config(overrides=SHORT)
    fast = ClosedLoop.from_config(cfg).run(10.0).to_json()
    fit = online.fit_window

    def slow(*args, **kwargs):
        time.sleep(0.3)                              # longer than the bottoms' spacing in ticks
        return fit(*args, **kwargs)

    monkeypatch.setattr(online, "fit_window", slow)
    slowed = ClosedLoop.from_config(cfg).run(10.0).to_json()
    assert sum(fast["online"]["believed"]) >= 2
    numbers = lambda o: {k: v for k, v in o.items() if k != "fit_cpu"}   # noqa: E731 (a clock)
    assert numbers(slowed["online"]) == numbers(fast["online"]) and slowed["bottoms"] == fast["bottoms"]


def test_a_refused_fit_leaves_the_belief_and_its_interval_widens():
    """A guard of 0.1 (rms whitened residual) against a model speed error of 1e-3 over a half
    cycle refuses every fit here (their rms was 0.17-0.32 when measured), so e stays what it
    was, its 95 % interval widens with time (the ageing random walk) and nothing reaches the
    observer."""
    over = [k for k in SHORT if not k.startswith("observer.online_window")]
    cfg = load_config(overrides=over + ["observer.online_window=6", "observer.online_speed_noise=1e-3",
                                        "observer.online_guard=0.1"])
    loop = ClosedLoop.from_config(cfg)
    o = loop.run(14.0).to_json()["online"]
    assert len(o["t"]) >= 3 and not any(o["believed"])
    assert all("guard" in r for r in o["reason"][1:])
    assert set(o["e"]) == {cfg.model_params.e}
    width = np.subtract(o["e_hi"], o["e_lo"])
    assert np.all(np.diff(width) > 0)
    assert loop.robot.observer.prop.fast.friction == cfg.model_params.e


def test_the_campaign_rows_say_what_e_was_believed_and_true(stepped):
    """``true_e_final`` is the drifted truth at the end, ``believed_e_final`` the on-line belief
    (window) or the drop's value (off)."""
    from yoyo.tools.campaign.metrics import scenario_metrics

    on, off = (scenario_metrics(stepped[k]) for k in ("window", "off"))
    assert on["true_e_final"] == off["true_e_final"] == pytest.approx(2 * load_config().yoyo.e)
    assert on["believed_e_final"] == stepped["window"]["online"]["e"][-1]
    assert off["believed_e_final"] == stepped["off"]["calibration"]["params"]["e"]["value"]


def test_the_drift_runs_judge_a_ramp_and_a_step_by_their_own_criteria():
    """A ramp is held to every bottom after the 10th and every 60 s climb spread; a step only to
    the bottoms from 30 s after it (the issue's criteria, tools/drift_runs.py)."""
    from yoyo.tools.drift_runs import criteria

    bottoms = [{"t": float(k), "theta_dot_error": 0.05 if k == 70 else 0.001, "status": "corrected",
                "innovation": [0.01]} for k in range(200)]
    apexes = [{"t": k + 0.5, "climb": 0.05 * (1.2 if k == 150 else 1.0)} for k in range(200)]
    res = {"status": "ok", "bottoms": bottoms, "apexes": apexes, "t_end": 200.0}
    ramp, step = criteria(res), criteria(res, step_time=60.0)
    assert ramp["max_error"] == 0.05 and not ramp["met"]          # the 5% bottom at 70 s
    # its 60 s window holds 60 climbs, one 20% up: max |c / mean - 1| = 0.2 (59/60) / (1 + 0.2/60)
    assert ramp["max_window_spread"] == pytest.approx(0.2 * 59 / 60 / (1 + 0.2 / 60), rel=1e-9)
    assert step["max_error_after_recovery"] == 0.001 and step["met"]   # 70 s is within 30 s of 60 s
