"""Property tests of every config key through the ``yoyo`` CLI (in process).

The keys are walked from the dataclasses (:func:`yoyo.config.describe_keys` and each field's
validator ``spec``), so a new key is fuzzed without touching this file. For every key:

- any value its validator allows loads and ``yoyo config`` prints it, unless it breaks a
  cross-key rule against the other (default) values, in which case the one-line error names
  the key; which values break a rule is decided here by an independent statement of the rules
  (:func:`cross_key_problem`, from the physics, not from ``yoyo/config.py``);
- any value it does not allow (wrong type, out of range, NaN, +-inf, empty, huge, nested where
  a scalar belongs) and any unknown key give exit code 2 and exactly one line on stderr that
  names the key, never a traceback.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import re

import pytest
from conftest import examples, fuzz_case
from hypothesis import given, settings
from hypothesis import strategies as st

from yoyo.config import SECTIONS, YoyoParams, describe_keys, load_config
from yoyo.tools.cli.main import main

DEFAULTS = load_config()


def _fields():
    """(dotted key, validator spec) for every checked key, plus model.params.<name>."""
    out = []
    for name, cls in SECTIONS.items():
        for f in dataclasses.fields(cls):
            check = f.metadata.get("check")
            if check is not None:
                out.append((f"{name}.{f.name}", check.spec))
    for f in dataclasses.fields(YoyoParams):
        out.append((f"model.params.{f.name}", f.metadata["check"].spec))
    return out


FIELDS = _fields()
KEYS = [k for k, _ in FIELDS]


def test_every_described_key_is_fuzzed():
    described = {k for k, _, _ in describe_keys()} - {"model.params"}
    assert described <= set(KEYS)


# -- values --------------------------------------------------------------------------------------

HUGE = 1e300


def _finite(lo, hi, lo_open=False, hi_open=False):
    lo_ = -HUGE if lo is None else lo
    hi_ = HUGE if hi is None else hi
    return st.floats(lo_, hi_, exclude_min=lo_open and lo is not None,
                     exclude_max=hi_open and hi is not None, allow_nan=False, allow_infinity=False)


def valid(spec):
    kind = spec["kind"]
    if kind == "number":
        lo, hi = spec["lo"], spec["hi"]
        floats = _finite(lo, hi, spec["lo_open"], spec["hi_open"])
        ilo = math.ceil(lo) if lo is not None else -10 ** 6
        ihi = math.floor(hi) if hi is not None else 10 ** 6
        if ilo > ihi:
            return floats
        ints = st.integers(ilo, ihi).filter(
            lambda v: not ((spec["lo_open"] and v == lo) or (spec["hi_open"] and v == hi)))
        return floats | ints
    if kind == "integer":
        return st.integers(spec["lo"], spec["hi"] if spec["hi"] is not None else 2 ** 64)
    if kind == "choice":
        return st.sampled_from(spec["options"])
    if kind == "bool":
        return st.booleans()
    if kind == "list":
        return st.lists(st.floats(-0.999, 0.999), min_size=spec["min_len"],
                        max_size=spec["max_len"] or 6)
    if kind == "times":                                  # non-decreasing times >= 0 [s]
        return st.lists(st.floats(0.0, 1000.0), max_size=6).map(sorted)
    if kind == "optional":
        return st.none() | valid(spec["inner"])
    raise AssertionError(kind)


NOT_A_NUMBER = st.sampled_from(["abc", "", " ", "1,5", "0x", "nan(", "1 2", "--1", "é", "∞"])
NESTED = st.one_of(st.dictionaries(st.sampled_from(["a", "m", "x"]), st.integers(), min_size=1),
                   st.lists(st.lists(st.integers(), max_size=2), min_size=1, max_size=3))
NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf, ".nan", ".inf", "-.inf", "NaN",
                              "Infinity", "-Infinity", "1e400"])


def invalid(spec):
    """Values the validator must reject (with a one-line message naming the key)."""
    kind = spec["kind"]
    common = [NESTED, st.just([]), st.just({})]
    if kind == "number":
        lo, hi = spec["lo"], spec["hi"]
        bad = [NOT_A_NUMBER, NON_FINITE, st.booleans(), st.none(), st.just(10 ** 400)]
        if lo is not None:
            bad.append(st.floats(-HUGE, lo, exclude_max=not spec["lo_open"], allow_nan=False))
        if hi is not None:
            bad.append(st.floats(hi, HUGE, exclude_min=not spec["hi_open"], allow_nan=False))
        return st.one_of(*bad, *common)
    if kind == "integer":
        bad = [NOT_A_NUMBER, NON_FINITE, st.booleans(), st.none(),
               st.floats(allow_nan=False, allow_infinity=False).filter(lambda v: v != int(v)),
               st.integers(-10 ** 6, 10 ** 6).map(float),           # 3.0 is not an integer
               st.integers(max_value=spec["lo"] - 1)]
        if spec["hi"] is not None:
            bad.append(st.integers(min_value=spec["hi"] + 1))
        return st.one_of(*bad, *common)
    if kind == "choice":
        return st.one_of(st.text(max_size=30).filter(lambda s: s.strip() not in spec["options"]),
                         st.integers(), st.floats(allow_nan=False), st.booleans(), st.none(),
                         st.text(min_size=1000, max_size=2000), *common)
    if kind == "bool":
        return st.one_of(st.integers(), st.text(max_size=10), st.floats(allow_nan=False), st.none(),
                         *common)
    if kind == "times":
        return st.one_of(NOT_A_NUMBER, st.floats(allow_nan=False), st.just({}),
                         st.lists(st.floats(-100.0, -1e-3), min_size=1, max_size=3),
                         st.tuples(st.floats(1.0, 100.0), st.floats(0.0, 0.99)).map(
                             lambda ab: [ab[0], ab[0] * ab[1]]),            # decreasing
                         st.lists(NON_FINITE | NOT_A_NUMBER, min_size=1, max_size=2))
    if kind == "list":
        lo, hi = spec["min_len"], spec["max_len"]
        bad = [NOT_A_NUMBER, st.floats(allow_nan=False), st.none(), st.just({}),
               st.lists(st.floats(-0.9, 0.9), max_size=lo - 1) if lo > 0 else st.nothing(),
               st.lists(st.floats(-0.9, 0.9), min_size=lo).flatmap(
                   lambda xs: st.tuples(st.integers(0, max(0, len(xs) - 1)), NON_FINITE | NOT_A_NUMBER)
                   .map(lambda ix: xs[:ix[0]] + [ix[1]] + xs[ix[0] + 1:]) if xs else st.nothing()),
               st.lists(st.lists(st.floats(-0.9, 0.9), min_size=1, max_size=2), min_size=lo, max_size=lo)]
        if hi is not None:
            bad.append(st.lists(st.floats(-0.9, 0.9), min_size=hi + 1, max_size=hi + 50))
        return st.one_of(*bad)
    if kind == "optional":
        inner = invalid(spec["inner"])        # (an empty --set value is null: allowed here)
        return inner.filter(lambda v: v is not None and v not in ("", " "))
    raise AssertionError(kind)


def set_text(value) -> str:
    """The ``--set`` value text for a Python value (JSON is YAML; PyYAML reads YAML 1.1, where
    ``1e-05`` is a string: the validators accept numeric strings for numbers)."""
    if isinstance(value, str):
        return value if value in ("", " ") else json.dumps(value)
    if isinstance(value, float) and not math.isfinite(value):
        return {math.inf: ".inf", -math.inf: "-.inf"}.get(value, ".nan")
    return json.dumps(value)


# -- an independent statement of the cross-key rules -------------------------------------------


def theta_b(p: dict) -> float:
    """Unwinding angle at full length, DESIGN §2: 2π(r_s − r)/l_w, l/r for a thin string."""
    r, l, lw = p["r"], p["l"], p["l_w"]
    if lw < 1e-9 * r:               # thin-string limit (the thick formula cancels: r_s -> r)
        return l / r
    r_s = math.sqrt(r * r + l * lw / math.pi)
    return 2 * math.pi * (r_s - r) / lw


def cross_key_problem(d: dict) -> str | None:
    """The name of a broken cross-key rule for the config dict ``d``, or None."""
    for p in (d["yoyo"], {**d["yoyo"], **d["model"]["params"]}):
        if p["l_w"] >= 2 * p["r"]:
            return "string thicker than the axle"
        if not theta_b(p) > math.pi:
            return "string too short to wind"
    o = d["observer"]
    poles = list(o["poles"])
    if any(not -1 < z < 1 for z in poles):
        return "pole outside the unit circle"
    if o["estimate_friction"] and {**d["yoyo"], **d["model"]["params"]}["e"] > 0:
        poles.append(o["friction_pole"])
    if max(poles.count(z) for z in poles) > (1 if o["measurement"] == "timing" else 2):
        return "repeated pole"
    if d["sensor"]["delay"] * d["sensor"]["rate"] > 1e5:
        return "delay line too long"
    if d["detector"]["release"] >= d["detector"]["threshold"]:
        return "release not below threshold"
    if d["detector"]["min_width"] >= d["detector"]["max_width"]:
        return "min_width not below max_width"
    steps = 1 / d["run"]["control_rate"] / d["plant"]["timestep"]
    if round(steps) < 1 or abs(steps - round(steps)) > 1e-9 * round(steps):
        return "control period not a multiple of the timestep"
    if d["sensor"]["rate"] > d["run"]["control_rate"] * (1 + 1e-9):
        return "sensor faster than the control loop"
    if d["plant"]["equality_timeconst"] < 2 * d["plant"]["timestep"] * (1 - 1e-9):
        return "equality time constant below 2 timesteps"
    return None


def _with(key: str, value) -> dict:
    d = DEFAULTS.to_dict()
    parts = key.split(".")
    node = d
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value
    return d


def _as_loaded(spec, value):
    """What the validator turns an allowed value into (numbers become floats, lists tuples)."""
    kind = spec["kind"]
    if kind == "optional":
        return None if value is None else _as_loaded(spec["inner"], value)
    if kind == "number":
        return float(value)
    if kind in ("list", "times"):
        return tuple(float(v) for v in value)
    return value


def _run(argv):
    """(exit code, stdout, stderr) of ``yoyo argv`` run in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def assert_one_line_error(code, err, key):
    assert code == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert err.startswith("yoyo: error: ") and "Traceback" not in err
    assert key in err, (key, err)


