"""The verdicts of the truth-varied tools: the single-run criteria (tools/truth_runs.py) and the
campaign's loss classes (tools/campaign/metrics.py), on results built by hand whose answer is
known from the rule's own text."""

from __future__ import annotations

import pytest

from yoyo.tools.campaign.metrics import calibration_error, loss_class
from yoyo.tools.truth_runs import criteria

TRUTH = {"m": 0.06, "r": 0.01, "l_w": 0.001, "J": 6e-5, "e": 6.5e-4, "l": 0.1}


def result(errors, status="ok", spread=0.01, calibration=None):
    bottoms = [{"theta_dot_error": e, "theta_dot": 30.0} for e in errors]
    return {"status": status, "bottoms": bottoms, "summary": {"climb_spread_after_10": spread},
            "calibration": calibration, "truth_yoyo": TRUTH}


def test_a_bottom_without_an_estimate_after_the_10th_counts_against_the_run():
    assert criteria(result([0.5] * 10 + [0.01] * 20))["met"]          # the first 10 do not count
    c = criteria(result([0.0] * 10 + [0.01] * 5 + [None] + [0.01] * 5))
    assert (c["met"], c["missing"]) == (False, 1)
    assert not criteria(result([0.0] * 10 + [0.01, -0.021]))["met"]  # |error| < 2% at every one
    assert not criteria(result([0.0] * 20, spread=0.041))["met"]
    assert not criteria(result([0.0] * 20, status="lost"))["met"]


def test_the_energy_level_is_the_median_of_E_over_E_d_after_the_10th_bottom():
    """Reported beside the criteria, not in them: a run regulated 10% above E_d meets them."""
    r = result([0.0] * 21)
    for k, b in enumerate(r["bottoms"]):
        b["E"], b["E_d"] = (2.0 if k < 10 else 1.1 + 0.01 * (k % 3 - 1)), 1.0
    c = criteria(r)
    assert c["met"] and c["energy_level"] == pytest.approx(0.1)
    assert criteria(result([0.0] * 20))["energy_level"] is None      # no energies recorded


def accepted(**rel):
    return {"status": "accepted", "params": {n: {"value": TRUTH[n] * (1 + rel.get(n, 0.0))}
                                             for n in ("m", "r", "J")}}


def test_loss_classes_follow_their_rules_in_order():
    assert loss_class(result([0.0] * 20, status="plant-error")) == "plant"
    assert loss_class(result([0.0] * 20, status="lost",
                             calibration={"status": "refused"})) == "calibration refused"
    assert calibration_error(result([], calibration=accepted(m=0.02))) == pytest.approx(2.0)
    assert loss_class(result([0.0] * 20, status="lost", calibration=accepted(J=-0.04))) == "calibration wrong"
    right = accepted(m=0.005, r=0.02, J=-0.02)
    assert loss_class(result([0.0] * 20 + [0.2], status="lost", calibration=right)) == "observer lost"
    assert loss_class(result([0.2] + [0.01] * 20, status="lost", calibration=right)) == "controller"
    assert loss_class(result([], status="lost", calibration=right)) == "observer lost"   # none matched
