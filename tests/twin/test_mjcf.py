"""Model test of the full MuJoCo plant, in the style of MuJoCo Menagerie's model tests.

1. **Random plants under random hand forces**: for each of 20 seeds, random valid effect values
   (every ``plant.*`` key, each drawn over 0.1x..10x its default or switched off, the swing,
   contact, preset and timestep at random) and a random piecewise-constant force on the hand
   within ±``JERK_FORCE`` (5 N); the plant is stepped one timestep at a time and fails on any
   MuJoCo warning counter, any non-finite state, or energy rising without input.

   *Energy criterion.* The input is the work of every force that is not a passive element of
   the yo-yo: the hand's actuators (servo, feedforward, the random force), W_hand = Σ F_hand
   Δy_t, and the torque the axle friction passes to the string twist
   (``plant.twist_coupling``), W_twist = Σ τ Δφ_twist. The stored energy is MuJoCo's potential
   + kinetic plus the elastic string's ½ k s² (a joint-limit spring MuJoCo does not count). The
   residual D(t) = stored(t) − stored(0) − W_hand − W_twist is minus the energy dissipated so
   far (damping, friction, soft constraints, contacts): it may only fall.

   - *Without input* (hand clamped: W_hand = 0) D may never rise by more than
     ``ENERGY_TOL`` = 1e-4 m g l (4.6e-6 J), i.e. < 0.1% of the ~5e-3 J a bounce loses to
     friction (``yoyo.e`` and ``yoyo.c``): a gain the observer (1% errors) could never see. This
     is what found that the default phase switch (``plant.switch=spin``, the spin energy kept)
     gains up to 1e-4 J out of the transition with the string swinging; the plants here use
     ``plant.switch=energy`` (``MujocoPlant._match_energy``), which conserves it. (That switch is
     not the default: over many bounces it pumps the wobble until the yo-yo turns over; see the
     README's known limits.)
   - *Under hand forces* the bookkeeping of W_hand is first order in the timestep (the servo's
     damping acts implicitly, the elastic string snaps taut after slack under 5 N jerks): D's
     rise was measured to halve with the timestep, 1.3e-3 J at 5e-4 s. There the bound is on
     the rise within any 1 s (``WINDOW``; a source gains steadily, bookkeeping errors of
     either sign do not add up in a window): ``RUNAWAY_TOL`` = 0.05 m g l (2.3e-3 J). It
     catches an instability or an energy source (test_energy_book_sees_an_energy_source),
     not a small gain.

   A plant that leaves its valid range stops with a :class:`PlantError` naming the effect
   (``TILT_LIMIT``: strong ``plant.twist_coupling`` with a weakly damped wobble or twist can
   pump the yo-yo over; it is said, not silently simulated): such a seed passes if the message
   names the effect, and its energy is checked up to the stop. A MuJoCo warning always fails.

2. **The edges of every plant.* range**: each numeric key at its lowest and highest allowed
   value (or, with no upper bound, 1e6 x its default) either runs 1 s cleanly or stops with a
   :class:`~yoyo.twin.mujoco_plant.PlantError` whose message names the effect and its keys.

The default suite runs the full 20 seeds x 10 s, hand clamped and under forces (about 30 s on
a quiet 2-core machine, stepping one timestep per call); ``YOYO_PLANT_SECONDS=1.5`` shortens
every seed for quick local runs.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections import deque

import numpy as np
import pytest

from yoyo.config import ConfigError, PlantConfig, load_config
from yoyo.twin.base import PlantError
from yoyo.twin.mujoco_plant import MujocoPlant

SEEDS = range(20)
SECONDS = float(os.environ.get("YOYO_PLANT_SECONDS", "10"))
#: amplitude of the random, instantaneous hand-force steps [N]. The controller's own commands
#: are smooth: a 60 s closed loop of a slow, lossy yo-yo against its 10 N bound
#: (control.max_force) commanded at most 8.0 N and changed by at most 0.26 N per 1 ms tick, so
#: steps of 5 N within a tick are harsher than anything the loop does. At 10 N steps the hand
#: contact gains energy (test_hand_contact_under_10_N_steps_gains_no_energy, a known defect).
JERK_FORCE = 5.0

_Y = load_config().yoyo
#: the yo-yo's potential energy over the string length, m g l [J] (0.048 J)
MGL = _Y.m * _Y.g * _Y.l
#: energy the plant may appear to gain with no input [J] (module doc)
ENERGY_TOL = 1e-4 * MGL
#: bound on the residual's rise within any WINDOW s under random hand forces [J] (module doc)
RUNAWAY_TOL = 0.05 * MGL
WINDOW = 1.0

DEFAULTS = dataclasses.asdict(load_config().plant)


def random_plant_overrides(rng: np.random.Generator) -> list[str]:
    """Random valid values of every plant.* effect (0.1x..10x the default, or off)."""
    out = []
    for key in ("string_stiffness", "string_damping", "twist_stiffness", "twist_damping",
                "wobble_stiffness", "wobble_damping", "coulomb_friction"):
        v = DEFAULTS[key] * 10 ** rng.uniform(-1, 1)
        out.append(f"plant.{key}={0.0 if rng.random() < 0.15 else v!r}")
    out += [f"plant.twist_coupling={rng.uniform(0, 1)!r}",
            f"plant.transverse_inertia={rng.uniform(0.5, 2.0)!r}",
            f"plant.mass_offset={rng.uniform(0, 2e-3)!r}",
            f"plant.initial_tilt={rng.uniform(-0.2, 0.2)!r}",
            f"plant.swing={rng.choice(['held', 'planar', 'spatial'])}",
            f"plant.hand_contact={'true' if rng.random() < 0.7 else 'false'}",
            f"plant.preset={'full' if rng.random() < 0.8 else 'analytic-equivalent'}",
            "plant.switch=energy"]        # the energy-conserving switch (module doc)
    ts = float(rng.choice([1.25e-4, 2.5e-4, 5e-4]))
    tc = max(2 * ts, DEFAULTS["equality_timeconst"])
    out += [f"plant.timestep={ts!r}", f"plant.equality_timeconst={tc!r}"]
    return out


class EnergyBook:
    """The residual D(t) of the energy balance (module doc), one timestep at a time."""

    def __init__(self, plant: MujocoPlant):
        self.p = plant
        m, d = plant.model, plant.data
        self.hand = plant.enabled.hand_free
        if self.hand:
            self.v_hand = int(m.jnt_dofadr[m.joint("hand_y").id])
            self.q_hand = int(m.jnt_qposadr[m.joint("hand_y").id])
        self.twist = None
        if plant.enabled.twist:
            j = m.joint("twist").id
            self.twist = (int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]))
        self.k = plant.cfg.plant.string_stiffness if plant.enabled.elastic else 0.0
        self.work = 0.0
        self.start = self.stored()
        self.lowest = 0.0
        self.max_rise = 0.0
        self.max_window_rise = 0.0
        self._window: deque = deque()
        self.kd = plant.cfg.hand.kd
        self._q = (d.qpos[self.q_hand] if self.hand else 0.0, d.qpos[self.twist[0]] if self.twist else 0.0)
        self._v = d.qvel[self.v_hand] if self.hand else 0.0

    def stored(self) -> float:
        s = max(self.p.stretch(), 0.0)
        return self.p.energy() + 0.5 * self.k * s * s

    def after_step(self) -> float:
        d = self.p.data
        y1 = 0.0
        if self.hand:
            y1, v1 = d.qpos[self.q_hand], d.qvel[self.v_hand]
            # the servo's damping acts implicitly (at the step's end velocity): the force it
            # applied over the step is the one at the start plus -kd (v1 - v0)
            force = d.qfrc_actuator[self.v_hand] - self.kd * (v1 - self._v)
            self.work += force * (y1 - self._q[0])
            self._v = v1
        tw1 = 0.0
        if self.twist:
            tw1 = d.qpos[self.twist[0]]
            self.work += d.qfrc_applied[self.twist[1]] * (tw1 - self._q[1])
        self._q = (y1, tw1)
        resid = self.stored() - self.start - self.work
        self.lowest = min(self.lowest, resid)
        self.max_rise = max(self.max_rise, resid - self.lowest)
        # the rise within the last WINDOW seconds (a monotonic deque of the window's minimum)
        t, w = self.p.time, self._window
        while w and w[-1][1] >= resid:
            w.pop()
        w.append((t, resid))
        while w[0][0] < t - WINDOW:
            w.popleft()
        self.max_window_rise = max(self.max_window_rise, resid - w[0][1])
        return resid


def run_random_plant(seed: int, seconds: float, hand_mode: str = "force", jerk: float = JERK_FORCE) -> dict:
    rng = np.random.default_rng(seed)
    overrides = random_plant_overrides(rng)
    cfg = load_config(overrides=overrides + [f"run.seed={seed}"])
    plant = MujocoPlant(cfg, hand_mode=hand_mode)
    book = EnergyBook(plant)
    n = int(round(seconds / plant.timestep))
    t_next, force = 0.0, 0.0
    stopped = None
    for _ in range(n):
        if hand_mode == "force" and plant.time >= t_next:
            force = rng.uniform(-jerk, jerk)
            t_next = plant.time + rng.uniform(0.02, 0.3)
            plant.set_hand_force(force)
        try:
            plant.step(1)              # raises PlantError on any MuJoCo warning counter
        except PlantError as exc:
            assert "MuJoCo warning" not in str(exc), (seed, str(exc))
            assert "out of its stable range" in str(exc) and "plant." in str(exc), str(exc)
            stopped = str(exc)
            break
        d = plant.data
        assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)), (seed, plant.time)
        assert not d.warning.number.any()
        book.after_step()
    return {"overrides": overrides, "max_rise": book.max_rise, "work": book.work,
            "max_window_rise": book.max_window_rise, "stopped": stopped, "t_end": plant.time,
            "bottoms": len(plant.events.bottoms), "dissipated": -book.lowest}


@pytest.mark.parametrize("seed", SEEDS)
def test_random_plant_without_input(seed):
    res = run_random_plant(seed, SECONDS, hand_mode="fixed")
    assert res["bottoms"] >= 1 and res["max_rise"] <= ENERGY_TOL, res


@pytest.mark.parametrize("seed", SEEDS)
def test_random_plant_under_random_hand_forces(seed):
    res = run_random_plant(seed, SECONDS)
    assert res["max_window_rise"] <= RUNAWAY_TOL, res


@pytest.mark.xfail(strict=True, reason="known defect: under instantaneous 10 N hand steps the hand "
                   "contact gains energy, not the energy book's first-order error (the figures: "
                   "docs/limits.md, 'The hand contact under instantaneous force steps')")
def test_hand_contact_under_10_N_steps_gains_no_energy():
    res = run_random_plant(0, SECONDS, jerk=10.0)
    assert res["max_window_rise"] <= RUNAWAY_TOL, res


def test_energy_book_sees_an_energy_source():
    """The criteria can fail: a spin 'friction' of the wrong sign (+e R θ̇, a motor) feeds
    energy in, with the hand clamped and with the hand held by its servo."""
    for mode, tol in (("fixed", ENERGY_TOL), ("force", RUNAWAY_TOL)):
        cfg = load_config()
        plant = MujocoPlant(cfg, hand_mode=mode)
        fr = plant.model.actuator("spin_friction").id
        plant.model.actuator_gainprm[fr, 2] = +cfg.yoyo.e * 10
        book = EnergyBook(plant)
        for _ in range(int(1.5 / plant.timestep)):
            plant.step(1)
            book.after_step()
        assert (book.max_rise if mode == "fixed" else book.max_window_rise) > tol, mode


# -- the edges of every plant.* range ---------------------------------------------------------

def _edges():
    out = []
    for f in dataclasses.fields(PlantConfig):
        spec = f.metadata["check"].spec
        if spec["kind"] != "number":
            continue
        lo, hi = spec["lo"], spec["hi"]
        lo_v = lo if not spec["lo_open"] else lo * (1 + 1e-9) + 1e-12
        hi_v = hi if hi is not None else 1e6 * max(f.default, 1e-6)
        out += [(f.name, lo_v), (f.name, hi_v)]
    return out


EDGES = _edges()


def _edge_config(key: str, value: float):
    over = [f"plant.{key}={value!r}"]
    if key == "timestep":
        # the rules that go with a timestep: a control period of whole steps, slower sensor,
        # equalities no stiffer than MuJoCo's 2 timesteps
        rate = 1.0 / value if value >= 1e-3 else 1000.0
        over += [f"run.control_rate={rate!r}", f"sensor.rate={min(rate, 1000.0)!r}",
                 f"plant.equality_timeconst={max(2 * value, 5e-4)!r}"]
    if key == "equality_timeconst" and value < 2 * DEFAULTS["timestep"]:
        over += [f"plant.timestep={value / 2!r}"]          # (1 ms is still whole steps)
    return load_config(overrides=over)


@pytest.mark.parametrize("key, value", EDGES, ids=[f"{k}={v:g}" for k, v in EDGES])
def test_plant_range_edges_run_or_name_the_effect(key, value):
    try:
        cfg = _edge_config(key, value)
    except ConfigError as exc:               # an edge the cross-key rules refuse: says so
        assert "plant." in str(exc) and "\n" not in str(exc)
        return
    seconds = 1.0 if cfg.plant.timestep >= 1e-4 else 0.02
    try:
        plant = MujocoPlant(cfg, hand_mode="force")
        for _ in range(int(round(seconds / plant.timestep))):
            plant.step(1)
            assert np.all(np.isfinite(plant.data.qpos)), (key, value, plant.time)
    except PlantError as exc:
        msg = str(exc)
        assert "out of its stable range" in msg and "plant." in msg, msg
        return
    assert math.isfinite(plant.energy())


def test_instability_names_the_effect_and_the_timestep():
    """A plant that diverges stops with a PlantError naming the effect and plant.timestep.
    10 ms is 40x the default step: the full plant with the hand clamped diverges in its first
    bounce (the wobble grows past TILT_LIMIT before MuJoCo's acceleration check trips; at 5 ms
    the damped wobble of docs/wobble.md lasts past 3 s)."""
    ts = 0.01
    cfg = load_config(overrides=[f"plant.timestep={ts}", f"plant.equality_timeconst={2 * ts}",
                                 f"run.control_rate={1 / ts}", f"sensor.rate={1 / ts}"])
    plant = MujocoPlant(cfg, hand_mode="fixed")
    with pytest.raises(PlantError, match=r"out of its stable range .* change .*plant\..*"
                                         r"plant\.timestep = 0\.01 s") as info:
        for _ in range(int(3.0 / ts)):
            plant.step(1)
    assert "\n" not in str(info.value)
