"""Model-based loop design: margins checked independently with python-control, the designer live.

The loops are rebuilt here from eq. 3.1 with ``control.tf`` / ``control.feedback``; only the
gains come from :mod:`cosim.loop_design`.
"""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import control
import numpy as np
import pytest

from cosim import config, recording, scenario
from cosim.analysis.linear import arx_tf, pid_polynomials
from cosim.loop_design import Uncertainty, design_pid, predicted_ratio
from cosim.loop_designer import DesignSettings, LoopDesigner, MonitorGroup, model_problem

DT = 1e-3
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
Z1 = control.tf([1.0], [1.0, 0.0], DT)  # one sample of delay


def pid(kp, ki, kd):
    """Eq. 3.1 written out: u(k) = u(k-1) + Kp de + Ki e + Kd d2e."""
    return control.tf([kp + ki + kd, -(kp + 2 * kd), kd], [1.0, -1.0, 0.0], DT)


def rate_plant():
    """The elevation axis Tmax/(J s + c), ZOH at 1 ms, plus one sample of delay."""
    return control.c2d(control.tf([10000.0], [3400.0, 200.0]), DT, "zoh") * Z1


def resonant_plant():
    """A rate plant with a lightly damped 25 Hz mode (structural resonance)."""
    wn, zeta = 2 * math.pi * 25.0, 0.1
    g = control.tf([10000.0], [3400.0, 200.0]) * control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2])
    return control.c2d(g, DT, "zoh")


def arx_plant():
    """An order-10 ARX model as the identifier holds it: a rate plant with a 5 ms lag."""
    g = control.c2d(control.tf([10000.0], [3400.0, 200.0]) * control.tf([1.0], [0.005, 1.0]),
                    DT, "zoh")
    num = np.asarray(g.num[0][0], float) / 0.05
    den = np.asarray(g.den[0][0], float)
    a = np.zeros(11)
    a[: len(num)] = num  # y(k) from u(k-1), u(k-2): a0, a1
    b = np.zeros(10)
    b[: len(den) - 1] = den[1:]
    b[2:] = 1e-6 * np.arange(1, 9)  # tiny taps beyond the true order, as the LMS leaves them
    return arx_tf(a, b, DT, delay=1, gain=0.05)


