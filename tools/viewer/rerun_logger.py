r"""Rerun recording of a run: the real (MuJoCo) yo-yo and the observer's virtual one, side by side.

Entity hierarchy (one timeline, ``sim_time``, simulated seconds):

===============================  ==========================================================
``real/…``, ``virtual/…``        3D: ``hand`` (transform; static ``pad`` and ``point`` under it),
                                 ``string`` (hand → tangent point on the axle), ``yoyo``
                                 (transform: centre + orientation; static ``discs`` and the
                                 spin ``mark`` under it), ``trace`` (centre, one point per frame,
                                 shown over the last :data:`TRACE_SECONDS` by the blueprint)
``plots/<quantity>/<series>``    time series; real and virtual overlaid in one plot per
                                 quantity: ``theta``, ``theta_dot``, ``height`` (y and y_t),
                                 ``energy`` (E, E_d), ``V``, ``force`` (measured, true, detected
                                 events), ``error`` (virtual − real), ``control`` (u),
                                 ``effects`` (MuJoCo only, at the 3D rate: twist, tilt, stretch,
                                 swing, contacts)
``events``                       one text log entry per bottom event
===============================  ==========================================================

Coordinates: the MuJoCo world frame (x horizontal, y out of the motion plane, z up; hand at
``(hand.x0, 0, hand.y0)``, see ``models/yoyo.xml``). The analytic model's planar (x, y) maps to
(x, 0, y), so both yo-yos share one frame; the 3D views use ``RIGHT_HAND_Z_UP``. The virtual
disc's orientation is the rotation θ − θ_s about +y (θ is the spin relative to the string; the
MuJoCo chain's spin, pivot and swing hinges compose to the same angle).

Cheap by construction: :meth:`RunLogger.tick` appends one tuple of floats per control tick
(plus, every ``every_3d``-th tick, the 3D pose and the MuJoCo effects), and the buffers go out as columns
(``rr.send_columns``) at every bottom event and at :meth:`RunLogger.close`. Derived quantities
(energies, V, errors, the virtual geometry) are computed vectorised at flush time. Styling and
geometry are logged once, static.

Sinks (:func:`yoyo.tools.viewer.rerun_sink.open_recording`, with its flags): a ``.rrd`` file always,
plus a spawned or a running viewer, all through one ``RecordingStream.set_sinks`` with
:func:`blueprint` as the default. Reading a recording back: :mod:`yoyo.tools.viewer.rerun_reader`.
"""

from __future__ import annotations

import math

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from yoyo.control.hooks import Hook

__all__ = ["APP_ID", "TIMELINE", "TRACE_SECONDS", "RATE_3D", "RATE_SERIES", "RunLogger", "log_trajectory",
           "log_plant_samples", "log_bottoms", "log_static_side", "planar_centre", "blueprint"]

APP_ID = "yoyo_twin"
TIMELINE = "sim_time"
#: The centre trace covers this many seconds before the time cursor [s].
TRACE_SECONDS = 1.5
#: Default rate of the 3D poses [Hz] (the time series go at the control rate).
RATE_3D = 30.0                        # 3D poses per simulated second (a video-like frame rate)
#: Default rate of the time series [Hz]: 500 Hz draws the ~80 ms bottom pulse with 40 points and
#: halves the logging cost of 1 kHz (``yoyo bench``: rerun_logging_slowdown).
RATE_SERIES = 500.0

# disc geometry of models/yoyo.xml [m] (used when the plant has no MuJoCo model to read)
DISC_RADIUS, DISC_HALF_WIDTH, DISC_OFFSET = 0.028, 0.006, 0.008
PAD_OFFSET, PAD_HALF = 0.036, (0.03, 0.02, 0.004)

REAL_COLOR = (204, 26, 26)          # the MuJoCo material body_red
VIRTUAL_COLOR = (40, 110, 230)
EVENT_COLOR = (250, 180, 0)
TRUE_COLOR = (120, 120, 120)

