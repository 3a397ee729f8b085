"""Tests of the composed axis controller: API, gating, health guards, state handling."""

import dataclasses
import pickle
import sys
import types

import numpy as np
import pytest

import controller
from controller import AxisParams, MultiAxisController, TwoAxisController
from controller.layout import FLAG_IDENT, FLAG_MEASUREMENT, FLAG_TUNER, G_FLAGS, G_KP


def _meas(naxes, cmd=0.0, fb=0.0, rel=0.0, acc=9.81, hull=0.0):
    m = np.zeros((naxes, 5))
    m[:] = (cmd, fb, rel, acc, hull)
    return m


def _one(p=None, dt=1e-3, seed=0):
    return MultiAxisController({"elevation": p or AxisParams.elevation()}, dt=dt, seed=seed)


def _sig(c, name, axis=0):
    return c.signals[axis][c.signal_names[c.axis_names[axis]].index(name)]


def test_api_shapes_names_and_defaults():
    c = TwoAxisController()
    assert c.axis_names == ("elevation", "traverse")
    assert controller.INPUT_NAMES == ("command", "feedback", "rel_rate", "accel", "hull_rate")
    for a in c.axis_names:
        names = c.signal_names[a]
        for required in ("u", "u_pid", "u_unbalance", "u_friction", "u_ff", "error", "kp", "ki",
                         "kd", "gain_scale", "tuner_sum", "tuner_training", "ident_y",
                         "ident_error", "ident_sum", "ident_training", "ident_ready",
                         "emulator_y", "u_emulator", "friction_estimate", "friction_training",
                         "health_flags", "supervisor_interventions", "arx_a0", "arx_a10",
                         "arx_b1", "arx_b10"):
            assert required in names
        assert len(names) == len(set(names))
    u = c.step(_meas(2, fb=0.01, rel=0.01))
    assert u.shape == (2,) and np.all(np.isfinite(u))
    assert [s.shape for s in c.signals] == [(len(c.signal_names[a]),) for a in c.axis_names]
    el, tr = AxisParams.elevation(), AxisParams.traverse()
    assert (el.tuner_kp_max, tr.tuner_kp_max, el.friction_gain, tr.friction_gain) == (5, 10,
                                                                                      0.4, 0.6)
    assert (el.tuner_eta, el.tuner_alpha, el.tuner_inputs, el.tuner_hidden) == (0.025, 0.4, 10, 20)
    assert (el.ident_order, el.ident_eta, el.ident_alpha, el.ident_lambda) == (10, 0.03, 0.4, 0.99)
    assert (el.friction_inputs, el.friction_hidden, el.friction_eta) == (15, 3, 0.003)
    assert not el.supervisor_enabled and not el.ff_enabled
    for f in dataclasses.fields(AxisParams):
        assert f.metadata.get("unit") and f.metadata.get("doc"), f.name


def test_tuner_starts_at_zero_gains_from_small_weights():
    c = _one()
    c.step(_meas(1))
    # weights +-0.001 -> outputs ~1e-3 -> gains at (or within 1e-2 of) the lower limits
    assert 0 <= _sig(c, "kp") < 0.02 and 0 <= _sig(c, "ki") < 0.01


def test_unbalance_compensation_converts_torque_to_command_units():
    p = AxisParams.elevation(tuner_enabled=False, pid_kp=0, pid_ki=0, friction_enabled=False,
                             ident_enabled=False)
    c = _one(p)
    u = c.step(_meas(1, acc=9.81))
    expected = 2200 * 0.12 * 9.81 / 10000  # +m l a / torque_max cancels -m l a of the plant
    assert _sig(c, "u_unbalance") == pytest.approx(expected)
    assert u[0] == pytest.approx(expected)


