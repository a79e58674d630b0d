r"""A plant calibration as a ``mujoco.sysid`` problem: the real plant's prediction of a
recording, and its wiring into sysid (:class:`SysidProblem`).

Each fitted config key (:mod:`yoyo.tools.sysid.plant_keys`) is a :class:`mujoco.sysid.Parameter`
holding the *factor* on its starting value (nominal 1, bounds clipped to the key's config
range), so that every parameter is dimensionless and its standard deviation is its relative
one. Applying a parameter vector is a config override that rebuilds the plant's MjSpec
(:func:`yoyo.twin.mjcf.build_spec`): the plant reads ``yoyo.*`` in Python too (spool, spin
friction, phase remap), so a bare spec edit would not be enough.

The rollout is the real :class:`~yoyo.twin.mujoco_plant.MujocoPlant`, run by
:func:`yoyo.twin.open_loop.run_plant` exactly as ``yoyo simulate --plant mujoco`` runs it (hand
clamped, released fully wound at rest, state-dependent phase switching, 1 kHz record); the
recording's hold is reproduced as ``yoyo simulate --hold`` writes it (before the release the
sensor reads m g and the mocap sees the rest state). ``mujoco.rollout`` cannot play it: the
spool's equalities are switched on the state.

Channels (:mod:`yoyo.tools.sysid.plant_recording`): ``force`` (the sensor's deterministic path,
:class:`~yoyo.twin.sensor.ForceSensor` without noise, at the log's sample times), ``y`` and ``x``
(mocap, relative to the fingertip). Each channel's residual is divided by its noise level σ_c.
The release time ``t0`` is a parameter too (unless given): it only shifts the prediction, no
re-simulation.
"""

from __future__ import annotations

import numpy as np

from yoyo.config import Config
from yoyo.tools.sysid.plant_keys import factor_bounds, key_value
from yoyo.tools.sysid.plant_recording import MIN_SPAN, CalibrationError, Recording, WeightedChannel

__all__ = ["T0_WINDOW", "T0_SEARCH", "T0_ALIGN", "FD_STEP", "JUMP_TOLERANCE", "FD_STEP_T0", "config_for",
           "run", "channel_prediction", "plant_prediction", "SysidProblem"]

#: The release time may move this far from its first guess [s].
T0_WINDOW = 0.02
#: The release guess is refined over this much either side of it [s] ...
T0_SEARCH = 0.1
#: ... by aligning the starting plant with this much data after the guess [s].
T0_ALIGN = 0.5
#: Relative finite-difference step of the factors (the residual steps with the event timing at
#: the plant's 0.25 ms step; a step of 1e-8 resolves that jitter, not the slope).
FD_STEP = 5e-4
#: Forward and backward differences whose norms differ by more than this fraction straddle a
#: jump of the residual: the flatter one is the slope.
JUMP_TOLERANCE = 0.2
#: Finite-difference step of t0 [s] (the prediction is interpolated from a 1 kHz record).
FD_STEP_T0 = 1e-4


# ----------------------------------------------------------------------------------------------
# Prediction: the real plant, replaying the recording's protocol


def config_for(cfg: Config, keys: list[str], factors) -> Config:
    """``cfg`` with each key set to its factor times its value in ``cfg``."""
    return cfg.with_overrides({k: float(f) * key_value(cfg, k) for k, f in zip(keys, factors)})


def run(cfg: Config, duration: float) -> dict:
    """One open-loop run of the MuJoCo plant (:func:`yoyo.twin.open_loop.run_plant`, hand clamped)
    from the release: samples ``t`` [s from the release], ``tension`` [N], ``x``, ``y`` [m,
    world], and ``status``."""
    from yoyo.twin.open_loop import run_plant

    _, rec = run_plant(cfg, duration)
    s = rec["samples"]
    return {"t": s["t"], "tension": s["tension"], "x": s["x"], "y": s["y"], "status": rec["status"],
            "reason": rec["reason"]}


def channel_prediction(cfg: Config, sim: dict, c: WeightedChannel, t0: float) -> np.ndarray:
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


def plant_prediction(cfg: Config, recording: Recording, keys: list[str], factors, t0: float
                     ) -> tuple[list[np.ndarray], dict]:
    """Every channel's prediction for the factors on ``keys`` and the release time ``t0`` [s];
    and the plant run (:func:`run`)."""
    c2 = config_for(cfg, keys, factors)
    sim = run(c2, recording.t_end - min(t0, recording.t_end - MIN_SPAN) + 2e-3)
    return [channel_prediction(c2, sim, c, t0) for c in recording.channels], sim


# ----------------------------------------------------------------------------------------------
# The sysid wiring


def _import_sysid():
    """``mujoco.sysid``, or :class:`CalibrationError` if it is not usable."""
    try:
        from mujoco import sysid
    except ImportError:                        # pragma: no cover - mujoco always has the module
        sysid = None
    if sysid is None or not hasattr(sysid, "Parameter"):
        raise CalibrationError("mujoco.sysid is not usable (its extra is missing): "
                               "pip install 'yoyo-twin[sysid]' (brings mujoco[sysid])")
    return sysid


class SysidProblem:
    """A plant calibration as a ``mujoco.sysid`` problem: the ParameterDict of the factors (and
    t0), build_model, the custom rollout, modify_residual, and the whitened residual and its
    Jacobian.

    Parameters
    ----------
    cfg : Config
        The starting plant.
    recording : Recording
    keys : list of str
        Config keys fitted (:func:`~yoyo.tools.sysid.plant_keys.check_keys`).
    t0 : float, optional
        The release time [s], fixed (default: the recording's guess, fitted if it says so).
    search_t0 : bool
        Refine the release guess first by aligning the starting plant with the data.
    """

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
            lo, hi = factor_bounds(cfg, k)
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

    def _mapping(self, c: WeightedChannel):
        return {c.name: (self.sysid.SignalType.CustomObs, np.array([0]))}

    def _control(self, c: WeightedChannel, model):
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