# columns of one tick row
_T, _TH, _THD, _PH, _TEN, _YT, _CX, _CY, _CZ, _F, _U = range(11)
_VX = 11                              # the 8 virtual states follow
_NBASE = _VX + 8
_EFFECTS = ("twist_angle", "tilt_angle", "stretch", "swing_angle", "contact_count")


# -- blueprint -------------------------------------------------------------------------------------

#: (plot entity, title) of the time-series views, in display order.
PLOTS = (("theta", "θ [rad]"), ("theta_dot", "θ̇ [rad/s]"), ("height", "y, y_t [m]"),
         ("energy", "E = ½Jθ̇² [J]"), ("V", "V = ½(E − E_d)² [J²]"), ("force", "force sensor [N]"),
         ("error", "virtual − real"), ("control", "controller force u [N]"),
         ("effects", "MuJoCo effects"))


#: the view of the believed spin friction (with its 95 % interval) against the true one
PARAMS_VIEW = "spin friction e [N s/rad]: believed (95 %) vs true"


def log_params(rec, result: dict, cfg, believed_e: float) -> None:
    """The true ``real/params/{e, coulomb_friction, l}`` (the JSON's ``drift``, else the config)
    and the believed ``virtual/params/e`` (with ``e_lo``, ``e_hi``, the 95 % interval, from
    ``online``; else ``believed_e``, the one value believed throughout)."""
    t_end = float(result.get("t_end") or result.get("duration") or 0.0)
    d = result.get("drift")
    if d:
        for k in ("e", "coulomb_friction", "l"):
            _scalars(rec, f"real/params/{k}", d["t"], d[k])
    else:
        for k, v in (("e", cfg.yoyo.e), ("coulomb_friction", cfg.plant.coulomb_friction), ("l", cfg.yoyo.l)):
            _scalars(rec, f"real/params/{k}", [0.0, t_end], [v, v])
    o = result.get("online")
    if o:
        t = list(o["t"]) + [t_end]
        for k in ("e", "e_lo", "e_hi"):
            _scalars(rec, f"virtual/params/{k}", t, list(o[k]) + [o[k][-1]])
    else:
        _scalars(rec, "virtual/params/e", [0.0, t_end], [believed_e, believed_e])


def blueprint(real: bool = True, virtual: bool = True, camera: bool = False) -> rrb.Blueprint:
    """Two 3D views side by side on top (and the MuJoCo camera with ``--render``), the time
    series below (one timeline links them all)."""
    trail = rrb.VisibleTimeRanges(rrb.VisibleTimeRange(
        TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(seconds=-TRACE_SECONDS),
        end=rrb.TimeRangeBoundary.cursor_relative()))
    views = []
    for name, on, title in (("real", real, "real (MuJoCo plant)"),
                            ("virtual", virtual, "virtual (observer, analytic model)")):
        if on:
            views.append(rrb.Spatial3DView(origin=name, name=title,
                                           overrides={f"/{name}/trace": trail}))
    if camera:
        views.append(rrb.Spatial2DView(origin="real/camera", name="MuJoCo camera"))
    plots = [rrb.TimeSeriesView(origin=f"plots/{key}", name=title) for key, title in PLOTS]
    plots.append(rrb.TimeSeriesView(origin="/", contents=["+ /real/params/e", "+ /virtual/params/**"],
                                    name=PARAMS_VIEW))
    bottom = rrb.Horizontal(rrb.Grid(*plots, grid_columns=3), rrb.TextLogView(origin="events",
                                                                               name="events"),
                            column_shares=[4, 1])
    return rrb.Blueprint(rrb.Vertical(rrb.Horizontal(*views), bottom, row_shares=[3, 4]),
                         collapse_panels=True)


# -- geometry --------------------------------------------------------------------------------------

