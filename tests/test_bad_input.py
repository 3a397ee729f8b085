"""Bad input is a user error (exit 2, one line naming the key, the flag or the file, expected and
found), never a traceback, and nothing is written before every check has passed."""

from __future__ import annotations

import os
import textwrap

import pytest

from cosim.cli import main

BASE = """
[simulation]
stop_time_s = 0.05
[controller.elevation]
"""


def _cfg(tmp_path, text: str = BASE, name: str = "s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def _run(args, capsys) -> tuple[int, str]:
    code = main(args)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def _one_error_line(err: str, verb: str) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"cosim {verb}: error: "), err
    return lines[0]


def test_run_directory_under_a_file_is_refused_before_anything_runs(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    code, err = _run(["run", str(_cfg(tmp_path)), "--out", str(blocker / "run"), "-q"], capsys)
    assert code == 2
    line = _one_error_line(err, "run")
    assert "--out" in line and "is a file" in line
    assert blocker.read_text() == "x"


def test_run_directory_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "run"
    f.write_text("keep me")
    code, err = _run(["run", str(_cfg(tmp_path)), "--out", str(f), "-q"], capsys)
    assert code == 2 and "expected a directory" in _one_error_line(err, "run")
    assert f.read_text() == "keep me"


def test_unwritable_out_dir_is_found_by_validate(tmp_path, capsys):
    cfg = _cfg(tmp_path)
    code, err = _run(["validate", str(cfg), "--set", 'simulation.out_dir="/proc/nope"'], capsys)
    assert code == 2
    line = _one_error_line(err, "validate")
    assert "simulation.out_dir" in line and "cannot create or write" in line


def test_config_that_is_not_utf8_text(tmp_path, capsys):
    p = tmp_path / "binary.toml"
    p.write_bytes(b"\xff\xfe\x00[simulation]\n")
    code, err = _run(["validate", str(p)], capsys)
    assert code == 2
    assert "expected UTF-8 text" in _one_error_line(err, "validate")


def test_a_run_too_large_for_memory_is_refused_before_allocating(tmp_path, capsys):
    cfg = _cfg(tmp_path, BASE.replace("stop_time_s = 0.05", "stop_time_s = 100.0\nrate_hz = 1e9"))
    code, err = _run(["run", str(cfg), "--out", str(tmp_path / "run"), "-q"], capsys)
    assert code == 2
    line = _one_error_line(err, "run")
    assert "simulation.rate_hz" in line and "ceiling" in line and "GiB" in line
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("text,key,words", [
    (BASE + "[plant.parameters]\nspeed_kmh = nan\n", "plant.parameters.speed_kmh",
     ["finite", "nan"]),
    (BASE + "[plant.parameters]\nspeed_kmh = inf\n", "plant.parameters.speed_kmh",
     ["finite", "inf"]),
    (BASE.replace("0.05", "1.0") + "[[events]]\ntime_s = 0.5\nplant = 'speed_kmh'\n"
     "value = nan\n", "events[0].value", ["finite"]),
    (BASE.replace("0.05", "1.0") + "[[events]]\ntime_s = 0.5\ncontroller = "
     "'elevation.pid_kp'\nvalue = inf\n", "events[0].value", ["finite"]),
    (BASE.replace("0.05", "1.0") + "[[events]]\ntime_s = 0.5\ncommand = 'elevation'\n"
     "value = nan\n", "events[0].value", ["finite"]),
])
def test_nan_and_inf_are_refused_by_validate(tmp_path, capsys, text, key, words):
    code, err = _run(["validate", str(_cfg(tmp_path, text))], capsys)
    assert code == 2
    line = _one_error_line(err, "validate")
    assert f"{key}:" in line
    for w in words:
        assert w in line


def test_recording_pattern_that_matches_nothing(tmp_path, capsys):
    cfg = _cfg(tmp_path, BASE + "[recording]\nsignals = ['plant.gyro_*', 'elevation.kpp']\n")
    code, err = _run(["run", str(cfg), "--out", str(tmp_path / "run"), "-q"], capsys)
    assert code == 2
    line = _one_error_line(err, "run")
    assert "recording.signals[1]" in line and "'elevation.kpp'" in line
    assert "'elevation.kp'" in line  # the closest column
    assert not (tmp_path / "run").exists()


def test_a_bad_gyro_mapping_is_reported_under_the_key_the_user_wrote(tmp_path, capsys):
    cfg = _cfg(tmp_path, BASE + "[plant.mapping.elevation]\ngyro = 'gyro_elx'\n")
    code, err = _run(["validate", str(cfg)], capsys)
    assert code == 2
    line = _one_error_line(err, "validate")
    assert "plant.mapping.elevation.gyro:" in line and "feedback" not in line


def test_set_on_an_array_the_config_does_not_have(tmp_path, capsys):
    code, err = _run(["validate", str(_cfg(tmp_path)), "--set", "events.3.value=1"], capsys)
    assert code == 2
    line = _one_error_line(err, "validate")
    assert "--set events[3]" in line and "has no events" in line


def test_sweep_file_given_to_validate_is_validated_as_a_sweep(tmp_path, capsys):
    _cfg(tmp_path, BASE, "base.toml")
    sweep = tmp_path / "sw.toml"
    sweep.write_text('base = "base.toml"\n[grid]\n"controller.elevation.tuner.eta" = '
                     '[0.01, 0.02]\n')
    assert main(["validate", str(sweep)]) == 0
    assert "valid sweep of 2 runs" in capsys.readouterr().out
    sweep.write_text('base = "base.toml"\n[grid]\n"controller.elevation.tuner.eta" = '
                     '[0.01, "x"]\n')
    code, err = _run(["validate", str(sweep)], capsys)
    assert code == 2
    line = _one_error_line(err, "validate")
    assert "controller.elevation.tuner.eta" in line and "grid point 1" in line


def test_validate_names_the_blocks_and_where_their_switch_came_from(tmp_path, capsys):
    cfg = _cfg(tmp_path, BASE + "[controller.elevation.friction]\nenabled = false\n")
    assert main(["validate", str(cfg)]) == 0
    out = capsys.readouterr().out
    assert "friction off (set)" in out and "tuner on (default)" in out


def test_internal_error_is_one_line_and_the_traceback_needs_debug(tmp_path, capsys,
                                                                    monkeypatch):
    from cosim import scenario

    def boom(*a, **k):
        raise RuntimeError("something the code did not expect\nsecond line")

    monkeypatch.setattr(scenario, "validate_only", boom)
    cfg = _cfg(tmp_path)
    assert main(["validate", str(cfg)]) == 1
    err = capsys.readouterr().err
    assert err.strip() == ("cosim validate: internal error: RuntimeError: something the code "
                           "did not expect (run again with --debug for the traceback)")
    assert main(["--debug", "validate", str(cfg)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" in err and "second line" in err


def test_force_keeps_the_previous_run_when_the_new_config_is_bad(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", str(_cfg(tmp_path)), "--out", str(out), "-q", "--no-plots"]) == 0
    before = sorted(os.listdir(out))
    bad = _cfg(tmp_path, BASE + "[plant.mapping.elevation]\nu = 'nope'\n", "bad.toml")
    code, _ = _run(["run", str(bad), "--out", str(out), "-q", "--force"], capsys)
    assert code == 2
    assert sorted(os.listdir(out)) == before


@pytest.mark.parametrize("line,key,words", [
    ('speed_kmh = "fast"', "plant.parameters.speed_kmh", ["expected a number", "'fast'"]),
    ("terrain = 1.5", "plant.parameters.terrain", ["expected an integer", "1.5"]),
    ("terrain = true", "plant.parameters.terrain", ["expected an integer", "boolean"]),
    ("speed_kmh = 1e300", "plant.parameters.speed_kmh", ["range the FMU declares", "1e+300"]),
    ("gun_mass_kg = -5.0", "plant.parameters.gun_mass_kg", ["[0, 100000] kg", "-5"]),
])
def test_plant_parameters_of_the_wrong_type_or_range_exit_2_with_their_key(
        tmp_path, capsys, line, key, words):
    cfg = _cfg(tmp_path, BASE + f"[plant.parameters]\n{line}\n")
    for verb in ("validate", "run"):
        args = [verb, str(cfg)] + (["--out", str(tmp_path / "run"), "-q"] if verb == "run"
                                   else [])
        code, err = _run(args, capsys)
        assert code == 2
        msg = _one_error_line(err, verb)
        assert f"{key}:" in msg
        for w in words:
            assert w in msg
    assert not (tmp_path / "run").exists()


def test_a_third_party_fmus_declared_range_is_checked_before_the_run(tmp_path, capsys):
    """The units2 test FMU declares tau_s in [0.001, 10] s but does not check it itself."""
    from support_fmu import build_fmu

    fmu = build_fmu("units2")
    text = (BASE + f'[plant]\nfmu = "{fmu}"\n[plant.parameters]\ntau_s = 100.0\n'
            '[plant.mapping.elevation]\nu = "u"\ngyro = "rate_dps"\nrel_rate = "rate_dps"\n'
            'accel = 0.0\nhull_rate = 0.0\n')
    code, err = _run(["validate", str(_cfg(tmp_path, text))], capsys)
    assert code == 2
    line = _one_error_line(err, "validate")
    assert "plant.parameters.tau_s:" in line and "[0.001, 10] s" in line and "100" in line
    ok = text.replace("tau_s = 100.0", "tau_s = 0.5")
    assert main(["validate", str(_cfg(tmp_path, ok, "ok.toml"))]) == 0


def test_force_also_removes_what_a_killed_run_left_half_written(tmp_path, capsys):
    from cosim.recording import temporary_name

    out = tmp_path / "run"
    cfg = _cfg(tmp_path)
    assert main(["run", str(cfg), "--out", str(out), "-q", "--no-plots"]) == 0
    left = [temporary_name(out / "timeseries.csv"), temporary_name(out / "summary.json")]
    for f in left:
        f.write_text("half")
    (out / "notes.txt").write_text("mine")  # not a run's file: stays
    assert main(["run", str(cfg), "--out", str(out), "-q", "--no-plots", "--force"]) == 0
    assert not any(f.exists() for f in left)
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "summary.json").exists()


@pytest.mark.parametrize("block,key,value,words", [
    ("supervisor", "gain_margin_db", "1e308", ["[0, 60] dB", "1e+308"]),
    ("supervisor", "phase_margin_deg", "200.0", ["[0, 180) deg", "200"]),
    ("supervisor", "min_scale", "5.0", ["(0, 1)", "5.0"]),
    ("ident", "order", "0", ["integer in [1, 100]", "0"]),
    ("friction", "inputs", "1099511627776", ["integer in [1, 1000]", "1099511627776"]),
])
def test_controller_parameter_out_of_range_is_named_by_the_key_the_user_wrote(
        tmp_path, capsys, block, key, value, words):
    cfg = _cfg(tmp_path, BASE + f"[controller.elevation.{block}]\n{key} = {value}\n")
    code, err = _run(["validate", str(cfg)], capsys)
    assert code == 2
    msg = _one_error_line(err, "validate")
    assert msg.startswith(f"cosim validate: error: controller.elevation.{block}.{key}: "), msg
    for w in words:
        assert w in msg


def test_bench_fault_time_too_long_to_count_is_a_config_error(tmp_path, capsys):
    from pathlib import Path

    example = Path(__file__).parents[1] / "examples" / "bench_sinus10_3hz.toml"
    code, err = _run(["validate", str(example), "--set", "hil.safety.fault_time_s=1e308"],
                     capsys)
    assert code == 2
    msg = _one_error_line(err, "validate")
    assert "hil.safety.fault_time_s:" in msg and "<= 3600" in msg


@pytest.mark.parametrize("value,words", [("nan", ["finite", "nan"]),
                                         ("1e300", ["range the FMU declares", "1e+300"])])
def test_a_virtual_board_input_is_named_under_inputs(tmp_path, capsys, value, words):
    from pathlib import Path

    example = Path(__file__).parents[1] / "examples" / "bench_sinus10_3hz.toml"
    code, err = _run(["validate", str(example), "--set", f"hil.virtual.inputs.speed_kmh={value}"],
                     capsys)
    assert code == 2
    msg = _one_error_line(err, "validate")
    assert "hil.virtual.inputs.speed_kmh:" in msg, msg
    for w in words:
        assert w in msg