def test_feed_forward_is_off_by_default_and_opposes_hull_rate():
    p = AxisParams.elevation(tuner_enabled=False, pid_kp=0, pid_ki=0, friction_enabled=False,
                             unbalance_enabled=False)
    c = _one(p)
    c.step(_meas(1, hull=0.02))
    assert _sig(c, "u_ff") == 0.0
    c.set_option("elevation", "ff_enabled", True)
    u = c.step(_meas(1, hull=0.02))
    assert _sig(c, "u_ff") == pytest.approx(-0.02) and u[0] == pytest.approx(-0.02)


def test_clamped_pid_has_no_windup():
    p = AxisParams.elevation(tuner_enabled=False, pid_kp=1.0, pid_ki=0.1, friction_enabled=False)
    c = _one(p)
    for _ in range(2000):  # long positive error: saturates
        u = c.step(_meas(1, cmd=1.0, acc=9.81))
        assert u[0] <= 1.0
    assert u[0] == pytest.approx(1.0)
    u = c.step(_meas(1, cmd=-0.01, acc=9.81))  # the error reverses: leaves the limit at once
    assert u[0] < 0.99
    # the PID's state respects the room the unbalance compensation leaves
    assert _sig(c, "u_pid") + _sig(c, "u_unbalance") <= 1.0 + 1e-12


def test_tuner_gating_by_forgetting_sum_stops_and_restarts():
    c = _one()
    flags = []
    for fb in [0.04] * 200 + [0.0] * 400 + [0.04] * 200:  # error -0.04 rad/s, then none
        c.step(_meas(1, fb=fb))
        flags.append(_sig(c, "tuner_training"))
    flags = np.array(flags)
    assert flags[5:200].all()
    assert not flags[500:600].any()  # sum decayed below 0.015 rad/s
    assert flags[610:].all()
    # the sum follows eq 3.25 with lambda = 0.95
    assert _sig(c, "tuner_sum") == pytest.approx(
        sum(-0.04 * 0.95 ** i for i in range(200)), rel=1e-9)


def test_tuner_train_false_freezes_weights():
    c = _one()
    for _ in range(50):
        c.step(_meas(1, fb=0.04))
    c.set_option("elevation", "tuner_train", False)
    w = c.state["elevation"]["t_w1"].copy()
    for _ in range(50):
        c.step(_meas(1, fb=0.04))
    np.testing.assert_array_equal(c.state["elevation"]["t_w1"], w)
    assert _sig(c, "tuner_training") == 0.0


def _ready_params(**kw):
    return AxisParams.elevation(ident_ready_min_train_s=0.05, ident_ready_threshold=10.0, **kw)


def test_identifier_trains_only_above_activation_speed_and_emulator_waits_for_ready():
    c = _one(_ready_params())
    rng = np.random.default_rng(0)
    for _ in range(300):  # slow: below 1 deg/s
        c.step(_meas(1, fb=0.005 * rng.standard_normal(), rel=0.01))
        assert _sig(c, "ident_training") == 0.0
        assert _sig(c, "ident_ready") == 0.0
        assert _sig(c, "u_emulator") == 0.0 and _sig(c, "emulator_error") == 0.0
        assert _sig(c, "friction_training") == 0.0  # no emulator, no friction training
    trained = []
    for _ in range(300):  # fast: above 1 deg/s
        c.step(_meas(1, fb=0.005 * rng.standard_normal(), rel=0.05))
        trained.append(_sig(c, "ident_training"))
    assert all(trained)
    assert _sig(c, "ident_ready") == 1.0  # 0.05 s of training, sum below the threshold
    assert _sig(c, "emulator_error") != 0.0


def test_friction_network_trains_only_below_activation_speed():
    c = _one(_ready_params())
    rng = np.random.default_rng(1)
    for _ in range(200):
        c.step(_meas(1, fb=0.005 * rng.standard_normal(), rel=0.05))
    assert _sig(c, "ident_ready") == 1.0
    assert _sig(c, "friction_training") == 0.0  # fast: no friction training
    slow = []
    w = c.state["elevation"]["f_w1"].copy()
    for _ in range(100):
        c.step(_meas(1, fb=0.005 * rng.standard_normal(), rel=0.005))
        slow.append(_sig(c, "friction_training"))
        assert _sig(c, "ident_training") == 0.0
    assert all(slow)
    assert not np.array_equal(c.state["elevation"]["f_w1"], w)
    c.set_option(0, "friction_train", False)
    c.step(_meas(1, rel=0.005))
    assert _sig(c, "friction_training") == 0.0


