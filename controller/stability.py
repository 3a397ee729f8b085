"""Compiled numerics of the gain supervisor: stability test, frequency response, margins.

:class:`controller.supervisor.GainSupervisor` checks the PID gains against the identified
model with these; they are plain functions of arrays so that the check can be cut into
bounded slices.

Loop model (thesis eq. 3.1 and eq. 3.27): ``L(q) = s * C(q) * y_scale * q^-delay * A(q) / B(q)``
with ``q = z^-1``, ``A = [a0 .. ar]``, ``B = [1, b1 .. br]`` and
``C(q) = ((Kp+Ki+Kd) - (Kp+2Kd) q + Kd q^2) / (1 - q)`` (:func:`pid_polys_q`; with ``Ki = 0``
the common factor ``(1 - q)`` is cancelled: a PD loop is not marginally unstable). Scaling
all gains by ``s`` scales the loop, so the characteristic polynomial is ``P0 + s P1``
(:func:`loop_polynomials`) and the frequency response ``L1`` at ``s = 1`` is computed once
(:func:`frequency_response_nb`); every candidate ``s`` then costs a Schur-Cohn recursion and
a crossover search (:func:`eval_scales_nb`).

Margins, on a fixed frequency grid: the gain margin is the upward one, ``min 1/|L|`` over
the negative real-axis crossings with ``|L| < 1`` (crossings with ``|L| > 1`` are left to
the exact stability test, since only downward scaling is applied); the phase margin at a
gain crossover is the angle between ``L`` and ``-1`` (``180 deg - |arg L|``), the smallest
over all crossovers; ``ms`` is the peak of ``|1 / (1 + L)|`` on the grid.

The kernels use numba's numpy error model (a division by zero gives inf/nan, as numpy
does), so that they reproduce the figures of a numpy implementation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "bisection_candidates_nb", "eval_scales_nb", "factor_figures", "frequency_response_nb",
    "loop_polynomials", "model_poles_ok_nb", "pid_polys_q", "schur_one_nb", "warm_up",
]


def pid_polys_q(kp: float, ki: float, kd: float) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of the incremental PID (eq. 3.1) in powers of ``q = z^-1``."""
    if ki == 0.0:
        return np.array([kp + kd, -kd]), np.array([1.0])
    return np.array([kp + ki + kd, -(kp + 2.0 * kd), kd]), np.array([1.0, -1.0])


def loop_polynomials(kp, ki, kd, arx_a, arx_b, gain: float = 1.0, delay: int = 1):
    """``(P0, P1, Lnum, Lden)``: the characteristic polynomial ``P0 + s P1`` of the loop with
    the gains scaled by ``s``, and the loop's numerator and denominator, all in powers of
    ``q``: the PID of eq. 3.1 at the gains ``(kp, ki, kd) * gain`` in series with the ARX
    model of eq. 3.27 (``arx_a``, ``arx_b``) behind ``delay`` samples of transport delay."""
    nc, dc = pid_polys_q(kp * gain, ki * gain, kd * gain)
    a = np.asarray(arx_a, dtype=float)
    if delay:
        a = np.concatenate([np.zeros(delay), a])
    bq = np.concatenate([[1.0], np.asarray(arx_b, dtype=float)])
    lnum = np.convolve(nc, a)
    lden = np.convolve(dc, bq)
    n = max(len(lnum), len(lden))
    p1 = np.zeros(n)
    p1[: len(lnum)] = lnum
    p0 = np.zeros(n)
    p0[: len(lden)] = lden
    return p0, p1, lnum, lden


@njit(cache=True, error_model="numpy")
def schur_one_nb(c, n1, work):
    """Schur-Cohn test of the polynomial ``c[:n1]`` (destroyed; ``work``: scratch of at least
    ``n1`` elements): True when all its roots lie strictly inside the unit circle.

    Coefficients highest power of z first (equivalently: ``q^0 .. q^n`` in ``q = z^-1``). With
    the reflection coefficient ``k = p_n / p_0`` the reduced polynomial ``(p_i - k p_{n-i}) /
    p_0`` (i = 0 .. n-1) has all roots inside the unit circle iff ``p`` has and ``|k| < 1``;
    the recursion runs down to degree 0. A zero or non-finite leading coefficient fails.
    """
    cur = c
    nxt = work
    m = n1
    while m > 1:
        c0 = cur[0]
        if c0 == 0.0 or not math.isfinite(c0):
            return False
        k = cur[m - 1] / c0
        if not abs(k) < 1.0:
            return False
        n = m - 1
        for i in range(n):
            nxt[i] = (cur[i] - k * cur[n - i]) / c0
        cur, nxt = nxt, cur
        m = n
    return True


