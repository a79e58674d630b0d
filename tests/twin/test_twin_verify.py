"""verify-model (paper Fig. 7) and the plant bench: contracts, not wall time."""

from yoyo.config import load_config
from yoyo.tools.bench.bench_plant import bench_plant
from yoyo.tools.cli.cmd_verify import verify


def test_thick_model_matches_equivalent_plant_past_does_not():
    cfg = load_config(None, ["plant.preset=analytic-equivalent"])
    res = verify(cfg, 3.0)
    # thick: the same physics (bottom times agree to ~1 ms, acceptance) -> sub-mm heights;
    # past: a 13 % smaller lever arm at the start -> its bounces drift by tens of ms
    assert res["rms"]["thick"] < 1e-3
    assert res["rms"]["past"] > 10 * res["rms"]["thick"]


def test_bench_plant_keys():
    r = bench_plant(load_config(), repeat=1, duration=0.05)
    assert r["ratios"]["twin_vs_bare_mj_step"] > 0.0
    assert set(r["sim_seconds_per_second"]) == {"full", "analytic-equivalent"}
