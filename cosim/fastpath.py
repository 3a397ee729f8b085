"""Compiled glue of the master's FMU fast path: one call per period besides the controller.

For an :class:`cosim.fmu_plant.FmuPlant` (not real-time, no diagnostics) the master replaces the
Python calls ``write`` / record / ``advance`` / ``read`` / gather by :func:`post_fmi2` (or
:func:`post_fmi3`): a numba function that calls the FMU's C functions (``fmi2SetReal``,
``fmi2DoStep``, ``fmi2GetReal``) through their addresses, copies the sample into the recorder's
chunk and prepares the controller's measurement matrix for the next period. The function
addresses are arguments (not compile-time constants), so the compiled code is cached on disk
and reused by every run and every FMU.

Frame layout (float64 vector owned by the master)::

    [time | plant outputs | constants | commands | actuator commands | diagnostics |
     controller signals | measurement matrix (naxes x 5)]

Scale table ``fs`` (float64): gains then offsets, each ``naxes * 5`` measurement slots (the
command's unused), ``naxes`` gyros and ``naxes`` actuator inputs.

Integer layout ``ix`` (int64)::

    ix[0] naxes, ix[1] number of recorded columns, ix[2] first command slot, ix[3] first
    actuator slot, ix[4] first measurement slot, ix[5] first output slot, then
    measurement sources (naxes*5), gyro slots (naxes), signal slots (naxes), signal counts
    (naxes), recorded columns.

Context ``ctx`` (int64): function addresses, instance, value-reference arrays, counts and the
frame's address; ``ctx[CTX_WARN]`` counts Warning statuses.

Return value of the post functions: 0, or ``call * 8 + status`` for the first call that returned
worse than Warning (call 1 = set inputs, 2 = doStep, 3 = get outputs), or 32 when an FMI 3
``fmi3DoStep`` set ``terminateSimulation``.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = ["gather", "actuate", "store_sample", "post_fmi2", "post_fmi3", "new_context",
           "warm_up", "outputs_finite", "call_getset2", "call_getset3", "call_step2",
           "call_step3", "CALL_NAMES", "CTX_WARN", "CTX_SIZE", "NONFINITE"]

(CTX_GET, CTX_SET, CTX_STEP, CTX_COMP, CTX_VR_OUT, CTX_N_OUT, CTX_VR_IN, CTX_N_IN,
 CTX_FRAME, CTX_WARN, CTX_FLAGS, CTX_FLAGBYTES, CTX_LASTTIME) = range(13)
#: ctx[CTX_FLAGBYTES] holds fmi3DoStep's three bool outputs, ctx[CTX_LASTTIME] its double;
#: ctx[CTX_FLAGS] is the address of ctx[CTX_FLAGBYTES]
CTX_SIZE = 13
CALL_NAMES = {1: "set inputs", 2: "doStep", 3: "get outputs"}
#: return code of the post functions when an output just read is NaN or infinite
NONFINITE = 40


@intrinsic
def call_getset2(typingctx, fp, comp, vr, n, vals):
    """fmi2Status f(fmi2Component, const vr*, size_t, double*) through an address."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        f_, c_, v_, n_, x_ = args
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [i8p, i8p, ir.IntType(64), i8p])
        f = builder.inttoptr(f_, fnty.as_pointer())
        return builder.call(f, [builder.inttoptr(c_, i8p), builder.inttoptr(v_, i8p), n_,
                                builder.inttoptr(x_, i8p)])

    return sig, codegen


@intrinsic
def call_getset3(typingctx, fp, comp, vr, n, vals):
    """fmi3Status f(fmi3Instance, const vr*, size_t, double*, size_t) through an address."""
    sig = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        f_, c_, v_, n_, x_ = args
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [i8p, i8p, ir.IntType(64), i8p, ir.IntType(64)])
        f = builder.inttoptr(f_, fnty.as_pointer())
        return builder.call(f, [builder.inttoptr(c_, i8p), builder.inttoptr(v_, i8p), n_,
                                builder.inttoptr(x_, i8p), n_])

    return sig, codegen


@intrinsic
def call_step2(typingctx, fp, comp, t, h):
    """fmi2Status fmi2DoStep(fmi2Component, double t, double h, fmi2Boolean noSetPrior=1)."""
    sig = types.int32(types.int64, types.int64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        f_, c_, t_, h_ = args
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [i8p, ir.DoubleType(), ir.DoubleType(),
                                                ir.IntType(32)])
        f = builder.inttoptr(f_, fnty.as_pointer())
        return builder.call(f, [builder.inttoptr(c_, i8p), t_, h_, ir.Constant(ir.IntType(32),
                                                                                1)])

    return sig, codegen


