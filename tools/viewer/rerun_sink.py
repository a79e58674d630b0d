"""The Rerun flags of ``yoyo run`` / ``yoyo simulate``, the recording's sinks and the glue around a run.

Kept apart from :mod:`yoyo.tools.viewer.rerun_logger` (what is logged) so that building the
``yoyo`` parser does not import the Rerun SDK; everything Rerun is imported only when a recording
is made (:func:`open_recording`, :func:`close_recording`).

- ``--rrd PATH``: the recording's file (default ``runs/<command>-<YYYYmmdd-HHMMSS>.rrd``);
- ``--spawn``: also open a viewer and stream to it; ``--connect [URL]``: also stream to a running
  viewer (default URL :data:`DEFAULT_URL`); ``--no-rerun``: no recording.

(``rr.script_add_args`` is not used as is: its ``--connect`` takes no URL, it has no ``--rrd``
(DESIGN §5), and ``rr.script_setup`` picks one sink and spawns a viewer unless ``--headless``;
here the file is always written and a viewer is an extra sink.)
"""

from __future__ import annotations

import datetime as _dt
import os
import tempfile
import uuid
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import rerun as rr

__all__ = ["DEFAULT_URL", "add_arguments", "check_rrd_path", "default_rrd_path", "open_recording",
           "close_recording", "start_run", "finish_run", "log_simulate", "simulate_csv_path"]

DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"


def add_arguments(p) -> None:
    g = p.add_argument_group("Rerun recording")
    g.add_argument("--rrd", metavar="PATH",
                   help="write the Rerun recording here (default: runs/<command>-<timestamp>.rrd)")
    g.add_argument("--spawn", action="store_true", help="also open a Rerun viewer and stream to it")
    g.add_argument("--connect", nargs="?", const=DEFAULT_URL, default=None, metavar="URL",
                   help=f"also stream to a running Rerun viewer (default URL {DEFAULT_URL})")
    g.add_argument("--no-rerun", action="store_true", help="no Rerun recording")
    g.add_argument("--render", action="store_true",
                   help="also record the MuJoCo offscreen camera (real/camera, 30 Hz, JPEG); "
                        "MUJOCO_GL=egl is used when there is no display")


