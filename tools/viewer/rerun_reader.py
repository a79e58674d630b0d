"""Reading a Rerun recording (``.rrd``) back with the SDK's reader, for tests and figures.

:func:`read_recording` gives every entity's components as time-sorted columns (times in
simulated seconds on the ``sim_time`` timeline of :mod:`yoyo.tools.viewer.rerun_logger`);
:func:`scalar_series` picks one time series out of it.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from yoyo.tools.viewer.rerun_logger import TIMELINE

__all__ = ["read_recording", "scalar_series"]


def read_recording(path) -> dict:
    """Read a ``.rrd`` back with the SDK's reader: {entity path: {component: (times [s], values)}}.

    Static components have times None. Values are Python lists per row (one batch per row).
    """
    out: dict[str, dict] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        rb = chunk.to_record_batch()
        ent = out.setdefault(chunk.entity_path, {})
        names = rb.schema.names
        times = None
        if TIMELINE in names:
            times = rb.column(TIMELINE).cast("int64").to_numpy() * 1e-9
        for n in names:
            if n.startswith("rerun.") or n in (TIMELINE, "log_time"):
                continue
            vals = rb.column(n).to_pylist()
            old = ent.get(n)
            if old is None or old[0] is None:
                ent[n] = (times, vals)
            elif times is not None:
                ent[n] = (np.concatenate([old[0], times]), old[1] + vals)
    for ent in out.values():                     # sort every series by time
        for n, (tm, vals) in list(ent.items()):
            if tm is not None:
                o = np.argsort(tm, kind="stable")
                ent[n] = (tm[o], [vals[i] for i in o])
    return out


def scalar_series(data: dict, path: str) -> tuple[np.ndarray, np.ndarray]:
    """(times, values) of a Scalars entity read back by :func:`read_recording`."""
    tm, vals = data[path]["Scalars:scalars"]
    return tm, np.array([v[0] for v in vals], dtype=float)
