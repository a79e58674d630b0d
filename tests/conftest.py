"""Test-session settings.

MuJoCo picks its OpenGL backend when it is first imported, and many test modules import it before
a rendering test runs; without a display, offscreen EGL is chosen here, as ``yoyo run --render``
does for itself before it imports MuJoCo.
"""

import os

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"
