"""Unit tests of the controller's building blocks: back-propagation, LMS, PID, metrics."""

import numpy as np
import pytest

from controller import metrics
from controller.identifier import arx_predict, lms_update
from controller.low_level import pid_increment, shift_in
from controller.networks import mlp_forward, mlp_update


def _net(rng, nin, nh, nout, scale=0.6):
    return dict(w1=rng.uniform(-scale, scale, nh * nin), b1=rng.uniform(-scale, scale, nh),
                w2=rng.uniform(-scale, scale, nout * nh), b2=rng.uniform(-scale, scale, nout))


def _out(net, x, nin, nh, nout):
    h = np.zeros(nh)
    o = np.zeros(nout)
    mlp_forward(x, net["w1"], net["b1"], net["w2"], net["b2"], h, o, nin, nh, nout)
    return h, o


def _update(net, x, dout, coef, alpha, nin, nh, nout, moms=None):
    h, o = _out(net, x, nin, nh, nout)
    new = {k: v.copy() for k, v in net.items()}
    moms = moms or {k: np.zeros_like(v) for k, v in net.items()}
    ok = mlp_update(x, h, o, dout, coef, alpha, new["w1"], new["b1"], new["w2"], new["b2"],
                    moms["w1"], moms["b1"], moms["w2"], moms["b2"], nin, nh, nout, 1e6)
    assert ok
    return new, moms


@pytest.mark.parametrize("nin,nh,nout", [(10, 20, 3), (15, 3, 1), (4, 5, 2)])
def test_backprop_matches_finite_differences(nin, nh, nout):
    """mlp_update moves every parameter by coef * d(sum dout*o)/dtheta (all layers, biases)."""
    rng = np.random.default_rng(1)
    net = _net(rng, nin, nh, nout)
    x = rng.uniform(-0.5, 0.5, nin)
    dout = rng.uniform(-1, 1, nout)
    coef = 0.37
    new, _ = _update(net, x, dout, coef, 0.0, nin, nh, nout)

    def objective(n):
        return float(dout @ _out(n, x, nin, nh, nout)[1])

    eps = 1e-6
    for name in ("w1", "b1", "w2", "b2"):
        fd = np.zeros_like(net[name])
        for i in range(net[name].size):
            plus = {k: v.copy() for k, v in net.items()}
            minus = {k: v.copy() for k, v in net.items()}
            plus[name][i] += eps
            minus[name][i] -= eps
            fd[i] = (objective(plus) - objective(minus)) / (2 * eps)
        analytic = (new[name] - net[name]) / coef
        np.testing.assert_allclose(analytic, fd, rtol=1e-5, atol=1e-8, err_msg=name)
        assert np.abs(fd).max() > 1e-4, f"{name}: gradient too small to test anything"


