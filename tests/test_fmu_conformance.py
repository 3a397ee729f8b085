"""The FMI conformance table of docs/fmus.md: the cells that the other FMU test files leave open.

Each test runs an FMU of ``tests/fmus/`` built for the feature: ``units3`` (FMI 3.0 units at the
mapping), ``crash3`` (a binary that crashes), ``unloadable3`` (a binary that does not load),
``sysint3`` with ``sysgain3`` (an SSP of FMI 3.0 components), ``tunable3`` (a strict FMU that
counts a tunable parameter set outside event mode), ``stepevent2`` / ``stepevent3`` (step events
at ``completedIntegratorStep``), ``events2`` (scenario events of every FMI 2.0 type) and
``clock3`` (FMI 3.0 clocks, which are refused).
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from support_fmu import build_fmu, rezip
from support_runs import run_plant
from support_runs import write_scenario as _scenario
from support_ssp import drivetrain_ssd

from cosim.cli import main
from cosim.errors import ConfigError, PlantError
from cosim.fmu_plant import FmuPlant
from cosim.recording import load_run
from cosim.system.plant import FmuSystem

H = 1e-3
DEG = math.pi / 180.0


pytestmark = pytest.mark.usefixtures("no_leftovers")


def _me_steps(plant, n: int, k0: int = 0, names=("x", "violations")) -> np.ndarray:
    y, rows = np.zeros(len(names)), []
    for k in range(n):
        plant.advance((k0 + k) * H, H)
        plant.read(y)
        rows.append(y.copy())
    return np.array(rows)


# -- step events: completedIntegratorStep after every integrator step ------------------------

RATE, THRESHOLD, T_END = 1.0, 0.01234, 0.2
STEP_NAMES = ("x", "peak", "resets", "calls")


def _step_event_plant(fmu: Path, solver: str, **keys) -> FmuPlant:
    plant = FmuPlant({"fmu": str(fmu), "solver": solver, **keys})
    plant.configure([], list(STEP_NAMES))
    plant.activate(0.0)
    return plant


@pytest.mark.parametrize("solver,keys", [("rk4", {}), ("euler", {}),
                                         ("cvode", {"max_step_s": 1e-4})],
                         ids=["rk4", "euler", "cvode"])
@pytest.mark.parametrize("version", [2, 3])
def test_step_events_after_every_integrator_step(version, solver, keys):
    """stepevent2/3 look at x only when an integrator step is reported and then ask for an
    event that takes THRESHOLD off x: reported after every internal step (0.1 ms here), x
    never passes THRESHOLD by more than one step's increase."""
    plant = _step_event_plant(build_fmu(f"stepevent{version}"), solver, **keys)
    try:
        x, peak, resets, calls = _me_steps(plant, int(round(T_END / H)), names=STEP_NAMES)[-1]
        steps = [t for t, kind in plant.me_events if kind == "step"]
    finally:
        plant.close()
    internal = 1e-4  # the fixed solvers' tenth of the period, CVode's max_step_s
    assert calls >= T_END / internal - 1  # one report per internal step (not per period)
    assert len(steps) == resets == math.floor(RATE * T_END / THRESHOLD)
    assert THRESHOLD <= peak <= THRESHOLD + RATE * internal * (1 + 1e-9)
    assert x + resets * THRESHOLD == pytest.approx(RATE * T_END, rel=1e-12)
    assert np.all(np.diff(steps) > THRESHOLD - RATE * internal * (1 + 1e-9))


