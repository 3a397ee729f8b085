"""The virtual board end to end: a separate server process, converters, noise, watchdog, signals.

These runs are short (a few seconds at 1 kHz) and assert behaviour, never wall-clock timings.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from support_live import wait_for

from cosim.errors import PlantConfigError
from cosim.plant import load_plant

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "bench_traverse_sinus30.toml"
GYRO_SCALE = 0.17453293  # rad/s per volt in the example


def env(tmp_path):
    e = dict(os.environ)
    e["TURRET_COSIM_STATE"] = str(tmp_path / "state")
    e["PYTHONPATH"] = str(ROOT) + os.pathsep + e.get("PYTHONPATH", "")
    return e


def events(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


@pytest.fixture(autouse=True)
def _fault_latches_in_tmp(tmp_path, monkeypatch):
    monkeypatch.setenv("TURRET_COSIM_STATE", str(tmp_path / "state"))


def section(**virtual):
    return {
        "board": "virtual",
        "virtual": {"inputs": {"speed_kmh": 0.0}, **virtual},
        "channels": {
            "feedback_tr": {"direction": "in", "physical": "ai0", "signal": "gyro_tr",
                            "scale": GYRO_SCALE},
            "motor_tr": {"direction": "out", "physical": "ao0", "signal": "u_tr",
                         "scale": 10.0},
        },
    }


@pytest.fixture(scope="module")
def bench_run(tmp_path_factory):
    """One short bench run of the 5.2 example through ``cosim run``."""
    tmp = tmp_path_factory.mktemp("bench")
    out = tmp / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", str(EXAMPLE), "--stop-time", "4", "--out",
         str(out), "--no-plots", "--set", "recording.every=1"],
        capture_output=True, text=True, env=env(tmp), timeout=240,
    )
    return proc, out


@pytest.mark.slow  # a bench run of several seconds in real time
def test_bench_run_completes_with_timing_report(bench_run):
    proc, out = bench_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "period jitter" in proc.stdout
    s = json.loads((out / "summary.json").read_text())
    hil = s["plant"]["hil"]
    assert hil["board"] == "virtual"
    assert hil["timing"]["periods"] == 3999
    for key in ("period_jitter_p50_us", "period_jitter_p99_us", "period_jitter_max_us",
                "overruns", "worst_overrun_streak", "compute_p99_us", "latency_p99_us"):
        assert key in hil["timing"]
    assert (out / "plots" / "timing_histogram.png").is_file()
    assert hil["fault"] is None


@pytest.mark.slow  # a bench run of several seconds in real time
def test_converter_quantization_and_gyro_noise_visible(bench_run):
    from cosim.recording import load_run

    proc, out = bench_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = load_run(out)
    gyro = run.signals["plant.gyro_tr"]
    # 16-bit ADC over ±10 V: every reading is a whole number of LSBs
    lsb = 20.0 / 65536 * GYRO_SCALE
    codes = (gyro / lsb)
    assert np.allclose(codes, np.round(codes), atol=1e-6)
    # 12-bit DAC: the volts the amplifier got are on the 4.88 mV grid
    volts = run.signals["plant.hil.motor_tr_volts"]
    steps = volts / (20.0 / 4096)
    assert np.allclose(steps, np.round(steps), atol=1e-6)
    assert np.unique(volts).size > 20
    # the bench's gyro noise (σ 0.14 deg/s): the second difference of white noise has
    # σ·√6, the 0.1 Hz command contributes nothing at 1 ms spacing
    d2 = np.diff(np.degrees(gyro[500:]), 2)
    sigma = d2.std() / math.sqrt(6)
    assert 0.08 < sigma < 0.3
    assert np.abs(d2).max() < 4 * 0.95  # bounded noise


@pytest.mark.slow  # a bench run of several seconds in real time
def test_controller_learns_on_the_virtual_board(bench_run):
    from cosim.recording import load_run

    proc, out = bench_run
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = load_run(out)
    kp, ki = run.signals["traverse.kp"], run.signals["traverse.ki"]
    assert kp[0] < 0.05 and ki[0] < 0.05  # the tuner starts from zero gains
    assert kp[-1] > 5 * max(kp[0], 0.01)
    # and the turret follows the command
    cmd = run.signals["traverse.command"]
    gyro = run.signals["plant.gyro_tr"]
    n = len(cmd)
    err = np.abs(cmd[n // 2:] - gyro[n // 2:])
    assert err.mean() < 0.3 * np.abs(cmd[n // 2:]).mean()


def test_unknown_fmu_variable_is_reported_before_the_server_starts(tmp_path):
    s = section()
    s["channels"]["feedback_tr"]["signal"] = "gyro_trr"
    plant = load_plant("virtual", s, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)
    with pytest.raises(PlantConfigError) as exc:
        plant.configure(["u_tr"], ["gyro_trr"])
    assert exc.value.path == "hil.channels.feedback_tr.signal"
    assert "did you mean 'gyro_tr'" in str(exc.value)
    assert plant.board.proc is None
    plant.close()


def test_unknown_physical_channel(tmp_path):
    s = section()
    s["channels"]["motor_tr"]["physical"] = "ao9"
    plant = load_plant("virtual", s, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)
    with pytest.raises(PlantConfigError, match="ao9") as exc:
        plant.configure(["u_tr"], ["gyro_tr"])
    assert exc.value.path == "hil.channels.motor_tr.physical"
    plant.close()


def test_events_can_set_plant_inputs_only(tmp_path):
    plant = load_plant("virtual", section(), path="hil", rate_hz=1000.0, seed=0,
                       out_dir=tmp_path)
    try:
        plant.configure(["u_tr"], ["gyro_tr"])
        assert plant.check_settable("speed_kmh") is None
        assert "parameter" in plant.check_settable("gun_mass_kg")
        assert "did you mean" in plant.check_settable("sped_kmh")
        assert plant.start_value("max_torque_tr_nm") == pytest.approx(40000.0)
    finally:
        plant.close()
    assert plant.board.proc is None  # the server is gone


CONTROLLER_SCRIPT = textwrap.dedent("""
    import json, sys
    import numpy as np
    from cosim.plant import load_plant
    section = json.loads(sys.argv[1])
    plant = load_plant("virtual", section, path="hil", rate_hz=1000.0, seed=0,
                       out_dir=sys.argv[2])
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    out = np.zeros(1)
    t, k = 0.0, 0
    while True:
        plant.read(out)
        plant.write(np.array([0.3]))
        plant.advance(t, 1e-3)
        t += 1e-3
        k += 1
        if k == 300:
            print("RUNNING", flush=True)