def _random_run(c, n=400, seed=5):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        m = np.zeros((len(c.axis_names), 5))
        m[:, 0] = 0.01 * rng.standard_normal(m.shape[0])
        m[:, 1] = 0.02 * rng.standard_normal(m.shape[0])
        m[:, 2] = 0.03 * rng.standard_normal(m.shape[0])
        m[:, 3] = 9.81 + rng.standard_normal(m.shape[0])
        m[:, 4] = 0.02 * rng.standard_normal(m.shape[0])
        u = c.step(m)
        out.append(np.concatenate([u] + [s.copy() for s in c.signals]))
    return np.array(out)


def test_determinism_same_seed_bit_identical_different_seed_differs():
    a = _random_run(TwoAxisController(seed=3))
    b = _random_run(TwoAxisController(seed=3))
    c = _random_run(TwoAxisController(seed=4))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_snapshot_restore_and_reset():
    c = TwoAxisController(seed=1)
    _random_run(c, 200)
    snap = pickle.loads(pickle.dumps(c.snapshot()))
    first = _random_run(c, 200, seed=9)
    c.restore(snap)
    again = _random_run(c, 200, seed=9)
    assert np.array_equal(first, again)
    c.reset()
    fresh = TwoAxisController(seed=1)
    assert np.array_equal(_random_run(c, 100), _random_run(fresh, 100))
    other = MultiAxisController({"x": AxisParams.elevation(ident_order=3)}, dt=1e-3)
    with pytest.raises(ValueError, match="different"):
        other.restore(snap)


def test_nan_measurement_gives_finite_command_and_flag():
    c = TwoAxisController()
    _random_run(c, 50)
    m = _meas(2, fb=np.nan, rel=np.inf, acc=np.nan, hull=-np.inf)
    m[1, 0] = np.nan
    u = c.step(m)
    assert np.all(np.isfinite(u))
    for i in range(2):
        assert int(c.signals[i][G_FLAGS]) & FLAG_MEASUREMENT
        assert np.all(np.isfinite(c.signals[i]))
    _random_run(c, 50)  # keeps running
    assert np.all(np.isfinite(c.signals[0]))


def test_exploding_tuner_learning_rate_is_frozen_and_flagged():
    c = _one(AxisParams.elevation(tuner_eta=1e300))
    us = []
    for k in range(300):
        us.append(c.step(_meas(1, fb=0.04 * np.sin(k / 7.0), rel=0.04)))
    flags = int(_sig(c, "health_flags"))
    assert flags & FLAG_TUNER
    assert np.all(np.isfinite(us))
    st = c.state["elevation"]
    assert all(np.all(np.isfinite(st[n])) and np.abs(st[n]).max() <= 1e6
               for n in ("t_w1", "t_b1", "t_w2", "t_b2"))
    p = AxisParams.elevation()
    assert 0 <= _sig(c, "kp") <= p.tuner_kp_max and 0 <= _sig(c, "ki") <= p.tuner_ki_max


def test_exploding_identifier_momentum_is_frozen_and_flagged():
    c = _one(AxisParams.elevation(ident_alpha=3.0))
    rng = np.random.default_rng(2)
    for _ in range(2000):
        u = c.step(_meas(1, fb=0.02 * rng.standard_normal(), rel=0.05))
        assert np.isfinite(u[0])
    assert int(_sig(c, "health_flags")) & FLAG_IDENT
    assert np.all(np.isfinite(c.state["elevation"]["i_w"]))