@pytest.mark.parametrize("version", [2, 3])
def test_completed_integrator_step_only_when_the_fmu_needs_it(tmp_path, version):
    """FMI 2.0 ``completedIntegratorStepNotNeeded="true"``, FMI 3.0 without
    ``needsCompletedIntegratorStep`` (default false): never called, so no step events."""
    src = build_fmu(f"stepevent{version}")
    with zipfile.ZipFile(src) as z:
        xml = z.read("modelDescription.xml").decode()
    if version == 2:
        xml = xml.replace('<ModelExchange modelIdentifier="StepEvent2"/>',
                          '<ModelExchange modelIdentifier="StepEvent2" '
                          'completedIntegratorStepNotNeeded="true"/>')
    else:
        xml = xml.replace(' needsCompletedIntegratorStep="true"', "")
    fmu = rezip(src, tmp_path / f"stepevent{version}.fmu",
                replace={"modelDescription.xml": xml.encode()})
    plant = _step_event_plant(fmu, "rk4")
    try:
        x, peak, resets, calls = _me_steps(plant, 50, names=STEP_NAMES)[-1]
        assert (calls, resets, peak) == (0, 0, 0.0) and x == pytest.approx(RATE * 0.05)
        assert not [e for e in plant.me_events if e[1] == "step"]
    finally:
        plant.close()


# -- units declared and converted at the mapping (FMI 3.0) ----------------------------------


UNITS3_MAPPING = """u = { name = "torque_knm", gain = 2000.0 }
gyro = "rate_dps"
rel_rate = "rate_dps"
"""


def test_fmi3_units_declared_and_converted_at_the_mapping(tmp_path):
    fmu = build_fmu("units3")
    plant = FmuPlant({"fmu": str(fmu)})
    try:  # rate_dps has its unit through its declared type (Float64Type unit="deg/s")
        rate, torque = plant.unit("rate_dps"), plant.unit("torque_knm")
        assert rate.name == "deg/s" and rate.factor == pytest.approx(DEG)
        assert rate.exponents == (0, 0, -1, 0, 0, 0, 0, 1)
        assert torque.name == "kN.m" and torque.factor == 1000.0
        assert plant.unit("motor_temp").offset == 273.15
    finally:
        plant.close()
    runs = {}
    for isolate in (False, True):
        cfg = _scenario(tmp_path / f"units-{isolate}.toml",
                        f'fmu = "{fmu}"\nisolate = {str(isolate).lower()}', UNITS3_MAPPING)
        out = tmp_path / f"run-{isolate}"
        assert main(["run", str(cfg), "--out", str(out), "-q"]) == 0
        runs[isolate] = load_run(out).signals
    s = runs[False]
    rate_dps, err, cmd = s["plant.rate_dps"], s["elevation.error"], s["elevation.command"]
    # the controller's error is the command minus the plant's deg/s in rad/s ...
    assert err[5:] == pytest.approx(cmd[5:] - rate_dps[5:] * DEG, rel=1e-12, abs=1e-15)
    # ... and u = 1 is 2000 N.m, which the plant gets as 2 kN.m
    assert np.allclose(s["plant.torque_knm"], 2.0 * s["elevation.u"], rtol=1e-15, atol=0)
    assert 15.0 < rate_dps[-1] < 20.0  # the loop holds the plant near the commanded 20 deg/s
    # the same conversions when the FMU runs in a child process
    assert sorted(runs[True]) == sorted(s)
    for name in s:
        np.testing.assert_array_equal(runs[True][name], s[name], err_msg=name)


# -- isolation of a crashing binary (FMI 3.0) -----------------------------------------------


CRASH_MAPPING = 'u = "u"\nfeedback = "y"\ngyro = "y"\nrel_rate = "y"\n'


def _crash_plant(fmu: Path, isolate: bool, interface: str, **params) -> str:
    rows = "\n".join(f"{k} = {json.dumps(v)}" for k, v in params.items())
    return (f'fmu = "{fmu}"\ninterface = "{interface}"\nisolate = {str(isolate).lower()}\n'
            f"[plant.parameters]\n{rows}")


# co-simulation crashes in doStep from 0.1 s; model exchange in the derivatives from 0.1005 s,
# which the integration of the period from 0.1 s evaluates
@pytest.mark.parametrize("interface,at,call", [("cs", 0.1, "doStep"),
                                               ("me", 0.1005, "the model-exchange integration")])
