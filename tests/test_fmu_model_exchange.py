"""Model-exchange FMUs as plants: CVode / Euler / RK4 between periods, time and state events."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support_fmu import build_fmu

from cosim.fmu_plant import FmuPlant

G, H0, E = 9.81, 1.0, 0.8
T_HIT = math.sqrt(2 * H0 / G)  # first impact of a mass dropped from rest


def _plant(version: int, solver: str, **params) -> FmuPlant:
    plant = FmuPlant({"fmu": str(build_fmu(f"bounce{version}")), "solver": solver,
                      "parameters": params})
    plant.configure(["f"], ["h", "v"])
    plant.activate(0.0)
    return plant


def _run(plant: FmuPlant, n: int, force: float = 0.0, k0: int = 0) -> np.ndarray:
    out = np.zeros((n, 2))
    for k in range(n):
        plant.write(np.array([force]))
        plant.advance((k0 + k) * 1e-3, 1e-3)
        plant.read(out[k])
    return out


# analytic accuracy of the located impact per solver: CVode to its tolerance, RK4 exactly
# (the motion is a parabola), Euler to its first-order error with 0.1 ms steps
@pytest.mark.parametrize("solver,tol", [("cvode", 2e-6), ("rk4", 1e-9), ("euler", 1e-4)])
@pytest.mark.parametrize("version", [2, 3])
def test_state_event_at_the_analytic_time(version, solver, tol):
    plant = _plant(version, solver)
    assert plant.interface == "me"  # the FMU has no co-simulation interface: the default
    try:
        y = _run(plant, 1000)
        events = [t for t, kind in plant.me_events if kind == "state"]
        assert events and abs(events[0] - T_HIT) < tol
        # after the bounce the mass rises with e times the impact speed
        v_hit = G * T_HIT
        t = 1.0
        expected_v = E * v_hit - G * (t - T_HIT)
        assert y[-1, 1] == pytest.approx(expected_v, abs=50 * tol * G + 1e-9)
        assert plant.summary()["me_events"] >= 1 and "ME, " + solver in plant.report()
    finally:
        plant.close()


@pytest.mark.parametrize("version", [2, 3])
def test_time_event_inside_a_period(version):
    plant = _plant(version, "cvode", kick_at_s=0.1005, kick_v=2.0)
    try:
        y = _run(plant, 200)
        assert (0.1005, "time") in [(round(t, 9), k) for t, k in plant.me_events]
        # v = -g t before the kick, -g t + 2 after it; period 100 ends at 0.101 s
        assert y[99, 1] == pytest.approx(-G * 0.100, rel=1e-6)
        assert y[100, 1] == pytest.approx(-G * 0.101 + 2.0, rel=1e-6)
    finally:
        plant.close()


@pytest.mark.parametrize("version", [2, 3])
def test_inputs_act_between_events(version):
    plant = _plant(version, "cvode")
    try:
        y = _run(plant, 100, force=G)  # the force holds the mass up
        np.testing.assert_allclose(y[:, 0], H0, atol=1e-9)
        assert plant.me_events == [(0.0, "set")] or plant.me_events == []
    finally:
        plant.close()


def test_tunable_parameter_set_in_event_mode():
    plant = _plant(2, "cvode")
    try:
        _run(plant, 10)
        plant.set_value("e", 0.5)
        assert plant.get_value("e") == 0.5 and plant.me_events[-1][1] == "set"
        assert plant.me_events[-1][0] == pytest.approx(0.01)
        y = _run(plant, 10, k0=10)
        assert y[-1, 1] == pytest.approx(-G * 0.02, rel=1e-6)
    finally:
        plant.close()


def test_co_simulation_fmu_refuses_me_fast_path_only_for_me():
    plant = _plant(3, "rk4")
    try:
        assert plant.fast_context(np.zeros(16), 1, 3) is None  # ME: the protocol path
    finally:
        plant.close()
