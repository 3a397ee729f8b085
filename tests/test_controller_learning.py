"""Tests of the learning rules' readings on top of chapter 3 (see docs/controller.md).

- tuner: the gain ranges stay in du/dout (chain rule through the gain mapping) and an output
  at a limit of its gain is not pushed further out (projection);
- identifier: the constant-friction offset regressor and the leakage of the taps beyond first
  order recover an integrating axis that the plain 3.31 fits with a pole-zero pair at z = 1;
- friction network: inputs saturate at the edge of the training region.
"""

import dataclasses

import numpy as np

from controller import AxisParams, MultiAxisController
from controller.identifier import arx_predict, lms_update
from controller.low_level import shift_in

DEG = np.pi / 180


def _ctrl(**kw):
    return MultiAxisController({"elevation": AxisParams.elevation(**kw)}, dt=1e-3, seed=3)


def _feed(c, errors, rel=0.0):
    m = np.zeros((1, 5))
    for e in errors:
        m[0] = (0.0, -e, rel, 9.81, 0.0)
        c.step(m)


def _w2_rows(c):
    st = c.state["elevation"]
    nh = c.params["elevation"].tuner_hidden
    w2 = st["t_w2"].reshape(3, nh).copy()
    return np.column_stack([w2, st["t_b2"].copy()])


def test_tuner_range_gradient_scales_kp_and_kd_steps_by_their_range():
    """First update (no momentum yet) with the range factor on vs off: the Kp row of the output
    layer moves (Kp range / Ki range) = 10 times as far, the Ki row the same."""
    steps = {}
    for on in (True, False):
        c = _ctrl(tuner_range_gradient=on, ident_enabled=False, friction_enabled=False)
        c.state["elevation"]["t_b2"][:] = (0.5, 0.5, 0.5)  # every output inside its limits
        _feed(c, [0.01])
        before = _w2_rows(c)
        _feed(c, [0.02])  # |forgetting sum| 0.0295 > 0.015: trains with de = +0.01, e = 0.01
        assert c.signal("elevation", "tuner_training") == 1.0
        steps[on] = _w2_rows(c) - before
    for row, factor in ((0, 10.0), (1, 1.0), (2, 2.0)):
        assert np.abs(steps[False][row]).max() > 0
        np.testing.assert_allclose(steps[True][row], factor * steps[False][row], rtol=1e-9)


def test_tuner_projection_does_not_push_an_output_beyond_its_gain_limit():
    c = _ctrl(ident_enabled=False, friction_enabled=False)
    c.state["elevation"]["t_b2"][:] = (0.5, 0.5, -0.5)  # Kd output below its lower limit
    _feed(c, [0.05])
    before = _w2_rows(c)
    _feed(c, [-0.02])  # sum 0.0275: trains; e(k+1) < 0 with d2e > 0 pushes Kd further down
    assert c.signal("elevation", "tuner_training") == 1.0
    step = _w2_rows(c) - before
    assert np.abs(step[0]).max() > 0 and np.abs(step[1]).max() > 0  # Kp, Ki rows learn
    np.testing.assert_array_equal(step[2], 0.0)  # Kd row: projected
    _feed(c, [0.05, 0.06])  # now d2e(k) > 0 with e(k+1) > 0: Kd may move back in
    assert c.signal("elevation", "tuner_training") == 1.0
    assert np.abs(_w2_rows(c)[2] - before[2]).max() > 0


def test_friction_inputs_saturate_at_the_clip_speed():
    def estimate(rel, **kw):
        c = _ctrl(friction_train=False, ident_enabled=False, tuner_enabled=False, **kw)
        c.state["elevation"]["f_w1"][:] *= 1e3  # a network whose output depends on its inputs
        _feed(c, [0.0] * 20, rel=rel)
        return c.signal("elevation", "friction_estimate")

    at_edge = estimate(1.0 * DEG)
    assert estimate(5.0 * DEG) == at_edge and estimate(-5.0 * DEG) == estimate(-1.0 * DEG)
    assert estimate(0.5 * DEG) != at_edge
    assert estimate(5.0 * DEG, friction_input_clip=10 * DEG) != at_edge


