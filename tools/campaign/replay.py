"""``yoyo campaign replay``: re-run one stored scenario with a Rerun recording.

The scenario's config is rebuilt from the campaign's stored base and the scenario's overrides
and seed, exactly as its worker built it; the metrics of the new run come from the same
:func:`~yoyo.tools.campaign.metrics.scenario_metrics` and are compared, value for value, with
the stored row.
"""

from __future__ import annotations

from yoyo.tools.campaign.metrics import METRIC_COLUMNS, scenario_metrics
from yoyo.tools.campaign.spec import code_version, scenario_config

__all__ = ["replay", "run_recorded", "find_scenario"]


def run_recorded(args, cfg, duration: float, plant: str) -> dict:
    """One closed-loop run with the Rerun recording of ``yoyo run`` (``args``: the Rerun flags
    of :func:`yoyo.tools.viewer.rerun_sink.add_arguments`; ``--no-rerun``: no recording)."""
    from yoyo.control.loop import run_closed_loop
    from yoyo.tools.viewer.rerun_sink import finish_run, start_run

    logger = start_run(args, cfg, "replay")
    res = run_closed_loop(cfg, duration, plant=plant, progress=False, logger=logger)
    finish_run(logger, res)
    return res


def find_scenario(store, text: str) -> dict:
    """The plan row of the scenario whose id is ``text`` or starts with it (unique)."""
    from yoyo.files import UsageError

    row = store.scenario(text)
    if row is not None:
        return row
    ids = [r[0] for r in store.conn.execute("SELECT id FROM scenarios WHERE id LIKE ? ORDER BY idx",
                                            (text.replace("%", "").replace("_", "") + "%",))]
    if len(ids) != 1:
        raise UsageError(f"SCENARIO_ID {text!r}: " + ("no such scenario in this campaign" if not ids
                         else f"matches {len(ids)} scenarios, give more digits"))
    return store.scenario(ids[0])


def replay(store, scenario_id: str, args) -> dict:
    """Re-run one scenario of ``store`` and compare its metrics with the stored row.

    Returns the JSON result: ``id``, ``overrides``, ``seed``, ``stored`` and ``replayed``
    metrics, ``identical`` (None if the scenario has no stored row), ``differences``, ``rrd``,
    ``exit_code`` (1 when the metrics differ).
    """
    meta = store.meta()
    sc = find_scenario(store, scenario_id)
    cfg = scenario_config(meta["base"], sc["overrides"], sc["seed"])
    same_code = meta["code_version"] == code_version()
    if not same_code:
        print(f"note: the code changed since this campaign ran (code version {meta['code_version']} "
              f"-> {code_version()}): the metrics may differ")
    if getattr(args, "rrd", None) is None and not getattr(args, "no_rerun", False):
        args.rrd = str(store.directory / f"replay-{sc['id']}.rrd")      # default: beside the table
    res = run_recorded(args, cfg, sc["duration"], sc["plant"])
    new = scenario_metrics(res)
    stored_row = store.result(sc["id"])
    names = [c for c, _, _ in METRIC_COLUMNS]
    stored = None if stored_row is None or stored_row["status"] is None else \
        {c: stored_row[c] for c in names}
    diffs = {} if stored is None else {c: {"stored": stored[c], "replayed": new[c]}
                                       for c in names if stored[c] != new[c]}
    identical = None if stored is None else not diffs
    shown = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                      for k, v in sc["overrides"].items())
    print(f"scenario {sc['id']} ({shown or 'base'}; seed {sc['seed']}, {sc['duration']:g} s): "
          f"{new['status']}" + (f" ({new['reason']})" if new["reason"] else ""))
    if identical is None:
        print("  no stored result to compare with (the scenario has not run yet)")
    elif identical:
        print(f"  metrics identical to the stored row ({len(names)} values)")
    else:
        for c, d in diffs.items():
            print(f"  differs: {c}: stored {d['stored']!r}, replayed {d['replayed']!r}")
    return {"id": sc["id"], "overrides": sc["overrides"], "seed": sc["seed"],
            "duration": sc["duration"], "plant": sc["plant"], "stored": stored, "replayed": new,
            "identical": identical, "differences": diffs, "same_code_version": same_code,
            "rrd": res.get("rrd"), "exit_code": 1 if identical is False else 0}