def planar_centre(spool, theta, theta_s):
    """Centre offset from the hand (cx, cy) and the unwound length L, vectorised (Eq. 4, 7, 8).

    The same formulas as :meth:`yoyo.observer.analytic.dynamics.Spool.centre` (position part only), on arrays.
    """
    th = np.asarray(theta, dtype=float)
    ths = np.broadcast_to(np.asarray(theta_s, dtype=float), th.shape)
    k = spool.l_w / (2.0 * math.pi)
    ux, uy = np.sin(ths), -np.cos(ths)
    nx, ny = np.cos(ths), np.sin(ths)
    right = th < spool.theta_b
    left = th >= spool.theta_left
    trans = ~right & ~left
    L = np.empty_like(th)
    R = np.empty_like(th)
    L[right] = spool.r_s * th[right] - 0.5 * k * th[right] ** 2
    R[right] = spool.r_s - k * th[right]
    tl = th[left] - spool.theta_left
    if spool.left_paper:
        L[left] = spool.l - (spool.r * tl - 0.5 * k * tl * tl)
    else:
        L[left] = spool.l - (spool.r * tl + 0.5 * k * tl * tl)
    R[left] = spool.r + k * tl
    L[trans], R[trans] = spool.l, 0.0
    sg = np.where(right, 1.0, -1.0)
    cx = L * ux + sg * R * nx
    cy = L * uy + sg * R * ny
    a = ths[trans] - (th[trans] - spool.theta_b)
    cx[trans] = spool.l * ux[trans] + spool.r * np.cos(a)
    cy[trans] = spool.l * uy[trans] + spool.r * np.sin(a)
    return cx, cy, L


def _quat_y(angle):
    """Quaternions (x, y, z, w) of rotations by ``angle`` about +y."""
    a = 0.5 * np.asarray(angle, dtype=float)
    z = np.zeros_like(a)
    return np.column_stack([z, np.sin(a), z, np.cos(a)])


def _disc_geometry(plant) -> tuple[float, float, float]:
    """(radius, half width, offset) of the discs [m]: the MuJoCo plant's own, else the defaults."""
    if plant.name != "mujoco":
        return DISC_RADIUS, DISC_HALF_WIDTH, DISC_OFFSET
    g = plant.model.geom("disc_left")
    return float(g.size[0]), float(g.size[1]), abs(float(g.pos[1]))


# -- static part -----------------------------------------------------------------------------------

