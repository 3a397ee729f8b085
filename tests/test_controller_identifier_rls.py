"""The identifier's training rules (``ident_algorithm``) in closed loop on a known plant.

A traverse-like axis written here (J 25000 kg m^2, 40 kN m, Coulomb friction 4 kN m with
sticking, viscous 200 N m s; explicit Euler at 1 kHz) under fixed gains Kp 9.5, Ki 0.47 (the
tuner's traverse gains on the built-in plant), stab mode, two-tone hull rate. Its linearisation
``y(k) = a_0 u(k-1) - b_1 y(k-1)`` is known, so the identified model can be compared at the
loop's crossover: RLS reaches it within 10 % in 60 s, the LMS of eq. 3.31 does not (the tight
loop leaves its regressor badly conditioned, docs/controller.md reading 16).
"""

import numpy as np
import pytest

from controller import AxisParams, MultiAxisController
from controller.estimators import rls_init, rls_update

DT = 1e-3
J, TMAX, FC, BV = 25000.0, 4e4, 4000.0, 200.0
KP, KI = 9.5, 0.47
YS = 0.05  # ident_y_scale


class Axis:
    """Rate axis with Coulomb friction and sticking (explicit Euler)."""

    def __init__(self):
        self.w = 0.0

    def step(self, u, h, h_next):
        rel = self.w - h
        if abs(rel) < 1e-9:
            need = J * (h_next - h) / DT - TMAX * u
            if abs(need) <= FC:
                self.w = h_next
                return
            tf = FC * np.sign(need)
        else:
            tf = -FC * np.sign(rel) - BV * rel
        w_new = self.w + DT / J * (TMAX * u + tf)
        if rel != 0 and np.sign(w_new - h_next) != np.sign(rel):
            w_new = h_next
        self.w = w_new


def hull(t):
    return 0.06 * np.sin(2 * np.pi * 0.3 * t) + 0.01 * np.sin(2 * np.pi * 1.7 * t)


def crossover():
    """Crossover frequency of the true loop and the true plant response there (rad/s)."""
    w = np.logspace(-1, np.log10(np.pi / DT) - 0.01, 4000)
    z = np.exp(1j * w * DT)
    g = YS * (DT * TMAX / J / YS) / (z - (1 - DT * BV / J))
    c = (KP * (1 - 1 / z) + KI) / (1 - 1 / z)
    i = int(np.argmax(np.abs(c * g) < 1))
    return w[i], g[i]


def model_response(weights, r, wc):
    z = np.exp(1j * wc * DT)
    a, b = weights[:r + 1], weights[r + 1:2 * r + 1]
    num = sum(a[i] * z ** -(i + 1) for i in range(r + 1))
    den = 1 + sum(b[i] * z ** -(i + 1) for i in range(r))
    return YS * num / den


def run(algorithm, seconds=60.0):
    """Relative error of the identified response at the crossover, every 10 s."""
    p = AxisParams.traverse(tuner_enabled=False, pid_kp=KP, pid_ki=KI, friction_enabled=False,
                            ident_algorithm=algorithm)
    c = MultiAxisController({"traverse": p}, dt=DT, seed=0)
    names = c.signal_names["traverse"]
    i0 = names.index("arx_a0")
    wc, g_true = crossover()
    ax = Axis()
    rng = np.random.default_rng(0)
    meas = np.zeros((1, 5))
    rel_err = []
    for k in range(int(round(seconds / DT))):
        t = k * DT
        h = hull(t)
        meas[0] = (0.0, ax.w + 1e-4 * rng.standard_normal(), ax.w - h, 0.0, h)
        u = c.step(meas)
        ax.step(u[0], h, hull(t + DT))
        if (k + 1) % 10000 == 0:
            g = model_response(c.signals[0][i0:], p.ident_order, wc)
            rel_err.append(abs(g - g_true) / abs(g_true))
    assert c.signals[0][names.index("health_flags")] == 0
    return np.array(rel_err)


@pytest.fixture(scope="module")
def errors():
    return {alg: run(alg) for alg in ("lms", "nlms", "rls")}


def test_rls_reaches_the_plant_at_crossover_within_60_s(errors):
    e = errors["rls"]
    assert np.all(e[1:] < 0.10), e  # from 20 s on, and at 60 s
    a_rel = e[-1]
    assert a_rel < 0.10


def test_lms_of_3_31_does_not_converge_in_60_s(errors):
    """The same data, the thesis' rule: the model is nowhere near the plant at crossover."""
    assert errors["lms"][-1] > 0.5, errors["lms"]


def test_nlms_stays_bounded_but_is_as_slow_as_lms(errors):
    """Normalising the step does not fix the conditioning: documented, not a cure."""
    e = errors["nlms"]
    assert np.all(np.isfinite(e)) and e[-1] > 0.5, e


def test_rls_covariance_is_bounded_without_excitation():
    """Regressor zero for a long time: forgetting would wind the covariance up; the trace bound
    holds it, and the weights do not move."""
    r = 2
    n = 2 * r + 2
    pm = np.zeros(n * n)
    rls_init(pm, n, 100.0)
    w = np.zeros(n)
    q, pq = np.zeros(n), np.zeros(n)
    uh, yh = np.zeros(r + 1), np.zeros(r)
    for _ in range(200000):
        assert rls_update(w, pm, q, pq, uh, yh, r, 0.0, 0.999, 1e4, 1e6, 0.0, 1)
    assert np.trace(pm.reshape(n, n)) <= 1e4 / 0.999 + 1e-6
    assert np.all(w == 0.0)


def test_rls_recovers_an_arx_model_from_white_input():
    r = 2
    n = 2 * r + 2
    a_true, b_true = np.array([0.05, 0.02, 0.0]), np.array([-1.5, 0.56])
    pm = np.zeros(n * n)
    rls_init(pm, n, 1e8)
    w = np.zeros(n)
    q, pq = np.zeros(n), np.zeros(n)
    uh, yh = np.zeros(r + 1), np.zeros(r)
    rng = np.random.default_rng(1)
    for _ in range(5000):
        y = a_true @ uh - b_true @ yh
        err = y - (w[:r + 1] @ uh - w[r + 1:2 * r + 1] @ yh)
        rls_update(w, pm, q, pq, uh, yh, r, err, 0.999, 1e12, 1e6, 0.0, 0)
        uh = np.r_[rng.standard_normal(), uh[:-1]]
        yh = np.r_[y, yh[:-1]]
    np.testing.assert_allclose(w[:2 * r + 1], np.r_[a_true, b_true], atol=1e-3)


def test_algorithm_choice_is_validated():
    with pytest.raises(ValueError, match="ident_algorithm"):
        AxisParams.elevation(ident_algorithm="kalman")
