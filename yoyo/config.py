"""Configuration: one frozen dataclass per section, loaded from YAML, every value checked.

The shipped default is TABLE II of Kojima & Iwase (``yoyo/configs/table2.yaml``), in SI units.
A config is built from that file (or another), then from repeatable ``--set dotted.key=value``
overrides. Unknown keys are rejected and every value is range-checked; a bad value raises
:class:`ConfigError` whose one-line message names the dotted key and what is allowed.

Derived quantities (``r_s``, ``theta_b``) are properties of :class:`YoyoParams`, never stored.

This module is a leaf: it imports nothing else from the package.
"""

from __future__ import annotations

import dataclasses
import math
import reprlib
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

__all__ = [
    "ConfigError",
    "YoyoParams",
    "ModelConfig",
    "HandConfig",
    "PlantConfig",
    "SensorConfig",
    "ObserverConfig",
    "DetectorConfig",
    "ControlConfig",
    "RunConfig",
    "FaultsConfig",
    "DriftConfig",
    "Config",
    "load_config",
    "default_config_path",
    "parse_override",
]


class ConfigError(ValueError):
    """A configuration value is missing, unknown or out of range (one-line message).

    Control characters in the message (a newline in a key typed by the user, say) are escaped,
    so the message is always one line.
    """

    def __init__(self, message: str):
        super().__init__(one_line(str(message)))


