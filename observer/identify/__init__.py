"""Identification of the analytic model's parameters from a force log or motion capture."""

from yoyo.observer.identify.fit import *  # noqa: F401,F403  (skeleton: split in progress)
from yoyo.observer.identify.fit import _jacobian  # noqa: F401
