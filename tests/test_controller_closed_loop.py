"""Closed-loop sanity without any FMU: a small discrete axis written here.

The axis: inertia J driven by ``torque_max * u``, Coulomb friction with true sticking plus a
little viscous friction on the rate relative to the hull, and gun unbalance ``-m l a`` (the
plant's convention). The hull rotates with a two-tone rate; the loop runs in stab mode (gyro
feedback, command 0), which is the thesis' scenario of chapter 5.
"""

import dataclasses

import numpy as np
import pytest

from controller import AxisParams, MultiAxisController, metrics

DT = 1e-3


class Axis:
    """Discrete gun axis with Coulomb friction and sticking (explicit Euler, 1 ms)."""

    def __init__(self, J=3400.0, tmax=1e4, fc=1000.0, bv=50.0, m=2200.0, l_cog=0.12):
        self.J, self.tmax, self.fc, self.bv, self.m, self.l = J, tmax, fc, bv, m, l_cog
        self.w = 0.0  # inertial rate, rad/s
        self.friction = 0.0  # friction torque applied in the last step, N m

    def step(self, u, h, h_next, accel):
        T = self.tmax * u - self.m * self.l * accel
        rel = self.w - h
        if abs(rel) < 1e-9:  # stuck: static friction holds it up to fc
            need = self.J * (h_next - h) / DT - T
            if abs(need) <= self.fc:
                self.friction, self.w = need, h_next
                return
            tf = self.fc * np.sign(need)
        else:
            tf = -self.fc * np.sign(rel) - self.bv * rel
        w_new = self.w + DT / self.J * (T + tf)
        if rel != 0 and np.sign(w_new - h_next) != np.sign(rel):
            w_new = h_next  # crossed zero relative speed within the step: sticks
        self.w, self.friction = w_new, tf


def hull_rate(t):
    return 0.03 * np.sin(2 * np.pi * 0.5 * t) + 0.01 * np.sin(2 * np.pi * 1.7 * t)


def run(params, seconds, seed=0, fc=1000.0):
    c = MultiAxisController({"elevation": params}, dt=DT, seed=seed)
    ax = Axis(fc=fc)
    n = int(round(seconds / DT))
    names = c.signal_names["elevation"]
    rec = np.zeros((n, len(names)))
    true_f = np.zeros(n)
    rel = np.zeros(n)
    meas = np.zeros((1, 5))
    for k in range(n):
        t = k * DT
        h = hull_rate(t)
        accel = 9.81 + 0.5 * np.sin(2 * np.pi * 1.1 * t)
        meas[0] = (0.0, ax.w, ax.w - h, accel, h)
        u = c.step(meas)
        rec[k] = c.signals[0]
        rel[k] = ax.w - h
        ax.step(u[0], h, hull_rate(t + DT), accel)
        true_f[k] = ax.friction / ax.tmax
    return {name: rec[:, i] for i, name in enumerate(names)}, true_f, rel


def test_tuner_raises_gains_from_zero_and_error_falls():
    sig, _, _ = run(AxisParams.elevation(friction_enabled=False), 30.0)
    assert sig["kp"][0] < 0.02 and sig["ki"][0] < 0.01
    assert sig["ki"][-1] > 0.3 and sig["kp"][-1] > 10 * sig["kp"][0]
    e = sig["error"]
    rms_first = np.sqrt(np.mean(e[:1000] ** 2))
    rms_last = np.sqrt(np.mean(e[-2000:] ** 2))
    assert rms_last < 0.6 * rms_first, (rms_first, rms_last)
    # the emulator (running although the compensator is off) may be re-synchronised (flag 8)
    # while the early gains make the friction-free linear loop unstable; nothing else may fire
    assert int(sig["health_flags"].max()) & ~8 == 0


def test_tuner_with_compensator_beats_tuner_alone():
    """Thesis 5.1.2 on the test plant: the compensator on top of the tuner improves the
    accuracy (the first version oscillated: 0.50 against 0.27 mrad, Kp stuck near zero)."""
    q = 22500
    acc = {}
    for on in (False, True):
        sig, _, _ = run(AxisParams.elevation(friction_enabled=on), 90.0)
        acc[on] = metrics.stabilization_accuracy_mrad(sig["error"][-q:], DT)
        if on:
            assert sig["kp"][-1] > 1.0 and sig["friction_training"].any()
    assert acc[True] < 0.93 * acc[False], acc


