"""``yoyo campaign``: spec validation, scenario ids, metrics, failures, status/export/report/replay.

The engines (1 vs 2 workers vs Ray) are compared in ``test_campaign_engines.py`` and the
SIGKILL resume in ``test_campaign_resume.py``. Scenarios are a few seconds of simulated time.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
import sys
import textwrap
from importlib import import_module
from pathlib import Path

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.tools.campaign.engine import RunOptions, execute, open_campaign, run_campaign
from yoyo.tools.campaign.metrics import METRIC_COLUMNS, scenario_metrics
from yoyo.tools.campaign.spec import (
    CODE_PACKAGES,
    SpecError,
    base_config,
    code_digest,
    code_files,
    flatten,
    load_spec,
    plan,
    scenario_config,
)
from yoyo.tools.campaign.store import Store
from yoyo.tools.cli.main import main

METRICS = [c for c, _, _ in METRIC_COLUMNS]

# 5 s: five bottoms, so two θ̇ errors after the 3rd; a 5 N detector threshold detects no
# bottom at all (the pulses are ~1 N), so that half of the scenarios are lost at 3 s
# (run.max_blind: the robot accepted no bottom for that long). No self-calibration: the campaign
# machinery is under test, and the drop would add ~3 s of wall time to each scenario
SPEC = """\
name: tiny
duration: 5
seed: 11
seeds: 1
samples: 3
base: {run.max_blind: 3.0, observer.calibration: none}
factors:
  model.params.J: {relative: 0.3}
  sensor.noise: {loguniform: [0.002, 0.02]}
  detector.threshold: {values: [0.1, 5.0]}
