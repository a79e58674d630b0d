"""``yoyo bench``: performance ratios, each measured side by side in one run (DESIGN §5, §7)."""

from __future__ import annotations

HELP = "measure the performance ratios (side by side, same process)"


def add_arguments(p) -> None:
    from yoyo.tools.cli.args import int_range

    p.add_argument("--repeat", type=int_range("--repeat", 1, 100), default=3,
                   help="repetitions per timing (best of; 1..100)")


def run(args, cfg) -> dict:
    from yoyo.tools.bench import registry as benchmarks

    result = benchmarks.run_all(cfg, repeat=args.repeat)
    keys = [*result["ratios"], *result.get("costs", {}), *result.get("errors", {})]
    w = max(map(len, keys), default=28) + 1
    for key, val in result["ratios"].items():
        print(f"{key:<{w}} {val:10.3f}")
    for key, val in result.get("costs", {}).items():
        print(f"{key:<{w}} {val:10.3e} " + ("µs" if key.endswith("_us") else "s"))
    for key, val in result.get("errors", {}).items():
        print(f"{key:<{w}} {val:10.3e}")
    for key, why in result.get("skipped", {}).items():
        print(f"skipped {key}: {why}")
    return result
