"""One control period of every axis: the blocks of Figure 3.1 in order, one compiled call.

:func:`step_all` is what :class:`controller.MultiAxisController` calls; :func:`axis_step`
advances one axis. Order of one axis step ``k``:

1. measurement guard (non-finite inputs replaced by the last finite value, flagged);
2. error ``e(k) = command - feedback``; tuner: forgetting sum (eq. 3.25), update with ``e(k)``
   as the ``e(k+1)`` of the activations stored at ``k-1`` (eq. 3.16, eq. 3.23), then the
   forward pass that gives ``Kp, Ki, Kd`` for step ``k`` (:mod:`controller.tuner`);
3. unbalance (eq. 3.2), feed-forward (its gain fixed or from the identified model), friction
   network forward pass (:mod:`controller.friction`), disturbance observer
   (:mod:`controller.disturbance`, off by default);
4. PID increment (eq. 3.1), clamped so that the total command stays in the actuator range,
   through the section on its output when one is set (:mod:`controller.low_level`); the
   observer's histories;
5. with ``friction_estimator = "rls"`` the friction curve's fit on the identifier's prediction
   of this step (:func:`controller.friction_curve.friction_rls_update`); identifier: one-step
   prediction, error, forgetting sum, LMS (eq. 3.31) above the activation speed; readiness;
   emulator (identified model + PID copy) (:mod:`controller.identifier`);
6. friction network update (not with the "rls" curve) with ``e~(k) = u(k) - u~(k)`` on the
   activations of ``k-1``
   (eq. 3.48) below the activation speed; with ``friction_guard``, the guard's gain on the
   compensation of the next step;

then the step's signals (``G_*`` of :mod:`controller.layout`, then the ARX weights).
"""

from __future__ import annotations

import math

from numba import njit

from .disturbance import dob_command, dob_record, ff_gain
from .friction import friction_forward, friction_guard, friction_update
from .friction_curve import friction_rls_update
from .identifier import emulator_step, identifier_step
from .layout import (
    BLOCK_JIT,
    F_FRW,
    F_IW,
    F_SC,
    FRICTION_BASIS,
    G_EERR,
    G_ERR,
    G_EU,
    G_EY,
    G_FEST,
    G_FFGAIN,
    G_FGGAIN,
    G_FLAGS,
    G_FTRAIN,
    G_GSCALE,
    G_IERR,
    G_IREADY,
    G_ISUM,
    G_ITRAIN,
    G_IY,
    G_KD,
    G_KI,
    G_KP,
    G_TSUM,
    G_TTRAIN,
    G_U,
    G_UDOB,
    G_UFF,
    G_UFRIC,
    G_UPID,
    G_UUNB,
    N_FIXED_SIGNALS,
    P_D_ON,
    P_E_ON,
    P_F_EST,
    P_F_GUARD,
    P_FF_ON,
    P_I_ON,
    P_I_R,
    S_E1,
    S_E2,
    S_ERUN,
    S_EU,
    S_FLAGS,
    S_IREADY,
    S_ISUM,
    S_KD,
    S_KI,
    S_KP,
    S_STEP,
    S_TSUM,
    S_U,
    field,
)
from .low_level import (
    applied_gains,
    feedforward_command,
    guard_measurements,
    pid_command,
    unbalance_command,
)
from .tuner import tuner_step

__all__ = ["axis_step", "step_all"]


