"""Every FMI variable type, FMI 3.0 arrays and structural parameters through the fmu plant."""

from __future__ import annotations

import numpy as np
import pytest
from support_fmu import build_fmu

from cosim.errors import PlantConfigError, PlantError
from cosim.fmi import FmuArchive, VariableTable
from cosim.fmu_plant import FmuPlant


@pytest.fixture(scope="module")
def fmus():
    return {n: build_fmu(n) for n in ("types2", "types3", "arrays3", "units2")}


def _run_one_step(plant, inputs, u=3.0):
    plant.configure(inputs, plant.output_names)
    plant.activate(0.0)
    out = np.zeros(len(plant.output_names))
    plant.write(np.full(len(inputs), u))
    plant.advance(0.0, 1e-3)
    plant.read(out)
    return dict(zip(plant.output_names, out, strict=True))


def test_fmi2_every_type_as_parameter_and_output(fmus):
    plant = FmuPlant({"fmu": str(fmus["types2"]), "parameters": {
        "gain": 2.0, "n_teeth": 7, "gear": "Low", "flag": True, "label": "xyz"}})
    assert plant.output_names == ["r_out", "y", "i_out", "e_out", "b_out"]
    assert plant.summary()["not_recorded"] == ["s_out"]
    try:
        y = _run_one_step(plant, ["u"])
        assert y == {"r_out": 4.0, "y": 2.0 * 3.0 + 1e-3, "i_out": 8.0, "e_out": 1.0,
                     "b_out": 0.0}
        assert plant.start_value("n_teeth") == 7.0 and plant.start_value("gear") == 1.0
        plant.set_value("gear", 2.0)  # events carry numbers: an item's value
        assert plant.get_value("e_out") == 2.0
    finally:
        plant.close()


def test_fmi3_every_type_as_parameter_and_output(fmus):
    params = {"f64_par": 2.0, "f32_par": 0.5, "i8_par": -128, "u8_par": 255, "i16_par": -2,
              "u16_par": 65535, "n_teeth": 7, "u32_par": 2**32 - 1, "i64_par": -2**40,
              "u64_par": 2**64 - 1, "flag": True, "gear": 1, "label": "xyz", "blob": "ff00"}
    plant = FmuPlant({"fmu": str(fmus["types3"]), "parameters": params})
    assert plant.summary()["not_recorded"] == ["s_out", "bin_out"]
    try:
        y = _run_one_step(plant, ["u"])
        assert y["f64_out"] == 4.0 and y["f32_out"] == 0.5 and y["i8_out"] == -128
        assert y["u8_out"] == 255 and y["u16_out"] == 65535 and y["i32_out"] == 7
        assert y["u32_out"] == 2**32 - 1 and y["i64_out"] == -2**40
        assert y["u64_out"] == float(2**64 - 1) and y["b_out"] == 0.0 and y["e_out"] == 1.0
        assert y["y"] == 2.0 * 3.0 + 1e-3
        assert plant.fast_context(np.zeros(64), 1, 30) is None  # mixed types: protocol path
    finally:
        plant.close()


@pytest.mark.parametrize("name,value,expected", [
    ("n_teeth", 1.5, "plant.parameters.n_teeth: expected an integer (Int32), found number 1.5"),
    ("n_teeth", True, "expected an integer (Int32), found boolean true"),
    ("u8_par", 300, "expected an integer in 0..255 (UInt8), found 300"),
    ("i8_par", -129, "expected an integer in -128..127 (Int8), found -129"),
    ("flag", 1, "expected true or false (Boolean), found integer 1"),
    ("gear", "Middle", "expected one of 'Low', 'High' (Enumeration), found string 'Middle'"),
    ("gear", 3, "expected an item of Low = 1, High = 2 (Enumeration), found 3"),
    ("label", 5, "expected a string (String), found integer 5"),
    ("f64_par", "fast", "expected a number (Float64), found string 'fast'"),
    ("f64_par", [1.0], "expected a number (Float64), found a list of 1"),
    ("f64_out", 1.0, "has causality 'output', expected a parameter or an input"),
])
def test_fmi3_parameter_values_are_type_checked(fmus, name, value, expected):
    with pytest.raises(PlantConfigError) as exc:
        FmuPlant({"fmu": str(fmus["types3"]), "parameters": {name: value}})
    assert expected in str(exc.value)
    assert exc.value.path == f"plant.parameters.{name}"


def test_fmi2_parameter_values_are_type_checked_and_all_reported(fmus):
    with pytest.raises(PlantConfigError) as exc:
        FmuPlant({"fmu": str(fmus["types2"]), "parameters": {"n_teeth": 1.5, "gear": "Hi"}})
    msg = str(exc.value)
    assert "plant.parameters.n_teeth: expected an integer (Integer), found number 1.5" in msg
    assert "plant.parameters.gear: expected one of 'Low', 'High'" in msg
    assert "(closest: 'High')" in msg