# -- the properties -------------------------------------------------------------------------------


@pytest.mark.parametrize("key, spec", FIELDS, ids=KEYS)
@settings(max_examples=examples(12))
@given(data=st.data())
def test_valid_value_loads_and_prints(key, spec, data):
    value = data.draw(valid(spec), label=key)
    fuzz_case()
    code, out, err = _run(["config", "--set", f"{key}={set_text(value)}"])
    loaded = _as_loaded(spec, value)
    problem = cross_key_problem(_with(key, loaded))
    if problem is not None:
        assert_one_line_error(code, err, key)
        return
    assert code == 0 and err == "", err
    if key.startswith("model.params."):
        return                     # not a row of `yoyo config` (its dict is: checked below)
    line = next(ln for ln in out.splitlines() if ln.split(" ", 1)[0] == key)
    shown = line[max(26, len(key)) + 1:]
    assert shown.startswith(str(loaded)), (line, loaded)


@pytest.mark.parametrize("key, spec", FIELDS, ids=KEYS)
@settings(max_examples=examples(12))
@given(data=st.data())
def test_invalid_value_is_one_line_exit_2(key, spec, data):
    value = data.draw(invalid(spec), label=key)
    fuzz_case()
    code, _, err = _run(["config", "--set", f"{key}={set_text(value)}"])
    assert_one_line_error(code, err, key)


