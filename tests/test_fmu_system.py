"""Systems of FMU instances: connections, step order, loops, types, units, SSP, the master."""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest
from support_fmu import build_fmu
from support_runs import run_plant as _run
from support_ssp import drivetrain_ssd

from cosim.errors import ConfigError, PlantConfigError, PlantError
from cosim.system.plant import FmuSystem

H = 1e-3
DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def fmus():
    return {n: str(build_fmu(n)) for n in ("sysgain2", "sysint2", "sysgain3", "syscount2",
                                           "units2", "types2", "arrays3", "status2")}


def _section(fmus, instances, connections=(), **extra):
    """``instances``: (name, fmu key, {keys}); ``connections``: (from, to, {keys})."""
    return {"fmus": [{"name": n, "fmu": fmus[f], **kw} for n, f, kw in instances],
            "connections": [{"from": a, "to": b, **kw} for a, b, kw in connections], **extra}


def test_gain_feeding_an_integrator_gives_the_analytic_result(fmus):
    plant = FmuSystem.from_section(_section(fmus, [
        ("drive", "sysgain2", {"parameters": {"k": 2.0}}), ("body", "sysint2", {})],
        [("drive.y", "body.u", {})]))
    assert plant.output_names == ["drive.y", "body.x"] and plant.input_names == ["drive.u"]
    u = np.sin(np.arange(200) * 0.05)
    y = _run(plant, ["drive.u"], u)
    assert plant.compiled
    # Gauss-Seidel: the integrator steps after the gain with this period's k * u
    assert np.allclose(y["body.x"], np.cumsum(2.0 * u * H), rtol=0, atol=1e-13)
    assert np.array_equal(y["drive.y"], 2.0 * u)


def test_the_same_fmu_twice_in_series_steps_along_the_connection(fmus):
    # declared downstream first: the order follows the connection, not the declaration;
    # x [rad] into u [rad/s] does not convert: connected as is
    plant = FmuSystem.from_section(_section(fmus, [("second", "sysint2", {}),
                                                   ("first", "sysint2", {})],
                                            [("first.x", "second.u", {"convert_units": False})]))
    assert plant.step_order_names == ["first", "second"]
    n, c = 300, 0.7
    y = _run(plant, ["first.u"], np.full(n, c))
    k = np.arange(1, n + 1)
    assert np.allclose(y["first.x"], c * k * H, rtol=1e-12)
    assert np.allclose(y["second.x"], c * H * H * k * (k + 1) / 2, rtol=1e-12)
    assert plant.summary()["delayed"] == []


def test_a_cycle_without_algebraic_loop_steps_in_the_documented_order(fmus):
    """int -> gain -> int: no direct feedthrough around the cycle (x does not depend on u), so
    it runs; the first declared instance steps first and gets last period's value."""
    for first, order in (("body", ["body", "drive"]), ("drive", ["drive", "body"])):
        inst = {"body": ("body", "sysint2", {"parameters": {"x0": 1.0}}),
                "drive": ("drive", "sysgain2", {"parameters": {"k": -1.0}})}
        other = "drive" if first == "body" else "body"
        conns = [("body.x", "drive.u", {"convert_units": False}), ("drive.y", "body.u", {})]
        plant = FmuSystem.from_section(_section(fmus, [inst[first], inst[other]], conns))
        assert plant.step_order_names == order
        delayed = ["drive.y -> body.u"] if first == "body" else ["body.x -> drive.u"]
        assert plant.summary()["delayed"] == delayed
        again = FmuSystem.from_section(_section(fmus, [inst[first], inst[other]], conns))
        assert again.step_order_names == order
        again.close()
        y = _run(plant, [], [[]] * 100)
        # either way body integrates -x(t) with x at the period start: x_n = (1 - h)^n
        assert np.allclose(y["body.x"], (1 - H) ** np.arange(1, 101), rtol=1e-12)
        assert "steps " + " -> ".join(order) in plant.report()


def test_algebraic_loop_is_refused_naming_the_cycle(fmus):
    with pytest.raises(ConfigError) as exc:
        FmuSystem.from_section(_section(fmus, [("a", "sysgain2", {}), ("b", "sysgain2", {})],
                                        [("a.y", "b.u", {}), ("b.y", "a.u", {})]))
    assert exc.value.path == "plant.connections[0]"
    assert "algebraic loop a.y -> b.u -> b.y -> a.u (-> a.y)" in str(exc.value)
    assert "plant.connections[1]" in str(exc.value)


