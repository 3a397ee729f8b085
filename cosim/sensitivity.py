"""Sensitivity of the linear identifier's output to sensor noise and DAC quantization (6.1).

The identifier's output (6.5) is linear in its inputs,
``o(k) = w_1 u(k) + ... + w_{r+1} u(k-r) + w_{r+2} y(k-1) + ... + w_{2r+1} y(k-r)``
(with the thesis' sign convention the last r weights are ``-b_1 .. -b_r``), so an input error
propagates exactly as (6.6) ``Delta o = sum_i w_i Delta q_i``. Two bounds:

* maximum-error method (6.7): with ``|Delta u| <= Delta_u`` and ``|Delta y| <= Delta_y``,
  ``Delta = sum_{i<=r+1} |a_i| Delta_u + sum_i |b_i| Delta_y``. (6.7 as printed repeats
  ``|w_{r+1}|`` in front of ``Delta_{r+2}``; the derivation from 6.6 gives ``|w_{r+2}|``.)
* statistical method (6.8): independent zero-mean errors with standard deviations
  ``sigma_u``, ``sigma_y``: ``V[o] = sum |a_i|^2 sigma_u^2 + sum |b_i|^2 sigma_y^2``.

Defaults are the thesis' bench values: gyro maximum error 0.95 deg/s and standard deviation
0.14 deg/s; a 12-bit DAC over +-10 V, maximum quantization error ``20 V / 2^13 = 2.44 mV``.
The thesis takes the standard deviation of the quantization error as 0; a rounding error
uniform over one LSB has standard deviation ``LSB / sqrt(12) = 1.41 mV`` -- that is the default
here (``dac_sigma="uniform"``); ``dac_sigma=0`` reproduces the thesis' assumption.

Units: the project's identifier regresses the normalised output ``y / ident_y_scale`` on the
normalised command ``u`` in [-1, 1] (= +-10 V at the amplifier), so sensor errors enter as
``Delta_y / ident_y_scale`` and ``Delta_u = Delta_V / 10 V``; the bounds below are returned in
the output's physical unit (rad/s).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "SensorErrors", "max_error", "output_std", "arx_output", "monte_carlo", "SensitivitySeries",
    "sensitivity_series",
]


@dataclass(frozen=True)
class SensorErrors:
    """Input error model of 6.1 (defaults: the thesis' bench, 6.1)."""

    gyro_max_error_dps: float = 0.95
    gyro_sigma_dps: float = 0.14
    dac_bits: int = 12
    dac_span_v: float = 20.0  # -10 V .. +10 V
    #: "uniform" -> LSB/sqrt(12); a number -> that standard deviation in volts (thesis: 0)
    dac_sigma: str | float = "uniform"
    #: volts per unit of the normalised command (full scale +-1 <-> +-10 V)
    volts_per_unit: float = 10.0

    @property
    def dac_max_error_v(self) -> float:
        """Maximum quantization error, ``span / 2^(bits+1)`` (half an LSB)."""
        return self.dac_span_v / 2.0 ** (self.dac_bits + 1)

    @property
    def dac_sigma_v(self) -> float:
        if self.dac_sigma == "uniform":
            return (self.dac_span_v / 2.0**self.dac_bits) / math.sqrt(12.0)
        return float(self.dac_sigma)

    def bounds(self, y_scale: float) -> dict[str, float]:
        """``Delta_u, Delta_y, sigma_u, sigma_y`` in the identifier's (normalised) units."""
        d2r = math.pi / 180.0
        return {
            "du": self.dac_max_error_v / self.volts_per_unit,
            "dy": self.gyro_max_error_dps * d2r / y_scale,
            "su": self.dac_sigma_v / self.volts_per_unit,
            "sy": self.gyro_sigma_dps * d2r / y_scale,
        }

    def as_dict(self) -> dict:
        d = asdict(self)
        d["dac_max_error_v"] = self.dac_max_error_v
        d["dac_sigma_v"] = self.dac_sigma_v
        return d


def max_error(a, b, du: float, dy: float) -> np.ndarray:
    """Maximum output error of eq. 6.7 (normalised units), per row of ``a``/``b``.

    Parameters
    ----------
    a : array_like, shape (..., r+1)
        Weights ``a0 .. ar`` (``w_1 .. w_{r+1}``).
    b : array_like, shape (..., r)
        Weights ``b1 .. br`` (``w_{r+2} .. w_{2r+1}`` up to sign).
    du, dy : float
        Bounds on the command and output errors.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return np.abs(a).sum(axis=-1) * du + np.abs(b).sum(axis=-1) * dy


def output_std(a, b, su: float, sy: float) -> np.ndarray:
    """Standard deviation of the output error, square root of eq. 6.8 (normalised units)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return np.sqrt((a**2).sum(axis=-1) * su**2 + (b**2).sum(axis=-1) * sy**2)


def arx_output(a, b, u_hist, y_hist) -> np.ndarray:
    """Identifier output (3.27/6.5): ``sum a_i u[..., i] - sum b_i y[..., i]``."""
    return (np.asarray(u_hist) * a).sum(axis=-1) - (np.asarray(y_hist) * b).sum(axis=-1)


def monte_carlo(a, b, errors: SensorErrors, y_scale: float, *, n: int = 200_000, seed: int = 0,
                u_hist=None, y_hist=None) -> dict[str, float]:
    """Monte-Carlo check of 6.7 and 6.8 on the same weights.

    Perturbs the identifier's inputs (a random operating point unless given) with errors
    uniform within the bounds (6.7: the largest ``|Delta o|`` must stay below the bound and
    come close to it) and with independent normal errors, and with uniform quantization
    error (6.8: the sample standard deviation of ``Delta o``). ``Delta o`` is computed by
    re-evaluating the identifier's output, not from 6.6, so the check covers the linearity
    step too. Values in normalised units.
    """
    rng = np.random.default_rng(seed)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    bd = errors.bounds(y_scale)
    u0 = rng.uniform(-1, 1, size=a.shape) if u_hist is None else np.asarray(u_hist, float)
    y0 = rng.normal(size=b.shape) if y_hist is None else np.asarray(y_hist, float)
    o0 = arx_output(a, b, u0, y0)
    # maximum-error method: uniform within the bounds, plus the worst-case corner
    du = rng.uniform(-bd["du"], bd["du"], size=(n, a.size))
    dy = rng.uniform(-bd["dy"], bd["dy"], size=(n, b.size))
    d_unif = arx_output(a, b, u0 + du, y0 + dy) - o0
    corner = arx_output(a, b, u0 + bd["du"] * np.sign(a), y0 - bd["dy"] * np.sign(b)) - o0
    # statistical method: gyro noise normal, quantization error uniform over one LSB
    su, sy = bd["su"], bd["sy"]
    half = su * math.sqrt(3.0)  # uniform on [-half, half] has std su
    du = rng.uniform(-half, half, size=(n, a.size))
    dy = rng.normal(0.0, sy, size=(n, b.size))
    d_stat = arx_output(a, b, u0 + du, y0 + dy) - o0
    return {
        "bound_6_7": float(max_error(a, b, bd["du"], bd["dy"])),
        "mc_max_abs": float(np.max(np.abs(d_unif))),
        "mc_corner": float(abs(corner)),
        "std_6_8": float(output_std(a, b, su, sy)),
        "mc_std": float(np.std(d_stat)),
        "n": n,
    }


@dataclass
class SensitivitySeries:
    """6.7/6.8 along a run: bounds vs the identifier's output (the data of Figures 6.2/6.3)."""

    time: np.ndarray
    output: np.ndarray  # identifier output o(k), rad/s
    max_error: np.ndarray  # Delta(k) of 6.7, rad/s
    std: np.ndarray  # sqrt V[o(k)] of 6.8, rad/s
    mask: np.ndarray  # samples the percentages are taken over
    errors: SensorErrors
    y_scale: float

    def percentages(self) -> dict[str, float]:
        """The error bounds as a percentage of the identifier's output.

        ``*_pct_rms``: RMS of the bound over RMS of the output; ``*_pct_peak``: largest bound
        over the largest output; ``*_pct_median``: median of the pointwise ratio
        ``bound(k) / |o(k)|`` over samples where ``|o|`` exceeds 10 % of its RMS. The thesis
        quotes the error against the output it plots (Figures 6.2/6.3): < 1 % (elevation) and
        0.75 % (traverse) for 6.7, about 0 % for 6.8.
        """
        m = self.mask
        if not np.any(m):
            return {}
        o = self.output[m]
        rms_o = float(np.sqrt(np.mean(o**2)))
        peak_o = float(np.max(np.abs(o)))
        big = np.abs(o) > 0.1 * rms_o
        out = {"output_rms_rad_s": rms_o, "output_peak_rad_s": peak_o}
        for name, v in (("max_error", self.max_error[m]), ("std", self.std[m])):
            out[f"{name}_mean_rad_s"] = float(np.mean(v))
            out[f"{name}_pct_rms"] = 100.0 * float(np.sqrt(np.mean(v**2))) / rms_o
            out[f"{name}_pct_peak"] = 100.0 * float(np.max(v)) / peak_o
            if np.any(big):
                out[f"{name}_pct_median"] = 100.0 * float(np.median(v[big] / np.abs(o[big])))
        return out


def sensitivity_series(time, a_t, b_t, output, *, y_scale: float, errors: SensorErrors | None
                       = None, mask=None) -> SensitivitySeries:
    """Apply 6.7 and 6.8 to recorded weight trajectories ``a_t`` (n, r+1), ``b_t`` (n, r).

    ``output`` is the identifier's output o(k) in rad/s (signal ``ident_y``); ``mask``
    selects the samples for the percentages (default: where any weight is non-zero).
    """
    errors = errors or SensorErrors()
    bd = errors.bounds(y_scale)
    a_t = np.asarray(a_t, dtype=float)
    b_t = np.asarray(b_t, dtype=float)
    dmax = max_error(a_t, b_t, bd["du"], bd["dy"]) * y_scale
    sd = output_std(a_t, b_t, bd["su"], bd["sy"]) * y_scale
    if mask is None:
        mask = (np.abs(a_t).sum(axis=1) + np.abs(b_t).sum(axis=1)) > 0
    return SensitivitySeries(
        time=np.asarray(time, dtype=float),
        output=np.asarray(output, dtype=float),
        max_error=dmax,
        std=sd,
        mask=np.asarray(mask, dtype=bool),
        errors=errors,
        y_scale=y_scale,
    )