SECTION_NAMES = list(SECTIONS)
IDENT = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,20}", fullmatch=True)


@settings(max_examples=examples(60))
@given(section=st.sampled_from(SECTION_NAMES + ["model.params"]), name=IDENT, value=st.integers())
def test_unknown_key(section, name, value):
    cls = YoyoParams if section == "model.params" else SECTIONS[section]
    known = {f.name for f in dataclasses.fields(cls)}
    if name in known or (section == "model" and name == "params"):
        name = name + "_x"
        if name in known:
            return
    fuzz_case()
    key = f"{section}.{name}"
    code, _, err = _run(["config", "--set", f"{key}={value}"])
    assert_one_line_error(code, err, key)


@settings(max_examples=examples(60))
@given(text=st.text(max_size=40))
def test_any_set_text_is_ok_or_one_line(text):
    """Arbitrary ``--set`` text (no '=', empty key, control characters, YAML syntax)."""
    fuzz_case()
    code, _, err = _run(["config", "--set", text])
    if code != 0:
        assert code == 2 and err.count("\n") == 1 and err.startswith("yoyo: error: "), repr(err)


# -- cross-key rules: each has its own message ---------------------------------------------------


@pytest.mark.parametrize("overrides, match", [
    (["observer.poles=[2,3]"], r"observer\.poles\[0\]: 2 is not strictly inside the unit circle"),
    (["observer.poles=[0.5,-1]"], r"observer\.poles\[1\]: -1 is not strictly inside the unit circle"),
    (["observer.poles=[0.5,0.5]"], r"observer\.poles: 0\.5, 0\.5 repeat a pole 2 times, allowed at most 1"),
    (["observer.estimate_friction=true", "observer.friction_pole=0.4"],
     r"observer\.poles and observer\.friction_pole: .* allowed at most 1"),
    (["detector.release=0.2"], r"detector\.release: 0\.2 N must be below detector\.threshold"),
    (["detector.min_width=0.4"], r"detector\.min_width: 0\.4 s must be below detector\.max_width"),
    (["yoyo.l=0.0001"], r"yoyo\.l: 0\.0001 m is too short to wind.*must exceed pi"),
    (["yoyo.r=0.04"], r"yoyo\.l: .* too short to wind"),
    (["model.params.l=0.02"], r"model\.params\.l: 0\.02 m is too short to wind"),
    (["run.control_rate=3000"], r"run\.control_rate: .* integer multiple of plant\.timestep"),
    (["plant.timestep=0.0003"], r"run\.control_rate: .* integer multiple of plant\.timestep"),
    (["run.control_rate=5000"], r"run\.control_rate: .* integer multiple"),       # 0.8 steps
    (["sensor.rate=2000"], r"sensor\.rate: 2000 Hz must not exceed run\.control_rate"),
    (["plant.timestep=0.0005"], r"plant\.equality_timeconst: 0\.0005 s must be at least 2 plant\.timestep"),
])
def test_cross_key_rule(overrides, match):
    argv = ["config"] + [a for o in overrides for a in ("--set", o)]
    code, _, err = _run(argv)
    assert code == 2 and err.count("\n") == 1
    assert re.search(match, err), err


