"""The sensitivity formulas of 6.1 (6.7, 6.8) against Monte-Carlo on the same weights."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.sensitivity import (
    SensorErrors,
    max_error,
    monte_carlo,
    output_std,
    sensitivity_series,
)


def weights(seed=0, r=10):
    rng = np.random.default_rng(seed)
    a = rng.normal(0, 0.02, size=r + 1)
    a[0] = 0.06
    b = rng.normal(0, 0.05, size=r)
    b[0] = -0.95
    return a, b


def test_thesis_bench_values():
    e = SensorErrors()
    assert e.dac_max_error_v == pytest.approx(20 / 2**13)  # 0.0024 V, 6.1
    assert e.dac_sigma_v == pytest.approx(20 / 2**12 / math.sqrt(12))
    assert SensorErrors(dac_sigma=0.0).dac_sigma_v == 0.0  # the thesis' assumption
    bd = e.bounds(y_scale=0.05)
    assert bd["dy"] == pytest.approx(math.radians(0.95) / 0.05)
    assert bd["sy"] == pytest.approx(math.radians(0.14) / 0.05)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_formulas_match_monte_carlo(seed):
    a, b = weights(seed)
    mc = monte_carlo(a, b, SensorErrors(), 0.05, n=100_000, seed=seed)
    # 6.7 is a bound: never exceeded, attained at the worst-case corner
    assert mc["mc_max_abs"] <= mc["bound_6_7"] * (1 + 1e-12)
    assert mc["mc_corner"] == pytest.approx(mc["bound_6_7"], rel=1e-9)
    assert mc["mc_max_abs"] > 0.5 * mc["bound_6_7"]
    # 6.8: the standard deviation of the perturbed output, within Monte-Carlo error
    assert mc["mc_std"] == pytest.approx(mc["std_6_8"], rel=0.015)


def test_statistical_method_with_zero_quantization_sigma():
    a, b = weights(4)
    e = SensorErrors(dac_sigma=0.0)
    bd = e.bounds(0.05)
    assert output_std(a, b, bd["su"], bd["sy"]) == pytest.approx(
        np.sqrt(np.sum(b**2)) * bd["sy"])
    mc = monte_carlo(a, b, e, 0.05, n=50_000, seed=4)
    assert mc["mc_std"] == pytest.approx(mc["std_6_8"], rel=0.02)


def test_series_percentages():
    a, b = weights(0)
    n = 1000
    t = np.arange(n) * 1e-3
    a_t = np.tile(a, (n, 1))
    b_t = np.tile(b, (n, 1))
    o = 0.2 * np.sin(2 * np.pi * 5 * t)  # rad/s
    s = sensitivity_series(t, a_t, b_t, o, y_scale=0.05)
    bd = SensorErrors().bounds(0.05)
    np.testing.assert_allclose(s.max_error, max_error(a, b, bd["du"], bd["dy"]) * 0.05)
    p = s.percentages()
    rms = 0.2 / math.sqrt(2)
    assert p["max_error_pct_rms"] == pytest.approx(100 * s.max_error[0] / rms, rel=1e-3)
    assert p["std_pct_peak"] == pytest.approx(100 * s.std[0] / 0.2, rel=1e-3)
    assert p["std_pct_rms"] < p["max_error_pct_rms"]