def default_rrd_path(command: str, runs_dir: str | os.PathLike = "runs") -> Path:
    """``runs/<command>-<YYYYmmdd-HHMMSS>.rrd``, with ``-2``, ``-3``... if that file exists (two
    runs started in the same second must not overwrite each other)."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    path = Path(runs_dir) / f"{command}-{stamp}.rrd"
    k = 2
    while path.exists():
        path = Path(runs_dir) / f"{command}-{stamp}-{k}.rrd"
        k += 1
    return path


def check_rrd_path(args) -> None:
    """One-line UsageError before recording starts if the ``.rrd`` cannot be written (the
    Rerun FileSink would otherwise fail in Rust with a traceback)."""
    from yoyo.files import UsageError, check_output_path

    if getattr(args, "rrd", None):
        check_output_path(args.rrd, "--rrd", regular=True)
    elif not getattr(args, "no_rerun", False):
        runs = Path("runs")
        if runs.exists() and not runs.is_dir():
            raise UsageError("runs: not a directory (the default --rrd goes to runs/); "
                             "give --rrd PATH or --no-rerun")
        check_output_path((runs if runs.is_dir() else Path(".")) / "x.rrd", "--rrd (default runs/)")


def open_recording(args, command: str, real: bool = True, virtual: bool = True
                   ) -> tuple[rr.RecordingStream | None, Path | None]:
    """The recording stream for ``args`` (None when ``--no-rerun``) and the ``.rrd`` path: a file
    sink always, plus a spawned (``--spawn``) or a running (``--connect``) viewer, with the
    blueprint of :func:`yoyo.tools.viewer.rerun_logger.blueprint` as the default."""
    if getattr(args, "no_rerun", False):
        return None, None
    import rerun as rr

    from yoyo.tools.viewer.rerun_logger import APP_ID, blueprint

    path = Path(args.rrd) if getattr(args, "rrd", None) else default_rrd_path(command)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APP_ID, recording_id=uuid.uuid4())
    sinks: list = [rr.FileSink(str(path))]
    url = getattr(args, "connect", None)
    if getattr(args, "spawn", False):
        rr.spawn(connect=False)
        url = url or DEFAULT_URL
    if url:
        sinks.append(rr.GrpcSink(url))
    rec.set_sinks(*sinks, default_blueprint=blueprint(real=real, virtual=virtual,
                                                      camera=bool(getattr(args, "render", False))))
    rec.send_recording_name(f"yoyo {command}")
    return rec, path


def close_recording(rec: rr.RecordingStream | None) -> None:
    """Flush the recording to its sinks and disconnect (nothing for None)."""
    if rec is not None:
        rec.flush()
        rec.disconnect()


def start_run(args, cfg, command: str = "run"):
    """A :class:`~yoyo.tools.viewer.rerun_logger.RunLogger` for the closed loop (None with ``--no-rerun``)."""
    if getattr(args, "no_rerun", False):
        return None
    check_rrd_path(args)
    if getattr(args, "render", False) and "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        # MuJoCo picks its OpenGL backend when it is first imported: offscreen EGL, before that
        os.environ["MUJOCO_GL"] = "egl"
    from yoyo.tools.viewer.rerun_logger import RunLogger

    rec, path = open_recording(args, command)
    logger = RunLogger(rec, cfg, live=bool(getattr(args, "spawn", False) or getattr(args, "connect", None)),
                       render=bool(getattr(args, "render", False)))
    logger.path = path
    return logger


def finish_run(logger, result: dict) -> None:
    """Close the recording, print its path and put it in the JSON (``rrd``)."""
    if logger is None:
        return
    logger.close(result)
    close_recording(logger.rec)
    result["rrd"] = str(logger.path)
    print(f"Rerun recording: {logger.path}  (open it with: rerun {logger.path})")


def simulate_csv_path(args) -> tuple[str | None, bool]:
    """(CSV path for ``simulate_plant``, whether it is a scratch file to delete afterwards).

    The MuJoCo open-loop samples reach the recording through the run's CSV (``--csv`` if given,
    else a scratch file), the only sampled output :func:`yoyo.twin.open_loop.simulate_plant` has.
    """
    if args.csv or getattr(args, "no_rerun", False):
        return args.csv, False
    fd, tmp = tempfile.mkstemp(prefix="yoyo-simulate-", suffix=".csv")
    os.close(fd)
    return tmp, True


def log_simulate(args, cfg, result: dict, model=None, trajectory=None, csv_path=None) -> None:
    """Record ``yoyo simulate``: the analytic model under ``virtual/``, the MuJoCo plant under ``real/``.

    (The analytic model is what the observer's virtual yo-yo is, so it keeps that name; an
    open-loop run has one yo-yo, so the recording has only that side.)
    """
    if getattr(args, "no_rerun", False):
        return
    check_rrd_path(args)
    import numpy as np

    from yoyo.tools.viewer import rerun_logger as rl

    real = result["plant"] == "mujoco"
    rec, path = open_recording(args, "simulate", real=real, virtual=not real)
    name = "real" if real else "virtual"
    if real:
        rl.log_plant_samples(rec, cfg, np.genfromtxt(csv_path, delimiter=",", names=True))
    else:
        t = np.asarray(trajectory.t)
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 1e-3
        stride = max(1, int(round(1e-3 / dt)))            # ~1 kHz series, 100 Hz poses
        rl.log_static_side(rec, name)
        rl.log_trajectory(rec, name, model, t[::stride], np.asarray(trajectory.x)[::stride],
                          tension=np.asarray(trajectory.tension)[::stride], every_3d=10,
                          tension_path="plots/force/model")
    rl.log_bottoms(rec, name, result)
    close_recording(rec)
    result["rrd"] = str(path)        # printed by the command after its summary