def one_line(text: str) -> str:
    """``text`` with every non-printable character escaped (``\\n``, ``\\x00``...): one line."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 60
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = 6
_REPR.maxlevel = 2


def _show(value: Any) -> str:
    """A short repr of a (possibly huge or deeply nested) user value for an error message."""
    return _REPR.repr(value)


# ----------------------------------------------------------------------------------------------
# Validators: each returns the checked (possibly converted) value or raises ConfigError naming key.


def _number(key: str, value: Any) -> float:
    if isinstance(value, str):
        # YAML 1.1 reads "6e-5" (no dot) as a string; accept plain numeric spellings
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key}: expected a number, got {_show(value)}")
    try:
        value = float(value)
    except OverflowError:               # an integer beyond the float range
        raise ConfigError(f"{key}: expected a finite number, got {_show(value)}") from None
    if not math.isfinite(value):
        raise ConfigError(f"{key}: expected a finite number, got {value!r}")
    return value


def _range(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
           hi_open: bool = False) -> Callable[[str, Any], float]:
    def check(key: str, value: Any) -> float:
        v = _number(key, value)
        bad = (lo is not None and (v < lo or (lo_open and v == lo))) or (
            hi is not None and (v > hi or (hi_open and v == hi)))
        if bad:
            left = "(" if lo_open else "["
            right = ")" if hi_open else "]"
            lo_s = "-inf" if lo is None else f"{lo:g}"
            hi_s = "inf" if hi is None else f"{hi:g}"
            raise ConfigError(f"{key}: {v:g} is out of range, allowed {left}{lo_s}, {hi_s}{right}")
        return v
    check.__doc__ = f"range {lo}..{hi}"
    check.spec = {"kind": "number", "lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open}
    return check


positive = _range(0.0, lo_open=True)
nonnegative = _range(0.0)


def _integer(lo: int, hi: int | None = None) -> Callable[[str, Any], int]:
    def check(key: str, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {_show(value)}")
        if value < lo or (hi is not None and value > hi):
            raise ConfigError(f"{key}: {_show(value)} is out of range, allowed {lo}..{hi or 'inf'}")
        return value
    check.spec = {"kind": "integer", "lo": lo, "hi": hi}
    return check


def _choice(*options: str) -> Callable[[str, Any], str]:
    def check(key: str, value: Any) -> str:
        if value is False and "off" in options:
            value = "off"                    # YAML 1.1 reads a bare off as false
        if not isinstance(value, str) or value not in options:
            raise ConfigError(f"{key}: {_show(value)} is not allowed, choose one of {', '.join(options)}")
        return value
    check.spec = {"kind": "choice", "options": options}
    return check


def _optional(inner: Callable[[str, Any], Any]) -> Callable[[str, Any], Any]:
    def check(key: str, value: Any) -> Any:
        try:
            return None if value is None else inner(key, value)
        except ConfigError as exc:
            raise ConfigError(f"{exc} (or null)") from None
    check.spec = {"kind": "optional", "inner": inner.spec}
    return check


def _number_list(min_len: int = 1, max_len: int | None = None) -> Callable[[str, Any], tuple]:
    def check(key: str, value: Any) -> tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key}: expected a list of numbers, got {_show(value)}")
        if len(value) < min_len or (max_len is not None and len(value) > max_len):
            raise ConfigError(f"{key}: expected {min_len}..{max_len or 'any'} numbers, got {len(value)}")
        return tuple(_number(f"{key}[{i}]", v) for i, v in enumerate(value))
    check.spec = {"kind": "list", "min_len": min_len, "max_len": max_len}
    return check


def _boolean(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{key}: expected true or false, got {_show(value)}")
    return value


_boolean.spec = {"kind": "bool"}


def _check(fn: Callable[[str, Any], Any], default: Any, doc: str) -> Any:
    """A dataclass field with a validator and a one-line description (units!)."""
    return field(default=default, metadata={"check": fn, "doc": doc})


# ----------------------------------------------------------------------------------------------
# Sections


@dataclass(frozen=True)
class YoyoParams:
    """The physical yo-yo, TABLE II of the paper (SI units).

    ``r_s`` and ``theta_b`` are derived so that the fully unwound string has exactly length l
    when the radius has come down to r (DESIGN §2).
    """

    m: float = _check(positive, 0.052, "yo-yo mass [kg]")
    m_t: float = _check(positive, 52e-6, "fingertip (hand) mass [kg]; TABLE II prints 52 mg")
    r: float = _check(positive, 0.010, "axle radius with no string wound [m]")
    l: float = _check(positive, 0.09364, "string length [m]")
    l_w: float = _check(nonnegative, 0.001, "string diameter (thickness) [m]")
    J: float = _check(positive, 6e-5, "spin moment of inertia of the yo-yo [kg m^2]")
    J_s: float = _check(nonnegative, 1e-7, "string-angle moment of inertia [kg m^2] "
                        "(not in TABLE II; small positive value regularises theta_s near full wind)")
    e: float = _check(nonnegative, 0.00065, "spin friction, torque -R(theta) e theta_dot [N s/rad]")
    c: float = _check(nonnegative, 0.1, "string-swing friction, torque -c theta_s_dot [N m s/rad]")
    g: float = _check(positive, 9.81, "gravitational acceleration [m/s^2]")

    @property
    def r_s(self) -> float:
        """Fully wound radius [m]: r_s = sqrt(r^2 + l l_w / pi), so that L(theta_b) = l."""
        return math.hypot(self.r, math.sqrt(self.l * self.l_w / math.pi))    # no overflow

    @property
    def theta_b(self) -> float:
        """Unwinding angle at which the string is fully unwound [rad].

        2 pi (r_s - r) / l_w, written as 2 l / (r_s + r) so that l_w -> 0 gives l / r.
        """
        return 2.0 * self.l / (self.r_s + self.r)


@dataclass(frozen=True)
class ModelConfig:
    """The analytic projection-method model (paper §II) and what it believes."""

    variant: str = _check(_choice("thick", "past"), "thick",
                          "thick: R(theta), L(theta) follow the winding; past: R = r, L = r theta")
    theta_s: str = _check(_choice("free", "held", "transition"), "free",
                          "string angle: free (the paper's model; needs Radau), held at 0 (Eq. 22: what "
                          "the observer and the drop fit use, unless transition), or transition: free "
                          "in the transition at the bottom only, back to 0 at its exit with the kinetic "
                          "energy kept (the string swing's loss; docs/identify.md)")
    coupling: str = _check(_choice("exact", "paper"), "exact",
                           "exact: spin energy J(th_dot - th_s_dot)^2/2; paper: diagonal M (Eq. 2)")
    left_length: str = _check(_choice("mirror", "paper"), "mirror",
                              "mirror: corrected L(theta_l); paper: Eq. (7) as printed")
    switch: str = _check(_choice("smooth", "continuous"), "smooth",
                         "velocity at phase switches: smooth (limit of a smooth spool: energy and "
                         "the other momenta conserved) or continuous (v kept as is)")
    dt: float = _check(_range(1e-6, 0.01), 5e-4, "fixed step of the model's propagation [s]")
    params: dict = field(default_factory=dict, metadata={
        "check": None, "doc": "model.params.<name>: yoyo.* values the model believes (mismatch)"})


@dataclass(frozen=True)
class HandConfig:
    """The robot hand: a vertical slide of mass m_t at x_t, held by a PD servo (DESIGN §4)."""

    mode: str = _check(_choice("fixed", "force"), "fixed",
                       "fixed: hand clamped at y0; force: slide driven by servo + control force")
    x0: float = _check(_range(-10, 10), 0.0, "hand x position [m]")
    y0: float = _check(_range(-10, 10), 0.0, "hand rest height and servo reference [m]")
    kp: float = _check(nonnegative, 300.0,
                       "holding servo stiffness [N/m] (soft enough that the controller's push "
                       "moves the hand: see control/energy.py)")
    kd: float = _check(nonnegative, 6.0, "holding servo damping [N s/m] (hand/yo-yo mode ~12 Hz, "
                       "damping ratio ~0.7)")
    feedforward: bool = _check(_boolean, True,
                               "servo adds the static weight (m + m_t) g the robot believes "
                               "(model.params, or what its drop calibration found)")


@dataclass(frozen=True)
class PlantConfig:
    """The MuJoCo plant's extra effects; each one a knob."""

    preset: str = _check(_choice("full", "analytic-equivalent"), "full",
                         "full: the effects below with their values; analytic-equivalent: every "
                         "extra effect off whatever its value (inextensible, no twist, no wobble, "
                         "no Coulomb friction, no contact, no mass offset; swing at most planar)")
    swing: str = _check(_choice("held", "planar", "spatial"), "planar",
                        "string swing: held at 0, free in the plane, or free in 3D (spatial)")
    timestep: float = _check(_range(1e-6, 0.01), 2.5e-4, "MuJoCo timestep [s]")
    string_stiffness: float = _check(_range(0.0), 2000.0,
                                     "tension-only elastic string stiffness [N/m] (0: inextensible)")
    string_damping: float = _check(nonnegative, 0.5, "elastic string damping [N s/m]")
    twist_stiffness: float = _check(nonnegative, 2e-4,
                                    "string torsion stiffness about its axis [N m/rad] (0: no twist DOF)")
    twist_damping: float = _check(nonnegative, 2e-5, "string torsion damping [N m s/rad]")
    twist_coupling: float = _check(_range(0.0, 1.0), 0.2,
                                   "fraction of the axle friction torque that twists the string [-]")
    wobble_stiffness: float = _check(nonnegative, 5e-3,
                                     "tilt stiffness of the spin axis [N m/rad] (0: no wobble DOF)")
    wobble_damping: float = _check(nonnegative, 1e-4, "tilt damping of the spin axis [N m s/rad]")
    transverse_inertia: float = _check(_range(0.5, 2.0), 0.6,
                                       "transverse moment of inertia of the yo-yo / J [-] (at least "
                                       "0.5, a thin disc: I_x + I_z >= I_y for any rigid body)")
    coulomb_friction: float = _check(nonnegative, 2e-5,
                                     "Coulomb axle friction torque on the spin [N m] (0: off)")
    hand_contact: bool = _check(_boolean, True,
                                "discs collide with the hand pad when the yo-yo over-climbs")
    mass_offset: float = _check(_range(0.0, 0.01), 2e-4,
                                "centre of mass offset from the spin axis [m]")
    initial_tilt: float = _check(_range(-0.5, 0.5), 0.02,
                                 "initial tilt of the spin axis (full preset, with wobble) [rad]")
    switch: str = _check(_choice("spin", "energy"), "spin",
                         "velocities at a phase switch: spin (theta_dot scaled to keep the spin "
                         "energy, the other joints kept) or energy (the total energy and the string "
                         "angle's momentum kept; over many bounces it pumps the wobble, see docs/physics.md)")
    equality_timeconst: float = _check(_range(1e-5, 0.1), 5e-4,
                                       "solref time constant of the spool equalities [s]")


