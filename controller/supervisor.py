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
costs a Schur-Cohn recursion and a crossover search. When the tuner's gains pass, ``check``
returns 1 after one evaluation; otherwise it evaluates a geometric ladder of factors at once
and refines the largest passing one in two rounds of eight candidates.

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

Only numpy is used here; the tests cross-check the stability test against python-control.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def pid_polys_q(kp: float, ki: float, kd: float) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of the incremental PID (3.1) in powers of ``q = z^-1``."""
    if ki == 0.0:
        return np.array([kp + kd, -kd]), np.array([1.0])
    return np.array([kp + ki + kd, -(kp + 2.0 * kd), kd]), np.array([1.0, -1.0])


def schur_stable(polys: np.ndarray, radius: float = 1.0) -> np.ndarray:
    """Schur-Cohn test: are all roots of each polynomial strictly inside ``|z| < radius``?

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
    """Scalar Schur-Cohn recursion (pure Python: faster than numpy for one small polynomial)."""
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


class GainSupervisor:
    """Scale back PID gains that would leave the identified closed loop unstable or fragile.

    Parameters
    ----------
    params : controller.AxisParams
        Reads ``supervisor_gain_margin_db`` (default 6 dB), ``supervisor_phase_margin_deg``
        (default 30 deg) and, when present, ``supervisor_min_scale`` (default 1e-3),
        ``supervisor_max_ms`` (sensitivity peak limit, default none), ``ident_delay``
        (samples between the command written and the identifier's ``u(k)``, default 0) and
        ``pid_error_scale`` (factor between the loop's rate error and the PID's error input,
        default 1).
    dt : float
        Controller period (s).
    n_freq : int, optional
        Points of the frequency grid (log-spaced from ``1e-4`` rad/sample to Nyquist).
    """

    def __init__(self, params: Any, dt: float, *, n_freq: int = 240):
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
        ladder = [1.0]
        while ladder[-1] * 0.5 > self.min_scale:
            ladder.append(ladder[-1] * 0.5)
        ladder.append(self.min_scale)
        self._ladder = np.array(ladder)
        #: number of checks that returned a factor below 1
        self.interventions = 0
        #: False when no factor down to min_scale met the requirements at the last check
        self.feasible = True
        #: figures of the last check (scale, stable, gm_db, pm_deg, ms at the returned scale)
        self.last: dict[str, float] = {}

    # ------------------------------------------------------------------ internals
    def _vander(self, n: int) -> np.ndarray:
        if n > self._nmax:
            self._E = np.exp(-1j * np.outer(self.theta, np.arange(n + 1)))
            self._nmax = n
        return self._E[:, : n + 1]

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

    def _prepare(self, kp, ki, kd, arx_a, arx_b) -> dict:
        """Everything about the loop that does not depend on the factor ``s``."""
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

    def _eval(self, prep: dict, scales) -> list[dict[str, float]]:
        """Stability (Schur-Cohn) and grid margins of ``s L1`` for each ``s`` in ``scales``."""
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

    def evaluate(self, kp, ki, kd, arx_a, arx_b, scales) -> list[dict[str, float]]:
        """Stability and grid margins of the loop for each factor in ``scales``.

        Returns one dict per factor with ``scale``, ``stable``, ``gm_db``, ``pm_deg``, ``ms``
        and ``ok`` (all requirements met).
        """
        return self._eval(self._prepare(kp, ki, kd, arx_a, arx_b), scales)

    # ------------------------------------------------------------------ API
    def model_ok(self, arx_a, arx_b) -> bool:
        """Is the identified model usable: finite, open-loop stable within ``1 + model_pole_tol``
        and with a DC gain of the axis' sign (``sign_dydu``)? A rate plant driven by a torque
        command has a positive, large DC gain; an identified model with the wrong sign or an
        unstable pole says more about the identifier than about the plant."""
        a = np.asarray(arx_a, dtype=float)
        b = np.asarray(arx_b, dtype=float)
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))) or not np.any(a):
            return False
        bq = np.concatenate([[1.0], b])
        if not schur_stable(bq[None, :], 1.0 + self.model_pole_tol)[0]:
            return False
        return bool(self.sign * a.sum() * bq.sum() > 0.0)

    def check(self, kp, ki, kd, arx_a, arx_b, ready: bool) -> float:
        """Factor in ``(0, 1]`` to apply to ``(kp, ki, kd)`` (1 = no intervention).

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
        a = np.asarray(arx_a, dtype=float)
        b = np.asarray(arx_b, dtype=float)
        key = (float(kp), float(ki), float(kd), bool(ready), a.tobytes(), b.tobytes())
        if key == self._last_key:  # frozen tuner and identifier: same answer, no work
            s = self._last_result
        else:
            s = self._decide(kp, ki, kd, a, b, ready)
            self._last_key, self._last_result = key, s
        if s < 1.0:
            self.interventions += 1
        return s

    def _decide(self, kp, ki, kd, arx_a, arx_b, ready) -> float:
        self.feasible = True
        self.model_valid = True
        if not ready or (kp == 0.0 and ki == 0.0 and kd == 0.0):
            self.last = {"scale": 1.0, "checked": 0.0}
            return 1.0
        if not (math.isfinite(kp) and math.isfinite(ki) and math.isfinite(kd)):
            self.feasible = False
            self.last = {"scale": self.min_scale, "checked": 1.0}
            return self.min_scale
        hf = 2.0 * abs(kp) + abs(ki) + 4.0 * abs(kd)  # |C(z = -1)| x 2: the PID's HF gain
        if not self.model_ok(arx_a, arx_b):
            # no trustworthy model: the PID's high-frequency gain may not exceed the last one
            # accepted on a usable model (a loop going unstable also corrupts the identifier)
            self.model_valid = False
            self.feasible = False
            s = 1.0
            if self._hf_accepted is not None and hf > self._hf_accepted:
                s = max(self.min_scale, self._hf_accepted / hf)
            self.last = {"scale": s, "checked": 0.0, "model_ok": 0.0}
            return s
        s = self._decide_on_model(kp, ki, kd, arx_a, arx_b)
        if s is None:
            # no factor stabilises the model's loop: scaling cannot help, and cutting the
            # gains to nothing leaves the axis uncontrolled; hold the accepted HF gain instead
            self.feasible = False
            s = 1.0
            if self._hf_accepted is not None and hf > self._hf_accepted:
                s = max(self.min_scale, self._hf_accepted / hf)
            self.last = {**self.last, "scale": s}
            return s
        self._hf_accepted = s * hf
        return s

    def _decide_on_model(self, kp, ki, kd, arx_a, arx_b) -> float | None:
        prep = self._prepare(kp, ki, kd, arx_a, arx_b)
        first = self._eval(prep, [1.0])[0]
        if first["ok"]:
            self.last = {**first, "checked": 1.0}
            return 1.0
        ladder = self._eval(prep, self._ladder[1:])
        idx = next((i for i, r in enumerate(ladder) if r["ok"]), None)
        if idx is None:
            # no factor meets the margins: never trade a stable loop for a worse one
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
        for _ in range(2):  # two rounds of 8 candidates: 1/81 of the bracket
            cand = np.linspace(lo, hi, 10)[1:-1]
            rs = self._eval(prep, cand)
            for c, r in zip(cand, rs, strict=True):
                if r["ok"]:
                    lo, lo_res = float(c), r
                else:
                    hi = float(c)
                    break
        self.last = {**lo_res, "checked": 1.0}
        return float(lo)


def _get(params: Any, name: str, default):
    v = getattr(params, name, default)
    return default if v is None else v
