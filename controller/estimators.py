"""Alternatives to the LMS of eq. 3.31 for the ARX identifier: normalized LMS and recursive
least squares with forgetting (``ident_algorithm = "nlms"`` / ``"rls"``), compiled.

Both work on the regressor of :func:`controller.identifier.arx_predict` (``uh`` then ``-yh``)
followed by the optional offset regressor, like :func:`controller.identifier.lms_update`, and
commit only finite weights within ``wmax``.

Deviation from the thesis (details: docs/controller.md, reading 16): the thesis trains the
identifier by the LMS of eq. 3.31 only. On the built-in traverse plant the tight loop leaves
the command with little excitation besides the ±F that cancels the friction, and the LMS
converges along the weak directions with a time constant of the order of 10 min (``a_0`` 0.22
after 350 s against a true 0.032); RLS whitens the regressor (its gain is the inverse of the
data's covariance), so every direction converges at the rate of the forgetting factor.
Bounds: the covariance's trace is held below ``trace_max`` (no wind-up when the data stop
exciting a direction, the classic failure of RLS with forgetting: the forgetting division is
skipped while the trace is at the bound), it is kept symmetric, and an update that makes a
weight non-finite or larger than ``wmax`` is refused.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ALGORITHMS", "nlms_update", "rls_init", "rls_update"]

#: ``ident_algorithm`` choices, in the order of their code in the parameter row
ALGORITHMS = ("lms", "nlms", "rls")


@njit(cache=True)
def _regressor(q, uh, yh, r, q_off, n_off):
    for i in range(r + 1):
        q[i] = uh[i]
    for i in range(r):
        q[r + 1 + i] = -yh[i]
    n = 2 * r + 1
    if n_off > 0:
        q[n] = q_off
        n += 1
    return n


@njit(cache=True)
def nlms_update(w, q, uh, yh, r, err, mu, eps, wmax, q_off=0.0, n_off=0, leak=0.0):
    """Normalized LMS: ``w += mu q err / (eps + |q|^2)`` (``0 < mu < 2`` is stable).

    ``leak`` is the ridge of :func:`controller.identifier.lms_update` on the taps beyond first
    order (``a_1..a_r``, ``b_2..b_r``), with the same normalised step. ``q`` is a scratch
    array of at least ``2r + 2`` entries. Returns False (weights untouched) when a new weight
    would be non-finite or beyond ``wmax``.
    """
    n = _regressor(q, uh, yh, r, q_off, n_off)
    qq = eps
    for i in range(n):
        qq += q[i] * q[i]
    g = mu / qq
    for i in range(n):
        d = g * err * q[i]
        if (0 < i <= r) or (r + 1 < i < 2 * r + 1):
            d -= g * leak * w[i]
        v = w[i] + d
        if not (abs(v) <= wmax):
            return False
    for i in range(n):
        d = g * err * q[i]
        if (0 < i <= r) or (r + 1 < i < 2 * r + 1):
            d -= g * leak * w[i]
        w[i] += d
    return True


def rls_init(pmat: np.ndarray, n: int, p0: float) -> None:
    """Initial covariance ``p0 * I`` of an ``n`` x ``n`` RLS (flat row-major ``pmat``)."""
    pmat[:] = 0.0
    pmat[: n * n: n + 1] = p0


@njit(cache=True)
def rls_update(w, pmat, q, pq, uh, yh, r, err, lam, trace_max, wmax, q_off=0.0, n_off=0):
    """RLS with exponential forgetting ``lam`` (covariance ``pmat``, flat row-major ``n x n``).

    ``k = P q / (lam + q' P q)``, ``w += k err``, ``P = (P - k q' P) / lam``; the division by
    ``lam`` is skipped while ``trace(P)`` is at ``trace_max`` (bounded covariance). ``q`` and
    ``pq`` are scratch arrays of at least ``2r + 2`` entries. Returns False (weights and
    covariance untouched) when a new weight would be non-finite or beyond ``wmax``.
    """
    n = _regressor(q, uh, yh, r, q_off, n_off)
    nn = pmat.shape[0] // (2 * r + 2)  # stride: the matrix is sized for the offset term
    den = lam
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += pmat[i * nn + j] * q[j]
        pq[i] = s
        den += q[i] * s
    if not (den > 0.0):
        return False
    for i in range(n):
        v = w[i] + pq[i] * err / den
        if not (abs(v) <= wmax):
            return False
    tr = 0.0
    for i in range(n):
        w[i] += pq[i] * err / den
    for i in range(n):
        tr += pmat[i * nn + i] - pq[i] * pq[i] / den
    scale = 1.0 / lam if tr < trace_max * lam else 1.0
    for i in range(n):
        for j in range(i, n):
            v = (pmat[i * nn + j] - pq[i] * pq[j] / den) * scale
            pmat[i * nn + j] = v
            pmat[j * nn + i] = v
    return True