"""


def _write(tmp_path, text, name="spec.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


# ----------------------------------------------------------------------------------------------
# Spec validation


@pytest.mark.parametrize("body, match", [
    ("duration: 3\nbogus: 1\n", "bogus: unknown key, allowed name, description, duration"),
    ("seed: 0\n", "duration: missing"),
    ("duration: -1\n", "duration: -1 is out of range, allowed (0, 100000]"),
    ("duration: 3\nseeds: 0\n", "seeds: 0 is out of range, allowed >= 1"),
    ("duration: 3\nseed: 1.5\n", "seed: expected an integer, got 1.5"),
    ("duration: 3\nplant: real\n", "plant: 'real' is not allowed, choose one of mujoco, analytic"),
    ("duration: 3\nfactors: {yoyo.J: {relativ: 0.2}}\nsamples: 2\n",
     "factors.yoyo.J: unknown kind 'relativ', allowed relative, uniform, normal, loguniform, values"),
    ("duration: 3\nfactors: {yoyo.J: {relative: 1.5}}\nsamples: 2\n",
     "factors.yoyo.J.relative: 1.5 is out of range, allowed (0, 1)"),
    ("duration: 3\nfactors: {yoyo.J: {uniform: [2, 1]}}\nsamples: 2\n",
     "factors.yoyo.J.uniform: expected [low, high] with low < high"),
    ("duration: 3\nfactors: {yoyo.J: {loguniform: [0, 1]}}\nsamples: 2\n",
     "factors.yoyo.J.loguniform: expected 0 < low < high"),
    ("duration: 3\nfactors: {yoyo.J: {normal: [1, 0]}}\nsamples: 2\n",
     "factors.yoyo.J.normal: expected [mean, standard deviation > 0]"),
    ("duration: 3\nfactors: {sensor.noise: {values: []}}\n",
     "factors.sensor.noise.values: expected a non-empty list of values"),
    ("duration: 3\nfactors: {sensor.noise: {values: [0.1, 0.1]}}\n", "0.1 is listed twice"),
    ("duration: 3\nfactors: {yoyo.J: {relative: 0.2}}\n", "samples: missing"),
    ("duration: 3\nsamples: 4\n", "samples: given but no factor is sampled"),
    ("duration: 3\nfactors: {run.seed: {values: [1, 2]}}\n", "the seed is not a factor"),
    ("duration: 3\nfactors: {J: {values: [1, 2]}}\n", "a factor is named by a dotted config key"),
    ("duration: 3\nbase: {run.seed: 4}\n", "base.run.seed: the seed derives from `seed`"),
    ("duration: [3\n", "not valid YAML at line"),
])
def test_spec_errors_are_one_line_and_name_the_key(tmp_path, body, match):
    path = _write(tmp_path, body)
    with pytest.raises(SpecError) as exc:
        load_spec(path)
    msg = str(exc.value)
    assert match in msg and "\n" not in msg and msg.startswith(str(path))


@pytest.mark.parametrize("factors, match", [
    # keys and values checked against the config itself when the campaign is planned
    ("faultz.x: {values: [1]}", "factors.faultz.x: value 1: faultz.x: unknown section 'faultz'"),
    ("sensor.nois: {values: [0.1]}", "sensor.nois: unknown key, allowed rate, noise"),
    ("sensor.noise: {uniform: [-0.5, 0.1]}", "factors.sensor.noise: draw -0."),
    ("sensor.noise: {uniform: [-0.5, 0.1]}", "of uniform [-0.5, 0.1]: sensor.noise: -0."),
    ("sensor.noise: {uniform: [-0.5, 0.1]}", "is out of range, allowed [0, inf]"),
    ("yoyo.l_w: {values: [0.001, 0.03]}", "yoyo.l_w: 0.03 m must be smaller than the axle diameter"),
    ("detector.median: {values: [true, maybe]}", "detector.median: expected true or false, got 'maybe'"),
])
def test_factor_keys_and_values_are_checked_against_the_config(tmp_path, factors, match):
    sampled = "samples: 3\n" if "uniform" in factors else ""
    spec = load_spec(_write(tmp_path, f"duration: 3\n{sampled}factors:\n  {factors}\n"))
    with pytest.raises(SpecError) as exc:
        plan(spec, base_config(spec))
    msg = str(exc.value)
    assert match in msg and "\n" not in msg


def test_bad_spec_on_the_command_line_is_exit_2_and_writes_nothing(tmp_path, capsys):
    spec = _write(tmp_path, "duration: 3\nfactors: {yoyo.J: {relative: 2}}\nsamples: 2\n")
    out = tmp_path / "out"
    assert main(["campaign", "run", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("yoyo: error: ") and "relative: 2 is out of range" in err and "\n" not in err
    assert not out.exists()
    assert main(["campaign", "run", "no-such-spec", "--out", str(out)]) == 2
    shipped = sorted(p.stem for p in (Path(import_module("yoyo.configs").__file__).parent / "campaigns")
                     .glob("*.yaml"))
    assert {"mismatch", "new-yoyo", "sensor-faults", "sensor-path", "smoke"} <= set(shipped)
    assert f"no such shipped spec, choose one of {', '.join(shipped)}" in capsys.readouterr().err
    assert main(["campaign", "status", str(tmp_path)]) == 2
    assert "not a campaign directory" in capsys.readouterr().err
    assert main(["campaign", "status", str(tmp_path), "--set", "yoyo.J=1"]) == 2
    assert "apply to `yoyo campaign run` only" in capsys.readouterr().err


# ----------------------------------------------------------------------------------------------
# Plans, seeds and ids


def test_mismatch_spec_is_a_latin_hypercube_within_20_percent():
    """The belief only: 200 draws of model.params, each with and without the drop calibration."""
    spec = load_spec("mismatch")
    base = base_config(spec)
    scenarios, _ = plan(spec, base)
    assert len(scenarios) == 400 and spec.duration == 60
    assert [(f.key, f.args) for f in spec.grid] == [("observer.calibration", ("none", "drop"))]
    true = {f.key: getattr(base.yoyo, f.key.split(".")[-1]) for f in spec.sampled}
    assert sorted(true) == sorted(f"model.params.{k}" for k in ("J", "r", "l_w", "e", "m"))
    for key, v0 in true.items():
        rel = np.array([s.overrides[key] / v0 - 1 for s in scenarios if s.grid == 0])
        assert np.all(np.abs(rel) < 0.2)
        # Latin hypercube: each of the 200 equal strata of [-20 %, +20 %] holds exactly one draw
        strata = np.floor((rel + 0.2) / 0.4 * 200).astype(int)
        assert sorted(strata) == list(range(200))


def test_scenarios_cross_draws_grid_and_seeds(tmp_path):
    text = SPEC.replace("seeds: 1", "seeds: 2") + "  detector.median: {values: [true, false]}\n"
    spec = load_spec(_write(tmp_path, text))
    scenarios, base = plan(spec, base_config(spec))
    assert len(scenarios) == 3 * (2 * 2) * 2            # draws x grid points x seeds
    assert len({s.id for s in scenarios}) == len(scenarios)
    assert len({(s.draw, s.grid, s.rep) for s in scenarios}) == len(scenarios)
    # common random numbers: one seed per repetition, the same for every draw and grid point
    assert len({s.seed for s in scenarios}) == 2
    for s in scenarios:
        assert {x.seed for x in scenarios if x.rep == s.rep} == {s.seed}
    cfg = scenario_config(base, scenarios[3].overrides, scenarios[3].seed)
    assert cfg.run.seed == scenarios[3].seed
    assert cfg.model_params.J == scenarios[3].overrides["model.params.J"]
    assert cfg.detector.median is scenarios[3].overrides["detector.median"]


def test_flatten_round_trips_the_config():
    cfg = load_config(None, ["model.params.J=7e-5", "observer.poles=[0.3, 0.5]", "sensor.seed=3"])
    assert load_config(None).with_overrides(flatten(cfg)) == cfg


def _ids(text, tmp_path, name):
    spec = load_spec(_write(tmp_path, text, name))
    return [s.id for s in plan(spec, base_config(spec))[0]]


def test_scenario_ids_are_stable(tmp_path):
    ids = _ids(SPEC, tmp_path, "a.yaml")
    # factor order and number spelling do not matter; the root seed and the duration do
    reordered = (SPEC.replace("  model.params.J: {relative: 0.3}\n", "")
                 + "  model.params.J: {relative: 3e-1}\n")
    assert _ids(reordered, tmp_path, "b.yaml") == ids
    assert not set(_ids(SPEC.replace("seed: 11", "seed: 12"), tmp_path, "c.yaml")) & set(ids)
    assert not set(_ids(SPEC.replace("duration: 5", "duration: 5.5"), tmp_path, "d.yaml")) & set(ids)
    # a base override that sets a key to its default changes no config, so no id
    assert _ids(SPEC.replace("none}", "none, sensor.rate: 1000.0}"), tmp_path, "e.yaml") == ids
    # another process, another hash seed: the same ids
    code = (f"from yoyo.tools.campaign.spec import load_spec, plan, base_config\n"
            f"s = load_spec({str(tmp_path / 'a.yaml')!r})\n"
            f"print(' '.join(x.id for x in plan(s, base_config(s))[0]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={"PYTHONHASHSEED": "123", "PATH": "/usr/bin:/bin"}, timeout=120)
    assert out.stdout.split() == ids


def _package_roots() -> dict[str, Path]:
    return {pkg: Path(import_module(pkg).__file__).parent for pkg in CODE_PACKAGES}


def test_code_version_hashes_every_source_file():
    """Every .py of the product, the shipped configs and the MuJoCo model, at any depth."""
    names = {name for name, _ in code_files(_package_roots())}
    repo = Path(__file__).resolve().parents[2]
    folders = {"yoyo": "yoyo", "yoyo.models": "models", "yoyo.observer": "observer", "yoyo.twin": "twin",
               "yoyo.control": "control", "yoyo.tools": "tools"}
    expected = {f"{pkg}/{f.relative_to(repo / folder).as_posix()}"
                for pkg, folder in folders.items() for f in (repo / folder).rglob("*")
                if f.suffix in (".py", ".yaml", ".xml") and "__pycache__" not in f.parts}
    assert names == expected
    assert {"yoyo.models/yoyo.xml", "yoyo/configs/table2.yaml", "yoyo.tools/campaign/metrics.py",
            "yoyo.observer/ilo/luenberger.py"} <= names


@pytest.fixture
def tree(tmp_path):
    """A copy of the product's source folders (an installed, nested layout: yoyo/observer, ...)."""
    roots = {}
    for pkg, folder in _package_roots().items():
        dest = tmp_path / "yoyo" / pkg.removeprefix("yoyo").strip(".").replace(".", "/")
        shutil.copytree(folder, dest, dirs_exist_ok=True,
                        ignore=lambda d, names: [n for n in names if n == "__pycache__"])
        roots[pkg] = dest
    return roots


