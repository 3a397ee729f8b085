"""End-to-end runs on the built-in plant and the real controller (short simulated times)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from cosim import config, scenario
from cosim.cli import main
from cosim.recording import load_run
from cosim.run_dir import default_run_dir

#: the scenario examples of thesis chapters 5.1 and 6.2 (bench, supervisor and sweep
#: examples are tested with their own packages)
NAMES = ("elevation_apg_tuner", "traverse_sinus_tuner", "elevation_apg_friction",
         "traverse_sinus_friction", "two_axis_friction", "speed_steps", "inertia_increase",
         "friction_decrease", "friction_increase")
EXAMPLES = [Path(__file__).parent.parent / "examples" / f"{n}.toml" for n in NAMES]


def _cfg(tmp_path: Path, text: str, name: str = "scenario.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_examples_exist():
    for p in EXAMPLES:
        assert p.is_file(), p


@pytest.mark.parametrize("example", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_short_run(example, tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["run", str(example), "--stop-time", "1.5", "--out", str(out)])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "whole [mrad]" in printed and "run directory" in printed
    run = load_run(out)
    cfg = config.load(example)
    assert run.summary["status"] == "completed"
    assert run.time[-1] == pytest.approx(1.5 - run.sample_dt)
    for axis in cfg.axis_names:
        acc = run.summary["axes"][axis]["accuracy_mrad"]
        assert np.isfinite(acc) and acc > 0
        assert f"{axis}.kp" in run.signals and f"{axis}.command" in run.signals
        gyro = cfg.plant.mapping[axis].gyro.name
        assert np.all(np.isfinite(run.signals[f"plant.{gyro}"]))
        assert (out / "plots" / f"{axis}_gyro.png").stat().st_size > 10000
        assert (out / "plots" / f"{axis}_stab_error.png").exists()
        assert (out / "plots" / f"{axis}_gains.png").exists()
    assert (out / "timeseries.csv").exists() and (out / "timeseries.mat").exists()
    assert (out / "config.resolved.toml").exists()


def test_csv_and_mat_match_the_recording(tmp_path):
    from scipy.io import loadmat

    out = tmp_path / "run"
    assert main(["run", str(EXAMPLES[0]), "--stop-time", "0.5", "--out", str(out), "-q",
                 "--no-plots"]) == 0
    run = load_run(out)
    csv = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header == run.names
    assert np.allclose(csv[:, header.index("time")], run.time)
    m = loadmat(out / "timeseries.mat", squeeze_me=True, struct_as_record=False)
    axis = run.axes[0]
    assert np.allclose(m[axis].kp, run.signals[f"{axis}.kp"])
    assert np.allclose(m["time"], run.time)


def test_resolved_config_holds_every_controller_parameter_and_plant_defaults(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(EXAMPLES[0]), "--stop-time", "0.2", "--out", str(out), "-q",
                 "--no-plots", "--set", "controller.elevation.tuner.eta=0.02"]) == 0
    run = load_run(out)
    el = run.config["controller"][run.axes[0]]
    assert el["tuner"]["eta"] == 0.02
    assert el["tuner"]["hidden"] == 20  # Table 7 default
    if run.axes[0] == "elevation":
        assert el["unbalance"]["mass_kg"] == 2200.0  # from the FMU's gun_mass_kg
        assert el["from_plant"]["unbalance_mass_kg"] == "gun_mass_kg"


def test_controller_defaults_follow_plant_parameters(tmp_path):
    cfg = config.load(_cfg(tmp_path, """
        [simulation]
        stop_time_s = 0.1
        [plant.parameters]
        gun_mass_kg = 1800.0
        max_torque_el_nm = 12000.0
        [controller.elevation.unbalance]
        cog_m = 0.2
        """))
    prep = scenario.prepare(cfg)
    try:
        p = prep.params["elevation"]
        assert p.unbalance_mass_kg == 1800.0
        assert p.torque_max_nm == 12000.0
        assert p.unbalance_cog_m == 0.2  # the config wins over the FMU's start value
    finally:
        prep.close()


SHORT = """
[simulation]
stop_time_s = {stop}
seed = {seed}
[plant.parameters]
terrain = 1
path = 1
terrain_start_m = 0.0
[controller.elevation]
[controller.traverse]
[recording]
every = 1
plots = false
csv = false
mat = false
"""


def _run(tmp_path, name, text, **kw):
    cfg = config.load(_cfg(tmp_path, text, f"{name}.toml"))
    return scenario.run(cfg, tmp_path / name, progress=False, **kw)


def test_same_seed_same_time_series(tmp_path):
    a = _run(tmp_path, "a", SHORT.format(stop=1.0, seed=3))
    b = _run(tmp_path, "b", SHORT.format(stop=1.0, seed=3))
    c = _run(tmp_path, "c", SHORT.format(stop=1.0, seed=4))
    da = (a.run_dir / "timeseries.f64").read_bytes()
    assert da == (b.run_dir / "timeseries.f64").read_bytes()
    assert da != (c.run_dir / "timeseries.f64").read_bytes()


def test_fast_path_equals_the_plant_protocol_path(tmp_path):
    a = _run(tmp_path, "fast", SHORT.format(stop=0.5, seed=1), fast_path=True)
    b = _run(tmp_path, "slow", SHORT.format(stop=0.5, seed=1), fast_path=False)
    assert a.summary["timing"]["fast_path"] and not b.summary["timing"]["fast_path"]
    ra, rb = load_run(a.run_dir), load_run(b.run_dir)
    assert ra.names == rb.names
    for n in ra.names:
        assert np.array_equal(ra.signals[n], rb.signals[n]), n


def test_fmi3_plant_gives_the_same_run(tmp_path):
    text = SHORT.format(stop=0.3, seed=1)
    a = _run(tmp_path, "fmi2", text)
    b = _run(tmp_path, "fmi3", text.replace("[plant.parameters]",
                                            "[plant]\nfmi_version = 3\n[plant.parameters]"))
    assert b.summary["plant"]["fmi_version"] == 3
    ra, rb = load_run(a.run_dir), load_run(b.run_dir)
    assert np.allclose(ra["plant.gyro_el"], rb["plant.gyro_el"], rtol=0, atol=1e-12)
    assert np.allclose(ra["elevation.u"], rb["elevation.u"], rtol=0, atol=1e-12)


EVENTS = """
[simulation]
stop_time_s = 1.0
[plant.parameters]
terrain = 0
[controller.elevation]
mode = "nonstab"
[controller.elevation.tuner]
enabled = false
[controller.elevation.ident]
enabled = false
[controller.elevation.friction]
enabled = false
[controller.elevation.pid]
kp = 3.0
ki = 0.05
[command.elevation]
shape = "constant"
amplitude_dps = 20.0
[[events]]
time_s = 0.5
plant = "friction_scale_el"
value = 2.0
[recording]
every = 1
plots = false
csv = false
mat = false
"""


def _coulomb(run, fmu_start):
    """|friction torque| minus its viscous part: the Coulomb level the event scales."""
    v = np.abs(run["plant.rel_rate_el"])
    return np.abs(run["plant.friction_torque_el"]) - fmu_start["viscous_el_nms"] * v, v > 0.01


@pytest.fixture(scope="module")
def fmu_start():
    from fmpy import read_model_description

    from fmu_plants.build import ensure_built

    md = read_model_description(str(ensure_built(2)))
    return {v.name: float(v.start) for v in md.modelVariables
            if v.start is not None and v.type == "Real"}


def test_plant_event_fires_at_its_step_and_shows_in_the_truth(tmp_path, fmu_start):
    out = _run(tmp_path, "ev", EVENTS)
    run = load_run(out.run_dir)
    fired = run.summary["events"]
    assert len(fired) == 1 and fired[0]["time_s"] == pytest.approx(0.5)
    t = run.time
    fc, moving = _coulomb(run, fmu_start)
    fric = fmu_start["friction_el_nm"]
    k = int(np.flatnonzero(np.isclose(t, 0.5))[0])
    assert moving[k - 50:k + 50].all(), "the axis must slide across the event"
    # up to and including the sample at 0.5 s (read before that period's doStep): old level
    assert np.allclose(fc[k - 50:k + 1], fric, rtol=1e-6)
    # from the first sample after the event's doStep on: the doubled level
    assert np.allclose(fc[k + 1:k + 50], 2 * fric, rtol=1e-6)


def test_controller_event_freezes_the_gains(tmp_path):
    text = SHORT.format(stop=1.0, seed=1) + """