@dataclass(frozen=True)
class SensorConfig:
    """The force sensor at the hand (applied on top of the simulated string tension)."""

    rate: float = _check(_range(1.0, 1e6), 1000.0, "sampling rate [Hz]")
    noise: float = _check(nonnegative, 0.005, "white noise standard deviation [N]")
    bias: float = _check(_range(-10, 10), 0.0, "constant bias [N]")
    lowpass: float = _check(nonnegative, 0.0, "first-order low-pass cut-off [Hz] (0: off)")
    delay: float = _check(_range(0.0, 1.0), 0.0, "transport delay [s]")
    seed: int | None = _check(_optional(_integer(0)), None,
                              "seed of the sensor noise generator (null: run.seed)")


@dataclass(frozen=True)
class ObserverConfig:
    """The impulsive Luenberger observer (paper §III)."""

    poles: tuple = _check(_number_list(2, 2), (0.4, 0.45),
                          "the 2 eigenvalues placed for Phi - L C Phi on the (theta, theta_dot) "
                          "error; distinct with 'timing' (one output)")
    gate: float = _check(_range(0.1, 10.0), 1.5707963267948966,
                         "a bottom event whose theta innovation exceeds this is implausible: "
                         "rejected when it comes too soon or (up to observer.spurious_rejects in "
                         "a row) while the model tracks, else re-synchronised [rad]")
    spurious_rejects: int = _check(_integer(0, 1000), 2,
                                   "pulses in a row, each beyond observer.gate from the bottom of a "
                                   "model that tracked the last bottom, rejected as not bottoms "
                                   "before the next one re-synchronises")
    plausible_speed: float = _check(_range(0.0, 1.0), 0.5,
                                    "a model spin speed at a bottom below this fraction of the "
                                    "pulse peak's speed (T = m (g + r theta_dot^2)) is implausible: "
                                    "re-synchronised [-]")
    peak_trust: float = _check(_range(0.0, 10.0), 0.3,
                               "at a re-synchronisation the pulse peak's speed is believed if it is "
                               "within this fraction of the speed at the last accepted bottom [-]")
    half_cycles_kept: int = _check(_integer(1, 1000), 5,
                                   "the half cycle that counts the missed bottoms is the median of "
                                   "this many last intervals between consecutive accepted bottoms")
    drift_weight: float = _check(_range(0.0, 1.0), 0.2,
                                 "weight of the running mean of the model's drift (its relative "
                                 "spin speed correction at a bottom one half cycle after the last); "
                                 "after n missed bottoms its speed is corrected by n x the drift [-]")
    drift_clip: float = _check(_range(0.0, 1.0), 0.02,
                               "each relative spin speed correction is clipped to +- this before "
                               "it enters the drift [-]")
    gap_timing_noise: float = _check(_range(0.0, 1.0, lo_open=True), 0.003,
                                     "after missed bottoms: the spread of a bottom's detected time, "
                                     "against which the model's speed is corrected from its timing [s]")
    gap_speed_prior: float = _check(_range(0.0, 1.0), 0.015,
                                    "after missed bottoms: the spread of the model's own relative "
                                    "spin speed error, the prior of that timing correction [-]")
    outvote_margin: float = _check(_range(0.0, 10.0), 0.08,
                                   "after missed bottoms the model's spin speed is overruled (by the "
                                   "median of the three) only when the pulse peak's speed and the last "
                                   "bottom's both differ from it by more than this fraction, on the "
                                   "same side [-]")
    initial_interval: float = _check(_range(0.05, 10.0), 0.5,
                                     "first guess of the time between bottoms, until one is measured "
                                     "(the pieces of Eq. 21, the double-pulse and own-bottom "
                                     "windows) [s]")
    estimate_friction: bool = _check(_boolean, False,
                                     "also estimate the spin friction e (a third observer state, "
                                     "relative to model.params.e; see docs/limits.md)")
    friction_pole: float = _check(_range(0.0, 0.999), 0.7,
                                  "the eigenvalue placed for the friction state (closer to 1: "
                                  "slower, smoother adaptation)")
    online: str = _check(_choice("off", "window"), "off",
                         "on-line re-identification of the spin friction e while the robot plays: "
                         "off (it believes the drop calibration throughout), or window (it refits e "
                         "from its own closed-loop log every observer.online_every bottoms; "
                         "observer/online.py)")
    online_every: int = _check(_integer(1, 1000), 6, "observer.online=window: bottoms between fits")
    online_window: int = _check(_integer(2, 1000), 6,
                                "observer.online=window: half cycles (bottom to bottom) in each fit")
    online_delay: int = _check(_integer(1, 100), 1,
                               "observer.online=window: a fit started at bottom k is believed at "
                               "bottom k + this (whatever the wall clock: the same seed, the same "
                               "numbers)")
    online_walk: float = _check(_range(0.0, 1.0), 0.05,
                                "observer.online=window: the belief in e ages as a relative random "
                                "walk of this much per sqrt(s), widening its interval [1/sqrt(s)]")
    online_speed_noise: float = _check(_range(1e-4, 1.0), 0.015,
                                       "observer.online=window: the model's own relative spin speed "
                                       "error over a half cycle, against which the fit joins "
                                       "consecutive half cycles [-]")
    online_guard: float = _check(_range(0.1, 100.0), 3.0,
                                 "observer.online=window: a fit whose rms whitened residual (bottom "
                                 "times over observer.gap_timing_noise, speed links over "
                                 "observer.online_speed_noise) exceeds this is not believed [-]")
    pairing_window: float = _check(_range(0.01, 1.0), 0.25,
                                   "a real pulse is paired with the model's own pulse within this "
                                   "time [s]; unpaired after it, the bottom angle is used")
    initial_speed_error: float = _check(_range(-0.9, 10.0), 0.0,
                                        "relative error of the observer's initial theta_dot [-]")
    force_offset: float = _check(_range(-10.0, 10.0), 0.0,
                                 "the force sensor's bias as the robot believes it, subtracted from "
                                 "every reading [N] (the drop calibration sets it to the fitted b)")
    partitions: int = _check(_integer(1, 10000), 20, "n, partitions of the interval (Eq. 21)")
    measurement: str = _check(_choice("timing", "timing+impulse"), "timing",
                              "what each bottom event measures")
    calibration: str = _check(_choice("none", "drop"), "drop",
                              "none: the model believes model.params; drop: before the trick the "
                              "robot drops the yo-yo from its locked hand, fits its own force log "
                              "(yoyo identify) and believes the identified m, r, l_w, J, e")
    calibration_model: str = _check(_choice("config", "best"), "best",
                                    "drop calibration: fit model.variant only (config), or also "
                                    "the other variant when model.variant fits the drop poorly "
                                    "(force residual > 2 x sensor.noise) and believe the one that "
                                    "fits best (best)")
    calibration_time: float = _check(_range(2.0, 60.0), 6.0,
                                     "drop calibration: time the yo-yo bounces after the release [s]")
    calibration_hold: float = _check(_range(0.05, 10.0), 0.5,
                                     "drop calibration: time held at rest before the release, "
                                     "when the sensor reads the weight [s]")