def test_code_digest_sees_a_module_move_into_a_subfolder(tree):
    before = code_digest(tree)
    assert code_digest(_package_roots()) == before        # the nested copy: the same names
    energy = tree["yoyo.control"] / "energy.py"
    (tree["yoyo.control"] / "laws").mkdir()
    moved = tree["yoyo.control"] / "laws" / "energy.py"
    energy.rename(moved)
    after_move = code_digest(tree)
    assert after_move != before
    with open(moved, "a") as fh:                        # the moved module still counts
        fh.write("\n")
    assert code_digest(tree) != after_move
    moved.write_bytes(moved.read_bytes()[:-1])
    moved.rename(energy)
    assert code_digest(tree) == before
    with open(tree["yoyo.observer"] / "ilo" / "luenberger.py", "a") as fh:     # an edit deep down
        fh.write("\n")
    assert code_digest(tree) != before


def test_code_digest_ignores_caches(tree):
    before = code_digest(tree)
    cache = tree["yoyo.observer"] / "analytic" / "__pycache__"
    cache.mkdir(exist_ok=True)
    (cache / "compiled.cpython-311.pyc").write_bytes(b"\0pyc")
    (cache / "compiled.kernel-12.py311.nbi").write_bytes(b"\0nbi")
    (cache / "compiled.kernel-12.py311.1.nbc").write_bytes(b"\0nbc")
    (tree["yoyo.control"] / "notes.txt").write_text("not source")
    assert code_digest(tree) == before


