"""ARX -> TransferFunction, the incremental PID as a TF, and margins of textbook loops."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from cosim.analysis import linear

DT = 1e-3


def simulate_arx(a, b, u):
    """Eq. 3.27 run as a recursion: y(k) = sum a_i u(k-i) - sum b_i y(k-i)."""
    y = np.zeros(len(u))
    for k in range(len(u)):
        s = sum(a[i] * u[k - i] for i in range(len(a)) if k - i >= 0)
        s -= sum(b[i - 1] * y[k - i] for i in range(1, len(b) + 1) if k - i >= 0)
        y[k] = s
    return y


def test_arx_tf_poles_zeros_step_of_known_system():
    # poles 0.9 and 0.5 +- 0.3j, zeros 0.2 and -0.4 (r = 3, a0 = 2)
    poles = np.array([0.9, 0.5 + 0.3j, 0.5 - 0.3j])
    zeros = np.array([0.2, -0.4, 0.7])
    b = np.real(np.poly(poles))[1:]
    a = 2.0 * np.real(np.poly(zeros))
    G = linear.arx_tf(a, b, DT)
    assert G.dt == DT
    np.testing.assert_allclose(np.sort_complex(G.poles()), np.sort_complex(poles), atol=1e-10)
    np.testing.assert_allclose(np.sort_complex(G.zeros()), np.sort_complex(zeros), atol=1e-10)
    n = 200
    t = np.arange(n) * DT
    y_tf = control.step_response(G, timepts=t).outputs
    y_rec = simulate_arx(a, b, np.ones(n))
    np.testing.assert_allclose(np.ravel(y_tf), y_rec, rtol=1e-10, atol=1e-12)
    assert linear.dc_gain(G) == pytest.approx(a.sum() / (1 + b.sum()))


def test_arx_tf_unequal_orders_delay_and_gain():
    a = [0.0, 0.5]  # y(k) = 0.5 u(k-1) - b1 y(k-1) - b2 y(k-2)
    b = [-1.2, 0.35]
    u = np.random.default_rng(1).normal(size=100)
    G = linear.arx_tf(a, b, DT, delay=2, gain=0.05)
    y = control.forced_response(G, T=np.arange(100) * DT, U=u).outputs
    y_rec = 0.05 * simulate_arx(a, b, np.r_[0.0, 0.0, u[:-2]])
    np.testing.assert_allclose(np.ravel(y), y_rec, atol=1e-12)


def test_pid_tf_reproduces_incremental_pid_on_random_errors():
    rng = np.random.default_rng(7)
    e = rng.normal(size=500)
    kp, ki, kd = 1.7, 0.23, 0.41
    u = np.zeros_like(e)
    e1 = e2 = u1 = 0.0
    for k in range(len(e)):  # eq. 3.1
        u[k] = u1 + kp * (e[k] - e1) + ki * e[k] + kd * (e[k] - 2 * e1 + e2)
        u1, e2, e1 = u[k], e1, e[k]
    C = linear.pid_tf(kp, ki, kd, DT)
    y = control.forced_response(C, T=np.arange(len(e)) * DT, U=e).outputs
    np.testing.assert_allclose(np.ravel(y), u, rtol=1e-9, atol=1e-9)
    # PD (Ki = 0): integrator cancelled, same input/output behaviour
    C0 = linear.pid_tf(kp, 0.0, kd, DT)
    assert not np.any(np.isclose(C0.poles(), 1.0))
    y0 = control.forced_response(C0, T=np.arange(len(e)) * DT, U=e).outputs
    u0 = kp * e + kd * (e - np.r_[0.0, e[:-1]])
    np.testing.assert_allclose(np.ravel(y0), u0, atol=1e-9)


@pytest.mark.parametrize("k", [0.3, 0.5, 1.2])
def test_margins_of_discrete_integrator_loop(k):
    # L = K/(z-1): closed-loop pole 1-K, GM = 2/K (at Nyquist), PM = 90 deg - asin(K/2)
    L = control.tf([k], [1, -1], DT)
    m = linear.margins(L)
    assert m.gm == pytest.approx(2.0 / k, rel=1e-6)
    assert m.gm_up_db == pytest.approx(20 * math.log10(2.0 / k), abs=1e-3)
    pm = 90.0 - math.degrees(math.asin(k / 2))
    assert m.pm_deg == pytest.approx(pm, abs=1e-3)
    assert m.pm_min_deg == pytest.approx(pm, abs=0.05)
    assert m.w_gc == pytest.approx(2 * math.asin(k / 2) / DT, rel=1e-4)
    # Ms = 1 / min |1 + L| on the unit circle, attained at Nyquist: |1 - K/2|^-1
    assert m.ms == pytest.approx(1.0 / (1.0 - k / 2.0), rel=1e-6)


def test_margins_of_delayed_integrator_loop():
    # L = K/(z(z-1)): phase crossover at w T = pi/3 where |L| = K -> GM = 1/K
    k = 0.4
    L = control.tf([k], [1, -1, 0], DT)
    m = linear.margins(L)
    assert m.gm == pytest.approx(1 / k, rel=1e-5)
    assert m.w_pc == pytest.approx(math.pi / 3 / DT, rel=1e-5)
    assert m.gm_up_db == pytest.approx(20 * math.log10(1 / k), abs=0.01)


def test_analyze_loop_stability_matches_python_control_feedback():
    p = math.exp(-0.05 * DT)
    a, b = [2.94 * DT / 0.05], [-p]  # ZOH of 2.94/(s + 0.05) per 0.05 rad/s units
    stable = linear.analyze_loop(a, b, 20.0, 0.5, 0.0, DT, y_scale=0.05)
    assert stable.stable
    assert stable.margins.pm_deg > 30
    unstable = linear.analyze_loop(a, b, 5000.0, 1.0, 50.0, DT, y_scale=0.05)
    assert not unstable.stable
    for la in (stable, unstable):
        ref = control.feedback(la.L, 1).poles()
        assert (np.max(np.abs(ref)) < 1) == la.stable
        np.testing.assert_allclose(
            np.sort(np.abs(linear.closed_loop_poles(la.C, la.G))), np.sort(np.abs(ref)), atol=1e-6
        )
    d = stable.as_dict()
    assert d["closed_loop"]["stable"] is True
    assert d["plant"]["time_constants"][0]["tau_s"] == pytest.approx(20.0, rel=1e-6)


def test_time_constants_of_discrete_poles():
    tc = linear.time_constants(np.array([math.exp(-DT / 0.2), 0.0, math.exp(-DT / 0.01)]), DT)
    assert [round(t["tau_s"], 6) for t in tc] == [0.2, 0.01]
