"""The cost of the Rerun recording, measured side by side in one process: ``bench_rerun_logging(cfg)``.

``rerun_logging_slowdown`` is the closed loop's wall time with the
:class:`~yoyo.tools.viewer.rerun_logger.RunLogger` recording to a ``.rrd`` file over its wall
time without a recording (1 means free).
"""

from __future__ import annotations

import tempfile
import uuid
from pathlib import Path

import rerun as rr

from yoyo.control.loop import run_closed_loop
from yoyo.tools.bench.registry import best_interleaved
from yoyo.tools.viewer.rerun_logger import APP_ID, RATE_3D, RunLogger, blueprint
from yoyo.tools.viewer.rerun_sink import close_recording

__all__ = ["bench_rerun_logging"]


def bench_rerun_logging(cfg, repeat: int = 3, duration: float = 20.0, plant: str = "mujoco") -> dict:
    """``rerun_logging_slowdown``: closed-loop wall time with the Rerun logger / without.

    Same config and run length, side by side in one process, interleaved, best of
    ``max(repeat, 5)`` each; the logged run writes a real ``.rrd`` (temporary directory) and
    includes the final flush to disk. (10 s and best of 3 gave ratios from 0.98 to 1.30 on this
    shared machine; 20 s and best of 5 repeat within 1%.)
    """
    repeat = max(repeat, 5)
    # the logging's cost per simulated second: the self-calibration before a run logs nothing
    cfg = cfg.with_overrides({"observer.calibration": "none"})

    def bare():
        return run_closed_loop(cfg, duration, plant=plant)

    with tempfile.TemporaryDirectory() as tmp:
        sizes = []

        def logged():
            path = Path(tmp) / f"bench-{len(sizes)}.rrd"
            rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4())
            rec.set_sinks(rr.FileSink(str(path)), default_blueprint=blueprint())
            lg = RunLogger(rec, cfg)
            res = run_closed_loop(cfg, duration, plant=plant, logger=lg)
            lg.close(res)
            close_recording(rec)
            sizes.append(path.stat().st_size)
            return res

        bare()                                   # warm-up (imports, JIT caches)
        t_bare, t_log = best_interleaved(bare, logged, repeat)
    return {"ratios": {"rerun_logging_slowdown": t_log / t_bare},
            "costs": {"closed_loop_without_rerun": t_bare, "closed_loop_with_rerun": t_log},
            "details": {"rerun_logging_slowdown": {"duration_s": duration, "plant": plant,
                                                   "rrd_bytes": sizes[-1] if sizes else None,
                                                   "rate_3d_hz": RATE_3D}}}