def test_fmi3_crash_is_isolated_and_the_data_is_kept(tmp_path, capsys, interface, at, call):
    fmu = build_fmu("crash3")
    ref = tmp_path / "ref"
    cfg = _scenario(tmp_path / "ref.toml", _crash_plant(fmu, False, interface, crash_at_s=-1.0),
                    CRASH_MAPPING, stop=0.3)
    assert main(["run", str(cfg), "--out", str(ref), "-q"]) == 0
    reference = load_run(ref).signals
    cfg = _scenario(tmp_path / "crash.toml", _crash_plant(fmu, True, interface, crash_at_s=at,
                                                          crash_mode=1), CRASH_MAPPING, stop=0.3)
    out = tmp_path / "run"
    capsys.readouterr()
    assert main(["run", str(cfg), "--out", str(out), "-q"]) == 3
    message = ("t = 0.1 s: the isolated FMU process died with SIGSEGV (segmentation fault) "
               f"during {call}")
    assert message in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["error"] == message
    run = load_run(out)
    assert len(run.time) == 101 and run.time[-1] == pytest.approx(0.1)
    assert np.ptp(run.signals["plant.y"]) > 0
    for name, values in reference.items():  # exactly the in-process samples up to the crash
        np.testing.assert_array_equal(run.signals[name], values[:101], err_msg=name)


# -- clocks and scheduled execution (FMI 3.0): not supported, refused by name ---------------


def test_fmi3_clocks_are_refused_naming_the_feature(tmp_path):
    fmu = build_fmu("clock3")
    with pytest.raises(ConfigError) as exc:
        FmuPlant({"fmu": str(fmu)})
    assert exc.value.path == "plant.fmu"
    assert str(exc.value).endswith(": FMI 3.0 clocks are not supported: it declares the clock "
                                   "'tick' (clocked: 'count'); export the FMU without clocks")
    with pytest.raises(ConfigError) as exc:  # in a system too, under its key
        FmuSystem.from_section({"fmus": [{"name": "c", "fmu": str(fmu)}]})
    assert exc.value.path == "plant.fmus[0].fmu" and "clocks are not supported" in str(exc.value)
    with zipfile.ZipFile(fmu) as z:
        xml = z.read("modelDescription.xml").decode()
    xml = xml.replace('<CoSimulation modelIdentifier="Clock3" '
                      'canHandleVariableCommunicationStepSize="true"/>',
                      '<ScheduledExecution modelIdentifier="Clock3"/>')
    xml = xml.replace('<ModelExchange modelIdentifier="Clock3"/>', "")
    se = rezip(fmu, tmp_path / "scheduled.fmu", replace={"modelDescription.xml": xml.encode()})
    with pytest.raises(ConfigError) as exc:
        FmuPlant({"fmu": str(se)})
    assert exc.value.path == "plant.fmu"
    assert "scheduled.fmu: FMI 3.0 scheduled execution is not supported (the FMU has no " \
        "co-simulation or model-exchange interface)" in str(exc.value)


def test_fmi3_clocks_are_refused_by_cosim_validate(tmp_path, capsys):
    cfg = _scenario(tmp_path / "clock.toml", f'fmu = "{build_fmu("clock3")}"',
                    'u = "u"\ngyro = "y"\nrel_rate = "y"\n')
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "plant.fmu:" in err and "FMI 3.0 clocks are not supported" in err
    assert "Traceback" not in err


# -- a binary that fails to load (FMI 3.0) --------------------------------------------------


def test_fmi3_binary_that_fails_to_load():
    plant = FmuPlant({"fmu": str(build_fmu("unloadable3"))})
    try:
        with pytest.raises(ConfigError) as exc:
            plant.configure(["u"], ["y"])
    finally:
        plant.close()
    msg = str(exc.value)
    assert exc.value.path == "plant.fmu" and "\n" not in msg
    assert "cannot load its binary Unloadable3.so" in msg
    assert "undefined symbol: turret_cosim_missing_function3" in msg


