"""Plant speed, measured side by side in one process (DESIGN §7): ``bench_plant(cfg)``.

``twin_vs_bare_mj_step`` is the speed of the twin's closed-loop-shaped loop (``MujocoPlant.step`` at
the 1 kHz control tick, phase switching, event recording and one sensor read per tick) relative
to a bare Python loop of ``mujoco.mj_step(m, d)`` on the same compiled model for the same
simulated time (bare_time / twin_time; 1 means no overhead). The bare loop does not switch
phases, so it is run on a copy of the twin's data from the same state (``mj_copyData``: positions,
velocities, constraints and controls; its physics goes wrong after the first boundary, which
does not change its cost).
"""

from __future__ import annotations

import mujoco

from yoyo.config import Config
from yoyo.tools.bench.registry import best_interleaved
from yoyo.twin.mujoco_plant import MujocoPlant

__all__ = ["bench_plant"]


def bench_plant(cfg: Config, repeat: int = 3, duration: float = 5.0) -> dict:
    """Ratios and costs of the plant loop; sim seconds per wall second in both presets.

    Best of ``max(repeat, 5)`` over 5 s each (2 s and best of 3 scattered by +-5% here)."""
    repeat = max(repeat, 5)
    out_sps = {}
    ratios, costs = {}, {}
    for preset in ("full", "analytic-equivalent"):
        c = cfg.with_overrides({"plant.preset": preset})
        plant = MujocoPlant(c, "fixed")
        n_tick = max(1, int(round(1e-3 / plant.timestep)))
        n_ticks = int(round(duration / (n_tick * plant.timestep)))

        def twin_loop(plant=plant, n_tick=n_tick, n_ticks=n_ticks):
            plant.reset()
            for _ in range(n_ticks):
                plant.step(n_tick)
                plant.read()

        m = plant.model
        d = mujoco.MjData(m)

        def bare_loop(m=m, d=d, n=n_tick * n_ticks, plant=plant):
            plant.reset()
            # the whole state, controls included: with the spin friction's control (its lever
            # arm) left at 0 the same steps cost ~8% less (measured), not the same solver work
            mujoco.mj_copyData(d, m, plant.data)
            step = mujoco.mj_step
            for _ in range(n):
                step(m, d)

        t_twin, t_bare = best_interleaved(twin_loop, bare_loop, repeat)
        out_sps[preset] = duration / t_twin
        if preset == "full":
            ratios["twin_vs_bare_mj_step"] = t_bare / t_twin
            costs["plant_step_full"] = t_twin / (n_tick * n_ticks)
            costs["bare_mj_step_full"] = t_bare / (n_tick * n_ticks)
        else:
            ratios["twin_vs_bare_mj_step_analytic_equivalent"] = t_bare / t_twin
            costs["plant_step_analytic_equivalent"] = t_twin / (n_tick * n_ticks)
            costs["bare_mj_step_analytic_equivalent"] = t_bare / (n_tick * n_ticks)
    return {"ratios": ratios, "costs": costs, "sim_seconds_per_second": out_sps}