#: the identifier's offset term and leakage are off for these fixed-gain runs: on this test
#: plant (hull rates barely above the 1 deg/s gate) the identifier does not converge in 60 s with
#: them and its biased model misleads the emulator; the plain 3.31 fit (sum a ~ 0, emulator
#: output ~ 0) suits stab mode, where the friction-free loop needs u~ ~ 0 (docs/controller.md)
PLAIN_IDENT = dict(ident_friction_term=False, ident_leakage=0.0)


@pytest.fixture(scope="module")
def friction_runs():
    base = AxisParams.elevation(tuner_enabled=False, pid_kp=10.0, pid_ki=0.1, **PLAIN_IDENT)
    off = run(dataclasses.replace(base, friction_enabled=False), 60.0)
    on = run(base, 60.0)
    return off, on


def test_friction_compensator_lowers_accuracy_figure(friction_runs):
    (s_off, _, _), (s_on, _, _) = friction_runs
    q = len(s_on["error"]) // 4
    acc_off = metrics.stabilization_accuracy_mrad(s_off["error"][-q:], DT)
    acc_on = metrics.stabilization_accuracy_mrad(s_on["error"][-q:], DT)
    assert acc_on < 0.75 * acc_off, (acc_on, acc_off)
    assert s_on["ident_ready"][-1] == 1.0 and s_on["friction_training"].any()
    assert s_on["health_flags"].max() == 0


def test_friction_estimate_converges_near_true_friction(friction_runs):
    _, (s_on, true_f, rel) = friction_runs
    q = len(true_f) // 4
    est = s_on["friction_estimate"][-q:]
    f = true_f[-q:]
    moving = np.abs(rel[-q:]) > 1e-3  # sliding: kinetic friction = -fc sign(rel)
    slope = np.polyfit(f[moving], est[moving], 1)[0]
    corr = np.corrcoef(f[moving], est[moving])[0, 1]
    assert 0.6 < slope < 1.6 and corr > 0.8, (slope, corr)
    fast = np.abs(rel[-q:]) > 0.02  # well away from zero speed
    ratio = np.mean(np.abs(est[fast])) / 0.1  # true kinetic friction: 10 % of max torque
    assert 0.6 < ratio < 1.6, ratio


if __name__ == "__main__":  # print the figures quoted in docs/controller.md
    sig, _, _ = run(AxisParams.elevation(friction_enabled=False), 60.0)
    e = sig["error"]
    rms1 = np.sqrt(np.mean(e[:1000] ** 2))
    rms2 = np.sqrt(np.mean(e[-2000:] ** 2))
    print(f"tuner: kp {sig['kp'][-1]:.3f} ki {sig['ki'][-1]:.3f} kd {sig['kd'][-1]:.3f} at 60 s;"
          f" rms error first 1 s / last 2 s {rms1:.4f} / {rms2:.4f} rad/s")
    acc = metrics.stabilization_accuracy_mrad(e[-15000:], DT)
    print(f"tuner accuracy last quarter {acc:.3f} mrad")
    base = AxisParams.elevation(tuner_enabled=False, pid_kp=10.0, pid_ki=0.1, **PLAIN_IDENT)
    for on in (False, True):
        s, f, rel = run(dataclasses.replace(base, friction_enabled=on), 60.0)
        q = len(f) // 4
        acc = metrics.stabilization_accuracy_mrad(s["error"][-q:], DT)
        line = f"friction {'on ' if on else 'off'}: accuracy last quarter {acc:.3f} mrad"
        if on:
            est = s["friction_estimate"][-q:]
            mv = np.abs(rel[-q:]) > 1e-3
            fast = np.abs(rel[-q:]) > 0.02
            slope = np.polyfit(f[-q:][mv], est[mv], 1)[0]
            corr = np.corrcoef(f[-q:][mv], est[mv])[0, 1]
            ratio = np.mean(np.abs(est[fast])) / 0.1
            ready = np.argmax(s["ident_ready"] > 0.5) * DT
            line += f" slope {slope:.2f} corr {corr:.2f} |est|/fc {ratio:.2f}"
            line += f" ready at {ready:.1f} s"
        print(line)