@dataclass(frozen=True)
class DetectorConfig:
    """The bottom-event detector on the sensed string force (``observer/detector.py``)."""

    threshold: float = _check(positive, 0.1, "a pulse is confirmed above baseline + threshold [N] "
                              "(the bottom pulse is ~m r theta_dot^2: 0.8 N at 40 rad/s, 0.13 N "
                              "at 16 rad/s; noise default 0.005 N)")
    release: float = _check(positive, 0.03, "a pulse opens and closes at baseline + release [N] "
                            "(hysteresis; must be below threshold)")
    min_width: float = _check(_range(0.0, 1.0), 0.01, "minimum time above threshold of a pulse [s] "
                              "(shorter excursions are spikes or servo transients)")
    max_width: float = _check(_range(0.0, 10.0, lo_open=True), 0.3,
                              "an excursion longer than this is a baseline step, not a pulse [s]")
    end_hold: float = _check(_range(0.0, 1.0), 0.005,
                             "time below baseline + release that closes a pulse [s]")
    hand_compensation: bool = _check(_boolean, True,
                                     "closed loop: subtract m x the hand's acceleration (from its "
                                     "encoder; the model's own for the predicted signal) from the "
                                     "force before detection, so the hand's own motion makes no pulse")
    refractory: float = _check(_range(0.0, 10.0), 0.05,
                               "no new pulse this long after an event [s] (bottoms come every "
                               "~0.95 s; ~0.4 s at a 1 cm climb)")
    baseline_tau: float = _check(positive, 0.5, "time constant of the adaptive baseline [s]")
    median: bool = _check(_boolean, True, "3-sample running median before detection (rejects "
                          "single-sample spikes; one sample of latency, no timing bias)")
    estimate: str = _check(_choice("centroid", "peak"), "centroid",
                           "bottom time: pulse centroid above baseline, or parabolic peak fit")
    compensate_lag: bool = _check(_boolean, True, "subtract the known sensor lag (sensor.delay + "
                                  "1 / (2 pi sensor.lowpass)) from event times")


