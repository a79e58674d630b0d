"""The true yo-yo changing while it plays: the ``drift.*`` config section.

A drift is ground truth, like a fault, but on the plant itself: :class:`Drift`, a
:class:`~yoyo.control.hooks.Hook` of the closed loop, writes the drifted parameters into the
MuJoCo plant in place after every tick (:meth:`MujocoPlant.set_spin_friction
<yoyo.twin.mujoco_plant.MujocoPlant.set_spin_friction>`, ``set_coulomb_friction``,
``set_string_length``), and records them (the run JSON's ``drift``; Rerun's ``real/params/...``).
The robot never reads them. Times are the closed loop's (0 at the throw), in s.

=========================  ===================================================================
key                        the true parameter at time t
=========================  ===================================================================
``friction_rate`` ρ_e       e(t) = e₀ (1 + ρ_e t / 60 s) (1 + ``friction_step`` once t ≥
                            ``friction_step_time``)
``coulomb_step`` s_c        c(t) = c₀ (1 + s_c once t ≥ ``coulomb_step_time``), c₀ =
                            ``plant.coulomb_friction``
``string_rate`` ρ_l         l(t) = l₀ (1 + ρ_l t / 60 s), taken up at each apex outside the
                            transition (the plant's ``set_string_length``)
=========================  ===================================================================

Nothing is random: the same config gives the same truth.
"""

from __future__ import annotations

from yoyo.config import Config, ConfigError
from yoyo.control.hooks import Hook

__all__ = ["Drift", "drifted", "drift_hooks", "is_drifting", "check_plant", "DRIFT_RECORD_PERIOD"]

#: the run JSON's ``drift`` samples the true parameters this often [s] (and at every step)
DRIFT_RECORD_PERIOD = 1.0


def is_drifting(cfg: Config) -> bool:
    """Whether ``cfg.drift`` changes anything."""
    d = cfg.drift
    return any((d.friction_rate, d.friction_step, d.coulomb_step, d.string_rate))


def drifted(cfg: Config, t: float) -> dict[str, float]:
    """The true drifting parameters at time t [s]: ``e`` [N s/rad], ``coulomb_friction`` [N m]
    and ``l`` [m] (the table of the module docstring; ``l`` as asked, before the plant takes it
    up at the next apex)."""
    d, y = cfg.drift, cfg.yoyo
    minutes = t / 60.0
    e = y.e * max(0.0, 1.0 + d.friction_rate * minutes)
    if d.friction_step and t >= d.friction_step_time:
        e *= 1.0 + d.friction_step
    c = cfg.plant.coulomb_friction
    if d.coulomb_step and t >= d.coulomb_step_time:
        c *= 1.0 + d.coulomb_step
    return {"e": e, "coulomb_friction": c, "l": y.l * (1.0 + d.string_rate * minutes)}


class Drift(Hook):
    """Writes :func:`drifted` into the plant after every tick and keeps its record.

    :attr:`record` holds the plant's own parameters (what it runs with:
    :meth:`MujocoPlant.params <yoyo.twin.mujoco_plant.MujocoPlant.params>`), sampled every
    :data:`DRIFT_RECORD_PERIOD` s and just after each step, as lists ``t``, ``e``,
    ``coulomb_friction``, ``l``.
    """

    def __init__(self, cfg: Config):
        self.cfg = cfg
        d = cfg.drift
        self._steps = [ts for s, ts in ((d.friction_step, d.friction_step_time),
                                        (d.coulomb_step, d.coulomb_step_time)) if s]
        self.record: dict[str, list[float]] = {"t": [], "e": [], "coulomb_friction": [], "l": []}
        self._next_sample = 0.0
        self._t = -1.0                     # the time of the last tick [s]
        self._applied: dict[str, float] = {}

    def start(self, loop) -> None:
        check_plant(loop.plant)
        self.record = {k: [] for k in self.record}
        self._next_sample = 0.0
        self._t = -1.0
        self._applied = {}
        self.after_step(loop)

    def after_step(self, loop) -> None:
        plant = loop.plant
        t = plant.time
        now = drifted(self.cfg, t)
        a = self._applied
        if now["e"] != a.get("e"):
            plant.set_spin_friction(now["e"])
        if now["coulomb_friction"] != a.get("coulomb_friction"):
            plant.set_coulomb_friction(now["coulomb_friction"])
        if now["l"] != a.get("l"):
            plant.set_string_length(now["l"])
        stepped = any(self._t < ts <= t for ts in self._steps) and self._t >= 0.0
        self._applied, self._t = now, t
        if t >= self._next_sample or stepped:
            self._sample(t, plant.params())
            self._next_sample = t + DRIFT_RECORD_PERIOD

    def _sample(self, t: float, params: dict[str, float]) -> None:
        self.record["t"].append(float(t))
        for k in ("e", "coulomb_friction", "l"):
            self.record[k].append(float(params[k]))

    def finish(self, loop, result) -> None:
        self._sample(loop.plant.time, loop.plant.params())
        result.drift = self.record


def check_plant(plant) -> None:
    """Raise :class:`~yoyo.config.ConfigError` (one line) unless ``plant`` can change its yo-yo."""
    for name in ("set_spin_friction", "set_coulomb_friction", "set_string_length", "params"):
        if not hasattr(plant, name):
            raise ConfigError(f"drift: the {plant.name} plant cannot change its yo-yo during a run, "
                              f"allowed only with the mujoco plant")


def drift_hooks(cfg: Config) -> list[Hook]:
    """[:class:`Drift`] when ``cfg.drift`` changes anything, else []."""
    return [Drift(cfg)] if is_drifting(cfg) else []
