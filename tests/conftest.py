"""pytest set-up shared by the tests: the hypothesis profiles and the count of generated cases.

Profiles (``HYPOTHESIS_PROFILE``, default ``ci``):

- ``ci``: derandomised (the same cases on every run, so CI is reproducible), no example
  database written, no deadline (the first call of a numba kernel compiles it);
- ``dev``: random cases and 20x the examples (:func:`examples`), for hunting locally
  (``HYPOTHESIS_PROFILE=dev python -m pytest tests/test_fuzz_*.py``).

Every property test calls :func:`fuzz_case` once per generated case; the total is printed at
the end of the run ("hypothesis: N generated cases").
"""

from __future__ import annotations

import os

# MuJoCo picks its OpenGL backend when it is first imported, and many test modules import it
# before a rendering test runs; without a display, offscreen EGL is chosen here, as
# ``yoyo run --render`` does for itself before it imports MuJoCo.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

from hypothesis import HealthCheck, settings  # noqa: E402 (after the MUJOCO_GL choice)

settings.register_profile("ci", derandomize=True, database=None, deadline=None, print_blob=False,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("dev", deadline=None, suppress_health_check=[HealthCheck.too_slow])
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
settings.load_profile(PROFILE)


def examples(n: int) -> int:
    """The number of examples for a test that runs ``n`` in CI (20x with the dev profile)."""
    return n * (20 if PROFILE == "dev" else 1)

_CASES = {"n": 0}


def fuzz_case() -> None:
    """Count one generated case (called by the property tests)."""
    _CASES["n"] += 1


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    if _CASES["n"]:
        terminalreporter.write_line(f"hypothesis: {_CASES['n']} generated cases")