# -- SSP with FMI 3.0 components ----------------------------------------------------------

SSD3 = drivetrain_ssd(
    "drivetrain3",
    """    <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
      <ssv:ParameterSet version="1.0" name="system"><ssv:Parameters>
        <ssv:Parameter name="body.x0"><ssv:Real value="45" unit="deg"/></ssv:Parameter>
      </ssv:Parameters></ssv:ParameterSet>
    </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>""",
    'source="resources/gain3.fmu" implementation="CoSimulation"',
    'source="resources/int3.fmu" implementation="%(impl)s"',
    """      <ssd:Connection startElement="drive" startConnector="y" endElement="body"
          endConnector="u"><ssc:LinearTransformation factor="3" offset="0.5"/></ssd:Connection>""")


def _system_run(plant, u):
    r = run_plant(plant, ["drive.u"], u, ["drive.y", "body.x"])
    return np.column_stack([r["drive.y"], r["body.x"]])


@pytest.mark.parametrize("impl,interface", [("CoSimulation", "cs"), ("ModelExchange", "me")])
def test_ssp_with_fmi3_components(tmp_path, impl, interface):
    """Two FMI 3.0 components: parameter bindings on a component and on the system (in deg
    for the integrator's x0 in rad, converted with the SSD's and the FMU's units), a
    LinearTransformation on the connection, the integrator as co-simulation or model exchange;
    the same as the config's system of the same FMUs, and the analytic result."""
    gain, integ = build_fmu("sysgain3"), build_fmu("sysint3")
    ssp = tmp_path / "system3.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr("SystemStructure.ssd", SSD3 % {"impl": impl})
        z.write(gain, "resources/gain3.fmu")
        z.write(integ, "resources/int3.fmu")
    plant = FmuSystem.from_section({"ssp": str(ssp)})
    s = plant.summary()
    assert [(i["name"], i["fmi_version"], i["interface"]) for i in s["instances"]] == \
        [("drive", 3, "cs"), ("body", 3, interface)]
    assert s["connections"] == [{"from": "drive.y", "to": "body.u", "a": 3.0, "b": 0.5}]
    assert plant.start_value("body.x0") == pytest.approx(math.pi / 4, rel=1e-15)
    u = np.sin(np.arange(100) * 0.07)
    a = _system_run(plant, u)
    cfg = FmuSystem.from_section({
        "fmus": [{"name": "drive", "fmu": str(gain), "parameters": {"k": 2.0}},
                 {"name": "body", "fmu": str(integ), "interface": interface,
                  "parameters": {"x0": math.pi / 4}}],
        "connections": [{"from": "drive.y", "to": "body.u", "gain": 3.0, "offset": 0.5}]})
    b = _system_run(cfg, u)
    np.testing.assert_array_equal(a, b)
    tol = 1e-12 if interface == "cs" else 1e-8  # model exchange: CVode to its tolerance
    np.testing.assert_array_equal(a[:, 0], 2.0 * u)
    x = math.pi / 4 + H * np.cumsum(3.0 * 2.0 * u + 0.5)  # x' = 3 (2 u) + 0.5
    np.testing.assert_allclose(a[:, 1], x, rtol=0, atol=tol)


# -- tunable parameters set in event mode (model exchange, FMI 3.0) -------------------------


