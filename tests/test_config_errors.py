"""Malformed scenario configs: each gives its specific message and exit code 2, and no run."""

from __future__ import annotations

import textwrap

import pytest

from cosim import config
from cosim.cli import main
from cosim.errors import ConfigError
from cosim.tomlio import dumps_toml

BASE = """
[simulation]
stop_time_s = 0.05

[controller.elevation]
"""

# (id, config text, key path in the message, words the message must contain)
CASES = [
    ("bad_toml", "[simulation\nstop_time_s = 1\n", "", ["invalid TOML", "line 1"]),
    ("missing_simulation", "[controller.elevation]\n", "simulation", ["missing table"]),
    ("missing_stop_time", "[simulation]\nrate_hz = 1000.0\n[controller.elevation]\n",
     "simulation.stop_time_s", ["missing key", "expected a number"]),
    ("unknown_key", "[simulation]\nstop_tme_s = 1.0\n[controller.elevation]\n",
     "simulation.stop_tme_s", ["unknown key", "did you mean 'stop_time_s'"]),
    ("unknown_section", BASE + "[simulaton]\nseed = 1\n", "simulaton",
     ["did you mean 'simulation'"]),
    ("wrong_type", "[simulation]\nstop_time_s = \"ten\"\n[controller.elevation]\n",
     "simulation.stop_time_s", ["expected a number", "found string 'ten'"]),
    ("negative_stop_time", "[simulation]\nstop_time_s = -1.0\n[controller.elevation]\n",
     "simulation.stop_time_s", ["expected a number > 0", "found -1"]),
    ("seed_float", "[simulation]\nstop_time_s = 1.0\nseed = 1.5\n[controller.elevation]\n",
     "simulation.seed", ["expected an integer", "1.5"]),
    ("no_axis", "[simulation]\nstop_time_s = 1.0\n", "controller", ["no axis enabled"]),
    ("unknown_axis", BASE + "[controller.elevaton]\n", "controller.elevaton",
     ["did you mean 'elevation'"]),
    ("unknown_param", BASE + "[controller.elevation.tuner]\netta = 0.1\n",
     "controller.elevation.tuner.etta", ["did you mean 'eta'"]),
    ("param_type", BASE + "[controller.elevation.tuner]\ninputs = 1.5\n",
     "controller.elevation.tuner.inputs", ["expected an integer", "1.5"]),
    ("param_bool", BASE + "[controller.elevation.friction]\nenabled = 1\n",
     "controller.elevation.friction.enabled", ["expected a boolean", "integer 1"]),
    ("bad_mode", BASE.replace("[controller.elevation]", "[controller.elevation]\nmode = 'stabb'"),
     "controller.elevation.mode", ["expected one of 'stab', 'nonstab'", "did you mean 'stab'"]),
    ("bad_shape", BASE + "[command.elevation]\nshape = 'sine'\n", "command.elevation.shape",
     ["expected one of", "did you mean 'sinus'"]),
    ("command_axis_off", BASE + "[command.traverse]\nshape = 'zero'\n", "command.traverse",
     ["not enabled"]),
    ("event_negative_time", BASE + "[[events]]\ntime_s = -5.0\nplant = 'speed_kmh'\n"
     "value = 3.0\n", "events[0].time_s", ["expected a number >= 0", "found -5"]),
    ("event_no_target", BASE + "[[events]]\ntime_s = 0.01\nvalue = 3.0\n", "events[0]",
     ["exactly one of 'plant'", "'controller'"]),
    ("event_bad_option", BASE + "[[events]]\ntime_s = 0.01\ncontroller = 'elevation.tuner_trian'"
     "\nvalue = false\n", "events[0].controller", ["did you mean 'tuner_train'"]),
    ("record_every_zero", BASE + "[recording]\nevery = 0\n", "recording.every",
     ["expected an integer >= 1", "found 0"]),
    ("sliding_zero_step", BASE + "[metrics.sliding]\nlength_s = 30.0\nstep_s = 0.0\n",
     "metrics.sliding.step_s", ["expected a number > 0", "found 0"]),
    ("sliding_unknown_key", BASE + "[metrics.sliding]\nlenght_s = 30.0\n",
     "metrics.sliding.lenght_s", ["did you mean 'length_s'"]),
    ("mapping_unknown_key", BASE + "[plant.mapping.elevation]\nfeedbak = 'gyro_el'\n",
     "plant.mapping.elevation.feedbak", ["did you mean 'feedback'"]),
    ("missing_fmu_file", BASE + "[plant]\nfmu = 'no_such_plant.fmu'\n", "plant.fmu",
     ["no such file"]),
    ("design_unknown_key", BASE + "[controller.elevation.design]\nenabled = true\n"
     "pm_min_dg = 45.0\n", "controller.elevation.design.pm_min_dg",
     ["did you mean 'pm_min_deg'"]),
    ("design_ms_below_one", BASE + "[controller.elevation.design]\nenabled = true\n"
     "ms_max = 0.5\n", "controller.elevation.design.ms_max", ["expected a number >= 1"]),
    ("design_kinds", BASE + "[controller.elevation.design]\nenabled = true\n"
     "kinds = ['PD']\n", "controller.elevation.design.kinds", ["'PI' and/or 'PID'"]),
]