def test_tuner_update_is_minus_eta_gradient_of_cost_3_3():
    """Eq 3.16: dW = -eta dJ/dW with J = 1/2 e(k+1)^2 and dy/du = sign (3.15), u via 3.17."""
    rng = np.random.default_rng(2)
    nin, nh = 10, 20
    net = _net(rng, nin, nh, 3)
    x = rng.uniform(-0.5, 0.5, nin)
    d = np.array([0.3, -0.8, 0.5])  # du/dKp, du/dKi, du/dKd (3.18-3.21)
    e_next, sign, eta = 0.6, -1.0, 0.025
    o0 = _out(net, x, nin, nh, 3)[1]

    def cost(n):  # e(k+1) = e0 - sign * (u(theta) - u(theta0)), u linear in the outputs
        o = _out(n, x, nin, nh, 3)[1]
        return 0.5 * (e_next - sign * float(d @ (o - o0))) ** 2

    new, _ = _update(net, x, d, eta * e_next * sign, 0.0, nin, nh, 3)
    eps = 1e-6
    for name, i in (("w1", 7), ("b2", 1), ("w2", 5), ("b1", 3)):
        plus = {k: v.copy() for k, v in net.items()}
        minus = {k: v.copy() for k, v in net.items()}
        plus[name][i] += eps
        minus[name][i] -= eps
        grad = (cost(plus) - cost(minus)) / (2 * eps)
        assert new[name][i] - net[name][i] == pytest.approx(-eta * grad, rel=1e-5)
    assert cost(new) < cost(net)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_friction_update_sign_reduces_the_cost_3_32(sign):
    """Derived sign of eq 3.48: the compensation -f~ is added to the command, so
    de~(k+1)/df~(k) = beta * sign(dy/du) with beta = |dy/df~| (Kp+Ki+Kd) > 0. The kernel's
    update coef = -eta * e~ * sign must lower J = 1/2 e~^2; the opposite sign must raise it."""
    rng = np.random.default_rng(3)
    nin, nh, gain, beta, eta = 15, 3, 0.4, 0.7, 0.003
    net = _net(rng, nin, nh, 1, scale=0.3)
    x = rng.uniform(-1, 1, nin)
    f0 = gain * _out(net, x, nin, nh, 1)[1][0]

    def cost(n):
        f = gain * _out(n, x, nin, nh, 1)[1][0]
        e = 0.05 + beta * sign * (f - f0)  # e~(k+1) as a function of the estimate
        return 0.5 * e * e

    good, _ = _update(net, x, np.ones(1), -eta * 0.05 * sign, 0.0, nin, nh, 1)
    bad, _ = _update(net, x, np.ones(1), +eta * 0.05 * sign, 0.0, nin, nh, 1)
    assert cost(good) < cost(net) < cost(bad)


def test_momentum_term_adds_alpha_times_previous_update():
    rng = np.random.default_rng(4)
    net = _net(rng, 3, 4, 2)
    x = rng.uniform(-1, 1, 3)
    dout = np.array([1.0, -0.5])
    n1, m1 = _update(net, x, dout, 0.1, 0.4, 3, 4, 2)
    first = {k: n1[k] - net[k] for k in net}
    plain, _ = _update(n1, x, dout, 0.1, 0.0, 3, 4, 2)
    n2, _ = _update(n1, x, dout, 0.1, 0.4, 3, 4, 2, moms={k: v.copy() for k, v in m1.items()})
    for k in net:
        np.testing.assert_allclose(n2[k] - n1[k], plain[k] - n1[k] + 0.4 * first[k], atol=1e-15)


def test_update_refused_on_non_finite_or_huge_weights():
    rng = np.random.default_rng(5)
    net = _net(rng, 3, 4, 1)
    x = rng.uniform(-1, 1, 3)
    h, o = _out(net, x, 3, 4, 1)
    w = {k: v.copy() for k, v in net.items()}
    m = {k: np.zeros_like(v) for k, v in net.items()}
    for coef in (np.inf, np.nan, 1e12):
        ok = mlp_update(x, h, o, np.ones(1), coef, 0.4, w["w1"], w["b1"], w["w2"], w["b2"],
                        m["w1"], m["b1"], m["w2"], m["b2"], 3, 4, 1, 1e6)
        assert not ok
        for k in net:
            np.testing.assert_array_equal(w[k], net[k])


def _arx_system(r, rng):
    """Stable ARX of order r: random poles inside radius 0.5, random numerator. (Seeded so
    that no zero lies near a pole: a near cancellation makes the coefficients unidentifiable.)"""
    radii = rng.uniform(0.1, 0.5, r)
    angles = rng.uniform(0, np.pi, r)
    poles = []
    for i in range(0, r - 1, 2):
        z = radii[i] * np.exp(1j * angles[i])
        poles += [z, np.conj(z)]
    if len(poles) < r:
        poles.append(radii[-1] * 0.9)
    den = np.real(np.poly(poles))  # 1 + b1 z^-1 + ... + br z^-r
    a = rng.uniform(-0.5, 0.5, r + 1)
    return a, den[1:]


def _simulate(a, b, u):
    r = len(b)
    y = np.zeros(len(u))
    for k in range(len(u)):
        s = 0.0
        for i in range(r + 1):
            if k - 1 - i >= 0:
                s += a[i] * u[k - 1 - i]
        for i in range(1, r + 1):
            if k - i >= 0:
                s -= b[i - 1] * y[k - i]
        y[k] = s
    return y


