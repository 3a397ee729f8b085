"""The freeze timer: it counts from the compensator's first training step, however briefly the
network trains, and never freezes late."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from cosim.freeze_timer import FreezeTimer

H = 1e-3


def drive(timer, trained, enabled_from=0, n=4000):
    """Call ``timer`` as the master does (every ``timer.every`` periods); ``trained`` is the
    set of periods in which the compensator trained, ``enabled_from`` the period from which
    it is on. Returns the events with the period they fired at."""
    params = {"elevation": SimpleNamespace(friction_enabled=enabled_from == 0)}
    master = SimpleNamespace(rate_hz=1.0 / H, h=H, axes=["elevation"],
                             signal_names=[("u", "friction_training")],
                             controller=SimpleNamespace(params=params))
    timer.start(master)
    out, k = [], 0
    while k < n:
        params["elevation"].friction_enabled = k > enabled_from or enabled_from == 0
        sig = np.array([[0.0, 1.0 if k - 1 in trained else 0.0]])
        out += [(k, e) for e in timer.exchange(k, k * H, np.zeros(1), sig)]
        k += timer.every
    return out


@pytest.mark.parametrize("first", [1234, 1201, 1249, 7])
def test_a_single_training_step_between_checks_starts_the_count(first):
    # the network trains only below its activation speed: here in one period, then later
    trained = {first, first + 500}
    (k, ev), = drive(FreezeTimer(1.0), trained)
    assert ev.target == "elevation.freeze" and ev.value is True and ev.origin == "freeze"
    # the last check (every 50 periods from the start) before start + 1 s, never after it
    start = first * H
    assert start + 1.0 - 0.05 - 1e-9 <= k * H <= start + 1.0 + 1e-12


def test_switched_on_between_looks_it_counts_from_the_look_before():
    # a hand-over switches the compensator on at period 1230 and it trains at once (the RLS
    # curve); the timer looked at 1200 with it still off: it counts from there, not later
    (k, ev), = drive(FreezeTimer(1.0, scope="friction"), set(range(1230, 4000)),
                     enabled_from=1230)
    assert (ev.target, ev.value, ev.option) == ("elevation.freeze_friction", True,
                                               "freeze_friction")
    assert 1.2 + 1.0 - 0.05 - 1e-9 <= k * H <= 1.2 + 1.0 + 1e-12  # within 1 s of 1.23 s, from 1.2 s


def test_no_training_no_freeze_and_bad_arguments():
    assert drive(FreezeTimer(1.0), set()) == []
    with pytest.raises(ValueError, match="after_s"):
        FreezeTimer(-1.0)
    with pytest.raises(ValueError, match="scope"):
        FreezeTimer(1.0, scope="gains")