def _mapping(key: str, name: str) -> str:
    """BASE with ``[plant.mapping.elevation] key = 'name'``."""
    return BASE + f"[plant.mapping.elevation]\n{key} = '{name}'\n"


def _event(plant: str, value: str) -> str:
    """BASE with one plant event at 10 ms setting ``plant`` to ``value`` (TOML)."""
    return BASE + f"[[events]]\ntime_s = 0.01\nplant = '{plant}'\nvalue = {value}\n"


# checks that need the FMU (reported before the run starts, with the closest names)
FMU_CASES = [
    ("unknown_fmu_variable", _mapping("feedback", "gyro_elx"), "plant.mapping.elevation.feedback",
     ["no variable 'gyro_elx'", "closest", "'gyro_el'"]),
    ("output_used_as_input", _mapping("u", "gyro_el"), "plant.mapping.elevation.u",
     ["'gyro_el'", "causality 'output'", "expected 'input'", "'u_el'"]),
    ("input_used_as_output", _mapping("hull_rate", "speed_kmh"),
     "plant.mapping.elevation.hull_rate", ["causality 'input'", "expected 'output'"]),
    ("integer_as_signal", _mapping("rel_rate", "seed"), "plant.mapping.elevation.rel_rate",
     ["causality 'parameter'"]),
    ("unknown_fmu_parameter", BASE + "[plant.parameters]\nfriction_el_nmm = 3.0\n",
     "plant.parameters.friction_el_nmm", ["no variable", "'friction_el_nm'"]),
    ("event_fixed_parameter", _event("gun_mass_kg", "2.0"), "events[0].plant",
     ["'gun_mass_kg'", "cannot be changed during a run"]),
    ("event_actuator_input", _event("u_el", "0.5"), "events[0].plant", ["actuator input"]),
    ("event_value_type", _event("speed_kmh", "'x'"), "events[0].value",
     ["expected a number", "string 'x'"]),
    ("event_unknown_variable", _event("sped_kmh", "20.0"), "events[0].plant",
     ["no variable 'sped_kmh'", "'speed_kmh'"]),
]


def _write(tmp_path, text):
    p = tmp_path / "scenario.toml"
    p.write_text(textwrap.dedent(text))
    return p


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_config_error_table(case, tmp_path):
    _, text, path, words = case
    cfg = _write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        config.load(cfg)
    assert exc.value.path == path
    for w in words:
        assert w in str(exc.value)


