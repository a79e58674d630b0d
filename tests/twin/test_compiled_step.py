"""The plant's compiled stepping loop (:mod:`yoyo.twin.compiled_step`) against its Python twin.

Both advance the same MjData with the same C ``mj_step`` and the same Python event logic, so the
test is equality, not a tolerance: every position, velocity, reading and recorded event of a run
through bottoms, phase switches and apexes is the same float.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.twin import compiled_step
from yoyo.twin.base import PlantError
from yoyo.twin.mujoco_plant import MujocoPlant

pytestmark = pytest.mark.skipif(not compiled_step.AVAILABLE, reason="libmujoco not found")


def _run(cfg, compiled: bool, ticks: int = 3000, string_at: int | None = None):
    plant = MujocoPlant(cfg)
    plant.reset()
    step = plant.step if compiled else plant.step_python
    readings = []
    for i in range(ticks):
        plant.set_hand_force(0.5 * math.sin(0.01 * i))       # the hand moves in force mode
        if i == string_at:
            plant.set_string_length(cfg.yoyo.l + 0.01)        # applied at the next apex
        step(4)
        readings.append(tuple(plant.read()))
    d = plant.data
    return d.qpos.copy(), d.qvel.copy(), readings, plant.events.bottoms, plant.events.apexes, \
        plant.events.switches, plant.params()["l"]


@pytest.mark.parametrize("overrides", [
    {},                                                     # the full plant: twist, wobble, swing
    {"hand.mode": "force"},                                 # the hand on its servo
    {"plant.preset": "analytic-equivalent"},
    {"yoyo.m": 0.07, "yoyo.J": 4e-5, "plant.switch": "energy"},   # a heavy yo-yo, energy switch
])
def test_the_compiled_loop_is_the_python_loop_bit_for_bit(overrides):
    cfg = load_config(None).with_overrides(overrides)
    a = _run(cfg, True, string_at=900)
    b = _run(cfg, False, string_at=900)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert a[2] == b[2]
    assert a[3] == b[3] and a[4] == b[4] and a[5] == b[5]
    assert len(a[3]) >= 3 and len(a[4]) >= 3             # the run went through bottoms and apexes
    assert a[6] == b[6] == pytest.approx(cfg.yoyo.l + 0.01)   # and a string length change


def test_steps_clear_of_events_is_one_source_for_both():
    from numba import njit

    clear = njit(compiled_step.steps_clear_of_events)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        th0, thd0 = rng.uniform(-5, 60), rng.uniform(-80, 80)
        args = (th0, thd0, 20.0, 21.5, 23.1, int(rng.integers(1, 9)), 2.5e-4, 0.01)
        assert clear(*args) == compiled_step.steps_clear_of_events(*args)


def test_a_warning_raises_from_the_compiled_loop():
    p = MujocoPlant(load_config(None))
    p.data.qvel[0] = np.nan
    with pytest.raises(PlantError, match="mjWARN_BADQ"):
        p.step(4)


def test_a_tilt_over_raises_from_the_compiled_loop():
    p = MujocoPlant(load_config(None))
    q_tilt = int(p.model.joint("tilt").qposadr[0])
    p.data.qpos[q_tilt] = 0.6                                 # beyond TILT_LIMIT = 0.5
    with pytest.raises(PlantError, match="tilt"):
        p.step(4)


def test_a_new_process_loads_the_kernel_from_the_cache():
    """The kernel is compiled once, not by every process: a second fresh process steps the plant
    with the kernel loaded from numba's cache (a hit, no miss). (As a closure, its cache key held
    a dispatcher's pickle, which differs per process: each process compiled it again, ~3 s, and
    wrote one more cache file.)"""
    import subprocess
    import sys

    code = ("from yoyo.config import load_config\n"
            "from yoyo.twin import compiled_step\n"
            "from yoyo.twin.mujoco_plant import MujocoPlant\n"
            "p = MujocoPlant(load_config(None)); p.reset(); p.step(4)\n"
            "s = compiled_step.step_batches.stats\n"
            "print(sum(s.cache_hits.values()), sum(s.cache_misses.values()))\n")
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
            for _ in range(2)]
    hits, misses = map(int, runs[1].stdout.split())
    assert (hits, misses) == (1, 0), runs[1].stdout + runs[1].stderr