# ----------------------------------------------------------------------------------------------
# Metrics


def test_metrics_from_a_hand_made_result():
    # errors after the 3rd bottom: +0.1, -0.3, (missing), +0.2 -> |e| max 0.3, mean 0.2,
    # rms sqrt((0.01 + 0.09 + 0.04) / 3); the first three are the transient. The true θ̇
    # alternates sign (-, +, -, +): along it the errors are -0.1, -0.3, +0.2 -> bias -0.2 / 3
    errs = [9.0, 9.0, 9.0, 0.1, -0.3, None, 0.2]
    bottoms = [{"t": 0.5 + i, "V": 1e-3 * i, "theta_dot": 30.0 * (-1) ** i, "theta_dot_error": e}
               for i, e in enumerate(errs)]
    res = {"status": "lost", "reason": "no bottom for 3 s", "bottoms": bottoms, "apexes": [],
           "rejected_events": 2, "self_induced_events": 1,
           "summary": {"bounces": 7, "climb_mean_after_10": None, "climb_spread_after_10": None,
                       "final_V": 6e-3}}
    m = scenario_metrics(res)
    assert list(m) == METRICS
    assert m["status"] == "lost" and m["reason"] == "no bottom for 3 s" and m["bounces"] == 7
    assert m["t_loss"] == 6.5                       # no t_end: the last detected bottom
    m = scenario_metrics({**res, "t_end": 8.25})
    assert m["t_loss"] == 8.25                      # when the run stopped
    assert m["theta_dot_error_max"] == pytest.approx(0.3, abs=1e-15)
    assert m["theta_dot_error_mean"] == pytest.approx(0.2, abs=1e-15)
    assert m["theta_dot_error_rms"] == pytest.approx(math.sqrt(0.14 / 3), abs=1e-15)
    assert m["theta_dot_error_bias"] == pytest.approx(-0.2 / 3, abs=1e-15)
    assert m["rejected_events"] == 2 and m["self_induced_events"] == 1 and m["final_V"] == 6e-3
    res["status"], res["bottoms"] = "ok", bottoms[:3]
    m = scenario_metrics(res)
    assert m["t_loss"] is None and m["theta_dot_error_rms"] is None


