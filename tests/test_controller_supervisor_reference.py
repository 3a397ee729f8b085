"""The gain supervisor's numpy reference: the implementation its compiled path replaced.

:class:`ReferenceSupervisor` decides as :class:`controller.supervisor.GainSupervisor` with
numpy only (one synchronous call, no slices) and :func:`schur_stable` is the pure-Python
Schur-Cohn test. The tests here hold the compiled kernels and the sliced check to them:
identical decisions on random loops, figures within rounding. ``benchmarks/controller_step.py``
times the compiled path against this one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_supervisor_amortised import DT, loop_sequence, params

from controller.identifier import random_arx_model
from controller.stability import bisection_candidates_nb, schur_one_nb
from controller.supervisor import GainSupervisor


def _schur_one(c: list[float]) -> bool:
    """Scalar Schur-Cohn recursion, highest power first (pure Python)."""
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


def schur_stable(polys: np.ndarray, radius: float = 1.0) -> np.ndarray:
    """Are all roots of each row's polynomial (highest power first) inside ``|z| < radius``?"""
    p = np.array(polys, dtype=float, ndmin=2, copy=True)
    n = p.shape[1] - 1
    if radius != 1.0:
        p *= radius ** -np.arange(n + 1)  # roots of p(radius z'): coefficient i times radius^-i
    return np.array([_schur_one(row) for row in p.tolist()], dtype=bool)


class ReferenceSupervisor(GainSupervisor):
    """:class:`GainSupervisor` with :meth:`check`, :meth:`evaluate` and :meth:`model_ok` on
    numpy: same requirements, policy and memory (accepted high-frequency gain, last answer,
    interventions), so that a sequence of checks gives the factors of the compiled path."""

    def __init__(self, params, dt, **kw):
        super().__init__(params, dt, **kw)
        self._e_full = np.zeros((len(self.theta), 0), dtype=complex)

    def _polyq(self, c: np.ndarray) -> np.ndarray:
        n = len(c) - 1
        if n + 1 > self._e_full.shape[1]:
            self._e_full = np.exp(-1j * np.outer(self.theta, np.arange(n + 1)))
        return self._e_full[:, : n + 1] @ c

    def model_ok(self, arx_a, arx_b) -> bool:
        a = np.asarray(arx_a, dtype=float)
        b = np.asarray(arx_b, dtype=float)
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))) or not np.any(a):
            return False
        bq = np.concatenate([[1.0], b])
        if not schur_stable(bq[None, :], 1.0 + self.model_pole_tol)[0]:
            return False
        return bool(self.sign * a.sum() * bq.sum() > 0.0)

    def prepare(self, kp, ki, kd, arx_a, arx_b) -> dict:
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

    def evaluate_prepared(self, prep: dict, scales) -> list[dict[str, float]]:
        """Stability (Schur-Cohn) and grid margins of ``s L1`` for each ``s``."""
        scales = np.atleast_1d(np.asarray(scales, dtype=float))
        stable = schur_stable(prep["p0"][None, :] + scales[:, None] * prep["p1"][None, :],
                              1.0 - self.stability_eps)
        mag1, ang, pc_mag, L1 = prep["mag1"], prep["ang"], prep["pc_mag"], prep["L1"]
        sc = scales[:, None]
        m = sc * pc_mag[None, :]
        m_up = np.where(m < 1.0, m, -np.inf).max(axis=1, initial=-np.inf)
        with np.errstate(divide="ignore"):
            gms = np.where(m_up > 0, 1.0 / m_up, np.inf)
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
            res.append({
                "scale": s,
                "stable": bool(st),
                "gm_db": 20.0 * math.log10(gm) if math.isfinite(gm) else math.inf,
                "pm_deg": math.degrees(pm) if math.isfinite(pm) else math.inf,
                "ms": ms,
                "ok": bool(ok),
            })
        return res

    def evaluate(self, kp, ki, kd, arx_a, arx_b, scales) -> list[dict[str, float]]:
        return self.evaluate_prepared(self.prepare(kp, ki, kd, arx_a, arx_b), scales)

    def check(self, kp, ki, kd, arx_a, arx_b, ready: bool) -> float:
        a = np.asarray(arx_a, dtype=float)
        b = np.asarray(arx_b, dtype=float)
        key = (float(kp), float(ki), float(kd), bool(ready), a.tobytes(), b.tobytes())
        if key == self._last_key:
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
        hf = 2.0 * abs(kp) + abs(ki) + 4.0 * abs(kd)
        if not self.model_ok(arx_a, arx_b):
            self.model_valid = False
            self.feasible = False
            s = self._hf_hold(hf)
            self.last = {"scale": s, "checked": 0.0, "model_ok": 0.0}
            return s
        s = self._decide_on_model(kp, ki, kd, arx_a, arx_b)
        if s is None:
            self.feasible = False
            s = self._hf_hold(hf)
            self.last = {**self.last, "scale": s}
            return s
        self._hf_accepted = s * hf
        return s

    def _decide_on_model(self, kp, ki, kd, arx_a, arx_b) -> float | None:
        prep = self.prepare(kp, ki, kd, arx_a, arx_b)
        first = self.evaluate_prepared(prep, [1.0])[0]
        if first["ok"]:
            self.last = {**first, "checked": 1.0}
            return 1.0
        ladder = self.evaluate_prepared(prep, self.ladder[1:])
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
            rs = self.evaluate_prepared(prep, cand)
            for c, r in zip(cand, rs, strict=True):
                if r["ok"]:
                    lo, lo_res = float(c), r
                else:
                    hi = float(c)
                    break
        self.last = {**lo_res, "checked": 1.0}
        return float(lo)