@njit(**BLOCK_JIT)
def axis_step(buf, off, p, meas, gscale, sig):
    """Advance one axis by one sample; returns the actuator command (see the module docstring).

    Parameters
    ----------
    buf : ndarray of float64
        The state buffer of all axes (updated in place).
    off : ndarray of int64
        This axis' offset row (:func:`controller.layout.field_offsets`).
    p : ndarray of float64
        This axis' parameter row (:func:`controller.layout.param_row`).
    meas : ndarray of float64, shape (5,)
        The measurements, :data:`controller.INPUT_NAMES`.
    gscale : float
        The gain supervisor's factor on the gains (a non-finite one counts as 1).
    sig : ndarray of float64
        This axis' signal row (written).
    """
    sc = field(buf, off, F_SC)
    flags = int(sc[S_FLAGS])
    k = sc[S_STEP]

    # 1. measurement guard
    cmd, fb, rel, acc, hull, flags = guard_measurements(buf, off, meas, flags)
    if not math.isfinite(gscale):
        gscale = 1.0
    e = cmd - fb
    e1 = sc[S_E1]
    e2 = sc[S_E2]

    # 2. neural PID tuner
    tuner_training, flags = tuner_step(buf, off, p, sc, e, e1, e2, flags)
    kpa, kia, kda = applied_gains(p, sc, gscale)

    # 3. unbalance, feed-forward, friction forward pass, disturbance observer
    u_unb = unbalance_command(p, acc)
    kff = ff_gain(buf, off, p, sc)
    u_ff = feedforward_command(p, hull, kff)
    u_fric, f_est = friction_forward(buf, off, p, sc, rel)
    u_dob = 0.0
    u_ffd = u_ff
    if p[P_D_ON] > 0.5:
        u_dob, flags = dob_command(buf, off, p, sc, fb, k, flags)
        u_ffd = u_ff + u_dob

    # 4. PID, clamped: no windup
    u_pid, u, u_fric, flags = pid_command(buf, off, p, sc, kpa, kia, kda, e, e1, e2, u_unb,
                                          u_ffd, u_fric, flags)
    if p[P_D_ON] > 0.5:
        dob_record(buf, off, p, fb, u - u_unb)

    # 5. identifier and emulator
    ident_y = 0.0
    ident_err = 0.0
    ident_training = 0.0
    emu_y = 0.0
    emu_err = 0.0
    friction_training = 0.0
    if p[P_I_ON] > 0.5:
        if p[P_F_EST] > 0.5:  # before the identifier's step: on its prediction of this step
            friction_training, flags = friction_rls_update(buf, off, p, sc, fb, rel, flags)
        ident_y, ident_err, ident_training, flags = identifier_step(
            buf, off, p, sc, fb, rel, u, u_unb, k, flags)
        if p[P_E_ON] > 0.5 and sc[S_IREADY] > 0.5:
            emu_y, emu_err, flags = emulator_step(buf, off, p, sc, cmd, e, e1, u_pid, kpa, kia,
                                                  kda, flags)
        else:
            sc[S_ERUN] = 0.0

    # 6. friction network update
    # the guard's correction de is 0 when it is off; e~ stays the emulator's error exactly then
    friction_gain, de = friction_guard(buf, off, p, sc, e, kpa, kia, kda)
    e_train = emu_err + de if p[P_F_GUARD] > 0.5 else emu_err
    if p[P_F_EST] < 0.5:
        friction_training, flags = friction_update(buf, off, p, sc, rel, e_train, flags)

    sc[S_FLAGS] = flags
    sc[S_U] = u
    sc[S_STEP] = k + 1.0

    # signals
    sig[G_U] = u
    sig[G_UPID] = u_pid
    sig[G_UUNB] = u_unb
    sig[G_UFRIC] = u_fric
    sig[G_UFF] = u_ff
    sig[G_ERR] = e
    sig[G_KP] = sc[S_KP]
    sig[G_KI] = sc[S_KI]
    sig[G_KD] = sc[S_KD]
    sig[G_GSCALE] = gscale
    sig[G_TSUM] = sc[S_TSUM]
    sig[G_TTRAIN] = tuner_training
    sig[G_IY] = ident_y
    sig[G_IERR] = ident_err
    sig[G_ISUM] = sc[S_ISUM]
    sig[G_ITRAIN] = ident_training
    sig[G_IREADY] = sc[S_IREADY]
    sig[G_EY] = emu_y
    sig[G_EU] = sc[S_EU] if sc[S_ERUN] > 0.5 else 0.0
    sig[G_EERR] = emu_err
    sig[G_FEST] = f_est
    sig[G_FTRAIN] = friction_training
    sig[G_FLAGS] = flags
    sig[G_UDOB] = u_dob
    sig[G_FFGAIN] = kff if p[P_FF_ON] > 0.5 else 0.0
    sig[G_FGGAIN] = friction_gain
    iw = field(buf, off, F_IW)
    nw = 2 * int(p[P_I_R]) + 1
    for i in range(nw):
        sig[N_FIXED_SIGNALS + i] = iw[i]
    if p[P_F_EST] > 0.5:
        fw = field(buf, off, F_FRW)
        for j in range(FRICTION_BASIS):
            sig[N_FIXED_SIGNALS + nw + j] = fw[j]
    return u


@njit(cache=True)
def step_all(buf, offsets, params, meas, gain_scale, u_out, signals):
    """Step every axis once: ``u_out[a]`` = command of axis ``a``, ``signals[a]`` its signals."""
    for a in range(params.shape[0]):
        u_out[a] = axis_step(buf, offsets[a], params[a], meas[a], gain_scale[a], signals[a])
