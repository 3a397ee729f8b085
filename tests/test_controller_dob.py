"""The disturbance observer and the model-set feed-forward gain on known discrete plants.

A rate axis written here (J 3400 kg m^2 driven by 10 kN m per unit command, viscous torque on the
rate relative to the hull; explicit Euler at 1 kHz) in closed loop with fixed gains. Its input
disturbance and its hull path are known, so the observer's rejection, its bound under a wrong
model and the feed-forward gain the identified model gives can be checked against the truth
(docs/controller.md, "Beyond the thesis").
"""

import dataclasses

import numpy as np
import pytest
from scipy.signal import cont2discrete

from controller import AxisParams, MultiAxisController

DT = 1e-3
J, TMAX = 3400.0, 1e4


def run(params, seconds, bv=200.0, dist=0.0, step_at=1.0, hull=None, command=None, setup=None):
    """Closed loop on the rigid axis; recorded signals by name, and the inertial rate.

    ``dist``: a step in the input (command units) at ``step_at``; ``hull(t)``, ``command(t)``
    in rad/s; ``setup(controller)`` runs before the first step.
    """
    c = MultiAxisController({"elevation": params}, dt=DT, seed=0)
    if setup is not None:
        setup(c)
    names = c.signal_names["elevation"]
    n = int(round(seconds / DT))
    rec = np.zeros((n, len(names)))
    rate = np.zeros(n)
    w = 0.0
    meas = np.zeros((1, 5))
    for k in range(n):
        t = k * DT
        h = hull(t) if hull else 0.0
        meas[0] = (command(t) if command else 0.0, w, w - h, 0.0, h)
        u = c.step(meas)[0]
        rec[k] = c.signals[0]
        d = dist if t >= step_at else 0.0
        w += DT / J * (TMAX * (u + d) - bv * (w - h))
        rate[k] = w
    return {name: rec[:, i] for i, name in enumerate(names)}, rate


#: proportional-only fixed gains: without the observer a step disturbance leaves a rate error
P_ONLY = AxisParams.elevation(tuner_enabled=False, pid_kp=2.0, pid_ki=0.0,
                              friction_enabled=False, unbalance_enabled=False,
                              dob_inertia_kgm2=J, torque_max_nm=TMAX)


def test_dob_rejects_a_step_disturbance_torque():
    dist = 0.1  # 10 % of the maximum torque, from 1 s on
    err = {}
    for on in (False, True):
        sig, rate = run(dataclasses.replace(P_ONLY, dob_enabled=on), 3.0, dist=dist)
        err[on] = abs(np.mean(sig["error"][-500:]))  # steady state: the last 0.5 s
        if on:
            assert abs(np.mean(sig["u_dob"][-500:]) + dist) < 0.01 * dist  # u_dob = -d
            assert sig["health_flags"].max() == 0
        else:
            assert np.all(sig["u_dob"] == 0.0)
    # proportional loop: error ~ d / (Kp + damping); the observer removes it
    assert err[False] > 0.03, err
    assert err[True] < 0.02 * err[False], err


@pytest.mark.parametrize("change", [dict(sign_dydu=-1.0), dict(dob_inertia_kgm2=0.1 * J),
                                    dict(dob_inertia_kgm2=10.0 * J)],
                         ids=["wrong-sign", "inertia/10", "inertia*10"])
def test_dob_with_a_wrong_model_is_bounded_by_its_limit(change):
    lim = 0.2
    p = dataclasses.replace(P_ONLY, pid_ki=0.05, dob_enabled=True, dob_limit=lim, **change)
    sig, rate = run(p, 4.0, dist=0.1)
    assert np.all(np.isfinite(sig["u"])) and np.all(np.abs(sig["u"]) <= 1.0)
    assert np.abs(sig["u_dob"]).max() <= lim
    assert np.all(np.isfinite(rate))
    if change.get("sign_dydu") == -1.0:  # positive feedback: runs into the bound
        assert np.abs(sig["u_dob"]).max() == lim