[[events]]
time_s = 0.4
controller = "elevation.tuner_train"
value = false
"""
    out = _run(tmp_path, "freeze", text)
    run = load_run(out.run_dir)
    t, ki, kt = run.time, run["elevation.ki"], run["traverse.ki"]
    k = int(np.flatnonzero(np.isclose(t, 0.4))[0])
    learning = np.ptp(ki[:k + 1])
    assert learning > 0.05  # it was learning before the event
    # from the step after the event the weights are frozen: the gains stay put (the network's
    # inputs still move them by a hair)
    assert np.ptp(ki[k + 1:]) < 1e-4 * learning
    assert run["elevation.tuner_training"][k + 1:].max() == 0.0
    # the other axis keeps learning
    assert run["traverse.tuner_training"][k + 1:].max() == 1.0
    assert np.ptp(kt[k + 1:]) > 10 * np.ptp(ki[k + 1:])
    assert run.summary["events"][0]["time_s"] == pytest.approx(0.4)


def test_ramp_event_interpolates(tmp_path, fmu_start):
    text = EVENTS.replace("value = 2.0\n", "value = 2.0\nramp_s = 0.2\n")
    out = _run(tmp_path, "ramp", text)
    run = load_run(out.run_dir)
    t = run.time
    fc, moving = _coulomb(run, fmu_start)
    fric = fmu_start["friction_el_nm"]
    k = int(np.flatnonzero(np.isclose(t, 0.599))[0])
    assert moving[k]
    assert fc[k] == pytest.approx(fric * 1.5, rel=0.01)  # half-way up the ramp
    assert np.allclose(fc[(t > 0.71) & moving], 2 * fric, rtol=1e-6)


def test_summary_windows_and_table(tmp_path, capsys):
    cfg = _cfg(tmp_path, SHORT.format(stop=2.0, seed=1) + """