@pytest.mark.parametrize("r", [2, 5, 10])
def test_lms_recovers_known_arx_and_emulator_reproduces_it(r):
    """Eq 3.31 with momentum (Table 8) on persistently exciting input: the coefficients are
    recovered to 0.01 and the identified model, run free, reproduces the response to 2 %."""
    rng = np.random.default_rng(r)
    a, b = _arx_system(r, rng)
    n = 60000
    u = rng.uniform(-1, 1, n)
    y = _simulate(a, b, u)
    w = np.zeros(2 * r + 1)
    dw = np.zeros_like(w)
    uh = np.zeros(r + 1)
    yh = np.zeros(r)
    for k in range(n):
        err = y[k] - arx_predict(w, uh, yh, r)
        lms_update(w, dw, uh, yh, r, err, 0.03, 0.4, 1e6)
        shift_in(uh, r + 1, u[k])
        shift_in(yh, r, y[k])
    true = np.concatenate([a, b])
    assert np.abs(w - true).max() < 0.01, (w, true)
    # emulator: the identified model driven by a fresh input, fed back its own output
    u2 = rng.uniform(-1, 1, 5000)
    y2 = _simulate(a, b, u2)
    uh[:] = 0
    yh[:] = 0
    ye = np.zeros_like(y2)
    for k in range(len(u2)):
        ye[k] = arx_predict(w, uh, yh, r)
        shift_in(uh, r + 1, u2[k])
        shift_in(yh, r, ye[k])
    assert np.sqrt(np.mean((ye - y2) ** 2)) < 0.02 * np.sqrt(np.mean(y2 ** 2))


def test_lms_step_bound_keeps_large_regressors_stable():
    r = 3
    w = np.zeros(2 * r + 1)
    dw = np.zeros_like(w)
    uh = np.full(r + 1, 50.0)
    yh = np.full(r, -50.0)
    for _ in range(200):
        err = 1.0 - arx_predict(w, uh, yh, r)
        assert lms_update(w, dw, uh, yh, r, err, 0.03, 0.4, 1e6)
    assert arx_predict(w, uh, yh, r) == pytest.approx(1.0, abs=1e-6)


def test_incremental_pid_equals_positional_pid():
    rng = np.random.default_rng(7)
    e = rng.normal(0, 0.02, 500)
    kp, ki, kd = 2.5, 0.3, 0.7
    u = 0.0
    e1 = e2 = 0.0
    for k in range(len(e)):
        u += pid_increment(kp, ki, kd, e[k], e1, e2)
        e2, e1 = e1, e[k]
        prev = e[k - 1] if k >= 1 else 0.0
        positional = kp * e[k] + ki * e[: k + 1].sum() + kd * (e[k] - prev)
        assert u == pytest.approx(positional, abs=1e-12)


def test_metrics_accuracy_and_windows():
    dt = 1e-3
    t = np.arange(0, 10, dt)
    w = 2 * np.pi
    rate = 0.01 * np.cos(w * t)  # integral: 0.01/w sin(w t) -> std 0.01/w/sqrt(2) rad
    acc = metrics.stabilization_accuracy_mrad(rate, dt)
    assert acc == pytest.approx(0.01 / w / np.sqrt(2) * 1e3, rel=2e-3)
    win = metrics.windowed_accuracy_mrad(np.concatenate([rate, 2 * rate]), dt, 2)
    assert win[1] == pytest.approx(2 * win[0], rel=1e-3)
    pairs = metrics.windowed_accuracy_mrad(rate, dt, [(0.0, 5.0), (5.0, 10.0)])
    assert pairs == pytest.approx([acc, acc], rel=5e-3)
    s = metrics.forgetting_sum([1.0, 0.0, 0.0, 2.0], 0.5)
    np.testing.assert_allclose(s, [1.0, 0.5, 0.25, 2.125])
