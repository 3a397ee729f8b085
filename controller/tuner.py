"""The neural PID tuner (thesis section 3.2, Figure 3.5, Table 7), compiled blocks.

A one-hidden-layer tanh network (:mod:`controller.networks`) maps a delay line of past
errors to the three gains; it is trained by back-propagation on ``J = e(k+1)^2 / 2``
while the forgetting sum of the error exceeds a threshold. :func:`tuner_step` is the block
:mod:`controller.step` calls.

Deviations from the thesis and readings of its open points (details: docs/controller.md,
readings 1 to 5):

- "N input neurons" = a tapped delay line of the errors ``e(k) .. e(k-N+1)``.
- Inputs are ``e / (2 * 0.05 rad/s)`` (section 3.2.2); ``e(k+1)`` and the rho factors of
  eq. 3.18, eq. 3.19, eq. 3.20 and eq. 3.21 enter the update as ``e / 0.05 rad/s``
  (``tuner_error_limit``; the thesis gives no units: raw rad/s barely moves the gains, this
  reproduces 5.1.1's "Ki final within about 3 s").
- Gains ``K = K_min + (K_max - K_min) * clip(out, 0, 1)`` instead of ``K = out`` (eq. 3.17):
  zero output = lower limit. The chain rule through this mapping keeps each gain's range in
  ``du/dout`` (eq. 3.9), expressed relative to the range of Ki (``tuner_range_gradient``; Ki's
  step is as with the range merged into eta): on the built-in plant the merged form left Kp at
  0.25 after 60 s (elevation) and the loop integral-dominated, with the ranges Kp rises within
  seconds (traverse) to a minute (elevation), as 5.1.1 describes. The gradient passes through
  the clip inwards only: an output at or beyond a limit is not pushed further out
  (projection), so a pinned output cannot drift without bound and drag the shared hidden
  layer.
- The update at step k+1 uses the activations and ``du/dout`` stored at step k (e(k+1)
  timing).
- The tuner trains while ``|sum|`` of eq. 3.25 exceeds the threshold (5.1.1).
- Health guard: an update producing non-finite or huge weights is refused and the tuner
  frozen; non-finite or out-of-limit gains keep the last good gains (both flagged).
"""

from __future__ import annotations

import math

from numba import njit

from .layout import (
    BLOCK_JIT,
    F_TB1,
    F_TB2,
    F_TD,
    F_TDB1,
    F_TDB2,
    F_TDW1,
    F_TDW2,
    F_TH,
    F_TO,
    F_TW1,
    F_TW2,
    F_TX,
    FLAG_TUNER,
    P_KD,
    P_KD_MAX,
    P_KD_MIN,
    P_KI,
    P_KI_MAX,
    P_KI_MIN,
    P_KP,
    P_KP_MAX,
    P_KP_MIN,
    P_SIGN,
    P_T_ALPHA,
    P_T_ELIM,
    P_T_ETA,
    P_T_H,
    P_T_LAM,
    P_T_N,
    P_T_ON,
    P_T_RANGE,
    P_T_THR,
    P_T_TRAIN,
    P_WMAX,
    S_KD,
    S_KI,
    S_KP,
    S_TFROZEN,
    S_TPREV,
    S_TSUM,
    field,
)
from .low_level import clip, shift_in
from .networks import mlp_forward, mlp_update

__all__ = ["tuner_gains", "tuner_sensitivities", "tuner_step", "tuner_update"]


@njit(**BLOCK_JIT)
def tuner_update(buf, off, p, sc, e, flags):
    """Back-propagation step with ``e(k)`` as the ``e(k+1)`` of the activations stored at
    ``k-1``; returns the flags (tuner frozen when the update is refused).

    Minimises ``J = e(k+1)^2 / 2`` (eq. 3.3) along eq. 3.5 and eq. 3.6, with ``dy/du`` replaced
    by its sign (eq. 3.15): the step ``coef = eta e(k+1) sign(dy/du)`` of eq. 3.14, eq. 3.16
    (weights) and eq. 3.23 (biases), ``e`` normalised by ``tuner_error_limit``. The stored
    ``du/dout`` (:func:`tuner_sensitivities`) of an output at or beyond a limit of its gain is
    zeroed when the step would push it further out (projection; it may still move back in).
    """
    to = field(buf, off, F_TO)
    td = field(buf, off, F_TD)
    coef = p[P_T_ETA] * (e / p[P_T_ELIM]) * p[P_SIGN]  # eq. 3.16
    for m in range(3):
        if (to[m] <= 0.0 and coef * td[m] < 0.0) or (to[m] >= 1.0 and coef * td[m] > 0.0):
            td[m] = 0.0
    ok = mlp_update(field(buf, off, F_TX), field(buf, off, F_TH), to, td, coef, p[P_T_ALPHA],
                    field(buf, off, F_TW1), field(buf, off, F_TB1), field(buf, off, F_TW2),
                    field(buf, off, F_TB2), field(buf, off, F_TDW1), field(buf, off, F_TDB1),
                    field(buf, off, F_TDW2), field(buf, off, F_TDB2), int(p[P_T_N]),
                    int(p[P_T_H]), 3, p[P_WMAX])
    if not ok:
        sc[S_TFROZEN] = 1.0
        flags |= FLAG_TUNER
    return flags


