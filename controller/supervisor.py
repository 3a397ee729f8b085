"""Gain-safety supervisor: keeps the tuner's PID gains inside a stable, well-damped region.

Goes beyond the thesis. The thesis warns that gains inside the tuner's limits can destabilise
the loop (5.1.1) and that high learning rates make learning unstable (3.2.2, Figures 3.12 and
3.13). This block checks the tuner's gains ``(Kp, Ki, Kd)`` against the identifier's current
ARX model (3.27) at a low rate and returns a factor ``s`` in ``(0, 1]`` that the controller
applies to all three gains (``gain_scale``), so that the discrete closed loop of the
incremental PID (3.1) and the identified plant

* is stable: every root of the characteristic polynomial lies inside the circle of radius
  ``1 - stability_eps`` (a Schur-Cohn test, exact up to rounding, with a small safety margin),
* has at least the configured gain margin (dB) and phase margin (deg), estimated on a fixed
  logarithmic frequency grid up to Nyquist.

Scaling all gains by ``s`` scales the loop ``L = s L1`` (``L1`` = loop at the tuner's gains),
so the loop's frequency response is evaluated once per check and every candidate ``s`` only
costs a Schur-Cohn recursion and a crossover search. When the tuner's gains pass, a check
returns 1 after one evaluation; otherwise it evaluates a geometric ladder of factors down to
the first passing one and refines it in two rounds of eight candidates.

Amortised form: :meth:`GainSupervisor.start` begins a check and each call of
:meth:`GainSupervisor.work` does one bounded slice of it (the model test, the loop
polynomials, the frequency response, or at most ``factors_per_slice`` candidate factors),
returning ``None`` until the factor is known. :meth:`GainSupervisor.check` is the
synchronous form (start, then work until done) and returns the same factor. The per-factor
numerics (Schur-Cohn recursion, crossover search, sensitivity peak) and the frequency
response are compiled with numba; the numpy reference paths (:func:`schur_stable`,
``evaluate(..., reference=True)``, :meth:`GainSupervisor.check_reference`) are the original
implementation that the tests cross-check against python-control and against the compiled
path.

Conventions and deviations (written down here as the project asks):

* Loop model: ``L(q) = s * C(q) * y_scale * q^-delay * A(q) / B(q)`` with ``q = z^-1``,
  ``A = [a0 .. ar]``, ``B = [1, b1 .. br]`` and
  ``C(q) = ((Kp+Ki+Kd) - (Kp+2Kd) q + Kd q^2) / (1 - q)``; with ``Ki = 0`` the common factor
  ``(1 - q)`` is cancelled (a PD loop is not marginally unstable). ``y_scale`` is the
  identifier's output normalisation (``ident_y_scale``) and ``delay = 1``: the identifier
  predicts ``y(k)`` from the commands written at ``k-1 .. k-1-r``.
* Margins: the gain margin is the upward one, ``min 1/|L|`` over the negative real-axis
  crossings with ``|L| < 1`` (crossings with ``|L| > 1`` are left to the exact stability
  test, since only downward scaling is applied); the phase margin at a gain crossover is the
  angle between ``L`` and ``-1`` (``180 deg - |arg L|``), the smallest over all crossovers.
* Policy: stability is a hard requirement, margins a soft one. The largest factor meeting
  all requirements is returned. When none does, a stable loop at the tuner's gains is left
  alone (scaling down does not always add margin: with an integrating plant a PI loop loses
  phase margin as its gains fall); an unstable one gets the stable factor with the smallest
  sensitivity peak; when no factor down to ``min_scale`` stabilises the model's loop (scaling
  cannot help, e.g. an integral-dominated loop whose phase lag does not fall with the gain),
  the gains are held at the last accepted high-frequency gain (see below; 1 before any
  decision) and :attr:`feasible` is False -- cutting the gains to nothing would leave the
  axis uncontrolled without making the model's loop stable.
* Without a ready model (``ready`` False) or with all gains zero there is nothing to check and
  the factor is 1. An identified model that is itself unusable -- an open-loop pole outside
  ``1 + model_pole_tol`` or a DC gain of the wrong sign (``sign_dydu``), which the LMS
  identifier does produce on closed-loop data with little excitation, and on the data of a loop
  that is going unstable -- is not analysed: the gains are then capped so that the PID's
  high-frequency gain ``2 Kp + Ki + 4 Kd`` (``2 |C(-1)|``) does not exceed the last value
  accepted on a usable model (no cap before the first such decision), and
  :attr:`model_valid` is False.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit


def pid_polys_q(kp: float, ki: float, kd: float) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of the incremental PID (3.1) in powers of ``q = z^-1``."""
    if ki == 0.0:
        return np.array([kp + kd, -kd]), np.array([1.0])
    return np.array([kp + ki + kd, -(kp + 2.0 * kd), kd]), np.array([1.0, -1.0])