@njit(cache=True, error_model="numpy")
def _sgn(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return math.nan


@njit(cache=True, error_model="numpy")
def _cdiv(ar, ai, br, bi):
    """``(ar + j ai) / (br + j bi)`` with numpy's (Smith's) complex division."""
    br_abs = abs(br)
    bi_abs = abs(bi)
    if br_abs >= bi_abs:
        if br_abs == 0.0 and bi_abs == 0.0:
            return ar / br_abs, ai / br_abs
        rat = bi / br
        scl = 1.0 / (br + bi * rat)
        return (ar + ai * rat) * scl, (ai - ar * rat) * scl
    rat = br / bi
    scl = 1.0 / (bi + br * rat)
    return (ar * rat + ai) * scl, (ai * rat - ar) * scl


@njit(cache=True, error_model="numpy")
def frequency_response_nb(lnum, lden, e_re, e_im, l_re, l_im, mag1, pc_mag):
    """Frequency response ``L1 = Lnum(q) / Lden(q)`` on the grid and its s-independent figures.

    ``e_re + j e_im`` is ``exp(-j theta_i k)`` (grid x power). Fills ``l_re``, ``l_im``,
    ``mag1 = |L1|`` and the interpolated ``|L1|`` at the negative real-axis crossings into
    ``pc_mag``; returns the number of crossings.
    """
    nf = l_re.shape[0]
    nn = lnum.shape[0]
    nd = lden.shape[0]
    for i in range(nf):
        nr = 0.0
        ni = 0.0
        dr = 0.0
        di = 0.0
        for k in range(max(nn, nd)):
            er = e_re[i, k]
            ei = e_im[i, k]
            if k < nn:
                nr += er * lnum[k]
                ni += ei * lnum[k]
            if k < nd:
                dr += er * lden[k]
                di += ei * lden[k]
        re, im = _cdiv(nr, ni, dr, di)
        l_re[i] = re
        l_im[i] = im
        mag1[i] = math.hypot(re, im)
    npc = 0
    for i in range(nf - 1):
        if _sgn(l_im[i]) != _sgn(l_im[i + 1]) and l_re[i] + l_re[i + 1] < 0.0:
            a0 = abs(l_im[i])
            frac = a0 / (a0 + abs(l_im[i + 1]) + 1e-300)
            pc_mag[npc] = mag1[i] + frac * (mag1[i + 1] - mag1[i])
            npc += 1
    last = mag1[nf - 1]
    ref = 1e-300 if 1e-300 > last else last  # Python's max(last, 1e-300), NaN included
    if l_re[nf - 1] < 0.0 and abs(l_im[nf - 1]) <= 1e-9 * ref:
        pc_mag[npc] = last
        npc += 1
    return npc


@njit(cache=True, error_model="numpy")
def eval_scales_nb(scales, i0, count, stop_on, p0, p1, rpow, l_re, l_im, mag1, pc_mag, npc,
                   gm_min, pm_min, max_ms, work, out):
    """Stability and grid margins of ``s L1`` for ``scales[i0 : i0 + count]``.

    Writes ``(stable, gm, pm, ms, ok)`` (gm and pm as ratios/radians) into ``out[i]`` and
    returns the number of factors evaluated: all ``count`` of them, or fewer when
    ``stop_on`` is 1 (stop after the first factor that meets every requirement) or 2 (stop
    after the first that does not). The phase ``|arg L1|`` is computed at the crossovers only.
    """
    n1 = p0.shape[0]
    nf = mag1.shape[0]
    done = 0
    for ii in range(i0, i0 + count):
        s = scales[ii]
        for i in range(n1):
            work[0, i] = (p0[i] + s * p1[i]) * rpow[i]
        stable = schur_one_nb(work[0], n1, work[1])
        # upward gain margin: crossings with s |L1| < 1
        m_up = -math.inf
        for j in range(npc):
            m = s * pc_mag[j]
            if m < 1.0 and m > m_up:
                m_up = m
        gm = 1.0 / m_up if m_up > 0 else math.inf
        # phase margin: angle to -1 at every gain crossover of s |L1| = 1, smallest
        pm = math.inf
        pm_nan = False
        ms = -math.inf
        ms_nan = False
        d_prev = s * mag1[0] - 1.0
        for j in range(nf):
            if j + 1 < nf:
                d_next = s * mag1[j + 1] - 1.0
                if _sgn(d_prev) != _sgn(d_next):
                    ad = abs(d_prev)
                    f = ad / (ad + abs(d_next) + 1e-300)
                    a0 = abs(math.atan2(l_im[j], l_re[j]))
                    a1 = abs(math.atan2(l_im[j + 1], l_re[j + 1]))
                    v = math.pi - (a0 + f * (a1 - a0))
                    if v != v:
                        pm_nan = True
                    elif v < pm:
                        pm = v
                d_prev = d_next
            w = 1.0 / math.hypot(1.0 + s * l_re[j], s * l_im[j])
            if w != w:
                ms_nan = True
            elif w > ms:
                ms = w
        if pm_nan:
            pm = math.nan
        if ms_nan:
            ms = math.nan
        ok = stable and gm >= gm_min and pm >= pm_min and ms <= max_ms
        out[ii, 0] = 1.0 if stable else 0.0
        out[ii, 1] = gm
        out[ii, 2] = pm
        out[ii, 3] = ms
        out[ii, 4] = 1.0 if ok else 0.0
        done += 1
        if (stop_on == 1 and ok) or (stop_on == 2 and not ok):
            break
    return done


def factor_figures(s: float, row: np.ndarray) -> dict[str, float]:
    """One row of :func:`eval_scales_nb` as a dict: ``scale``, ``stable``, ``gm_db``,
    ``pm_deg``, ``ms`` and ``ok`` (every requirement met)."""
    st, gm, pm, ms, ok = row.tolist()
    return {
        "scale": float(s),
        "stable": bool(st),
        "gm_db": 20.0 * math.log10(gm) if math.isfinite(gm) else math.inf,
        "pm_deg": math.degrees(pm) if math.isfinite(pm) else math.inf,
        "ms": ms,
        "ok": bool(ok),
    }


@njit(cache=True, error_model="numpy")
def model_poles_ok_nb(a, b, rpow, work):
    """The structural part of the supervisor's model test: ``a`` and ``b`` finite, ``a`` not
    all zero, and all roots of ``B(q) = 1 + b1 q + .. + br q^r`` inside the circle of
    ``1 / rpow[1]`` (``rpow[i] = radius^-i``)."""
    nz = False
    for i in range(a.shape[0]):
        if not math.isfinite(a[i]):
            return False
        if a[i] != 0.0:
            nz = True
    for i in range(b.shape[0]):
        if not math.isfinite(b[i]):
            return False
    if not nz:
        return False
    n1 = b.shape[0] + 1
    work[0, 0] = 1.0 * rpow[0]
    for i in range(1, n1):
        work[0, i] = b[i - 1] * rpow[i]
    return schur_one_nb(work[0], n1, work[1])


@njit(cache=True, error_model="numpy")
def bisection_candidates_nb(lo, hi, out):
    """``np.linspace(lo, hi, 10)[1:-1]`` into ``out`` (same arithmetic as numpy's)."""
    step = (hi - lo) / 9.0
    if step == 0.0:
        for i in range(8):
            out[i] = (i + 1.0) / 9.0 * (hi - lo) + lo
    else:
        for i in range(8):
            out[i] = (i + 1.0) * step + lo


_WARM = False


def warm_up() -> None:
    """Load (or compile once, then cache) the kernels with the argument types of a check,
    so that the first check in a control loop does not pay for it."""
    global _WARM
    if _WARM:
        return
    nf, n1 = 4, 4
    e = np.ones((nf, n1))
    v = np.ones(nf)
    lnum = np.array([0.0, 0.5, 0.1])
    lden = np.array([1.0, -0.5, 0.0])
    pc = np.zeros(nf + 1)
    npc = frequency_response_nb(lnum, lden, e, e, v.copy(), v.copy(), v.copy(), pc)
    work = np.zeros((2, n1))
    p = np.array([1.0, -0.5, 0.0])
    out = np.zeros((2, 5))
    eval_scales_nb(np.array([1.0, 0.5]), 0, 2, 1, p, p, np.ones(n1), v, v, v, pc, npc, 2.0,
                   0.5, math.inf, work, out)
    model_poles_ok_nb(p, np.array([-0.5]), np.ones(n1), work)
    bisection_candidates_nb(0.5, 1.0, np.zeros(8))
    _WARM = True