def figures(G, gains):
    """Stability, upward gain margin (dB), smallest phase margin (deg), Ms -- python-control."""
    L = pid(*gains) * G
    stable = bool(np.all(np.abs(control.feedback(L, 1).poles()) < 1.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's note when it falls back to 'frd'
        gm, pm, _, _, _, _ = control.stability_margins(L, returnall=True)
    gm_up = min([g for g in np.atleast_1d(gm) if g > 1.0], default=math.inf)
    pm_min = float(np.min(pm)) if np.size(pm) else math.inf
    w = np.logspace(-3, math.log10(math.pi / DT), 6000)
    S = control.feedback(control.tf([1.0], [1.0], DT), L)
    ms = float(np.max(np.abs(control.frequency_response(S, w).complex)))
    return stable, 20 * math.log10(gm_up), pm_min, ms


def assert_meets(G, gains, gm_db=6.0, pm_deg=45.0, ms_max=2.0, tol=(0.05, 0.3, 0.01)):
    stable, gm, pm, ms = figures(G, gains)
    assert stable
    assert gm >= gm_db - tol[0], gm
    assert pm >= pm_deg - tol[1], pm
    assert ms <= ms_max + tol[2], ms
    # the upward gain margin read directly: the loop stays stable up to the margin
    L = pid(*gains) * G
    for f in np.linspace(1.0, 10 ** ((gm_db - tol[0]) / 20), 6):
        assert np.all(np.abs(control.feedback(f * L, 1).poles()) < 1.0)


def s_at(G, gains, f_hz):
    L = pid(*gains) * G
    S = control.feedback(control.tf([1.0], [1.0], DT), L)
    return float(abs(control.frequency_response(S, [2 * math.pi * f_hz]).complex.ravel()[0]))


@pytest.mark.parametrize("plant", [rate_plant, resonant_plant, arx_plant])
def test_design_meets_its_margins_on_the_model_and_its_uncertainty(plant):
    G = plant()
    d = design_pid(G, DT)
    assert d.met, d.reason
    assert d.nominal.meets(6, 45, 2) and d.worst.meets(6, 45, 2)
    assert_meets(G, d.gains)
    for g, dly in Uncertainty().corners():  # +-30 % gain, up to one more sample
        assert_meets(g * G * Z1 ** dly if dly else g * G, d.gains)


def test_design_beats_the_reference_gains_at_one_hertz():
    G = rate_plant()
    d = design_pid(G, DT)
    thesis = (3.88, 0.5, 0.0)  # the tuner's final gains on this plant (docs/analysis.md)
    hand = (20.0, 0.05, 0.0)  # the fixed PI of examples/supervisor_on.toml
    assert figures(G, thesis)[2] < 45.0  # the tuner's loop misses the phase margin
    assert_meets(G, hand)  # the hand-tuned PI is a fair reference: it meets the margins
    s = s_at(G, d.gains, 1.0)
    assert s < 0.1 * s_at(G, hand, 1.0)
    assert s < 0.2 * s_at(G, thesis, 1.0)  # 7.7x lower


def test_pid_is_chosen_only_where_it_pays():
    G = rate_plant()
    d_pi = design_pid(G, DT, kinds=("PI",))
    d = design_pid(G, DT)
    assert d_pi.kind == "PI" and d_pi.kd == 0.0
    assert d.objective_db <= d_pi.objective_db + 1e-9
    if d.kind == "PID":
        assert d.objective_db < d_pi.objective_db - 0.5


def test_infeasible_spec_is_flagged():
    G = rate_plant()
    d = design_pid(G, DT, ms_max=1.0, kinds=("PI",))  # Ms >= 1 for any loop with gain
    assert not d.met
    assert "no gains meet" in d.reason
    assert d.worst.ms > 1.0
    # an unstable pole at 50 rad/s behind 20 ms of delay: no PI stabilises it robustly
    unstable = control.tf([0.05], [1.0, -math.exp(50 * DT)], DT) * Z1**20
    d = design_pid(unstable, DT, kinds=("PI",))
    assert not d.met and d.reason
    assert not all(c.meets(6, 45, 2) for c in d.corners)


def test_bad_arguments():
    with pytest.raises(ValueError):
        design_pid(control.tf([1.0], [1.0, 1.0]), DT)  # continuous
    with pytest.raises(ValueError):
        design_pid(rate_plant(), DT, ms_max=0.5)
    with pytest.raises(ValueError):
        design_pid(rate_plant(), DT, kinds=("lead",))


class Counter:
    every = 7

    def __init__(self):
        self.calls, self.started, self.finished = [], False, False

    def start(self, master):
        self.started = True

    def exchange(self, k, t, frame, signals):
        self.calls.append(k)
        return ()

    def finish(self, result):
        self.finished = True


def test_designer_hands_over_gains_in_a_closed_loop_run(tmp_path):
    cfg = config.load(EXAMPLES / "elevation_apg_tuner.toml", stop_time=60.0)
    # latency_s: the hand-over time does not depend on the machine's load (reproducible)
    designer = LoopDesigner({"elevation": DesignSettings(rate_hz=0.5, kinds=("PI",))},
                            latency_s=2.0)
    counter = Counter()
    out = scenario.run(cfg, tmp_path / "run", progress=False, plots=False,
                       monitor=MonitorGroup(counter, designer))
    res = out.result
    assert res.status == "completed" and res.steps == 60000  # the loop never waited
    ev = [e for e in res.events if e.origin == "design"]
    assert ev, designer.skipped
    assert {e.option for e in ev} == {"pid_kp", "pid_ki", "pid_kd", "tuner_enabled"}
    assert all(e.fired_at_s is not None and 10.0 < e.fired_at_s <= 60.0 for e in ev)
    started = {round(t0 + 2.0, 1) for t0, _, d in designer.designs if d.met}
    assert {round(e.fired_at_s, 1) for e in ev} <= started
    kp = [e.value for e in ev if e.option == "pid_kp"][-1]
    p = designer.designs[-1][2]
    assert p.met and p.worst.pm_deg >= 45.0
    # the controller runs the handed-over gains (tuner off)
    final = out.summary["axes"]["elevation"]["final_gains"]
    assert final["kp"] == pytest.approx(kp)
    assert [e["origin"] for e in out.summary["events"]].count("design") == len(ev)
    # the group called the other member at its own rate
    assert counter.started and counter.finished
    assert len(counter.calls) > 1 and min(np.diff(counter.calls)) >= counter.every


def test_compensator_starts_with_the_first_hand_over_in_a_closed_loop_run(tmp_path):
    ax = "controller.elevation."
    cfg = config.load(EXAMPLES / "elevation_apg_tuner.toml", [
        "controller.design_latency_s=1.0", ax + "ident.enabled=true",
        ax + "ident.algorithm=rls", ax + "emulator.enabled=true", ax + "friction.enabled=false",
        ax + "friction.guard=true", ax + "design.enabled=true",
        ax + "design.friction_on_handover=true", "plant.parameters.friction_el_nm=1000"],
        stop_time=60.0)
    out = scenario.run(cfg, tmp_path / "run", progress=False, plots=False)
    ev = [e for e in out.result.events if e.origin == "design"]
    on = [e for e in ev if e.option == "friction_enabled"]
    assert len(on) == 1 and on[0].value is True
    t_on = on[0].fired_at_s
    assert t_on == min(e.fired_at_s for e in ev)  # with the first hand-over
    run = recording.load_run(tmp_path / "run")
    t, g = run.time, run.signals["elevation.friction_guard_gain"]
    u = run.signals["elevation.u_friction"]
    assert np.all(g[t < t_on] == 0.0) and np.all(u[t < t_on] == 0.0)
    assert g[-1] > 0.0  # and it acts after it
    start = out.summary["axes"]["elevation"]["friction_start_s"]
    assert start is not None and t_on <= start < 60.0


class FakeMaster:
    """What LoopDesigner.start reads from the master: one axis with an identified model."""

    def __init__(self):
        import controller

        p = controller.AxisParams.elevation(ident_order=1)
        self.axes, self.rate_hz, self.h = ["elevation"], 1000.0, 1e-3
        self.controller = type("C", (), {"params": {"elevation": p}})()
        names = ("kp", "ki", "kd", "ident_ready", "arx_a0", "arx_a1", "arx_b1")
        self.signal_names = [names]
        self.applier = type("A", (), {"frozen": set()})()  # no axis frozen
        g = control.c2d(control.tf([10000.0], [3400.0, 200.0]), DT, "zoh")
        self.sig = np.array([[1.0, 0.1, 0.0, 1.0, g.num[0][0][0] / 0.05, 0.0, g.den[0][0][1]]])


def test_designer_never_waits_for_a_slow_design(monkeypatch):
    import cosim.loop_designer as ld

    real = ld.design_pid

    def slow(*args, **kw):
        time.sleep(0.4)
        return real(*args, **kw)

    monkeypatch.setattr(ld, "design_pid", slow)
    m = FakeMaster()
    des = LoopDesigner({"elevation": DesignSettings(rate_hz=1.0, kinds=("PI",))})
    des.start(m)
    assert des.every == 50
    got, worst, k = [], 0.0, 0
    t_end = time.perf_counter() + 5.0
    while not got and time.perf_counter() < t_end:
        t0 = time.perf_counter()
        got = list(des.exchange(k, k * DT, np.zeros(3), m.sig))
        worst = max(worst, time.perf_counter() - t0)
        k += des.every
        time.sleep(0.01)
    assert got and k > 5 * des.every  # handed over at a later boundary, not the first
    assert worst < 0.05  # no call waited for the 0.4 s design
    assert [e.option for e in got] == ["pid_kp", "pid_ki", "pid_kd", "tuner_enabled"]
    assert all(e.origin == "design" and e.kind == "controller" for e in got)
    assert got[-1].value is False
    assert_meets(control.c2d(control.tf([10000.0], [3400.0, 200.0]), DT, "zoh"),
                 tuple(e.value for e in got[:3]))
    # the same model again: no meaningful change, nothing handed over
    des._thread.join()
    k += 1000
    assert list(des.exchange(k, k * DT, np.zeros(3), m.sig)) == []
    des._thread.join()
    assert list(des.exchange(k + 50, (k + 50) * DT, np.zeros(3), m.sig)) == []
    assert des.skipped[-1][2] == "no meaningful change"


# -- filter, noise limit, tuner box ---------------------------------------------------------


def section(f):
    """The section on the PID output, rebuilt from its coefficients: (b0 + b1/z + b2/z^2) /
    (1 + a1/z + a2/z^2)."""
    return control.tf(list(f.b), list(f.a), DT)


def mag(sys, w):
    """|sys| at ``w`` rad/s, python-control's frequency response."""
    return float(abs(control.frequency_response(sys, [w]).complex.ravel()[0]))


def band_objective(L, band=(0.5, 5.0)):
    """Mean 20 log10 |S| over the hull-motion band, from python-control's frequency response."""
    w = 2 * math.pi * np.logspace(math.log10(band[0]), math.log10(band[1]), 24)
    S = control.feedback(control.tf([1.0], [1.0], DT), L)
    return float(np.mean(20 * np.log10(np.abs(control.frequency_response(S, w).complex))))


def loop_meets(L, gm_db=6.0, pm_deg=45.0, ms_max=2.0, tol=(0.05, 0.3, 0.01)):
    """The margins of a loop read by python-control directly (no code of cosim)."""
    assert np.all(np.abs(control.feedback(L, 1).poles()) < 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _, _, _, _ = control.stability_margins(L, returnall=True)
    gm_up = min([g for g in np.atleast_1d(gm) if g > 1.0], default=math.inf)
    assert 20 * math.log10(gm_up) >= gm_db - tol[0]
    assert float(np.min(pm)) >= pm_deg - tol[1] if np.size(pm) else True
    w = np.logspace(-3, math.log10(math.pi / DT), 6000)
    S = control.feedback(control.tf([1.0], [1.0], DT), L)
    assert float(np.max(np.abs(control.frequency_response(S, w).complex))) <= ms_max + tol[2]


def test_a_notch_at_the_resonance_pays_and_keeps_the_margins():
    G = resonant_plant()
    d0 = design_pid(G, DT)
    d = design_pid(G, DT, filters=("notch", "lead"))
    assert d.met, d.reason
    assert d.filter.kind == "notch" and d.filter.f_hz == pytest.approx(25.0, rel=0.02)
    F = section(d.filter)
    # the notch cuts the resonance, passes the hull band and DC
    assert mag(F, 2 * math.pi * 25.0) < 0.2 and mag(F, 2 * math.pi * 2.0) > 0.95
    assert control.dcgain(F) == pytest.approx(1.0)
    for g, dly in Uncertainty().corners():
        loop_meets(pid(*d.gains) * F * (g * G * Z1**dly if dly else g * G))
    # it rejects the hull motion better than the PID alone, by python-control's own |S|
    with_notch = band_objective(pid(*d.gains) * F * G)
    alone = band_objective(pid(*d0.gains) * G)
    assert d0.filter.kind == "none" and with_notch < alone - 6.0
    assert with_notch == pytest.approx(d.objective_db, abs=0.05)
    S = control.feedback(control.tf([1.0], [1.0], DT), pid(*d.gains) * F * G)
    assert s_at(G, d0.gains, 1.0) > 3 * mag(S, 2 * math.pi)


def test_a_filter_is_kept_only_when_it_pays():
    G = resonant_plant()
    d = design_pid(G, DT, kinds=("PI",), filters=("notch",), filter_min_gain_db=60.0, n_grid=9)
    assert d.filter.kind == "none" and d.objective_db == d.pid_objective_db


def test_noise_limit_bounds_the_gain_at_nyquist():
    G = rate_plant()
    free = design_pid(G, DT)

    def hf(gains):
        return mag(pid(*gains), math.pi / DT)

    assert hf(free.gains) > 60.0  # the unconstrained design would exceed the bound
    d = design_pid(G, DT, max_hf_gain=30.0)
    assert d.met, d.reason
    assert hf(d.gains) <= 30.0 * (1 + 1e-6)
    assert d.hf_gain == pytest.approx(hf(d.gains), rel=1e-6)
    for g, dly in Uncertainty().corners():
        assert_meets(g * G * Z1**dly if dly else g * G, d.gains)
    assert d.objective_db > free.objective_db  # the bound costs rejection


def bandwidth(G, gains):
    """The loop's lowest gain crossover (rad/s), read from python-control's response."""
    w = np.logspace(-2, math.log10(math.pi / DT), 20000)
    m = np.abs(control.frequency_response(pid(*gains) * G, w).complex).ravel()
    return float(w[np.nonzero(m < 1.0)[0][0]])


def test_integral_floor_keeps_the_pi_corner_and_gives_way_on_a_slow_loop():
    # on the resonant plant the objective (the hull band) buys nothing with Ki: unconstrained,
    # the design leaves it at its bound, a loop whose pointing error drifts under an offset
    G = resonant_plant()
    free = design_pid(G, DT, kinds=("PI",), n_grid=9)

    def corner_hz(d):
        return d.ki / (d.kp * DT) / (2 * math.pi)

    assert corner_hz(free) < 0.01
    low = design_pid(G, DT, kinds=("PI",), n_grid=9, ki_corner_min_hz=0.1)
    # this loop's bandwidth is about 2 Hz: a 2 Hz floor gives way to a tenth of it
    high = design_pid(G, DT, kinds=("PI",), n_grid=9, ki_corner_min_hz=2.0)
    bw_hz = bandwidth(G, high.gains) / (2 * math.pi)
    assert 0.1 * bw_hz < 0.5
    assert corner_hz(low) >= 0.1 * (1 - 1e-6)
    assert corner_hz(high) >= 0.1 * bw_hz * (1 - 0.01)
    # a corner at 2 Hz itself would have cost this loop its phase margin on the uncertainty
    at_2hz = (high.kp, high.kp * 2 * math.pi * 2.0 * DT, 0.0)
    assert min(figures(g * G * Z1**dly if dly else g * G, at_2hz)[2]
               for g, dly in Uncertainty().corners()) < 45.0
    for d in (low, high):
        assert d.met, d.reason
        for g, dly in Uncertainty().corners():
            assert_meets(g * G * Z1**dly if dly else g * G, d.gains)
        assert d.objective_db >= free.objective_db - 1e-9  # the floor costs rejection
    with pytest.raises(ValueError):
        design_pid(G, DT, ki_corner_min_hz=0.5 / DT)


@pytest.mark.parametrize("kinds", [("PI",), ("PI", "PID")])
@pytest.mark.parametrize("plant", [rate_plant, arx_plant])
def test_integral_floor_leaves_a_design_that_meets_it_alone(plant, kinds):
    """Where the design without the floor meets it, the floor changes nothing: searched with
    its penalty from the start, these designs ended elsewhere (Kp 49 against 53 on the rate
    plant), although the penalty was 0 at both ends."""
    G = plant()
    free = design_pid(G, DT, kinds=kinds, n_grid=9)
    assert free.ki / (free.kp * DT) / (2 * math.pi) > 2.0  # the free corner is above 2 Hz
    assert design_pid(G, DT, kinds=kinds, n_grid=9, ki_corner_min_hz=2.0).gains == free.gains


def test_tuner_box_every_corner_meets_the_margins_and_it_is_the_largest():
    G = rate_plant()
    d = design_pid(G, DT, kinds=("PI",), tuner_box=0.2, n_grid=9)
    assert d.met, d.reason
    assert 0.2 <= d.box < 0.95
    assert d.kd == 0.0 and d.box_ranges()["kd"] == (0.0, 0.0)
    (kp_lo, kp_hi), (ki_lo, ki_hi) = d.box_ranges()["kp"], d.box_ranges()["ki"]
    assert kp_lo < d.kp < kp_hi and ki_lo < d.ki < ki_hi
    for kp in (kp_lo, kp_hi):
        for ki in (ki_lo, ki_hi):
            for g, dly in Uncertainty().corners():
                assert_meets(g * G * Z1**dly if dly else g * G, (kp, ki, 0.0))

    def all_meet(r):
        for kp in (d.kp * (1 - r), d.kp * (1 + r)):
            for ki in (d.ki * (1 - r), d.ki * (1 + r)):
                for g, dly in Uncertainty().corners():
                    try:
                        assert_meets(g * G * Z1**dly if dly else g * G, (kp, ki, 0.0),
                                     tol=(0, 0, 0))
                    except AssertionError:
                        return False
        return True

    assert not all_meet(d.box + 0.05)  # a box a little larger breaks a margin somewhere


def test_bad_filter_and_box_arguments():
    with pytest.raises(ValueError):
        design_pid(rate_plant(), DT, filters=("comb",))
    with pytest.raises(ValueError):
        design_pid(rate_plant(), DT, tuner_box=1.0)
    with pytest.raises(ValueError):
        design_pid(rate_plant(), DT, max_hf_gain=0.0)


def test_pid_filter_block_applies_the_section_and_switches_on_bumplessly():
    import controller
    from cosim.loop_filter import notch

    f = notch(25.0, 0.1, 0.7, DT)
    p = controller.AxisParams.elevation(
        tuner_enabled=False, ident_enabled=False, friction_enabled=False,
        unbalance_enabled=False, pid_kp=0.0, pid_ki=0.001, pid_kd=0.0, **f.params())
    c = controller.MultiAxisController({"elevation": p}, DT)
    n = 3000
    for fr in (25.0, 2.0):  # the integrator's output through the notch, at steady state
        c.reset()
        e = np.sin(2 * math.pi * fr * np.arange(n) * DT)
        u, up = np.zeros(n), np.zeros(n)
        for k in range(n):
            u[k] = c.step(np.array([[e[k], 0.0, 0.0, 0.0, 0.0]]))[0]
            up[k] = c.signal("elevation", "u_pid")
        ratio = np.std(u[n // 2:]) / np.std(up[n // 2:])
        assert ratio == pytest.approx(mag(section(f), 2 * math.pi * fr), rel=0.02)
    # switched on mid-run under a constant PID output, the command does not jump
    q = controller.AxisParams.elevation(tuner_enabled=False, ident_enabled=False,
                                        friction_enabled=False, unbalance_enabled=False,
                                        pid_kp=0.0, pid_ki=0.01, pid_kd=0.0)
    c = controller.MultiAxisController({"elevation": q}, DT)
    for _ in range(50):
        c.step(np.array([[1.0, 1.0 - 1e-9, 0.0, 0.0, 0.0]]))
    u0 = c.step(np.array([[1.0, 1.0, 0.0, 0.0, 0.0]]))[0]
    for name, v in f.params().items():
        if name != "pid_filter_enabled":
            c.set_option("elevation", name, v)
    c.set_option("elevation", "pid_filter_enabled", True)
    u1 = c.step(np.array([[1.0, 1.0, 0.0, 0.0, 0.0]]))[0]
    assert u0 != 0.0 and u1 == pytest.approx(u0, rel=1e-12)
    from controller.params import ParamError

    with pytest.raises(ParamError):
        controller.AxisParams.elevation(pid_filter_enabled=True, pid_filter_a1=-2.1,
                                        pid_filter_a2=1.05)


def apply(events, params):
    """Apply the designer's events one by one on a real controller (each checked alone)."""
    import controller

    c = controller.MultiAxisController({"elevation": params}, DT)
    for e in events:
        c.set_option("elevation", e.option, e.value)
    return c.params["elevation"]


def test_designer_hands_nothing_over_to_a_frozen_axis():
    m = FakeMaster()
    des = LoopDesigner({"elevation": DesignSettings(rate_hz=1.0, kinds=("PI",))},
                       latency_s=0.0)
    des.start(m)
    des.exchange(0, 0.0, np.zeros(3), m.sig)  # a design starts ...
    m.applier.frozen.add("elevation")  # ... the axis is frozen before it is handed over
    assert list(des.exchange(50, 0.05, np.zeros(3), m.sig)) == []
    assert des.skipped[-1][2] == "the axis is frozen" and des.designs  # designed, not handed
    n = len(des.designs)
    for k in range(100, 5000, 50):  # and no design starts after
        assert list(des.exchange(k, k * DT, np.zeros(3), m.sig)) == []
    assert len(des.designs) == n and not des._queue
    # the same designer on an axis not frozen hands the design over (the test can fail)
    m2 = FakeMaster()
    des2 = LoopDesigner({"elevation": DesignSettings(rate_hz=1.0, kinds=("PI",))},
                        latency_s=0.0)
    des2.start(m2)
    des2.exchange(0, 0.0, np.zeros(3), m2.sig)
    assert [e.option for e in des2.exchange(50, 0.05, np.zeros(3), m2.sig)][:1] == ["pid_kp"]


def test_freeze_holds_everything_the_axis_learns_in_a_closed_loop_run(tmp_path):
    ax = "controller.elevation."
    cfg = config.load(EXAMPLES / "elevation_apg_design.toml", [
        "controller.freeze_after_friction_s=10.0", ax + "ident.algorithm=\"rls\"",
        ax + "ident.rls_p0_high=1.0", ax + "emulator.enabled=true", ax + "friction.guard=true",
        ax + "friction.enabled=false", ax + "design.friction_on_handover=true",
        ax + "friction.guard_z=0.0", ax + "friction.guard_tau_s=5.0",  # the matrix row
        ax + "friction.guard_level=2.0",
        ax + "friction.estimator=\"rls\"", ax + "design.rate_hz=0.5",
        "plant.parameters.friction_el_nm=1000"], stop_time=40.0)
    out = scenario.run(cfg, tmp_path / "run", progress=False, plots=False)
    run = recording.load_run(tmp_path / "run")
    t = run.time
    start = out.summary["axes"]["elevation"]["friction_start_s"]
    (frozen,) = [e["time_s"] for e in out.summary["events"] if e["target"] == "elevation.freeze"]
    # the compensator starts with the first hand-over, after the curve began to train (the
    # identifier's ready): the freeze counts from the compensator's start, at most 10 s later
    ready = t[np.flatnonzero(run.signals["elevation.friction_training"] > 0.5)[0]]
    assert ready < start - 1.0 and start + 9.9 <= frozen <= start + 10.0
    before, after = (t >= frozen - 10.0) & (t < frozen), t > frozen
    learned = [n for n in run.signals if n.startswith("elevation.") and (
        n.split(".", 1)[1] in ("kp", "ki", "kd", "friction_guard_gain")
        or n.split(".", 1)[1].startswith(("arx_", "friction_w")))]
    assert len(learned) > 10
    for n in learned:  # nothing learned moves after the freeze ...
        x = run.signals[n]
        assert np.all(x[after] == x[after][0]), n
    # ... where the model, the curve and the guard's gain were still moving before it
    for n in ("arx_a0", "friction_w0", "friction_guard_gain"):
        assert np.ptp(run.signals[f"elevation.{n}"][before]) > 0, n
    assert np.ptp(run.signals["elevation.u_friction"][after]) > 0  # it still compensates
    design = [e.fired_at_s for e in out.result.events if e.origin == "design"]
    assert design and max(design) < frozen


def test_designer_hands_over_tuner_ranges_and_filter_in_design_mode():
    m = FakeMaster()
    des = LoopDesigner({"elevation": DesignSettings(rate_hz=1.0, kinds=("PI",),
                                                    tuner_ranges="design", tuner_box=0.2,
                                                    filters=("notch",), n_grid=7)},
                       latency_s=0.0)
    des.start(m)
    des.exchange(0, 0.0, np.zeros(3), m.sig)
    got = list(des.exchange(50, 0.05, np.zeros(3), m.sig))
    opts = [e.option for e in got]
    assert "tuner_enabled" in opts and "pid_kp" not in opts
    assert got[opts.index("tuner_enabled")].value is True
    d = des.designs[-1][2]
    assert d.met and d.box >= 0.2
    p = apply(got, m.controller.params["elevation"])  # raises if an event broke min <= max
    unit = p.pid_gain_unit
    assert p.tuner_kp_min == pytest.approx(d.kp * (1 - d.box) / unit)
    assert p.tuner_kp_max == pytest.approx(d.kp * (1 + d.box) / unit)
    assert p.tuner_ki_max == pytest.approx(d.ki * (1 + d.box) / unit)
    assert p.tuner_kd_min == p.tuner_kd_max == 0.0
    assert p.tuner_kp_min > m.controller.params["elevation"].tuner_kp_max  # moved past it
    # the model has no resonance: the filter handed over is the identity, switched off
    assert opts[-1] == "pid_filter_enabled" and got[-1].value is False
    assert not p.pid_filter_enabled


@pytest.mark.parametrize(("switch", "option"), [("friction_on_handover", "friction_enabled"),
                                                ("friction_restart_on_handover",
                                                 "friction_restart")])
def test_designer_acts_on_the_friction_compensator_with_its_first_hand_over_only(switch, option):
    m = FakeMaster()
    des = LoopDesigner({"elevation": DesignSettings(rate_hz=1.0, kinds=("PI",),
                                                    **{switch: True})},
                       latency_s=0.0)
    des.start(m)
    des.exchange(0, 0.0, np.zeros(3), m.sig)
    first = list(des.exchange(50, 0.05, np.zeros(3), m.sig))
    assert [e.option for e in first][-1] == option and first[-1].value is True
    assert first[-1].target == f"elevation.{option}" and "pid_kp" in [e.option for e in first]
    # a model twice as stiff: a new design is handed over, the compensator is not switched again
    sig = m.sig.copy()
    sig[0, 4] *= 2.0
    got = []
    for k in range(1000, 4000, 50):
        got += des.exchange(k, k * DT, np.zeros(3), sig)
        if got:
            break
        time.sleep(0.01)
    assert got and "pid_kp" in [e.option for e in got]
    assert option not in [e.option for e in got]
    # off (the default): no hand-over touches the compensator
    plain = LoopDesigner({"elevation": DesignSettings(rate_hz=1.0, kinds=("PI",))},
                         latency_s=0.0)
    plain.start(m)
    plain.exchange(0, 0.0, np.zeros(3), m.sig)
    assert option not in [e.option for e in plain.exchange(50, 0.05, np.zeros(3), m.sig)]


def test_design_meets_its_margins_on_the_models_it_must_also_hold():
    G, soft = rate_plant(), 0.4 * rate_plant()  # the same axis, its model's gain fallen
    alone = design_pid(soft, DT, kinds=("PI",))
    held = design_pid(soft, DT, kinds=("PI",), also=(G,))
    assert alone.met and held.met, (alone.reason, held.reason)
    # on the model alone the design stiffens as the gain falls; holding G keeps it within
    # G's margins, checked on every corner of both models by python-control
    assert alone.kp > 1.8 * held.kp
    for m in (soft, G):
        for g, dly in Uncertainty().corners():
            assert_meets(g * m * Z1 ** dly if dly else g * m, held.gains)
    assert {x.model for x in held.corners} == {0, 1}
    stable, gm, _, ms = figures(1.3 * G, alone.gains)  # what holding G prevents
    assert not stable or gm < 6.0 or ms > 2.0
    # a model no gains can hold together with the design's own: not met, and it says which
    bad = design_pid(soft, DT, kinds=("PI",), also=(-1.0 * G,), n_grid=5)  # the wrong sign
    assert not bad.met and "earlier model 1" in bad.reason


def test_designer_holds_the_models_of_its_hand_overs():
    def redesign(hold):
        m = FakeMaster()
        des = LoopDesigner({"elevation": DesignSettings(rate_hz=1.0, kinds=("PI",),
                                                        hold_models=hold)}, latency_s=0.0)
        des.start(m)
        des.exchange(0, 0.0, np.zeros(3), m.sig)
        first = list(des.exchange(50, 0.05, np.zeros(3), m.sig))
        kp0 = des.designs[-1][2].kp
        sig = m.sig.copy()
        sig[0, 4] *= 0.4  # the model's input gain falls: a stiffer loop looks possible
        for k in range(1000, 1300, 50):
            des.exchange(k, k * DT, np.zeros(3), sig)
        assert first and len(des.designs) >= 2
        return m, kp0, des.designs[-1][2]

    m, kp0, free = redesign(0)
    assert free.kp > 1.8 * kp0
    m, kp0, held = redesign(1)
    assert held.met and held.kp < 1.2 * kp0
    G = arx_tf(m.sig[0, 4:6], m.sig[0, 6:], DT, delay=1, gain=0.05)  # the first hand-over's
    for g, dly in Uncertainty().corners():
        assert_meets(g * G * Z1 ** dly if dly else g * G, held.gains)


@pytest.mark.parametrize(("cur", "new"), [((1.0, 0.002, 0.0), (5.0, 0.02, 0.0)),
                                          ((5.0, 0.02, 0.0), (1.0, 0.002, 0.0)),
                                          ((3.0, 0.01, 0.0), (3.0, 0.001, 2.0))])
def test_predicted_ratio_matches_the_two_loops_simulated(cur, new):
    """The accuracy ratio predicted from the error of one loop against both loops simulated by
    python-control on the same input disturbance."""
    G = control.c2d(control.tf([10000.0], [3400.0, 200.0]), DT, "zoh")
    rng = np.random.default_rng(3)
    t = np.arange(60000) * DT
    shape = control.c2d(control.tf([1.0], [1.0 / (2 * math.pi * 2.0), 1.0]), DT, "zoh")
    d = control.forced_response(shape, t, rng.standard_normal(t.size)).outputs * 0.01

    def error(k):
        nc, dc = pid_polynomials(*k)
        C = control.tf(nc, dc, DT)
        return control.forced_response(control.feedback(G, C), t, d).outputs  # G S d

    e_cur, e_new = error(cur), error(new)
    acc = [float(np.std(np.cumsum(e) * DT)) for e in (e_cur, e_new)]
    want = acc[1] / acc[0]
    got = predicted_ratio(G, cur, new, e_cur, DT)
    assert got == pytest.approx(want, rel=0.1)
    # sampled coarser, as the designer records it (every 50 steps): still the right side of 1
    assert (predicted_ratio(G, cur, new, e_cur[::50], 50 * DT) < 1.0) == (want < 1.0)
    assert math.isnan(predicted_ratio(G, cur, new, e_cur[:2], DT))


class JudgedMaster(FakeMaster):
    """FakeMaster with the rate error among the signals."""

    def __init__(self):
        super().__init__()
        self.signal_names = [self.signal_names[0] + ("error",)]
        self.sig = np.append(self.sig, [[0.0]], axis=1)


def run_judged(gains_in_force):
    """A first design handed over, then the loop runs with ``gains_in_force`` and a slow rate
    error (0.2 Hz) on a model twice as stiff: the events of the redesign (or none) and why."""
    m = JudgedMaster()
    des = LoopDesigner({"elevation": DesignSettings(rate_hz=1.0, kinds=("PI",), judge_s=5.0)},
                       latency_s=0.0)
    des.start(m)
    des.exchange(0, 0.0, np.zeros(3), m.sig)
    assert "pid_kp" in [e.option for e in des.exchange(50, 0.05, np.zeros(3), m.sig)]
    sig = m.sig.copy()
    sig[0, :3] = gains_in_force
    sig[0, 4] *= 2.0
    got = []
    for k in range(100, 6000, 50):
        sig[0, -1] = 1e-3 * math.sin(2 * math.pi * 0.2 * k * DT)
        got = list(des.exchange(k, k * DT, np.zeros(3), sig))
        if got:
            break
        time.sleep(0.002)
    return got, des


def test_designer_hands_over_a_redesign_only_when_the_loops_error_predicts_it_better():
    # a soft loop in force: the redesign is better on its error and is handed over
    got, des = run_judged((0.2, 1e-4, 0.0))
    assert "pid_kp" in [e.option for e in got]
    # a much stiffer loop in force (say, tuned by hand): the redesign would be worse, it waits
    got, des = run_judged((200.0, 5.0, 0.0))
    assert got == []
    why = [w for _, _, w in des.skipped if w.startswith("not better on the loop's error")]
    assert why and float(why[-1].split("x")[-1].rstrip(")")) > 1.0


def test_design_keys_are_bounded(tmp_path):
    from cosim.errors import ConfigError

    base = ("[simulation]\nstop_time_s = 1.0\n[controller.elevation.ident]\nenabled = true\n"
            "[controller.elevation.design]\nenabled = true\n")
    for line, where in (("n_grid = 1099511627776", "n_grid"), ("n_omega = 100000", "n_omega"),
                        ("max_hf_gain = 1e308", "max_hf_gain"), ("rate_hz = 1e308", "rate_hz"),
                        ("tuner_box = 0.99", "tuner_box"), ("tuner_ranges = 'both'",
                                                            "tuner_ranges"),
                        ("filters = ['comb']", "filters"),
                        ("ki_corner_min_hz = 1000.0", "ki_corner_min_hz"),
                        ("friction_on_handover = 1", "friction_on_handover"),
                        ("friction_restart_on_handover = 'yes'",
                         "friction_restart_on_handover"),
                        ("judge_s = -1.0", "judge_s"), ("hold_models = -1", "hold_models"),
                        ("hold_models = 1.5", "hold_models")):
        f = tmp_path / "s.toml"
        f.write_text(base + line + "\n")
        with pytest.raises(ConfigError) as exc:
            config.load(f)
        assert f"controller.elevation.design.{where}" in str(exc.value)
    f.write_text(base + "tuner_ranges = 'design'\nfilters = ['notch', 'lead']\n"
                 "max_hf_gain = 50.0\ntuner_box = 0.3\nfriction_on_handover = true\n")
    d = config.load(f).axis("elevation").design
    assert d == {"tuner_ranges": "design", "filters": ["notch", "lead"], "max_hf_gain": 50.0,
                 "tuner_box": 0.3, "friction_on_handover": True}


@pytest.mark.parametrize(("a_sum_of_b", "b0", "usable"), [
    (6e-5, 0.03, True),    # slightly damped: positive DC gain
    (-1.5e-5, 0.03, True),  # an integrator within the estimate's noise: A(1) just below 0
    (-1.5e-5, -0.03, False),  # the same with the input gain's sign wrong
    (-0.05, 0.03, False),  # a clearly unstable real pole
])
def test_an_integrating_model_is_judged_by_its_input_gain(a_sum_of_b, b0, usable):
    """A rate axis with little damping identifies as A(1) ~ 0 of either sign: the DC gain's
    sign is then noise, the input gain's is not (the designer must not skip such models)."""
    a = np.r_[b0, np.zeros(10)]
    b = np.r_[a_sum_of_b - 1.0, np.zeros(9)]
    why = model_problem(arx_tf(a, b, DT, delay=1, gain=0.05), 1e-3)
    assert (why is None) == usable, why


@pytest.mark.parametrize(("pole", "usable"), [(1.0011, True), (1.003, False)])
def test_a_model_with_a_pole_just_outside_the_unit_circle_is_designed_on(pole, usable):
    """The traverse's LuGre 25 % model has its slow pole at 1.0010-1.0011: the designer's
    default tolerance uses it, and the design it gives is stable on every corner (the design
    checks that itself); a pole further out is skipped."""
    a = np.r_[0.033, np.zeros(10)]
    b = np.r_[-pole, np.zeros(9)]
    G = arx_tf(a, b, DT, delay=1, gain=0.05)
    s = DesignSettings()
    why = model_problem(G, s.model_pole_tol)
    assert (why is None) == usable, why
    if usable:
        d = design_pid(G, DT, gm_min_db=s.gm_min_db, pm_min_deg=s.pm_min_deg, ms_max=s.ms_max,
                       kinds=s.kinds, n_grid=s.n_grid, n_omega=s.n_omega,
                       uncertainty=Uncertainty(s.gain_uncertainty, s.extra_delay))
        assert d.met, d.reason
        # independently: the closed loop of the nominal model with the designed PID (eq. 3.1,
        # velocity form, so C(z) = (kp (1 - z^-1) + ki + kd (1 - z^-1)^2) / (1 - z^-1))
        z = control.tf("z")
        C = (d.kp * (1 - 1 / z) + d.ki + d.kd * (1 - 1 / z) ** 2) / (1 - 1 / z)
        C = control.tf(C.num, C.den, DT)
        cl = control.feedback(C * G, 1)
        assert np.max(np.abs(cl.poles())) < 1.0, cl.poles()


def test_a_fresh_design_is_its_own_redesigns_fixed_point():
    """A redesign on the same model, started from the design, finds nothing better: the first
    design is the search's optimum, so the hand-overs move only as the model does. Before the
    restarts, on this model (the traverse's identified model is near an integrator), the first
    design stopped at a PI of -47.6 dB and each redesign went on (-51.0, -51.2, -51.5 dB)."""
    from controller.params import AxisParams

    s = DesignSettings()
    kw = dict(gm_min_db=s.gm_min_db, pm_min_deg=s.pm_min_deg, ms_max=s.ms_max, kinds=s.kinds,
              n_grid=s.n_grid, n_omega=s.n_omega, max_hf_gain=s.max_hf_gain,
              uncertainty=Uncertainty(s.gain_uncertainty, s.extra_delay),
              ki_corner_min_hz=s.ki_corner_min_hz)
    G = arx_tf(np.array([0.031]), np.array([-1.0]), DT, delay=1,
               gain=AxisParams().ident_y_scale)
    d = design_pid(G, DT, **kw)
    assert d.met, d.reason
    again = design_pid(G, DT, start=d, **kw)
    assert again.objective_db > d.objective_db - 0.1
    assert np.allclose(again.gains, d.gains, rtol=0.02)
    assert_meets(G, d.gains)
