"""The impulsive Luenberger observer (paper §III)."""

from yoyo.observer.ilo.luenberger import ImpulsiveLuenbergerObserver, ObserverUpdate, observer_gain

__all__ = ["ImpulsiveLuenbergerObserver", "ObserverUpdate", "observer_gain"]
