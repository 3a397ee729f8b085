"""The low-level stabilization controller (thesis section 3.1, Figure 3.3), compiled blocks.

Measurement guard, unbalance compensation, disturbance feed-forward and the incremental PID
with an optional section on its output (a notch or lead of the model-based design), plus the
delay-line, copy and clamp helpers the other blocks share. Each block reads the parameter row
``p`` (indices ``P_*`` of :mod:`controller.layout`), updates its fields of the axis' state
buffer in place (views by :func:`~controller.layout.field`) and returns what the later blocks
need, with the latched health flags passed through; :mod:`controller.step`
calls them in order.

Deviations from the thesis (details: docs/controller.md, readings 13 to 15):

- PID state clamped to the room the other contributions leave (conditional integration: no
  windup); gains applied as ``K * gain_scale * pid_gain_unit``.
- Health guards: non-finite measurements replaced by the last finite value; a non-finite PID
  state or command becomes 0.
- The PID's output may pass a second-order section (``pid_filter_*``, off by default) before it
  joins the other contributions; the PID's state and its clamp stay those of eq. 3.1.
- Feed-forward (thesis 2.2 describes it only qualitatively): ``u_ff = -ff_gain * hull_rate``
  (or with the gain from the identified model, :mod:`controller.disturbance`).
"""

from __future__ import annotations

import math

from numba import njit

from .layout import (
    BLOCK_JIT,
    F_MLAST,
    F_PF,
    FLAG_MEASUREMENT,
    FLAG_OUTPUT,
    P_F_GUARD,
    P_FF_ON,
    P_GUNIT,
    P_PF_A1,
    P_PF_A2,
    P_PF_B0,
    P_PF_B1,
    P_PF_B2,
    P_PF_ON,
    P_TMAX,
    P_UMAX,
    P_UMIN,
    P_UNB_L,
    P_UNB_M,
    P_UNB_ON,
    S_E1,
    S_E2,
    S_KD,
    S_KI,
    S_KP,
    S_UPID,
    field,
)

__all__ = [
    "applied_gains", "clip", "copy_into", "feedforward_command", "guard_measurements",
    "pid_command", "pid_filter", "pid_increment", "shift_in", "unbalance_command",
]


@njit(cache=True)
def clip(x, lo, hi):
    """Clamp ``x`` into ``[lo, hi]``."""
    return lo if x < lo else (hi if x > hi else x)


@njit(cache=True)
def shift_in(hist, n, value):
    """Push ``value`` into the first ``n`` slots of a delay line (``hist[0]`` = newest)."""
    for i in range(n - 1, 0, -1):
        hist[i] = hist[i - 1]
    hist[0] = value


@njit(cache=True)
def copy_into(dst, src):
    """``dst[:] = src`` element by element (a slice assignment needs numba's runtime, which the
    blocks run without)."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]


@njit(cache=True)
def pid_increment(kp, ki, kd, e, e1, e2):
    """Increment of the incremental PID, eq. 3.1 (also eq. 3.17, eq. 3.35): ``u(k) - u(k-1)``."""
    return kp * (e - e1) + ki * e + kd * (e - 2.0 * e1 + e2)


@njit(**BLOCK_JIT)
def guard_measurements(buf, off, meas, flags):
    """The step's inputs ``(cmd, fb, rel, acc, hull, flags)``: a non-finite measurement is
    replaced by the last finite one (kept in the ``m_last`` field) and flagged."""
    mlast = field(buf, off, F_MLAST)
    cmd = meas[0]
    fb = meas[1]
    rel = meas[2]
    acc = meas[3]
    hull = meas[4]
    if not (math.isfinite(cmd) and math.isfinite(fb) and math.isfinite(rel)
            and math.isfinite(acc) and math.isfinite(hull)):
        flags |= FLAG_MEASUREMENT
        cmd = cmd if math.isfinite(cmd) else mlast[0]
        fb = fb if math.isfinite(fb) else mlast[1]
        rel = rel if math.isfinite(rel) else mlast[2]
        acc = acc if math.isfinite(acc) else mlast[3]
        hull = hull if math.isfinite(hull) else mlast[4]
    mlast[0] = cmd
    mlast[1] = fb
    mlast[2] = rel
    mlast[3] = acc
    mlast[4] = hull
    return cmd, fb, rel, acc, hull, flags


@njit(**BLOCK_JIT)
def unbalance_command(p, acc):
    """Unbalance compensation ``T_u = a_m l m`` (eq. 3.2) in command units (0 when off).

    The plant's unbalance torque is ``-m l a``; this cancels it.
    """
    if p[P_UNB_ON] > 0.5:
        return acc * p[P_UNB_L] * p[P_UNB_M] / p[P_TMAX]
    return 0.0


@njit(**BLOCK_JIT)
def feedforward_command(p, hull, gain):
    """Disturbance feed-forward ``-gain * hull_rate`` (0 when off); ``gain`` is ``ff_gain`` or
    the model's (:func:`controller.disturbance.ff_gain`)."""
    if p[P_FF_ON] > 0.5:
        return -gain * hull
    return 0.0


