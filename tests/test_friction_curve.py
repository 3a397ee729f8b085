"""The "rls" friction curve (``friction_estimator = "rls"``, docs/controller.md, reading 18) in
closed loop on a known plant.

The axis written here is elevation-like (J 3400 kg m^2, 10 kN m, viscous 200 N m s, explicit
Euler at 1 kHz) with a Stribeck law that sticks: Coulomb 1000 N m in the positive direction and
700 N m in the negative one (asymmetry), breakaway 1.5 x that, Stribeck velocity 0.5 deg/s;
fixed gains, stab mode, a two-tone hull rate and gyro noise. The curve fitted through the
identified model must match the law's sliding levels on each side, learn whether or not it is
applied, and its compensation must take part of the friction's error out, sooner than the
thesis' network.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import AxisParams, MultiAxisController
from controller.friction_curve import friction_advance
from controller.params import DEG

DT = 1e-3
J, TMAX, BV = 3400.0, 1e4, 200.0
FC = {1: 1000.0, -1: 700.0}  # Coulomb level per direction, N m
STATIC, VS = 1.5, 0.5 * DEG


def friction_nm(v: float) -> float:
    """The law's friction magnitude while sliding at ``v`` (N m)."""
    fc = FC[1 if v > 0 else -1]
    return fc * (1.0 + (STATIC - 1.0) * np.exp(-(v / VS) ** 2))


class Axis:
    """Rate axis with the Stribeck law and sticking (explicit Euler)."""

    def __init__(self):
        self.w = 0.0

    def step(self, u, h, h_next):
        rel = self.w - h
        if rel == 0.0:
            need = J * (h_next - h) / DT - TMAX * u
            if abs(need) <= STATIC * FC[1 if need > 0 else -1]:
                self.w = h_next
                return
            tf = STATIC * FC[1 if need > 0 else -1] * np.sign(need)
        else:
            tf = -friction_nm(rel) * np.sign(rel) - BV * rel
        w_new = self.w + DT / J * (TMAX * u + tf)
        if rel != 0.0 and np.sign(w_new - h_next) != np.sign(rel):
            w_new = h_next
        self.w = w_new


def hull(t):
    return 0.06 * np.sin(2 * np.pi * 0.3 * t) + 0.01 * np.sin(2 * np.pi * 1.7 * t)


def run(seconds=40.0, applied=True, estimator="rls", switch_on_s=None):
    """The controller after ``seconds``, its signal names, the rate errors of the last 10 s and
    the compensation; ``switch_on_s``: the compensation switched on then."""
    p = AxisParams.elevation(tuner_enabled=False, pid_kp=3.8, pid_ki=0.5,
                             unbalance_enabled=False, ident_algorithm="rls",
                             friction_enabled=applied, friction_estimator=estimator)
    c = MultiAxisController({"elevation": p}, dt=DT, seed=0)
    names = c.signal_names["elevation"]
    ax = Axis()
    rng = np.random.default_rng(0)
    meas = np.zeros((1, 5))
    n = int(round(seconds / DT))
    errs, u_fric = [], []
    for k in range(n):
        t = k * DT
        if switch_on_s is not None and k == int(round(switch_on_s / DT)):
            c.set_option("elevation", "friction_enabled", True)
        h = hull(t)
        meas[0] = (0.0, ax.w + 1e-4 * rng.standard_normal(), ax.w - h, 0.0, h)
        u = c.step(meas)
        u_fric.append(c.signals[0][names.index("u_friction")])
        if k >= n - 10000:
            errs.append(-ax.w)
        ax.step(u[0], h, hull(t + DT))
    assert c.signals[0][names.index("health_flags")] == 0
    return c, names, np.array(errs), np.array(u_fric)


def steady_curve(c, v):
    """The fitted curve while sliding steadily at ``v`` (the pre-sliding states at sign(v)),
    from the basis of :func:`controller.friction_curve.friction_basis`, in N m."""
    p = c.params["elevation"]
    w = c.state["elevation"]["f_rw"]
    h = np.tanh(v / p.friction_rls_step_speed)
    z = np.sign(v)
    x = v / p.friction_speed_scale
    g1, g2 = np.exp(-4.0 * x * x), np.exp(-x * x / 2.25)

    def sides(f):
        return [max(f, 0.0), min(f, 0.0)]

    phi = sides(h) + sides(z) + sides(z) + sides(h * g1) + sides(h * g2)
    return float(np.dot(w, phi)) * TMAX


#: sliding above the Stribeck hump, both directions (deg/s)
RATES = np.r_[-3.0, -2.0, -1.4, 1.4, 2.0, 3.0] * DEG


def test_curve_matches_the_sliding_levels_of_each_side():
    """Measured: within 2 % on both sides. The hump below 1 deg/s is fitted only in part here
    (at 0.3 deg/s 1063 N m against the law's 1349): while the axis sticks, the friction is the
    holding torque, not the law's (docs/controller.md, reading 18)."""
    c, _, _, _ = run()
    for v in RATES:
        got, want = -steady_curve(c, v) * np.sign(v), friction_nm(v)
        assert abs(got - want) < 0.05 * want, (v / DEG, got, want)
    pos, neg = -steady_curve(c, 2.0 * DEG), steady_curve(c, -2.0 * DEG)
    assert abs(pos / neg - FC[1] / FC[-1]) < 0.05, (pos, neg)  # the asymmetry


def test_curve_switched_off_applies_nothing_and_still_learns():
    """Off, the curve learns from the identifier's one-step error but applies nothing. Its fit
    is then biased in this soft loop, which sticks much of the time uncompensated (measured:
    the sliding levels at 29 and 42 % of the law's after 40 s, docs/controller.md, reading
    18): it learns, it has
    not converged."""
    c, _, _, u_fric = run(applied=False)
    assert np.all(u_fric == 0.0)
    for v in RATES:
        got = -steady_curve(c, v) * np.sign(v)
        assert 0.2 * friction_nm(v) < got < 1.05 * friction_nm(v), (v / DEG, got)


def test_compensation_takes_the_friction_error_out():
    _, _, with_curve, _ = run()
    _, _, without, _ = run(applied=False)
    _, _, network, _ = run(estimator="network")
    rms = {k: float(np.sqrt(np.mean(e * e)))
           for k, e in (("curve", with_curve), ("off", without), ("network", network))}
    assert rms["curve"] < 0.8 * rms["off"], rms  # measured: 0.63
    assert rms["curve"] < rms["network"], rms  # in 40 s the thesis' network has not learnt it


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-0.5, 0.5, allow_nan=False), min_size=1, max_size=200))
def test_presliding_states_stay_in_range_and_switch_over_their_travel(rates):
    p = AxisParams.elevation(friction_estimator="rls")
    c = MultiAxisController({"elevation": p}, dt=DT, seed=0)
    buf, off, prow = c._buf, c._offsets[0], c._params[0]
    z = c.state["elevation"]["f_rz"]
    for v in rates:
        friction_advance(buf, off, prow, v)
        assert np.all(np.abs(z) <= 1.0)
    # 6 x its travel in the negative direction: each state is at -1 within 1 % (2 exp(-6))
    v = -0.01
    for _ in range(int(np.ceil(6 * 10 * p.friction_rls_presliding_rad / (abs(v) * DT)))):
        friction_advance(buf, off, prow, v)
    assert np.all(z < -0.99)
