"""Compiled per-period path of a system of co-simulation FMUs (:mod:`cosim.system.plant`).

One int64 *context* array holds everything a period needs, so a single numba call steps the
whole system: a header, one row per instance in stepping order (FMI version, the instance, the
addresses of its set / doStep / get functions and value-reference arrays, where its inputs and
outputs live), the links (source and destination slot, then ``a``, ``b`` as float64 bits), the
float64 *values* (system inputs, then per instance its outputs and inputs) and the positions of
the configured outputs. The FMU's get and set read and write the values region directly.

Per instance, in stepping order: ``inputs = a * source + b`` for its links (an unscaled link
copies the bits), one set of its inputs, one ``doStep``, one get of its outputs.

:func:`step_all` is the plant's ``advance`` on this path; :func:`post_system` has the signature
of :func:`cosim.fastpath.post_fmi2` (record, system inputs from the frame, :func:`step_all`,
outputs into the frame, gather of the next period), so the master's
:class:`cosim.steppers.FastStepper` runs it. Return codes: 0, or
``(row + 1) * 256 + call * 8 + status`` for the
first call worse than Warning (call 1 set, 2 doStep, 3 get), or ``(row + 1) * 256 + 32`` for an
FMI 3.0 termination request.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from cosim import fastpath
from cosim.fastpath import FMU_FIELDS, scaled, step_fmu

__all__ = ["NCOL", "apply_links", "new_context", "post_system",
           "read_outputs", "step_all", "values_of", "warm_up", "ROW_FIELDS"]

# header
(H_NINST, H_NLINK, H_NVALS, H_NSYSIN, H_NOUT, H_ROWS, H_LINKS, H_COEF, H_VALS, H_OUTIDX,
 H_VALSADDR, H_FLAGBYTES, H_LASTTIME, H_FLAGS) = range(14)
HEADER = 16
#: columns of an instance row: the FMU's fields as :func:`cosim.fastpath.step_fmu` reads them,
#: then the system's
ROW_FIELDS = FMU_FIELDS + ("version", "in_off", "out_off", "link_lo", "link_hi", "index")
R_VER, R_INOFF, R_OUTOFF, R_LO, R_HI, R_INDEX = range(len(FMU_FIELDS), len(ROW_FIELDS))
NCOL = len(ROW_FIELDS)


def new_context(n_inst: int, n_links: int, n_vals: int, n_sysin: int, n_out: int
                ) -> np.ndarray:
    """A zeroed context with its header filled in (rows, links and values still empty)."""
    rows = HEADER
    links = rows + n_inst * NCOL
    coef = links + 2 * n_links
    vals = coef + 2 * n_links
    outidx = vals + n_vals
    ctx = np.zeros(outidx + n_out, dtype=np.int64)
    ctx[:H_FLAGBYTES] = (n_inst, n_links, n_vals, n_sysin, n_out, rows, links, coef, vals,
                         outidx, ctx.ctypes.data + 8 * vals)
    ctx[H_FLAGS] = ctx.ctypes.data + 8 * H_FLAGBYTES
    return ctx


def values_of(ctx: np.ndarray) -> np.ndarray:
    """The float64 values region of ``ctx`` (a view: writes go to the context)."""
    return ctx[ctx[H_VALS]:ctx[H_VALS] + ctx[H_NVALS]].view(np.float64)


@njit(cache=True)
def apply_links(ctx, r):
    """Row ``r``'s inputs from their sources: ``a * value + b`` (unscaled: the same bits)."""
    vals = ctx[ctx[H_VALS]:ctx[H_VALS] + ctx[H_NVALS]].view(np.float64)
    nl = ctx[H_NLINK]
    coef = ctx[ctx[H_COEF]:ctx[H_COEF] + 2 * nl].view(np.float64)
    li = ctx[H_LINKS]
    base = ctx[H_ROWS] + r * NCOL
    for j in range(ctx[base + R_LO], ctx[base + R_HI]):
        vals[ctx[li + 2 * j + 1]] = scaled(vals[ctx[li + 2 * j]], coef[2 * j], coef[2 * j + 1])


@njit(cache=True)
def read_outputs(ctx, out):
    """The configured outputs (their value slots) into ``out``; the position of the first
    NaN or infinity among them, or -1."""
    vals = ctx[ctx[H_VALS]:ctx[H_VALS] + ctx[H_NVALS]].view(np.float64)
    oi = ctx[H_OUTIDX]
    bad = -1
    for j in range(ctx[H_NOUT]):
        v = vals[ctx[oi + j]]
        out[j] = v
        if bad < 0 and v - v != 0.0:
            bad = j
    return bad


@njit(cache=True)
def step_all(ctx, t, h):
    """One period of every instance in stepping order (links, set, doStep, get)."""
    va = ctx[H_VALSADDR]
    for r in range(ctx[H_NINST]):
        apply_links(ctx, r)
        base = ctx[H_ROWS] + r * NCOL
        code = step_fmu(ctx, base, ctx[base + R_VER] == 3, va + 8 * ctx[base + R_INOFF],
                        va + 8 * ctx[base + R_OUTOFF], t, h, H_FLAGBYTES, ctx[H_FLAGS])
        if code:
            return (r + 1) * 256 + code
    return 0


@njit(cache=True)
def post_system(ctx, frame, ts, ix, fs, u, buf, sig, k, row, t, h, record):
    """As :func:`cosim.fastpath.post_fmi2` for a system: record period ``k``, system inputs
    from the frame, :func:`step_all`, the outputs into the frame, gather period ``k + 1``."""
    fastpath.store_sample(frame, ts, ix, fs, u, buf, sig, k, row, t, record)
    vals = ctx[ctx[H_VALS]:ctx[H_VALS] + ctx[H_NVALS]].view(np.float64)
    u0 = ix[3]
    for j in range(ctx[H_NSYSIN]):
        vals[j] = frame[u0 + j]
    code = step_all(ctx, t, h)
    if code:
        return code
    o0 = ix[5]
    oi = ctx[H_OUTIDX]
    for j in range(ctx[H_NOUT]):
        frame[o0 + j] = vals[ctx[oi + j]]
    if k + 1 < ts.shape[0]:
        fastpath.gather(frame, ts, ix, fs, k + 1)
    return 0


def warm_up() -> None:
    """Load (or compile) the kernels, so that the first period does not wait for them."""
    from numba import boolean, float64, int64

    ctx = new_context(0, 0, 1, 0, 0)  # no instances: nothing is called
    read_outputs(ctx, np.zeros(0))
    step_all(ctx, 0.0, 1e-3)
    arr1, arr2, iarr = float64[::1], float64[:, ::1], int64[::1]
    post_system.compile((iarr, arr1, arr2, iarr, arr1, arr1, arr2, arr2, int64, int64, float64,
                         float64, boolean))
    apply_links.compile((iarr, int64))
