"""Misbehaving FMUs: each refused or stopped with its own one-line message, nothing left behind."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
from support_fmu import build_fmu, rezip

from cosim.errors import ConfigError, PlantError
from cosim.fmu_plant import FmuPlant

pytestmark = pytest.mark.usefixtures("no_leftovers")


def _refused(path: Path) -> str:
    with pytest.raises(ConfigError) as exc:
        FmuPlant({"fmu": str(path)})
    assert exc.value.path == "plant.fmu"
    msg = str(exc.value)
    assert "\n" not in msg and "Traceback" not in msg
    return msg


def test_not_a_zip(tmp_path):
    p = tmp_path / "plant.fmu"
    p.write_text("hello")
    assert _refused(p) == "plant.fmu: plant.fmu is not an FMU: not a zip archive"


def test_no_model_description(tmp_path):
    p = tmp_path / "empty.fmu"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("binaries/linux64/x.so", b"")
    assert "has no modelDescription.xml at the top level" in _refused(p)


def test_malformed_xml(tmp_path):
    p = rezip(build_fmu("types2"), tmp_path / "bad.fmu",
              replace={"modelDescription.xml": b"<fmiModelDescription fmiVersion='2.0'><oops>"})
    msg = _refused(p)
    assert "modelDescription.xml is not well-formed XML" in msg and "line 1" in msg


def test_fmi1_is_refused_by_name(tmp_path):
    xml = b'<fmiModelDescription fmiVersion="1.0" modelName="Old" modelIdentifier="Old" ' \
          b'guid="{x}"><ModelVariables/></fmiModelDescription>'
    p = rezip(build_fmu("types2"), tmp_path / "old.fmu", replace={"modelDescription.xml": xml})
    assert _refused(p).endswith("FMI 1.0 is not supported; export FMI 2.0 or 3.0")


@pytest.mark.parametrize("entry,why", [("../evil.txt", "a '..' component"),
                                       ("/tmp/evil.txt", "an absolute path"),
                                       ("resources/../../evil.txt", "a '..' component")])
def test_unsafe_entries_are_refused_before_extraction(tmp_path, entry, why):
    work = tmp_path / "work"
    work.mkdir()
    p = rezip(build_fmu("types2"), work / "evil.fmu", add={entry: b"x"})
    assert f"archive entry {entry!r} has {why}; refusing to extract it" in _refused(p)
    assert not (tmp_path / "evil.txt").exists() and not Path("/tmp/evil.txt").exists()


def test_binaries_only_for_other_platforms(tmp_path):
    src = build_fmu("types2")
    with zipfile.ZipFile(src) as z:
        lib = z.read("binaries/linux64/Types2.so")
    p = rezip(src, tmp_path / "foreign.fmu", replace={"binaries/linux64/Types2.so": None},
              add={"binaries/win64/Types2.dll": lib, "binaries/darwin64/Types2.dylib": lib})
    assert _refused(p).endswith("has no binary for this platform (linux64); it has binaries "
                                "for darwin64, win64")


def test_binary_that_fails_to_load():
    msg = None
    plant = FmuPlant({"fmu": str(build_fmu("unloadable2"))})
    with pytest.raises(ConfigError) as exc:
        plant.configure([], [])
    msg = str(exc.value)
    assert "cannot load its binary Unloadable2.so" in msg
    assert "undefined symbol: turret_cosim_missing_function" in msg and "\n" not in msg
    plant.close()


@pytest.mark.parametrize("name,token", [("types2", "guid"), ("types3", "instantiationToken")])
def test_instantiation_token_mismatch(tmp_path, name, token):
    src = build_fmu(name)
    with zipfile.ZipFile(src) as z:
        xml = z.read("modelDescription.xml").decode()
    xml = xml.replace(f'{token}="{{{name}-test}}"', f'{token}="{{someone-else}}"')
    p = rezip(src, tmp_path / "token.fmu", replace={"modelDescription.xml": xml.encode()})
    plant = FmuPlant({"fmu": str(p)})
    with pytest.raises(ConfigError) as exc:
        plant.configure([], [])
    msg = str(exc.value)
    assert "the FMU refused to instantiate (instantiate returned NULL" in msg
    assert "wrong " in msg and "{someone-else}, this binary is" in msg  # the FMU's own log
    plant.close()


def _status_plant(version: int, **params) -> FmuPlant:
    plant = FmuPlant({"fmu": str(build_fmu(f"status{version}")), "parameters": params})
    plant.configure(["u"], ["y"])
    plant.activate(0.0)
    return plant


def _steps(plant: FmuPlant, n: int) -> None:
    out = np.zeros(1)
    for k in range(n):
        plant.read(out)
        plant.write(np.ones(1))
        plant.advance(k * 1e-3, 1e-3)


@pytest.mark.parametrize("status,word", [(2, "discarded the step"), (3, "returned Error"),
                                         (4, "returned Fatal")])
@pytest.mark.parametrize("version", [2, 3])
def test_error_statuses_show_the_formatted_log(version, status, word):
    plant = _status_plant(version, fail_at_s=0.01, fail_status=status)
    with pytest.raises(PlantError) as exc:
        _steps(plant, 100)
    msg = str(exc.value)
    assert msg.startswith("t = 0.01 s: FMU doStep") and word in msg
    assert "solver diverged at t = 0.01 s (code 42" in msg  # printf arguments formatted
    assert "%" not in msg
    plant.deactivate()
    plant.close()


@pytest.mark.parametrize("version", [2, 3])
def test_warnings_are_counted_and_the_first_shown_once(version):
    plant = _status_plant(version, warn_at_s=0.05)
    _steps(plant, 100)
    assert plant.warnings == 50
    first = plant.summary()["first_warning"]
    assert first.startswith("doStep at t = 0.05 s: [Warning]")
    assert "slow convergence at t = 0.050 s" in first
    assert plant.report().count("slow convergence") == 1 and "50 FMU warnings" in plant.report()
    plant.close()


@pytest.mark.parametrize("version", [2, 3])
def test_nan_output_is_caught_in_its_period(version):
    plant = _status_plant(version, nan_at_s=0.02)
    with pytest.raises(PlantError) as exc:
        _steps(plant, 100)
    assert str(exc.value) == ("t = 0.021 s: non-finite plant output 'plant.y' (nan) after the "
                              "FMU's step")
    plant.close()


@pytest.mark.parametrize("version, how", [
    (3, "the FMU requested termination (terminateSimulation)"),
    (2, "the FMU terminated the simulation (fmi2Terminated)")], ids=["fmi3", "fmi2"])
def test_fmu_ends_the_simulation(version, how):
    plant = _status_plant(version, terminate_at_s=0.03)
    with pytest.raises(PlantError) as exc:
        _steps(plant, 100)
    msg = str(exc.value)
    assert msg.startswith(f"t = 0.03 s: {how}")
    assert "end of the test track reached at t = 0.03 s" in msg
    plant.close()


def test_wrong_interface_and_solver_are_config_errors():
    with pytest.raises(ConfigError, match="has no model-exchange interface"):
        FmuPlant({"fmu": str(build_fmu("types2")), "interface": "me"})
    with pytest.raises(ConfigError, match="plant.solver: expected one of cvode, euler, rk4"):
        FmuPlant({"fmu": str(build_fmu("bounce2")), "solver": "dopri"})
    with pytest.raises(ConfigError, match="plant.rel_tol: expected a number >= 0"):
        FmuPlant({"fmu": str(build_fmu("bounce2")), "rel_tol": "tight"})