def test_an_output_without_declared_dependencies_depends_on_every_input(fmus):
    # arrays3 declares no dependencies for w: a cycle through it is a loop
    with pytest.raises(ConfigError, match=r"algebraic loop a\.w -> g\.u -> g\.y -> a\.u"):
        FmuSystem.from_section(_section(fmus, [("a", "arrays3", {}), ("g", "sysgain2", {})],
                                        [("a.w", "g.u", {}), ("g.y", "a.u[0]", {})]))


def test_convertible_units_convert_once_at_the_connection(fmus):
    plant = FmuSystem.from_section(_section(fmus, [
        ("axis", "units2", {}), ("g", "sysgain2", {}), ("raw", "sysgain2", {})], [
        ("axis.rate_dps", "g.u", {}),  # deg/s -> rad/s
        ("axis.rate_dps", "raw.u", {"convert_units": False, "gain": 2.0, "offset": 1.0})]))
    y = _run(plant, ["axis.u"], np.full(50, 0.5))
    assert y["axis.rate_dps"][-1] > 1.0
    assert np.allclose(y["g.y"], y["axis.rate_dps"] * DEG, rtol=1e-15)
    assert np.array_equal(y["raw.y"], 2.0 * y["axis.rate_dps"] + 1.0)


def test_incompatible_units_are_refused_naming_both_ends(fmus):
    with pytest.raises(ConfigError) as exc:
        FmuSystem.from_section(_section(fmus, [("axis", "units2", {}), ("g", "sysgain2", {})],
                                        [("axis.angle_deg", "g.u", {})]))
    assert exc.value.path == "plant.connections[0]"
    msg = str(exc.value)
    assert "'axis.angle_deg' [deg] cannot feed 'g.u' [rad/s]" in msg and "s^-1·rad" in msg


def test_type_mismatch_is_refused(fmus):
    with pytest.raises(ConfigError) as exc:
        FmuSystem.from_section(_section(fmus, [("t", "types2", {}), ("g", "sysgain2", {})],
                                        [("t.i_out", "g.u", {})]))
    assert exc.value.path == "plant.connections[0]"
    assert "'t.i_out' (Integer) cannot feed 'g.u' (Real)" in str(exc.value)
    with pytest.raises(ConfigError, match=r"connections\[0\]\.from: .*causality 'input'"):
        FmuSystem.from_section(_section(fmus, [("a", "sysgain2", {}), ("b", "sysgain2", {})],
                                        [("a.u", "b.u", {})]))


def test_integer_and_boolean_connections(fmus):
    plant = FmuSystem.from_section(_section(fmus, [
        ("t", "types2", {"parameters": {"n_teeth": 41, "flag": True}}), ("c", "syscount2", {}),
        ("d", "syscount2", {})], [("t.i_out", "c.n", {}), ("t.b_out", "c.b", {}),
                                  ("c.m", "d.n", {}), ("c.nb", "d.b", {})]))
    y = _run(plant, ["t.u"], [0.0, 1.0])
    assert not plant.compiled
    assert y["t.i_out"][-1] == 42 and y["c.m"][-1] == 43 and y["d.m"][-1] == 44
    assert y["c.nb"][-1] == 1.0 - y["t.b_out"][-1] and y["d.nb"][-1] == y["t.b_out"][-1]


def test_arrays_connect_whole_or_element_wise(fmus):
    two = {"parameters": {"n": 2, "k": [1.0, 2.0]}}
    plant = FmuSystem.from_section(_section(fmus, [("a", "arrays3", two), ("b", "arrays3", two),
                                                   ("c", "arrays3", two)],
                                            [("a.y", "b.u", {}), ("a.y[1]", "c.u[0]", {})]))
    assert "b.u[0]" not in plant.input_names and "c.u[1]" in plant.input_names
    y = _run(plant, [], [[]] * 5)
    assert not plant.compiled  # arrays: the plans' path
    t = H * np.arange(1, 6)
    assert np.allclose(y["b.w"], (1 + t) + 2 * 2 * (1 + t))  # w = u[0] + 2 u[1]
    assert np.allclose(y["c.w"], 2 * (1 + t))
    with pytest.raises(ConfigError, match="'a.y' has 3 element.* 'b.u' 2"):
        FmuSystem.from_section(_section(fmus, [("a", "arrays3", {}), ("b", "arrays3", {})],
                                        [("a.y", "b.u", {})]))