""")


def test_watchdog_zeroes_torque_when_the_controller_dies(tmp_path):
    s = section(watchdog_timeout_s=0.05)
    proc = subprocess.Popen([sys.executable, "-c", CONTROLLER_SCRIPT, json.dumps(s),
                             str(tmp_path)], stdout=subprocess.PIPE, text=True, env=env(tmp_path))
    try:
        line = proc.stdout.readline()
        assert line.strip() == "RUNNING"
        os.kill(proc.pid, signal.SIGKILL)  # no clean-up of any kind in the controller
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
    ev_file = tmp_path / "virtual_board_events.jsonl"
    ev = wait_for(lambda: (e := events(ev_file)) and e[-1]["event"] == "exit" and e,
                  "the orphaned virtual board to exit", 30)
    kinds = [e["event"] for e in ev]
    assert "orphaned" in kinds and "watchdog" in kinds
    wd = next(e for e in ev if e["event"] == "watchdog")
    # it tripped within its timeout (in server periods), with torque applied before
    assert wd["periods_without_command"] <= wd["watchdog_periods"] + 1
    assert abs(wd["torque_before"][1]) > 1000.0  # u 0.3 of 40 kN·m
    after = next(e for e in ev if e["event"] == "torque_after_watchdog")
    assert after["torque"][1] == 0.0 and after["applied_volts"] == [0.0]
    assert after["k"] - wd["k"] <= 1


@pytest.mark.slow  # a bench run in real time, interrupted
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_leaves_outputs_safe_and_data_on_disk(tmp_path, sig):
    from cosim.recording import load_run

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim.cli", "run", str(EXAMPLE), "--stop-time", "60", "--out",
         str(out), "--no-plots", "-q"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(tmp_path))
    ev_file = out / "virtual_board_events.jsonl"
    try:
        wait_for(lambda: any(e["event"] == "enable" for e in events(ev_file)),
                 "the bench to start", 120)
        time.sleep(2.0)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err[-3000:]
    ev = events(ev_file)
    kinds = [e["event"] for e in ev]
    # the amplifier was disabled by the controller before the server was told to exit
    assert kinds.index("disable") < kinds.index("exit")
    assert ev[-1]["event"] == "exit" and ev[-1]["last_applied_volts"] == [0.0]
    assert ev[-1]["amplifier_enabled"] is False and ev[-1]["torque"][1] == 0.0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted"
    assert s["plant"]["hil"]["stop_reason"] == f"signal {sig.name}"
    run = load_run(out)
    assert run.time[-1] > 1.0
    assert np.isfinite(run.signals["plant.gyro_tr"]).all()


@pytest.mark.slow  # a bench run of several seconds in real time
def test_safety_fault_exit_code_latch_and_explicit_reset(tmp_path):
    e = env(tmp_path)

    def run(out, *extra):
        return subprocess.run(
            [sys.executable, "-m", "cosim.cli", "run", str(EXAMPLE), "--stop-time", "3",
             "--out", str(tmp_path / out), "--no-plots", "-q", *extra],
            capture_output=True, text=True, env=e, timeout=240)

    trip = ["--set", "hil.safety.fault_threshold=0.05", "--set", "hil.safety.fault_time_s=0.05"]
    first = run("r1", *trip)
    assert first.returncode == 4, first.stderr[-3000:]
    s = json.loads((tmp_path / "r1" / "summary.json").read_text())
    assert "FAULT CHECK" in s["plant"]["hil"]["fault"]
    ev = events(tmp_path / "r1" / "virtual_board_events.jsonl")
    assert ev[-1]["last_applied_volts"] == [0.0]
    # the board is latched: the next run refuses to start, whatever its settings
    second = run("r2")
    assert second.returncode == 4
    assert "latched" in second.stderr and "python -m hil reset virtual-local" in second.stderr
    reset = subprocess.run([sys.executable, "-m", "hil", "reset", "virtual-local"],
                           capture_output=True, text=True, env=e, timeout=60)
    assert reset.returncode == 0 and "cleared" in reset.stdout
    third = run("r3", "--stop-time", "1")
    assert third.returncode == 0, third.stderr[-3000:]


def test_the_server_checks_parameter_values_through_the_fmu_layer(tmp_path):
    s = section(parameters={"terrain": 1.5})  # an Integer parameter
    plant = load_plant("virtual", s, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)
    try:
        with pytest.raises(PlantConfigError) as exc:
            plant.configure(["u_tr"], ["gyro_tr"])
    finally:
        plant.close()
    assert exc.value.path == "hil.virtual.parameters.terrain"
    assert "expected an integer" in str(exc.value)


def test_no_shared_memory_is_left_once_the_server_runs(tmp_path):
    mine = f"cosim-shm-{os.getpid()}-*"
    before = set(Path("/dev/shm").glob(mine))
    plant = load_plant("virtual", section(), path="hil", rate_hz=1000.0, seed=0,
                       out_dir=tmp_path)
    try:
        plant.configure(["u_tr"], ["gyro_tr"])
        assert not plant.board.shm.path.exists()  # unlinked as soon as the server mapped it
        assert plant.board.status()["server_periods"] >= 1
    finally:
        plant.close()
    assert set(Path("/dev/shm").glob(mine)) == before
