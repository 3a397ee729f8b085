"""GainSupervisor: its stability verdicts and margins against python-control."""

from __future__ import annotations

import math
from types import SimpleNamespace

import control
import numpy as np
import pytest

from controller import AxisParams
from controller.identifier import random_arx_model
from controller.supervisor import GainSupervisor
from cosim.analysis.linear import analyze_loop, arx_tf, pid_tf

DT = 1e-3
Y_SCALE = 0.05


def params(**kw):
    """Elevation parameters: gain margin 6 dB, phase margin 45 deg, y scale 0.05 rad/s."""
    return AxisParams.elevation(**kw)


def pc_stable(a, b, kp, ki, kd, scale):
    G = arx_tf(a, b, DT, delay=1, gain=Y_SCALE)
    C = pid_tf(kp, ki, kd, DT, scale=scale)
    poles = control.feedback(C * G, 1).poles()
    return float(np.max(np.abs(poles)))


def test_supervisor_never_passes_a_gain_set_python_control_finds_unstable():
    rng = np.random.default_rng(11)
    unstable_in, intervened, infeasible = 0, 0, 0
    for _ in range(100):
        sup = GainSupervisor(params(), DT)  # fresh: no memory of other models
        a, b = random_arx_model(rng)
        kp = rng.uniform(0, 5) * rng.choice([1, 20, 200])
        ki = rng.uniform(0, 1) * rng.choice([0.1, 1, 10])
        kd = rng.uniform(0, 1) * rng.choice([0, 1, 50])
        rho1 = pc_stable(a, b, kp, ki, kd, 1.0)
        unstable_in += rho1 >= 1
        s = sup.check(kp, ki, kd, a, b, True)
        assert 0 < s <= 1
        intervened += s < 1
        rho = pc_stable(a, b, kp, ki, kd, s)
        if sup.feasible:
            assert rho < 1, (kp, ki, kd, s, rho)
        else:
            # only when python-control agrees that no factor of the ladder stabilises the loop
            infeasible += 1
            assert all(pc_stable(a, b, kp, ki, kd, f) >= 1 for f in sup.ladder[::3])
    assert unstable_in >= 15 and intervened >= 15
    assert infeasible < 10


def test_supervisor_margins_match_python_control():
    rng = np.random.default_rng(5)
    sup = GainSupervisor(params(), DT, n_freq=400)
    checked = 0
    for _ in range(40):
        a, b = random_arx_model(rng)
        kp, ki, kd = rng.uniform(0, 200), rng.uniform(0.01, 3), rng.uniform(0, 20)
        r = sup.evaluate(kp, ki, kd, a, b, [1.0])[0]
        la = analyze_loop(a, b, kp, ki, kd, DT, y_scale=Y_SCALE)
        assert r["stable"] == la.stable
        if not la.stable:
            continue
        checked += 1
        m = la.margins
        if math.isfinite(m.gm_up_db):
            assert r["gm_db"] == pytest.approx(m.gm_up_db, abs=0.3)
        if math.isfinite(m.pm_min_deg):
            assert r["pm_deg"] == pytest.approx(m.pm_min_deg, abs=1.0)
        # python-control's own phase margin, where it reports the same crossover
        if np.isfinite(m.pm_deg) and abs(m.pm_deg - m.pm_min_deg) < 1e-3:
            assert r["pm_deg"] == pytest.approx(m.pm_deg, abs=1.0)
        if m.ms < 4.0:  # a coarse grid misses the peak of a sharp resonance; stability is exact
            assert r["ms"] == pytest.approx(m.ms, rel=0.05)
    assert checked >= 12


def test_scaled_gains_meet_the_configured_margins():
    rng = np.random.default_rng(2)
    sup = GainSupervisor(params(supervisor_phase_margin_deg=40.0), DT)
    a, b = random_arx_model(rng)
    kp, ki, kd = 2000.0, 2.0, 40.0
    while pc_stable(a, b, kp, ki, kd, 1.0) < 1:  # raise until the loop is unstable
        kp, ki, kd = 2 * kp, 2 * ki, 2 * kd
    s = sup.check(kp, ki, kd, a, b, True)
    assert s < 1 and sup.feasible and sup.interventions == 1
    # unchanged gains and model (frozen tuner and identifier): the same answer again
    assert sup.check(kp, ki, kd, a.copy(), b.copy(), True) == s and sup.interventions == 2
    la = analyze_loop(a, b, kp, ki, kd, DT, scale=s, y_scale=Y_SCALE)
    assert la.stable
    assert la.margins.gm_up_db >= 6.0 - 0.2
    assert la.margins.pm_min_deg >= 40.0 - 0.5
    # bisection: a factor 3 % higher no longer meets them
    r = sup.evaluate(kp, ki, kd, a, b, [s * 1.03])[0]
    assert not r["ok"]