@dataclass(frozen=True)
class ControlConfig:
    """The energy controller (paper §IV, Eq. 23-25)."""

    alpha0: float = _check(nonnegative, 190.0, "alpha_0 of Eq. (25) (alpha is clamped to >= 1)")
    kp: float = _check(nonnegative, 300.0, "K_p of Eq. (25) (units of 1/xi: 1/J^2 with xi=V)")
    ki: float = _check(nonnegative, 100.0, "K_i of Eq. (25) (units of 1/xi)")
    kd: float = _check(nonnegative, 0.0, "K_d of Eq. (25) (units of s/xi)")
    max_force: float = _check(positive, 10.0,
                              "bound on the controller's force |F_y| [N] (10 N: 33 mm of hand travel on "
                              "the 300 N/m servo; a slow, lossy yo-yo was measured to need up to 8 N, "
                              "TABLE II's under 5)")
    E_d: float | None = _check(_optional(positive), None,
                               "target spin energy [J]; null: the energy at the first bottom")
    xi_target: float = _check(nonnegative, 0.0, "xi_* of Eq. (25), the target of V at bottoms [J^2]")
    pid_form: str = _check(_choice("incremental", "positional"), "positional",
                           "Eq. (25) as printed (outer sum: each bottom adds its PID term to alpha) "
                           "or the textbook PID without the outer sum")
    release: str = _check(_choice("transition", "bottom"), "transition",
                          "where a fall's force ends: at the start of the transition (the paper) "
                          "or at the virtual bottom (through the first half of the transition)")
    force_tau: float = _check(_range(0.0, 1.0), 0.01,
                              "time constant of the hand force actuator [s]: the commanded force "
                              "reaches the hand through a first-order lag (0: instantaneous)")
    direction: str = _check(_choice("pull", "push"), "push",
                            "pull: F_y of Eq. (23)/(24) upwards, as printed; push: the same "
                            "magnitude downwards (on a servo-held hand the release at the "
                            "transition then lifts the hand under high tension)")
    law: str = _check(_choice("paper", "shaped"), "shaped",
                      "paper: Eq. (23)/(24) gated by E < E_d at every tick, cut at the release; "
                      "shaped: the same bracket x alpha with no E gate, faded out by a raised "
                      "cosine over control.release_width before the virtual bottom")
    release_width: float = _check(_range(0.0, 10.0), 3.0,
                                  "shaped law: the angle before the virtual bottom over which the "
                                  "force fades to zero (raised cosine) [rad]")
    release_trigger: str = _check(_choice("model", "sensor"), "sensor",
                                  "shaped law: fade by the virtual angle (model), or in time from "
                                  "the onset of the measured bottom pulse (sensor), armed within "
                                  "control.release_width of the virtual bottom")
    energy_gate: bool = _check(_boolean, True,
                               "shaped law, sensor trigger: also start the fade as soon as the "
                               "virtual E reaches E_d (the paper's E < E_d condition, smoothed)")
    release_time: float = _check(_range(0.001, 1.0), 0.04,
                                 "shaped law, sensor trigger: duration of the raised-cosine fade [s]")
    xi: str = _check(_choice("V", "deficit"), "deficit",
                     "xi_k of Eq. (25): V = (E - E_d)^2 / 2 [J^2] (the paper), or the signed "
                     "relative deficit (E_d - E) / E_d [-]")
    deficit_limit: float = _check(_range(0.0, 10.0, lo_open=True), 0.1,
                                  "xi=deficit: the deficit is clipped at this before the PI "
                                  "(after missed bottoms a large deficit winds alpha up and pumps "
                                  "the yo-yo faster than the observer follows) [-]")
    startup: str = _check(_choice("integrate", "fit"), "fit",
                          "xi=deficit: at the first bottom at or below E_d, the PI's integral set to "
                          "the alpha that a fit of the throw's decay says balances the losses at E_d "
                          "(fit; from 5 half cycles of decay, a pair across a missed bottom left out, "
                          "else as integrate), or the PI as it is from the first bottom (integrate)")
    E_d_ratio: float = _check(_range(0.0, 2.0, lo_open=True), 0.65,
                              "with control.E_d null: E_d = this x the energy at the first bottom")


@dataclass(frozen=True)
class RunConfig:
    """The closed-loop run."""

    seed: int = _check(_integer(0), 0, "seed of every random generator")
    control_rate: float = _check(_range(1.0, 1e5), 1000.0, "controller/observer rate [Hz]")
    control: bool = _check(_boolean, True,
                           "false: no pull (an observer-only run: the yo-yo decays open loop)")
    throw_speed: float = _check(_range(0.0, 200.0), 0.0,
                                "spin rate at release from the fully wound state [rad/s]")
    max_silence: float = _check(_range(0.1, 1e6), 3.0,
                                "the trick counts as lost when the yo-yo (ground truth) has "
                                "passed no bottom for this long: it died [s]")
    max_blind: float = _check(_range(0.1, 1e6), 10.0,
                              "... or when the robot has accepted no bottom event for this long: "
                              "it lost the yo-yo [s]")


def _times(key: str, value: Any) -> tuple:
    times = _number_list(0)(key, value)
    if any(v < 0.0 for v in times) or list(times) != sorted(times):
        raise ConfigError(f"{key}: expected non-decreasing times >= 0 [s], got {list(times)}")
    return times