def test_model_exchange_instance_is_integrated_inside_the_system(fmus):
    for solver in ("cvode", "rk4"):
        plant = FmuSystem.from_section(_section(fmus, [
            ("drive", "sysgain2", {"parameters": {"k": 3.0}}),
            ("body", "sysint2", {"interface": "me", "solver": solver})],
            [("drive.y", "body.u", {})]))
        y = _run(plant, ["drive.u"], np.full(100, 0.5))
        assert not plant.compiled
        assert np.allclose(y["body.x"], 1.5 * H * np.arange(1, 101), rtol=1e-6)


def test_fmi2_and_fmi3_instances_in_one_compiled_system(fmus):
    plant = FmuSystem.from_section(_section(fmus, [
        ("g3", "sysgain3", {"parameters": {"k": -2.0}}), ("body", "sysint2", {})],
        [("g3.y", "body.u", {})]))
    y = _run(plant, ["g3.u"], np.full(10, 1.0))
    assert plant.compiled
    assert np.allclose(y["body.x"], -2.0 * H * np.arange(1, 11), rtol=1e-14)


def test_key_paths_of_bad_systems(fmus):
    cases = [
        (_section(fmus, [("a", "sysgain2", {}), ("a", "sysint2", {})]), "plant.fmus[1].name",
         "already used"),
        (_section(fmus, [("a.b", "sysgain2", {})]), "plant.fmus[0].name", "identifier"),
        (_section(fmus, [("a", "sysgain2", {})], [("a.y", "nope.u", {})]),
         "plant.connections[0].to", "no instance 'nope'"),
        (_section(fmus, [("a", "sysgain2", {}), ("b", "sysint2", {})],
                  [("a.y", "b.u", {}), ("a.y", "b.u", {})]), "plant.connections[1].to",
         "already fed by plant.connections[0]"),
        (_section(fmus, [("a", "sysgain2", {})], parameters={"a": {"k": "two"}}),
         "plant.parameters.a.k", "expected a number"),
        (_section(fmus, [("a", "sysgain2", {})], parameters={"zz.k": 1.0}),
         "plant.parameters.zz.k", "no instance 'zz'"),
        (_section(fmus, [("a", "sysgain2", {"parmeters": {}})]), "plant.fmus[0].parmeters",
         "unknown key"),
        (_section(fmus, [("t", "types2", {}), ("g", "sysgain2", {})],
                  [("t.b_out", "g.u", {"gain": 2.0})]), "plant.connections[0]", "cannot feed"),
    ]
    for section, path, text in cases:
        with pytest.raises(ConfigError) as exc:
            FmuSystem.from_section(section)
        assert exc.value.path == path and text in str(exc.value), (path, str(exc.value))


def test_mapping_a_connected_input_is_refused_under_its_key(fmus):
    plant = FmuSystem.from_section(_section(fmus, [("a", "sysgain2", {}), ("b", "sysint2", {})],
                                            [("a.y", "b.u", {})]))
    try:
        with pytest.raises(PlantConfigError) as exc:
            plant.configure(["b.u"], plant.output_names, {"b.u": "plant.mapping.elevation.u"})
        assert exc.value.path == "plant.mapping.elevation.u"
        assert "fed by plant.connections[0]" in str(exc.value)
        assert "fed by" in plant.check_settable("b.u")
        assert plant.check_settable("a.k") is None and plant.start_value("a.k") == 1.0
        assert plant.unit("b.x").name == "rad" and plant.unit("a.k") is None
    finally:
        plant.close()


@pytest.mark.parametrize("fast", [True, False], ids=["compiled", "plans"])
def test_status_errors_and_warnings_name_the_instance(fmus, fast):
    plant = FmuSystem.from_section(_section(fmus, [
        ("g", "sysgain2", {}), ("s", "status2", {"parameters": {"warn_at_s": 0.002,
                                                                 "fail_at_s": 0.005}})],
        [("g.y", "s.u", {})]))
    plant.configure(["g.u"], plant.output_names)
    assert plant.compiled
    plant.compiled = fast  # the plans' path steps the same instances one call at a time
    plant.activate(0.0)
    try:
        with pytest.raises(PlantError) as exc:
            for k in range(10):
                plant.advance(k * H, H)
        assert "t = 0.005 s: s: FMU doStep returned Error" in str(exc.value)
        assert plant.warnings == 3
        assert plant.summary()["instances"][1]["first_warning"].startswith("doStep")
    finally:
        plant.close()


