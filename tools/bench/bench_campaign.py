"""``yoyo bench`` key ``campaign_parallel_efficiency``: how well a campaign uses a second core.

The same scenarios (the bench config, :data:`N_SCENARIOS` seeds, :data:`DURATION` s each) run
as a campaign with one pool worker and with two, each into a fresh directory, through
:func:`~yoyo.tools.campaign.engine.run_campaign` (worker start-up, numba cache loads and the
per-row database commits included; the fork server, started once per campaign process, is
started before either and reported as its own cost).
``campaign_parallel_efficiency`` = throughput with 2 workers / (2 x throughput with 1 worker);
1 means the second worker doubles the throughput. On a machine with other load the 2-worker run
suffers more, so the figure is a lower bound.

``campaign_vs_bare_mj_step``: the campaign's own throughput (simulated s per wall s per core,
2 workers, from its output; the drop self-calibration of each scenario included, as the
default config runs it) over the real-time factor of a bare Python loop of ``mj_step`` on the
same compiled model, timed in the same minutes (before and after the campaigns, the better).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from yoyo.config import Config

__all__ = ["bench_campaign"]

#: Simulated time per scenario [s] and scenarios per campaign: 16 x 30 s, so that the pool's
#: start (workers, imports, numba cache loads) is under 5 % of the 2-worker campaign (issue 20;
#: with 8 it was 5-8 %); ``campaign_pool_overhead`` reports its share.
DURATION = 30.0
N_SCENARIOS = 16
#: Simulated time of the bare mj_step loop [s].
BARE_DURATION = 5.0


def bare_real_time_factor(cfg: Config) -> float:
    """Simulated s per wall s of ``mj_step`` in a Python loop on the plant's compiled model."""
    import time

    import mujoco

    from yoyo.control.loop import make_plant

    plant = make_plant(cfg.with_overrides({"observer.calibration": "none"}), "mujoco")
    m, d = plant.model, plant.data
    n = int(round(BARE_DURATION / m.opt.timestep))
    plant.reset(theta_dot=cfg.run.throw_speed)
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return n * m.opt.timestep / (time.perf_counter() - t0)


def _first_failure(directory: Path) -> str:
    """The reason stored for the first failed scenario of a campaign directory ('' if none)."""
    from yoyo.tools.campaign.store import Store

    with Store.open(directory) as store:
        rows = store.rows("WHERE status = 'failed'")
    return rows[0]["reason"] if rows else ""


def _pool_overhead(directory: Path, wall: float, workers: int) -> float:
    """The share of a campaign's worker time not spent in its scenarios (the pool's start, the
    rows' commits, idle workers at the end): 1 - sum of the scenarios' wall times / (workers x
    the campaign's wall time)."""
    from yoyo.tools.campaign.store import Store

    with Store.open(directory) as store:
        busy = sum(r["wall_time"] or 0.0 for r in store.rows())
    return 1.0 - busy / (workers * wall)


def bench_campaign(cfg: Config, repeat: int = 3) -> dict:
    """The ``campaign_parallel_efficiency`` ratio (best of ``min(repeat, 2)`` interleaved passes)."""
    import os

    from yoyo.tools.campaign.engine import RunOptions, run_campaign, start_forkserver
    from yoyo.tools.campaign.spec import CampaignSpec

    if (os.cpu_count() or 1) < 2:
        return {"skipped": {"campaign_parallel_efficiency": "needs at least 2 cores"}}
    spec = CampaignSpec(name="bench", source="<bench>", duration=DURATION, seed=0,
                        seeds=N_SCENARIOS)
    load_before = os.getloadavg()[0]
    t_fork = start_forkserver()
    rtf = bare_real_time_factor(cfg)
    best = {1: float("inf"), 2: float("inf")}
    per_core, overhead = {}, {}
    with tempfile.TemporaryDirectory(prefix="yoyo-bench-campaign-") as tmp:
        for r in range(max(1, min(repeat, 2))):
            for workers in (1, 2):
                res = run_campaign(spec, cfg, Path(tmp) / f"w{workers}-{r}",
                                   RunOptions(workers=workers, progress=False))
                if res["ran"] != N_SCENARIOS or res["counts"]["failed"]:
                    return {"skipped": {"campaign_parallel_efficiency":
                                        f"the bench campaign did not complete: {res['counts']}; "
                                        f"first failure: {_first_failure(Path(tmp) / f'w{workers}-{r}')}"}}
                if res["wall_s"] < best[workers]:
                    best[workers] = res["wall_s"]
                    per_core[workers] = res["sim_s_per_wall_s_per_core"]
                    overhead[workers] = _pool_overhead(Path(tmp) / f"w{workers}-{r}", res["wall_s"], workers)
    eff = best[1] / (2.0 * best[2])
    rtf = max(rtf, bare_real_time_factor(cfg))
    return {"ratios": {"campaign_parallel_efficiency": eff,
                       "campaign_vs_bare_mj_step": per_core[2] / rtf},
            "costs": {"campaign_forkserver_start": t_fork,
                      "campaign_1_worker": best[1], "campaign_2_workers": best[2]},
            "details": {"campaign_parallel_efficiency": {
                "scenarios": N_SCENARIOS, "duration_s": DURATION,
                "sim_s_per_wall_s_per_core_1_worker": per_core[1],
                "sim_s_per_wall_s_per_core_2_workers": per_core[2],
                "bare_mj_step_real_time_factor": rtf,
                "campaign_pool_overhead_1_worker": overhead[1],
                "campaign_pool_overhead_2_workers": overhead[2],
                "load_average_1min_before_after": [load_before, os.getloadavg()[0]],
                "note": "a load average above ~0.5 on 2 cores means other processes took CPU "
                        "from the 2-worker run: the ratio is then a lower bound"}}}
