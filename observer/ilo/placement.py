"""The observer's pole placement, at the cost of its one-output case (issue 20).

:func:`scipy.signal.place_poles` takes ~0.5 ms for the ILO's 2x2 (θ, θ̇) block with one output,
most of it in checking its inputs, in the wrappers of its small LAPACK calls and in a closing
eigen-decomposition of its own result that the observer does not use: a third of an ILO
correction. :func:`place_one_output` runs the steps scipy runs for that case (one input of rank
one, real poles: the poles sorted, the QR of B, one QR per pole for its null space, the complex
transfer matrix and the two solves; no iteration, since the gain is unique) in the same order on
the same numbers, its QRs as the LAPACK calls :func:`scipy.linalg.qr` makes, so its gain is
bit-identical to scipy's (``tests/observer/test_placement.py`` asserts exact equality); every
other case goes to scipy. A formula such as Ackermann's gives the same gain to round-off only,
and the closed loop amplifies a rounding difference (docs/speed.md).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import get_lapack_funcs
from scipy.signal import place_poles

__all__ = ["place", "place_one_output"]


def place(A: np.ndarray, B: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """The state feedback K with eig(A - B K) = poles: :func:`place_one_output` where it applies,
    else :func:`scipy.signal.place_poles` (its ``gain_matrix``)."""
    listed = poles.tolist()
    # (a sum that is not finite: an inf or a NaN in A or B, which scipy refuses, or an overflow)
    if B.shape[1] == 1 and A.shape[0] > 1 and poles.dtype.kind == "f" and len(set(listed)) == len(listed) \
            and math.isfinite(float(A.sum()) + float(B.sum())) and B.any():
        return place_one_output(A, B, poles)
    return place_poles(A, B, poles).gain_matrix


_GEQRF, _ORGQR = get_lapack_funcs(("geqrf", "orgqr"), (np.zeros((2, 1)),))


_LWORK: dict = {}


def _lapack(f, *args):
    """A LAPACK call as scipy.linalg's ``safecall`` makes it: workspace query, then the call. The
    query's answer depends on the routine and the shape only: asked once per shape."""
    key = (f.typecode, f.__name__, args[0].shape)
    lwork = _LWORK.get(key)
    if lwork is None:
        lwork = _LWORK[key] = f(*args, lwork=-1)[-2][0].real.astype(np.int_)
    ret = f(*args, lwork=lwork)
    if ret[-1] < 0:
        raise ValueError(f"illegal value in argument {-ret[-1]} of LAPACK {f.__name__}")
    return ret[:-2]


def _qr_full(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Q, LAPACK's packed QR) of a real M x N matrix with M >= N: :func:`scipy.linalg.qr`
    (``mode='full'``), its LAPACK calls without its wrapper (~40 µs a call here, for a 2 x 1
    matrix). scipy's R is the packed matrix's upper triangle."""
    M, N = a.shape
    qr, tau = _lapack(_GEQRF, a)
    qqr = np.empty((M, M))
    qqr[:, :N] = qr
    Q, = _lapack(_ORGQR, qqr, tau)
    return Q, qr


def place_one_output(A: np.ndarray, B: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """scipy's ``place_poles(A, B, poles, method='YT')`` for a non-zero B of one column (of rank
    one: scipy's ``matrix_rank``, an SVD, says so of any non-zero column) and distinct real poles,
    step for step."""
    n = A.shape[0]
    poles = np.sort(poles)                   # scipy's _order_complex_poles for real poles
    u, qr = _qr_full(B)
    u0, u1, z = u[:, :1], u[:, 1:], qr[:1, :]         # R's first row (scipy's z)
    eye = np.eye(n)
    columns = []
    for j in range(n):
        pole_space_j = np.dot(u1.T, A - poles[j] * eye).T
        Q, _ = _qr_full(pole_space_j)
        ker_pole_j = Q[:, pole_space_j.shape[1]:]
        t_j = np.sum(ker_pole_j, axis=1)[:, np.newaxis]
        columns.append(t_j / np.linalg.norm(t_j))
    transfer_matrix = np.hstack(columns).astype(complex)
    try:
        m = np.linalg.solve(transfer_matrix.T, np.dot(np.diag(poles), transfer_matrix.T)).T
        gain_matrix = np.linalg.solve(z, np.dot(u0.T, m - A))
    except np.linalg.LinAlgError as exc:
        raise ValueError("The poles you've chosen can't be placed") from exc
    return np.real(-gain_matrix)