def test_identified_model_equal_to_the_nominal_gives_the_nominal_estimate():
    """``dob_model = "identified"``: with the identifier's weights set to the rigid-body model
    (and held: no training, ready at once) the observer computes what the nominal one does."""
    ys = P_ONLY.ident_y_scale
    g = TMAX * DT / J

    def preset(c):
        w = c.state["elevation"]["i_w"]
        w[:] = 0.0
        w[0] = g / ys  # a_0: y(k) = y(k-1) + g u(k-1), in the identifier's units
        w[P_ONLY.ident_order + 1] = -1.0  # b_1

    ident = dict(ident_train=False, ident_ready_min_train_s=0.0, ident_ready_threshold=1e9)
    nominal, _ = run(dataclasses.replace(P_ONLY, dob_enabled=True, **ident), 2.0, dist=0.1)
    identified, _ = run(dataclasses.replace(P_ONLY, dob_enabled=True, dob_model="identified",
                                            **ident), 2.0, dist=0.1, setup=preset)
    assert identified["ident_ready"][0] == 1.0
    assert np.abs(nominal["u_dob"]).max() > 0.05
    np.testing.assert_allclose(identified["u_dob"], nominal["u_dob"], atol=1e-9)

    def preset_double(c):  # the identified model is used: another gain, another estimate
        preset(c)
        c.state["elevation"]["i_w"][0] *= 2.0

    other, _ = run(dataclasses.replace(P_ONLY, dob_enabled=True, dob_model="identified",
                                       **ident), 2.0, dist=0.1, setup=preset_double)
    assert np.abs(other["u_dob"] - nominal["u_dob"]).max() > 0.01


def hull(t):
    return 0.02 * np.sin(2 * np.pi * 0.4 * t) + 0.005 * np.sin(2 * np.pi * 2.3 * t)


def command(t):
    """A tracking command: excitation of the identifier independent of the hull path."""
    return 0.1 * np.sin(2 * np.pi * 0.7 * t) + 0.05 * np.sin(2 * np.pi * 1.9 * t)


def test_model_set_ff_gain_converges_to_the_offline_value():
    """A plant whose bearing damping (``bv``, on the rate relative to the hull) is the only hull
    path: the gain the identified model sets cancels it, ``bv / torque_max`` as the sampled
    plant gives it (ratio of its hull and command input gains)."""
    bv = 3400.0
    _, b, _, _, _ = cont2discrete((np.array([[-bv / J]]), np.array([[TMAX / J, bv / J]]),
                                   np.eye(1), np.zeros((1, 2))), DT)
    offline = b[0, 1] / b[0, 0]
    p = dataclasses.replace(P_ONLY, pid_ki=0.05, ff_enabled=True, ff_from_model=True,
                            ident_friction_term=False)  # the plant has no Coulomb friction
    sig, _ = run(p, 60.0, bv=bv, hull=hull, command=command)
    kff = sig["ff_gain_applied"]
    ready = sig["ident_ready"] > 0.5
    assert np.all(kff[~ready] == 0.0) and ready[-1]  # no model, no feed-forward
    last = np.mean(kff[-10000:])
    assert abs(last - offline) < 0.05 * offline, (last, offline)
    np.testing.assert_allclose(sig["u_ff"], -kff * hull(DT * np.arange(len(kff))))


def test_fixed_ff_gain_is_reported_and_blocks_are_off_by_default():
    p = AxisParams.elevation()
    assert not p.dob_enabled and not p.ff_from_model and not p.ff_enabled
    sig, _ = run(dataclasses.replace(P_ONLY, ff_enabled=True, ff_gain=0.3), 0.2,
                 hull=lambda t: 0.01)
    assert np.all(sig["ff_gain_applied"] == 0.3) and np.all(sig["u_dob"] == 0.0)


def test_dob_parameters_are_checked():
    with pytest.raises(ValueError, match="dob_model"):
        AxisParams.elevation(dob_model="exact")
    with pytest.raises(ValueError, match="dob_limit"):
        AxisParams.elevation(dob_limit=-0.1)
    with pytest.raises(ValueError, match="dob_cutoff_hz"):
        AxisParams.elevation(dob_cutoff_hz=0.0)
    with pytest.raises(ValueError, match="dob_order"):
        AxisParams.elevation(dob_order=0)