@pytest.mark.parametrize("case", FMU_CASES, ids=[c[0] for c in FMU_CASES])
def test_fmu_checks_before_the_run(case, tmp_path, capsys):
    _, text, path, words = case
    cfg = _write(tmp_path, text)
    out = tmp_path / "run"
    assert main(["validate", str(cfg)]) == 2
    assert main(["run", str(cfg), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"{path}:" in err
    for w in words:
        assert w in err
    assert not out.exists(), "a config error must not start a run"


@pytest.mark.parametrize("case", CASES[:8], ids=[c[0] for c in CASES[:8]])
def test_cli_exit_code_and_message(case, tmp_path, capsys):
    _, text, path, words = case
    cfg = _write(tmp_path, text)
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert "error:" in err and words[0] in err
    assert not out.exists()


def test_missing_config_file(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "nope.toml")]) == 2
    assert "not found" in capsys.readouterr().err


def test_set_overrides_are_validated(tmp_path):
    cfg = _write(tmp_path, BASE)
    with pytest.raises(ConfigError) as exc:
        config.load(cfg, ["simulation.rate_hz=-5"])
    assert exc.value.path == "simulation.rate_hz"
    r = config.load(cfg, ["controller.elevation.tuner.eta=0.01", "simulation.seed=7"])
    assert r.axis("elevation").overrides["tuner_eta"] == 0.01
    assert r.simulation.seed == 7
    with pytest.raises(ConfigError) as exc:
        config.load(cfg, ["simulation.stop_time_s"])
    assert exc.value.path == "--set"


def test_resolved_defaults(tmp_path):
    r = config.load(_write(tmp_path, BASE + "[controller.traverse]\nmode = 'nonstab'\n"))
    assert r.simulation.rate_hz == 1000.0
    assert r.axis_names == ["elevation", "traverse"]
    m = r.resolved()["plant"]["mapping"]
    assert m["elevation"] == {"u": "u_el", "gyro": "gyro_el", "rel_rate": "rel_rate_el",
                              "accel": "accel_el", "hull_rate": "hull_rate_el",
                              "feedback": "gyro_el"}
    assert m["traverse"]["feedback"] == "rel_rate_tr"  # non-stab mode feeds back rel. rate
    assert m["traverse"]["accel"] == 0.0
    assert r.commands["elevation"].rate_limit_dps2 == 240.0


def test_freeze_gains_option_adds_events(tmp_path):
    r = config.load(_write(tmp_path, BASE.replace("stop_time_s = 0.05", "stop_time_s = 5.0")
                      + "[controller]\nfreeze_gains_at_s = 2.0\n"))
    ev = r.events
    assert len(ev) == 1 and ev[0].time_s == 2.0
    assert ev[0].target == "elevation.freeze_gains" and ev[0].value is True


def test_freeze_after_friction_is_a_time_of_the_controller_table(tmp_path, capsys):
    r = config.load(_write(tmp_path, BASE + "[controller]\nfreeze_after_friction_s = 60\n"))
    assert r.freeze_after_friction_s == 60.0 and r.events == ()
    assert r.resolved()["controller"]["freeze_after_friction_s"] == 60.0
    assert r.freeze_scope == r.resolved()["controller"]["freeze_scope"] == "axis"
    scoped = _write(tmp_path, BASE + "[controller]\nfreeze_after_friction_s = 6\n"
                    'freeze_scope = "friction"\n')
    assert config.load(scoped).freeze_scope == "friction"
    wrong = _write(tmp_path, BASE + '[controller]\nfreeze_scope = "gains"\n')
    assert main(["validate", str(wrong)]) == 2
    err = capsys.readouterr().err
    assert "controller.freeze_scope" in err and "friction" in err and "gains" in err
    # a valid scope without its time would freeze nothing
    alone = _write(tmp_path, BASE + '[controller]\nfreeze_scope = "friction"\n')
    assert main(["validate", str(alone)]) == 2
    err = capsys.readouterr().err
    assert "controller.freeze_scope" in err and "freeze_after_friction_s" in err
    bad = _write(tmp_path, BASE + "[controller]\nfreeze_after_friction_s = -1.0\n")
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "controller.freeze_after_friction_s" in err and "-1" in err