@pytest.mark.parametrize("overrides", [
    ["observer.poles=[0.5,0.5]", "observer.measurement=timing+impulse"],   # two outputs: rank 2
    ["observer.poles=[-0.9,0.95]"],
    ["plant.timestep=1e-4"],                                               # 10 steps a tick
    ["run.control_rate=500", "sensor.rate=500"],
    ["plant.timestep=0.0005", "plant.equality_timeconst=0.001"],
    ["yoyo.l=0.0323"],                                                     # just long enough
])
def test_cross_key_rule_allows(overrides):
    argv = ["config"] + [a for o in overrides for a in ("--set", o)]
    code, _, err = _run(argv)
    assert code == 0, err


@settings(max_examples=examples(150))
@given(l=st.floats(1e-4, 0.2), r=st.floats(1e-3, 0.05), lw=st.floats(0.0, 2e-3))
def test_winding_rule_matches_the_geometry(l, r, lw):
    """θ_b > π exactly when the string winds at least half a turn (independent θ_b formula)."""
    fuzz_case()
    code, _, err = _run(["config", "--set", f"yoyo.l={l!r}", "--set", f"yoyo.r={r!r}",
                                 "--set", f"yoyo.l_w={lw!r}"])
    d = _with("yoyo.l", l)
    d["yoyo"].update(r=r, l_w=lw)
    d["model"]["params"] = {}
    problem = cross_key_problem(d)
    if problem is None:
        assert code == 0, err
    else:
        assert code == 2 and err.count("\n") == 1 and "yoyo.l" in err, err


@settings(max_examples=examples(150))
@given(rate=st.sampled_from([1.0, 100.0, 250.0, 400.0, 500.0, 800.0, 1000.0, 2000.0, 3000.0,
                             4000.0, 1e4, 1e5]) | st.floats(1.0, 1e5),
       ts=st.sampled_from([1e-6, 1e-5, 2.5e-5, 1e-4, 1.25e-4, 2.5e-4, 5e-4, 1e-3]) | st.floats(1e-6, 0.01))
def test_control_period_rule(rate, ts):
    fuzz_case()
    code, _, err = _run(["config", "--set", f"run.control_rate={rate!r}",
                                 "--set", f"plant.timestep={ts!r}", "--set", "sensor.rate=1",
                                 "--set", f"plant.equality_timeconst={max(2.5 * ts, 1e-5)!r}"])
    steps = 1 / rate / ts
    ok = round(steps) >= 1 and abs(steps - round(steps)) <= 1e-9 * round(steps)
    if ok:
        assert code == 0, err
    else:
        assert code == 2 and "run.control_rate" in err and err.count("\n") == 1, err


@settings(max_examples=examples(150))
@given(p=st.lists(st.floats(-1.5, 1.5, allow_nan=False) | st.sampled_from([-1.0, 1.0, 0.0, 0.5]),
                  min_size=2, max_size=2),
       measurement=st.sampled_from(["timing", "timing+impulse"]))
def test_pole_rule(p, measurement):
    fuzz_case()
    code, _, err = _run(["config", "--set", f"observer.poles={json.dumps(p)}",
                                 "--set", f"observer.measurement={measurement}"])
    inside = all(abs(z) < 1 for z in p)
    distinct = p[0] != p[1] or measurement == "timing+impulse"
    if inside and distinct:
        assert code == 0, err
    else:
        assert code == 2 and "observer.poles" in err and err.count("\n") == 1, err