[[metrics.windows]]
name = "late"
start_s = 1.0
stop_s = 2.0
[[events]]
time_s = 1.0
plant = "speed_kmh"
value = 20.0
""")
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    el = s["axes"]["elevation"]
    assert set(el["windows"]) >= {"whole", "last_quarter", "late"}
    assert el["windows"]["late"]["start_s"] == pytest.approx(1.0)
    assert [seg["label"] for seg in el["segments"]] == ["start", "speed_kmh=20"]
    from controller.metrics import stabilization_accuracy_mrad

    run = load_run(out)  # recorded at every period here: the metric can be recomputed
    err = run["elevation.command"] - run["plant.gyro_el"]
    assert el["accuracy_mrad"] == pytest.approx(stabilization_accuracy_mrad(err, 1e-3))
    assert s["real_time_factor"] > 0 and s["steps"] == 2000
    assert "speed_kmh=20" in capsys.readouterr().out


def test_plot_verb_redraws(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(EXAMPLES[0]), "--stop-time", "0.5", "--out", str(out), "-q",
                 "--no-plots"]) == 0
    assert not (out / "plots").exists()
    assert main(["plot", str(out)]) == 0
    assert len(list((out / "plots").glob("*.png"))) >= 3
    assert main(["plot", str(tmp_path / "missing")]) == 1


def test_out_dir_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", str(EXAMPLES[0]), "--stop-time", "0.1", "--out", str(out), "-q",
            "--no-plots"]
    assert main(args) == 0
    assert main(args) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert main([*args, "--force"]) == 0


def test_default_run_dir_name(tmp_path):
    cfg = config.load(EXAMPLES[0])
    d = default_run_dir(cfg, base=tmp_path)
    assert d.parent == tmp_path / "runs"
    assert d.name.startswith(EXAMPLES[0].stem + "-")


def test_fmu_build_verb_exports(tmp_path, capsys):
    assert main(["fmu", "build", "--out", str(tmp_path)]) == 0
    names = sorted(p.name for p in tmp_path.glob("*.fmu"))
    assert names == ["TurretPlant_fmi2.fmu", "TurretPlant_fmi3.fmu"]
    assert main(["fmu", "info", str(tmp_path / "TurretPlant_fmi2.fmu")]) == 0
    assert "gyro_el" in capsys.readouterr().out


def test_validate_verb(capsys):
    assert main(["validate", str(EXAMPLES[0])]) == 0
    assert "valid" in capsys.readouterr().out


def test_third_party_fmu_path_relative_to_config(tmp_path):
    from support_fmu import build_test_fmu

    fmu = build_test_fmu(tmp_path / "fmus")
    cfg = _cfg(tmp_path, """
        [simulation]
        stop_time_s = 0.5
        [plant]
        fmu = "fmus/TestPlant.fmu"
        [controller.elevation]
        [recording]
        plots = false
        """)
    assert fmu.exists()
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "-q"]) == 0
    assert load_run(out).summary["plant"]["model_identifier"] == "TestPlant"


def test_recording_signal_selection_and_list_override(tmp_path):
    cfg = config.load(_cfg(tmp_path, SHORT.format(stop=0.3, seed=1) + """
