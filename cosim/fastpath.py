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

Context ``ctx`` (int64): the FMU's fields (:data:`FMU_FIELDS`: instance, function addresses,
value-reference arrays, counts; ``ctx[F_WARN]`` counts Warning statuses), the frame's address.

Return value of the post functions: 0, or ``call * 8 + status`` for the first call that returned
worse than Warning (call 1 = set inputs, 2 = doStep, 3 = get outputs), or 32 when an FMI 3
``fmi3DoStep`` set ``terminateSimulation``.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = ["gather", "actuate", "store_sample", "post_fmu", "post_fmi2", "post_fmi3",
           "new_context", "warm_up", "outputs_finite", "scaled", "call_getset", "call_getset2",
           "call_getset3", "call_step2", "call_step3", "checked", "step_fmu", "FMU_FIELDS",
           "F_WARN", "CALL_NAMES", "failure", "CTX_SIZE", "NONFINITE"]

#: the fields of one FMU as :func:`step_fmu` reads them from an int64 array, at ``F_*`` past a
#: base index (the plant's context holds them at 0, a system's context one row per instance)
FMU_FIELDS = ("comp", "set", "step", "get", "vr_in", "n_in", "vr_out", "n_out", "warnings")
F_COMP, F_SET, F_STEP, F_GET, F_VRIN, F_NIN, F_VROUT, F_NOUT, F_WARN = range(len(FMU_FIELDS))
#: after the FMU's fields, the plant's context holds the frame's address, then
#: ctx[CTX_FLAGBYTES] fmi3DoStep's three bool outputs, ctx[CTX_LASTTIME] its double;
#: ctx[CTX_FLAGS] is the address of ctx[CTX_FLAGBYTES]
CTX_FRAME, CTX_FLAGS, CTX_FLAGBYTES, CTX_LASTTIME = range(len(FMU_FIELDS), len(FMU_FIELDS) + 4)
CTX_SIZE = CTX_LASTTIME + 1
CALL_NAMES = {1: "set inputs", 2: "doStep", 3: "get outputs"}
#: return code of the post functions when an output just read is NaN or infinite
NONFINITE = 40


def _getset_codegen(fmi3: bool):
    """Code of ``status f(instance, const vr*, size_t nvr, double* values)`` called through an
    address; FMI 3.0's get and set take the values' count too (``nvr`` again, all scalars)."""

    def codegen(context, builder, signature, args):
        f_, c_, v_, n_, x_ = args
        i8p = ir.IntType(8).as_pointer()
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(ir.IntType(32), [i8p, i8p, i64, i8p] + [i64] * fmi3)
        f = builder.inttoptr(f_, fnty.as_pointer())
        return builder.call(f, [builder.inttoptr(c_, i8p), builder.inttoptr(v_, i8p), n_,
                                builder.inttoptr(x_, i8p)] + [n_] * fmi3)

    return codegen


#: (function address, instance, value references, count, values) -> status
_GETSET_SIG = types.int32(types.int64, types.int64, types.int64, types.int64, types.int64)


@intrinsic
def call_getset2(typingctx, fp, comp, vr, n, vals):
    """fmi2Status f(fmi2Component, const vr*, size_t, double*) through an address."""
    return _GETSET_SIG, _getset_codegen(fmi3=False)


@intrinsic
def call_getset3(typingctx, fp, comp, vr, n, vals):
    """fmi3Status f(fmi3Instance, const vr*, size_t, double*, size_t) through an address."""
    return _GETSET_SIG, _getset_codegen(fmi3=True)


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
def scaled(v, g, o):
    """``g * v + o``, or ``v`` itself when ``g``, ``o`` are 1, 0: an unscaled signal keeps its
    exact bits (also the sign of a zero)."""
    if g != 1.0 or o != 0.0:
        return g * v + o
    return v


@njit(cache=True)
def gather(frame, ts, ix, fs, k):
    """Commands of period k into the frame and the measurement matrix from the frame (each
    measurement :func:`scaled` by its gain and offset)."""
    naxes = ix[0]
    cmd0 = ix[2]
    meas0 = ix[4]
    half = fs.shape[0] // 2
    for a in range(naxes):
        frame[cmd0 + a] = ts[k, a]
    for j in range(naxes * 5):
        frame[meas0 + j] = scaled(frame[ix[6 + j]], fs[j], fs[half + j])