def _log_static_body(rec, name: str, color, disc=(DISC_RADIUS, DISC_HALF_WIDTH, DISC_OFFSET)) -> None:
    rad, half, off = disc
    rec.log(name, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    alpha = 255 if name == "real" else 170
    rec.log(f"{name}/yoyo/discs", rr.Cylinders3D(
        lengths=[2 * half, 2 * half], radii=[rad, rad], centers=[[0, -off, 0], [0, off, 0]],
        rotation_axis_angles=[rr.RotationAxisAngle(axis=[1, 0, 0], degrees=90)] * 2,
        colors=[(*color, alpha)] * 2, fill_mode="solid"), static=True)
    # the spin mark: a radius on the outer face of each disc (rotates with the yo-yo)
    face = off + half + 5e-4
    rec.log(f"{name}/yoyo/mark", rr.LineStrips3D(
        [[[0, -face, 0], [0.92 * rad, -face, 0]], [[0, face, 0], [0.92 * rad, face, 0]]],
        radii=1.2e-3, colors=(255, 255, 255)), static=True)
    rec.log(f"{name}/hand/pad", rr.Boxes3D(centers=[[0, 0, PAD_OFFSET]], half_sizes=[PAD_HALF],
                                           colors=(230, 190, 150), fill_mode="solid"), static=True)
    rec.log(f"{name}/hand/point", rr.Points3D([[0, 0, 0]], radii=2e-3, colors=(60, 60, 60)), static=True)
    rec.log(f"{name}/string", rr.LineStrips3D.from_fields(radii=5e-4, colors=(240, 240, 215)), static=True)
    rec.log(f"{name}/trace", rr.Points3D.from_fields(radii=7e-4, colors=color), static=True)


def _series_style(rec, path: str, name: str, color, points: bool = False, width: float = 1.5) -> None:
    if points:
        rec.log(path, rr.SeriesPoints(colors=color, names=name, markers="diamond", marker_sizes=4.0),
                static=True)
    else:
        rec.log(path, rr.SeriesLines(colors=color, names=name, widths=width), static=True)


def _log_static_plots(rec, real: bool, virtual: bool, effects: bool) -> None:
    sides = [("real", REAL_COLOR)] * real + [("virtual", VIRTUAL_COLOR)] * virtual
    for side, col in sides:
        for q in ("theta", "theta_dot", "energy", "V"):
            _series_style(rec, f"plots/{q}/{side}", side, col)
        _series_style(rec, f"plots/height/{side}_y", f"{side} y", col)
        _series_style(rec, f"plots/height/{side}_hand", f"{side} y_t", tuple(c // 2 for c in col), width=1.0)
    if real:
        _series_style(rec, "plots/force/true", "true tension", TRUE_COLOR, width=1.0)
        _series_style(rec, "plots/theta_dot/true_bottoms", "true θ̇ at bottom", TRUE_COLOR, points=True)
    if virtual:
        _series_style(rec, "plots/force/measured", "force sensor", REAL_COLOR)
        _series_style(rec, "plots/force/events", "detected bottom (peak)", EVENT_COLOR, points=True)
        _series_style(rec, "plots/theta_dot/events", "θ̇ estimate after correction", EVENT_COLOR,
                      points=True)
        _series_style(rec, "plots/V/events", "V at bottom (ξ_k)", EVENT_COLOR, points=True)
        _series_style(rec, "plots/energy/E_d", "E_d", EVENT_COLOR, width=1.0)
        _series_style(rec, "plots/control/u", "u", VIRTUAL_COLOR)
    if real and virtual:
        _series_style(rec, "plots/error/theta", "θ̂ − θ [rad]", (120, 60, 180))
        _series_style(rec, "plots/error/theta_dot", "θ̇̂ − θ̇ [rad/s]", (30, 160, 120))
    if effects:
        for i, name in enumerate(_EFFECTS):
            _series_style(rec, f"plots/effects/{name}", name, [(200, 120, 0), (0, 150, 200),
                                                               (150, 0, 150), (90, 90, 90),
                                                               (0, 0, 0)][i], width=1.0)


# -- sending ---------------------------------------------------------------------------------------

def _times(t) -> list:
    return [rr.TimeColumn(TIMELINE, duration=np.asarray(t, dtype=float))]


def _scalars(rec, path: str, t, values) -> None:
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v)
    if ok.any():
        rec.send_columns(path, indexes=_times(np.asarray(t)[ok]), columns=rr.Scalars.columns(scalars=v[ok]))


def _send_pose(rec, name: str, t, hand, end, centre, quat) -> None:
    """Columns of the 3D part: hand transform, string, yo-yo transform, trace."""
    n = len(t)
    if n == 0:
        return
    idx = _times(t)
    rec.send_columns(f"{name}/hand", indexes=idx, columns=rr.Transform3D.columns(translation=hand))
    strips = np.stack([hand, end], axis=1)
    rec.send_columns(f"{name}/string", indexes=idx,
                     columns=rr.LineStrips3D.columns(strips=strips).partition(np.ones(n, int)))
    rec.send_columns(f"{name}/yoyo", indexes=idx,
                     columns=rr.Transform3D.columns(translation=centre, quaternion=quat))
    rec.send_columns(f"{name}/trace", indexes=idx,
                     columns=rr.Points3D.columns(positions=centre).partition(np.ones(n, int)))


def log_static_side(rec, name: str, disc=(DISC_RADIUS, DISC_HALF_WIDTH, DISC_OFFSET)) -> None:
    """Static geometry and plot styling of one side only (``yoyo simulate``)."""
    real = name == "real"
    _log_static_body(rec, name, REAL_COLOR if real else VIRTUAL_COLOR, disc)
    _log_static_plots(rec, real=real, virtual=not real, effects=real)
    if not real:
        _series_style(rec, "plots/force/model", "model tension", VIRTUAL_COLOR)


def log_bottoms(rec, name: str, result: dict) -> None:
    """The run's bottoms (JSON ``bottoms``) as markers on the θ̇ and force plots, and as text."""
    b = [x for x in result.get("bottoms", []) if x.get("theta_dot") is not None]
    path = "plots/theta_dot/true_bottoms" if name == "real" else "plots/theta_dot/events"
    if b:
        _scalars(rec, path, [x["t"] for x in b], [x["theta_dot"] for x in b])
        _scalars(rec, "plots/force/events", [x["t"] for x in b], [x["peak_tension"] for x in b])
        if name == "real":
            _series_style(rec, "plots/force/events", "bottom (peak)", EVENT_COLOR, points=True)
    for k, x in enumerate(b):
        rec.set_time(TIMELINE, duration=x["t"])
        rec.log("events", rr.TextLog(f"bottom {k} at t = {x['t']:.4f} s: θ̇ {x['theta_dot']:.4g} rad/s, "
                                     f"peak tension {x['peak_tension']:.4g} N", level="INFO"))
    for a in result.get("apexes", []):
        rec.set_time(TIMELINE, duration=a["t"])
        climb = "n/a" if a.get("climb") is None else f"{a['climb']:.4f} m"
        rec.log("events", rr.TextLog(f"apex at t = {a['t']:.4f} s: climb {climb}", level="DEBUG"))


def log_plant_samples(rec, cfg, s) -> None:
    """``yoyo simulate --plant mujoco`` samples (the CSV columns of ``yoyo.twin.open_loop``) under real/.

    The hand is clamped at (x0, y0); the string runs from it along the string angle θ_s for the
    unwound length plus the stretch; the disc orientation is θ − θ_s about +y (the CSV has no
    quaternion, so the wobble shows in ``plots/effects`` and in the centre, not in the discs).
    """
    log_static_side(rec, "real")
    t = s["t"]
    _scalars(rec, "plots/theta/real", t, s["theta"])
    _scalars(rec, "plots/theta_dot/real", t, s["theta_dot"])
    _scalars(rec, "plots/height/real_y", t, s["y"])
    _scalars(rec, "plots/height/real_hand", t, np.full(len(t), cfg.hand.y0))
    _scalars(rec, "plots/energy/real", t, 0.5 * cfg.yoyo.J * s["theta_dot"] ** 2)
    _scalars(rec, "plots/force/true", t, s["tension"])
    for col, name in (("twist", "twist_angle"), ("tilt", "tilt_angle"), ("stretch", "stretch"),
                      ("swing", "swing_angle"), ("ncon", "contact_count")):
        _scalars(rec, f"plots/effects/{name}", t, s[col])
    st = slice(None, None, 10)
    n = len(t[st])
    z = np.zeros(n)
    hand = np.column_stack([np.full(n, cfg.hand.x0), z, np.full(n, cfg.hand.y0)])
    ths, ell = s["swing"][st], s["L"][st] + s["stretch"][st]
    end = hand + np.column_stack([ell * np.sin(ths), z, -ell * np.cos(ths)])
    centre = np.column_stack([s["x"][st], s["z"][st], s["y"][st]])    # CSV y is up, z out of plane
    _send_pose(rec, "real", t[st], hand, end, centre, _quat_y(s["theta"][st] - ths))


def log_trajectory(rec, name: str, model, t, x, tension=None, every_3d: int = 1,
                   tension_path: str = "plots/force/true") -> None:
    """Log a sampled analytic-model run (states ``x``, shape (n, 8)) under ``name``/ and plots/."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    cx, cy, L = planar_centre(model.spool, x[:, 0], x[:, 1])
    xt, yt = x[:, 2], x[:, 3]
    p = model.params
    _scalars(rec, f"plots/theta/{name}", t, x[:, 0])
    _scalars(rec, f"plots/theta_dot/{name}", t, x[:, 4])
    _scalars(rec, f"plots/height/{name}_y", t, cy + yt)
    _scalars(rec, f"plots/height/{name}_hand", t, yt)
    _scalars(rec, f"plots/energy/{name}", t, 0.5 * p.J * x[:, 4] ** 2)
    if tension is not None:
        _scalars(rec, tension_path, t, tension)
    s = slice(None, None, max(1, every_3d))
    ths = x[s, 1]
    z = np.zeros_like(ths)
    hand = np.column_stack([xt[s], z, yt[s]])
    end = hand + np.column_stack([L[s] * np.sin(ths), z, -L[s] * np.cos(ths)])
    centre = np.column_stack([cx[s] + xt[s], z, cy[s] + yt[s]])
    _send_pose(rec, name, t[s], hand, end, centre, _quat_y(x[s, 0] - ths))


# -- the closed-loop logger ------------------------------------------------------------------------

class RunLogger(Hook):
    """Rerun recorder of the closed loop: a :class:`~yoyo.control.hooks.Hook` of
    :class:`~yoyo.control.loop.ClosedLoop` (``after_step`` buffers, ``event`` logs a bottom).

    Parameters
    ----------
    rec : rerun.RecordingStream
        Where to log (see :func:`yoyo.tools.viewer.rerun_sink.open_recording`).
    cfg : Config
        The run's config (true J for the real energy, model J for the virtual one).
    rate_3d : float
        Rate of the 3D poses [Hz].
    rate_series : float
        Rate of the time series [Hz] (at most the control rate; events are logged exactly).
    flush_rows : int
        Send the buffered series at least every this many rows.
    live : bool
        A viewer watches (``--spawn``/``--connect``): also send the series at every bottom.
    render : bool
        Also log the MuJoCo offscreen camera (``real/camera``, JPEG) at every 3D pose
        (``--render``; needs an OpenGL context: ``MUJOCO_GL=egl`` on a machine without display).
    """

    def __init__(self, rec: rr.RecordingStream, cfg, rate_3d: float = RATE_3D,
                 rate_series: float = RATE_SERIES, flush_rows: int = 5000, live: bool = False,
                 render: bool = False):
        self.rec = rec
        self.cfg = cfg
        self.live = live
        self.render = render
        self._camera = None
        self.every_series = max(1, int(round(cfg.run.control_rate / rate_series)))
        # 3D poses on a subset of the recorded rows
        self.every_3d = self.every_series * max(
            1, int(round(cfg.run.control_rate / (rate_3d * self.every_series))))
        self.flush_rows = flush_rows
        self.E_d = cfg.control.E_d
        self._flat: list[float] = []           # rows of the current batch, flattened
        self._nrow = 0
        self._pose: list[tuple] = []      # real 3D pose rows (every every_3d-th tick)
        self._pose_i: list[int] = []      # index of the tick row of each pose row
        self._n = 0
        self._started = False
        self._obs = None
        self._model = None
        self._ed_t: list[float] = []
        self._ed_v: list[float] = []
        self.events: list[dict] = []
        self.n_sent = 0

    # -- first tick: what the plant offers --------------------------------------------------------

    def start(self, loop) -> None:
        """Static geometry and styling, from what the plant offers."""
        plant, observer = loop.plant, loop.robot.observer
        self._obs = observer
        self._model = observer.model
        self._mujoco = plant.name == "mujoco"
        self._effect_names = list(plant.effects())
        self._plant = plant
        if self.render and self._mujoco:
            self._camera = PlantCamera(plant)
        rec = self.rec
        _log_static_body(rec, "real", REAL_COLOR, _disc_geometry(plant))
        _log_static_body(rec, "virtual", VIRTUAL_COLOR)
        _log_static_plots(rec, True, True, bool(self._effect_names))
        # on the timeline, not static: static data of an entity shadows all its temporal data in
        # the viewer, which hid every event line behind this one
        rec.set_time(TIMELINE, duration=0.0)
        rec.log("events", rr.TextLog(f"closed loop on the {plant.name} plant; entities real/, "
                                     "virtual/, plots/", level="INFO"))
        self._started = True

    # -- the hooks ----------------------------------------------------------------------------------

    def after_step(self, loop) -> None:
        """One control tick: buffer the state (no Rerun call here)."""
        if self._n % self.every_series:
            self._n += 1
            return
        plant, observer = loop.plant, self._obs
        t = plant.time
        # one flat list of floats, turned into an array at flush time (cheaper per tick than
        # numpy row assignments or tuples of numpy scalars)
        flat = self._flat
        flat.extend((t, plant.theta(), plant.theta_dot(), plant.phase(), plant.tension(),
                     plant.hand_position()))
        flat.extend(plant.centre().tolist())
        flat.append(loop.reading.force)
        flat.append(loop.robot.command)
        flat.extend(observer.x.tolist())
        self._nrow += 1
        if self._n % self.every_3d == 0:
            if self._camera is not None:
                self._camera.log(self.rec, t, plant)
            top, end = plant.string_points()
            self._pose.append((*top, *end, *plant.disc_quat(), *plant.effects().values()))
            self._pose_i.append(self._nrow - 1)
        self._n += 1
        if self._nrow >= self.flush_rows:
            self.flush()

    def event(self, loop, record: dict) -> None:
        """A bottom event as the loop handled it: the markers and the text (and, when a viewer
        watches live, a flush of the buffered series first, so the plots keep up)."""
        if self.live:
            self.flush()
        self.events.append(record)
        rec = self.rec
        te = record["t_event"]
        if record.get("E_d") is not None:
            self.E_d = record["E_d"]
            self._ed_t.append(te)
            self._ed_v.append(record["E_d"])
            _scalars(rec, "plots/energy/E_d", [te], [record["E_d"]])
        if record["status"] != "rejected":
            if record.get("peak_tension") is not None:
                _scalars(rec, "plots/force/events", [te], [record["peak_tension"]])
            _scalars(rec, "plots/theta_dot/events", [te], [record["theta_dot_est"]])
            if record.get("V") is not None:
                _scalars(rec, "plots/V/events", [te], [record["V"]])
        rec.set_time(TIMELINE, duration=te)
        rec.log("events", rr.TextLog(event_text(record, self._obs), level=_LEVEL[record["status"]]))

    # -- sending ------------------------------------------------------------------------------------

    def flush(self) -> None:
        """Send the buffered ticks as columns."""
        if not self._nrow:
            return
        a = np.array(self._flat, dtype=float).reshape(self._nrow, -1)
        self._flat = []
        pose = np.array(self._pose, dtype=float) if self._pose else None
        pose_i = np.array(self._pose_i, dtype=int)
        self._nrow, self._pose, self._pose_i = 0, [], []
        self.n_sent += len(a)
        rec, cfg = self.rec, self.cfg
        t = a[:, _T]
        v = a[:, _VX:_NBASE]
        # real
        _scalars(rec, "plots/theta/real", t, a[:, _TH])
        _scalars(rec, "plots/theta_dot/real", t, a[:, _THD])
        _scalars(rec, "plots/height/real_y", t, a[:, _CZ])
        _scalars(rec, "plots/height/real_hand", t, a[:, _YT])
        E_real = 0.5 * cfg.yoyo.J * a[:, _THD] ** 2
        _scalars(rec, "plots/energy/real", t, E_real)
        _scalars(rec, "plots/force/true", t, a[:, _TEN])
        # virtual
        cx, cy, L = planar_centre(self._model.spool, v[:, 0], v[:, 1])
        _scalars(rec, "plots/theta/virtual", t, v[:, 0])
        _scalars(rec, "plots/theta_dot/virtual", t, v[:, 4])
        _scalars(rec, "plots/height/virtual_y", t, cy + v[:, 3])
        _scalars(rec, "plots/height/virtual_hand", t, v[:, 3])
        E_virt = 0.5 * self._model.params.J * v[:, 4] ** 2
        _scalars(rec, "plots/energy/virtual", t, E_virt)
        if self.E_d is not None:
            _scalars(rec, "plots/V/real", t, 0.5 * (E_real - self.E_d) ** 2)
            _scalars(rec, "plots/V/virtual", t, 0.5 * (E_virt - self.E_d) ** 2)
        _scalars(rec, "plots/force/measured", t, a[:, _F])
        _scalars(rec, "plots/control/u", t, a[:, _U])
        _scalars(rec, "plots/error/theta", t, v[:, 0] - a[:, _TH])
        _scalars(rec, "plots/error/theta_dot", t, v[:, 4] - a[:, _THD])
        # 3D (and the MuJoCo effects, slow, at the same rate)
        if pose is None:
            return
        tp = t[pose_i]
        for j, name in enumerate(self._effect_names):
            _scalars(rec, f"plots/effects/{name}", tp, pose[:, 10 + j])
        vp = v[pose_i]
        z = np.zeros(len(tp))
        hand_v = np.column_stack([vp[:, 2], z, vp[:, 3]])
        ths = vp[:, 1]
        end_v = hand_v + np.column_stack([L[pose_i] * np.sin(ths), z, -L[pose_i] * np.cos(ths)])
        centre_v = np.column_stack([cx[pose_i] + vp[:, 2], z, cy[pose_i] + vp[:, 3]])
        _send_pose(rec, "virtual", tp, hand_v, end_v, centre_v, _quat_y(vp[:, 0] - ths))
        centre_r = a[pose_i][:, [_CX, _CY, _CZ]]
        hand_r, end_r = pose[:, 0:3], pose[:, 3:6]
        quat_r = pose[:, [7, 8, 9, 6]]                      # (w, x, y, z) -> Rerun's (x, y, z, w)
        _send_pose(rec, "real", tp, hand_r, end_r, centre_r, quat_r)

    def close(self, result: dict | None = None) -> None:
        """Flush; with the run's JSON, also mark the true bottoms and log the outcome."""
        self.flush()
        if result is not None:
            log_params(self.rec, result, self.cfg, self._model.params.e)
            tb = [(b["t_true"], b["theta_dot"]) for b in result.get("bottoms", [])
                  if b.get("t_true") is not None]
            if tb:
                _scalars(self.rec, "plots/theta_dot/true_bottoms", *zip(*tb))
            self.rec.set_time(TIMELINE, duration=float(result.get("duration", 0.0)))
            self.rec.log("events", rr.TextLog(
                f"run ended: status {result.get('status')} {result.get('reason') or ''}".strip(),
                level="INFO" if result.get("status") == "ok" else "WARN"))


_LEVEL = {"corrected": "INFO", "resync": "WARN", "rejected": "DEBUG"}


def _fmt(v, spec=".4g") -> str:
    if v is None:
        return "n/a"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x, spec) for x in v) + "]"
    if isinstance(v, complex):
        return f"{v.real:{spec}}{v.imag:+{spec}}j"
    try:
        return format(float(v), spec)
    except (TypeError, ValueError):
        return str(v)


