r"""Calibrate the MuJoCo plant itself to a recording, through ``mujoco.sysid`` (issue 13).

The fitted quantities are ``yoyo.*`` and ``plant.*`` config keys of the full plant. Each is a
:class:`mujoco.sysid.Parameter` holding the *factor* on its starting value (nominal 1, bounds
:data:`FACTOR_BOUNDS` clipped to the key's config range), so that every parameter is
dimensionless and its standard deviation is its relative one. Applying a parameter vector is a
config override that rebuilds the plant's MjSpec (:func:`yoyo.twin.mjcf.build_spec`): the
plant reads ``yoyo.*`` in Python too (spool, spin friction, phase remap), so a bare spec edit
would not be enough.

The rollout is the real :class:`~yoyo.twin.mujoco_plant.MujocoPlant`, run by
:func:`yoyo.twin.open_loop.run_plant` exactly as ``yoyo simulate --plant mujoco`` runs it (hand
clamped, released fully wound at rest, state-dependent phase switching, 1 kHz record); the
recording's hold is reproduced as ``yoyo simulate --hold`` writes it (before the release the
sensor reads m g and the mocap sees the rest state). ``mujoco.rollout`` cannot play it: the
spool's equalities are switched on the state.

Channels: ``force`` (the sensor's deterministic path, :class:`~yoyo.twin.sensor.ForceSensor`
without noise, at the log's sample times), ``y`` and ``x`` (mocap, relative to the fingertip).
Each channel's residual is divided by its noise level σ_c, estimated from the data's own third
differences (:func:`yoyo.observer.identify.fit.noise_from_differences`), because
:func:`mujoco.sysid.calculate_intervals` pools one variance over all residuals. The release time
``t0`` is a parameter too (unless given): it only shifts the prediction, no re-simulation.

Units: SI; factors and relative standard deviations are dimensionless.
"""

from __future__ import annotations

import contextlib
import io
import math
from dataclasses import dataclass, field

import numpy as np

from yoyo.config import Config, ConfigError

__all__ = ["CalibrationError", "Recording", "Calibration", "EFFECT_KEYS", "FITTABLE", "check_keys",
           "read_recording", "calibrate", "predict", "identifiability"]

#: The full plant's extra effects (the values the issue calls plausible guesses).
EFFECT_KEYS = ("plant.string_stiffness", "plant.string_damping", "plant.twist_stiffness",
               "plant.twist_damping", "plant.twist_coupling", "plant.wobble_stiffness",
               "plant.wobble_damping", "plant.coulomb_friction", "plant.mass_offset",
               "plant.transverse_inertia", "plant.initial_tilt")