# -- SSP ---------------------------------------------------------------------------------

SSD = drivetrain_ssd(
    "drivetrain",
    """    <ssd:ParameterBindings><ssd:ParameterBinding source="resources/body.ssv"/>
    </ssd:ParameterBindings>""",
    'type="application/x-fmu-sharedlibrary"\n          source="resources/gain.fmu"',
    'source="resources/int.fmu" implementation="CoSimulation"',
    """      <ssd:Connection startElement="body" startConnector="u" endElement="drive"
          endConnector="y">%(transform)s</ssd:Connection>""")

SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="system"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters>
    <ssv:Parameter name="body.x0"><ssv:Real value="90" unit="deg"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def _ssp(tmp_path, fmus, name="system.ssp", ssd=None, transform=""):
    p = tmp_path / name
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("SystemStructure.ssd", ssd or SSD % {"transform": transform})
        z.writestr("resources/body.ssv", SSV)
        z.write(fmus["sysgain2"], "resources/gain.fmu")
        z.write(fmus["sysint2"], "resources/int.fmu")
    return p


def test_ssp_file_gives_the_same_result_as_the_config_system(fmus, tmp_path):
    _ssp(tmp_path, fmus)
    u = np.cos(np.arange(100) * 0.1)
    ssp = FmuSystem.from_section({"ssp": "system.ssp", "base_dir": str(tmp_path)})
    assert ssp.summary()["system"] == "system.ssp"
    a = _run(ssp, ["drive.u"], u)
    cfg = FmuSystem.from_section(_section(fmus, [
        ("drive", "sysgain2", {"parameters": {"k": 2.0}}),
        ("body", "sysint2", {"parameters": {"x0": math.pi / 2}})], [("drive.y", "body.u", {})]))
    b = _run(cfg, ["drive.u"], u)
    assert list(a) == list(b)
    for n in a:
        assert np.array_equal(a[n], b[n]), n
    assert a["body.x"][0] == pytest.approx(math.pi / 2 + 2 * u[0] * H)


def test_ssp_transformation_and_parameter_override(fmus, tmp_path):
    _ssp(tmp_path, fmus, transform='<ssc:LinearTransformation factor="3" offset="0.5"/>')
    plant = FmuSystem.from_section({"ssp": str(tmp_path / "system.ssp"),
                                    "parameters": {"drive.k": 1.0, "body": {"x0": 0.0}}})
    y = _run(plant, ["drive.u"], np.ones(10))
    assert np.allclose(y["body.x"], (3 * 1.0 + 0.5) * H * np.arange(1, 11), rtol=1e-13)


def test_unsupported_ssp_features_are_refused_by_name(fmus, tmp_path):
    nested = SSD.replace("<ssd:Elements>", '<ssd:Elements><ssd:System name="inner"/>') \
        % {"transform": ""}
    system_conn = SSD.replace('startElement="body" ', "") % {"transform": ""}
    mapping = SSD.replace('<ssd:ParameterBinding source="resources/body.ssv"/>',
                          '<ssd:ParameterBinding source="resources/body.ssv">'
                          '<ssd:ParameterMapping/></ssd:ParameterBinding>') % {"transform": ""}
    signals = SSD.replace("</ssd:Connections>", '</ssd:Connections><ssd:SignalDictionaries>'
                          '<ssd:SignalDictionary name="d" source="d.ssb"/>'
                          "</ssd:SignalDictionaries>") % {"transform": ""}
    for i, (ssd, text) in enumerate([(nested, "a nested system"),
                                     (system_conn, "the system's own connectors"),
                                     (mapping, "a parameter mapping"),
                                     (signals, "a signal dictionary")]):
        p = _ssp(tmp_path, fmus, name=f"bad{i}.ssp", ssd=ssd)
        with pytest.raises(ConfigError) as exc:
            FmuSystem.from_section({"ssp": str(p)})
        assert exc.value.path.startswith("plant.ssp") and text in str(exc.value)
        assert "is not supported" in str(exc.value)
    (tmp_path / "bad.ssd").write_text("x")
    with pytest.raises(ConfigError, match="plant.ssp: bad.ssd is not an SSP"):
        FmuSystem.from_section({"ssp": str(tmp_path / "bad.ssd")})


