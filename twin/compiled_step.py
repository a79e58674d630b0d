r"""The plant's stepping loop as compiled code: MuJoCo's C ``mj_step`` called from numba.

:meth:`yoyo.twin.mujoco_plant.MujocoPlant.step` spent ~10 µs of Python per 1 ms control tick
around ~40 µs of ``mj_step`` (docs/speed.md). Here the same loop runs in one numba call per
tick: it batches the steps clear of an event angle (:func:`steps_clear_of_events`, one source
compiled for both paths), sets the spin friction's lever arm (and the twist coupling) before each
batch, calls the C library's ``mj_step`` on the plant's own ``mjModel``/``mjData`` (their
addresses), and returns to Python after a batch that needs the event logic (in the transition,
near an event angle, an apex) or at the end, after checking MuJoCo's warning counters and the
tilt. The state it writes is the ``MjData`` that the plant's numpy views share, so the Python
event logic and every reader see it as before: the two paths are the same operations in the
same order, bit for bit (``tests/twin/test_compiled_step.py`` against the Python twin,
:meth:`MujocoPlant.step_python`).

The C function is found by name: the package's own ``libmujoco`` (the one its Python bindings
use) is loaded into LLVM's symbol table, so the kernel caches like the other numba kernels.
Where that library is not found, :data:`AVAILABLE` is False and the plant steps in Python.

One caveat: the bindings turn a MuJoCo *error* (``mju_error``, e.g. its arena overflowing) into
a Python exception only around their own calls; from here it reaches MuJoCo's default handler,
which ends the process. This model's arena is sized for its one hand contact and never came
near it; MuJoCo's *warnings* (instabilities) are counted and raised as before.
"""

from __future__ import annotations

import glob
import math
import os

import mujoco
import numpy as np
from llvmlite import binding
from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["AVAILABLE", "steps_clear_of_events", "step_batches", "kernel_buffers", "DONE", "WARNED",
           "TILTED"]

#: :func:`step_batches`' codes: all steps done and checked; a new MuJoCo warning; tilted over
DONE, WARNED, TILTED = -1, -2, -3


def steps_clear_of_events(th0: float, thd0: float, e0: float, e1: float, e2: float, remaining: int,
                          dt: float, c: float) -> int:
    """How many of the ``remaining`` steps of ``dt`` [s] may go in one batch from θ0 [rad] at
    θ̇0 [rad/s] without reaching an event angle e0 < e1 < e2 (at least 1).

    Half the distance to the next event angle ahead at the current rate, and the distance
    reachable from rest at 1/c rad/s² (:func:`~yoyo.twin.mujoco_plant.spin_acceleration_bound`:
    c = 0.01 s²/rad, 100 rad/s², for TABLE II's yo-yo); with no event angle ahead, θ̇ may still
    reverse (an apex) and bring one back: the time to stop at 1/c plus the time to come back to
    the nearest event angle (the first alone bounds it when it is longer than what is left)."""
    if thd0 >= 0.0:
        dist = e0 - th0 if th0 < e0 else (e1 - th0 if th0 < e1 else (e2 - th0 if th0 < e2 else -1.0))
    else:
        dist = th0 - e2 if th0 > e2 else (th0 - e1 if th0 > e1 else (th0 - e0 if th0 > e0 else -1.0))
    if dist < 0.0:
        stop = (thd0 if thd0 > 0.0 else -thd0) * c
        if stop >= remaining * dt:
            return remaining
        back = min(abs(th0 - e0), abs(th0 - e1), abs(th0 - e2))
        k = int((stop + math.sqrt(back * c)) / dt)
    else:
        a = 0.5 * dist / (abs(thd0) * dt + 1e-300)
        b = math.sqrt(dist * c) / dt
        k = int(a if a < b else b)
    return 1 if k < 1 else (remaining if k > remaining else k)


def _library() -> str | None:
    """The path of the ``libmujoco`` shared library the bindings ship with, or None."""
    here = os.path.dirname(mujoco.__file__)
    for pattern in (f"libmujoco.so.{mujoco.__version__}", "libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(glob.glob(os.path.join(here, pattern)))
        if found:
            return found[0]
    return None


#: :func:`step_batches`' integer buffer: the addresses of mjModel, mjData and the arrays it reads
#: and writes (qpos, qvel, ctrl, qfrc_applied, warning[0].number), their sizes, then the indices
I_M, I_D, I_QPOS, I_QVEL, I_CTRL, I_QFRC, I_WARN, I_NQ, I_NV, I_NU, I_NWARN = range(11)
I_QS, I_QP, I_VS, I_VP, I_LEVER, I_FRIC, I_TWIST, I_TILT = range(11, 19)
#: its float buffer: the step, the bound, the event angles, the twist coupling, the tilt limit,
#: then (θ0, θ1, θ̇0, θ̇1, k) of the batch that returned to Python
F_DT, F_C, F_E0, F_E1, F_E2, F_TWIST, F_TILT, F_OUT = range(8)


@intrinsic
def _pointer(typingctx, address):
    """An integer address as a void pointer (to view MjData's arrays with ``carray``)."""
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)
    return types.voidptr(address), codegen


