"""The "rls" friction curve (``friction_estimator = "rls"``, docs/controller.md, reading 18) in
closed loop on a known plant.

The axis written here is elevation-like (J 3400 kg m^2, 10 kN m, viscous 200 N m s, explicit
Euler at 1 kHz) with a Stribeck law that sticks: Coulomb 1000 N m in the positive direction and
700 N m in the negative one (asymmetry), breakaway 1.5 x that, Stribeck velocity 0.5 deg/s;
fixed gains, stab mode, a two-tone hull rate and gyro noise; the RLS identifier with the
matrix' ridge towards a first-order model (``ident_rls_p0_high = 1``). The curve fitted through the
identified model must match the law's sliding levels on each side, learn whether or not it is
applied, and its compensation must take most of the friction's error out, sooner than the
thesis' network.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import AxisParams, MultiAxisController
from controller.friction_curve import friction_advance
from controller.friction_curve import steady_curve as curve_at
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
                             ident_rls_p0_high=1.0, friction_enabled=applied,
                             friction_estimator=estimator)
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
    """The fitted curve while sliding steadily at ``v``, in N m."""
    p = c.params["elevation"]
    return float(curve_at(p, c.state["elevation"]["f_rw"], [v])[0]) * TMAX


#: sliding above the Stribeck hump, both directions (deg/s)
RATES = np.r_[-3.0, -2.0, -1.4, 1.4, 2.0, 3.0] * DEG


def test_curve_matches_the_sliding_levels_of_each_side():
    """Measured: within 3 % on both sides. The hump below 1 deg/s is fitted only in part here
    (at 0.3 deg/s 1155 N m against the law's 1349): while the axis sticks, the friction is the
    holding torque, not the law's (docs/controller.md, reading 18)."""
    c, _, _, _ = run()
    for v in RATES:
        got, want = -steady_curve(c, v) * np.sign(v), friction_nm(v)
        assert abs(got - want) < 0.05 * want, (v / DEG, got, want)
    pos, neg = -steady_curve(c, 2.0 * DEG), steady_curve(c, -2.0 * DEG)
    assert abs(pos / neg - FC[1] / FC[-1]) < 0.05, (pos, neg)  # the asymmetry


def test_curve_learns_while_not_applied():
    """The identifier's one-step error holds the friction whether or not it is compensated:
    switched off, the curve applies nothing and learns the same levels (measured: within 3 %)."""
    c, _, _, u_fric = run(applied=False)
    assert np.all(u_fric == 0.0)
    for v in RATES:
        got, want = -steady_curve(c, v) * np.sign(v), friction_nm(v)
        assert abs(got - want) < 0.05 * want, (v / DEG, got, want)


def test_compensation_takes_the_friction_error_out():
    _, _, with_curve, _ = run()
    _, _, without, _ = run(applied=False)
    _, _, network, _ = run(estimator="network")
    rms = {k: float(np.sqrt(np.mean(e * e)))
           for k, e in (("curve", with_curve), ("off", without), ("network", network))}
    assert rms["curve"] < 0.5 * rms["off"], rms  # measured: 0.28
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


def _built_in_run(tmp_path, *extra):
    from pathlib import Path

    from cosim import config, scenario
    from cosim.recording import load_run

    example = Path(__file__).resolve().parent.parent / "examples" / "elevation_apg_friction.toml"
    sets = ['controller.elevation.ident.algorithm="rls"',
            'controller.elevation.friction.estimator="rls"', "recording.csv=false",
            "recording.mat=false", *extra]
    out = scenario.run(config.load(example, sets, stop_time=20.0), tmp_path, progress=False)
    assert out.exit_code == 0
    return load_run(tmp_path)


def _plant_level(run) -> float:
    """The built-in plant's friction while sliding above 2 deg/s, in input units."""
    rel, ft = run.signals["plant.rel_rate_el"], run.signals["plant.friction_torque_el"]
    return np.mean(np.abs(ft[np.abs(rel) > 2.0 * DEG])) / 10000.0  # the plant's torque_max_nm


def test_built_in_plant_run_draws_the_curve_at_the_plants_level(tmp_path):
    """20 s on the built-in plant (the thesis' example: APG 10 km/h, Coulomb 10 %, the tuner),
    the RLS identifier with the matrix' ridge towards a first-order model: the recording has
    the curve's weights, the figure is drawn, and the curve's sliding level is the plant's
    (measured: 0.102 against 0.101 from 15 s on)."""
    run = _built_in_run(tmp_path, "controller.elevation.ident.rls_p0_high=1.0")
    assert (tmp_path / "plots" / "elevation_friction_curve.png").stat().st_size > 10000
    w = [run.signals[f"elevation.friction_w{j}"][-1] for j in range(10)]
    p = AxisParams.elevation(friction_estimator="rls")
    level = curve_at(p, w, [2.0 * DEG, -2.0 * DEG])
    plant = _plant_level(run)
    assert np.all(np.abs(np.abs(level) - plant) < 0.05 * plant), (level, plant)
    assert level[0] * level[1] < 0  # it opposes the motion on both sides


def test_a_restart_forgets_how_sure_the_curve_is_and_keeps_what_it_learned():
    c, _, _, _ = run(seconds=10.0)
    st, p = c.state["elevation"], c.params["elevation"]
    nb = st["f_rw"].size
    w, rp = st["f_rw"].copy(), st["f_rp"].reshape(nb, nb)
    start = p.friction_rls_p0 * np.eye(nb)
    assert not np.allclose(rp, start)  # learning had shrunk it
    c.restart_friction_curve("elevation")
    assert np.array_equal(st["f_rw"], w) and np.array_equal(rp, start)
    net = MultiAxisController({"elevation": AxisParams.elevation()}, dt=DT, seed=0)
    with pytest.raises(ValueError, match="only the 'rls' curve"):
        net.restart_friction_curve("elevation")


def test_a_restart_event_makes_the_curve_learn_faster_in_a_run(tmp_path):
    """The restart as a config event on the built-in plant: fired at its time, and the curve,
    sure of itself by 15 s, moves more in the second after it than in the second before
    (measured: 11 x; without the event 0.5 x); by 20 s it is at the plant's sliding level
    again (measured: within 0.6 %)."""
    run = _built_in_run(tmp_path, "controller.elevation.ident.rls_p0_high=1.0",
                        "recording.plots=false", 'events=[{time_s = 15.0, controller = '
                        '"elevation.friction_restart", value = true}]')
    (ev,) = [e for e in run.summary["events"] if e["target"] == "elevation.friction_restart"]
    assert ev["time_s"] == 15.0
    t = run.time
    w = np.stack([run.signals[f"elevation.friction_w{j}"] for j in range(10)], axis=1)

    def moved(t0):
        i0, i1 = np.searchsorted(t, [t0, t0 + 1.0])
        return float(np.abs(np.diff(w[i0:i1], axis=0)).sum())

    assert moved(15.0) > 3.0 * moved(14.0), (moved(14.0), moved(15.0))
    level = curve_at(AxisParams.elevation(friction_estimator="rls"), w[-1], [2.0 * DEG])
    plant = _plant_level(run)
    assert abs(abs(level[0]) - plant) < 0.05 * plant, (level, plant)


def test_curve_does_not_learn_on_a_model_without_the_inputs_lasting_effect(tmp_path):
    """Without the ridge the RLS model here sums its numerator to about 0 (reading 6): the
    friction's level is not in its error, and the curve stays at nothing rather than drift
    (fitted anyway, it reached 3.5 x the plant's friction by 90 s)."""
    run = _built_in_run(tmp_path, "recording.plots=false")
    r = 10
    a = np.array([run.signals[f"elevation.arx_a{i}"][-1] for i in range(r + 1)])
    assert run.signals["elevation.ident_ready"][-1] == 1.0
    assert abs(a.sum()) < 0.5 * abs(a[0])  # the case the gate is for
    for j in range(10):
        assert np.all(run.signals[f"elevation.friction_w{j}"] == 0.0)
    assert np.all(run.signals["elevation.u_friction"] == 0.0)
