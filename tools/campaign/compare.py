"""``yoyo campaign compare``: two robots on the same draws, scenario by scenario.

Two runs of one spec with different bases (``--set control.startup=fit``, another code
version) play the same yo-yos, sensors and faults with the same seeds: each scenario is a
pair. The right test of "does B succeed more often than A" is then McNemar's, on the
discordant pairs only (A ok and B lost, A lost and B ok): the scenarios both robots win or both
lose say nothing about the difference. A closed loop is chaotic enough that a small change of
the robot moves later fault draws and bottoms, so some 10% of the scenarios of a faults
campaign flip either way between two nearly equal robots (measured: docs/campaigns.md); two
success rates 3 points apart on 200 draws can be that noise, which this test tells.

The θ̇ error is compared on the scenarios ok in both, by the Wilcoxon signed-rank test of the
paired rms errors (``scipy.stats.wilcoxon``).
"""

from __future__ import annotations

import json
import math

import numpy as np
from scipy.stats import binomtest, wilcoxon

from yoyo.tools.campaign.store import Store, grid_subset

__all__ = ["compare", "CompareError", "mcnemar_p"]


class CompareError(ValueError):
    """Two campaigns that are not runs of the same plan, or with no scenario done in both."""


def mcnemar_p(a_only: int, b_only: int) -> float:
    """McNemar's exact two-sided p from the discordant pairs: the binomial test of ``a_only``
    successes in ``a_only + b_only`` trials at 1/2 (1 when there is no discordant pair)."""
    n = a_only + b_only
    return 1.0 if n == 0 else float(binomtest(a_only, n, 0.5).pvalue)


def _scenarios(store: Store) -> dict[str, tuple[int, int, str]]:
    """{id: (idx, seed, overrides JSON)} of a campaign's scenarios (its plan)."""
    return {sid: (idx, seed, ov) for sid, idx, seed, ov in
            store.conn.execute("SELECT id, idx, seed, overrides FROM scenarios")}


def _done(store: Store, plan: dict[str, tuple[int, int, str]], only: dict[str, str]) -> dict[int, dict]:
    """{idx: row} of the scenarios with a stored result (not failed), ``only`` applied."""
    rows = store.rows()
    if only:
        rows = grid_subset(store.meta(), rows, {sid: json.loads(ov) for sid, (_, _, ov) in plan.items()},
                           only)
    return {plan[r["id"]][0]: r for r in rows if r["status"] not in (None, "failed")}


def _base_diff(a: dict, b: dict) -> dict[str, list]:
    """{key: [A's value, B's value]} of the flattened bases where they differ."""
    return {k: [a.get(k), b.get(k)] for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)}


def _errors(pairs: list[tuple[dict, dict]]) -> dict:
    """The paired rms θ̇ errors of the scenarios ok in both: medians and the signed-rank p."""
    both = [(ra["theta_dot_error_rms"], rb["theta_dot_error_rms"]) for ra, rb in pairs
            if ra["status"] == "ok" and rb["status"] == "ok"
            and ra["theta_dot_error_rms"] is not None and rb["theta_dot_error_rms"] is not None]
    if not both:
        return {"n": 0, "median_A": None, "median_B": None, "median_B_minus_A": None, "wilcoxon_p": None}
    ea, eb = np.array(both).T
    d = eb - ea
    p = 1.0 if not np.any(d) else float(wilcoxon(eb, ea).pvalue)
    return {"n": len(both), "median_A": float(np.median(ea)), "median_B": float(np.median(eb)),
            "median_B_minus_A": float(np.median(d)), "wilcoxon_p": p}


def _one_sided(done_x: dict[int, dict], done_y: dict[int, dict], common: list[int]) -> list[dict]:
    """The pairs ok in x and not in y: their idx, id and y's loss class (or status)."""
    return [{"idx": i, "id": done_x[i]["id"], "other": done_y[i]["loss_class"] or done_y[i]["status"]}
            for i in common if done_x[i]["status"] == "ok" and done_y[i]["status"] != "ok"]