# The kernel is a module-level function, its callees module globals: numba keys a cached closure
# by its cells' pickles, and a dispatcher's pickle differs from process to process, so a closure
# here was compiled again (and a new cache entry written) by every process (~1-1.3 s each).
_LIBRARY = _library()
if _LIBRARY is not None:
    binding.load_library_permanently(_LIBRARY)
#: void mj_step(const mjModel*, mjData*): two pointers, passed as integers of their width
_MJ_STEP = types.ExternalFunction("mj_step", types.void(types.intp, types.intp))
_clear = njit(cache=True)(steps_clear_of_events)


@njit(cache=True)
def _batches(ia, fa, n, transition):
    # MjData's arrays, viewed in place (two arguments dispatch ~1 µs faster than nine)
    q = carray(_pointer(ia[I_QPOS]), ia[I_NQ], np.float64)
    v = carray(_pointer(ia[I_QVEL]), ia[I_NV], np.float64)
    ctrl = carray(_pointer(ia[I_CTRL]), ia[I_NU], np.float64)
    qfrc = carray(_pointer(ia[I_QFRC]), ia[I_NV], np.float64)
    warning = carray(_pointer(ia[I_WARN]), 2 * ia[I_NWARN] - 1, np.int32)   # {lastinfo, number}
    m_addr, d_addr = ia[I_M], ia[I_D]
    qs, qp, vs, vp = ia[I_QS], ia[I_QP], ia[I_VS], ia[I_VP]
    q_lever, u_fric, v_twist, q_tilt = ia[I_LEVER], ia[I_FRIC], ia[I_TWIST], ia[I_TILT]
    dt, c, e0, e1, e2 = fa[F_DT], fa[F_C], fa[F_E0], fa[F_E1], fa[F_E2]
    twist, tilt_limit = fa[F_TWIST], fa[F_TILT]
    remaining = n
    while remaining > 0:
        th0 = q[qs] + q[qp]
        thd0 = v[vs] + v[vp]
        k = _clear(th0, thd0, e0, e1, e2, remaining, dt, c)
        lever = q[q_lever]
        ctrl[u_fric] = lever                  # spin friction -e R(θ) θ̇: ctrl = R
        if twist != 0.0:
            qfrc[v_twist] = twist * lever * thd0
        for _ in range(k):
            _MJ_STEP(m_addr, d_addr)
        remaining -= k
        th1 = q[qs] + q[qp]
        thd1 = v[vs] + v[vp]
        lo, hi = (th0, th1) if th0 < th1 else (th1, th0)
        if transition or (lo < e2 and hi >= e0) or ((thd0 > 0.0) != (thd1 > 0.0) and thd0 != 0.0):
            o = F_OUT
            fa[o], fa[o + 1], fa[o + 2], fa[o + 3], fa[o + 4] = th0, th1, thd0, thd1, k
            return remaining              # the event logic is Python's: back after it
    for i in range(ia[I_NWARN]):
        if warning[2 * i] != 0:
            return WARNED
    if q_tilt >= 0 and not -tilt_limit <= q[q_tilt] <= tilt_limit:
        return TILTED
    return DONE


def kernel_buffers(model: mujoco.MjModel, data: mujoco.MjData, indices) -> tuple[np.ndarray, np.ndarray]:
    """(ia, fa) for :func:`step_batches` on ``model``/``data``, with the plant's joint, actuator
    and DOF ``indices`` (spin, pivot qpos; spin, pivot qvel; lever qpos; friction actuator; twist
    DOF or 0; tilt qpos or -1); fa's parameters are the plant's to fill."""
    w = data.warning.number
    assert w.strides == (8,) and data.qpos.flags.c_contiguous
    ia = np.array([model._address, data._address, data.qpos.ctypes.data, data.qvel.ctypes.data,
                   data.ctrl.ctypes.data, data.qfrc_applied.ctypes.data, w.ctypes.data,
                   model.nq, model.nv, model.nu, w.size, *indices], dtype=np.int64)
    return ia, np.zeros(F_OUT + 5)


#: the compiled loop (None where the C library is not found): see the module docstring
step_batches = _batches if _LIBRARY is not None else None
AVAILABLE = step_batches is not None