@njit(**BLOCK_JIT)
def applied_gains(p, sc, gscale):
    """The gains the PID applies, ``K * gain_scale * pid_gain_unit`` (Kp, Ki, Kd); ``sc`` is
    the scalar field."""
    gunit = gscale * p[P_GUNIT]
    return sc[S_KP] * gunit, sc[S_KI] * gunit, sc[S_KD] * gunit


@njit(**BLOCK_JIT)
def pid_filter(buf, off, p, x, f):
    """The section ``(b0 + b1/z + b2/z^2) / (1 + a1/z + a2/z^2)`` on the PID output, one
    sample (transposed direct form II, its two states in field ``f``: the PID's own ``p_f``,
    or the ``e_pf`` / ``g_pf`` of the emulator's and the guard's copies of the PID)."""
    s = field(buf, off, f)
    y = p[P_PF_B0] * x + s[0]
    s[0] = p[P_PF_B1] * x - p[P_PF_A1] * y + s[1]
    s[1] = p[P_PF_B2] * x - p[P_PF_A2] * y
    return y


@njit(**BLOCK_JIT)
def pid_command(buf, off, p, sc, kpa, kia, kda, e, e1, e2, u_unb, u_ff, u_fric, flags):
    """The PID of eq. 3.1 and the total command; returns ``(u_pid, u, u_fric, flags)``.

    The PID state is clamped to ``[u_min - u_add, u_max - u_add]``, ``u_add`` the clipped sum
    of the other contributions, so that the total stays in range and nothing winds up; with
    ``pid_filter_enabled`` the section :func:`pid_filter` of the state is what the total adds
    (a non-finite section output restarts the section). With the friction guard the
    compensation is not in ``u_add``: it gets only the range the PID leaves (returned as
    applied), since an estimate that takes the PID's range away loses the loop its integral
    action (docs/controller.md, reading 17). A non-finite PID state or command becomes 0
    (flagged). Shifts the error history in the scalar field ``sc``.
    """
    umin = p[P_UMIN]
    umax = p[P_UMAX]
    headroom = p[P_F_GUARD] > 0.5
    u_add = clip(u_unb + u_ff + (0.0 if headroom else u_fric), umin, umax)
    u_pid = clip(sc[S_UPID] + pid_increment(kpa, kia, kda, e, e1, e2), umin - u_add, umax - u_add)
    if not math.isfinite(u_pid):
        u_pid = 0.0
        flags |= FLAG_OUTPUT
    u_out = u_pid
    if p[P_PF_ON] > 0.5:
        u_out = pid_filter(buf, off, p, u_pid, F_PF)
        if not math.isfinite(u_out):
            pf = field(buf, off, F_PF)
            pf[0] = 0.0
            pf[1] = 0.0
            u_out = 0.0
            flags |= FLAG_OUTPUT
    if headroom:
        u_fric = clip(u_fric, umin - u_add - u_out, umax - u_add - u_out)
        u_add += u_fric
    u = clip(u_out + u_add, umin, umax)
    if not math.isfinite(u):
        u = 0.0
        flags |= FLAG_OUTPUT
    sc[S_UPID] = u_pid
    sc[S_E2] = e1
    sc[S_E1] = e
    return u_pid, u, u_fric, flags
