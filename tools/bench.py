"""``yoyo bench``: performance ratios, each measured side by side in one run (DESIGN §5, §7)."""

from __future__ import annotations

HELP = "measure the performance ratios (side by side, same process)"


def add_arguments(p) -> None:
    p.add_argument("--repeat", type=int, default=3, help="repetitions per timing (best of)")


def run(args, cfg) -> dict:
    from yoyo.tools import benchmarks

    result = benchmarks.run_all(cfg, repeat=args.repeat)
    for key, val in result["ratios"].items():
        print(f"{key:<28} {val:8.3f}")
    for key, val in result.get("costs", {}).items():
        print(f"{key:<28} {val:10.3e} s")
    return result