@njit(**BLOCK_JIT)
def tuner_sensitivities(p, td, e, e1, e2):
    """Store ``du/dout`` of the three outputs in ``td`` (the factors of rho in eq. 3.18 to
    eq. 3.21).

    ``du/dKp = e(k) - e(k-1)`` (eq. 3.18), ``du/dKi = e(k)`` (eq. 3.19),
    ``du/dKd = e(k) - 2 e(k-1) + e(k-2)`` (eq. 3.20, eq. 3.21), each divided by
    ``tuner_error_limit``; with ``tuner_range_gradient`` times the gain's range relative to
    the range of Ki (chain rule through the gain mapping of :func:`tuner_gains`).
    """
    elim = p[P_T_ELIM]
    td[0] = (e - e1) / elim  # du/dKp, eq. 3.18
    td[1] = e / elim  # du/dKi, eq. 3.19
    td[2] = (e - 2.0 * e1 + e2) / elim  # du/dKd, eq. 3.20, eq. 3.21
    if p[P_T_RANGE] > 0.5:
        # du/dout_m = (K_max - K_min)_m du/dK_m, relative to the range of Ki (whose step
        # therefore stays as it was)
        rki = p[P_KI_MAX] - p[P_KI_MIN]
        if rki > 0.0:
            td[0] *= (p[P_KP_MAX] - p[P_KP_MIN]) / rki
            td[2] *= (p[P_KD_MAX] - p[P_KD_MIN]) / rki


@njit(**BLOCK_JIT)
def tuner_gains(p, sc, to, flags):
    """Gains from the network outputs ``to`` into the scalar field ``sc``; returns the flags.

    ``K = K_min + (K_max - K_min) clip(out, 0, 1)`` (the mapping that replaces ``K = out`` of
    eq. 3.17). Non-finite or out-of-limit gains keep the last good ones (tuner frozen,
    flagged).
    """
    kp = p[P_KP_MIN] + (p[P_KP_MAX] - p[P_KP_MIN]) * clip(to[0], 0.0, 1.0)
    ki = p[P_KI_MIN] + (p[P_KI_MAX] - p[P_KI_MIN]) * clip(to[1], 0.0, 1.0)
    kd = p[P_KD_MIN] + (p[P_KD_MAX] - p[P_KD_MIN]) * clip(to[2], 0.0, 1.0)
    if (math.isfinite(kp) and math.isfinite(ki) and math.isfinite(kd)
            and p[P_KP_MIN] <= kp <= p[P_KP_MAX] and p[P_KI_MIN] <= ki <= p[P_KI_MAX]
            and p[P_KD_MIN] <= kd <= p[P_KD_MAX]):
        sc[S_KP] = kp
        sc[S_KI] = ki
        sc[S_KD] = kd
    else:
        sc[S_TFROZEN] = 1.0
        flags |= FLAG_TUNER
    return flags


@njit(**BLOCK_JIT)
def tuner_step(buf, off, p, sc, e, e1, e2, flags):
    """The tuner block; returns ``(training, flags)``.

    Forgetting sum of the error (eq. 3.25); while its magnitude exceeds the threshold, the
    update of :func:`tuner_update`; then the delay line, the sensitivities, the forward pass
    and the gains for step ``k``. With the tuner off, the fixed ``pid_*`` gains.
    """
    sc[S_TSUM] = p[P_T_LAM] * sc[S_TSUM] + e  # eq. 3.25
    training = 0.0
    if p[P_T_ON] > 0.5:
        nin = int(p[P_T_N])
        tx = field(buf, off, F_TX)
        to = field(buf, off, F_TO)
        if (p[P_T_TRAIN] > 0.5 and sc[S_TFROZEN] < 0.5 and sc[S_TPREV] > 0.5
                and abs(sc[S_TSUM]) > p[P_T_THR]):
            training = 1.0
            flags = tuner_update(buf, off, p, sc, e, flags)
        shift_in(tx, nin, e / (2.0 * p[P_T_ELIM]))  # inputs in about [-0.5, 0.5] (3.2.2)
        tuner_sensitivities(p, field(buf, off, F_TD), e, e1, e2)
        mlp_forward(tx, field(buf, off, F_TW1), field(buf, off, F_TB1), field(buf, off, F_TW2),
                    field(buf, off, F_TB2), field(buf, off, F_TH), to, nin, int(p[P_T_H]), 3)
        sc[S_TPREV] = 1.0
        flags = tuner_gains(p, sc, to, flags)
    else:
        sc[S_KP] = p[P_KP]
        sc[S_KI] = p[P_KI]
        sc[S_KD] = p[P_KD]
        sc[S_TPREV] = 0.0
    return training, flags
