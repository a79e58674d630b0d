"""``yoyo soak``: the default closed loop for a long time, with its memory use watched.

Runs :func:`yoyo.control.loop.run_closed_loop` (no recording) for ``--duration`` simulated
seconds, samples the process's resident set size (RSS, from ``/proc/self/status``) at the start,
every ``--sample`` simulated seconds and at the end, and fails (exit code 1) if the run does not
stay ``ok``, bounces fewer than ``--min-bounces`` times, or the RSS grows by more than the bound.

The bound is ``--rss-bound`` MB (default :data:`DEFAULT_BOUND_MB`) above the RSS after the first
``--warmup`` simulated seconds (imports, compiled kernels and the first allocations are in by
then): the loop's per-tick state is fixed in size, so what grows is only what it records per
event (bottoms, apexes, observer updates) and per tick (the hand-encoder history).
"""

from __future__ import annotations

import resource
import time

from yoyo.config import Config
from yoyo.control.hooks import Hook
from yoyo.files import UsageError
from yoyo.tools.cli.args import int_range, positive_float

HELP = "long closed-loop run with its memory use (RSS) at the start and the end"

#: default bound on RSS growth after the warm-up [MB]
DEFAULT_BOUND_MB = 16.0


def rss_mb() -> float:
    """Resident set size of this process [MB] (VmRSS; the peak from getrusage if unreadable)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class _MemoryWatch(Hook):
    """A closed-loop hook that samples the RSS every ``every`` simulated seconds."""

    def __init__(self, every: float, warmup: float):
        self.every, self.warmup = every, warmup
        self.samples: list[tuple[float, float, float]] = []     # (sim t [s], wall [s], RSS [MB])
        self.after_warmup: float | None = None
        self._next = 0.0
        self._t0 = time.perf_counter()

    def after_step(self, loop) -> None:
        t = loop.plant.time
        if t >= self._next:
            self._next += self.every
            self.samples.append((t, time.perf_counter() - self._t0, rss_mb()))
        if self.after_warmup is None and t >= self.warmup:
            self.after_warmup = rss_mb()


def add_arguments(p) -> None:
    p.add_argument("--duration", type=positive_float("--duration", hi=86400.0), default=900.0,
                   metavar="S", help="simulated time [s] (default 900: ~1100 bounces)")
    p.add_argument("--min-bounces", type=int_range("--min-bounces", 0, 10 ** 7), default=1000,
                   metavar="N", help="fail unless the run reaches N bottoms (default 1000)")
    p.add_argument("--rss-bound", type=positive_float("--rss-bound", "MB"), default=DEFAULT_BOUND_MB,
                   metavar="MB",
                   help=f"allowed RSS growth after the warm-up [MB] (default {DEFAULT_BOUND_MB:g})")
    p.add_argument("--warmup", type=positive_float("--warmup"), default=20.0, metavar="S",
                   help="simulated time before the reference RSS is taken [s] (default 20)")
    p.add_argument("--sample", type=positive_float("--sample"), default=50.0, metavar="S",
                   help="RSS sample interval [s of simulated time] (default 50)")


def run(args, cfg: Config) -> dict:
    from yoyo.control.loop import run_closed_loop

    if args.warmup >= args.duration:
        raise UsageError(f"--warmup {args.warmup:g} must be shorter than --duration {args.duration:g}")
    rss_start = rss_mb()
    watch = _MemoryWatch(args.sample, args.warmup)
    t0 = time.perf_counter()
    res = run_closed_loop(cfg, args.duration, plant="mujoco", progress=False, logger=watch)
    wall = time.perf_counter() - t0
    rss_end = rss_mb()
    ref = watch.after_warmup if watch.after_warmup is not None else rss_start
    growth = rss_end - ref
    bounces = res["summary"]["bounces"]
    ok = res["status"] == "ok" and bounces >= args.min_bounces and growth <= args.rss_bound
    out = {"status": res["status"], "reason": res["reason"], "duration": args.duration,
           "bounces": bounces, "wall_time": wall, "rss_start_mb": rss_start,
           "rss_after_warmup_mb": ref, "rss_end_mb": rss_end, "rss_growth_mb": growth,
           "rss_bound_mb": args.rss_bound, "rss_samples": watch.samples,
           "summary": res["summary"], "exit_code": 0 if ok else 1}
    print(f"soak: {args.duration:g} s simulated in {wall:.1f} s wall, status {res['status']}"
          + (f" ({res['reason']})" if res["reason"] else "") + f", {bounces} bounces")
    print(f"  RSS start {rss_start:.1f} MB, after {args.warmup:g} s {ref:.1f} MB, end {rss_end:.1f} MB: "
          f"growth {growth:+.1f} MB (bound {args.rss_bound:g} MB)")
    print("  " + ("ok" if ok else "FAILED"))
    return out
