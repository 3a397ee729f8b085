"""The friction guard's gain and clamp in the compiled step (docs/controller.md, reading 17)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller import AxisParams, MultiAxisController


def _drive(params: AxisParams, steps: int = 3000, amp: float = 0.01):
    """A stuck-slip-like input: a rate error, the relative rate below the activation speed
    (1 deg/s) at the default amplitude (0.01 rad/s), above it for part of each period at 0.03."""
    ctrl = MultiAxisController({"elevation": params}, dt=1e-3, seed=3)
    names = ctrl.signal_names["elevation"]
    rows = []
    for k in range(steps):
        v = amp * np.sin(2 * np.pi * 0.5 * k * 1e-3)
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
    sig, names, ctrl = _drive(p, 6000, 0.03)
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
    raw, names, _ = _drive(AxisParams.elevation(friction_guard_z=0.0, **kw), 6000, 0.03)
    strict, _, _ = _drive(AxisParams.elevation(friction_guard_z=1e6, **kw), 6000, 0.03)
    i = names.index("friction_guard_gain")
    assert raw[:, i].max() > 0.1
    assert np.all(strict[:, i] == 0.0)


@pytest.mark.parametrize("seed_speed", [None, 1.745e-3])  # the default, the matrix' 0.1 deg/s
def test_guard_seeds_the_compensation_with_the_identified_coulomb_friction(seed_speed):
    """With the network's output at 0, the full compensation is the identifier's Coulomb
    friction ``c tanh(v / friction_guard_seed_speed)``, ``c = w_off / sum a_i``, times the
    gain; the seed's shape is its own, not the network's input scale."""
    kw = {} if seed_speed is None else {"friction_guard_seed_speed": seed_speed}
    p = AxisParams.elevation(friction_guard=True, friction_train=False, ident_ready_threshold=1e9,
                             ident_ready_min_train_s=0.0, ident_activation_speed=0.0, **kw)
    ctrl = MultiAxisController({"elevation": p}, dt=1e-3, seed=3)
    st = ctrl.state["elevation"]
    st["f_w2"][:] = 0.0
    st["f_b2"][:] = 0.0
    i = ctrl.signal_names["elevation"].index
    r = p.ident_order
    seen, g = 0, 0.0  # the gain applies from the step after the one that judged it
    for k in range(6000):
        v = 0.03 * np.sin(2 * np.pi * 0.5 * k * 1e-3)
        w = st["i_w"].copy()  # the model the forward pass of this step uses
        ctrl.step(np.array([[0.0, v, v, 0.0, 0.0]]))
        sa = w[: r + 1].sum()
        c = w[2 * r + 1] / sa if sa != 0.0 else 0.0  # no model yet: nothing applied
        expected = g * c * np.tanh(v / p.friction_guard_seed_speed)
        assert ctrl.signals[0][i("friction_estimate")] == pytest.approx(expected, rel=1e-9,
                                                                       abs=1e-12)
        seen += g > 0.05 and abs(expected) > 1e-4
        g = ctrl.signals[0][i("friction_guard_gain")]
    assert seen > 100  # the seed was applied
