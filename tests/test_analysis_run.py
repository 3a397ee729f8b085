"""cosim analyze on a synthetic run directory with known gain and model trajectories."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest

from cosim.analysis.report import analyze_run
from cosim.analysis.run import intervals
from cosim.cli import main as cli_main
from cosim.recording import Recorder

DT = 1e-3
Y_SCALE = 0.05
EVERY = 10  # recorded at 100 Hz


def write_run(path, stop_s=10.0):
    """Rate plant 2.94/(s + 0.06) sampled (ZOH) as the identifier would hold it (3.27, delay 1,
    output / 0.05), gains that cross the stability limit (Kp ~ 680) between 5 and 7 s."""
    p = math.exp(-0.06 * DT)
    a0 = 2.94 / 0.06 * (1 - p) / Y_SCALE
    r = 10
    names = ["time", "plant.gyro_el", "elevation.kp", "elevation.ki", "elevation.kd",
             "elevation.gain_scale", "elevation.ident_ready", "elevation.ident_y"]
    names += [f"elevation.arx_a{i}" for i in range(r + 1)]
    names += [f"elevation.arx_b{i}" for i in range(1, r + 1)]
    rec = Recorder(path, names, chunk_rows=100, sample_dt=DT * EVERY, meta={"rate_hz": 1000.0})
    n = int(round(stop_s / (DT * EVERY)))
    for k in range(n):
        t = k * DT * EVERY
        kp = 20.0 + (1980.0 if 5.0 <= t < 7.0 else 0.0)
        a = np.zeros(r + 1)
        b = np.zeros(r)
        a[0], b[0] = a0, -p
        ready = 1.0 if t >= 1.0 else 0.0
        y = 0.01 * math.sin(2 * math.pi * 1.0 * t)
        rec.append(np.r_[t, y, kp, 0.05, 0.0, 1.0, ready, y, a, b])
    rec.close()
    (path / "config.resolved.toml").write_text(
        '[simulation]\nrate_hz = 1000.0\nstop_time_s = 10.0\n\n[plant]\nkind = "test"\n\n'
        '[controller.elevation]\nmode = "stab"\n\n[controller.elevation.overrides.ident]\n'
        'y_scale = 0.05\n\n[controller.elevation.overrides.supervisor]\n'
        'gain_margin_db = 6.0\nphase_margin_deg = 30.0\n')
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return write_run(tmp_path_factory.mktemp("run"))


def test_intervals():
    t = np.arange(8.0)
    assert intervals(t, np.array([0, 1, 1, 0, 0, 1, 0, 1], bool)) == [[1, 2], [5, 5], [7, 7]]
    assert intervals(t, np.zeros(8, bool)) == []


def test_analyze_marks_the_unstable_interval(run_dir, tmp_path):
    rep = analyze_run(run_dir, out_dir=tmp_path, points=61, measure=False)
    ax = rep["axes"]["elevation"]
    # final loop: Kp = 20, Ki = 0.05 on the sampled rate plant -> stable
    assert ax["loop"]["closed_loop"]["stable"] is True
    assert ax["time"] == pytest.approx(9.99)
    # python-control's poles of the recorded model are the plant's
    assert ax["loop"]["plant"]["poles"][0][0] == pytest.approx(math.exp(-0.06 * DT), abs=1e-9)
    assert ax["loop"]["plant"]["dc_gain"] == pytest.approx(2.94 / 0.06, rel=1e-6)
    unstable = ax["unstable_intervals"]
    assert len(unstable) == 1
    t0, t1 = unstable[0]
    assert 5.0 <= t0 < 5.2 and 6.8 < t1 < 7.0
    # the same gains on python-control directly
    G = control.sample_system(control.tf([2.94], [1, 0.06]), DT, "zoh")
    for kp, stable in ((20.0, True), (2000.0, False)):
        C = control.tf([kp + 0.05, -kp, 0], [1, -1, 0], DT)
        assert (np.max(np.abs(control.feedback(C * G, 1).poles())) < 1) == stable
    # sensitivity figures are there (6.7 >= 6.8)
    s = ax["sensitivity"]
    assert s["max_error_pct_rms"] > s["std_pct_rms"] > 0
    mc = ax["sensitivity_monte_carlo"]
    assert mc["mc_max_abs"] <= mc["bound_6_7"]
    assert mc["mc_std"] == pytest.approx(mc["std_6_8"], rel=0.05)
    on_disk = json.loads((tmp_path / "analysis.json").read_text())
    assert on_disk["axes"]["elevation"]["unstable_intervals"] == unstable
    for name in ("bode", "nyquist", "pzmap", "step", "margins", "sensitivity"):
        assert (tmp_path / ax["figures"][name]).stat().st_size > 1000


def test_cli_analyze_prints_the_table(run_dir, tmp_path, capsys):
    code = cli_main(["analyze", str(run_dir), "--no-measure", "--no-plots", "--points", "20",
                     "--at", "6.0", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    assert "elevation @ t = 6.000 s" in out
    assert "UNSTABLE" in out  # Kp = 2000 at t = 6 s
    assert (tmp_path / "analysis.json").exists()


def test_cli_analyze_names_missing_signals(tmp_path, capsys):
    rec = Recorder(tmp_path, ["time", "plant.gyro_el"], chunk_rows=10, sample_dt=DT)
    rec.append(np.array([0.0, 0.0]))
    rec.close()
    code = cli_main(["analyze", str(tmp_path), "--no-measure", "--axis", "elevation"])
    err = capsys.readouterr().err
    assert code == 1
    assert "elevation.kp" in err and "arx_a0" in err