@pytest.mark.parametrize("solver", ["cvode", "rk4"])
def test_fmi3_tunable_parameter_set_in_event_mode(solver):
    """tunable3 counts a k that is set outside event mode or not taken over by an event
    iteration; x' = k_used."""
    plant = FmuPlant({"fmu": str(build_fmu("tunable3")), "solver": solver})
    plant.configure([], ["x", "violations"])
    plant.activate(0.0)
    try:
        _me_steps(plant, 10)
        plant.set_value("k", 3.0)
        assert plant.me_events[-1] == (pytest.approx(0.01), "set")
        y = _me_steps(plant, 10, k0=10)
        assert y[-1, 1] == 0  # no violation
        assert y[-1, 0] == pytest.approx(0.01 * 1.0 + 0.01 * 3.0, rel=1e-9)
        assert plant.get_value("k") == 3.0
        # the FMU does catch a k set without event mode (the check above can fail)
        plant._fmu.set_element(plant.table.resolve("k"), 5.0)
        y = _me_steps(plant, 2, k0=20)
        assert y[-1, 1] > 0
        assert any("is not in use" in line for line in plant._fmu.log.lines)
    finally:
        plant.close()


def test_fmi3_tunable_parameter_of_a_model_exchange_instance_in_a_system():
    plant = FmuSystem.from_section({"fmus": [
        {"name": "g", "fmu": str(build_fmu("sysgain3"))},
        {"name": "body", "fmu": str(build_fmu("tunable3")), "solver": "rk4"}]})
    plant.configure(["g.u"], ["body.x", "body.violations"])
    plant.activate(0.0)
    try:
        _me_steps(plant, 10)
        plant.set_value("body.k", -2.0)
        y = _me_steps(plant, 10, k0=10)
        assert y[-1, 1] == 0 and y[-1, 0] == pytest.approx(0.01 - 0.02, rel=1e-9)
    finally:
        plant.close()


# -- event values type-checked (FMI 2.0) ----------------------------------------------------


def test_fmi2_event_values_are_checked_by_type():
    plant = FmuPlant({"fmu": str(build_fmu("events2"))})
    try:
        ok = {"gain": 2.5, "n": 3.0, "mode": 2, "flag": 1.0, "gear": "High"}
        for name, value in ok.items():
            assert plant.check_value(name, value) is None, name
        bad = {
            ("n", 2.5): "expected an integer (Integer), found number 2.5",
            ("n", 2**31): "expected an integer in -2147483648..2147483647 (Integer)",
            ("mode", True): "expected an integer (Integer), found boolean true",
            ("flag", 2.0): "expected true or false (Boolean), found number 2",
            ("gear", 3): "expected an item of Low = 1, High = 2 (Enumeration), found 3",
            ("gear", "Middle"): "expected one of 'Low', 'High' (Enumeration)",
            ("gain", "fast"): "expected a number (Real), found string 'fast'",
            ("n_fixed", 1): "(causality 'parameter', variability 'fixed') cannot be changed",
            ("label", "x"): "has type String: events set numeric values",
            ("y", 1.0): "cannot be changed during a run",
        }
        for (name, value), text in bad.items():
            msg = plant.check_value(name, value)
            assert msg is not None and text in msg, (name, value, msg)
        plant.configure(["u"], ["y"])
        plant.activate(0.0)
        plant.write(np.array([1.0]))
        for name, value in ok.items():
            plant.set_value(name, value)
        y = np.zeros(1)
        plant.advance(0.0, H)
        plant.read(y)
        assert y[0] == 2.5 * 1.0 + 3 + 10 * 1 + 100 * 2 + 1000 * 2
        with pytest.raises(PlantError, match=r"n: expected an integer \(Integer\)"):
            plant.set_value("n", 0.5)
    finally:
        plant.close()


EVENTS2_PLANT = 'fmu = "{fmu}"\n[plant.parameters]\ngain = 0.0'
EVENTS2_MAPPING = 'u = "u"\ngyro = "y"\nrel_rate = "y"\n'


