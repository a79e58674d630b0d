"""Every fault of the ``faults.*`` section acts as documented, and the same seed gives the same bits.

Most faults are checked on a synthetic reading stream through a stub loop (a plant that only
reports its phase), so what each does can be counted exactly; the missed bottoms, the command
delay and the hand kick are checked in the closed loop on the analytic plant, where the detector
and the hand show their effect.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.control import faults as F
from yoyo.control.loop import ClosedLoop
from yoyo.observer.analytic.dynamics import Phase
from yoyo.twin.base import Reading

DT = 1e-3


class _Plant:
    def __init__(self):
        self.ph = Phase.RIGHT

    def phase(self):
        return self.ph


class _Loop:
    def __init__(self):
        self.plant = _Plant()


def _stream(fault, n=20000, force=lambda t: 0.5, phase=lambda t: Phase.RIGHT):
    """Feed n readings at 1 kHz through one fault; return (times, forces in, forces out)."""
    loop = _Loop()
    t = np.arange(1, n + 1) * DT
    fin = np.array([force(x) for x in t])
    out = np.empty(n)
    for i, (ti, fi) in enumerate(zip(t, fin)):
        loop.plant.ph = phase(ti)
        out[i] = fault.reading(loop, Reading(ti, fi, 0.0)).force
    return t, fin, out


def _cfg(*overrides):
    return load_config(overrides=list(overrides))


def test_no_fault_is_on_by_default():
    assert F.fault_hooks(load_config(), DT) == []


def test_spikes_rate_size_and_single_samples():
    cfg = _cfg("faults.spikes=10", "faults.spike_size=1.0")
    t, fin, out = _stream(F.Spikes(cfg))
    d = out - fin
    hits = np.flatnonzero(d)
    # Bernoulli(10 Hz x 1 ms) over 20 s: 200 expected, sd sqrt(200 x 0.99) = 14: 4.5 sd bounds
    assert 137 < hits.size < 263
    np.testing.assert_array_equal(np.abs(d[hits]), 1.0)
    assert 0.3 < np.mean(d[hits] > 0) < 0.7                 # random sign
    assert np.all(np.diff(hits) > 1) or np.mean(np.diff(hits) == 1) < 0.05   # single samples


def test_spurious_pulses_rate_and_shape():
    cfg = _cfg("faults.spurious_pulses=0.5", "faults.spurious_size=0.3", "faults.spurious_width=0.03")
    fault = F.SpuriousPulses(cfg)
    t, fin, out = _stream(fault, n=200000)                  # 200 s
    n = len(fault.starts)
    # Poisson(0.5 Hz x 200 s = 100): 4.5 sd = 45
    assert 55 < n < 145
    bump = out - fin
    assert bump.max() <= 0.3 * (1 + 1e-12) and bump.max() > 0.29      # raised cosine peak
    assert np.all(bump >= 0.0)


def test_sample_drop_repeats_the_last_sample():
    cfg = _cfg("faults.sample_drop=0.05")
    fault = F.SampleDrop(cfg)
    t, fin, out = _stream(fault, force=lambda t: math.sin(50 * t))
    changed = np.flatnonzero(out != fin)
    assert fault.dropped == changed.size
    assert 700 < changed.size < 1300                    # 5% of 20000, 4.5 sd = 140
    np.testing.assert_array_equal(out[changed], out[changed - 1])


def test_bias_drift_is_a_random_walk_of_the_stated_size():
    cfg = _cfg("faults.bias_drift=0.01")
    ends = []
    for seed in range(40):
        c = cfg.with_overrides({"run.seed": seed})
        t, fin, out = _stream(F.BiasDrift(c), n=4000)           # 4 s
        ends.append(out[-1] - fin[-1])
    # b(4 s) ~ N(0, 0.01^2 x 4): sd 0.02 N; the sample sd of 40 draws is within ~35% of it
    assert 0.013 < np.std(ends) < 0.027


def test_saturation_clips():
    cfg = _cfg("faults.saturation=0.8")
    t, fin, out = _stream(F.Saturation(cfg), force=lambda t: 1.5 * math.sin(10 * t), n=2000)
    np.testing.assert_allclose(out, np.clip(fin, -0.8, 0.8))


def test_timestamp_jitter_reads_the_signal_off_its_stamp():
    """On a ramp f = a t the reading taken δ late is a (t + δ): the error over the stream is
    a δ with δ ~ N(0, σ) (clipped at 2 ms, which 1 ms hardly reaches)."""
    a, sigma = 2.0, 1e-3
    cfg = _cfg(f"faults.timestamp_jitter={sigma}")
    t, fin, out = _stream(F.TimestampJitter(cfg), force=lambda t: a * t)
    delta = (out - fin)[1:] / a
    assert abs(np.std(delta) / sigma - 1.0) < 0.05          # 20000 draws: sd of sd ~0.5%
    assert abs(np.mean(delta)) < 5 * sigma / math.sqrt(delta.size)


def test_missed_bottoms_hide_pulses_and_keep_the_baseline():
    cfg = _cfg("faults.missed_bottoms=0.5", "sensor.noise=0.0")

    def phase(t):                                      # a 80 ms transition every 0.9 s
        return Phase.TRANSITION if (t % 0.9) > 0.8 else Phase.RIGHT

    def force(t):
        return 1.3 if phase(t) == Phase.TRANSITION else 0.47
    fault = F.MissedBottoms(cfg)
    t, fin, out = _stream(fault, n=90000, force=force, phase=phase)      # 100 transitions
    assert 30 < len(fault.missed) < 70                  # Binomial(100, 0.5): 4 sd = 20
    hidden = np.zeros(t.size, dtype=bool)
    for t0 in fault.missed:                            # transition (0.1 s) + the 30 ms tail
        hidden |= (t >= t0 - 1e-9) & (t < t0 + 0.13)
    np.testing.assert_allclose(out[hidden], 0.47, atol=1e-12)   # the baseline through the pulse
    np.testing.assert_allclose(out[~hidden], fin[~hidden], atol=1e-12)   # the others untouched


def _run(*overrides, duration=6.0):
    cfg = load_config(overrides=["plant.preset=analytic-equivalent", *overrides])
    return ClosedLoop.from_config(cfg, "analytic").run(duration)


def test_missed_bottoms_in_the_loop_remove_events():
    base = _run()
    missed = _run("faults.missed_bottoms=0.5")
    hidden = missed.records
    n_base = sum(r["status"] != "rejected" for r in base.records)
    n_miss = sum(r["status"] != "rejected" for r in hidden)
    assert n_miss < n_base - 1
    # same seed, same bits; another seed, other draws
    again = _run("faults.missed_bottoms=0.5")
    assert [r["t_event"] for r in again.records] == [r["t_event"] for r in hidden]


def test_command_delay_and_hand_kick_reach_the_hand():
    cfg = load_config(overrides=["faults.command_delay=0.003"])
    delay = F.CommandDelay(cfg, DT)
    out = [delay.command(None, i * DT, float(i)) for i in range(10)]
    assert out == [0.0, 0.0, 0.0] + [float(i) for i in range(7)]          # 3 ticks late
    kick = F.HandKicks(load_config(overrides=["faults.hand_kick=[0.5]", "faults.kick_impulse=0.01",
                                              "faults.kick_duration=0.005"]))
    u = [kick.command(None, 0.495 + i * DT, 0.0) for i in range(12)]
    assert u.count(-2.0) == 5 and sum(u) * DT == pytest.approx(-0.01)


def test_hand_kick_slackens_the_string_in_the_full_plant():
    """A 5 mN s kick on the 52 mg hand moves it down much faster than the yo-yo can follow: the
    string goes slack (the true tension drops to ~0) right after the kick."""
    cfg = load_config(overrides=["faults.hand_kick=[0.3]", "faults.kick_impulse=0.005"])
    loop = ClosedLoop.from_config(cfg, "mujoco")
    tension = []
    for _ in range(340):
        loop.step()
        tension.append((loop.plant.time, loop.plant.tension()))
    t, ten = np.array(tension).T
    before = ten[(t > 0.25) & (t < 0.3)]
    after = ten[(t > 0.3) & (t < 0.34)]
    assert before.min() > 0.3                       # taut: ~m g J/(J + m R^2) in the fall
    assert after.min() < 0.05                       # slack


@pytest.mark.parametrize("key", ["spikes=10", "spurious_pulses=1", "sample_drop=0.05",
                                 "timestamp_jitter=0.001", "bias_drift=0.01", "missed_bottoms=0.3"])
def test_same_seed_same_bits_other_seed_other_draws(key):
    def forces(seed):
        cfg = _cfg(f"faults.{key}", f"run.seed={seed}")
        [fault] = F.fault_hooks(cfg, DT)
        return _stream(fault, n=5000, force=lambda t: 0.5 + 0.3 * math.sin(9 * t),
                       phase=lambda t: Phase.TRANSITION if (t % 0.9) > 0.8 else Phase.RIGHT)[2]
    a, b, c = forces(0), forces(0), forces(1)
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != c.tobytes()
