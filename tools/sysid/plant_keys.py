"""The config keys a plant calibration can fit: which, their units, their bounds, the checks.

The fitted quantities are ``yoyo.*`` and ``plant.*`` config keys of the full MuJoCo plant
(:data:`FITTABLE`). Each is fitted as the *factor* on its starting value, bounded by
:data:`FACTOR_BOUNDS` clipped to the key's config range (:func:`factor_bounds`).
"""

from __future__ import annotations

from yoyo.config import Config, ConfigError
from yoyo.tools.sysid.plant_recording import CalibrationError, Recording

__all__ = ["EFFECT_KEYS", "YOYO_KEYS", "FITTABLE", "KEY_UNITS", "FACTOR_BOUNDS", "check_keys",
           "key_value", "factor_bounds"]

#: The full plant's extra effects (the values the issue calls plausible guesses).
EFFECT_KEYS = ("plant.string_stiffness", "plant.string_damping", "plant.twist_stiffness",
               "plant.twist_damping", "plant.twist_coupling", "plant.wobble_stiffness",
               "plant.wobble_damping", "plant.coulomb_friction", "plant.mass_offset",
               "plant.transverse_inertia", "plant.initial_tilt")
#: Physical yo-yo keys the plant is built from that a drop can inform.
YOYO_KEYS = ("yoyo.m", "yoyo.r", "yoyo.l", "yoyo.l_w", "yoyo.J", "yoyo.J_s", "yoyo.e", "yoyo.c")
#: Every key a calibration accepts.
FITTABLE = YOYO_KEYS + EFFECT_KEYS
#: Keys of the two sections that are not properties of the yo-yo or have no effect on a drop.
_NOT_FITTED = {
    "yoyo.g": "gravity is not a property of the yo-yo (set yoyo.g in the config)",
    "yoyo.m_t": "the hand is clamped in a drop, its mass has no effect",
    "plant.timestep": "a solver setting, not a property of the yo-yo",
    "plant.equality_timeconst": "a solver setting, not a property of the yo-yo",
    "plant.preset": "a choice, not a number",
    "plant.swing": "a choice, not a number",
    "plant.switch": "a choice, not a number",
    "plant.hand_contact": "a switch, not a number",
}
#: The effect whose joint a key needs (the key does nothing when that value is 0).
_NEEDS = {"plant.string_damping": "plant.string_stiffness",
          "plant.twist_damping": "plant.twist_stiffness",
          "plant.twist_coupling": "plant.twist_stiffness",
          "plant.wobble_damping": "plant.wobble_stiffness",
          "plant.initial_tilt": "plant.wobble_stiffness",
          "plant.transverse_inertia": "plant.wobble_stiffness"}
#: Units of the keys, and of the release time t0 (for the table and the JSON).
KEY_UNITS = {"yoyo.m": "kg", "yoyo.r": "m", "yoyo.l": "m", "yoyo.l_w": "m", "yoyo.J": "kg m^2",
             "yoyo.J_s": "kg m^2", "yoyo.e": "N s/rad", "yoyo.c": "N m s/rad",
             "plant.string_stiffness": "N/m", "plant.string_damping": "N s/m",
             "plant.twist_stiffness": "N m/rad", "plant.twist_damping": "N m s/rad",
             "plant.twist_coupling": "-", "plant.wobble_stiffness": "N m/rad",
             "plant.wobble_damping": "N m s/rad", "plant.coulomb_friction": "N m",
             "plant.mass_offset": "m", "plant.transverse_inertia": "-", "plant.initial_tilt": "rad",
             "t0": "s"}
#: Bounds of each factor on the starting value (then clipped to the key's config range).
FACTOR_BOUNDS = (0.2, 5.0)


def check_keys(cfg: Config, keys: list[str], recording: Recording | None = None) -> None:
    """Raise :class:`~yoyo.tools.sysid.plant_recording.CalibrationError` (argument ``keys``)
    for a key a calibration cannot fit (one line, what is allowed): unknown, outside ``yoyo.*``
    / ``plant.*``, not a number, a solver setting, an effect that is switched off, a zero
    starting value, ``yoyo.m`` without a force log."""
    allowed = ", ".join(FITTABLE)

    def bad(reason: str) -> CalibrationError:
        return CalibrationError(f"keys: {reason}", "keys")
    if not keys:
        raise bad(f"no keys given; allowed {allowed}")
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise bad(f"{dup!r} given twice; give each key once, comma-separated")
    flat = cfg.to_dict()
    for k in keys:
        section, _, name = k.partition(".")
        if section not in ("yoyo", "plant"):
            raise bad(f"{k!r} is not a plant key: calibrate fits yoyo.* and plant.* keys of the "
                      f"MuJoCo plant (model.params.* is the observer's model: `yoyo identify`); "
                      f"allowed {allowed}")
        if name not in flat[section]:
            raise bad(f"unknown key {k!r}; allowed {allowed}")
        if k in _NOT_FITTED:
            raise bad(f"{k!r} cannot be fitted ({_NOT_FITTED[k]}); allowed {allowed}")
        if k not in FITTABLE:
            raise bad(f"{k!r} cannot be fitted; allowed {allowed}")
        if k in EFFECT_KEYS and cfg.plant.preset == "analytic-equivalent":
            raise bad(f"{k!r} has no effect with plant.preset=analytic-equivalent (every extra "
                      f"effect is off); use plant.preset=full")
        need = _NEEDS.get(k)
        if need and key_value(cfg, need) == 0.0:
            raise bad(f"{k!r} has no effect with {need}=0 (that effect is off); fit {need} too or "
                      f"give it a nonzero starting value")
        if k in ("yoyo.J_s", "yoyo.c") and cfg.plant.swing == "held":
            raise bad(f"{k!r} has no effect with plant.swing=held")
        if key_value(cfg, k) == 0.0:
            raise bad(f"{k!r} is 0 in the config (the effect is off): the fit scales the starting "
                      f"value, give one: {k}=VALUE (> 0)")
        if k == "yoyo.m" and recording is not None and recording.channel("force") is None:
            raise bad("yoyo.m cannot be identified from the motion alone (it cancels from y(t)): "
                      "add a force log or leave yoyo.m out")


def key_value(cfg: Config, key: str) -> float:
    """The value of config key ``key`` (``'section.name'``) in ``cfg`` [the key's unit]."""
    section, _, name = key.partition(".")
    return float(getattr(getattr(cfg, section), name))


def factor_bounds(cfg: Config, key: str) -> tuple[float, float]:
    """:data:`FACTOR_BOUNDS`, shrunk into the key's config range (checked through the config
    itself) [-]."""
    v0 = key_value(cfg, key)
    out = []
    for b in FACTOR_BOUNDS:
        f = b
        for _ in range(40):
            try:
                cfg.with_overrides({key: f * v0})
                break
            except ConfigError:
                f = 1.0 + 0.5 * (f - 1.0)
        out.append(f)
    lo, hi = sorted(out)
    return lo, hi