[[events]]
time_s = 0.1
plant = "speed_kmh"
value = 20.0
"""), ['recording.signals=["plant.gyro_*", "elevation.k?"]', "events.0.value=25.0"])
    out = scenario.run(cfg, tmp_path / "sel", progress=False)
    run = load_run(out.run_dir)
    assert set(run.names) == {"time", "plant.gyro_el", "plant.gyro_tr", "elevation.kp",
                              "elevation.ki", "elevation.kd"}
    assert run.summary["events"][0]["value"] == 25.0
    # the accuracy does not depend on what is recorded (full-rate gyro kept by the master)
    assert np.isfinite(run.summary["axes"]["traverse"]["accuracy_mrad"])


def test_a_run_repeats_from_its_resolved_config(tmp_path):
    text = SHORT.format(stop=0.5, seed=2) + """
[controller]
freeze_gains_at_s = 0.3
[[events]]
time_s = 0.2
plant = "speed_kmh"
value = 20.0
"""
    a = _run(tmp_path, "first", text)
    cfg = config.load(a.run_dir / "config.resolved.toml")
    b = scenario.run(cfg, tmp_path / "again", progress=False)
    assert len(b.summary["events"]) == len(a.summary["events"]) == 3
    assert (a.run_dir / "timeseries.f64").read_bytes() == \
        (b.run_dir / "timeseries.f64").read_bytes()


@pytest.mark.parametrize("verb", [["run"], ["validate"], ["plot"], ["fmu"], ["fmu", "build"],
                                  ["fmu", "info"]])
def test_help_everywhere(verb, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*verb, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "usage: cosim" in out
    if verb == ["run"]:
        assert "130" in out and "--stop-time" in out and "--set" in out


def test_freeze_gains_fixes_the_pid_exactly(tmp_path):
    text = SHORT.format(stop=1.0, seed=1) + """
[controller]
freeze_gains_at_s = 0.4
"""
    out = _run(tmp_path, "fixed", text)
    run = load_run(out.run_dir)
    t = run.time
    k = int(np.flatnonzero(np.isclose(t, 0.4))[0])
    for axis in ("elevation", "traverse"):
        for g in ("kp", "ki", "kd"):
            x = run[f"{axis}.{g}"]
            assert np.all(x[k:] == x[k - 1]), (axis, g)  # the gains of the period before
        assert np.ptp(run[f"{axis}.ki"][:k]) > 0.05  # they were being tuned
    fired = run.summary["events"]
    assert {e["target"] for e in fired} == {"elevation.freeze_gains", "traverse.freeze_gains"}