def test_event_values_are_checked_by_type(fmus):
    plant = FmuPlant({"fmu": str(fmus["types3"])})
    assert plant.check_value("n_teeth", 3.0) is None  # an integral number is fine for events
    assert "expected an integer (Int32), found number 2.5" in plant.check_value("n_teeth", 2.5)
    assert "cannot be changed during a run" in plant.check_value("u8_par", 1)
    assert plant.check_value("gear", "High") is None
    plant.configure(["u"], ["y"])
    plant.activate(0.0)
    with pytest.raises(PlantError, match="n_teeth: expected an integer"):
        plant.set_value("n_teeth", 2.5)
    plant.close()


def test_mapped_signals_must_be_real(fmus):
    plant = FmuPlant({"fmu": str(fmus["types2"])})
    with pytest.raises(PlantConfigError) as exc:
        plant.configure(["u"], ["i_out"], {"i_out": "plant.mapping.elevation.feedback"})
    assert exc.value.path == "plant.mapping.elevation.feedback"
    assert "has type Integer, expected a Real (Float64)" in str(exc.value)
    plant.close()


def test_fmi3_arrays_follow_the_structural_parameter(fmus):
    plant = FmuPlant({"fmu": str(fmus["arrays3"]),
                      "parameters": {"n": 5, "k": [1, 2, 3, 4, 5.5], "scale": 2.0}})
    assert plant.output_names == ["y[0]", "y[1]", "y[2]", "y[3]", "y[4]", "A[0,0]", "A[0,1]",
                                  "A[1,0]", "A[1,1]", "w"]
    assert plant.input_names == ["u[0]", "u[1]"]
    assert plant.start_value("k[4]") == 5.5 and plant.start_value("u[1]") == 0.0
    try:
        y = _run_one_step(plant, ["u[1]"])
        t = 1e-3
        np.testing.assert_allclose([y[f"y[{i}]"] for i in range(5)],
                                   2.0 * np.array([1, 2, 3, 4, 5.5]) * (1 + t))
        assert [y["A[0,0]"], y["A[0,1]"], y["A[1,0]"], y["A[1,1]"]] == [t, 1 + t, 10 + t, 11 + t]
        assert y["w"] == 6.0  # u[0] keeps its start, u[1] = 3
        plant.set_value("k[2]", 10.0)
        assert plant.get_value("y[2]") == pytest.approx(2.0 * 10.0 * (1 + t))
        assert plant.summary()["structural_parameters"] == {"n": 5}
    finally:
        plant.close()


def test_fmi3_array_names_and_sizes_are_checked(fmus):
    path = str(fmus["arrays3"])
    with pytest.raises(PlantConfigError, match=r"expected 3 values for the array 'k' \(shape"):
        FmuPlant({"fmu": path, "parameters": {"k": [1.0, 2.0]}})
    with pytest.raises(PlantConfigError, match="element 1: expected a number"):
        FmuPlant({"fmu": path, "parameters": {"k": [1.0, "x", 3.0]}})
    with pytest.raises(PlantConfigError, match="expected an integer in 0..18446744073709551615"):
        FmuPlant({"fmu": path, "parameters": {"n": -1}})
    plant = FmuPlant({"fmu": path, "parameters": {"k[0]": 4.0}})
    assert plant.start_value("k[0]") == 4.0
    assert "'y[3]' is out of range: 'y' has shape (3,) (indices start at 0)" in \
        plant.table.check_role("y[3]", "output")
    assert "address an element as y[i] (0-based)" in plant.table.check_role("y", "output")
    plant.close()


def test_variable_table_elements_row_major():
    md = FmuArchive.open(build_fmu("arrays3")).model_description
    table = VariableTable(md, {"n": 2})
    assert table.element_names("output") == ["y[0]", "y[1]", "A[0,0]", "A[0,1]", "A[1,0]",
                                             "A[1,1]", "w"]
    assert table.resolve("A[1, 0]").index == 2 and table.resolve("A[1,0]").name == "A[1,0]"


def test_units_plant_declares_its_units(fmus):
    plant = FmuPlant({"fmu": str(fmus["units2"])})
    md = plant.archive.model_description
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert units["deg/s"].factor == pytest.approx(np.pi / 180) and units["deg/s"].rad == 1
    assert units["degC"].offset == 273.15 and units["degC"].K == 1
    assert plant.table.by_name["rate_dps"].unit == "deg/s"
    try:
        y = _run_one_step(plant, ["u"], u=1.0)
        assert y["rate_dps"] == pytest.approx(60.0 * (1 - np.exp(-1e-3 / 0.05)))
        assert y["motor_temp"] == pytest.approx(20.0 + y["rate_dps"] / 10)
    finally:
        plant.close()
