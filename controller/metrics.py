"""Stabilization metrics (thesis eq. 3.26) and forgetting sums (eq. 3.25).

The stabilization accuracy is the standard deviation of the integrated rate error,
``std(integral_0^t (cmd - fbk) dt)``, reported in mrad. The integral is the running sum
``dt * cumsum(error)`` (rectangle rule, exact for a zero-order-hold sampled error).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["forgetting_sum", "integrated_error", "stabilization_accuracy_mrad",
           "windowed_accuracy_mrad"]


def _as_error(rate_error, dt) -> np.ndarray:
    e = np.asarray(rate_error, dtype=np.float64).ravel()
    if not dt > 0:
        raise ValueError(f"dt must be > 0, got {dt!r}")
    return e


def integrated_error(rate_error, dt: float) -> np.ndarray:
    """Pointing error in rad: running integral of the rate error (rad/s), eq. 3.26."""
    return np.cumsum(_as_error(rate_error, dt)) * dt


def stabilization_accuracy_mrad(rate_error, dt: float) -> float:
    """Stabilization accuracy of eq. 3.26 in mrad over the whole sequence.

    Parameters
    ----------
    rate_error : array_like
        Rate error ``cmd - fbk`` in rad/s, one value per sample.
    dt : float
        Sample period in s.
    """
    e = _as_error(rate_error, dt)
    if e.size == 0:
        return float("nan")
    return float(np.std(np.cumsum(e) * dt) * 1e3)


def windowed_accuracy_mrad(rate_error, dt: float, windows) -> np.ndarray:
    """Stabilization accuracy (eq. 3.26) per window, in mrad.

    Parameters
    ----------
    rate_error : array_like
        Rate error in rad/s.
    dt : float
        Sample period in s.
    windows : int or sequence of (start_s, end_s)
        An integer splits the sequence into that many equal windows; pairs give windows in
        seconds from the first sample (end exclusive). Each window's error is integrated from
        the window's start (the std does not depend on the integration constant).
    """
    e = _as_error(rate_error, dt)
    if isinstance(windows, (int, np.integer)):
        if windows < 1:
            raise ValueError(f"windows must be >= 1, got {windows}")
        edges = np.linspace(0, e.size, int(windows) + 1).round().astype(int)
        spans: Sequence = list(zip(edges[:-1], edges[1:], strict=True))
    else:
        spans = []
        for w in windows:
            t0, t1 = w
            if not t1 > t0:
                raise ValueError(f"window ({t0}, {t1}): end must be after start")
            spans.append((int(round(t0 / dt)), int(round(t1 / dt))))
    out = np.empty(len(spans))
    for i, (a, b) in enumerate(spans):
        seg = e[max(a, 0):min(b, e.size)]
        out[i] = np.std(np.cumsum(seg) * dt) * 1e3 if seg.size else np.nan
    return out


def forgetting_sum(x, lam: float, initial: float = 0.0) -> np.ndarray:
    """Running forgetting sum ``s(n) = lam * s(n-1) + x(n)`` (eq. 3.25), for every sample.

    Pass ``abs(x)`` for the identifier's readiness sum (section 3.3.3, lam = 0.99).
    """
    from scipy.signal import lfilter

    x = np.asarray(x, dtype=np.float64).ravel()
    if not 0.0 <= lam <= 1.0:
        raise ValueError(f"forgetting term must be in [0, 1], got {lam}")
    y, _ = lfilter([1.0], [1.0, -lam], x, zi=np.array([lam * initial]))
    return y