# ----------------------------------------------------------------------------------------------
# A small campaign, run once for the tests below


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("campaign")
    spec = tmp / "tiny.yaml"
    spec.write_text(SPEC)
    out = tmp / "run"
    js = tmp / "run.json"
    code = main(["campaign", "run", str(spec), "--out", str(out), "--workers", "2", "--no-progress",
                 "--json", str(js)])
    return {"spec": spec, "out": out, "json": json.loads(js.read_text()), "code": code, "tmp": tmp}


def test_run_stores_one_row_per_scenario(campaign):
    res = campaign["json"]
    assert campaign["code"] == 0 and res["ran"] == 6
    assert res["counts"] == {"total": 6, "done": 6, "failed": 0, "pending": 0,
                             "by_status": res["counts"]["by_status"]}
    with Store.open(campaign["out"]) as store:
        rows = store.rows()
    assert len(rows) == 6 and len({r["id"] for r in rows}) == 6
    for r in rows:
        assert r["wall_time"] > 0 and r["seed"] >= 0
        assert 0.7 * 6e-5 < r["model.params.J"] < 1.3 * 6e-5 and 0.002 <= r["sensor.noise"] <= 0.02
        if r["detector.threshold"] == 5.0:          # blind: lost when 3 s pass without a bottom
            assert (r["status"], r["bounces"]) == ("lost", 0)
            assert r["t_loss"] == pytest.approx(3.0, abs=2e-3)    # stopped by run.max_blind
            assert "run.max_blind" in r["reason"]
        else:                                       # a bottom every ~0.95 s from 0.5 s
            assert r["status"] == "ok" and r["bounces"] >= 4 and r["t_loss"] is None


def test_rerun_does_nothing_and_another_spec_is_refused(campaign, capsys):
    js = campaign["tmp"] / "again.json"
    assert main(["campaign", "run", str(campaign["spec"]), "--out", str(campaign["out"]),
                 "--no-progress", "--json", str(js)]) == 0
    assert json.loads(js.read_text())["ran"] == 0
    other = _write(campaign["tmp"], SPEC.replace("seeds: 1", "seeds: 3"), "other.yaml")
    assert main(["campaign", "run", str(other), "--out", str(campaign["out"])]) == 2
    assert "with a different spec" in capsys.readouterr().err


def test_status_and_export(campaign, capsys):
    js = campaign["tmp"] / "status.json"
    assert main(["campaign", "status", str(campaign["out"]), "--json", str(js)]) == 0
    st = json.loads(js.read_text())
    assert (st["total"], st["done"], st["failed"], st["pending"]) == (6, 6, 0, 0)
    assert st["by_status"] == {"lost": 3, "ok": 3}
    path = campaign["tmp"] / "table.csv"
    assert main(["campaign", "export", str(campaign["out"]), "--csv", str(path)]) == 0
    with open(path) as fh:
        table = list(csv.DictReader(fh))
    with Store.open(campaign["out"]) as store:
        rows = {r["id"]: r for r in store.rows()}
    assert len(table) == 6
    assert {"id", "model.params.J", "sensor.noise", "detector.threshold", "seed", *METRICS,
            "wall_time"} <= set(table[0])
    for t in table:
        r = rows[t["id"]]
        assert float(t["model.params.J"]) == r["model.params.J"]        # repr: exact round trip
        assert t["status"] == r["status"] and int(t["bounces"]) == r["bounces"]
        for c in ("theta_dot_error_rms", "final_V"):
            assert (t[c] == "" and r[c] is None) or float(t[c]) == r[c]