# ------------------------------------------------------------------------------------- tests
def _random_polynomials(rng, n_polys=400):
    """Real polynomials with random real and complex-pair roots, none within 1e-6 of the unit
    circle, and whether all their roots are inside it (by numpy.roots)."""
    polys, inside = [], []
    for _ in range(n_polys):
        n = int(rng.integers(1, 14))
        r = rng.uniform(0.2, 1.3, size=n)
        th = rng.uniform(0, np.pi, size=n)
        roots = r * np.exp(1j * th)
        roots[n // 2:] = r[n // 2:]  # mix real and complex pairs
        p = np.real(np.poly(np.r_[roots[: n // 2], np.conj(roots[: n // 2]), roots[n // 2:]]))
        rho = np.max(np.abs(np.roots(p)))
        if abs(rho - 1) < 1e-6:
            continue
        polys.append(p)
        inside.append(rho < 1)
    return polys, inside


def test_schur_cohn_tests_match_numpy_roots():
    polys, expected = _random_polynomials(np.random.default_rng(3))
    assert 50 < sum(expected) < len(expected) - 50  # both kinds present
    got = [bool(schur_stable(p[None, :])[0]) for p in polys]
    assert got == expected
    # batched form gives the same answers
    width = max(len(p) for p in polys)
    padded = np.array([np.r_[p, np.zeros(width - len(p))] for p in polys])
    assert schur_stable(padded).tolist() == expected
    # and the compiled recursion the supervisor uses
    work = np.zeros((2, width))
    compiled = []
    for p in polys:
        work[0, : len(p)] = p
        compiled.append(bool(schur_one_nb(work[0], len(p), work[1])))
    assert compiled == expected


def test_compiled_schur_cohn_matches_the_python_recursion():
    rng = np.random.default_rng(9)
    work = np.zeros((2, 16))
    results = []
    for _ in range(500):
        n = int(rng.integers(1, 15))
        p = rng.normal(size=n + 1) * rng.choice([0.1, 1.0, 10.0], size=n + 1)
        p[0] = 1.0 if rng.random() < 0.9 else 0.0
        work[0, : n + 1] = p
        got = schur_one_nb(work[0], n + 1, work[1])
        assert got == _schur_one(p.tolist())
        results.append(got)
    assert 20 < sum(results) < 480


def test_compiled_check_decides_as_the_numpy_reference():
    new = GainSupervisor(params(), DT)
    old = ReferenceSupervisor(params(), DT)
    intervened = 0
    for seed in (1, 2, 3):
        for args in loop_sequence(seed):
            s_new = new.check(*args)
            s_old = old.check(*args)
            assert s_new == s_old, args[:3]
            assert (new.feasible, new.model_valid) == (old.feasible, old.model_valid)
            assert new.last.keys() == old.last.keys()
            # figures: the frequency response is summed in another order (rounding, amplified
            # by the cancellation of (1 - q) B(q) near z = 1); the decisions are identical
            for key, v in old.last.items():
                assert new.last[key] == pytest.approx(v, rel=1e-6, abs=1e-12), key
            intervened += s_new < 1
    assert new.interventions == old.interventions == intervened
    assert intervened >= 60


def test_compiled_evaluation_matches_the_reference_figures():
    rng = np.random.default_rng(4)
    sup = GainSupervisor(params(), DT)
    ref = ReferenceSupervisor(params(), DT)
    scales = np.r_[1.0, np.geomspace(0.5, 1e-3, 12)]
    unstable = 0
    for _ in range(40):
        a, b = random_arx_model(rng)
        gains = (rng.uniform(0, 5000), rng.uniform(0, 10), rng.uniform(0, 50))
        got = sup.evaluate(*gains, a, b, scales)
        exp = ref.evaluate(*gains, a, b, scales)
        for g, e in zip(got, exp, strict=True):
            assert (g["stable"], g["ok"], g["scale"]) == (e["stable"], e["ok"], e["scale"])
            for key in ("gm_db", "pm_deg", "ms"):
                assert g[key] == pytest.approx(e[key], rel=1e-6), key
            unstable += not e["stable"]
    assert unstable >= 20


def test_compiled_model_test_and_candidates_match_the_reference():
    rng = np.random.default_rng(12)
    sup = GainSupervisor(params(), DT)
    ref = ReferenceSupervisor(params(), DT)
    verdicts = []
    for k in range(300):
        a, b = random_arx_model(rng)
        if k % 3 == 0:
            a = -a
        if k % 4 == 0:
            b = b + rng.normal(0, 0.3, size=b.size)
        if k % 25 == 0:
            a = np.zeros_like(a) if k % 50 == 0 else a * np.inf
        got = sup.model_ok(a, b)
        assert got == ref.model_ok(a, b)
        verdicts.append(got)
    assert 30 < sum(verdicts) < 270
    out = np.zeros(8)
    for lo, hi in [(0.5, 1.0), (1e-3, 2e-3), (0.1234, 0.1234), (0.25, 0.2500000001)]:
        bisection_candidates_nb(lo, hi, out)
        assert out.tolist() == np.linspace(lo, hi, 10)[1:-1].tolist()
