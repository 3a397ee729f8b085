"""The friction guard's gain and clamp in the compiled step (docs/controller.md, reading 17)."""

from __future__ import annotations

import dataclasses

import numpy as np

from controller import AxisParams, MultiAxisController


def _drive(params: AxisParams, steps: int = 3000):
    """A stuck-slip-like input: the relative rate below the activation speed, a rate error."""
    ctrl = MultiAxisController({"elevation": params}, dt=1e-3, seed=3)
    names = ctrl.signal_names["elevation"]
    rows = []
    for k in range(steps):
        v = 0.01 * np.sin(2 * np.pi * 0.5 * k * 1e-3)
        meas = np.array([[0.0, v, v, 0.0, 0.0]])
        ctrl.step(meas)
        rows.append(ctrl.signals[0].copy())
    return np.array(rows), names, ctrl


def test_guard_applies_nothing_before_the_identifier_is_ready():
    sig, names, _ = _drive(AxisParams.elevation(friction_guard=True))
    i = names.index
    assert np.all(sig[:, i("ident_ready")] == 0.0)  # the rate stays below the identifier's
    assert np.all(sig[:, i("friction_guard_gain")] == 0.0)
    assert np.all(sig[:, i("u_friction")] == 0.0)
    thesis, _, _ = _drive(AxisParams.elevation())
    assert np.any(thesis[:, i("u_friction")] != 0.0)  # the thesis' version applies its output


def test_guard_gain_stays_in_unit_range_and_clamp_holds():
    p = AxisParams.elevation(friction_guard=True, ident_ready_threshold=1e9,
                             ident_ready_min_train_s=0.0, ident_activation_speed=0.0)
    sig, names, ctrl = _drive(p, 6000)
    i = names.index
    g = sig[:, i("friction_guard_gain")]
    assert np.all((g >= 0.0) & (g <= 1.0))
    assert g.max() > 0.1  # the guard did apply the compensation here
    assert np.all(np.diff(g) <= p.friction_guard_slew * 1e-3 + 1e-15)  # rises at most so fast
    w = ctrl.state["elevation"]["i_w"]
    r = p.ident_order
    level = abs(w[2 * r + 1]) / abs(w[: r + 1].sum())
    assert np.all(np.abs(sig[-100:, i("friction_estimate")]) <= level + 1e-12)


def test_guard_off_is_the_thesis_compensator():
    a, names, _ = _drive(AxisParams.elevation())
    b, _, _ = _drive(dataclasses.replace(AxisParams.elevation(), friction_guard=False,
                                         friction_guard_level=0.5, friction_guard_slew=3.0))
    cols = [j for j, n in enumerate(names) if n != "friction_guard_gain"]
    assert np.array_equal(a[:, cols], b[:, cols])


def test_guard_applies_the_confidence_bound_of_its_ratio():
    """The gain is the least-squares ratio less ``friction_guard_z`` standard errors: with a
    bound far beyond any fit's confidence nothing is applied where the raw ratio applies."""
    kw = dict(friction_guard=True, ident_ready_threshold=1e9, ident_ready_min_train_s=0.0,
              ident_activation_speed=0.0)
    raw, names, _ = _drive(AxisParams.elevation(friction_guard_z=0.0, **kw), 6000)
    strict, _, _ = _drive(AxisParams.elevation(friction_guard_z=1e6, **kw), 6000)
    i = names.index("friction_guard_gain")
    assert raw[:, i].max() > 0.1
    assert np.all(strict[:, i] == 0.0)
