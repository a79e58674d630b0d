"""Identification over the yo-yos people play (issue 19): a property test, derandomised in CI.

For any true yo-yo of the ``new-yoyo`` campaign's domain (m 35-75 g, r 7-13 mm, J 3.5e-5 to
1e-4 kg m², l 0.07-0.13 m, l_w 0.6-1.4 mm, e 3e-4 to 1.5e-3 N s/rad), the robot's drop
self-calibration (the MuJoCo drop with the hand locked, the fit of its own force log, the guard;
the robot believing TABLE II) either finds the yo-yo (m within 1%, r and J within 3%: the
campaigns' tolerance) or refuses the fit with a reason, and never ends in an exception.

Hypothesis chooses the yo-yos (the ``ci`` profile: the same ones on every run; the ``dev``
profile draws 20x as many at random). What the property claims is not a rate: the 48-yo-yo sweeps
of docs/identify.md found 2 of 30 and 3 of 15 accepted outside the tolerance (a wrong valley
the guard does not see), so a random hunt can find a counterexample; this test keeps the
claim on the cases it draws from regressing.
"""

from __future__ import annotations

import math

import pytest
from conftest import examples, fuzz_case
from hypothesis import given, settings
from hypothesis import strategies as st

from yoyo.tools.identify_sweep import TOLERANCE, calibrate_one, domain


def _yoyos():
    keys = {}
    for key, (lo, hi, log) in domain().items():
        if log:   # log-uniform: a uniform exponent
            keys[key] = st.floats(math.log(lo), math.log(hi)).map(math.exp)
        else:
            keys[key] = st.floats(lo, hi)
    return st.fixed_dictionaries(keys)


@pytest.mark.slow
@settings(max_examples=examples(6))
@given(truth=_yoyos())
def test_a_drop_of_any_yoyo_is_identified_or_refused(truth):
    fuzz_case()
    row = calibrate_one(truth, [])
    assert row["status"] in ("accepted", "refused"), row.get("reason")
    if row["status"] == "refused":
        assert row["reason"]                        # a refusal says why, in one line
        assert "\n" not in row["reason"]
    else:
        bad = {k: f"{row['error'][k]:+.2%}" for k, tol in TOLERANCE.items() if abs(row["error"][k]) > tol}
        assert not bad, f"accepted outside the tolerance {TOLERANCE}: {bad} (truth {row['truth']})"