@intrinsic
def call_step3(typingctx, fp, comp, t, h, flags):
    """fmi3DoStep(instance, t, h, noSetPrior=true, &event, &terminate, &early, &lastTime).

    ``flags`` is the address of 3 bytes (event, terminate, early) followed, 8-aligned, by the
    last successful time (double) at ``flags + 8``.
    """
    sig = types.int32(types.int64, types.int64, types.float64, types.float64, types.int64)

    def codegen(context, builder, signature, args):
        f_, c_, t_, h_, fl_ = args
        i8 = ir.IntType(8)
        i8p = i8.as_pointer()
        fnty = ir.FunctionType(ir.IntType(32), [i8p, ir.DoubleType(), ir.DoubleType(), i8, i8p,
                                                i8p, i8p, i8p])
        f = builder.inttoptr(f_, fnty.as_pointer())
        base = builder.inttoptr(fl_, i8p)
        ev = base
        term = builder.gep(base, [ir.Constant(ir.IntType(64), 1)])
        early = builder.gep(base, [ir.Constant(ir.IntType(64), 2)])
        last = builder.gep(base, [ir.Constant(ir.IntType(64), 8)])
        return builder.call(f, [builder.inttoptr(c_, i8p), t_, h_, ir.Constant(i8, 1), ev, term,
                                early, last])

    return sig, codegen