def test_a_freeze_event_takes_only_true(tmp_path, capsys):
    cfg = _write(tmp_path, BASE + '[[events]]\ntime_s = 0.01\ncontroller = "elevation.freeze"'
                 '\nvalue = false\n')
    code = main(["validate", str(cfg)])
    err = capsys.readouterr().err
    assert code == 2 and "events[0].value" in err and "expected true" in err
    assert "found false" in err or "found bool" in err


@pytest.mark.parametrize(("text", "where"), [
    ("[controller.elevation.design]\nenabled = true\nfriction_restart_on_handover = true\n",
     "controller.elevation.design.friction_restart_on_handover"),
    ('[[events]]\ntime_s = 1.0\ncontroller = "elevation.friction_restart"\nvalue = true\n',
     "events[0].controller")])
def test_a_friction_restart_needs_the_rls_curve(tmp_path, capsys, text, where):
    cfg = _write(tmp_path, BASE + text)
    code = main(["validate", str(cfg)])
    err = capsys.readouterr().err
    assert code == 2 and where in err and "friction.estimator = 'rls'" in err
    assert "found 'network'" in err
    ok = _write(tmp_path, BASE + '[controller.elevation.friction]\nestimator = "rls"\n' + text)
    sc = config.load(ok)
    assert sc.axis("elevation").design in (None, {"friction_restart_on_handover": True})
    assert [e.option for e in sc.events] in ([], ["friction_restart"])


def test_toml_round_trip():
    import tomllib

    data = {"a": 1, "b": {"c": [1.5, 2.0], "d": {"e": "x\"y", "f": True}},
            "events": [{"time_s": 1.0, "plant": "speed_kmh", "value": 30.0}]}
    assert tomllib.loads(dumps_toml(data)) == data


def test_loop_design_needs_the_identifier(tmp_path, capsys):
    cfg = _write(tmp_path, BASE + "[controller.elevation.ident]\nenabled = false\n"
                 "[controller.elevation.design]\nenabled = true\n")
    assert main(["validate", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "controller.elevation.design.enabled" in err and "ident.enabled = true" in err


def test_loop_design_table_is_in_the_resolved_config(tmp_path):
    sc = config.load(_write(tmp_path, BASE + "[controller]\ndesign_latency_s = 1.0\n"
                            "[controller.elevation.design]\nenabled = true\nrate_hz = 0.2\n"))
    assert sc.axis("elevation").design == {"rate_hz": 0.2}
    r = sc.resolved()["controller"]
    assert r["elevation"]["design"] == {"enabled": True, "rate_hz": 0.2}
    assert r["design_latency_s"] == 1.0


def test_toml_writer_escapes_control_characters():
    import tomllib

    data = {"title": "tab\there, bell\x07, quote \" and back\\slash, del\x7f", "k": ["\x00"]}
    assert tomllib.loads(dumps_toml(data)) == data


def test_errors_cross_a_process_boundary_intact():
    """A worker process or a Dask task pickles what it raises: each error comes back with
    its key path, message and time (a ConfigError used to fail to unpickle, which breaks the
    process pool)."""
    import pickle
    from concurrent.futures import ProcessPoolExecutor

    from cosim.errors import PlantConfigError, PlantError, PlantFault

    errors = [ConfigError("controller.elevation.pid.kp", "expected a number, found 'x'"),
              PlantConfigError("plant.outputs.y", "no such variable"),
              PlantError("FMU status error", 1.25), PlantFault("watchdog", None)]
    for e in errors:
        back = pickle.loads(pickle.dumps(e))
        assert type(back) is type(e) and str(back) == str(e)
        assert vars(back) == vars(e)
    with ProcessPoolExecutor(1) as ex, pytest.raises(ConfigError) as exc:
        ex.submit(_raise, errors[0]).result()
    assert exc.value.path == "controller.elevation.pid.kp"


def _raise(e):
    raise e
