"""``yoyo campaign compare``: two runs of one plan, paired scenario by scenario.

The stores are made by the campaign's own ``open_campaign`` (the real plan and ids), and their
results are written by hand, so that the counts, the discordant pairs and the p values are known
in advance: McNemar's exact p is checked against the binomial sum written out here, not against
the scipy call the module makes.
"""

from __future__ import annotations

import json
import math
import textwrap

import pytest

from yoyo.tools.campaign.compare import compare, mcnemar_p
from yoyo.tools.campaign.engine import open_campaign
from yoyo.tools.campaign.spec import base_config, load_spec
from yoyo.tools.campaign.store import Store
from yoyo.tools.cli.main import main

SPEC = """\
name: pairs
duration: 5
seed: 3
seeds: 1
samples: 6
base: {observer.calibration: none}
factors:
  sensor.noise: {loguniform: [0.002, 0.02]}
  detector.median: {values: [true, false]}
"""


def _store(tmp_path, name, outcomes, overrides=(), spec_text=SPEC):
    """A campaign directory of SPEC on the base ``--set overrides``, its results by hand:
    ``outcomes`` gives (status, rms error) per scenario index; None leaves one pending."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(textwrap.dedent(spec_text))
    spec = load_spec(path)
    store, scenarios, _ = open_campaign(spec, base_config(spec, None, list(overrides)), tmp_path / name)
    for sc, out in zip(scenarios, outcomes):
        if out is None:
            continue
        status, rms = out
        store.put({"id": sc.id, "status": status, "theta_dot_error_rms": rms,
                   "loss_class": None if status == "ok" else "observer lost"})
    store.unlock()
    store.close()
    return tmp_path / name


def _binomial_two_sided(k: int, n: int) -> float:
    """The exact two-sided p of k successes in n fair trials, summed by hand."""
    tail = sum(math.comb(n, j) for j in range(min(k, n - k) + 1)) / 2 ** n
    return min(1.0, 2.0 * tail) if 2 * k != n else 1.0


@pytest.mark.parametrize("a_only, b_only", [(0, 0), (13, 7), (7, 13), (1, 6), (10, 10), (0, 9)])
def test_mcnemar_p_is_the_exact_binomial_of_the_discordant_pairs(a_only, b_only):
    assert mcnemar_p(a_only, b_only) == pytest.approx(_binomial_two_sided(a_only, a_only + b_only),
                                                      rel=1e-12)


def test_pairs_are_matched_by_scenario_and_only_discordant_ones_count(tmp_path):
    # 12 scenarios (6 draws x 2 grid values); the 12th is pending in B and is left out
    ok = ("ok", 0.01)
    a = [ok, ok, ok, ("lost", 0.5), ok, ok, ("lost", 0.9), ok, ok, ok, ok, ok]
    b = [ok, ("lost", 0.7), ("lost", 0.6), ok, ok, ok, ("lost", 0.8),
         ("ok", 0.02), ("ok", 0.02), ("ok", 0.02), ("ok", 0.02), None]
    da = _store(tmp_path, "a", a)
    db = _store(tmp_path, "b", b, ["control.kp=250"])
    with Store.open(da) as sa, Store.open(db) as sb:
        res = compare(sa, sb)
    assert res["n"] == 11
    assert (res["ok_A"], res["ok_B"]) == (9, 8)
    assert [d["idx"] for d in res["A_only"]] == [1, 2] and [d["idx"] for d in res["B_only"]] == [3]
    assert res["A_only"][0]["other"] == "observer lost"
    assert res["mcnemar_p"] == pytest.approx(_binomial_two_sided(2, 3))
    assert res["differ"] == {"control.kp": [300.0, 250.0]}
    err = res["error"]          # ok in both: 0, 4, 5, 7, 8, 9, 10; B worse in four of them
    assert err["n"] == 7 and err["median_A"] == pytest.approx(0.01)
    assert err["median_B"] == pytest.approx(0.02)
    assert err["wilcoxon_p"] < 0.2                        # 4 of 7 worse, none better
    with Store.open(da) as sa, Store.open(db) as sb:      # one half of the grid
        half = compare(sa, sb, {"detector.median": "true"})
        other = compare(sa, sb, {"detector.median": "false"})
    assert half["n"] + other["n"] == 11


def test_the_cli_prints_the_test_and_refuses_other_plans_in_one_line(tmp_path, capsys):
    ok, lost = ("ok", 0.01), ("lost", 0.5)
    da = _store(tmp_path, "a", [ok] * 12)
    db = _store(tmp_path, "b", [lost] * 3 + [ok] * 9, ["sensor.bias=0.01"])
    js = tmp_path / "cmp.json"
    assert main(["campaign", "compare", str(da), str(db), "--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert "A ok and B not: 3, B ok and A not: 0" in out
    assert "sensor.bias 0.0 -> 0.01" in out
    res = json.loads(js.read_text())
    assert res["mcnemar_p"] == pytest.approx(0.25) and res["A"] == str(da)

    other = _store(tmp_path, "c", [ok] * 12, spec_text=SPEC.replace("seed: 3", "seed: 4"))
    assert main(["campaign", "compare", str(da), str(other)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not the same plan: scenario 0 has other draws or another seed" in err[0]
    assert main(["campaign", "compare", str(da), str(db), "--only", "detector.bogus=1"]) == 2
    assert "not a grid factor" in capsys.readouterr().err
    assert main(["campaign", "compare", str(da), str(tmp_path / "nothing")]) == 2
    assert "not a campaign directory" in capsys.readouterr().err