@njit(cache=True)
def gather(frame, ts, ix, fs, k):
    """Commands of period k into the frame and the measurement matrix from the frame.

    A measurement with a gain or offset other than 1 / 0 is ``gain * value + offset``; the
    others are copied, so an unscaled signal keeps its exact bits (also the sign of a zero).
    """
    naxes = ix[0]
    cmd0 = ix[2]
    meas0 = ix[4]
    nm = naxes * 5
    for a in range(naxes):
        frame[cmd0 + a] = ts[k, a]
    for j in range(nm):
        v = frame[ix[6 + j]]
        g = fs[j]
        o = fs[fs.shape[0] // 2 + j]
        if g != 1.0 or o != 0.0:
            v = g * v + o
        frame[meas0 + j] = v


@njit(cache=True)
def actuate(frame, ix, fs, u):
    """The controller's commands ``u`` into the plant's input slots (the mapping's gain and
    offset applied where they are not 1 / 0)."""
    naxes = ix[0]
    u0 = ix[3]
    half = fs.shape[0] // 2
    j0 = naxes * 6  # after the measurement and gyro scales
    for a in range(naxes):
        g = fs[j0 + a]
        o = fs[half + j0 + a]
        v = u[a]
        if g != 1.0 or o != 0.0:
            v = g * v + o
        frame[u0 + a] = v


@njit(cache=True)
def store_sample(frame, ts, ix, fs, u, buf, sig, k, row, t, record):
    """Actuator commands into the frame, the full-rate gyro of period k, and (when
    ``record``) the time, the controller signals and the recorded columns into ``buf[row]``."""
    naxes = ix[0]
    nrc = ix[1]
    g0 = 6 + naxes * 5
    s0 = g0 + naxes
    c0 = s0 + naxes
    r0 = c0 + naxes
    half = fs.shape[0] // 2
    actuate(frame, ix, fs, u)
    for a in range(naxes):
        v = frame[ix[g0 + a]]
        g = fs[naxes * 5 + a]
        o = fs[half + naxes * 5 + a]
        if g != 1.0 or o != 0.0:
            v = g * v + o
        ts[k, naxes + a] = v
    if record:
        frame[0] = t
        for a in range(naxes):
            dst = ix[s0 + a]
            for i in range(ix[c0 + a]):
                frame[dst + i] = sig[a, i]
        for j in range(nrc):
            buf[row, j] = frame[ix[r0 + j]]


@njit(cache=True)
def outputs_finite(frame, first, n):
    """False when a plant output just read is NaN or infinite (checked every period, so the
    run stops in the period the value appears, before it is recorded)."""
    for i in range(first, first + n):
        v = frame[i]
        if v - v != 0.0:
            return False
    return True


@njit(cache=True)
def post_fmi2(ctx, frame, ts, ix, fs, u, buf, sig, k, row, t, h, record):
    """Write u, record period k, doStep, read the outputs and gather period k+1 (FMI 2)."""
    store_sample(frame, ts, ix, fs, u, buf, sig, k, row, t, record)
    fr = ctx[CTX_FRAME]
    st = call_getset2(ctx[CTX_SET], ctx[CTX_COMP], ctx[CTX_VR_IN], ctx[CTX_N_IN],
                       fr + 8 * ix[3])
    if st > 1:
        return 8 + st
    if st == 1:
        ctx[CTX_WARN] += 1
    st = call_step2(ctx[CTX_STEP], ctx[CTX_COMP], t, h)
    if st > 1:
        return 16 + st
    if st == 1:
        ctx[CTX_WARN] += 1
    st = call_getset2(ctx[CTX_GET], ctx[CTX_COMP], ctx[CTX_VR_OUT], ctx[CTX_N_OUT],
                       fr + 8 * ix[5])
    if st > 1:
        return 24 + st
    if st == 1:
        ctx[CTX_WARN] += 1
    if not outputs_finite(frame, ix[5], ctx[CTX_N_OUT]):
        return NONFINITE
    if k + 1 < ts.shape[0]:
        gather(frame, ts, ix, fs, k + 1)
    return 0


@njit(cache=True)
def post_fmi3(ctx, frame, ts, ix, fs, u, buf, sig, k, row, t, h, record):
    """As :func:`post_fmi2` for FMI 3.0 (``fmi3SetFloat64`` / ``fmi3DoStep`` / ...)."""
    store_sample(frame, ts, ix, fs, u, buf, sig, k, row, t, record)
    fr = ctx[CTX_FRAME]
    st = call_getset3(ctx[CTX_SET], ctx[CTX_COMP], ctx[CTX_VR_IN], ctx[CTX_N_IN],
                       fr + 8 * ix[3])
    if st > 1:
        return 8 + st
    if st == 1:
        ctx[CTX_WARN] += 1
    ctx[CTX_FLAGBYTES] = 0
    st = call_step3(ctx[CTX_STEP], ctx[CTX_COMP], t, h, ctx[CTX_FLAGS])
    if st > 1:
        return 16 + st
    if st == 1:
        ctx[CTX_WARN] += 1
    if (ctx[CTX_FLAGBYTES] >> 8) & 0xFF:
        return 32
    st = call_getset3(ctx[CTX_GET], ctx[CTX_COMP], ctx[CTX_VR_OUT], ctx[CTX_N_OUT],
                       fr + 8 * ix[5])
    if st > 1:
        return 24 + st
    if st == 1:
        ctx[CTX_WARN] += 1
    if not outputs_finite(frame, ix[5], ctx[CTX_N_OUT]):
        return NONFINITE
    if k + 1 < ts.shape[0]:
        gather(frame, ts, ix, fs, k + 1)
    return 0


def new_context() -> np.ndarray:
    ctx = np.zeros(CTX_SIZE, dtype=np.int64)
    ctx[CTX_FLAGS] = ctx.ctypes.data + 8 * CTX_FLAGBYTES
    return ctx


def warm_up(fmi_versions: tuple[int, ...] = (2, 3)) -> None:
    """Load (or compile) every kernel before a run, so the first period does not stall.

    A real-time plant must not wait half a second in its first period while numba loads the
    cached machine code; :class:`cosim.master.Master` calls this before ``plant.activate``.
    """
    from numba import boolean, float64, int64

    arr1, arr2 = float64[::1], float64[:, ::1]
    iarr = int64[::1]
    frame = np.zeros(8)
    ts = np.zeros((2, 2))
    ix = np.zeros(16, dtype=np.int64)  # naxes = 0: nothing is touched
    fs = np.zeros(2)
    gather(frame, ts, ix, fs, 0)
    actuate(frame, ix, fs, np.zeros(1))
    store_sample(frame, ts, ix, fs, np.zeros(1), np.zeros((1, 1)), np.zeros((1, 1)), 0, 0, 0.0,
                 False)
    sig = (iarr, arr1, arr2, iarr, arr1, arr1, arr2, arr2, int64, int64, float64, float64,
           boolean)
    if 2 in fmi_versions:
        post_fmi2.compile(sig)
    if 3 in fmi_versions:
        post_fmi3.compile(sig)