def test_set_option_validates_names_and_axes():
    c = TwoAxisController()
    with pytest.raises(KeyError, match="unknown option"):
        c.set_option("elevation", "no_such_option", 1)
    with pytest.raises(KeyError, match="unknown axis"):
        c.set_option("azimuth", "tuner_train", False)
    c.set_option("traverse", "tuner_enabled", False)
    c.step(_meas(2))
    assert c.signals[1][G_KP] == AxisParams.traverse().pid_kp


def test_gain_scale_multiplies_the_gains():
    p = AxisParams.elevation(tuner_enabled=False, pid_kp=2.0, pid_ki=0.0, friction_enabled=False,
                             unbalance_enabled=False)
    c = _one(p)
    c.gain_scale[0] = 0.25
    u = c.step(_meas(1, cmd=0.1))
    assert u[0] == pytest.approx(0.25 * 2.0 * 0.1)


def test_supervisor_hook_called_at_its_rate(monkeypatch):
    calls = []

    class FakeSupervisor:
        def __init__(self, params, dt):
            self.params, self.dt = params, dt

        def check(self, kp, ki, kd, arx_a, arx_b, ready):
            calls.append((kp, ki, kd, arx_a.shape, arx_b.shape, ready))
            return 0.5 if len(calls) % 2 else 1.0

    fake = types.ModuleType("controller.supervisor")
    fake.GainSupervisor = FakeSupervisor
    monkeypatch.setitem(sys.modules, "controller.supervisor", fake)
    p = AxisParams.elevation(supervisor_enabled=True, supervisor_rate_hz=100.0)
    c = MultiAxisController({"elevation": p, "traverse": AxisParams.traverse()}, dt=1e-3)
    for _ in range(25):
        c.step(_meas(2, fb=0.01))
    assert len(calls) == 3  # steps 1, 11, 21 of the elevation axis only
    assert calls[0][3:5] == ((11,), (10,)) and isinstance(calls[0][5], bool)
    assert c.gain_scale[0] == 0.5 and c.gain_scale[1] == 1.0
    assert _sig(c, "supervisor_interventions") == 2
    assert _sig(c, "gain_scale") == 1.0 or _sig(c, "gain_scale") == 0.5
    c.set_option("elevation", "supervisor_enabled", False)
    assert c.gain_scale[0] == 1.0
    c.step(_meas(2))
    assert len(calls) == 3


_LEAK_CHECK = """
import numpy as np
from numba.core.runtime import rtsys
import controller
p = dict(ident_ready_min_train_s=0.0, ident_ready_threshold=1e9)
c = controller.TwoAxisController(elevation=controller.AxisParams.elevation(**p),
                                 traverse=controller.AxisParams.traverse(**p))
rng = np.random.default_rng(0)
m = np.zeros((2, 5))
def run(n):
    for k in range(n):
        m[:] = rng.normal(0, 0.02, (2, 5))
        m[:, 2] = 0.05 if (k // 5) % 2 else 0.005  # both speed regions: every block trains
        m[:, 3] = 9.81
        c.step(m)
run(100)
s0 = rtsys.get_allocation_stats()
run(3000)
s1 = rtsys.get_allocation_stats()
assert c.signal("elevation", "ident_ready") == 1.0
print((s1.mi_alloc - s0.mi_alloc) - (s1.mi_free - s0.mi_free), s1.mi_alloc - s0.mi_alloc)
"""


def test_steps_leave_no_runtime_references_behind():
    """The blocks run without numba's reference counting (layout.BLOCK_JIT): whatever the
    step hands to the counted numerics must come back balanced, or the state buffer leaks."""
    import os
    import subprocess

    env = dict(os.environ, NUMBA_NRT_STATS="1")
    out = subprocess.run([sys.executable, "-c", _LEAK_CHECK], env=env, capture_output=True,
                         text=True, timeout=600, check=True).stdout.split()
    net, created = int(out[0]), int(out[1])
    assert created > 0 and net == 0