_times.spec = {"kind": "times"}


@dataclass(frozen=True)
class FaultsConfig:
    """Faults between the plant and the robot (on what it reads) and between the robot and the
    plant (on its command); all off by default, seeded from ``run.seed``."""

    missed_bottoms: float = _check(_range(0.0, 1.0), 0.0,
                                   "probability that a bottom pulse never reaches the sensor (it "
                                   "reads the baseline tension through it) [-]")
    spurious_pulses: float = _check(_range(0.0, 100.0), 0.0,
                                    "rate of spurious pulse-shaped bumps in the force [Hz]")
    spurious_size: float = _check(_range(0.0, 100.0), 0.3, "height of a spurious pulse [N]")
    spurious_width: float = _check(_range(1e-4, 1.0), 0.03,
                                   "full width of a spurious pulse (raised cosine) [s]")
    spikes: float = _check(_range(0.0, 1000.0), 0.0,
                           "rate of single-sample spikes in the force [Hz]")
    spike_size: float = _check(_range(0.0, 100.0), 1.0, "size of a spike (random sign) [N]")
    sample_drop: float = _check(_range(0.0, 1.0), 0.0,
                                "probability that a force sample is lost (the sensor repeats the "
                                "last one) [-]")
    timestamp_jitter: float = _check(_range(0.0, 0.1), 0.0,
                                     "standard deviation of the sensor's sample-time jitter (the "
                                     "sample is taken that much off its time stamp) [s]")
    bias_drift: float = _check(_range(0.0, 10.0), 0.0,
                               "random-walk bias of the force sensor [N/sqrt(s)]")
    saturation: float = _check(_range(0.0, 1000.0), 0.0,
                               "the force sensor saturates at +-this [N] (0: off)")
    command_delay: float = _check(_range(0.0, 1.0), 0.0,
                                  "extra transport delay of the hand command [s]")
    hand_kick: tuple = _check(_times, (),
                              "times at which the hand gets a short downward impulse that "
                              "slackens the string [s]")
    kick_impulse: float = _check(_range(0.0, 1.0), 0.005, "impulse of a hand kick [N s]")
    kick_duration: float = _check(_range(1e-4, 0.1), 0.005,
                                  "duration of a hand kick (a constant force) [s]")


@dataclass(frozen=True)
class DriftConfig:
    """The true yo-yo changing while it plays (``yoyo.control.drift``): the MuJoCo plant's spin
    friction, Coulomb friction and string length move over time; all off by default. Ground
    truth the robot never reads (the run JSON's ``drift``, Rerun's ``real/params/...``)."""

    friction_rate: float = _check(_range(-0.19, 10.0), 0.0,
                                  "relative change of the true spin friction yoyo.e per minute, "
                                  "linear in time (0.2: +100% over 300 s) [1/min]")
    friction_step: float = _check(_range(-1.0, 100.0), 0.0,
                                  "at drift.friction_step_time the spin friction is multiplied by "
                                  "1 + this [-]")
    friction_step_time: float = _check(nonnegative, 60.0, "time of drift.friction_step [s]")
    coulomb_step: float = _check(_range(-1.0, 100.0), 0.0,
                                 "at drift.coulomb_step_time plant.coulomb_friction is multiplied "
                                 "by 1 + this [-]")
    coulomb_step_time: float = _check(nonnegative, 60.0, "time of drift.coulomb_step [s]")
    string_rate: float = _check(_range(-0.019, 0.1), 0.0,
                                "relative change of the true string length yoyo.l per minute, "
                                "linear in time, added to the unwound string at each apex "
                                "(0.006: +3% over 300 s) [1/min]")


#: section name -> its frozen dataclass, in the order of the config file and the key table
SECTIONS = {
    "yoyo": YoyoParams,
    "model": ModelConfig,
    "hand": HandConfig,
    "plant": PlantConfig,
    "sensor": SensorConfig,
    "observer": ObserverConfig,
    "detector": DetectorConfig,
    "control": ControlConfig,
    "run": RunConfig,
    "faults": FaultsConfig,
    "drift": DriftConfig,
}