class PlantCamera:
    """The MuJoCo offscreen renderer looking at the yo-yo from the front (the x-z plane)."""

    def __init__(self, plant, width: int = 320, height: int = 240):
        import mujoco

        self.renderer = mujoco.Renderer(plant.model, height, width)
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.lookat[:] = (0.0, 0.0, -0.055)
        self.cam.distance = 0.32
        self.cam.azimuth = 90.0
        self.cam.elevation = -5.0

    def log(self, rec, t: float, plant) -> None:
        self.renderer.update_scene(plant.data, camera=self.cam)
        rec.set_time(TIMELINE, duration=t)
        rec.log("real/camera", rr.Image(self.renderer.render()).compress(jpeg_quality=80))


def event_text(r: dict, observer=None) -> str:
    """One line per bottom event (bottom k at t, innovation, gain, phase, θ̇ before/after, V)."""
    phase = ""
    if observer is not None:
        phase = f", virtual phase now {observer.phase.name.lower()}"
    gain = r.get("gain") or []
    gain_flat = [g for row in gain for g in (row if isinstance(row, (list, tuple)) else [row])]
    s = (f"bottom {r['k']} at t = {r['t_event']:.4f} s (detected {r['t_detected']:.4f} s): "
         f"{r['status']}; innovation {_fmt(r.get('innovation'))} rad, gain {_fmt(gain_flat)}, "
         f"θ̇ {_fmt(r.get('theta_dot_before'))} → {_fmt(r.get('theta_dot_after'))} rad/s, "
         f"peak {_fmt(r.get('peak_tension'))} N{phase}")
    if r.get("V") is not None:
        s += (f"; E {_fmt(r.get('E'))} J, E_d {_fmt(r.get('E_d'))} J, V {_fmt(r['V'])} J², "
              f"alpha {_fmt(r.get('alpha'))}")
    return s