def schur_stable(polys: np.ndarray, radius: float = 1.0) -> np.ndarray:
    """Schur-Cohn test: are all roots of each polynomial strictly inside ``|z| < radius``?

    Numpy/pure-Python reference form (the compiled :func:`schur_one_nb` does the same
    arithmetic on one polynomial).

    Parameters
    ----------
    polys : ndarray, shape (m, n + 1)
        Real coefficients, highest power of z first (equivalently: coefficients of
        ``q^0 .. q^n`` of the characteristic polynomial in ``q = z^-1``).
    radius : float
        Radius of the test circle (``1 - eps`` tests with a safety margin).

    Returns
    -------
    ndarray of bool, shape (m,)

    Notes
    -----
    With reflection coefficient ``k = p_n / p_0`` the reduced polynomial
    ``q_i = p_i - k p_{n-i}`` (i = 0 .. n-1) has all roots inside the unit circle iff ``p``
    has and ``|k| < 1``; the recursion runs down to degree 0.
    """
    p = np.array(polys, dtype=float, ndmin=2, copy=True)
    n = p.shape[1] - 1
    if radius != 1.0:
        p *= radius ** -np.arange(n + 1)  # roots of p(radius z'): coefficient i times radius^-i
    return np.array([_schur_one(row) for row in p.tolist()], dtype=bool)


def _schur_one(c: list[float]) -> bool:
    """Scalar Schur-Cohn recursion (pure Python reference)."""
    while len(c) > 1:
        c0 = c[0]
        if c0 == 0.0 or not math.isfinite(c0):
            return False
        k = c[-1] / c0
        if not abs(k) < 1.0:
            return False
        n = len(c) - 1
        c = [(c[i] - k * c[n - i]) / c0 for i in range(n)]
    return True


# ---------------------------------------------------------------------- compiled numerics
@njit(cache=True, error_model="numpy")
def schur_one_nb(c, n1, work):
    """Schur-Cohn recursion on ``c[:n1]`` (destroyed), same arithmetic as :func:`_schur_one`.

    ``work`` is scratch of at least ``n1`` elements. Returns True when all roots of the
    polynomial lie strictly inside the unit circle.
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
def prepare_nb(lnum, lden, e_re, e_im, l_re, l_im, mag1, pc_mag):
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


@njit(cache=True, error_model="numpy")
def model_poles_ok_nb(a, b, rpow, work):
    """The structural part of :meth:`GainSupervisor.model_ok`: ``a`` and ``b`` finite, ``a``
    not all zero, and all roots of ``B(q) = 1 + b1 q + .. + br q^r`` inside the circle of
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


# stages of a check in progress
_IDLE, _MODEL, _POLYS, _FREQ, _LADDER, _BISECT, _DONE = range(7)


