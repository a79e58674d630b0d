"""The MuJoCo plant (``yoyo.twin``): model building, the Plant, simulation, benchmarks.

MuJoCo picks its OpenGL backend when it is imported; on a machine without a display (no
``DISPLAY``) and no choice made, offscreen EGL is selected here so that rendering works.
"""

import os as _os

if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"
