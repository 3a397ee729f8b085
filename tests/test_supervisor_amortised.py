"""GainSupervisor in slices (start/work): same decisions as the synchronous check; the controller
hook applies them within a bounded number of steps. (The compiled path against the numpy
reference: tests/test_controller_supervisor_reference.py.)"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from controller import AxisParams, MultiAxisController
from controller.identifier import random_arx_model
from controller.supervisor import GainSupervisor

DT = 1e-3
Y_SCALE = 0.05


def params(**kw):
    """Elevation parameters: gain margin 6 dB, phase margin 45 deg, y scale 0.05 rad/s."""
    return AxisParams.elevation(**kw)


def loop_sequence(seed, n=150):
    """Random loops, many unstable, with the cases that take the other branches mixed in:
    repeated inputs (cached answer), no model, zero gains, wrong-sign and unstable models, and
    models whose loop no factor stabilises."""
    rng = np.random.default_rng(seed)
    seq = []
    for k in range(n):
        a, b = random_arx_model(rng)
        kp = rng.uniform(0, 5) * rng.choice([1, 20, 200, 2000])
        ki = rng.uniform(0, 1) * rng.choice([0.0, 0.1, 1, 10])
        kd = rng.uniform(0, 1) * rng.choice([0, 1, 50])
        kind = k % 10
        if kind == 3:
            a = -a  # wrong-sign DC gain: model unusable
        elif kind == 5:
            b = np.zeros_like(b)
            b[0] = -1.01  # open-loop unstable model
        elif kind == 1:
            a, b = -a, np.zeros_like(b)  # pole at 1.0005, negative gain: no factor
            b[0] = -1.0005  # stabilises the loop (infeasible, the HF gain is held)
        elif kind == 7 and seq:
            seq.append(seq[-1])  # frozen tuner and identifier: the same inputs again
            continue
        seq.append((kp, ki, kd, a, b, kind != 9 or k % 20 != 9))
    seq.insert(5, (0.0, 0.0, 0.0, seq[0][3], seq[0][4], True))
    return seq


def run_amortised(sup, args):
    sup.start(*args)
    slices = 0
    while True:
        slices += 1
        s = sup.work()
        if s is not None:
            return s, slices
        assert sup.in_progress


@pytest.mark.parametrize("k", [1, 3, 4, 16])
def test_slices_give_the_same_factors_as_check(k):
    ref = GainSupervisor(params(), DT)
    sliced = GainSupervisor(params(), DT, factors_per_slice=k)
    bound = 3 + math.ceil(len(ref.ladder) / k) + 2 * math.ceil(8 / k)
    kinds = {"intervened": 0, "infeasible": 0, "invalid": 0, "bisected": 0}
    for args in loop_sequence(21):
        s_ref = ref.check(*args)
        s, slices = run_amortised(sliced, args)
        assert s == s_ref, args[:3]
        assert slices <= bound
        assert not sliced.in_progress
        assert (sliced.feasible, sliced.model_valid) == (ref.feasible, ref.model_valid)
        assert sliced.last == ref.last
        assert sliced.interventions == ref.interventions
        kinds["intervened"] += s < 1
        kinds["infeasible"] += not ref.feasible and ref.model_valid
        kinds["invalid"] += not ref.model_valid
        kinds["bisected"] += s not in ref.ladder.tolist()
    assert kinds["intervened"] >= 30 and kinds["bisected"] >= 15
    assert kinds["invalid"] >= 20 and kinds["infeasible"] >= 1


def test_work_needs_a_started_check_and_cancel_drops_it():
    sup = GainSupervisor(params(), DT, factors_per_slice=2)
    with pytest.raises(RuntimeError, match="no check in progress"):
        sup.work()
    a, b = random_arx_model(np.random.default_rng(0))
    sup.start(50000.0, 2.0, 40.0, a, b, True)
    assert sup.work() is None and sup.in_progress
    with pytest.raises(RuntimeError, match="in progress"):
        sup.evaluate(1.0, 0.0, 0.0, a, b, [1.0])
    sup.cancel()
    assert not sup.in_progress and sup.interventions == 0
    # the check restarted from scratch gives the synchronous answer
    s, _ = run_amortised(sup, (50000.0, 2.0, 40.0, a, b, True))
    assert s == GainSupervisor(params(), DT).check(50000.0, 2.0, 40.0, a, b, True) < 1.0
    with pytest.raises(ValueError, match="factors_per_slice"):
        GainSupervisor(params(), DT, factors_per_slice=0)


# ------------------------------------------------------------------------- controller hook
RATE_HZ = 50.0
PERIOD = int(round(1.0 / (RATE_HZ * DT)))


def hooked_controller(kp=50000.0, rate_hz=RATE_HZ):
    """One elevation axis with fixed gains far past the stability limit of a preset, frozen
    identified model (ready from the first step), supervisor at 50 Hz."""
    p = AxisParams.elevation(
        supervisor_enabled=True, supervisor_rate_hz=rate_hz, tuner_enabled=False, pid_kp=kp,
        pid_ki=2.0, pid_kd=40.0, ident_train=False, ident_ready_threshold=1e9,
        ident_ready_min_train_s=0.0, friction_enabled=False)
    c = MultiAxisController({"elevation": p}, dt=DT)
    a, b = random_arx_model(np.random.default_rng(8), order=p.ident_order)
    w = c.state["elevation"]["i_w"]
    r = p.ident_order
    w[: r + 1] = a
    w[r + 1: 2 * r + 1] = b
    return c, p, a, b


def _meas(fb=0.0):
    m = np.zeros((1, 5))
    m[0] = (0.0, fb, 0.0, 9.81, 0.0)
    return m


def _sig(c, name):
    return c.signals[0][c.signal_names["elevation"].index(name)]


def test_hook_writes_the_checked_factor_within_the_bound():
    c, p, a, b = hooked_controller()
    expected = GainSupervisor(p, DT).check(p.pid_kp, p.pid_ki, p.pid_kd, a, b, True)
    assert expected < 0.1
    bound = 3 + math.ceil(11 / 4) + 2 * math.ceil(8 / 4)  # slices of one intervention
    written = None
    for k in range(1, PERIOD + 1):
        c.step(_meas())
        if c.gain_scale[0] != 1.0 and written is None:
            written = k
            assert c.gain_scale[0] == expected
            assert _sig(c, "supervisor_interventions") == 1
    sup = c._supervisors[0]
    assert written is not None and 2 <= written <= bound
    assert written == sup.last_slices  # one slice per step, the first in the start step
    # the next period: the same inputs, the cached answer, applied in its start step
    c.step(_meas())
    assert c.gain_scale[0] == expected and _sig(c, "supervisor_interventions") == 2
    assert not sup.in_progress


def test_hook_finishes_a_check_longer_than_its_period():
    c, p, a, b = hooked_controller(rate_hz=500.0)  # a period of 2 steps
    expected = GainSupervisor(p, DT).check(p.pid_kp, p.pid_ki, p.pid_kd, a, b, True)
    c.step(_meas())
    c.step(_meas())
    assert c.gain_scale[0] == 1.0 and c._supervisors[0].in_progress
    c.step(_meas())  # next period: the running check is completed first, then restarted
    assert c.gain_scale[0] == expected < 1.0
    assert _sig(c, "supervisor_interventions") == 2  # the restarted one: cached answer


def test_snapshot_mid_check_restores_and_continues_identically():
    c, p, _, _ = hooked_controller()
    c.step(_meas(0.01))
    assert c._supervisors[0].in_progress
    snap = pickle.loads(pickle.dumps(c.snapshot()))

    def trace(ctrl, n=3 * PERIOD):
        out = []
        for k in range(n):
            u = ctrl.step(_meas(0.01 * math.sin(0.05 * k)))
            out.append((float(ctrl.gain_scale[0]), float(u[0]),
                        float(_sig(ctrl, "supervisor_interventions"))))
        return out

    first = trace(c)
    assert min(g for g, _, _ in first) < 1.0
    c.restore(snap)
    assert trace(c) == first
    # a restore into a fresh controller behaves the same
    other, _, _, _ = hooked_controller()
    other.restore(snap)
    assert trace(other) == first
    # reset drops a running check
    c.restore(snap)
    assert c._supervisors[0].in_progress
    c.reset()
    assert not c._supervisors[0].in_progress and c.gain_scale[0] == 1.0