class GainSupervisor:
    """Scale back PID gains that would leave the identified closed loop unstable or fragile.

    Parameters
    ----------
    params : controller.AxisParams
        Reads ``supervisor_gain_margin_db`` (default 6 dB), ``supervisor_phase_margin_deg``
        (default 30 deg) and, when present, ``supervisor_min_scale`` (default 1e-3),
        ``supervisor_max_ms`` (sensitivity peak limit, default none), ``ident_delay``
        (samples between the command written and the identifier's ``u(k)``, default 1) and
        ``pid_error_scale`` (factor between the loop's rate error and the PID's error input,
        default 1).
    dt : float
        Controller period (s).
    n_freq : int, optional
        Points of the frequency grid (log-spaced from ``1e-4`` rad/sample to Nyquist).
    factors_per_slice : int, optional
        Candidate factors evaluated by one :meth:`work` slice (default 4).
    """

    def __init__(self, params: Any, dt: float, *, n_freq: int = 240, factors_per_slice: int = 4):
        self.dt = float(dt)
        self.gm_min_db = float(_get(params, "supervisor_gain_margin_db", 6.0))
        self.pm_min_deg = float(_get(params, "supervisor_phase_margin_deg", 30.0))
        self.min_scale = float(_get(params, "supervisor_min_scale", 1e-3))
        ms = _get(params, "supervisor_max_ms", None)
        self.max_ms = float(ms) if ms not in (None, 0, 0.0) else math.inf
        self.delay = int(_get(params, "ident_delay", 1))
        self.error_scale = (float(_get(params, "pid_error_scale", 1.0))
                            * float(_get(params, "pid_gain_unit", 1.0))
                            * float(_get(params, "ident_y_scale", 1.0)))
        self.stability_eps = 1e-6
        self.model_pole_tol = float(_get(params, "supervisor_model_pole_tol", 1e-3))
        self.sign = 1.0 if float(_get(params, "sign_dydu", 1.0)) >= 0 else -1.0
        if int(factors_per_slice) < 1:
            raise ValueError(f"GainSupervisor: factors_per_slice must be >= 1, "
                             f"got {factors_per_slice!r}")
        self.factors_per_slice = int(factors_per_slice)
        self._hf_accepted: float | None = None
        self._last_key: tuple | None = None
        self._last_result = 1.0
        #: False when the last check found the identified model unusable (see model_ok)
        self.model_valid = True
        self.gm_min = 10.0 ** (self.gm_min_db / 20.0)
        self.pm_min = math.radians(self.pm_min_deg)
        th = np.logspace(-4, math.log10(math.pi), n_freq)
        th[-1] = math.pi
        self.theta = th
        self._nmax = 0
        self._E = np.zeros((n_freq, 0), dtype=complex)
        self._e_re = np.zeros((n_freq, 0))
        self._e_im = np.zeros((n_freq, 0))
        ladder = [1.0]
        while ladder[-1] * 0.5 > self.min_scale:
            ladder.append(ladder[-1] * 0.5)
        ladder.append(self.min_scale)
        self._ladder = np.array(ladder)
        # scratch of the compiled path (sized for the loop polynomial on first use)
        self._l_re = np.zeros(n_freq)
        self._l_im = np.zeros(n_freq)
        self._mag1 = np.zeros(n_freq)
        self._pc_mag = np.zeros(n_freq + 1)
        self._npc = 0
        self._work = np.zeros((2, 0))
        self._rpow_stab = np.ones(0)
        self._rpow_model = np.ones(0)
        self._lad_out = np.zeros((len(ladder), 5))
        self._bis_out = np.zeros((8, 5))
        self._cand = np.zeros(8)
        self._lo_row = np.zeros(5)
        self._stage = _IDLE
        #: number of checks that returned a factor below 1
        self.interventions = 0
        #: False when no factor down to min_scale met the requirements at the last check
        self.feasible = True
        #: figures of the last check (scale, stable, gm_db, pm_deg, ms at the returned scale)
        self.last: dict[str, float] = {}
        #: work() slices of the last completed check (start() not counted)
        self.last_slices = 0
        _warm_up()

    # ------------------------------------------------------------------ internals
    def _vander(self, n: int) -> np.ndarray:
        if n > self._nmax:
            self._E = np.exp(-1j * np.outer(self.theta, np.arange(n + 1)))
            self._e_re = np.ascontiguousarray(self._E.real)
            self._e_im = np.ascontiguousarray(self._E.imag)
            self._nmax = n
        return self._E[:, : n + 1]

    def _scratch(self, n1: int) -> None:
        """Size the compiled path's scratch for polynomials of ``n1`` coefficients."""
        if self._work.shape[1] < n1:
            m = max(n1, 16)
            self._work = np.zeros((2, m))
            self._rpow_stab = (1.0 - self.stability_eps) ** -np.arange(m)
            self._rpow_model = (1.0 + self.model_pole_tol) ** -np.arange(m)

    def _polyq(self, c: np.ndarray) -> np.ndarray:
        return self._vander(len(c) - 1) @ c

    def loop_polys(self, kp, ki, kd, arx_a, arx_b):
        """``(P0, P1, Lnum, Lden)``: char. polynomial ``P0 + s P1`` and the loop's polynomials
        in ``q``, at the tuner's gains (times ``error_scale``)."""
        g = self.error_scale
        nc, dc = pid_polys_q(kp * g, ki * g, kd * g)
        a = np.asarray(arx_a, dtype=float)
        if self.delay:
            a = np.concatenate([np.zeros(self.delay), a])
        bq = np.concatenate([[1.0], np.asarray(arx_b, dtype=float)])
        lnum = np.convolve(nc, a)
        lden = np.convolve(dc, bq)
        n = max(len(lnum), len(lden))
        p1 = np.zeros(n)
        p1[: len(lnum)] = lnum
        p0 = np.zeros(n)
        p0[: len(lden)] = lden
        return p0, p1, lnum, lden

    def _freq_response(self, lnum: np.ndarray, lden: np.ndarray) -> None:
        """Compiled counterpart of :meth:`_prepare_reference` (fills the scratch arrays)."""
        n1 = max(len(lnum), len(lden))
        self._vander(n1 - 1)
        self._scratch(n1)
        self._npc = prepare_nb(lnum, lden, self._e_re, self._e_im, self._l_re, self._l_im,
                               self._mag1, self._pc_mag)

    def _eval_nb(self, scales: np.ndarray, i0: int, count: int, stop_on: int,
                 out: np.ndarray) -> int:
        return eval_scales_nb(scales, i0, count, stop_on, self._p0, self._p1, self._rpow_stab,
                              self._l_re, self._l_im, self._mag1, self._pc_mag,
                              self._npc, self.gm_min, self.pm_min, self.max_ms, self._work, out)

    @staticmethod
    def _row_dict(s: float, row: np.ndarray) -> dict[str, float]:
        st, gm, pm, ms, ok = row.tolist()
        return {
            "scale": float(s),
            "stable": bool(st),
            "gm_db": 20.0 * math.log10(gm) if math.isfinite(gm) else math.inf,
            "pm_deg": math.degrees(pm) if math.isfinite(pm) else math.inf,
            "ms": ms,
            "ok": bool(ok),
        }

    def _prepare_reference(self, kp, ki, kd, arx_a, arx_b) -> dict:
        """Everything about the loop that does not depend on the factor ``s`` (numpy)."""
        p0, p1, lnum, lden = self.loop_polys(kp, ki, kd, arx_a, arx_b)
        L1 = self._polyq(lnum) / self._polyq(lden)
        mag1 = np.abs(L1)
        re, im = L1.real, L1.imag
        # negative real-axis crossings (independent of s)
        sc = np.nonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (re[:-1] + re[1:] < 0))[0]
        frac = np.abs(im[sc]) / (np.abs(im[sc]) + np.abs(im[sc + 1]) + 1e-300)
        pc_mag = mag1[sc] + frac * (mag1[sc + 1] - mag1[sc])
        if re[-1] < 0 and abs(im[-1]) <= 1e-9 * max(mag1[-1], 1e-300):
            pc_mag = np.append(pc_mag, mag1[-1])
        return {"p0": p0, "p1": p1, "L1": L1, "mag1": mag1, "ang": np.abs(np.angle(L1)),
                "pc_mag": pc_mag}

    def _eval_reference(self, prep: dict, scales) -> list[dict[str, float]]:
        """Stability (Schur-Cohn) and grid margins of ``s L1`` for each ``s`` (numpy)."""
        scales = np.atleast_1d(np.asarray(scales, dtype=float))
        stable = schur_stable(prep["p0"][None, :] + scales[:, None] * prep["p1"][None, :],
                              1.0 - self.stability_eps)
        mag1, ang, pc_mag, L1 = prep["mag1"], prep["ang"], prep["pc_mag"], prep["L1"]
        sc = scales[:, None]
        # upward gain margin: crossings with s |L1| < 1
        m = sc * pc_mag[None, :]
        m_up = np.where(m < 1.0, m, -np.inf).max(axis=1, initial=-np.inf)
        with np.errstate(divide="ignore"):
            gms = np.where(m_up > 0, 1.0 / m_up, np.inf)
        # phase margin: angle to -1 at every gain crossover of s |L1| = 1, smallest
        d = sc * mag1[None, :] - 1.0
        cross = np.sign(d[:, :-1]) != np.sign(d[:, 1:])
        f = np.abs(d[:, :-1]) / (np.abs(d[:, :-1]) + np.abs(d[:, 1:]) + 1e-300)
        pm_all = math.pi - (ang[None, :-1] + f * (ang[None, 1:] - ang[None, :-1]))
        pms = np.where(cross, pm_all, np.inf).min(axis=1)
        mss = (1.0 / np.abs(1.0 + sc * L1[None, :])).max(axis=1)
        res = []
        for s, st, gm, pm, ms in zip(scales.tolist(), stable.tolist(), gms.tolist(),
                                     pms.tolist(), mss.tolist(), strict=True):
            ok = st and gm >= self.gm_min and pm >= self.pm_min and ms <= self.max_ms
            res.append(
                {
                    "scale": s,
                    "stable": bool(st),
                    "gm_db": 20.0 * math.log10(gm) if math.isfinite(gm) else math.inf,
                    "pm_deg": math.degrees(pm) if math.isfinite(pm) else math.inf,
                    "ms": ms,
                    "ok": bool(ok),
                }
            )
        return res

    def evaluate(self, kp, ki, kd, arx_a, arx_b, scales, *,
                 reference: bool = False) -> list[dict[str, float]]:
        """Stability and grid margins of the loop for each factor in ``scales``.

        Returns one dict per factor with ``scale``, ``stable``, ``gm_db``, ``pm_deg``, ``ms``
        and ``ok`` (all requirements met). ``reference=True`` uses the numpy implementation
        instead of the compiled one (same arithmetic up to rounding of the frequency response).
        Not to be called while a :meth:`start`-ed check is in progress (shared scratch).
        """
        if reference:
            return self._eval_reference(self._prepare_reference(kp, ki, kd, arx_a, arx_b),
                                        scales)
        if self._stage != _IDLE:
            raise RuntimeError("GainSupervisor.evaluate: a check is in progress; finish it "
                               "with work() or cancel() it first")
        scales = np.ascontiguousarray(np.atleast_1d(np.asarray(scales, dtype=float)))
        self._p0, self._p1, lnum, lden = self.loop_polys(kp, ki, kd, arx_a, arx_b)
        self._freq_response(lnum, lden)
        out = np.zeros((len(scales), 5))
        self._eval_nb(scales, 0, len(scales), 0, out)
        return [self._row_dict(s, out[i]) for i, s in enumerate(scales.tolist())]

    # ------------------------------------------------------------------ API
    def model_ok(self, arx_a, arx_b) -> bool:
        """Is the identified model usable: finite, open-loop stable within ``1 + model_pole_tol``
        and with a DC gain of the axis' sign (``sign_dydu``)? A rate plant driven by a torque
        command has a positive, large DC gain; an identified model with the wrong sign or an
        unstable pole says more about the identifier than about the plant."""
        a = np.ascontiguousarray(arx_a, dtype=float)
        b = np.ascontiguousarray(arx_b, dtype=float)
        self._scratch(len(b) + 1)
        if not model_poles_ok_nb(a, b, self._rpow_model, self._work):
            return False
        bq = np.concatenate([[1.0], b])
        return bool(self.sign * a.sum() * bq.sum() > 0.0)

    @property
    def in_progress(self) -> bool:
        """A check has been started and :meth:`work` has not returned its factor yet."""
        return getattr(self, "_stage", _IDLE) != _IDLE

    def cancel(self) -> None:
        """Drop a check in progress (nothing of it is kept; the next :meth:`start` begins
        afresh)."""
        self._stage = _IDLE

    def start(self, kp, ki, kd, arx_a, arx_b, ready: bool) -> None:
        """Begin a check of ``(kp, ki, kd)``; :meth:`work` then computes it in slices.

        Arguments as for :meth:`check`; the weights are copied. A check still in progress is
        dropped.
        """
        a = np.array(arx_a, dtype=float)
        b = np.array(arx_b, dtype=float)
        kp, ki, kd, ready = float(kp), float(ki), float(kd), bool(ready)
        key = (kp, ki, kd, ready, a.tobytes(), b.tobytes())
        self._nslices = 0
        if key == self._last_key:  # frozen tuner and identifier: same answer, no work
            self._stage = _DONE
            self._s = self._last_result
            self._commit = None
            return
        self._key = key
        self._args = (kp, ki, kd, a, b, ready)
        self._stage = _MODEL

    def work(self) -> float | None:
        """One bounded slice of the check begun by :meth:`start`.

        Returns
        -------
        float or None
            None while the check is unfinished, then (once) the factor in ``(0, 1]`` --
            the value :meth:`check` returns for the same arguments and history.

        Slices: (1) the trivial cases and :meth:`model_ok`; (2) the loop polynomials; (3) the
        frequency response; (4...) at most ``k = factors_per_slice`` factors of the ladder,
        then of the two refinement rounds. An intervention takes at most
        ``3 + ceil(11 / k) + 2 ceil(8 / k)`` slices (10 with ``k = 4``).
        """
        st = self._stage
        if st == _IDLE:
            raise RuntimeError("GainSupervisor.work: no check in progress (call start first)")
        self._nslices += 1
        if st == _DONE:
            return self._complete()
        if st == _MODEL:
            return self._work_model()
        if st == _POLYS:
            kp, ki, kd, a, b, _ = self._args
            self._p0, self._p1, self._lnum, self._lden = self.loop_polys(kp, ki, kd, a, b)
            self._stage = _FREQ
            return None
        if st == _FREQ:
            self._freq_response(self._lnum, self._lden)
            self._li = 0
            self._stage = _LADDER
            return None
        if st == _LADDER:
            return self._work_ladder()
        return self._work_bisect()

    def check(self, kp, ki, kd, arx_a, arx_b, ready: bool) -> float:
        """Factor in ``(0, 1]`` to apply to ``(kp, ki, kd)`` (1 = no intervention).

        The synchronous form: :meth:`start`, then :meth:`work` until it returns the factor.

        Parameters
        ----------
        kp, ki, kd : float
            The tuner's gains (before any previous ``gain_scale``).
        arx_a : ndarray
            ARX numerator weights ``a0 .. ar`` (3.27).
        arx_b : ndarray
            ARX denominator weights ``b1 .. br``.
        ready : bool
            The identifier's model is usable (emulator readiness); without it the gains pass.
        """
        self.start(kp, ki, kd, arx_a, arx_b, ready)
        while True:
            s = self.work()
            if s is not None:
                return s

    # ------------------------------------------------------------------ the slices
    def _finish(self, s: float, last: dict, *, feasible: bool = True, valid: bool = True,
                accept_hf: float | None = None) -> float:
        self._s = float(s)
        self._commit = (last, feasible, valid, accept_hf)
        return self._complete()

    def _complete(self) -> float:
        s = self._s
        if self._commit is not None:
            last, feasible, valid, accept_hf = self._commit
            self.last, self.feasible, self.model_valid = last, feasible, valid
            if accept_hf is not None:
                self._hf_accepted = accept_hf
            self._last_key, self._last_result = self._key, s
        if s < 1.0:
            self.interventions += 1
        self.last_slices = self._nslices
        self._stage = _IDLE
        return s

    def _hf_hold(self, hf: float) -> float:
        s = 1.0
        if self._hf_accepted is not None and hf > self._hf_accepted:
            s = max(self.min_scale, self._hf_accepted / hf)
        return s

    def _work_model(self) -> float | None:
        kp, ki, kd, a, b, ready = self._args
        if not ready or (kp == 0.0 and ki == 0.0 and kd == 0.0):
            return self._finish(1.0, {"scale": 1.0, "checked": 0.0})
        if not (math.isfinite(kp) and math.isfinite(ki) and math.isfinite(kd)):
            return self._finish(self.min_scale, {"scale": self.min_scale, "checked": 1.0},
                                feasible=False)
        self._hf = 2.0 * abs(kp) + abs(ki) + 4.0 * abs(kd)  # |C(z = -1)| x 2: the HF gain
        if not self.model_ok(a, b):
            s = self._hf_hold(self._hf)
            return self._finish(s, {"scale": s, "checked": 0.0, "model_ok": 0.0},
                                feasible=False, valid=False)
        self._stage = _POLYS
        return None

    def _work_ladder(self) -> float | None:
        lad, out, i0 = self._ladder, self._lad_out, self._li
        n = self._eval_nb(lad, i0, min(self.factors_per_slice, len(lad) - i0), 1, out)
        self._li = i0 + n
        idx = self._li - 1
        if out[idx, 4]:  # first factor meeting every requirement
            if idx == 0:
                return self._finish(1.0, {**self._row_dict(1.0, out[0]), "checked": 1.0},
                                    accept_hf=self._hf)
            self._lo = float(lad[idx])
            self._lo_row[:] = out[idx]
            self._hi = float(lad[idx - 1])
            self._round = 0
            bisection_candidates_nb(self._lo, self._hi, self._cand)
            self._ci = 0
            self._stage = _BISECT
            return None
        if self._li < len(lad):
            return None
        # no factor meets the margins: never trade a stable loop for a worse one
        first = self._row_dict(lad[0], out[0])
        if first["stable"]:
            return self._finish(1.0, {**first, "checked": 1.0}, accept_hf=self._hf)
        ladder = [self._row_dict(s, out[i]) for i, s in enumerate(lad.tolist()) if i > 0]
        stable = [r for r in ladder if r["stable"]]
        if not stable:
            # no factor stabilises the model's loop: scaling cannot help, and cutting the
            # gains to nothing leaves the axis uncontrolled; hold the accepted HF gain instead
            s = self._hf_hold(self._hf)
            return self._finish(s, {**ladder[-1], "checked": 1.0, "scale": s}, feasible=False)
        best = min(stable, key=lambda r: r["ms"])
        return self._finish(best["scale"], {**best, "checked": 1.0},
                            accept_hf=best["scale"] * self._hf)

    def _work_bisect(self) -> float | None:
        cand, out, i0 = self._cand, self._bis_out, self._ci
        n = self._eval_nb(cand, i0, min(self.factors_per_slice, len(cand) - i0), 2, out)
        j = i0 + n - 1  # the candidates before j passed
        if j > i0 or out[j, 4]:
            last_ok = j if out[j, 4] else j - 1
            self._lo = float(cand[last_ok])
            self._lo_row[:] = out[last_ok]
        failed = not out[j, 4]
        if failed:
            self._hi = float(cand[j])
        self._ci = i0 + n
        if failed or self._ci == len(cand):
            self._round += 1
            if self._round == 2:  # two rounds of 8 candidates: 1/81 of the bracket
                lo = self._lo
                return self._finish(lo, {**self._row_dict(lo, self._lo_row), "checked": 1.0},
                                    accept_hf=lo * self._hf)
            bisection_candidates_nb(self._lo, self._hi, self._cand)
            self._ci = 0
        return None

    # ------------------------------------------------------------------ numpy reference
    def check_reference(self, kp, ki, kd, arx_a, arx_b, ready: bool) -> float:
        """:meth:`check` on the numpy reference path (one synchronous call, no slices).

        Shares the supervisor's memory (accepted HF gain, last answer, interventions) with
        :meth:`check`; the tests compare the two on the same sequence of loops.
        """
        a = np.asarray(arx_a, dtype=float)
        b = np.asarray(arx_b, dtype=float)
        key = (float(kp), float(ki), float(kd), bool(ready), a.tobytes(), b.tobytes())
        if key == self._last_key:
            s = self._last_result
        else:
            s = self._decide_reference(kp, ki, kd, a, b, ready)
            self._last_key, self._last_result = key, s
        if s < 1.0:
            self.interventions += 1
        return s

    def _model_ok_reference(self, arx_a, arx_b) -> bool:
        a = np.asarray(arx_a, dtype=float)
        b = np.asarray(arx_b, dtype=float)
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))) or not np.any(a):
            return False
        bq = np.concatenate([[1.0], b])
        if not schur_stable(bq[None, :], 1.0 + self.model_pole_tol)[0]:
            return False
        return bool(self.sign * a.sum() * bq.sum() > 0.0)

    def _decide_reference(self, kp, ki, kd, arx_a, arx_b, ready) -> float:
        self.feasible = True
        self.model_valid = True
        if not ready or (kp == 0.0 and ki == 0.0 and kd == 0.0):
            self.last = {"scale": 1.0, "checked": 0.0}
            return 1.0
        if not (math.isfinite(kp) and math.isfinite(ki) and math.isfinite(kd)):
            self.feasible = False
            self.last = {"scale": self.min_scale, "checked": 1.0}
            return self.min_scale
        hf = 2.0 * abs(kp) + abs(ki) + 4.0 * abs(kd)
        if not self._model_ok_reference(arx_a, arx_b):
            self.model_valid = False
            self.feasible = False
            s = self._hf_hold(hf)
            self.last = {"scale": s, "checked": 0.0, "model_ok": 0.0}
            return s
        s = self._decide_on_model_reference(kp, ki, kd, arx_a, arx_b)
        if s is None:
            self.feasible = False
            s = self._hf_hold(hf)
            self.last = {**self.last, "scale": s}
            return s
        self._hf_accepted = s * hf
        return s

    def _decide_on_model_reference(self, kp, ki, kd, arx_a, arx_b) -> float | None:
        prep = self._prepare_reference(kp, ki, kd, arx_a, arx_b)
        first = self._eval_reference(prep, [1.0])[0]
        if first["ok"]:
            self.last = {**first, "checked": 1.0}
            return 1.0
        ladder = self._eval_reference(prep, self._ladder[1:])
        idx = next((i for i, r in enumerate(ladder) if r["ok"]), None)
        if idx is None:
            if first["stable"]:
                self.last = {**first, "checked": 1.0}
                return 1.0
            stable = [r for r in ladder if r["stable"]]
            if not stable:
                self.last = {**ladder[-1], "checked": 1.0}
                return None
            best = min(stable, key=lambda r: r["ms"])
            self.last = {**best, "checked": 1.0}
            return best["scale"]
        lo_res = ladder[idx]
        lo = lo_res["scale"]
        hi = 1.0 if idx == 0 else ladder[idx - 1]["scale"]
        for _ in range(2):
            cand = np.linspace(lo, hi, 10)[1:-1]
            rs = self._eval_reference(prep, cand)
            for c, r in zip(cand, rs, strict=True):
                if r["ok"]:
                    lo, lo_res = float(c), r
                else:
                    hi = float(c)
                    break
        self.last = {**lo_res, "checked": 1.0}
        return float(lo)


_WARM = False


def _warm_up() -> None:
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
    npc = prepare_nb(lnum, lden, e, e, v.copy(), v.copy(), v.copy(), pc)
    work = np.zeros((2, n1))
    p = np.array([1.0, -0.5, 0.0])
    out = np.zeros((2, 5))
    eval_scales_nb(np.array([1.0, 0.5]), 0, 2, 1, p, p, np.ones(n1), v, v, v, pc, npc, 2.0,
                   0.5, math.inf, work, out)
    model_poles_ok_nb(p, np.array([-0.5]), np.ones(n1), work)
    bisection_candidates_nb(0.5, 1.0, np.zeros(8))
    _WARM = True


def _get(params: Any, name: str, default):
    v = getattr(params, name, default)
    return default if v is None else v