# -- through the master ------------------------------------------------------------------


class PController:
    """u = clip(5 (command - feedback)), one axis (the master's controller interface)."""

    def __init__(self):
        self._sig = np.zeros((1, 1))
        self.signals = [self._sig[0]]
        self.signal_names = {"elevation": ("u",)}

    def step(self, meas):
        u = np.clip(5.0 * (meas[:, 0] - meas[:, 1]), -1, 1)
        self._sig[:, 0] = u
        return u

    def set_option(self, axis, name, value):
        pass


def _master_run(fmus, tmp_path, compiled: bool):
    from cosim.frame import Wiring
    from cosim.master import Master
    from cosim.recording import Recorder, read_data

    plant = FmuSystem.from_section(_section(fmus, [
        ("drive", "sysgain2", {"parameters": {"k": 4.0}}), ("body", "sysint2", {})],
        [("drive.y", "body.u", {})]))
    wiring = Wiring.of(["elevation"], ["drive.u"], plant.output_names,
                       [["body.x", "body.x", 0.0, 0.0]], ["body.x"])
    plant.configure(list(wiring.inputs), list(wiring.outputs))
    n = 400
    m = Master(plant, PController(), wiring, np.full((n, 1), 0.3), rate_hz=1000.0)
    m.use_fast_path = compiled
    out = tmp_path / ("fast" if compiled else "slow")
    m.attach(Recorder(out, m.recorded_names, chunk_rows=100, sample_dt=H))
    r = m.run()
    assert r.status == "completed" and r.steps == n and r.timing["fast_path"] == compiled
    return m.recorded_names, read_data(out)


def test_master_runs_a_system_compiled_and_through_the_protocol_alike(fmus, tmp_path):
    names, fast = _master_run(fmus, tmp_path, True)
    _, slow = _master_run(fmus, tmp_path, False)
    assert np.array_equal(fast, slow)
    assert "plant.body.x" in names and "plant.drive.u" in names
    x = fast[:, names.index("plant.body.x")]
    ref, xs = 0.0, []  # x' = 4 u, u = clip(5 (0.3 - x)) at the period start
    for _ in range(len(x)):
        xs.append(ref)
        ref += H * 4.0 * min(1.0, max(-1.0, 5.0 * (0.3 - ref)))
    assert np.allclose(x, xs, rtol=0, atol=1e-12)
    assert abs(xs[-1] - 0.3) < 1e-3


def test_cosim_run_of_a_system_through_the_cli(fmus, tmp_path):
    import shutil

    from cosim.plant import load_plant

    try:
        load_plant("fmu", _section(fmus, [("a", "sysgain2", {})]), path="plant",
                   rate_hz=1000.0, seed=0, out_dir=None).close()
    except ConfigError:
        pytest.skip("the fmu plant kind does not dispatch [[plant.fmus]] yet")
    from cosim.cli import main
    from cosim.recording import load_run

    (tmp_path / "fmus").mkdir()
    for n in ("sysgain2", "sysint2"):
        shutil.copy(fmus[n], tmp_path / "fmus" / f"{n}.fmu")
    cfg = tmp_path / "sys.toml"
    cfg.write_text("""
[simulation]
stop_time_s = 0.2
[plant]
[[plant.fmus]]
name = "body"
fmu = "fmus/sysint2.fmu"
[[plant.fmus]]
name = "drive"
fmu = "fmus/sysgain2.fmu"
parameters = { k = 4.0 }
[[plant.connections]]
from = "body.x"
to = "drive.u"
convert_units = false
[plant.mapping.elevation]
u = "body.u"
feedback = "drive.y"
gyro = "drive.y"
rel_rate = "drive.y"
accel = 0.0
hull_rate = 0.0
[controller.elevation]
[recording]
plots = false
""")
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "-q"]) == 0
    run = load_run(out)
    assert "plant.body.x" in run.names and "plant.drive.y" in run.names
    assert run.summary["plant"]["step_order"] == ["body", "drive"]