def test_no_model_or_no_gains_means_no_intervention():
    sup = GainSupervisor(params(), DT)
    a, b = random_arx_model(np.random.default_rng(0))
    assert sup.check(1e6, 1e3, 1e3, a, b, False) == 1.0
    assert sup.check(0.0, 0.0, 0.0, a, b, True) == 1.0
    assert sup.interventions == 0
    # non-finite weights: no usable model, the gains pass (nothing decided yet), flagged
    assert sup.check(1.0, 0.1, 0.0, a * np.nan, b, True) == 1.0
    assert not sup.model_valid and not sup.feasible


def test_unusable_model_keeps_the_last_factor():
    rng = np.random.default_rng(8)
    sup = GainSupervisor(params(), DT)
    a, b = random_arx_model(rng)
    kp, ki, kd = 5000.0, 2.0, 50.0
    s = sup.check(kp, ki, kd, a, b, True)
    assert s < 1 and sup.model_valid
    # wrong-sign DC gain (what LMS on poorly excited closed-loop data can give): same gains,
    # same factor
    assert sup.check(kp, ki, kd, -a, b, True) == pytest.approx(s)
    assert not sup.model_valid
    # open-loop unstable model (pole at 1.01) while the tuner doubles its gains: the effective
    # gains stay where they were accepted
    b_bad = np.zeros_like(b)
    b_bad[0] = -1.01
    assert not sup.model_ok(a, b_bad)
    s2 = sup.check(2 * kp, 2 * ki, 2 * kd, a, b_bad, True)
    assert s2 == pytest.approx(s / 2)
    # lower gains than accepted pass
    assert sup.check(0.5 * s * kp, 0.5 * s * ki, 0.5 * s * kd, a, b_bad, True) == 1.0
    # a usable model again: decided afresh
    assert sup.check(1.0, 0.01, 0.0, a, b, True) == 1.0 and sup.model_valid


# ------------------------------------------------------------------------- settings
def test_settings_are_read_from_axis_params_without_defaults_of_their_own():
    p = AxisParams.elevation()
    sup = GainSupervisor(p, DT)
    assert (sup.gm_min_db, sup.pm_min_deg) == (p.supervisor_gain_margin_db,
                                              p.supervisor_phase_margin_deg) == (6.0, 45.0)
    assert (sup.max_ms, sup.min_scale, sup.model_pole_tol) == (math.inf, 1e-3, 1e-3)
    # an object without the fields is an error, not a second set of defaults
    with pytest.raises(AttributeError):
        GainSupervisor(SimpleNamespace(supervisor_gain_margin_db=6.0), DT)
    for name, bad in (("supervisor_min_scale", 0.0), ("supervisor_min_scale", 1.0),
                      ("supervisor_max_ms", 0.5), ("supervisor_model_pole_tol", -1e-3)):
        with pytest.raises(ValueError, match=name):
            AxisParams.elevation(**{name: bad})


def test_sensitivity_peak_limit_scales_back_a_loop_that_meets_the_margins():
    rng = np.random.default_rng(6)
    free = GainSupervisor(params(), DT)
    for _ in range(200):
        a, b = random_arx_model(rng)
        gains = (rng.uniform(0, 3000), rng.uniform(0, 2), rng.uniform(0, 20))
        r = free.evaluate(*gains, a, b, [1.0])[0]
        if r["ok"] and r["ms"] > 1.5:
            break
    else:
        pytest.fail("no loop that meets the margins with a sensitivity peak above 1.5")
    assert free.check(*gains, a, b, True) == 1.0
    limit = 0.9 * r["ms"]
    sup = GainSupervisor(params(supervisor_max_ms=limit), DT)
    s = sup.check(*gains, a, b, True)
    assert s < 1.0 and sup.feasible
    got = sup.evaluate(*gains, a, b, [s])[0]
    assert got["ok"] and got["ms"] <= limit


def test_min_scale_ends_the_ladder_and_is_the_answer_to_non_finite_gains():
    sup = GainSupervisor(params(supervisor_min_scale=0.01), DT)
    assert sup.ladder.tolist() == [1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0.015625, 0.01]
    a, b = random_arx_model(np.random.default_rng(1))
    assert sup.check(math.inf, 0.1, 0.0, a, b, True) == 0.01 and not sup.feasible


def test_model_pole_tolerance_decides_whether_a_slightly_unstable_model_is_used():
    a, b = random_arx_model(np.random.default_rng(2))
    b = np.zeros_like(b)
    b[0] = -1.0005  # open-loop pole at 1.0005; negative a keeps the DC gain's sign right
    assert GainSupervisor(params(), DT).model_ok(-a, b)
    assert not GainSupervisor(params(supervisor_model_pole_tol=1e-4), DT).model_ok(-a, b)
