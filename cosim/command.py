"""Command generator of thesis 5.2: zero, constant, sinus, block and saw-tooth speed commands
with an offset, followed by the rate limiter that keeps the command within the turret's
acceleration limit (±240 deg/s² on the thesis' bench).

The whole command of a run is generated before the run (one float64 per axis and period), so the
master's per-period work is an array read.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from cosim.scenario_spec import CommandSpec

DEG = math.pi / 180.0


@njit(cache=True)
def rate_limit(x: np.ndarray, max_delta: float, x0: float) -> np.ndarray:
    """Slew-rate limiter: ``y[k] = y[k-1] + clip(x[k] - y[k-1], -max_delta, max_delta)``.

    ``y[-1] = x0``. Equivalent to Simulink's Rate Limiter block with symmetric limits.
    """
    y = np.empty_like(x)
    prev = x0
    for k in range(x.shape[0]):
        d = x[k] - prev
        if d > max_delta:
            d = max_delta
        elif d < -max_delta:
            d = -max_delta
        prev = prev + d
        y[k] = prev
    return y


def raw_command(spec: CommandSpec, t: np.ndarray) -> np.ndarray:
    """The command shape of ``spec`` (``[command.<axis>]``) in rad/s at ``t``.

    Shapes (amplitude A, offset c, frequency f, phase phi, duty d, local time s = t - start_s):

    - ``zero``: 0
    - ``constant``: c + A
    - ``sinus``: c + A sin(2 pi f s + phi)
    - ``block``: c + A for the first d of each period, c - A for the rest
    - ``sawtooth``: c + A (2 frac(f s + phi / 2 pi) - 1)

    Outside ``[start_s, stop_s)`` the command is zero.
    """
    shape = spec.shape
    a = spec.amplitude_dps * DEG
    c = spec.offset_dps * DEG
    f = spec.frequency_hz
    phi = spec.phase_deg * DEG
    s = t - spec.start_s
    if shape == "zero":
        x = np.zeros_like(t)
    elif shape == "constant":
        x = np.full_like(t, c + a)
    elif shape == "sinus":
        x = c + a * np.sin(2 * np.pi * f * s + phi)
    elif shape == "block":
        frac = np.mod(f * s + phi / (2 * np.pi), 1.0)
        x = c + np.where(frac < spec.duty, a, -a)
    elif shape == "sawtooth":
        frac = np.mod(f * s + phi / (2 * np.pi), 1.0)
        x = c + a * (2.0 * frac - 1.0)
    else:
        raise ValueError(f"unknown command shape {shape!r}")
    active = t >= spec.start_s
    if spec.stop_s is not None:
        active &= t < spec.stop_s
    return np.where(active, x, 0.0)


def command_series(spec: CommandSpec, n: int, dt: float, t0: float = 0.0) -> np.ndarray:
    """``n`` samples of the rate-limited command (rad/s) at ``t0 + k dt``."""
    t = t0 + dt * np.arange(n, dtype=np.float64)
    return rate_limited(raw_command(spec, t), dt, spec.rate_limit_dps2 * DEG, 0.0)


def rate_limited(x: np.ndarray, dt: float, limit: float, x0: float) -> np.ndarray:
    """``x`` (rad/s, one sample per ``dt``) through the acceleration limit ``limit`` (rad/s^2;
    0 = none), starting from ``x0``."""
    if limit > 0 and x.shape[0]:
        return rate_limit(np.ascontiguousarray(x, dtype=np.float64), limit * dt, x0)
    return x


__all__ = ["DEG", "rate_limit", "raw_command", "command_series", "rate_limited"]