def _events2_run(tmp_path, target: str, value: str) -> tuple[int, Path]:
    cfg = _scenario(tmp_path / "ev.toml", EVENTS2_PLANT.format(fmu=build_fmu("events2")),
                    EVENTS2_MAPPING, stop=0.05)
    cfg.write_text(cfg.read_text() + f"""
[[events]]
time_s = 0.02
plant = "{target}"
value = {value}
""")
    out = tmp_path / "run"
    return main(["run", str(cfg), "--out", str(out), "-q"]), out


@pytest.mark.parametrize("target,value,expected", [
    ("n", "2.5", "expected an integer (Integer), found number 2.5"),
    ("flag", "2", "expected true or false (Boolean), found integer 2"),
    ("gear", "3", "expected an item of Low = 1, High = 2 (Enumeration), found 3"),
    ("n_fixed", "1", "cannot be changed during a run")])
def test_fmi2_scenario_events_are_checked_before_the_run(tmp_path, capsys, target, value,
                                                         expected):
    code, out = _events2_run(tmp_path, target, value)
    assert code == 2 and not out.exists()  # refused before anything ran
    err = capsys.readouterr().err
    key = "plant" if target == "n_fixed" else "value"
    assert f"events[0].{key}: " in err and expected in err, err


def _y_around_the_event(out: Path) -> tuple[np.ndarray, np.ndarray]:
    run = load_run(out)
    y, t = run.signals["plant.y"], run.time
    return y[t < 0.0195], y[t > 0.0195]  # y = n + 10 flag + 100 gear (gain 0, mode 0)


@pytest.mark.parametrize("target,value,after", [("n", "2", 102.0), ("flag", "true", 110.0),
                                                ("gear", "2", 200.0)])
def test_fmi2_scenario_events_set_every_type(tmp_path, target, value, after):
    code, out = _events2_run(tmp_path, target, value)
    assert code == 0
    before, later = _y_around_the_event(out)
    assert np.all(before == 100.0) and np.all(later == after)


def test_fmi2_scenario_event_sets_an_enumeration_by_item_name(tmp_path):
    code, out = _events2_run(tmp_path, "gear", '"High"')
    assert code == 0
    before, later = _y_around_the_event(out)
    assert np.all(before == 100.0) and np.all(later == 200.0)


# -- co-simulation through the compiled per-period path (FMI 3.0) ---------------------------


def test_fmi3_co_simulation_compiled_path_equals_the_protocol_path(tmp_path):
    """status3 (FMI 3.0 co-simulation, scalar Float64 I/O) through the master's compiled
    period and through the plant protocol: the same samples bit for bit, the same Warning
    count, and an Error status stops both at the same step with the FMU's message."""
    from cosim import config, scenario

    fmu = build_fmu("status3")
    for params, code in (("warn_at_s = 0.05", 0), ("warn_at_s = 0.05\nfail_at_s = 0.1", 3)):
        cfg = _scenario(tmp_path / f"s{code}.toml", f'fmu = "{fmu}"\n[plant.parameters]\n{params}',
                        CRASH_MAPPING, stop=0.2)
        got = {}
        for fast in (True, False):
            out = scenario.run(config.load(cfg, [], None), tmp_path / f"r{code}{fast}",
                               progress=False, fast_path=fast)
            assert out.exit_code == code and out.summary["timing"]["fast_path"] == fast
            got[fast] = (out.summary.get("error"), out.summary["plant"]["fmu_warnings"],
                         load_run(out.run_dir).signals)
        (e1, w1, s1), (e2, w2, s2) = got[True], got[False]
        assert e1 == e2 and w1 == w2 and sorted(s1) == sorted(s2)
        for name in s1:
            np.testing.assert_array_equal(s1[name], s2[name], err_msg=name)
        assert np.ptp(s1["plant.y"]) > 0
        if code:
            assert e1.startswith("t = 0.1 s: FMU doStep returned Error")
            assert "solver diverged at t = 0.1 s (code 42)" in e1
            assert len(s1["time"]) == 101 and w1 == 50
        else:
            assert e1 is None and w1 == 150 and len(s1["time"]) == 200
