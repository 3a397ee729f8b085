"""The neural linear system identifier and the virtual linear emulator (thesis section 3.3.1,
Figures 3.17 and 3.18, Table 8), compiled.

The ARX model of eq. 3.27, ``w = (a_0..a_r, b_1..b_r, w_off)`` (Figure 3.18 plus one offset
weight), trained by LMS (eq. 3.31) above the activation speed; once ready, the emulator runs
the model in closed loop with a copy of the PID, and its PID output ``u~`` trains the
friction network (:mod:`controller.friction`). In :func:`arx_predict` and
:func:`lms_update`, ``uh[i]`` is the input ``i`` samples before the newest one and ``yh[i]``
the output ``i + 1`` samples back.
:func:`random_arx_model` draws identified-looking models for the tests and benchmarks of the
gain supervisor.

Deviations from the thesis and readings of its open points (details: docs/controller.md,
readings 6 to 9):

- Output = feedback / ``ident_y_scale`` (0.05 rad/s), input = the applied command minus the
  unbalance compensation; ``a_0`` pairs with ``u(k-1)`` (one sample transport delay).
- An offset regressor ``sign(v(k-1))`` (``ident_friction_term``) whose weight ``w_off`` is the
  constant Coulomb torque while sliding (section 3.3.3: "only a constant torque" above the
  activation speed - eq. 3.27 has no term for it, so the fit cancelled u's lasting effect,
  sum a ~ 0).
  The emulator runs the model without it.
- A ridge leak on the taps beyond first order (``ident_leakage``: ``a_1..a_r``,
  ``b_2..b_r``), so that no pole-zero pair near z = 1 absorbs slow disturbances.
- The LMS step is bounded by ``1 / |q|^2`` when ``2 eta |q|^2 > 1`` (a normalized-LMS bound):
  a large regressor cannot make the update diverge.
- Readiness: forgetting sum of ``|error|`` below the threshold after a minimum training time
  (the sum starts at zero), latched. The emulator starts from the real loop's state and
  re-synchronises when its output leaves ``emulator_y_limit``.
- Health guard: an update producing non-finite weights or weights beyond ``wmax`` is refused
  (identifier frozen, flagged).
- ``ident_algorithm``: besides eq. 3.31 (``"lms"``, the default), a normalized LMS and an RLS
  with directional forgetting (:mod:`controller.estimators`, reading 16): on the traverse the
  LMS does not converge within 350 s, the RLS within 1-4 s.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .estimators import nlms_update, rls_update
from .layout import (
    BLOCK_JIT,
    F_EPF,
    F_EU,
    F_EY,
    F_IDW,
    F_IP,
    F_IQ,
    F_IU,
    F_IW,
    F_IY,
    F_PF,
    FLAG_EMULATOR,
    FLAG_IDENT,
    P_DT,
    P_E_YLIM,
    P_I_ALG,
    P_I_ALPHA,
    P_I_ETA,
    P_I_FTERM,
    P_I_LAM,
    P_I_LEAK,
    P_I_MINTRAIN,
    P_I_NMU,
    P_I_R,
    P_I_RLAM,
    P_I_RTRMAX,
    P_I_THR,
    P_I_TRAIN,
    P_I_VACT,
    P_I_YSCALE,
    P_PF_ON,
    P_UMAX,
    P_UMIN,
    P_WMAX,
    S_EE1,
    S_EE2,
    S_ERUN,
    S_EU,
    S_IFROZEN,
    S_IREADY,
    S_ISUM,
    S_ITRAINED,
    S_RELP,
    field,
)
from .low_level import clip, copy_into, pid_filter, pid_increment, shift_in

__all__ = ["arx_predict", "emulator_step", "identifier_step", "lms_update", "numerator_sum",
           "random_arx_model"]


@njit(cache=True)
def arx_predict(w, uh, yh, r):
    """ARX prediction of eq. 3.27: ``sum_i a_i u[i] - sum_i b_i y[i-1]``.

    ``w = (a_0..a_r, b_1..b_r)`` (Figure 3.18), ``uh[i]`` = input ``i`` samples before the
    newest one, ``yh[i]`` = output ``i + 1`` samples back.
    """
    s = 0.0
    for i in range(r + 1):
        s += w[i] * uh[i]
    for i in range(r):
        s -= w[r + 1 + i] * yh[i]
    return s


@njit(cache=True)
def numerator_sum(w, r):
    """``sum a_i`` of the ARX weights ``w = (a_0..a_r, ...)``: the input's lasting effect on the
    normalised output (0 on the fit that cancels it, reading 6)."""
    s = 0.0
    for i in range(r + 1):
        s += w[i]
    return s


@njit(cache=True)
def lms_update(w, dw, uh, yh, r, err, eta, alpha, wmax, q_off=0.0, n_off=0, leak=0.0):
    """LMS step with momentum (Table 8): ``w += 2 eta q err + alpha dw_prev``.

    Gradient descent on ``J = (y - y~)^2`` (eq. 3.28, eq. 3.29, eq. 3.30) with
    ``dy~/dw_i = q_i``: the update of eq. 3.31. When ``2 eta |q|^2 > 1`` the step ``2 eta``
    is replaced by ``1 / |q|^2`` (a normalized-LMS bound) so that a large regressor cannot make
    the update diverge.

    ``q`` is the regressor of :func:`arx_predict` (``uh`` then ``-yh``), followed by ``n_off``
    (0 or 1) offset regressor ``q_off`` whose weight is ``w[2r+1]`` (the constant friction
    torque while sliding). ``leak`` > 0 adds the gradient of ``leak * |w_hi|^2`` (ridge) for the
    taps beyond the first-order ones (``a_1..a_r``, ``b_2..b_r``): taps the data do not need
    decay, so that no pole-zero pair near z = 1 can hide the integrating dynamics.
    Committed only if every new weight is finite and within ``wmax``; returns False (weights
    untouched) otherwise.
    """
    qq = q_off * q_off * n_off
    for i in range(r + 1):
        qq += uh[i] * uh[i]
    for i in range(r):
        qq += yh[i] * yh[i]
    mu = 2.0 * eta
    if mu * qq > 1.0:  # step bounded for stability on large regressors (documented deviation)
        mu = 1.0 / qq
    g = mu * err
    ok = True
    for i in range(r + 1):
        d = g * uh[i] + alpha * dw[i]
        if i > 0:
            d -= mu * leak * w[i]
        dw[i] = d
        if not (abs(w[i] + d) <= wmax):
            ok = False
    for i in range(r):
        d = -g * yh[i] + alpha * dw[r + 1 + i]
        if i > 0:
            d -= mu * leak * w[r + 1 + i]
        dw[r + 1 + i] = d
        if not (abs(w[r + 1 + i] + d) <= wmax):
            ok = False
    nw = 2 * r + 1
    if n_off > 0:
        d = g * q_off + alpha * dw[nw]
        dw[nw] = d
        if not (abs(w[nw] + d) <= wmax):
            ok = False
        nw += 1
    if ok:
        for i in range(nw):
            w[i] += dw[i]
    else:
        dw[:] = 0.0
    return ok


@njit(**BLOCK_JIT)
def identifier_step(buf, off, p, sc, fb, rel, u, u_unb, k, flags):
    """The identifier block; returns ``(y, error, training, flags)`` (rad/s).

    One-step prediction of eq. 3.27 (plus the offset term), error, forgetting sum of
    ``|error|``, LMS (eq. 3.31, :func:`lms_update`) above the activation speed, readiness
    (latched), then the histories for the next prediction: input ``u`` minus the unbalance
    compensation (which cancels the unbalance torque and is not part of the linear dynamics),
    output ``fb / ident_y_scale``. ``sc`` is the scalar field.
    """
    r = int(p[P_I_R])
    yscale = p[P_I_YSCALE]
    iw = field(buf, off, F_IW)
    iu = field(buf, off, F_IU)
    iy = field(buf, off, F_IY)
    yn = fb / yscale
    pred = arx_predict(iw, iu, iy, r)
    n_off = 0
    q_off = 0.0
    if p[P_I_FTERM] > 0.5:  # constant friction torque while sliding (section 3.3: "only a
        n_off = 1          # constant torque" at high speeds) -> offset regressor
        q_off = 1.0 if sc[S_RELP] > 0.0 else (-1.0 if sc[S_RELP] < 0.0 else 0.0)
        pred += iw[2 * r + 1] * q_off
    err_n = yn - pred
    ident_y = pred * yscale
    ident_err = err_n * yscale
    sc[S_ISUM] = p[P_I_LAM] * sc[S_ISUM] + abs(ident_err)
    training = 0.0
    if (p[P_I_TRAIN] > 0.5 and sc[S_IFROZEN] < 0.5 and abs(rel) > p[P_I_VACT]
            and k > r):
        training = 1.0
        alg = p[P_I_ALG]
        if alg < 0.5:  # "lms": eq. 3.31
            ok = lms_update(iw, field(buf, off, F_IDW), iu, iy, r, err_n, p[P_I_ETA],
                            p[P_I_ALPHA], p[P_WMAX], q_off, n_off, p[P_I_LEAK])
        elif alg < 1.5:  # "nlms" (reading 16)
            ok = nlms_update(iw, field(buf, off, F_IQ), iu, iy, r, err_n, p[P_I_NMU], 1e-6,
                             p[P_WMAX], q_off, n_off, p[P_I_LEAK])
        else:  # "rls" (reading 16)
            iq = field(buf, off, F_IQ)
            nq = 2 * r + 2
            ok = rls_update(iw, field(buf, off, F_IP), iq[:nq], iq[nq:], iu, iy, r, err_n,
                            p[P_I_RLAM], p[P_I_RTRMAX], p[P_WMAX], q_off, n_off)
        if ok:
            sc[S_ITRAINED] += 1.0
        else:
            sc[S_IFROZEN] = 1.0
            flags |= FLAG_IDENT
    if (sc[S_IREADY] < 0.5 and sc[S_ISUM] < p[P_I_THR]
            and sc[S_ITRAINED] * p[P_DT] >= p[P_I_MINTRAIN]):
        sc[S_IREADY] = 1.0  # latched: the emulator keeps running once started
    shift_in(iu, r + 1, u - u_unb)
    shift_in(iy, r, yn)
    sc[S_RELP] = rel
    return ident_y, ident_err, training, flags


@njit(**BLOCK_JIT)
def emulator_step(buf, off, p, sc, cmd, e, e1, u_pid, kpa, kia, kda, flags):
    """The virtual linear emulator; returns ``(y, e~, flags)``, ``e~ = u - u~`` of eq. 3.32.

    The identified model of eq. 3.27 (without the offset term) driven by a copy of the PID
    (eq. 3.35) with the same applied gains and command, clamped to the actuator range, and
    through a copy of the section on the PID output when it is on (the model was identified
    from the plant's input, after the section). It starts from the real loop's state
    (histories, the section's states, this step's PID output and errors: "the same initial
    conditions") and is re-synchronised at the next step when its output is
    non-finite or beyond ``emulator_y_limit`` (flagged). ``sc`` is the scalar field.
    """
    r = int(p[P_I_R])
    eu = field(buf, off, F_EU)
    ey = field(buf, off, F_EY)
    if sc[S_ERUN] < 0.5:  # start from the real loop's state
        copy_into(eu, field(buf, off, F_IU))
        copy_into(ey, field(buf, off, F_IY))
        copy_into(field(buf, off, F_EPF), field(buf, off, F_PF))
        sc[S_EU] = u_pid
        sc[S_EE1] = e
        sc[S_EE2] = e1
        sc[S_ERUN] = 1.0
    ypred = arx_predict(field(buf, off, F_IW), eu, ey, r)
    ey_rad = ypred * p[P_I_YSCALE]
    if math.isfinite(ey_rad) and abs(ey_rad) <= p[P_E_YLIM]:
        ee = cmd - ey_rad
        ue = clip(sc[S_EU] + pid_increment(kpa, kia, kda, ee, sc[S_EE1], sc[S_EE2]),
                  p[P_UMIN], p[P_UMAX])
        sc[S_EU] = ue
        sc[S_EE2] = sc[S_EE1]
        sc[S_EE1] = ee
        u_in = ue
        if p[P_PF_ON] > 0.5:
            u_in = clip(pid_filter(buf, off, p, ue, F_EPF), p[P_UMIN], p[P_UMAX])
        shift_in(eu, r + 1, u_in)
        shift_in(ey, r, ypred)
        return ey_rad, u_pid - ue, flags  # e~ = u - u~, eq. 3.32
    sc[S_ERUN] = 0.0  # re-synchronise next step
    return 0.0, 0.0, flags | FLAG_EMULATOR


def random_arx_model(rng: np.random.Generator, order: int = 10, y_scale: float = 0.05,
                     dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """A random order-``order`` ARX model near the elevation rate plant, as identified.

    The model of eq. 3.27 with normalised output (``y / y_scale``): a slow pole
    ``exp(-c dt)`` (``c`` uniform in 0..2 1/s) and two fast stable poles (actuator-like lag),
    two zeros in -0.5..0.5, DC gain of the sampled rate plant ``tm_j / (s + c)`` with
    ``tm_j`` uniform in 1..6 rad/s^2 per unit command, and small LMS-like noise (std 1e-4)
    on the weights beyond the third numerator tap.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the draws (the sequence of draws is part of the contract: tests and
        benchmarks replay seeded sequences).
    order : int
        ARX order r (``ident_order``).
    y_scale : float
        The identifier's output normalisation (``ident_y_scale``), rad/s.
    dt : float
        Sample period, s.

    Returns
    -------
    a : ndarray, shape (order + 1,)
        Numerator weights ``a_0 .. a_r``.
    b : ndarray, shape (order,)
        Denominator weights ``b_1 .. b_r``.
    """
    tm_j = rng.uniform(1.0, 6.0)
    p = math.exp(-rng.uniform(0.0, 2.0) * dt)
    den = np.real(np.poly(np.r_[p, rng.uniform(0.0, 0.95, size=2)]))
    num = np.real(np.poly(rng.uniform(-0.5, 0.5, size=2)))
    num = num * (tm_j * dt / y_scale / (1 - p)) * np.polyval(den, 1.0) / np.polyval(num, 1.0)
    a = np.zeros(order + 1)
    b = np.zeros(order)
    a[: len(num)] = num
    b[: len(den) - 1] = den[1:]
    a[len(num):] += rng.normal(0, 1e-4, size=order + 1 - len(num))
    return a, b
