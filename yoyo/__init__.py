"""yoyo-twin: a digital twin of a robotic yo-yo doing the gravity-pull, controlled blind.

Subpackages (each a folder at the repository root, mapped under this one namespace so that
nothing installs a top-level ``control`` package):

- ``yoyo.observer``: the analytic projection-method model and the impulsive Luenberger observer;
- ``yoyo.control``: the energy-based controller;
- ``yoyo.twin``: the MuJoCo plant (model file in ``yoyo.models``);
- ``yoyo.tools``: the ``yoyo`` command line, Rerun logging, benchmarks, campaigns.
"""

__version__ = "0.1.0"

from yoyo import moved as _moved_paths  # noqa: E402  (old module paths, with a DeprecationWarning)

_moved_paths.install()