@dataclass(frozen=True)
class Config:
    """The whole configuration: one frozen dataclass per section."""

    yoyo: YoyoParams = field(default_factory=YoyoParams)
    model: ModelConfig = field(default_factory=ModelConfig)
    hand: HandConfig = field(default_factory=HandConfig)
    plant: PlantConfig = field(default_factory=PlantConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    run: RunConfig = field(default_factory=RunConfig)
    faults: FaultsConfig = field(default_factory=FaultsConfig)
    drift: DriftConfig = field(default_factory=DriftConfig)

    @property
    def model_params(self) -> YoyoParams:
        """The yo-yo as the analytic model believes it: ``yoyo`` with ``model.params`` applied."""
        return replace(self.yoyo, **self.model.params) if self.model.params else self.yoyo

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def with_overrides(self, overrides: list[str] | dict) -> Config:
        """A new config with ``dotted.key=value`` strings (or a {dotted.key: value} dict) applied."""
        data = self.to_dict()
        items = overrides.items() if isinstance(overrides, dict) else map(parse_override, overrides)
        for key, value in items:
            _set_dotted(data, key, value)
        return _build(data)


# ----------------------------------------------------------------------------------------------
# Loading


#: largest config file read [bytes]
MAX_CONFIG_BYTES = 1_000_000


class DuplicateKeyError(yaml.YAMLError):
    """A YAML mapping repeats a key (``yaml.safe_load`` would silently keep the last one)."""


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that rejects duplicate keys in a mapping.

    Anchors and aliases are allowed (standard YAML, handy to share one value between ``yoyo.*``
    and ``model.params.*``): an alias is the same object, not a copy, and every config value is a
    scalar or a short list, so an alias bomb is rejected by the validators after one look at its
    top level (error messages print a bounded repr).
    """

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue                    # `<<: *base` then a key of its own: an override
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:               # unhashable key: SafeLoader's own error follows
                    break
                if first is not None:
                    raise DuplicateKeyError(f"duplicate key {_show(key)} at line "
                                            f"{key_node.start_mark.line + 1} (first at line "
                                            f"{first + 1}), allowed once per mapping")
                seen[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def yaml_load(text: str) -> Any:
    """``yaml.safe_load`` with duplicate keys rejected (:class:`DuplicateKeyError`)."""
    return yaml.load(text, Loader=_StrictLoader)


def default_config_path() -> Path:
    """The shipped TABLE II config."""
    return Path(str(resources.files("yoyo") / "configs" / "table2.yaml"))


def parse_override(text: str) -> tuple[str, Any]:
    """Split ``dotted.key=value``; the value is read as YAML (numbers, lists, null, strings)."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected dotted.key=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(f"--set {text!r}: the key is empty")
    try:
        value = yaml_load(raw) if raw.strip() else None
    except DuplicateKeyError as exc:
        raise ConfigError(f"--set {key}: {exc}") from None
    except yaml.YAMLError:
        value = raw
    except RecursionError:
        raise ConfigError(f"--set {key}: the value is nested too deeply") from None
    return key, value


def _set_dotted(data: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    if parts[0] not in SECTIONS:
        raise ConfigError(f"{key}: unknown section {parts[0]!r}, allowed {', '.join(SECTIONS)}")
    node = data
    for i, part in enumerate(parts[:-1]):
        if not isinstance(node.get(part), dict):
            raise ConfigError(f"{key}: {'.'.join(parts[:i + 1])} is not a section")
        node = node[part]
    if len(parts) == 1:
        raise ConfigError(f"{key}: name a key inside the section, e.g. {key}.<name>=value")
    node[parts[-1]] = value


def _key(key: Any) -> str:
    """A mapping key from YAML (normally a string) as shown in a message."""
    return key if isinstance(key, str) else _show(key)


def _build_section(cls: type, name: str, raw: Any) -> Any:
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{name}: expected a mapping of keys, got {_show(raw)}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(raw) - set(known), key=str)       # YAML keys may be numbers, null...
    if unknown:
        raise ConfigError(f"{name}.{_key(unknown[0])}: unknown key, allowed {', '.join(known)}")
    values = {}
    for key, value in raw.items():
        check = known[key].metadata.get("check")
        values[key] = check(f"{name}.{key}", value) if check else value
    return cls(**values)


def _build(data: Any) -> Config:
    if not isinstance(data, dict):
        raise ConfigError(f"config: expected a mapping of sections, got {type(data).__name__}")
    unknown = sorted(set(data) - set(SECTIONS), key=str)
    if unknown:
        raise ConfigError(f"{_key(unknown[0])}: unknown section, allowed {', '.join(SECTIONS)}")
    sections = {name: _build_section(cls, name, data.get(name)) for name, cls in SECTIONS.items()}
    params = sections["model"].params
    if not isinstance(params, dict):
        raise ConfigError(f"model.params: expected a mapping of yoyo.* keys, got {_show(params)}")
    checked = _build_section(YoyoParams, "model.params", params)
    sections["model"] = replace(sections["model"],
                                params={k: getattr(checked, k) for k in params})
    cfg = Config(**sections)
    _check_consistency(cfg)
    return cfg


#: relative tolerance of "an integer multiple" (control period / plant timestep)
MULTIPLE_RTOL = 1e-9


def _check_consistency(cfg: Config) -> None:
    """Cross-key rules: combinations of individually valid values that are physically
    impossible or that the code would silently change (each raises a one-line ConfigError)."""
    for prefix, p in (("yoyo", cfg.yoyo), ("model.params", cfg.model_params)):
        if p.l_w >= 2 * p.r:
            raise ConfigError(f"{prefix}.l_w: {p.l_w:g} m must be smaller than the axle "
                              f"diameter 2 {prefix}.r = {2 * p.r:g} m")
        if not p.theta_b > math.pi:
            # theta_b(l) = pi solved for l: (2 l / pi - r)^2 = r^2 + l l_w / pi
            l_min = math.pi * p.r + 0.25 * math.pi * p.l_w
            raise ConfigError(f"{prefix}.l: {p.l:g} m is too short to wind: the unwinding angle "
                              f"theta_b = {p.theta_b:.4g} rad must exceed pi (half a turn), i.e. "
                              f"l > pi r + pi l_w / 4 = {l_min:.6g} m with {prefix}.r = {p.r:g} m, "
                              f"{prefix}.l_w = {p.l_w:g} m")
    o = cfg.observer
    if o.online == "window" and o.estimate_friction:
        raise ConfigError("observer.online: window and observer.estimate_friction both estimate the "
                          "spin friction, allowed one of them at a time")
    for i, pole in enumerate(o.poles):
        if not abs(pole) < 1.0:
            raise ConfigError(f"observer.poles[{i}]: {pole:g} is not strictly inside the unit "
                              f"circle, allowed -1 < pole < 1 (the observer error would grow)")
    poles = list(o.poles)
    if o.estimate_friction and cfg.model_params.e > 0.0:
        poles.append(o.friction_pole)
    outputs = 1 if o.measurement == "timing" else 2
    worst = max(poles.count(p) for p in poles)
    if worst > outputs:
        what = ("observer.poles and observer.friction_pole" if len(poles) > len(o.poles)
                else "observer.poles")
        raise ConfigError(f"{what}: {', '.join(f'{p:g}' for p in poles)} repeat a pole {worst} "
                          f"times, allowed at most {outputs} with observer.measurement="
                          f"{o.measurement} ({outputs} output{'s' if outputs > 1 else ''}): make "
                          f"them distinct")
    if cfg.sensor.delay * cfg.sensor.rate > 1e5:
        raise ConfigError("sensor.delay: too many samples of delay at sensor.rate, allowed <= 1e5")
    if cfg.detector.release >= cfg.detector.threshold:
        raise ConfigError(f"detector.release: {cfg.detector.release:g} N must be below "
                          f"detector.threshold = {cfg.detector.threshold:g} N")
    if cfg.detector.min_width >= cfg.detector.max_width:
        raise ConfigError(f"detector.min_width: {cfg.detector.min_width:g} s must be below "
                          f"detector.max_width = {cfg.detector.max_width:g} s (no pulse could be "
                          f"confirmed)")
    ts, rate = cfg.plant.timestep, cfg.run.control_rate
    ratio = 1.0 / (rate * ts)
    k = round(ratio)
    if k < 1 or abs(ratio - k) > MULTIPLE_RTOL * k:
        near = max(1, k)
        raise ConfigError(f"run.control_rate: the control period 1 / {rate:g} Hz = {1 / rate:g} s "
                          f"must be an integer multiple of plant.timestep = {ts:g} s (it is "
                          f"{ratio:.6g} steps), e.g. run.control_rate = {1 / (near * ts):g} Hz")
    if cfg.sensor.rate > rate * (1.0 + MULTIPLE_RTOL):
        raise ConfigError(f"sensor.rate: {cfg.sensor.rate:g} Hz must not exceed run.control_rate = "
                          f"{rate:g} Hz (the robot reads the sensor once per control tick)")
    if cfg.plant.equality_timeconst < 2.0 * ts * (1.0 - MULTIPLE_RTOL):
        raise ConfigError(f"plant.equality_timeconst: {cfg.plant.equality_timeconst:g} s must be at "
                          f"least 2 plant.timestep = {2 * ts:g} s (MuJoCo would silently use "
                          f"2 timestep instead)")


def load_config(path: str | Path | list | tuple | None = None,
                overrides: list[str] | None = None) -> Config:
    """Load a YAML config (default: TABLE II) and apply ``dotted.key=value`` overrides.

    ``path`` may be a list of files: they are merged in order, a later file's keys winning
    (each file may be partial; what no file sets keeps its TABLE II default).

    Raises
    ------
    ConfigError
        With a one-line message naming the file or dotted key and what is allowed.
    """
    paths = [path] if path is None or isinstance(path, (str, Path)) else list(path)
    data: dict = {}
    for p in paths or [None]:
        _merge(data, _read_yaml(Path(p) if p is not None else default_config_path()))
    cfg = _build(data)
    return cfg.with_overrides(overrides) if overrides else cfg


def _read_yaml(path: Path) -> dict:
    if "\x00" in str(path):
        raise ConfigError(f"--config {str(path)!r}: a path cannot contain a NUL character")
    try:
        if path.is_dir():
            raise ConfigError(f"--config {path}: is a directory, expected a YAML file")
        with open(path, "rb") as fh:           # bounded: /dev/zero would never end
            raw = fh.read(MAX_CONFIG_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"--config {path}: cannot read ({exc.strerror or exc})") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"--config {path}: more than {MAX_CONFIG_BYTES} bytes, allowed at most "
                          f"{MAX_CONFIG_BYTES} (a config is a few kB of YAML)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"--config {path}: not UTF-8 text (byte {exc.start}), expected a YAML "
                          f"file") from None
    try:
        data = yaml_load(text)
    except DuplicateKeyError as exc:
        raise ConfigError(f"--config {path}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise ConfigError(f"--config {path}: not valid YAML{where}") from None
    except RecursionError:
        raise ConfigError(f"--config {path}: nested too deeply, expected sections of "
                          f"key: value") from None
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"--config {path}: expected a mapping of sections at the top level")
    return data


def _merge(into: dict, more: dict) -> None:
    """Merge ``more`` into ``into`` in place, mappings key by key (a later value wins)."""
    for k, v in more.items():
        if isinstance(v, dict) and isinstance(into.get(k), dict):
            _merge(into[k], v)
        else:
            into[k] = v


def describe_keys() -> list[tuple[str, Any, str]]:
    """(dotted key, default, description) for every key: used by docs/config.md and ``yoyo config``."""
    rows = []
    for name, cls in SECTIONS.items():
        for f in fields(cls):
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            rows.append((f"{name}.{f.name}", default, f.metadata.get("doc", "")))
    return rows
