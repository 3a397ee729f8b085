"""The TurretPlant FMUs: build, packaging, exported symbols, validation, rebuild from sources."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmu_plants import build

CONTRACT_INPUTS = {
    "u_el": 0.0, "u_tr": 0.0, "speed_kmh": 10.0, "friction_scale_el": 1.0,
    "friction_scale_tr": 1.0, "inertia_scale_el": 1.0, "inertia_scale_tr": 1.0,
}
CONTRACT_PARAMETERS = (
    "terrain", "seed", "friction_el_nm", "friction_tr_nm", "max_torque_el_nm",
    "max_torque_tr_nm", "gun_mass_kg", "gun_cog_m", "gyro_noise_sigma_dps",
)
CONTRACT_OUTPUTS = (
    "gyro_el", "gyro_tr", "rel_rate_el", "rel_rate_tr", "rel_angle_el", "rel_angle_tr",
    "hull_rate_el", "hull_rate_tr", "accel_el", "friction_torque_el", "friction_torque_tr",
    "unbalance_torque_el", "motor_torque_el", "motor_torque_tr", "hull_bounce", "hull_pitch",
    "hull_roll", "hull_bounce_rate", "hull_pitch_rate", "hull_roll_rate", "hull_yaw_rate",
    "distance",
)
FMI_PLAIN = {
    2: ("fmi2Instantiate", "fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2GetFMUstate",
        "fmi2SerializeFMUstate", "fmi2FreeInstance"),
    3: ("fmi3InstantiateCoSimulation", "fmi3DoStep", "fmi3GetFloat64", "fmi3SetFloat64",
        "fmi3GetFMUState", "fmi3SerializeFMUState", "fmi3EnterStepMode", "fmi3FreeInstance"),
}


def _fmu(request, version: int) -> Path:
    return request.getfixturevalue(f"turret_fmu{version}")


def _binary(fmu: Path, tmp_path: Path) -> Path:
    with zipfile.ZipFile(fmu) as zf:
        so = [n for n in zf.namelist() if n.startswith("binaries/") and n.endswith(".so")]
        assert len(so) == 1, f"expected one Linux binary in {fmu.name}, found {so}"
        lib = tmp_path / "lib.so"
        lib.write_bytes(zf.read(so[0]))
    return lib


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} (binutils) is not installed: cannot inspect the shared library")
    return path


def _exported(fmu: Path, tmp_path: Path) -> set[str]:
    out = subprocess.run([_tool("nm"), "-D", "--defined-only", str(_binary(fmu, tmp_path))],
                         capture_output=True, text=True, check=True).stdout
    return {line.split()[-1] for line in out.splitlines() if " T " in line}


@pytest.mark.parametrize("version", [2, 3])
def test_exports_plain_fmi_names_only(request, tmp_path, version):
    symbols = _exported(_fmu(request, version), tmp_path)
    missing = [s for s in FMI_PLAIN[version] if s not in symbols]
    assert not missing, f"FMI {version} binary does not export {missing}"
    prefixed = sorted(s for s in symbols if f"_fmi{version}" in s)
    assert not prefixed, f"prefixed FMI names exported (importers cannot load them): {prefixed}"
    internal = sorted(s for s in symbols if not s.startswith(f"fmi{version}"))
    assert not internal, f"model internals leak out of the shared library: {internal}"


@pytest.mark.parametrize("version", [2, 3])
def test_binary_declares_the_math_library_it_uses(request, tmp_path, version):
    """A host that has not loaded libm itself (a plain C master) can still dlopen the FMU."""
    lib = _binary(_fmu(request, version), tmp_path)
    undefined = subprocess.run([_tool("nm"), "-D", "--undefined-only", str(lib)],
                               capture_output=True, text=True, check=True).stdout.split()
    undefined = {name.split("@")[0] for name in undefined}
    dynamic = subprocess.run([_tool("readelf"), "-d", str(lib)], capture_output=True, text=True,
                             check=True).stdout
    assert undefined & {"sin", "cos", "sincos", "exp", "floor"}
    assert "libm.so" in dynamic, "the binary uses libm but does not list it as NEEDED"


@pytest.mark.parametrize("version", [2, 3])
def test_interface_matches_the_contract(request, version):
    md = read_model_description(str(_fmu(request, version)))
    assert md.coSimulation.modelIdentifier == "TurretPlant"
    assert md.coSimulation.canGetAndSetFMUstate
    assert md.coSimulation.canSerializeFMUstate
    by_name = {v.name: v for v in md.modelVariables}
    for name, start in CONTRACT_INPUTS.items():
        assert by_name[name].causality == "input", name
        assert float(by_name[name].start) == start, name
    for name in CONTRACT_PARAMETERS:
        assert by_name[name].causality == "parameter", name
    for name in CONTRACT_OUTPUTS:
        assert by_name[name].causality == "output", name
    assert by_name["gyro_el"].unit == "rad/s"
    assert by_name["hull_bounce"].unit == "m"
    assert by_name["friction_torque_el"].unit == "N.m"


@pytest.mark.parametrize("version", [2, 3])
def test_sources_travel_inside_the_fmu(request, version):
    fmu = _fmu(request, version)
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
        md = read_model_description(str(fmu))
        listed = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
        if version == 3:
            assert "sources/buildDescription.xml" in names
            ET.fromstring(zf.read("sources/buildDescription.xml"))
        else:
            root = ET.fromstring(zf.read("modelDescription.xml"))
            assert [f.get("name") for f in root.findall("CoSimulation/SourceFiles/File")] == listed
    assert sorted(listed) == sorted(["turret_model.c", f"fmi{version}_cs.c"])
    for name in listed + ["turret_model.h", "turret_vars.h", "turret_guid.h"]:
        assert f"sources/{name}" in names, f"sources/{name} missing from {fmu.name}"


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_validates(request, version):
    problems = validate_fmu(str(_fmu(request, version)))
    assert problems == [], problems


def test_fmpy_cli_simulates_both_versions(turret_fmu2, turret_fmu3, tmp_path):
    for fmu in (turret_fmu2, turret_fmu3):
        out = tmp_path / f"{fmu.stem}.csv"
        proc = subprocess.run(
            [sys.executable, "-m", "fmpy", "simulate", str(fmu), "--stop-time", "0.5",
             "--output-file", str(out), "--output-variables", "hull_bounce", "accel_el",
             "--start-values", "terrain", "1", "speed_kmh", "30"],
            capture_output=True, text=True, timeout=120,
        )
        assert proc.returncode == 0, proc.stderr
        data = np.genfromtxt(out, delimiter=",", names=True)
        assert data["time"][-1] == pytest.approx(0.5)
        assert np.all(np.isfinite(data["accel_el"]))
        assert data["accel_el"][0] == pytest.approx(9.80665)


def test_rebuild_from_the_shipped_sources_gives_the_same_model(turret_fmu3, tmp_path):
    """An importer that only has the FMU rebuilds it with FMPy and gets identical results."""
    from fmpy import extract
    from fmpy.util import create_zip_archive

    unzipdir = Path(extract(str(turret_fmu3), unzipdir=str(tmp_path / "x")))
    shutil.rmtree(unzipdir / "binaries")
    with open(tmp_path / "cmake.log", "w") as log:  # keep CMake's chatter out of the report
        proc = subprocess.run(
            [sys.executable, "-c",
             "import sys; from fmpy.build import build_platform_binary as b; b(sys.argv[1])",
             str(unzipdir)], stdout=log, stderr=subprocess.STDOUT, timeout=300,
        )
    assert proc.returncode == 0, (tmp_path / "cmake.log").read_text()
    rebuilt = tmp_path / "rebuilt.fmu"
    create_zip_archive(str(rebuilt), str(unzipdir))
    kw = dict(stop_time=0.3, output_interval=1e-3, start_values={"terrain": 1, "speed_kmh": 40},
              output=["hull_pitch_rate", "gyro_el"])
    a = simulate_fmu(str(turret_fmu3), **kw)
    b = simulate_fmu(str(rebuilt), **kw)
    np.testing.assert_array_equal(a["hull_pitch_rate"], b["hull_pitch_rate"])
    np.testing.assert_array_equal(a["gyro_el"], b["gyro_el"])


def test_export_cli_writes_one_fmu_per_version(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "fmu_plants", "build", "--out", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    files = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert files == ["TurretPlant_fmi2.fmu", "TurretPlant_fmi3.fmu"]
    assert read_model_description(str(tmp_path / "out" / files[1])).fmiVersion == "3.0"


def test_cache_is_keyed_by_the_sources_and_safe_for_concurrent_builds(tmp_path):
    """Two processes building into an empty cache at once both get a valid FMU."""
    env_code = (
        "import os, sys; os.environ['TURRET_COSIM_CACHE'] = sys.argv[1]; "
        "from fmu_plants.build import ensure_built; print(ensure_built(2))"
    )
    cache = tmp_path / "cache"
    procs = [subprocess.Popen([sys.executable, "-c", env_code, str(cache)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [p.communicate(timeout=300) for p in procs]
    for p, (_out, err) in zip(procs, results, strict=True):
        assert p.returncode == 0, err
    paths = {out.strip() for out, _ in results}
    assert len(paths) == 1
    fmu = Path(paths.pop())
    assert build.source_hash()[:16] in fmu.parent.name
    assert validate_fmu(str(fmu)) == []
    leftovers = [p.name for p in fmu.parent.iterdir() if p.name.startswith(".build-")]
    assert leftovers == [], f"temporary build directories left behind: {leftovers}"


def test_model_description_is_generated_from_the_c_variable_list():
    names = [v.name for v in build.variables()]
    assert len(names) == len(set(names)), "duplicate variable names in turret_vars.h"
    # every X item the C compiler sees is parsed (the per-axis macro expands to several)
    probe = '#include "turret_vars.h"\nTURRET_REALS(X)\nTURRET_INTS(X)\n'
    expanded = subprocess.run([os.environ.get("CC", "cc"), "-E", "-P", "-x", "c", "-I",
                               str(build.SRC_DIR), "-"], input=probe, capture_output=True,
                              text=True, check=True).stdout
    assert expanded.count("X(") == len(names)
    md2 = build.model_description(2)
    for v in build.variables():
        assert f'name="{v.name}" valueReference="{v.value_reference}"' in md2
