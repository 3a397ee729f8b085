"""The frequency-response experiment recovers a known discrete model's |G| and phase."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from cosim.freqresp import (
    DiscreteLTIPlant,
    documented_model,
    fit_figures,
    measure_frequency_response,
    multisine,
)

DT = 1e-3


def test_multisine_lines_are_periodic_bins():
    ex = multisine(DT, 2.0, 0.5, 200.0, n_lines=30, amplitude=0.1)
    assert len(ex.signal) == 2000
    assert np.max(np.abs(ex.signal)) == pytest.approx(0.1)
    spec = np.abs(np.fft.rfft(ex.signal))
    excited = np.zeros(len(spec), bool)
    excited[ex.bins] = True
    assert np.all(spec[excited] > 1e3 * spec[~excited].max())
    assert ex.freqs_hz[0] == pytest.approx(0.5) and ex.freqs_hz[-1] <= 200.0


def test_experiment_recovers_known_model():
    # elevation-like rate plant 2.94/(s + 0.5) with a 5 ms actuator lag, sampled with ZOH
    gc = control.tf([2.94], [1, 0.5]) * control.tf([1], [0.005, 1])
    gd = control.sample_system(gc, DT, method="zoh")
    plant = DiscreteLTIPlant(gd, "u_el", "gyro_el")
    ex = multisine(DT, 2.0, 0.5, 200.0, n_lines=30, amplitude=0.1)
    res = measure_frequency_response(plant, dt=DT, input_name="u_el", output_name="gyro_el",
                                     excitation=ex, periods=3, settle_s=2.0, bias_rate=0.05)
    true = np.array([complex(gd(np.exp(1j * w * DT))) for w in res.omega])
    fit = fit_figures(res.omega, res.response, true)
    # stated tolerance: |G| within 0.5 %, phase within 0.5 deg at every line
    assert fit["all"]["mag_rel_err_max"] < 5e-3
    assert fit["all"]["phase_err_max_deg"] < 0.5
    assert isinstance(res.frd, control.FrequencyResponseData)
    assert res.frd.dt == DT
    np.testing.assert_allclose(res.frd.omega, res.omega)
    # and the held operating point: mean rate = bias
    assert np.mean(res.y[-2000:]) == pytest.approx(0.05, rel=0.02)


def test_documented_model_zoh():
    gc, gd = documented_model(3400.0, 10000.0, 50.0, DT)
    p = math.exp(-50.0 / 3400.0 * DT)
    assert gd.poles()[0] == pytest.approx(p)
    assert control.dcgain(gd) == pytest.approx(10000.0 / 50.0, rel=1e-9)


def test_fmu_experiment_matches_documented_linearization(tmp_path, capsys):
    """On the built-in FMU at the stated operating point (hull at rest, axis sliding at
    0.04 rad/s) the measured response matches Tmax/(J s + c) from the FMU's parameters."""
    from cosim.cli import main as cli_main

    code = cli_main(["identify", "--axis", "elevation", "--out", str(tmp_path), "--no-plots",
                     "--periods", "2", "--lines", "25"])
    assert code == 0
    out = capsys.readouterr().out
    assert "documented " in out and " vs measured:" in out
    import json

    d = json.loads((tmp_path / "frd_elevation.json").read_text())
    w = np.asarray(d["omega_rad_s"])
    g = np.asarray(d["re"]) + 1j * np.asarray(d["im"])
    doc = d["documented"]
    _, gd = documented_model(doc["J"], doc["Tmax"], doc["c"], DT)
    model = np.array([complex(gd(np.exp(1j * x * DT))) for x in w])
    band = (w > 2 * np.pi * 1.0) & (w < 2 * np.pi * 150.0)
    fit = fit_figures(w[band], g[band], model[band])["all"]
    assert fit["mag_rel_err_median"] < 0.02
    assert fit["phase_err_median_deg"] < 1.0
    # the operating point held: the axis never reversed (no sticking)
    assert d["operating_point"]["rel_rate_min_rad_s"] > 0