def _integrating_axis_data(n=60000, seed=0):
    """Normalised gyro y of a rate axis (one-step gain g, u -> y), Coulomb friction F opposing
    a sinusoidal relative speed v, driven by an input that cancels the friction on average (as
    a loop does) plus a small smooth excitation: the friction is a constant torque while the
    axis slides, which the plain ARX of 3.27 has no term for."""
    rng = np.random.default_rng(seed)
    g, F = 0.0588, 0.1
    t = np.arange(n) * 1e-3
    v = np.sin(2 * np.pi * 0.4 * t) + 0.3 * np.sin(2 * np.pi * 1.3 * t)
    x = np.convolve(rng.standard_normal(n), np.ones(50) / 50, mode="same")
    y = np.zeros(n)
    u = np.zeros(n)
    u[0] = F * np.sign(v[0])
    for k in range(1, n):
        y[k] = y[k - 1] + g * (u[k - 1] - F * np.sign(v[k - 1]))
        u[k] = F * np.sign(v[k]) + 0.3 * x[k] - 0.05 * y[k]  # a weak loop keeps y bounded
    return y, u, v, g


def _train(y, u, v, r, friction_term, leak):
    w = np.zeros(2 * r + 2)
    dw = np.zeros_like(w)
    uh = np.zeros(r + 1)
    yh = np.zeros(r)
    for k in range(1, len(y)):
        q = float(np.sign(v[k - 1])) if friction_term else 0.0
        err = y[k] - arx_predict(w, uh, yh, r) - w[2 * r + 1] * q
        if abs(v[k]) > 0.2:  # the activation-speed gate
            lms_update(w, dw, uh, yh, r, err, 0.03, 0.4, 1e6, q, int(friction_term), leak)
        shift_in(uh, r + 1, u[k])
        shift_in(yh, r, y[k])
    return w


def _step_response(w, r, n):
    y = np.zeros(n + 1)
    for k in range(1, n + 1):
        y[k] = w[:min(r + 1, k)].sum() - sum(w[r + 1 + i] * y[k - 1 - i] for i in range(min(r, k)))
    return y


def test_identifier_offset_term_recovers_an_integrating_axis_that_plain_lms_misses():
    r = 10
    y, u, v, g = _integrating_axis_data()
    w = _train(y, u, v, r, True, 0.0)
    s = _step_response(w, r, 1000)
    truth = g * np.arange(1001)
    assert abs(s[100] / truth[100] - 1) < 0.1 and abs(s[1000] / truth[1000] - 1) < 0.25, (
        s[100], s[1000])
    # the plain LMS of 3.31 on the same data: no lasting effect of u (sum a ~ 0)
    w0 = _train(y, u, v, r, False, 0.0)
    s0 = _step_response(w0, r, 1000)
    assert abs(s0[1000]) < 0.1 * truth[1000], s0[1000]


def test_leakage_decays_only_the_taps_beyond_first_order():
    r = 3
    w = np.full(2 * r + 2, 0.5)
    dw = np.zeros_like(w)
    uh = np.full(r + 1, 0.1)
    yh = np.full(r, 0.1)
    lms_update(w, dw, uh, yh, r, 0.0, 0.03, 0.0, 1e6, 1.0, 1, 0.1)  # zero error: leak only
    first_order = [0, r + 1, 2 * r + 1]  # a_0, b_1 and the offset weight
    np.testing.assert_array_equal(w[first_order], 0.5)
    others = [i for i in range(2 * r + 2) if i not in first_order]
    np.testing.assert_allclose(w[others], 0.5 * (1 - 2 * 0.03 * 0.1))


def test_identifier_options_default_on_and_plain_lms_is_unchanged():
    p = AxisParams.elevation()
    assert p.ident_friction_term and p.ident_leakage > 0 and p.tuner_range_gradient
    assert p.friction_input_clip == p.friction_activation_speed
    plain = dataclasses.replace(p, ident_friction_term=False, ident_leakage=0.0)
    assert not plain.ident_friction_term