def compare(store_a: Store, store_b: Store, only: dict[str, str] | None = None) -> dict:
    """Pair the scenarios of two runs of one plan and compare their outcomes.

    Returns ``n`` (scenarios done in both), ``ok_A``, ``ok_B``, ``A_only`` / ``B_only`` (the
    discordant pairs: ok in that one, not in the other, each with its idx, id and the other's
    loss class), ``mcnemar_p``, ``error`` (:func:`_errors`), ``differ`` (the base keys that
    differ) and both code versions.

    Raises
    ------
    CompareError
        The two are not the same scenarios (seeds and overrides by index), or none is done in both.
    """
    only = only or {}
    scen_a, scen_b = _scenarios(store_a), _scenarios(store_b)
    plan_a, plan_b = ({idx: (seed, ov) for idx, seed, ov in sc.values()} for sc in (scen_a, scen_b))
    if plan_a.keys() != plan_b.keys():
        raise CompareError(f"not the same plan: {len(plan_a)} and {len(plan_b)} scenarios; compare two "
                           f"runs of one spec")
    for i in sorted(plan_a):
        if plan_a[i] != plan_b[i]:
            raise CompareError(f"not the same plan: scenario {i} has other draws or another seed; "
                               f"compare two runs of one spec")
    done_a, done_b = _done(store_a, scen_a, only), _done(store_b, scen_b, only)
    common = sorted(done_a.keys() & done_b.keys())
    if not common:
        raise CompareError("no scenario is done in both campaigns")
    pairs = [(done_a[i], done_b[i]) for i in common]
    a_only, b_only = _one_sided(done_a, done_b, common), _one_sided(done_b, done_a, common)
    meta_a, meta_b = store_a.meta(), store_b.meta()
    return {"name": meta_a["name"], "n": len(common), "only": only,
            "ok_A": sum(ra["status"] == "ok" for ra, _ in pairs),
            "ok_B": sum(rb["status"] == "ok" for _, rb in pairs),
            "A_only": a_only, "B_only": b_only, "mcnemar_p": mcnemar_p(len(a_only), len(b_only)),
            "error": _errors(pairs), "differ": _base_diff(meta_a["base"], meta_b["base"]),
            "code_version": [meta_a["code_version"], meta_b["code_version"]]}


def _pct(x: float | None) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{100 * x:.2f}%"


def summary_lines(res: dict) -> list[str]:
    """The terminal summary of :func:`compare`."""
    n = res["n"]
    differ = ", ".join(f"{k} {a!r} -> {b!r}" for k, (a, b) in res["differ"].items()) or "nothing"
    cv = res["code_version"]
    e = res["error"]
    lines = [f"campaign {res['name']}: A against B on the {n} scenarios done in both",
             f"  the bases differ in: {differ}" + ("" if cv[0] == cv[1] else
                                                    f"; code versions {cv[0]} / {cv[1]}"),
             f"  ok: A {res['ok_A']} ({res['ok_A'] / n:.1%}), B {res['ok_B']} ({res['ok_B'] / n:.1%});"
             f" A ok and B not: {len(res['A_only'])}, B ok and A not: {len(res['B_only'])};"
             f" McNemar exact p = {res['mcnemar_p']:.3g}",
             f"  rms θ̇ error of the {e['n']} ok in both: median A {_pct(e['median_A'])}, "
             f"B {_pct(e['median_B'])}" + ("" if e["wilcoxon_p"] is None else
                                          f"; Wilcoxon signed-rank p = {e['wilcoxon_p']:.3g}")]
    for key, who, other in (("A_only", "A ok, B not", "B"), ("B_only", "B ok, A not", "A")):
        if res[key]:
            lines.append(f"  {who}: " + ", ".join(f"{d['idx']} ({other}: {d['other']})" for d in res[key]))
    return lines
