"""Declared units at the mapping: dimension checks and the conversion to the controller's."""

from __future__ import annotations

import math

import pytest

from cosim.plant import PlantBase
from cosim.scenario import in_controller_units
from cosim.scenario_spec import MappedSignal
from cosim.units import Unit, conversion

DEG = math.pi / 180.0
DPS = Unit("deg/s", (0, 0, -1, 0, 0, 0, 0, 1), DEG, 0.0)
KNM = Unit("kN.m", (1, 2, -2, 0, 0, 0, 0, 0), 1000.0, 0.0)


class UnitPlant(PlantBase):
    units = {"los_rate_dps": DPS, "torque_knm": KNM, "v": Unit("m/s", (0, 1, -1, 0, 0, 0, 0, 0))}

    def unit(self, name):
        return self.units.get(name)


def test_rates_in_deg_per_s_become_rad_per_s():
    assert conversion("gyro", DPS) == (DEG, 0.0)
    assert conversion("gyro", Unit("1/s", (0, 0, -1, 0, 0, 0, 0, 0))) == (1.0, 0.0)
    assert conversion("gyro", None) == (1.0, 0.0)
    assert conversion("gyro", Unit("rad/s")) == (1.0, 0.0)  # a name without a base unit


def test_a_unit_of_another_dimension_is_refused():
    with pytest.raises(ValueError, match="not a rad/s quantity"):
        conversion("gyro", Unit("m/s", (0, 1, -1, 0, 0, 0, 0, 0)))
    with pytest.raises(ValueError, match="not a N.m quantity"):
        conversion("friction_torque", DPS)


def test_declared_unit_and_explicit_gain_compose():
    plant = UnitPlant()
    e = MappedSignal("gyro", "plant.mapping.elevation.gyro", name="los_rate_dps", gain=-1.0,
                     offset=0.1)
    c = in_controller_units(e, plant)
    assert c.gain == pytest.approx(-DEG) and c.offset == pytest.approx(0.1)
    # 10 deg/s on the plant -> -(10 deg/s in rad/s) + 0.1 for the controller
    assert c.gain * 10.0 + c.offset == pytest.approx(-10 * DEG + 0.1)


def test_actuator_gain_gives_si_which_the_declared_unit_turns_into_the_plants():
    plant = UnitPlant()
    u = MappedSignal("u", "plant.mapping.elevation.u", name="torque_knm", gain=10000.0)
    c = in_controller_units(u, plant)
    assert c.gain * 1.0 + c.offset == pytest.approx(10.0)  # u = 1 -> 10 kN.m


def test_wrong_dimension_names_the_mapping_key():
    from cosim.errors import PlantConfigError

    e = MappedSignal("hull_rate", "plant.mapping.traverse.hull_rate", name="v")
    with pytest.raises(PlantConfigError) as exc:
        in_controller_units(e, UnitPlant())
    assert exc.value.path == "plant.mapping.traverse.hull_rate"
    assert "'v'" in str(exc.value) and "m/s" in str(exc.value)


def _units_run(tmp_path, gyro: str):
    import numpy as np
    from support_fmu import build_fmu
    from support_runs import write_scenario

    from cosim.cli import main
    from cosim.recording import load_run

    fmu = build_fmu("units2")
    cfg = write_scenario(tmp_path / "units.toml", f'fmu = "{fmu}"',
                         f'u = "u"\ngyro = {gyro}\nrel_rate = "rate_dps"')
    out = tmp_path / gyro.replace('"', "").replace(" ", "")[:12]
    assert main(["run", str(cfg), "--out", str(out), "-q"]) == 0
    run = load_run(out)
    return run, np.asarray(run.signals["plant.rate_dps"]), np.asarray(
        run.signals["elevation.error"]), np.asarray(run.signals["elevation.command"])


def test_a_plant_in_deg_per_s_is_controlled_in_rad_per_s(tmp_path):
    run, rate_dps, err, cmd = _units_run(tmp_path, '"rate_dps"')
    # the controller's error is the command minus the declared deg/s converted to rad/s
    assert err[5:] == pytest.approx(cmd[5:] - rate_dps[5:] * DEG, rel=1e-12, abs=1e-15)
    # and the loop settles the plant near the commanded 20 deg/s (it is a P loop on a lag)
    assert 5.0 < rate_dps[-1] < 20.0


def test_declared_unit_and_the_mappings_gain_both_apply(tmp_path):
    _, rate_dps, err, cmd = _units_run(tmp_path, '{ name = "rate_dps", gain = 0.5 }')
    assert err[5:] == pytest.approx(cmd[5:] - 0.5 * rate_dps[5:] * DEG, rel=1e-12, abs=1e-15)