@njit(cache=True)
def actuate(frame, ix, fs, u):
    """The controller's commands ``u`` into the plant's input slots (:func:`scaled` by the
    mapping's gain and offset)."""
    naxes = ix[0]
    u0 = ix[3]
    half = fs.shape[0] // 2
    j0 = naxes * 6  # after the measurement and gyro scales
    for a in range(naxes):
        frame[u0 + a] = scaled(u[a], fs[j0 + a], fs[half + j0 + a])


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
    j0 = naxes * 5  # after the measurement scales
    half = fs.shape[0] // 2
    actuate(frame, ix, fs, u)
    for a in range(naxes):
        ts[k, naxes + a] = scaled(frame[ix[g0 + a]], fs[j0 + a], fs[half + j0 + a])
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
def call_getset(v3, fp, comp, vr, n, vals):
    """:func:`call_getset3` for an FMI 3.0 FMU (``v3``), else :func:`call_getset2`."""
    if v3:
        return call_getset3(fp, comp, vr, n, vals)
    return call_getset2(fp, comp, vr, n, vals)


@njit(cache=True)
def checked(ctx, r, call, st):
    """0 when the FMI status ``st`` of ``call`` (1 set, 2 doStep, 3 get) is OK or Warning (a
    Warning counted in ``ctx[r + F_WARN]``), else the return code ``call * 8 + st``."""
    if st == 1:
        ctx[r + F_WARN] += 1
    if st > 1:
        return call * 8 + st
    return 0


@njit(cache=True)
def step_fmu(ctx, r, v3, x_in, x_out, t, h, fb, flags):
    """One period of the FMU whose :data:`FMU_FIELDS` start at ``ctx[r]``: its inputs set from
    the address ``x_in``, doStep, its outputs got to the address ``x_out`` (a set or get of no
    values is not called).

    Returns 0, the :func:`checked` code of the first call worse than Warning, or 32 when an
    FMI 3.0 step requests termination; ``fmi3DoStep`` writes its outputs to ``ctx[fb]`` and
    on, at the address ``flags``.
    """
    comp = ctx[r + F_COMP]
    n = ctx[r + F_NIN]
    if n > 0:
        code = checked(ctx, r, 1, call_getset(v3, ctx[r + F_SET], comp, ctx[r + F_VRIN], n,
                                              x_in))
        if code:
            return code
    if v3:
        ctx[fb] = 0
        st = call_step3(ctx[r + F_STEP], comp, t, h, flags)
    else:
        st = call_step2(ctx[r + F_STEP], comp, t, h)
    code = checked(ctx, r, 2, st)
    if code:
        return code
    if v3 and (ctx[fb] >> 8) & 0xFF:
        return 32
    n = ctx[r + F_NOUT]
    if n > 0:
        return checked(ctx, r, 3, call_getset(v3, ctx[r + F_GET], comp, ctx[r + F_VROUT], n,
                                              x_out))
    return 0


@njit(cache=True)
def post_fmu(ctx, frame, ts, ix, fs, u, buf, sig, k, row, t, h, record, v3):
    """Write u, record period k, :func:`step_fmu`, check the outputs just read and gather
    period k+1."""
    store_sample(frame, ts, ix, fs, u, buf, sig, k, row, t, record)
    fr = ctx[CTX_FRAME]
    code = step_fmu(ctx, 0, v3, fr + 8 * ix[3], fr + 8 * ix[5], t, h, CTX_FLAGBYTES,
                    ctx[CTX_FLAGS])
    if code:
        return code
    if not outputs_finite(frame, ix[5], ctx[F_NOUT]):
        return NONFINITE
    if k + 1 < ts.shape[0]:
        gather(frame, ts, ix, fs, k + 1)
    return 0


@njit(cache=True)
def post_fmi2(ctx, frame, ts, ix, fs, u, buf, sig, k, row, t, h, record):
    """:func:`post_fmu` for FMI 2.0 (``fmi2SetReal`` / ``fmi2DoStep`` / ``fmi2GetReal``)."""
    return post_fmu(ctx, frame, ts, ix, fs, u, buf, sig, k, row, t, h, record, False)


@njit(cache=True)
def post_fmi3(ctx, frame, ts, ix, fs, u, buf, sig, k, row, t, h, record):
    """:func:`post_fmu` for FMI 3.0 (``fmi3SetFloat64`` / ``fmi3DoStep`` / ...)."""
    return post_fmu(ctx, frame, ts, ix, fs, u, buf, sig, k, row, t, h, record, True)


def failure(code: int, inst, t: float) -> str:
    """What a failure code of :func:`step_fmu` (``call * 8 + status``, or 32) says about FMU
    instance ``inst`` (:class:`cosim.fmi.FmuInstance`), with its last log lines; a failed
    status is kept on the instance (after Error only freeing is called)."""
    from cosim.fmi import FmuCallError

    lines = inst.log.tail()
    tail = ("; FMU log: " + " | ".join(lines)) if lines else ""
    if code == 32:
        return "the FMU requested termination (terminateSimulation)" + tail
    call, st = divmod(code, 8)
    if call == 2 and st == 2 and inst.terminated():
        return "the FMU terminated the simulation (fmi2Terminated)" + tail
    inst.failed_status = max(inst.failed_status, st)
    return str(FmuCallError(CALL_NAMES.get(call, "call"), st, lines, t))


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
