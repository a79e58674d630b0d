"""The impulsive Luenberger observer (paper §III)."""

from yoyo.observer.ilo.gaps import GapTracker
from yoyo.observer.ilo.luenberger import ImpulsiveLuenbergerObserver, ObserverUpdate, observer_gain

__all__ = ["GapTracker", "ImpulsiveLuenbergerObserver", "ObserverUpdate", "observer_gain"]