#: Physical yo-yo keys the plant is built from that a drop can inform.
YOYO_KEYS = ("yoyo.m", "yoyo.r", "yoyo.l", "yoyo.l_w", "yoyo.J", "yoyo.J_s", "yoyo.e", "yoyo.c")
#: Every key ``--fit`` accepts.
FITTABLE = YOYO_KEYS + EFFECT_KEYS
#: Keys of the two sections that are not properties of the yo-yo or have no effect on a drop.
_NOT_FITTED = {
    "yoyo.g": "gravity is not a property of the yo-yo (set it with --set yoyo.g=...)",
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
#: Units of the keys (for the table and the JSON).
UNITS = {"yoyo.m": "kg", "yoyo.r": "m", "yoyo.l": "m", "yoyo.l_w": "m", "yoyo.J": "kg m^2",
         "yoyo.J_s": "kg m^2", "yoyo.e": "N s/rad", "yoyo.c": "N m s/rad",
         "plant.string_stiffness": "N/m", "plant.string_damping": "N s/m",
         "plant.twist_stiffness": "N m/rad", "plant.twist_damping": "N m s/rad",
         "plant.twist_coupling": "-", "plant.wobble_stiffness": "N m/rad",
         "plant.wobble_damping": "N m s/rad", "plant.coulomb_friction": "N m",
         "plant.mass_offset": "m", "plant.transverse_inertia": "-", "plant.initial_tilt": "rad",
         "t0": "s"}
#: Bounds of each factor on the starting value (then clipped to the key's config range).
FACTOR_BOUNDS = (0.2, 5.0)
#: The release time may move this far from its first guess [s].
T0_WINDOW = 0.02
#: The release guess is refined over this much either side of it [s] ...
T0_SEARCH = 0.1
#: ... by aligning the starting plant with this much data after the guess [s].
T0_ALIGN = 0.5
#: Fewest seconds of data after the release (the first bottom comes ~0.9 s after it).
MIN_SPAN = 1.0
#: Relative finite-difference step of the factors (the residual steps with the event timing at
#: the plant's 0.25 ms step; a step of 1e-8 resolves that jitter, not the slope).
FD_STEP = 5e-4
#: Forward and backward differences whose norms differ by more than this fraction straddle a
#: jump of the residual: the flatter one is the slope.
JUMP_TOLERANCE = 0.2
#: Finite-difference step of t0 [s] (the prediction is interpolated from a 1 kHz record).
FD_STEP_T0 = 1e-4
#: Identifiable: a 95% half-width at most this fraction of the value (the calibration issue's
#: acceptance bound; ``yoyo identify`` uses 50%) ...
IDENTIFIABLE_HALF_WIDTH = 0.25
#: ... and no part in a near-null direction of the normalised Fisher information (eigenvalue
#: below this fraction of the largest).
NULL_EIGENVALUE = 1e-8
#: Stream of the bootstrap's noise in its seed sequence.
BOOTSTRAP_STREAM = 13
#: A pair correlated beyond this gets a note: the Monte Carlo of docs/calibrate.md found the
#: Wald intervals of such a pair narrower than the seed-to-seed spread.
CORRELATION_WARN = 0.9


class CalibrationError(ValueError):
    """Bad calibration input (one-line message: what was wrong and what is allowed)."""


@dataclass
class Channel:
    """One measured channel: sample times [s], values [N or m], noise level σ [same unit]."""

    name: str
    t: np.ndarray
    value: np.ndarray
    sigma: float
    unit: str


@dataclass
class Recording:
    """What ``yoyo calibrate`` fits: the channels and the release time guess [s]."""

    channels: list[Channel]
    t0: float
    t0_source: str
    fit_t0: bool
    files: dict = field(default_factory=dict)

    def channel(self, name: str) -> Channel | None:
        return next((c for c in self.channels if c.name == name), None)

    @property
    def t_end(self) -> float:
        return max(float(c.t[-1]) for c in self.channels)


def read_recording(mocap=None, force=None, release_time: float | None = None) -> Recording:
    """Read the CSV logs (:mod:`yoyo.tools.logs.csv_logs` formats) into a :class:`Recording`.

    Raises
    ------
    CalibrationError
        Unreadable or malformed file, a moving hand, a log too short after the release.
    """
    from yoyo.observer.identify.fit import check_hand_fixed, detect_release, noise_from_differences
    from yoyo.tools.logs.csv_logs import LogError, read_force_log, read_mocap_log

    if not mocap and not force:
        raise CalibrationError("give --mocap FILE and/or --force FILE (CSV with a header row, SI units)")
    channels, f = [], None
    try:
        if force:
            f = read_force_log(force)
            check_hand_fixed(f.get("y_t"), f"--force {force}")
            if "u" in f and np.max(np.abs(f["u"])) > 0.0:
                raise ValueError(f"--force {force}: column u (the commanded hand force) is nonzero "
                                 f"(max {float(np.max(np.abs(f['u']))):.3g} N); calibrate replays a "
                                 f"drop from a clamped hand only (allowed: u = 0)")
            channels.append(Channel("force", f["t"], f["force"], noise_from_differences(f["force"]), "N"))
        if mocap:
            d = read_mocap_log(mocap)
            check_hand_fixed(d.get("y_t"), f"--mocap {mocap}")
            channels.append(Channel("y", d["t"], d["y"], noise_from_differences(d["y"]), "m"))
            if "x" in d:
                channels.append(Channel("x", d["t"], d["x"], noise_from_differences(d["x"]), "m"))
    except (LogError, ValueError) as exc:
        raise CalibrationError(str(exc)) from None
    for c in channels:
        if not math.isfinite(c.sigma) or c.sigma <= 0.0:
            # a noise-free (synthetic) channel: weight it by a floor well below any sensor's
            c.sigma = 1e-6 * max(float(np.ptp(c.value)), 1e-12)
    t_first = min(float(c.t[0]) for c in channels)
    t_last = max(float(c.t[-1]) for c in channels)
    if release_time is not None:
        t0 = float(release_time)
        if not math.isfinite(t0) or not t_first - 1.0 <= t0 <= t_last - MIN_SPAN:
            raise CalibrationError(f"--release-time {release_time!r}: must lie within the data and "
                                   f"at least {MIN_SPAN:g} s before its end ({t_first:g} .. "
                                   f"{t_last - MIN_SPAN:g} s)")
        source, fit_t0 = "given", False
    elif f is not None:
        t0, hold = detect_release(f["t"], f["force"])
        source, fit_t0 = ("detected from the force" if hold else "first sample (no hold)"), True
    else:
        t0, source, fit_t0 = _release_from_mocap(channels[-2] if len(channels) > 1 else channels[0]), \
            "detected from the mocap", True
    if t_last - t0 < MIN_SPAN:
        raise CalibrationError(f"the log is too short: {t_last - t0:.3g} s after the release at "
                               f"{t0:.4g} s, need at least {MIN_SPAN:g} s (the first bottom comes "
                               f"~0.9 s after the release)")
    return Recording(channels, float(t0), source, fit_t0, {"mocap": mocap, "force": force})


def _release_from_mocap(c: Channel) -> float:
    """Release guess from y(t): the frame before y leaves the rest level by 5 σ, less the time
    a fall from rest at 0.1 g (the tension takes ~90% of the weight) needs to drop 5 σ."""
    y0 = float(np.median(c.value[: max(3, min(10, c.value.size // 20))]))
    away = np.flatnonzero(c.value < y0 - 5.0 * c.sigma)
    if away.size == 0 or away[0] < 3:
        return float(c.t[0])
    return max(float(c.t[0]), float(c.t[away[0]]) - math.sqrt(2.0 * 5.0 * c.sigma / 0.981))


def check_keys(cfg: Config, keys: list[str], recording: Recording | None = None) -> None:
    """Raise :class:`CalibrationError` for a key ``--fit`` cannot take (one line, what is
    allowed): unknown, outside ``yoyo.*`` / ``plant.*``, not a number, a solver setting, an
    effect that is switched off, a zero starting value, ``yoyo.m`` without a force log."""
    allowed = ", ".join(FITTABLE)
    if not keys:
        raise CalibrationError(f"--fit: no keys given; allowed {allowed}")
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise CalibrationError(f"--fit: {dup!r} given twice; give each key once, comma-separated")
    flat = cfg.to_dict()
    for k in keys:
        section, _, name = k.partition(".")
        if section not in ("yoyo", "plant"):
            raise CalibrationError(f"--fit: {k!r} is not a plant key: calibrate fits yoyo.* and "
                                   f"plant.* keys of the MuJoCo plant (model.params.* is the "
                                   f"observer's model: `yoyo identify`); allowed {allowed}")
        if name not in flat[section]:
            raise CalibrationError(f"--fit: unknown key {k!r}; allowed {allowed}")
        if k in _NOT_FITTED:
            raise CalibrationError(f"--fit: {k!r} cannot be fitted ({_NOT_FITTED[k]}); allowed {allowed}")
        if k not in FITTABLE:
            raise CalibrationError(f"--fit: {k!r} cannot be fitted; allowed {allowed}")
        if k in EFFECT_KEYS and cfg.plant.preset == "analytic-equivalent":
            raise CalibrationError(f"--fit: {k!r} has no effect with plant.preset=analytic-equivalent "
                                   f"(every extra effect is off); use plant.preset=full")
        need = _NEEDS.get(k)
        if need and _value(cfg, need) == 0.0:
            raise CalibrationError(f"--fit: {k!r} has no effect with {need}=0 (that effect is off); "
                                   f"fit {need} too or give it a starting value with --set")
        if k in ("yoyo.J_s", "yoyo.c") and cfg.plant.swing == "held":
            raise CalibrationError(f"--fit: {k!r} has no effect with plant.swing=held")
        v = _value(cfg, k)
        if v == 0.0:
            raise CalibrationError(f"--fit: {k!r} is 0 in the config (the effect is off): the fit "
                                   f"scales the starting value, give one with --set {k}=VALUE (> 0)")
        if k == "yoyo.m" and recording is not None and recording.channel("force") is None:
            raise CalibrationError("--fit: yoyo.m cannot be identified from the motion alone (it "
                                   "cancels from y(t)): add a --force log or leave yoyo.m out")


def _value(cfg: Config, key: str) -> float:
    section, _, name = key.partition(".")
    return float(getattr(getattr(cfg, section), name))


def _factor_bounds(cfg: Config, key: str) -> tuple[float, float]:
    """FACTOR_BOUNDS, shrunk into the key's config range (checked through the config itself)."""
    v0 = _value(cfg, key)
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


# ----------------------------------------------------------------------------------------------
# Prediction: the real plant, replaying the recording's protocol


def config_for(cfg: Config, keys: list[str], factors) -> Config:
    """``cfg`` with each key set to its factor times its value in ``cfg``."""
    return cfg.with_overrides({k: float(f) * _value(cfg, k) for k, f in zip(keys, factors)})


def run(cfg: Config, duration: float) -> dict:
    """One open-loop run of the MuJoCo plant (:func:`yoyo.twin.open_loop.run_plant`, hand clamped)
    from the release: samples ``t`` [s from the release], ``tension`` [N], ``x``, ``y`` [m,
    world], and ``status``."""
    from yoyo.twin.open_loop import run_plant

    _, rec = run_plant(cfg, duration)
    s = rec["samples"]
    return {"t": s["t"], "tension": s["tension"], "x": s["x"], "y": s["y"], "status": rec["status"],
            "reason": rec["reason"]}


def channel_prediction(cfg: Config, sim: dict, c: Channel, t0: float) -> np.ndarray:
    """What channel ``c`` reads for the plant run ``sim`` released at t0 [s].

    Before the release the yo-yo hangs at rest: the sensor reads m g, the mocap the rest
    position (as :mod:`yoyo.tools.logs.run_logs` writes a ``yoyo simulate --hold`` log)."""
    ts = sim["t"]
    tr = np.clip(c.t - t0, ts[0], ts[-1])
    if c.name == "y":
        return np.interp(tr, ts, sim["y"]) - cfg.hand.y0
    if c.name == "x":
        return np.interp(tr, ts, sim["x"]) - cfg.hand.x0
    true = np.where(c.t < t0, cfg.yoyo.m * cfg.yoyo.g, np.interp(tr, ts, sim["tension"]))
    s = cfg.sensor
    if s.lowpass == 0.0 and s.delay == 0.0:
        return true + s.bias
    from yoyo.twin.sensor import ForceSensor

    sensor = ForceSensor(cfg.with_overrides({"sensor.noise": 0.0}))
    return np.array([sensor.update(tk, v) for tk, v in zip(c.t, true)])


def predict(cfg: Config, recording: Recording, keys: list[str], factors, t0: float
            ) -> tuple[list[np.ndarray], dict]:
    """Every channel's prediction for these factors and release time; and the plant run."""
    c2 = config_for(cfg, keys, factors)
    sim = run(c2, recording.t_end - min(t0, recording.t_end - MIN_SPAN) + 2e-3)
    return [channel_prediction(c2, sim, c, t0) for c in recording.channels], sim


# ----------------------------------------------------------------------------------------------
# The fit through mujoco.sysid


def _import_sysid():
    try:
        from mujoco import sysid
    except ImportError:                        # pragma: no cover - mujoco always has the module
        sysid = None
    if sysid is None or not hasattr(sysid, "Parameter"):
        raise CalibrationError("mujoco.sysid is not usable (its extra is missing): "
                               "pip install 'yoyo-twin[sysid]' (brings mujoco[sysid])")
    return sysid


@dataclass
class Calibration:
    """The result of :func:`calibrate` (values in the keys' SI units unless stated)."""

    keys: list[str]                 # fitted config keys (and 't0' last if the release is fitted)
    initial: dict                   # key -> starting value
    value: dict                     # key -> estimate
    std: dict                       # key -> standard deviation
    ci95: dict                      # key -> [lo, hi]
    rel_std: dict                   # key -> std / value (not for t0)
    identifiable: dict              # key -> bool
    flags: dict                     # key -> '' or why not identifiable
    correlation: np.ndarray
    singular_values: list           # of the whitened Jacobian in factor units
    sensitivity: dict               # key -> |column| of the whitened Jacobian (noise units per 100%)
    sigma: dict                     # channel -> noise σ used as weight
    rms_before: dict                # channel -> RMS of data - plant at the start
    rms_after: dict                 # channel -> RMS after
    chi2_per_dof: float             # the pooled variance of the whitened residuals
    nfev: int                       # plant runs
    message: str
    release: dict
    predictions: dict               # 'before' / 'after' -> list of arrays per channel
    report: object = None           # the sysid ReportBuilder (HTML) if asked
    notes: dict = field(default_factory=dict)   # key -> a caveat on its interval
    extras: dict = field(default_factory=dict)


class _Problem:
    """The sysid wiring: ParameterDict, build_model, custom rollout, modify_residual."""

    def __init__(self, cfg: Config, recording: Recording, keys: list[str], t0: float | None,
                 search_t0: bool = True):
        self.sysid = sysid = _import_sysid()
        self.cfg, self.rec, self.keys = cfg, recording, list(keys)
        self.fit_t0 = recording.fit_t0 and t0 is None
        self.t0 = recording.t0 if t0 is None else t0
        self.nfev = 0
        self._cache: dict[bytes, tuple[list[np.ndarray], dict]] = {}
        # every run starts from the release and covers the data from the earliest t0 allowed
        self._span = recording.t_end - (self.t0 - T0_SEARCH - T0_WINDOW) + 2e-3
        if self.fit_t0 and search_t0:
            self.t0 = self._search_t0(len(keys))
        params = sysid.ParameterDict()
        for k in self.keys:
            lo, hi = _factor_bounds(cfg, k)
            params.add(sysid.Parameter(k, 1.0, lo, hi))
        if self.fit_t0:
            params.add(sysid.Parameter("t0", self.t0, self.t0 - T0_WINDOW, self.t0 + T0_WINDOW))
        self.params = params                   # the starting point (sysid mutates what it is given)
        self._scratch = params.copy()
        from yoyo.twin.mjcf import build_spec

        self.spec, _ = build_spec(cfg, "fixed")
        self.models_sequences = [self._sequences()]
        self.residual_fn = sysid.build_residual_fn(
            models_sequences=self.models_sequences, build_model=self.build_model,
            custom_rollout=self.rollout, modify_residual=self.modify_residual,
            resample_true=False, n_threads=1)

    # -- sysid callbacks ------------------------------------------------------------------------

    def _split(self, vec: np.ndarray) -> tuple[np.ndarray, float]:
        vec = np.asarray(vec, dtype=float).ravel()
        if self.fit_t0:
            return vec[:-1], float(vec[-1])
        return vec, self.t0

    def build_model(self, params, spec):
        """The compiled plant model for these parameters (config override -> MjSpec rebuilt)."""
        from yoyo.twin.mjcf import build_model

        factors, _ = self._split(params.as_vector())
        return build_model(config_for(self.cfg, self.keys, factors), "fixed")[0]

    def evaluate(self, vec, t0: float | None = None) -> list[np.ndarray]:
        """Channel predictions for a parameter vector (one plant run, cached by the factors)."""
        factors, t0_vec = self._split(vec)
        t0 = t0_vec if t0 is None else t0
        key = factors.tobytes()
        hit = self._cache.get(key)
        if hit is None:
            c2 = config_for(self.cfg, self.keys, factors)
            sim = run(c2, self._span)
            self.nfev += 1
            hit = (c2, sim)
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = hit
        c2, sim = hit
        return [channel_prediction(c2, sim, c, t0) for c in self.rec.channels]

    def _search_t0(self, n_keys: int) -> float:
        """The release time that best aligns the starting plant with the data's first
        :data:`T0_ALIGN` s after the guess: a 0.5 ms grid over ±:data:`T0_SEARCH` (the plant run
        once; a shift needs no new run)."""
        g = self.t0
        factors = np.ones(n_keys)
        grid = g + np.arange(-T0_SEARCH, T0_SEARCH + 1e-12, 5e-4)
        cost = np.zeros(grid.size)
        for k, t0 in enumerate(grid):
            preds = self.evaluate(np.append(factors, t0) if self.fit_t0 else factors, t0=t0)
            for c, p in zip(self.rec.channels, preds):
                use = c.t < g + T0_ALIGN
                cost[k] += float(np.mean(((p[use] - c.value[use]) / c.sigma) ** 2))
        return float(grid[int(np.argmin(cost))])

    def rollout(self, *, models, param_dicts, control_signal, **_):
        """sysid custom rollout: one :class:`MujocoPlant` run per parameter column (cached, so the
        channels share it), returned as the SystemTrajectory of the channel asked for (sysid
        calls it once per measured sequence; each channel is a sequence, known by its control
        series)."""
        sysid = self.sysid
        out = []
        for i, model in enumerate(models):
            k = next(j for j, cs in enumerate(self._controls) if cs is control_signal[i])
            c = self.rec.channels[k]
            p = self.evaluate(param_dicts[i].as_vector())[k]
            ts = sysid.TimeSeries(c.t, p[:, None], self._mapping(c))
            state = sysid.TimeSeries(c.t, np.column_stack([c.t, p]))
            out.append(sysid.SystemTrajectory(model=model, control=control_signal[i], sensordata=ts,
                                              initial_state=np.zeros(0), state=state))
        return out

    def modify_residual(self, params, pred, measured, model, return_pred_all, state=None, **_):
        """Residual of one channel in units of its noise level (data - plant) / σ_c."""
        c = next(ch for ch in self.rec.channels if ch.name in measured.signal_mapping)
        res = (pred.data[:, 0] - measured.data[:, 0]) / c.sigma
        return res, pred, measured

    # -- helpers -------------------------------------------------------------------------------

    def _mapping(self, c: Channel):
        return {c.name: (self.sysid.SignalType.CustomObs, np.array([0]))}

    def _control(self, c: Channel, model):
        return self.sysid.TimeSeries(c.t, np.zeros((c.t.size, model.nu)))

    def _sequences(self):
        import mujoco

        sysid = self.sysid
        model = self.spec.compile()
        nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        chans = self.rec.channels
        self._controls = [self._control(c, model) for c in chans]
        import logging as _logging

        absl = _logging.getLogger("absl")
        level = absl.level
        absl.setLevel(_logging.ERROR)          # allow_missing_sensors logs a warning per channel
        try:
            return sysid.ModelSequences(
                "yoyo_plant", self.spec, [c.name for c in chans], [np.zeros(nstate) for _ in chans],
                self._controls,
                [sysid.TimeSeries(c.t, c.value[:, None], self._mapping(c)) for c in chans],
                allow_missing_sensors=True)
        finally:
            absl.setLevel(level)

    def residual(self, vec) -> np.ndarray:
        r, _, _ = self.residual_fn(np.asarray(vec, dtype=float), self._scratch)
        return np.concatenate(r)

    def jacobian(self, vec) -> np.ndarray:
        """Central-difference Jacobian of the whitened residual (one batched sysid call)."""
        vec = np.asarray(vec, dtype=float)
        steps = np.array([FD_STEP] * len(self.keys) + ([FD_STEP_T0] if self.fit_t0 else []))
        lo, hi = self.params.get_bounds()
        cols = []
        for j, h in enumerate(steps):
            a, b = vec.copy(), vec.copy()
            a[j] = min(vec[j] + h, hi[j])
            b[j] = max(vec[j] - h, lo[j])
            cols += [a, b]
        X = np.stack(cols, axis=1)
        R, _, _ = self.residual_fn(X, self._scratch)
        R = np.concatenate(R, axis=0)
        r0 = self.residual(vec)
        J = np.empty((R.shape[0], vec.size))
        for j in range(vec.size):
            fwd = (R[:, 2 * j] - r0) / (X[j, 2 * j] - vec[j]) if X[j, 2 * j] != vec[j] else None
            bwd = (r0 - R[:, 2 * j + 1]) / (vec[j] - X[j, 2 * j + 1]) if X[j, 2 * j + 1] != vec[j] else None
            sides = [d for d in (fwd, bwd) if d is not None]
            # a parameter that moves a phase switch across a plant step makes the residual jump
            # (docs/calibrate.md): a difference across the jump is far steeper than the slope on
            # either side of it, so the flatter one-sided difference is kept when they disagree
            a, b = (sides + sides)[:2]
            na, nb = np.linalg.norm(a), np.linalg.norm(b)
            if abs(na - nb) <= JUMP_TOLERANCE * max(na, nb):
                J[:, j] = 0.5 * (a + b)
            else:
                J[:, j] = a if na < nb else b
        return J


def identifiability(J: np.ndarray, names: list[str], s2: float = 1.0) -> dict:
    """What the whitened Jacobian ``J`` (columns in factor units) says about each parameter.

    Returns singular values, per-parameter relative std (joint fit) and alone (the others
    known), the correlation matrix, and near-null directions of the normalised Fisher
    information."""
    F = J.T @ J
    d = np.sqrt(np.diag(F))
    dn = np.where(d > 0, d, 1.0)
    Fn = F / np.outer(dn, dn)
    w, V = np.linalg.eigh(Fn)
    null = w < NULL_EIGENVALUE * max(float(w.max()), 1e-300)
    in_null = {n: bool(np.any(null & (np.abs(V[i]) > 0.1))) for i, n in enumerate(names)}
    try:
        cov = s2 * np.linalg.pinv(F, rcond=1e-14)
    except np.linalg.LinAlgError:
        cov = np.full(F.shape, np.inf)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    std = np.where(d > 0, std, np.inf)
    sd = np.where(std > 0, std, 1.0)
    corr = cov / np.outer(sd, sd)
    alone = np.where(d > 0, math.sqrt(s2) / dn, np.inf)
    return {"singular_values": np.linalg.svd(J, compute_uv=False).tolist(),
            "std": std, "std_alone": alone, "correlation": corr, "in_null": in_null,
            "sensitivity": d.tolist()}


def _bootstrap(cfg: Config, recording: Recording, prob: _Problem, x: np.ndarray, predicted,
               optimizer: str, max_iter: int, n: int, seed: int) -> tuple[np.ndarray, int]:
    """Parametric bootstrap of the whole fit: ``n`` refits, each from the same starting point
    as the fit itself, to the plant's own prediction at the estimate plus fresh white noise of
    each channel's σ (seeded). (Refits started at the estimate stop closer to it than the fit
    did: the residual's event-timing steps hold them.)

    Returns the refitted values (n x parameters, the keys' units; t0 [s] last if fitted) and
    the plant runs they cost."""
    t0_hat = float(x[-1]) if prob.fit_t0 else prob.t0
    t0_start = float(prob.params["t0"].nominal[0]) if prob.fit_t0 else prob.t0
    rng = np.random.default_rng([seed, BOOTSTRAP_STREAM])
    out, nfev = [], 0
    for _ in range(n):
        chans = [Channel(c.name, c.t, p + rng.normal(0.0, c.sigma, c.t.size), c.sigma, c.unit)
                 for c, p in zip(recording.channels, predicted)]
        pb = _Problem(cfg, Recording(chans, t0_start, "bootstrap", prob.fit_t0), prob.keys,
                      None if prob.fit_t0 else t0_hat, search_t0=False)
        opt, _ = _optimize(pb, optimizer, max_iter)
        v = opt.as_vector()
        out.append([v[j] * _value(cfg, k) for j, k in enumerate(prob.keys)]
                   + ([float(v[-1])] if prob.fit_t0 else []))
        nfev += pb.nfev
    return np.array(out), nfev


def _optimize(prob: _Problem, optimizer: str, max_iter: int):
    """:func:`mujoco.sysid.optimize` from ``prob.params`` (quiet); (params, result or None)."""
    import logging as _logging

    if max_iter <= 0:
        return prob.params.copy(), None
    sysid = prob.sysid
    absl = _logging.getLogger("absl")
    level = absl.level
    absl.setLevel(_logging.ERROR)
    start = prob.params.copy()
    n = start.size
    try:
        with contextlib.redirect_stdout(io.StringIO()):   # scipy's backend prints each iteration
            if optimizer == "scipy":
                steps = np.array([FD_STEP] * len(prob.keys) + ([FD_STEP_T0 / max(1.0, abs(prob.t0))]
                                                               if prob.fit_t0 else []))
                return sysid.optimize(start, prob.residual_fn, optimizer="scipy", verbose=False,
                                      max_iters=max_iter * (n + 1), diff_step=steps, x_scale="jac",
                                      ftol=1e-10, xtol=1e-10, gtol=1e-10)
            if optimizer == "mujoco":
                return sysid.optimize(start, prob.residual_fn, optimizer="mujoco", verbose=False,
                                      max_iters=max_iter, eps=FD_STEP)
            raise CalibrationError(f"--optimizer {optimizer!r}: allowed scipy, mujoco")
    finally:
        absl.setLevel(level)


def calibrate(cfg: Config, recording: Recording, keys: list[str], *, optimizer: str = "scipy",
              max_iter: int = 30, report: bool = False, t0: float | None = None,
              bootstrap: int = 0, seed: int = 0) -> Calibration:
    """Fit ``keys`` of the MuJoCo plant to ``recording`` through :func:`mujoco.sysid.optimize`.

    Parameters
    ----------
    cfg : Config
        The starting plant (every key not fitted keeps its value).
    recording : Recording
        The channels and the release guess.
    keys : list of str
        Config keys to fit (:func:`check_keys`).
    optimizer : {'scipy', 'mujoco'}
        The sysid backend.
    max_iter : int
        Optimizer iterations (0: analyse the starting point only).
    report : bool
        Also build the sysid HTML report (:func:`mujoco.sysid.default_report`, no videos).
    t0 : float, optional
        The release time [s], fixed (default: the recording's guess, fitted).
    bootstrap : int
        Refits of a parametric bootstrap (:func:`_bootstrap`); with 2 or more, a parameter's
        standard deviation is their spread and its 95% interval Student-t with n - 1 degrees
        of freedom around the estimate, where that is wider than the Wald interval (which
        stays in ``extras``).
    seed : int
        Seed of the bootstrap's noise.

    Returns
    -------
    Calibration
    """
    check_keys(cfg, keys, recording)
    sysid = _import_sysid()
    prob = _Problem(cfg, recording, keys, t0)
    x0 = prob.params.as_vector()
    names = list(keys) + (["t0"] if prob.fit_t0 else [])
    before = prob.evaluate(x0)
    opt_params, opt_result = _optimize(prob, optimizer, max_iter)
    x = opt_params.as_vector()
    after = prob.evaluate(x)
    r = prob.residual(x)
    J = prob.jacobian(x)
    # sysid's own intervals (one pooled variance of the whitened residuals)
    cov, half = sysid.calculate_intervals([r], J)
    dof = max(r.size - x.size, 1)
    s2 = float(r @ r) / dof
    ide = identifiability(J, names, s2)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    sd = np.where(std > 0, std, 1.0)
    corr = cov / np.outer(sd, sd)
    nfev_boot, boot = 0, None
    if bootstrap >= 2 and max_iter > 0:
        import scipy.stats

        boot, nfev_boot = _bootstrap(cfg, recording, prob, x, after, optimizer, max_iter, bootstrap, seed)
        t_mult = float(scipy.stats.t.ppf(0.975, bootstrap - 1))
    value, stdd, ci, rel, ok, flags, init = {}, {}, {}, {}, {}, {}, {}
    wald = {}
    for j, n in enumerate(names):
        scale = 1.0 if n == "t0" else _value(cfg, n)
        v = float(x[j]) * scale
        s = float(std[j]) * abs(scale)
        h = float(half[j]) * abs(scale)
        wald[n] = {"std": s, "ci95": [v - h, v + h] if math.isfinite(h) else [None, None]}
        if boot is not None:
            # the bootstrap adds the spread the local curvature cannot see (the residual's
            # jumps); a few refits can also come out narrower than the curvature allows by
            # chance, or when the estimate sits near the start: never below the Wald interval
            sb = float(np.std(boot[:, j], ddof=1))
            if t_mult * sb > h or not math.isfinite(h):
                s, h = sb, t_mult * sb
        value[n], stdd[n] = v, s
        init[n] = float(x0[j]) * scale
        ci[n] = [v - h, v + h] if math.isfinite(h) else [None, None]
        rel[n] = None if n == "t0" else (s / abs(v) if v else math.inf)
        why = ""
        if ide["in_null"][n]:
            why = "takes part in a near-null direction of the Fisher information"
        elif not math.isfinite(h):
            why = "no information in the recording"
        elif n == "t0":
            why = "" if h <= 0.005 else f"95% half-width {h * 1e3:.3g} ms > 5 ms"
        elif h > IDENTIFIABLE_HALF_WIDTH * abs(v):
            why = f"95% half-width {h / abs(v):.0%} of the value > {IDENTIFIABLE_HALF_WIDTH:.0%}"
        ok[n], flags[n] = not why, why
    notes = {}
    for j, n in enumerate(names):
        k = int(np.argmax(np.where(np.arange(len(names)) == j, 0.0, np.abs(np.nan_to_num(corr[j])))))
        if len(names) > 1 and abs(corr[j, k]) >= CORRELATION_WARN:
            notes[n] = (f"correlated {corr[j, k]:+.2f} with {names[k]}: along such a valley the "
                        f"residual's event-timing steps move the estimate more than the Wald "
                        f"interval says (docs/calibrate.md)")
    rms = {}
    for key, preds in (("before", before), ("after", after)):
        rms[key] = {c.name: float(np.sqrt(np.mean((p - c.value) ** 2)))
                    for c, p in zip(recording.channels, preds)}
    rb = None
    if report:
        rb = sysid.default_report(prob.models_sequences, prob.params, opt_params, prob.residual_fn,
                                  opt_result if opt_result is not None else _no_result(x, J),
                                  title="yoyo calibrate: MuJoCo plant vs recording",
                                  build_model=prob.build_model, generate_videos=False)
    msg = "" if opt_result is None else str(getattr(opt_result, "message", "converged"))
    return Calibration(
        keys=names, initial=init, value=value, std=stdd, ci95=ci, rel_std=rel, identifiable=ok,
        flags=flags, correlation=np.nan_to_num(corr), singular_values=ide["singular_values"],
        sensitivity=dict(zip(names, ide["sensitivity"])),
        sigma={c.name: c.sigma for c in recording.channels}, rms_before=rms["before"],
        rms_after=rms["after"], chi2_per_dof=s2, nfev=prob.nfev + nfev_boot, message=msg,
        release={"t0": float(value.get("t0", prob.t0)), "source": recording.t0_source,
                 "fitted": prob.fit_t0},
        predictions={"before": before, "after": after}, report=rb, notes=notes,
        extras={"wald": wald, "bootstrap": None if boot is None else boot.tolist(),
                "ci95_method": ("wald (mujoco.sysid.calculate_intervals)" if boot is None else
                                f"parametric bootstrap, {bootstrap} refits, Student t"),
                "std_alone": dict(zip(names, np.asarray(ide["std_alone"]).tolist())),
                "std_pinv": dict(zip(names, np.asarray(ide["std"]).tolist()))})


def _no_result(x, J):
    from scipy.optimize import OptimizeResult

    return OptimizeResult(x=x, jac=J, grad=np.zeros_like(x))
