"""The module paths before the 0.2 layout, kept importable with a DeprecationWarning.

``import yoyo.tools.closed_loop`` (and ``python -m yoyo.tools.rerun_figure``) keep working: a
finder on ``sys.meta_path`` answers each old name with the module at its new path and warns once.
CHANGELOG.md lists the same table.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

#: old dotted module path -> new one
MOVED = {
    "yoyo.observer.events": "yoyo.observer.analytic.events",
    "yoyo.observer.fast": "yoyo.observer.analytic.compiled",
    "yoyo.observer.linearize": "yoyo.observer.analytic.linearize",
    "yoyo.observer.model": "yoyo.observer.analytic.dynamics",
    "yoyo.observer.propagator": "yoyo.observer.analytic.propagator",
    "yoyo.observer.simulate": "yoyo.observer.analytic.trajectory",
    "yoyo.tools.bench": "yoyo.tools.cli.cmd_bench",
    "yoyo.tools.bench_identify": "yoyo.tools.bench.bench_identify",
    "yoyo.tools.bench_loop": "yoyo.tools.bench.bench_loop",
    "yoyo.tools.benchmarks": "yoyo.tools.bench.registry",
    "yoyo.tools.calibrate": "yoyo.tools.sysid.plant_sysid",
    "yoyo.tools.calibrate_study": "yoyo.tools.sysid.plant_sysid_study",
    "yoyo.tools.calibration": "yoyo.control.drop_test",
    "yoyo.tools.campaign.bench": "yoyo.tools.bench.bench_campaign",
    "yoyo.tools.campaign.cli": "yoyo.tools.cli.cmd_campaign",
    "yoyo.tools.closed_loop": "yoyo.control.loop",
    "yoyo.tools.cmd_calibrate": "yoyo.tools.cli.cmd_calibrate",
    "yoyo.tools.cmd_config": "yoyo.tools.cli.cmd_config",
    "yoyo.tools.cmd_identify": "yoyo.tools.cli.cmd_identify",
    "yoyo.tools.cmd_run": "yoyo.tools.cli.cmd_run",
    "yoyo.tools.cmd_simulate": "yoyo.tools.cli.cmd_simulate",
    "yoyo.tools.cmd_soak": "yoyo.tools.cli.cmd_soak",
    "yoyo.tools.cmd_verify": "yoyo.tools.cli.cmd_verify",
    "yoyo.tools.datalog": "yoyo.tools.logs.csv_logs",
    "yoyo.tools.faults": "yoyo.control.faults",
    "yoyo.tools.hooks": "yoyo.control.hooks",
    "yoyo.tools.rerun_cli": "yoyo.tools.viewer.rerun_sink",
    "yoyo.tools.rerun_figure": "yoyo.tools.viewer.rerun_figure",
    "yoyo.tools.rerun_log": "yoyo.tools.viewer.rerun_logger",
    "yoyo.tools.runlogs": "yoyo.tools.logs.run_logs",
    "yoyo.twin.analytic": "yoyo.twin.analytic_plant",
    "yoyo.twin.bench": "yoyo.tools.bench.bench_plant",
    "yoyo.twin.energy": "yoyo.twin.diagnostics.energy_budget",
    "yoyo.twin.model": "yoyo.twin.mjcf",
    "yoyo.twin.plant": "yoyo.twin.mujoco_plant",
    "yoyo.twin.simulate": "yoyo.twin.open_loop",
    "yoyo.twin.stability": "yoyo.twin.diagnostics.stability",
}


class MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds an old module path and loads the module at its new path in its place."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED:
            return None
        new = importlib.util.find_spec(MOVED[fullname])
        return importlib.util.spec_from_loader(fullname, self, origin=new.origin if new else None)

    def create_module(self, spec):
        new = MOVED[spec.name]
        warnings.warn(f"{spec.name} moved to {new}; the old path will be removed",
                      DeprecationWarning, stacklevel=2)
        return importlib.import_module(new)

    def exec_module(self, module):     # the new module is already executed
        pass

    def get_code(self, fullname):      # python -m OLD.PATH runs the new module's code
        new = MOVED[fullname]
        warnings.warn(f"{fullname} moved to {new}", DeprecationWarning, stacklevel=2)
        return importlib.util.find_spec(new).loader.get_code(new)


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.append(MovedModuleFinder())
