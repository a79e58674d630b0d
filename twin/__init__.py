"""The plants (``yoyo.twin``): the :class:`~yoyo.twin.base.Plant` protocol, the MuJoCo plant and
the analytic one, the force sensor, open-loop simulation and benchmarks.

Importing this package imports nothing heavy: :mod:`yoyo.twin.mujoco_plant` (MuJoCo) only when a
MuJoCo plant is built, so the analytic plant runs without MuJoCo.
"""
