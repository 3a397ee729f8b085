"""Per-period numerics of the board plant, compiled with numba.

A board period touches a handful of channels; as separate numpy calls, scaling, sanity checks,
clamp, slew limit and FAULT CHECK cost 20-50 us per period on a small VM, which is a large
share of a 1 ms period. These kernels do the same work in one compiled call each (about a
microsecond). They operate on the state arrays of :class:`hil.safety.SensorSanity`,
:class:`hil.safety.OutputLimiter` and :class:`hil.safety.FaultCheck`, whose Python methods
are the reference implementation of the same rules.

Return codes: ``(0, -1)`` ok; ``(1, i)`` input ``i`` non-finite; ``(2, i)`` input ``i`` out of
range; ``(3, i)`` input ``i`` stuck; ``(4, i)`` FAULT CHECK on output ``i``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["read_kernel", "write_kernel", "quantize_into", "dequantize_into", "warm_up"]


@numba.njit(cache=True, nogil=True)
def read_kernel(volts, scale, off, lo, hi, last, same, stuck_limit, diff_a, diff_b, values,
                in_map, out):
    """Scale inputs (``value = scale * volts + offset``), check them, fill the requested ones."""
    n = volts.size
    code, idx = 0, -1
    for i in range(n):
        v = scale[i] * volts[i] + off[i]
        values[i] = v
        if code == 0:
            if not math.isfinite(v):
                code, idx = 1, i
            elif v < lo[i] or v > hi[i]:
                code, idx = 2, i
        if volts[i] == last[i]:
            same[i] += 1
        else:
            same[i] = 0
        last[i] = volts[i]
        if code == 0 and same[i] >= stuck_limit[i]:
            code, idx = 3, i
    for j in range(diff_a.size):
        values[n + j] = values[diff_a[j]] - values[diff_b[j]]
    for k in range(in_map.size):
        out[k] = values[in_map[k]]
    return code, idx


@numba.njit(cache=True, nogil=True)
def write_kernel(cmd, lo, hi, step_max, safe, last, clamped, slewed, fc_enabled, fc_threshold,
                 fc_count, fc_limit, out_scale, out_off, lim, volts):
    """Clamp, slew limit, FAULT CHECK and scale the outputs (``volts = scale * u + offset``)."""
    code, idx = 0, -1
    for i in range(cmd.size):
        u = cmd[i]
        if not math.isfinite(u):
            u = safe[i]
        if u < lo[i]:
            u = lo[i]
            clamped[i] += 1
        elif u > hi[i]:
            u = hi[i]
            clamped[i] += 1
        d = u - last[i]
        if abs(d) > step_max[i]:
            slewed[i] += 1
            u = last[i] + (step_max[i] if d > 0 else -step_max[i])
        last[i] = u
        lim[i] = u
        if fc_enabled:
            if abs(u) > fc_threshold:
                fc_count[i] += 1
                if fc_count[i] >= fc_limit and code == 0:
                    code, idx = 4, i
            else:
                fc_count[i] = 0
        volts[i] = out_scale[i] * u + out_off[i]
    return code, idx


@numba.njit(cache=True, nogil=True)
def quantize_into(volts, lo, inv_step, nmax, codes):
    """Converter codes of ``volts``: ``round((v - lo) / step)`` clipped to ``[0, nmax]``."""
    for i in range(volts.size):
        c = math.floor((volts[i] - lo[i]) * inv_step[i] + 0.5)
        if not c >= 0.0:  # also NaN
            c = 0.0
        elif c > nmax:
            c = nmax
        codes[i] = c


@numba.njit(cache=True, nogil=True)
def dequantize_into(codes, lo, step, volts):
    """Volts of converter codes: ``lo + code * step`` (inverse of :func:`quantize_into`)."""
    for i in range(codes.size):
        volts[i] = lo[i] + codes[i] * step[i]


def warm_up() -> None:
    """Compile (or load from the cache) every kernel before the first period."""
    f = np.zeros(1)
    i = np.zeros(1, dtype=np.int64)
    e = np.zeros(0, dtype=np.intp)
    read_kernel(f, f + 1, f, f - 1, f + 1, f.copy(), i.copy(), f + 9, e, e, f.copy(),
                np.zeros(1, dtype=np.intp), f.copy())
    write_kernel(f, f - 1, f + 1, f + 1, f, f.copy(), i.copy(), i.copy(), True, 0.5, i.copy(),
                 10, f + 1, f, f.copy(), f.copy())
    quantize_into(f, f - 1, f + 1, 4095.0, f.copy())
    dequantize_into(f, f, f, f.copy())
