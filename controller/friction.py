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
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .layout import (
    BLOCK_JIT,
    F_FB1,
    F_FB2,
    F_FDB1,
    F_FDB2,
    F_FDW1,
    F_FDW2,
    F_FH,
    F_FHP,
    F_FO,
    F_FOP,
    F_FW1,
    F_FW2,
    F_FX,
    F_FXP,
    FLAG_FRICTION,
    P_F_ALPHA,
    P_F_CLIP,
    P_F_ETA,
    P_F_GAIN,
    P_F_H,
    P_F_N,
    P_F_ON,
    P_F_TRAIN,
    P_F_VACT,
    P_F_VSCALE,
    P_SIGN,
    P_WMAX,
    S_ERUN,
    S_FFROZEN,
    S_FPREV,
    field,
)
from .low_level import clip, copy_into, shift_in
from .networks import mlp_forward, mlp_update

__all__ = ["friction_forward", "friction_update"]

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
    f_est = p[P_F_GAIN] * fo[0]
    return -f_est, f_est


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
    if p[P_F_ON] > 0.5:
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
