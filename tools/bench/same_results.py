"""Issue 20's "same results" check: a run's own calibration as a fixed overlay, and two run
JSONs compared byte for byte.

A speed-up must not move a number. The drop calibration is replaced by what it found, so that
what is compared is the loop itself::

    yoyo run --duration 120 --no-rerun --json cal.json            # on the code before the change
    python -m yoyo.tools.bench.same_results overlay cal.json fixed.yaml
    yoyo run --duration 120 --no-rerun --config fixed.yaml --json before.json
    # ... and on the code after it:
    yoyo run --duration 120 --no-rerun --config fixed.yaml --json after.json
    python -m yoyo.tools.bench.same_results compare before.json after.json

``compare`` prints, for ``bottoms``, ``apexes`` and ``summary``, whether their JSON text is
identical, and exits 1 if one is not.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

__all__ = ["overlay", "compare", "KEYS"]

#: The parts of the run JSON that must not change.
KEYS = ("bottoms", "apexes", "summary")


def overlay(run_json: dict) -> str:
    """The YAML overlay that makes a run believe its calibration without making it: the
    identified model parameters, the structure, α0 and the sensor offset, with
    ``observer.calibration: none``. Floats are written with ``repr`` (exact round trip)."""
    cal = run_json.get("calibration")
    if not cal or cal.get("status") != "accepted":
        raise ValueError("the run JSON has no accepted calibration to fix")
    lines = ["model:", f"  variant: {cal['variant']}", "  params:"]
    lines += [f"    {k}: {v['value']!r}" for k, v in cal["params"].items()]
    lines += ["control:", f"  alpha0: {cal['alpha0']!r}", "observer:", "  calibration: none",
              f"  force_offset: {cal['force_offset']!r}"]
    return "\n".join(lines) + "\n"


def compare(a: dict, b: dict) -> dict[str, bool]:
    """{key: the JSON text of a[key] and b[key] is identical} for :data:`KEYS`."""
    return {k: json.dumps(a.get(k)) == json.dumps(b.get(k)) for k in KEYS}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    usage = ("usage: python -m yoyo.tools.bench.same_results overlay RUN.json OUT.yaml | "
             "compare A.json B.json")
    if len(args) != 3 or args[0] not in ("overlay", "compare"):
        print(usage, file=sys.stderr)
        return 2
    try:
        first = json.loads(Path(args[1]).read_text())
        if args[0] == "overlay":
            Path(args[2]).write_text(overlay(first))
            return 0
        same = compare(first, json.loads(Path(args[2]).read_text()))
    except (OSError, ValueError, KeyError) as exc:
        print(f"same_results: {args[0]}: {exc}", file=sys.stderr)
        return 2
    for k, ok in same.items():
        print(f"{k}: {'identical' if ok else 'DIFFERENT'}")
    return 0 if all(same.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
