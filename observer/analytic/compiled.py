r"""Compiled fixed-step propagation of the analytic model with θ_s held.

This is :mod:`yoyo.observer.analytic.dynamics` and the ``'rk4'`` path of
:mod:`yoyo.observer.analytic.trajectory` ported operation for operation to
`numba <https://numba.pydata.org>`_, for the configurations the
observer propagates: string angle held (``model.theta_s=held``), hand ``fixed`` or ``force``
(holding servo :math:`F_y = F_{ff} + k_p (y_0 - y_t) - k_d \dot y_t + u_y`, the control pull
:math:`u_y` held constant over each call: zero-order hold per tick). The free coordinates are
θ (and y_t with the force-driven hand); the state stays the 8-vector of
:data:`~yoyo.observer.analytic.dynamics.STATE_NAMES` so that it is interchangeable with :class:`YoyoModel`.

Same physics as ``model.py``: the three phases (right Eq. 5-6, transition Eq. 8, left Eq. 7,
``thick``/``past`` spool, ``mirror``/``paper`` left length), spin friction
:math:`-R(\theta) e \dot\theta`, the ``smooth``/``continuous`` velocity reset at phase switches.
The ``coupling`` key (exact vs diagonal spin energy) only enters through :math:`\dot\theta_s`,
which is zero with θ_s held, so both give the same motion; it is still carried over faithfully.

Same integrator as ``simulate(..., method='rk4')``: classical RK4 with every stage pinned to the
phase of the step's start; a step that would cross θ_b or θ_b + π is re-stepped onto the boundary
(secant, then Newton on θ with θ̇), the velocity reset applied and θ moved 1e-12 rad across;
bottoms (θ = θ_b + π/2) and apexes (θ̇ = 0) inside a step by cubic Hermite interpolation.
With the same step the results agree with the Python code to round-off
(``tests/observer/test_compiled.py``).

Entry points: :class:`FastModel` (``advance`` in place / ``propagate`` / ``step`` per observer
tick, ``propagate_zoh`` for many ticks at once, ``deriv``, ``tension``) and :func:`simulate_fast`
(a whole run, returning a :class:`~yoyo.observer.analytic.trajectory.Trajectory` like
:func:`~yoyo.observer.analytic.trajectory.simulate`). The numba kernels behind them are in
:mod:`yoyo.observer.analytic.compiled_kernels`. The first call in a fresh environment compiles
them; ``cache=True`` stores them next to that file (``__pycache__``), so later processes only load
them (:func:`warm_up` does either and says how long it took; ``yoyo bench`` reports it as
``fast_jit_warmup``). A FastModel is not thread-safe (it owns one event buffer).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from yoyo.config import HandConfig, ModelConfig, YoyoParams
from yoyo.observer.analytic import compiled_kernels as kn
from yoyo.observer.analytic.dynamics import STATE_NAMES, Phase, YoyoModel
from yoyo.observer.analytic.trajectory import Trajectory

__all__ = ["FastModel", "Event", "simulate_fast", "warm_up", "entry_point"]

#: a phase's name in a trajectory's events (Phase(k).name.lower() without the enum's call)
_PHASE_NAME = {int(p): p.name.lower() for p in Phase}

#: (status, reason) of a run's end status (as in :class:`~yoyo.observer.analytic.trajectory.Trajectory`).
REASONS = {
    kn.ST_OK: ("ok", ""),
    kn.ST_REWOUND_RIGHT: ("rewound", "the string wound up fully on the right: the yo-yo reached the hand"),
    kn.ST_REWOUND_LEFT: ("rewound", "the string wound up fully on the left: the yo-yo reached the hand"),
    kn.ST_DEAD: ("dead", "the yo-yo came to rest in the transition (died at the bottom)"),
}


def _pack(model: YoyoModel) -> np.ndarray:
    """The float64 parameter vector of a YoyoModel (θ_s held, hand fixed or force)."""
    if model.theta_s_free:
        raise ValueError("model.theta_s: the fast propagator covers 'held' only; with 'free' use "
                         "YoyoModel with simulate(method='Radau')")
    if model.hand_mode not in ("fixed", "force"):
        raise ValueError(f"hand.mode: the fast propagator covers 'fixed' and 'force', "
                         f"got {model.hand_mode!r}")
    p, s, h = model.params, model.spool, model.hand
    P = np.zeros(kn.P_SIZE)
    P[kn.P_M], P[kn.P_MT], P[kn.P_J], P[kn.P_JS] = p.m, p.m_t, p.J, p.J_s
    P[kn.P_E], P[kn.P_C], P[kn.P_G] = p.e, p.c, p.g
    P[kn.P_R], P[kn.P_RS], P[kn.P_L] = s.r, s.r_s, s.l
    P[kn.P_KW] = s.l_w / (2.0 * math.pi)          # as model.TWO_PI
    P[kn.P_TB], P[kn.P_TL] = s.theta_b, s.theta_left
    P[kn.P_TEND], P[kn.P_TBOT] = s.theta_end, s.theta_bottom
    P[kn.P_LEFT_PAPER] = 1.0 if s.left_paper else 0.0
    P[kn.P_FORCE] = 1.0 if model.hand_mode == "force" else 0.0
    P[kn.P_FF], P[kn.P_KP], P[kn.P_KD], P[kn.P_Y0] = model.feedforward, h.kp, h.kd, h.y0
    P[kn.P_SMOOTH] = 1.0 if model.smooth_switch else 0.0
    P[kn.P_KC] = p.J if model.exact else 0.0
    P[kn.P_SWING] = 1.0 if model.swing_at_bottom else 0.0
    return P


# ================================================================================================
# Python API


class Event(NamedTuple):
    """One event of a propagation.

    ``kind``: ``'switch'`` (``data``: ``before``, ``after`` as :class:`Phase`; ``x`` after the
    velocity reset), ``'bottom'`` (θ = θ_b + π/2; ``data``: ``tension`` [N] there), ``'apex'``
    (θ̇ = 0; ``data``: ``y``, the centre height [m], ``side``) or ``'stop'`` (``data``:
    ``status``, ``reason`` as in :class:`~yoyo.observer.analytic.trajectory.Trajectory`). Units: s, rad, m.
    """

    kind: str
    t: float
    x: np.ndarray
    data: dict


_F64 = np.dtype(np.float64)


def entry_point(kernel, *args):
    """``kernel``'s compiled function for the types of ``args`` (compiled, or loaded from the
    cache, now), to be called directly with arguments of exactly those types.

    For a call per control tick: the numba dispatcher matches the arguments' types on every call,
    ~1 µs of a kernel with eight arguments (``run_tick``: 1.7 µs with no step to take, 0.64 µs
    called here), and the compiled function's wrapper still unboxes them. It does not check
    them: an array of another dtype, shape or layout than those of ``args`` is read wrongly, so
    the callers pass only their own buffers."""
    from numba import typeof

    return kernel.compile(tuple(typeof(a) for a in args))


def _state(x, copy: bool = False) -> np.ndarray:
    a = np.array(x, dtype=float) if copy else np.ascontiguousarray(x, dtype=float)
    if a.shape != (8,):
        raise ValueError(f"x: expected the 8-vector state {STATE_NAMES}, got shape {a.shape}")
    return a


def _events(rows: np.ndarray, P: np.ndarray) -> tuple[Event, ...]:
    out = []
    for row in rows:
        kind, t, a1, a2, x = int(row[0]), float(row[1]), float(row[2]), float(row[3]), row[4:].copy()
        if kind == kn.EV_SWITCH:
            out.append(Event("switch", t, x, {"before": Phase(int(a1)), "after": Phase(int(a2))}))
        elif kind == kn.EV_BOTTOM:
            out.append(Event("bottom", t, x, {"tension": a1}))
        elif kind == kn.EV_APEX:
            side = Phase(int(kn.phase_index(P, x[0]))).name.lower()
            out.append(Event("apex", t, x, {"y": a1, "side": side}))
        else:
            status, reason = REASONS[int(a1)]
            out.append(Event("stop", t, x, {"status": status, "reason": reason}))
    return tuple(out)


class FastModel:
    """Compiled fixed-step propagator of the θ_s-held model (see module doc).

    Parameters
    ----------
    params : YoyoParams
        The yo-yo as the model believes it (``Config.model_params``).
    model : ModelConfig
        Must have ``theta_s='held'``; ``variant``, ``left_length``, ``switch`` are honoured and
        ``dt`` is the default step.
    hand : HandConfig
        ``mode`` ``'fixed'`` or ``'force'`` (holding servo plus the pull ``u_y`` of each call).

    Raises
    ------
    ValueError
        For ``theta_s='free'`` or a hand mode other than fixed/force.
    """

    def __init__(self, params: YoyoParams, model: ModelConfig, hand: HandConfig):
        self._bind(YoyoModel(params, model, hand), model.dt)

    @classmethod
    def from_model(cls, model: YoyoModel, dt: float = 5e-4) -> FastModel:
        """The fast twin of an existing :class:`YoyoModel` (same parameters and options)."""
        self = cls.__new__(cls)
        self._bind(model, dt)
        return self

    def _bind(self, model: YoyoModel, dt: float) -> None:
        self.model = model
        self.P = _pack(model)
        self.dt = float(dt)
        self._ev = np.empty((32, kn.EV_WIDTH))   # per-tick event buffer (drained when full)
        self._rs = np.empty(3)
        self._k = np.empty(8)
        # the per-tick kernels without the dispatcher (x: a float64 array of 8, like _k)
        self._run_tick = entry_point(kn.run_tick, self.P, self._k, 0.0, 0.0, 0.0, 0.0, self._ev, self._rs)
        self._accel = entry_point(kn.accel, self.P, self._k, -1, 0.0, self._k)

    @property
    def spool(self):
        return self.model.spool

    def initial_state(self) -> np.ndarray:
        """Fully wound at rest, hand at its rest height (:meth:`YoyoModel.initial_state`)."""
        return np.array(self.model.initial_state(), dtype=float)

    def deriv(self, x, u_y: float = 0.0, phase: Phase | None = None) -> np.ndarray:
        """dx/dt (8 floats) at state x with the pull u_y [N]; ``phase`` pins the constraint set."""
        out = np.empty(8)
        kn.accel(self.P, _state(x), -1 if phase is None else int(phase), float(u_y), out)
        return out

    def switch_velocity(self, x, theta_new: float) -> np.ndarray:
        """The state after the reset at a phase boundary (:meth:`YoyoModel.switch_velocity`):
        x just before it, θ set to ``theta_new`` just after."""
        out = np.empty(8)
        kn.switch_velocity(self.P, _state(x), float(theta_new), out)
        return out

    @property
    def friction(self) -> float:
        """The spin friction e the kernels use [N s/rad] (settable: an adaptive observer's
        estimate; the Python ``model`` keeps its own)."""
        return float(self.P[kn.P_E])

    @friction.setter
    def friction(self, e: float) -> None:
        self.P[kn.P_E] = float(e)

    def tension(self, x, u_y: float = 0.0) -> float:
        """String tension [N] at state x (what the hand's force sensor sees)."""
        return self.tension_unchecked(_state(x), float(u_y))

    def tension_unchecked(self, x: np.ndarray, u_y: float) -> float:
        """:meth:`tension` for a caller that owns ``x`` (a float64 array of 8) and passes a float
        (the observer's propagator, once per tick)."""
        return float(self._accel(self.P, x, -1, u_y, self._k))

    def advance(self, x: np.ndarray, t0: float, t1: float, u_y: float = 0.0,
                dt: float | None = None) -> tuple[Event, ...]:
        """Advance ``x`` (float64 array of 8, modified in place) from t0 to t1, pull u_y held.

        The observer's per-tick call, with the least overhead (no copy). Steps of at most
        ``dt`` (default ``model.dt``), shortened to land on phase switches. A ``'stop'`` event
        (string rewound fully, or dead at the bottom) ends the call early: its ``t`` is where
        ``x`` was left.

        Returns
        -------
        tuple of Event
            The events in time order (usually empty).
        """
        if not (type(x) is np.ndarray and x.dtype == _F64 and x.shape == (8,)):
            raise TypeError("x: expected a float64 numpy array of shape (8,) (use propagate() "
                            "for other sequences)")
        return self.advance_unchecked(x, float(t0), float(t1), float(u_y), float(dt or self.dt))

    def advance_unchecked(self, x: np.ndarray, t: float, t1: float, u_y: float, dt: float
                          ) -> tuple[Event, ...]:
        """:meth:`advance` for a caller that owns ``x`` and passes Python floats (the observer's
        propagator, once per tick): no checks of the arguments."""
        events: tuple[Event, ...] = ()
        while True:
            t, nev, status = self._run_tick(self.P, x, t, t1, dt, u_y, self._ev, self._rs)
            if nev:
                events += _events(self._ev[:nev], self.P)
            if status != kn.ST_FULL:
                return events

    def replay_unchecked(self, x: np.ndarray, t: float, t_ends: np.ndarray, us: np.ndarray,
                         t_edge: float, partition: float, dt: float) -> np.ndarray | None:
        """:meth:`advance_unchecked` to each of ``t_ends`` in turn with ``us[i]`` held, each
        interval also cut at the pieces' edges (every ``partition`` [s] from ``t_edge``), in one
        compiled call (the ILO's replay after a correction; the same values as the calls one by
        one). Returns the rows [kind, t, a1, a2, x] of what the calls would have met, in order:
        the events (:meth:`event` reads one), ``EV_EDGE`` where a piece ends and ``EV_TICK`` where
        an interval does; None where a ``'stop'`` event came on the way (x then is not
        meaningful: the caller goes one call at a time)."""
        log, _, status = kn.run_replay(self.P, x, t, t_ends, us, t_edge, partition, dt)
        return log if status == kn.ST_OK else None

    def event(self, row: np.ndarray) -> Event:
        """The :class:`Event` of one event row of the kernels."""
        return _events(row[None, :], self.P)[0]

    def propagate(self, x, t0: float, t1: float, dt: float | None = None, u_y: float = 0.0
                  ) -> tuple[np.ndarray, tuple[Event, ...]]:
        """Propagate x from t0 to t1 with the pull u_y held (one tick, or more); x is not changed.

        Returns
        -------
        (x_new, events)
            The 8-vector at t1 (or where a ``'stop'`` event ended the run) and the events.
        """
        xn = _state(x, copy=True)
        return xn, self.advance(xn, t0, t1, u_y, dt)

    def propagate_zoh(self, x, t0: float, tick: float, u_seq, dt: float | None = None
                      ) -> tuple[np.ndarray, tuple[Event, ...]]:
        """``len(u_seq)`` ticks of length ``tick`` [s] from t0, the pull zero-order held:
        u_y = u_seq[i] on [t0 + i tick, t0 + (i + 1) tick]. The same numbers as calling
        :meth:`advance` tick by tick, in one compiled call (for feed-forward horizons and
        benchmarks)."""
        xn = _state(x, copy=True)
        u = np.ascontiguousarray(u_seq, dtype=float)
        _, _, ev = kn.run_zoh(self.P, xn, float(t0), float(tick), u, float(dt or self.dt))
        return xn, _events(ev, self.P)

    def step(self, x, t: float, h: float, u_y: float = 0.0) -> np.ndarray:
        """x after one RK4 step of length h from t (split where it crosses a phase switch, the
        reset applied; events dropped; a new array)."""
        return self.propagate(x, t, t + h, h, u_y)[0]

    def simulate(self, duration: float, *, x0=None, t0: float = 0.0, dt: float | None = None,
                 u_y: float = 0.0) -> Trajectory:
        """A whole run like ``simulate(model, duration, method='rk4', dt=dt)``, u_y constant."""
        return simulate_fast(self, duration, x0=x0, t0=t0, dt=dt, u_y=u_y)


def simulate_fast(model: FastModel | YoyoModel, duration: float, *, x0=None, t0: float = 0.0,
                  dt: float | None = None, u_y: float | None = None,
                  tension_only: bool = False) -> Trajectory:
    """The compiled counterpart of ``simulate(model, duration, method='rk4', dt=dt)``.

    Parameters
    ----------
    model : FastModel or YoyoModel
        θ_s held, hand fixed or force.
    duration : float
        Simulated time [s].
    x0 : sequence of 8 floats, optional
        Start state (default: fully wound, at rest).
    dt : float, optional
        Fixed step [s] (default: ``FastModel.dt``, 0.5 ms for a YoyoModel as in ``simulate``).
    u_y : float, optional
        Constant control pull [N] (force hand; default ``model.u_y`` of a YoyoModel, else 0).
    tension_only : bool
        Sample only ``t`` and ``tension`` (``x``, ``phase`` and ``centre`` are None; the events
        are all there): the drop fit's force model, ~20% faster, the same values.

    Returns
    -------
    Trajectory
        Samples at every step, ``bottoms``, ``apexes``, ``switches``, ``status`` and ``reason``,
        with the same content as the Python ``'rk4'`` path.
    """
    if isinstance(model, YoyoModel):
        ym, P, dt = model, _pack(model), dt or 5e-4
        u = model.u_y if u_y is None else u_y
    else:
        ym, P, dt = model.model, model.P, dt or model.dt
        u = 0.0 if u_y is None else u_y
    x = np.array(ym.initial_state() if x0 is None else x0, dtype=float)
    n_hint = int(duration / dt) + 64
    _, status, ev, tr = kn.run_simulate(P, x, float(t0), float(t0 + duration), float(dt), float(u), n_hint,
                                        not tension_only)
    bottoms, apexes, switches = [], [], []
    for row in ev.tolist():                  # Python floats: the values of the rows, converted once
        kind = int(row[0])
        if kind == kn.EV_SWITCH:
            switches.append({"t": row[1], "from": _PHASE_NAME[int(row[2])], "to": _PHASE_NAME[int(row[3])]})
        elif kind == kn.EV_BOTTOM and not math.isnan(row[3]):
            bottoms.append({"t": row[1], "theta_dot": row[8], "tension": row[2], "peak_tension": row[3]})
        elif kind == kn.EV_APEX:
            apexes.append({"t": row[1], "y": row[2], "climb": None if math.isnan(row[3]) else row[3],
                           "theta": row[4], "side": _PHASE_NAME[int(kn.phase_index(P, row[4]))]})
    st, reason = REASONS[int(status)]
    if tension_only:
        return Trajectory(t=tr[:, 0].copy(), x=None, phase=None, tension=tr[:, 1].copy(), centre=None,
                          bottoms=bottoms, apexes=apexes, switches=switches, status=st, reason=reason)
    return Trajectory(t=tr[:, 0].copy(), x=tr[:, 1:9].copy(), phase=tr[:, 10].astype(int),
                      tension=tr[:, 9].copy(), centre=tr[:, 11:13].copy(), bottoms=bottoms,
                      apexes=apexes, switches=switches, status=st, reason=reason)


def warm_up() -> float:
    """Compile (or load from the cache) every kernel; returns the seconds it took."""
    import time

    from yoyo.config import load_config

    t0 = time.perf_counter()
    for mode in ("fixed", "force"):
        cfg = load_config(overrides=["model.theta_s=held", f"hand.mode={mode}"])
        fm = FastModel(cfg.model_params, cfg.model, cfg.hand)
        fm.simulate(0.01)
        fm.propagate(fm.initial_state(), 0.0, 1e-3)
        fm.propagate_zoh(fm.initial_state(), 0.0, 1e-3, [0.0])
        fm.deriv(fm.initial_state())
        fm.tension(fm.initial_state())
    return time.perf_counter() - t0
