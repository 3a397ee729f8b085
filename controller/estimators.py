"""Alternatives to the LMS of eq. 3.31 for the ARX identifier: normalized LMS and recursive
least squares with forgetting (``ident_algorithm = "nlms"`` / ``"rls"``), compiled.

Both work on the regressor of :func:`controller.identifier.arx_predict` (``uh`` then ``-yh``)
followed by the optional offset regressor, like :func:`controller.identifier.lms_update`, and
commit only finite weights within ``wmax``.

Deviation from the thesis (details: docs/controller.md, reading 16): the thesis trains the
identifier by the LMS of eq. 3.31 only. On the built-in traverse plant the tight loop leaves
the command with little excitation besides the ±F that cancels the friction, and the LMS
converges along the weak directions with a time constant of the order of 10 min (``a_0`` 0.22
after 350 s against a true 0.032); RLS whitens the regressor. Its forgetting is directional
(only along the regressor: the directions the data never excite, and closed-loop data leave
several, keep their covariance instead of winding up) and its prior ``p0 I`` is weak (1e8; an
optional ridge ``p0_high`` on the taps beyond first order, reading 16): a
ridge of 1/p0 = 0.01 pulled the estimate away from the exact fit along the barely excited
directions (traverse crossover gain -15 %). Bounds: the covariance is kept symmetric, no
information is forgotten while its trace is at ``trace_max``, and an update that makes a weight
non-finite or larger than ``wmax`` is refused.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ALGORITHMS", "nlms_update", "rls_init", "rls_step", "rls_update"]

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


def rls_init(pmat: np.ndarray, r: int, p0: float, p0_high: float | None = None) -> None:
    """Initial covariance of the order-``r`` RLS (flat row-major ``pmat``, ``2r + 2`` square).

    Diagonal: ``p0`` for ``a_0``, ``b_1`` and the offset weight, ``p0_high`` (default ``p0``)
    for the taps beyond first order ``a_1..a_r``, ``b_2..b_r``. Its inverse is the ridge of
    the least squares the RLS solves: a weak one on the first-order model, and with a small
    ``p0_high`` a firm one towards zero on the other taps where the data do not pin them.
    """
    n = 2 * r + 2
    d = np.full(n, p0)
    if p0_high is not None:
        d[1: r + 1] = p0_high
        d[r + 2: 2 * r + 1] = p0_high
    pmat[:] = 0.0
    pmat[: n * n: n + 1] = d


@njit(cache=True)
def rls_update(w, pmat, q, pq, uh, yh, r, err, lam, trace_max, wmax, q_off=0.0, n_off=0):
    """RLS with directional forgetting on the ARX regressor: :func:`rls_step` on the regressor
    of :func:`controller.identifier.arx_predict` and the optional offset term. ``pmat`` is
    sized for the offset term (``2r + 2`` square); ``q`` and ``pq`` are scratch arrays of at
    least ``2r + 2`` entries.
    """
    n = _regressor(q, uh, yh, r, q_off, n_off)
    return rls_step(w, pmat, 2 * r + 2, q, pq, n, err, lam, trace_max, wmax)


@njit(cache=True)
def rls_step(w, pmat, nn, q, pq, n, err, lam, trace_max, wmax):
    """One RLS step with directional forgetting ``lam`` on the first ``n`` entries of the
    regressor ``q`` (covariance ``pmat``, flat row-major with row stride ``nn``).

    ``w += P q err / (1 + q' P q)``; ``P -= eps P q q' P / (1 + eps q' P q)`` with
    ``eps = lam - (1 - lam) / (q' P q)`` (Kulhavy's directional forgetting: information is
    forgotten only along the regressor, so directions the data never excite keep their
    covariance instead of winding up; ``lam = 1`` is plain RLS, the ridge least squares
    ``(Q'Q + I/p0)^-1 Q'y`` of the data). While ``trace(P)`` is at ``trace_max`` no
    information is removed (``eps >= 0``). ``pq`` is a scratch array of at least ``n``
    entries. Returns False (weights and covariance untouched) when a new weight would be
    non-finite or beyond ``wmax``.
    """
    rq = 0.0
    tr = 0.0
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += pmat[i * nn + j] * q[j]
        pq[i] = s
        rq += q[i] * s
        tr += pmat[i * nn + i]
    if not (rq >= 0.0):
        return False
    g = err / (1.0 + rq)
    for i in range(n):
        v = w[i] + pq[i] * g
        if not (abs(v) <= wmax):
            return False
    for i in range(n):
        w[i] += pq[i] * g
    if rq > 0.0:
        eps = lam - (1.0 - lam) / rq
        if eps < 0.0 and tr >= trace_max:
            eps = 0.0
        c = eps / (1.0 + eps * rq)  # 1 + eps rq = lam (1 + rq) > 0
        for i in range(n):
            for j in range(i, n):
                v = pmat[i * nn + j] - c * pq[i] * pq[j]
                pmat[i * nn + j] = v
                pmat[j * nn + i] = v
    return True
