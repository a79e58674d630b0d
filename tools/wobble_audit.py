"""The wobble energy budget of a closed-loop run (docs/wobble.md): where the tilt/twist energy
comes from, per generalised force, and the phase switches' share.

    python -m yoyo.tools.wobble_audit DURATION [dotted.key=value ...]

prints the run's status and the work [J] booked by :class:`yoyo.twin.diagnostics.energy_budget.WobbleAudit`.
"""

from __future__ import annotations

import sys

from yoyo.config import load_config
from yoyo.control.loop import ClosedLoop
from yoyo.twin.diagnostics.energy_budget import WobbleAudit


def audit_run(duration: float, overrides: list[str]) -> tuple[object, WobbleAudit]:
    """(RunResult, WobbleAudit) of ``duration`` s of the default closed loop with ``overrides``."""
    loop = ClosedLoop.from_config(load_config(None, overrides), "mujoco")
    audit = WobbleAudit(loop.plant)
    loop.plant.step = audit.step
    return loop.run(duration), audit


def main(argv: list[str]) -> int:
    result, a = audit_run(float(argv[0]), argv[1:])
    print(f"status {result.status} at t = {result.t_end:.3f} s, {len(result.truth_bottoms)} bottoms")
    print(f"E_w start {a.E_start:.3e} J, end {a.energy():.3e} J, residual {a.residual:+.2e} J")
    for k, v in sorted(a.work.items(), key=lambda kv: -abs(kv[1])):
        print(f"  {k:18s} {v:+.3e} J")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
