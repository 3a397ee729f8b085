"""The section on the PID output in the loop's copies of the PID: the emulator's virtual loop
and the friction guard's response loop drive the identified model with what the plant gets,
after the section (controller/identifier.py, controller/friction.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import controller
from cosim.loop_filter import lead, notch

DT = 1e-3


def closed_loop(section, seconds=30.0, switch_on_s=None):
    """A PI on a linear rate plant that the RLS identifier models exactly (no friction, no
    noise; its model is ready after about 15 s); the emulator's error e~ and the PID output per
    step from 20 s on, where the emulator runs. ``section``'s coefficients are set from the
    start, or switched on at ``switch_on_s`` as the loop designer does."""
    on = section is not None and switch_on_s is None
    p = controller.AxisParams.elevation(
        tuner_enabled=False, unbalance_enabled=False, friction_enabled=False,
        ident_enabled=True, ident_algorithm="rls", emulator_enabled=True,
        pid_kp=2.0, pid_ki=0.05, pid_kd=0.0, **(section.params() if on else {}))
    c = controller.MultiAxisController({"elevation": p}, DT)
    n = int(seconds / DT)
    t = np.arange(n) * DT
    cmd = 0.02 * (np.sin(2 * math.pi * 0.7 * t) + 0.5 * np.sin(2 * math.pi * 3.1 * t)
                  + 0.3 * np.sin(2 * math.pi * 11.0 * t))
    y = u = 0.0
    ee, up, ready = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        if switch_on_s is not None and k == int(switch_on_s / DT):
            for name, v in section.params().items():  # the designer's order: enabled last
                if name != "pid_filter_enabled":
                    c.set_option("elevation", name, v)
            c.set_option("elevation", "pid_filter_enabled", True)
        y = 0.995 * y + 0.004 * u  # rad/s per command unit
        u = c.step(np.array([[cmd[k], y, y, 0.0, 0.0]]))[0]
        ee[k] = c.signal("elevation", "emulator_error")
        up[k] = c.signal("elevation", "u_pid")
        ready[k] = c.signal("elevation", "ident_ready")
    k = int(20.0 / DT)
    assert ready[k:].all()
    return ee[k:], up[k:]


def rms(x):
    return float(np.sqrt(np.mean(x ** 2)))


@pytest.mark.parametrize("make", [lambda: notch(25.0, 0.1, 0.7, DT), lambda: lead(5.0, 3.0, DT)],
                         ids=["notch", "lead"])
def test_the_emulator_runs_the_section_of_the_real_loop(make):
    """On an exact model the emulator reproduces the loop: e~ stays at the level it has without
    a section (with the section left out of the emulator it was 10 to 36 % of the PID output)."""
    ee, up = closed_loop(None)
    assert 0.0 < rms(ee) < 1e-4 * rms(up)
    ee, up = closed_loop(make())
    assert 0.0 < rms(ee) < 1e-4 * rms(up)


def test_switching_the_section_on_mid_run_leaves_the_emulator_in_step():
    """Switched on mid-run, the emulator's copy of the section starts from the steady state of
    the emulator's PID output, as the real one does from the PID's."""
    ee, up = closed_loop(lead(5.0, 3.0, DT), switch_on_s=20.0)
    assert 0.0 < rms(ee) < 1e-4 * rms(up)