def test_replay_reproduces_the_stored_row(campaign, capsys):
    with Store.open(campaign["out"]) as store:
        row = next(r for r in store.rows() if r["status"] == "ok")
    rrd = campaign["tmp"] / "replay.rrd"
    js = campaign["tmp"] / "replay.json"
    assert main(["campaign", "replay", str(campaign["out"]), row["id"][:8], "--rrd", str(rrd),
                 "--json", str(js)]) == 0
    res = json.loads(js.read_text())
    assert res["identical"] is True and res["differences"] == {}
    assert res["replayed"] == {c: row[c] for c in METRICS}
    assert "metrics identical to the stored row" in capsys.readouterr().out
    from yoyo.tools.viewer.rerun_reader import read_recording

    data = read_recording(rrd)            # a real recording: the real and virtual yo-yo
    assert any(p.startswith("/real") for p in data) and any(p.startswith("/virtual") for p in data)


def test_report_files_exist_and_read_back(campaign, capsys):
    from matplotlib.image import imread

    out = campaign["tmp"] / "report"
    js = campaign["tmp"] / "report.json"
    assert main(["campaign", "report", str(campaign["out"]), "--out", str(out), "--json", str(js)]) == 0
    res = json.loads(js.read_text())
    terminal = capsys.readouterr().out
    assert "success" in terminal and "model.params.J" in terminal and "S_success" in terminal
    md = (out / "report.md").read_text()
    assert set(res["plots"]) == {"success_vs_factors", "error_vs_factors", "heatmap",
                                 "error_distribution", "survival"}
    assert res["summary"]["success_rate"] == 0.5
    # the threshold decides success alone: its first-order index is 1 (all of the variance),
    # the sampled factors' are 0 and it tops the ranking
    sens = {s["factor"]: s for s in res["sensitivity"]}
    assert res["sensitivity"][0]["factor"] == "detector.threshold"
    assert sens["detector.threshold"]["S_success"] == pytest.approx(1.0, abs=1e-12)
    for name in res["plots"].values():
        img = imread(out / name)
        assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
        assert float(np.ptp(img[..., :3])) > 0          # not a blank canvas
        assert f"({name})" in md
    assert len(res["sensitivity"]) == 3
    assert len(res["worst"]) == 6
    assert [w["status"] for w in res["worst"][:3]] == ["lost"] * 3      # lost first
    for w in res["worst"]:
        assert w["replay"] == f"yoyo campaign replay {campaign['out']} {w['id']}"
        assert f"`{w['replay']}`" in md
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_report_only_one_value_of_a_grid_factor(campaign, capsys):
    """``--only detector.threshold=0.1``: the half whose threshold detects the bottoms (all ok;
    the full campaign is 50%), without that factor among the rows ranked; a key that is not a
    grid factor, or a value it does not have, is one line naming what is allowed, and no
    report directory is made."""
    out, js = campaign["tmp"] / "report-half", campaign["tmp"] / "report-half.json"
    assert main(["campaign", "report", str(campaign["out"]), "--out", str(out), "--json", str(js),
                 "--only", "detector.threshold=0.1"]) == 0
    res = json.loads(js.read_text())
    assert res["summary"]["total"] == 3 and res["summary"]["success_rate"] == 1.0
    assert "detector.threshold" not in {s["factor"] for s in res["sensitivity"]}
    assert "only detector.threshold = 0.1" in (out / "report.md").read_text()
    capsys.readouterr()
    for bad, says in (("sensor.noise=0.01", "not a grid factor of this campaign (its grid factors: "
                                            "detector.threshold)"),
                      ("detector.threshold=0.2", "not one of its values (0.1, 5.0)"),
                      ("detector.threshold", "expected KEY=VALUE")):
        gone = campaign["tmp"] / f"report-{bad}"
        assert main(["campaign", "report", str(campaign["out"]), "--out", str(gone), "--only", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0]
        assert not gone.exists()


def test_a_scenario_that_raises_is_stored_failed_and_the_campaign_goes_on(tmp_path):
    spec = load_spec(_write(tmp_path, SPEC.replace("samples: 3", "samples: 1")))
    base = base_config(spec)
    store, scenarios, base_flat = open_campaign(spec, base, tmp_path / "run")
    try:
        tasks = [s.task(base_flat) for s in scenarios]
        # a task whose config cannot be built (as a corrupted plan would give): it raises in the
        # worker, comes back failed with its one-line error, and the other scenario still runs
        tasks[0] = {**tasks[0], "overrides": {**tasks[0]["overrides"], "yoyo.r": -1.0}}
        assert execute(store, tasks, RunOptions(workers=2, progress=False))["ran"] == 2
        rows = {r["id"]: r for r in store.rows()}
        bad = rows[scenarios[0].id]
        assert bad["status"] == "failed" and bad["reason"].startswith("ConfigError: yoyo.r: -1")
        assert "\n" not in bad["reason"]
        assert rows[scenarios[1].id]["status"] in ("ok", "lost", "plant-error")
        assert store.counts()["failed"] == 1 and store.pending_ids() == []
        assert store.pending_ids(retry_failed=True) == [scenarios[0].id]
    finally:
        store.close()
    # --retry-failed runs the failed one again (with its real config now)
    res = run_campaign(spec, base, tmp_path / "run", RunOptions(workers=1, retry_failed=True,
                                                                progress=False))
    assert res["ran"] == 1 and res["counts"]["failed"] == 0 and res["counts"]["done"] == 2


def test_a_worker_with_other_code_refuses_the_scenario(tmp_path):
    from yoyo.tools.campaign.engine import run_scenario

    spec = load_spec(_write(tmp_path, SPEC))
    scenarios, base = plan(spec, base_config(spec))
    row = run_scenario({**scenarios[0].task(base), "code": "0123456789abcdef"})
    assert row["status"] == "failed" and "the campaign 0123456789abcdef" in row["reason"]


def test_report_tells_ok_runs_whose_observer_was_lost(campaign, capsys):
    """An ok run (the yo-yo kept going) whose rms θ̇ error is above 100% counts as a success but
    is named apart, on the terminal, in the JSON and in report.md (a copy of the campaign with
    one ok row's stored error set to 250%)."""
    import sqlite3

    before = campaign["tmp"] / "report-before.json"
    assert main(["campaign", "report", str(campaign["out"]), "--out", str(campaign["tmp"] / "rb"),
                 "--json", str(before)]) == 0
    lost_before = json.loads(before.read_text())["summary"]["ok_observer_lost"]
    copy = campaign["tmp"] / "tampered"
    shutil.copytree(campaign["out"], copy)
    con = sqlite3.connect(copy / "campaign.sqlite")
    (sid,) = con.execute("SELECT id FROM results WHERE status = 'ok' AND theta_dot_error_rms < 1 "
                         "ORDER BY id LIMIT 1").fetchone()
    con.execute("UPDATE results SET theta_dot_error_rms = 2.5 WHERE id = ?", (sid,))
    con.commit()
    con.close()
    out, js = campaign["tmp"] / "report-tampered", campaign["tmp"] / "report-tampered.json"
    assert main(["campaign", "report", str(copy), "--out", str(out), "--json", str(js)]) == 0
    res = json.loads(js.read_text())
    assert sorted(res["summary"]["ok_observer_lost"]) == sorted(lost_before + [sid])
    assert res["summary"]["success_rate"] == 0.5          # still a success, as before
    assert "ok with the observer lost" in capsys.readouterr().out
    assert f"`{sid[:8]}`" in (out / "report.md").read_text()
