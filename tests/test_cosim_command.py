"""Command generator (thesis 5.2), rate limiter, recorder and the summary metric."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cosim.command import DEG, command_series, rate_limit, raw_command
from cosim.recording import DATA_FILE, Recorder, load_run, read_data
from cosim.scenario_spec import CommandSpec, MetricsSpec
from cosim.summary import accuracy_mrad, axis_summary, format_table


def spec(**kw):
    base = {"shape": "zero", "amplitude_dps": 0.0, "offset_dps": 0.0, "frequency_hz": 1.0,
            "phase_deg": 0.0, "duty": 0.5, "start_s": 0.0, "stop_s": None,
            "rate_limit_dps2": 0.0}
    base.update(kw)
    return CommandSpec(axis="elevation", **base)


T = np.arange(0, 2.0, 1e-3)


def test_shapes():
    assert np.all(raw_command(spec(), T) == 0)
    c = raw_command(spec(shape="constant", amplitude_dps=10.0, offset_dps=2.0), T)
    assert np.allclose(c, 12 * DEG)
    s = raw_command(spec(shape="sinus", amplitude_dps=30.0, frequency_hz=0.5), T)
    assert s[500] == pytest.approx(30 * DEG)  # quarter period of 0.5 Hz at 0.5 s
    assert s.max() == pytest.approx(30 * DEG, rel=1e-6)
    b = raw_command(spec(shape="block", amplitude_dps=5.0, frequency_hz=1.0, duty=0.25), T)
    assert set(np.round(b / DEG, 9)) == {5.0, -5.0}
    assert np.mean(b > 0) == pytest.approx(0.25, abs=1e-3)
    w = raw_command(spec(shape="sawtooth", amplitude_dps=4.0, frequency_hz=1.0), T)
    assert w[0] == pytest.approx(-4 * DEG) and w[999] == pytest.approx(4 * DEG, rel=1e-2)
    assert np.all(np.diff(w[:999]) > 0)


def test_start_and_stop_window():
    c = raw_command(spec(shape="constant", amplitude_dps=1.0, start_s=0.5, stop_s=1.5), T)
    assert np.all(c[T < 0.5] == 0) and np.all(c[T >= 1.5] == 0)
    assert np.allclose(c[(T >= 0.5) & (T < 1.5)], DEG)


def test_rate_limiter_keeps_the_acceleration_limit():
    dt = 1e-3
    c = command_series(spec(shape="block", amplitude_dps=30.0, frequency_hz=1.0,
                     rate_limit_dps2=240.0), T.size, dt)
    slope = np.abs(np.diff(c)) / dt
    assert slope.max() <= 240 * DEG * (1 + 1e-9)
    # from 0 to +30 deg/s at 240 deg/s^2 takes 0.125 s
    k = int(np.argmax(c >= 30 * DEG - 1e-12))
    assert k * dt == pytest.approx(0.125 - dt, abs=2 * dt)


def test_rate_limit_kernel_is_exact():
    x = np.array([0.0, 1.0, 1.0, -1.0, -1.0, -1.0])
    assert np.allclose(rate_limit(x, 0.5, 0.0), [0.0, 0.5, 1.0, 0.5, 0.0, -0.5])


def test_recorder_chunks_are_appended_and_partial_rows_dropped(tmp_path):
    rec = Recorder(tmp_path, ["time", "a", "b"], chunk_rows=4, sample_dt=0.1)
    for i in range(10):
        rec.append(np.array([i * 0.1, i, -i], dtype=float))
    # two full chunks flushed by the writer thread, two rows still in memory
    rec.flush()
    rec.close()
    data = read_data(tmp_path)
    assert data.shape == (10, 3) and np.allclose(data[:, 1], np.arange(10))
    # a torn last row (a kill during a write) is ignored
    with open(tmp_path / DATA_FILE, "ab") as f:
        f.write(b"\0" * 12)
    assert read_data(tmp_path).shape == (10, 3)
    run = load_run(tmp_path)
    assert run.summary == {} and np.allclose(run["b"], -np.arange(10))
    assert run.sample_dt == 0.1


def test_recorder_rejects_bad_columns(tmp_path):
    with pytest.raises(ValueError, match="first column"):
        Recorder(tmp_path, ["a", "time"], chunk_rows=2, sample_dt=1.0)
    with pytest.raises(ValueError, match="duplicate"):
        Recorder(tmp_path, ["time", "a", "a"], chunk_rows=2, sample_dt=1.0)


def test_accuracy_is_eq_3_26():
    dt = 1e-3
    t = np.arange(0, 10, dt)
    err = 0.01 * np.cos(2 * np.pi * t)  # integral 0.01/(2 pi) sin: std = amp/sqrt(2)
    expected = 0.01 / (2 * np.pi) / math.sqrt(2) * 1e3
    assert accuracy_mrad(err, dt) == pytest.approx(expected, rel=1e-3)


def test_axis_summary_windows():
    dt = 1e-3
    n = 4000
    t = np.arange(n) * dt
    err = np.where(t < 2.0, 0.02, 0.005) * np.cos(2 * np.pi * 5 * t)
    ftrain = (t > 1.0).astype(float)
    sig = {"elevation.kp": np.linspace(0, 2, n), "elevation.ki": np.full(n, 0.4),
           "elevation.kd": np.zeros(n), "elevation.friction_training": ftrain,
           "elevation.friction_estimate": np.full(n, 0.1)}
    events = [{"time_s": 2.0, "kind": "plant", "target": "speed_kmh", "value": 30.0}]
    s = axis_summary("elevation", err=err, dt=dt, t0=0.0, stop=4.0, signals=sig, time=t,
                     params={"friction_enabled": True, "torque_max_nm": 10000.0},
                     friction_truth=np.full(n, 1000.0),
                     metrics_cfg=MetricsSpec(settle_s=0.5),
                     events=events)
    w = s["windows"]
    assert s["friction_start_s"] == pytest.approx(1.001)
    assert w["before_friction"]["stop_s"] == pytest.approx(1.001)
    assert w["last_quarter"]["start_s"] == pytest.approx(3.0)
    assert w["settled"]["start_s"] == pytest.approx(0.5)
    assert [seg["label"] for seg in s["segments"]] == ["start", "speed_kmh=30"]
    a, b = s["segments"]
    assert a["accuracy_mrad"] == pytest.approx(4 * b["accuracy_mrad"], rel=0.02)
    assert s["final_gains"] == {"kp": 2.0, "ki": 0.4, "kd": 0.0}
    assert s["friction"]["truth_rms_last_quarter"] == pytest.approx(0.1)
    table = format_table({"status": "completed", "simulated_s": 4.0, "wall_s": 0.1,
                          "real_time_factor": 40.0, "axes": {"elevation": s}})
    assert "before_friction [mrad]" in table and "speed_kmh=30" in table
    json.dumps(s)  # the summary is JSON-serializable
    assert "sliding" not in s  # only when asked for


def test_axis_summary_sliding_windows_are_the_accuracy_of_each_span():
    dt = 1e-3
    t = np.arange(4000) * dt
    err = np.where(t < 2.0, 0.02, 0.005) * np.cos(2 * np.pi * 5 * t)
    s = axis_summary("elevation", err=err, dt=dt, t0=0.0, stop=4.0, signals={}, time=t,
                     params={}, friction_truth=None, events=[],
                     metrics_cfg=MetricsSpec(sliding=(1.0, 0.75)))["sliding"]
    # complete windows only: 0, 0.75, 1.5, 2.25 (2.25 + 1 <= 4; 3.0 + 1 = 4 too)
    assert s["start_s"] == pytest.approx([0.0, 0.75, 1.5, 2.25, 3.0])
    for a, acc in zip(s["start_s"], s["accuracy_mrad"], strict=True):
        seg = err[int(round(a / dt)):int(round((a + 1.0) / dt))]
        assert acc == pytest.approx(accuracy_mrad(seg, dt))
    # the window across the step at 2 s lies between the two levels
    assert s["accuracy_mrad"][4] < s["accuracy_mrad"][2] < s["accuracy_mrad"][0]
