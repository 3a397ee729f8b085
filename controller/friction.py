"""The neural Coulomb-friction compensator network (thesis section 3.3.2, Figure 3.19,
Table 9), compiled blocks.

A one-hidden-layer tanh network (:mod:`controller.networks`) maps a delay line of relative
rates to a friction estimate whose negation is added to the command; it is trained below the
activation speed on the emulation error ``e~ = u - u~`` of the identifier's virtual linear
loop (:mod:`controller.identifier`). :mod:`controller.step` calls :func:`friction_forward`
before the PID and :func:`friction_update` after the emulator.

Deviations from the thesis and readings of its open points (details: docs/controller.md,
readings 10 to 12):

- "N input neurons" = a tapped delay line of the relative rates ``v(k) .. v(k-N+1)``.
- Inputs are ``clip(v, +-friction_input_clip) / friction_speed_scale`` (1 deg/s, 0.5 deg/s):
  saturated at the edge of the training region, where Coulomb friction is constant anyway,
  so the network is never evaluated where it does not learn (unclipped, its output at
  3 deg/s drifted to 3.6 x the true friction with the wrong sign). The estimate is
  ``friction_gain * tanh(.)``, in command units, as is ``e~``.
- The update sign is derived for the negated estimate being added (eq. 3.48 with its minus
  sign).
- It trains only while its output is applied and the emulator runs: trained while not
  applied, ``e~`` would not depend on the weights.
- The update at step k uses the activations of step k-1, kept by the forward pass, because
  ``e~(k)`` is known only after the PID and the emulator of step k.
- Health guard: an update producing non-finite or huge weights is refused and the network
  frozen at its last good weights (flagged); the compensation continues with them.
- ``friction_guard`` (off by default; reading 17; assumes the RLS identifier): the network's
  output is seeded with the Coulomb friction the identifier found and clamped to its level,
  applied through a gain judged on the identified model (:func:`friction_guard`), nothing while
  it disagrees in sign with the identified friction, and the network trains as if it were
  applied in full.
- ``friction_estimator = "rls"`` (reading 18): instead of the network, a curve linear in its
  parameters fitted by RLS to the identifier's one-step error through the identified
  numerator, from the identifier's ready on (:mod:`controller.friction_curve`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .friction_curve import friction_curve
from .identifier import arx_predict, numerator_sum
from .layout import (
    BLOCK_JIT,
    F_FB1,
    F_FB2,
    F_FDB1,
    F_FDB2,
    F_FDW1,
    F_FDW2,
    F_FGU,
    F_FGY,
    F_FH,
    F_FHP,
    F_FO,
    F_FOP,
    F_FW1,
    F_FW2,
    F_FX,
    F_FXP,
    F_GPF,
    F_IW,
    FLAG_FRICTION,
    P_DT,
    P_E_YLIM,
    P_F_ALPHA,
    P_F_CLIP,
    P_F_EST,
    P_F_ETA,
    P_F_GAIN,
    P_F_GHOLD,
    P_F_GHP,
    P_F_GLEVEL,
    P_F_GSEED,
    P_F_GSLEW,
    P_F_GSPEED,
    P_F_GTAU,
    P_F_GUARD,
    P_F_GZ,
    P_F_H,
    P_F_N,
    P_F_ON,
    P_F_TRAIN,
    P_F_VACT,
    P_F_VSCALE,
    P_I_FTERM,
    P_I_R,
    P_I_YSCALE,
    P_PF_ON,
    P_SIGN,
    P_WMAX,
    S_ERUN,
    S_FFROZEN,
    S_FGAGREE,
    S_FGE1,
    S_FGE2,
    S_FGFULL,
    S_FGGAIN,
    S_FGS11,
    S_FGSN1,
    S_FGSNN,
    S_FGT1,
    S_FGTN,
    S_FGU,
    S_FPREV,
    S_IREADY,
    field,
)
from .low_level import clip, copy_into, pid_filter, pid_increment, shift_in
from .networks import mlp_forward, mlp_update

__all__ = ["friction_forward", "friction_guard", "friction_update"]

_ONE = np.ones(1)  # d f~/d out of the single output: the common term is f'(n) (eq. 3.44)


@njit(**BLOCK_JIT)
def friction_forward(buf, off, p, sc, rel):
    """The compensation of step ``k``; returns ``(u_friction, estimate)``, 0 when off.

    Forward pass on the clipped relative rates; ``u_friction = -estimate`` is added to the
    command (section 3.3.2), so the plant input is PID output plus compensation (eq. 3.39).
    The activations of ``k-1`` are kept for :func:`friction_update`.
    """
    if not p[P_F_ON] > 0.5:
        sc[S_FPREV] = 0.0
        return 0.0, 0.0
    if p[P_F_EST] > 0.5:  # "rls": the fitted curve at this rate
        f_est = friction_curve(buf, off, p, rel)
    else:
        f_est = network_estimate(buf, off, p, rel)
    if p[P_F_GUARD] > 0.5:
        f_est = sc[S_FGGAIN] * guard_estimate(buf, off, p, sc, rel, f_est)
    return -f_est, f_est


@njit(**BLOCK_JIT)
def network_estimate(buf, off, p, rel):
    """The network's estimate at the relative rate ``rel``, keeping the activations of
    ``k-1`` for :func:`friction_update`."""
    fx = field(buf, off, F_FX)
    fh = field(buf, off, F_FH)
    fo = field(buf, off, F_FO)
    copy_into(field(buf, off, F_FXP), fx)
    copy_into(field(buf, off, F_FHP), fh)
    copy_into(field(buf, off, F_FOP), fo)
    fnin = int(p[P_F_N])
    # input saturated at the edge of the training region (Coulomb friction is constant beyond
    # it): the network is never evaluated where it was not trained
    vclip = p[P_F_CLIP]
    shift_in(fx, fnin, clip(rel, -vclip, vclip) / p[P_F_VSCALE])
    mlp_forward(fx, field(buf, off, F_FW1), field(buf, off, F_FB1), field(buf, off, F_FW2),
                field(buf, off, F_FB2), fh, fo, fnin, int(p[P_F_H]), 1)
    return p[P_F_GAIN] * fo[0]


@njit(**BLOCK_JIT)
def coulomb_input(buf, off, p):
    """The identifier's Coulomb friction as an input, ``w_off / sum a_i`` (the input that
    adds the offset weight ``w_off`` to the rate; times ``sign(v)`` it is the friction the
    compensation cancels); NaN without the offset term or a model."""
    if not p[P_I_FTERM] > 0.5:
        return math.nan
    r = int(p[P_I_R])
    iw = field(buf, off, F_IW)
    sa = numerator_sum(iw, r)
    return iw[2 * r + 1] / sa if abs(sa) > 0.0 else math.nan


@njit(**BLOCK_JIT)
def guard_estimate(buf, off, p, sc, rel, f_net):
    """The full compensation the guard judges: the network's estimate ``f_net`` plus the
    identifier's Coulomb friction ``c tanh(v / friction_guard_seed_speed)``
    (``friction_guard_seed``), clamped to ``friction_guard_level |c|``; kept for
    :func:`friction_guard`, with the forgetting sum of its agreement with ``c sign(v)`` while
    sliding (above the activation speed, where the identifier learns ``c``). Neither seed nor
    clamp without a model."""
    c = coulomb_input(buf, off, p)
    f_full = f_net
    if math.isfinite(c):
        if p[P_F_GSEED] > 0.5 and p[P_F_EST] < 0.5:  # the "rls" curve has its own step
            f_full += c * math.tanh(rel / p[P_F_GSPEED])
        lim = p[P_F_GLEVEL] * abs(c)
        if math.isfinite(lim):
            f_full = clip(f_full, -lim, lim)
    sc[S_FGFULL] = f_full
    lam = 1.0 - p[P_DT] / p[P_F_GTAU]
    agree = 0.0
    if abs(rel) > p[P_F_VACT] and math.isfinite(c):
        agree = f_full * c * (1.0 if rel > 0.0 else -1.0)
    sc[S_FGAGREE] = lam * sc[S_FGAGREE] + agree
    return f_full


@njit(**BLOCK_JIT)
def friction_update(buf, off, p, sc, rel, emu_err, flags):
    """Back-propagation step with ``e~(k)`` on the activations of ``k-1``; returns
    ``(training, flags)``.

    Trains below the activation speed while the emulator runs. Minimises
    ``J = e~(k+1)^2 / 2`` (eq. 3.32) by the update of eq. 3.33 and eq. 3.48 along the gradient
    of eq. 3.34, eq. 3.36, eq. 3.37, eq. 3.38, eq. 3.40, eq. 3.41, eq. 3.42 and eq. 3.43, with
    ``beta`` merged into eta (eq. 3.47): ``coef = -eta e~ sign(dy/du)``, the sign derived for
    the negated estimate being added to the command. The single output's ``d f~/d out`` is 1,
    so its common term is ``f'(n)`` (eq. 3.44).
    """
    training = 0.0
    if p[P_F_ON] > 0.5 and p[P_F_EST] < 0.5:  # "rls" has no network
        if (p[P_F_TRAIN] > 0.5 and sc[S_FFROZEN] < 0.5 and sc[S_ERUN] > 0.5
                and sc[S_FPREV] > 0.5 and abs(rel) < p[P_F_VACT]):
            training = 1.0
            coef = -p[P_F_ETA] * emu_err * p[P_SIGN]  # eq. 3.48
            ok = mlp_update(field(buf, off, F_FXP), field(buf, off, F_FHP),
                            field(buf, off, F_FOP), _ONE, coef, p[P_F_ALPHA],
                            field(buf, off, F_FW1), field(buf, off, F_FB1),
                            field(buf, off, F_FW2), field(buf, off, F_FB2),
                            field(buf, off, F_FDW1), field(buf, off, F_FDB1),
                            field(buf, off, F_FDW2), field(buf, off, F_FDB2),
                            int(p[P_F_N]), int(p[P_F_H]), 1, p[P_WMAX])
            if not ok:
                sc[S_FFROZEN] = 1.0
                flags |= FLAG_FRICTION
        sc[S_FPREV] = 1.0
    return training, flags


@njit(**BLOCK_JIT)
def friction_guard(buf, off, p, sc, e, kpa, kia, kda):
    """The guard's gain on the compensation (not in the thesis; docs/controller.md, reading
    17); returns ``(gain, de)``: the gain :func:`friction_forward` applies from the next step
    on and the correction of ``e~`` that the network trains on.

    The identified model in closed loop with a copy of the PID (the emulator's structure, with
    its copy of the section on the PID output when that is on), driven by the network's full
    compensation ``-gain * tanh(.)`` (clamped, see :func:`guard_estimate`) alone, gives ``y1``:
    what the full compensation adds to the rate. By superposition on the linear model, the loop
    without compensation would have had the error ``e + g y1`` (``g`` the applied gain) and with
    gain ``g'`` it has ``e + (g - g') y1``. Over leaky integrals (pointing errors, the quantity
    of eq. 3.26) and forgetting sums, the ``g'`` that minimises the pointing error is the
    least-squares ratio ``<th_n th_1> / <th_1 th_1>``; applied is that less ``friction_guard_z``
    standard errors (from the fit's residual), clipped to [0, 1], and 0 while the full
    compensation disagrees in sign with the identified friction (the sum kept by
    :func:`guard_estimate`). The applied gain falls to it at once and rises towards it at most
    ``friction_guard_slew`` per second; with ``friction_guard_hold`` it stays where it is.
    Nothing is applied until the identifier is ready; when
    the response loop runs away (``|y1|`` above the emulator's limit), the loop and the
    judgement start anew from gain 0.

    The network trains on ``e~`` as if its compensation were applied in full: the PID copy of
    the response loop is the PID's answer ``u1`` to the full compensation, of which the real
    PID saw ``g``, so ``de = (1 - g) u1`` (trained on the real ``e~`` with a gain near 0, the
    network ran into its output limit, as it learns an effect it does not have). ``u1`` is
    bounded by the largest full compensation.
    """
    if not (p[P_F_ON] > 0.5 and p[P_F_GUARD] > 0.5):
        return 0.0, 0.0
    if sc[S_IREADY] < 0.5:
        sc[S_FGGAIN] = 0.0
        return 0.0, 0.0
    r = int(p[P_I_R])
    gu = field(buf, off, F_FGU)
    gy = field(buf, off, F_FGY)
    g = sc[S_FGGAIN]
    y1 = arx_predict(field(buf, off, F_IW), gu, gy, r)
    y1_rad = y1 * p[P_I_YSCALE]
    if not (math.isfinite(y1_rad) and abs(y1_rad) <= p[P_E_YLIM]):
        # the model's response loop ran away: it judges nothing, the loop and the judgement
        # start anew from gain 0
        for i in range(r + 1):
            gu[i] = 0.0
            if i < r:
                gy[i] = 0.0
        gpf = field(buf, off, F_GPF)
        gpf[0] = 0.0
        gpf[1] = 0.0
        for j in (S_FGU, S_FGE1, S_FGE2, S_FGTN, S_FGT1, S_FGS11, S_FGSN1, S_FGSNN):
            sc[j] = 0.0
        g = 0.0
        y1 = 0.0
        y1_rad = 0.0
    ec = -y1_rad  # the PID copy holds the response loop at command 0
    # the PID's answer to the compensation is bounded by the largest compensation: on a model
    # whose response loop runs away (traverse/RLS, sum a ~ 0) it was 20 x e~
    if p[P_F_EST] > 0.5:  # the "rls" curve is bounded by the clamp alone
        ulim = p[P_F_GLEVEL] * abs(coulomb_input(buf, off, p))
        if math.isnan(ulim):  # no model (or no offset term): the network's bound
            ulim = p[P_F_GAIN]
    else:
        seed = abs(coulomb_input(buf, off, p)) if p[P_F_GSEED] > 0.5 else 0.0
        ulim = p[P_F_GAIN] + (seed if math.isfinite(seed) else 0.0)
    sc[S_FGU] = clip(sc[S_FGU] + pid_increment(kpa, kia, kda, ec, sc[S_FGE1], sc[S_FGE2]),
                     -ulim, ulim)
    de = (1.0 - g) * sc[S_FGU]
    sc[S_FGE2] = sc[S_FGE1]
    sc[S_FGE1] = ec
    u_full = -sc[S_FGFULL]
    u_in = sc[S_FGU]
    if p[P_PF_ON] > 0.5:  # the model's input is after the section on the PID output
        u_in = pid_filter(buf, off, p, u_in, F_GPF)
    shift_in(gu, r + 1, u_in + u_full)
    shift_in(gy, r, y1)
    dt = p[P_DT]
    leak = 1.0 - dt / p[P_F_GHP]
    sc[S_FGTN] = leak * sc[S_FGTN] + (e + g * y1_rad) * dt
    sc[S_FGT1] = leak * sc[S_FGT1] + y1_rad * dt
    lam = 1.0 - dt / p[P_F_GTAU]
    sc[S_FGS11] = lam * sc[S_FGS11] + sc[S_FGT1] * sc[S_FGT1]
    sc[S_FGSN1] = lam * sc[S_FGSN1] + sc[S_FGTN] * sc[S_FGT1]
    sc[S_FGSNN] = lam * sc[S_FGSNN] + sc[S_FGTN] * sc[S_FGTN]
    target = 0.0
    if sc[S_FGS11] > 0.0:
        ratio = sc[S_FGSN1] / sc[S_FGS11]
        # standard error of the ratio from the fit's residual, over the tau/hp independent
        # stretches that leaky integrals of leak time hp give in a forgetting time tau
        var = max(sc[S_FGSNN] / sc[S_FGS11] - ratio * ratio, 0.0) * p[P_F_GHP] / p[P_F_GTAU]
        target = clip(ratio - p[P_F_GZ] * math.sqrt(var), 0.0, 1.0)
    if not sc[S_FGAGREE] > 0.0:  # the full compensation is not the identified friction
        target = 0.0
    if p[P_F_GHOLD] < 0.5:  # held: the compensation is frozen whole
        g = min(target, g + p[P_F_GSLEW] * dt)
    if not math.isfinite(g):
        g = 0.0
    sc[S_FGGAIN] = g
    return g, de
