"""Performance ratios for ``yoyo bench`` (DESIGN §5, §7): each measured side by side, one process.

These 2-core machines are noisy, so every speed figure is a ratio to a baseline timed in the same
run (best of ``repeat`` for both), and absolute costs are reported only as costs. Tests never
assert on wall time.

A benchmark is a function ``bench(cfg, repeat) -> dict`` returning a partial result with any of
the keys ``ratios`` (name -> float), ``costs`` (name -> seconds), ``errors`` (name -> float, with
the unit in the name), ``details`` (anything JSON-able) and ``skipped`` (name -> reason). They
are merged in :data:`BENCHES` order. Adding one is one line in :data:`BENCHES`: a function, or a
``"module:function"`` string imported only when the bench runs (a module that does not exist yet
shows up under ``skipped`` with the reason instead of breaking the command).
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable

from yoyo.config import Config

__all__ = ["BENCHES", "run_all", "best_of", "best_interleaved"]


def best_of(fn: Callable[[], object], repeat: int) -> tuple[float, object]:
    """(best wall time over ``repeat`` calls [s], the last result)."""
    best, out = float("inf"), None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def best_interleaved(fa, fb, repeat: int) -> tuple[float, float]:
    """Best wall time of each of two loops, run alternately (a slow spell of this shared
    machine then hits both alike). Shared by every side-by-side ratio of ``yoyo bench``."""
    ta = tb = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fa()
        ta = min(ta, time.perf_counter() - t0)
        t0 = time.perf_counter()
        fb()
        tb = min(tb, time.perf_counter() - t0)
    return ta, tb


#: The benchmarks `yoyo bench` runs, in order. One line per benchmark (see the module doc).
BENCHES: list[Callable[[Config, int], dict] | str] = [
    "yoyo.tools.bench.bench_model:analytic_vs_solve_ivp",  # analytic_vs_solve_ivp (issue 2)
    "yoyo.tools.bench.bench_model:phi_cost",               # phi_1s
    "yoyo.tools.bench.bench_plant:bench_plant",            # twin_vs_bare_mj_step (issue 3)
    "yoyo.tools.bench.bench_loop:bench_closed_loop",       # closed_loop_vs_plant (issue 4)
    "yoyo.tools.bench.bench_rerun:bench_rerun_logging",    # rerun_logging_slowdown (issue 5)
    "yoyo.tools.bench.bench_identify:bench_identify",      # identify_cost_in_simulations (issue 10)
    "yoyo.tools.bench.bench_campaign:bench_campaign",      # campaign_parallel_efficiency (issue 9)
]


def _resolve(entry) -> tuple[str, Callable[[Config, int], dict] | None, str]:
    if callable(entry):
        return entry.__name__, entry, ""
    modname, _, fname = entry.partition(":")
    try:
        return fname, getattr(importlib.import_module(modname), fname), ""
    except (ImportError, AttributeError) as exc:
        return fname or entry, None, f"{entry} not available ({exc})"


def run_all(cfg: Config, repeat: int = 3) -> dict:
    """Run every benchmark of :data:`BENCHES` and merge their partial results.

    Returns
    -------
    dict
        ``ratios`` (dimensionless, > 1 means faster than the baseline), ``costs`` [s],
        ``errors`` (unit in the key), ``details``, ``skipped`` (name -> reason).
    """
    result: dict = {"ratios": {}, "costs": {}, "errors": {}, "details": {}, "skipped": {},
                    "repeat": repeat}
    for entry in BENCHES:
        name, fn, why = _resolve(entry)
        part = fn(cfg, repeat) if fn is not None else {"skipped": {name: why}}
        for key, val in part.items():
            if isinstance(val, dict):
                result.setdefault(key, {}).update(val)
            else:
                result[key] = val
    return result
