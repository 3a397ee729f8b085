"""The friction curve fitted by RLS through the identified model (``friction_estimator =
"rls"``; not in the thesis: docs/controller.md, reading 18), compiled blocks.

:func:`friction_curve` is the estimate :func:`controller.friction.friction_forward` applies
(through the guard when it is on); :func:`friction_rls_update` fits the curve's weights at
every step from the identifier's ready on, called by :mod:`controller.step` before the
identifier's step; :func:`friction_basis` is the curve's basis and :func:`friction_advance`
steps its pre-sliding states. :func:`steady_curve` evaluates a learned curve offline (the
run's figure, the tests).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .estimators import rls_step
from .identifier import arx_predict, numerator_sum
from .layout import (
    BLOCK_JIT,
    F_FRH,
    F_FRP,
    F_FRQ,
    F_FRW,
    F_FRZ,
    F_IU,
    F_IW,
    F_IY,
    FLAG_FRICTION,
    FRICTION_BASIS,
    P_DT,
    P_F_RP0,
    P_F_RPRE,
    P_F_RSTEP,
    P_F_RTAU,
    P_F_TRAIN,
    P_F_VSCALE,
    P_I_R,
    P_I_YSCALE,
    P_WMAX,
    S_FFROZEN,
    S_IREADY,
    S_STEP,
    field,
    field_offsets,
    param_row,
)

__all__ = ["friction_advance", "friction_basis", "friction_curve", "friction_rls_update",
           "steady_curve"]


@njit(**BLOCK_JIT)
def friction_basis(buf, off, p, v, phi):
    """The basis of the "rls" friction curve at the relative rate ``v`` into ``phi``
    (``FRICTION_BASIS`` entries), each function twice, its positive then its negative part
    (each side learns its own level: asymmetry):

    - ``h = tanh(v / friction_rls_step_speed)``: the Coulomb step in the rate;
    - ``z_j``: Dahl-type states ``dz/dt = v (1 - sign(v) z)`` over a travel of 1 and 10 x
      ``friction_rls_presliding_rad`` (:func:`friction_advance`), in -1..1: the switch of
      direction over the pre-sliding travel of a bristle law (LuGre), which a function of
      the rate cannot follow;
    - ``h exp(-(v / s)^2)`` for ``s`` = 0.5 and 1.5 x ``friction_speed_scale``: the
      Stribeck hump, whatever its speed within that range.

    Bounded in ``v``: no viscous term, which the identified model's linear damping holds.
    """
    z = field(buf, off, F_FRZ)
    h = math.tanh(v / p[P_F_RSTEP])
    hp = h if h > 0.0 else 0.0
    phi[0] = hp
    phi[1] = h - hp
    for j in range(2):
        zp = z[j] if z[j] > 0.0 else 0.0
        phi[2 * j + 2] = zp
        phi[2 * j + 3] = z[j] - zp
    x = v / p[P_F_VSCALE]
    x2 = x * x
    g1 = math.exp(-4.0 * x2)
    g2 = math.exp(-x2 / 2.25)
    phi[6] = phi[0] * g1
    phi[7] = phi[1] * g1
    phi[8] = phi[0] * g2
    phi[9] = phi[1] * g2


@njit(**BLOCK_JIT)
def friction_advance(buf, off, p, v):
    """Advance the pre-sliding states of :func:`friction_basis` by one step at the rate ``v``
    (the exact solution for ``v`` constant over the step: any rate keeps them in -1..1)."""
    if v == 0.0:
        return
    z = field(buf, off, F_FRZ)
    target = 1.0 if v > 0.0 else -1.0
    travel = abs(v) * p[P_DT]
    scale = p[P_F_RPRE]
    for j in range(2):
        z[j] = target + (z[j] - target) * math.exp(-travel / scale)
        scale *= 10.0


@njit(**BLOCK_JIT)
def friction_curve(buf, off, p, rel):
    """The "rls" estimate at the relative rate ``rel``: the fitted weights times the basis."""
    nb = FRICTION_BASIS
    phi = field(buf, off, F_FRQ)[nb:]  # scratch: the update uses it later in the step
    friction_basis(buf, off, p, rel, phi)
    w = field(buf, off, F_FRW)
    f = 0.0
    for j in range(nb):
        f += w[j] * phi[j]
    return f


@njit(**BLOCK_JIT)
def friction_rls_update(buf, off, p, sc, fb, rel, flags):
    """The "rls" estimator's step (not in the thesis; docs/controller.md, reading 18); returns
    ``(training, flags)``. Called before the identifier's step, while its histories and
    weights are those of its prediction of this step.

    Friction enters the plant where the command does, so the identified model's one-step error
    without its offset term is ``e(k) = y(k) - sum a_i u(k-1-i) + sum b_i y(k-i)
    = sum a_i d(k-1-i)``, ``d`` the friction as an input. With ``d = w' phi(v)``
    (:func:`friction_basis`) that is linear in ``w``, with the regressor ``sum a_i
    phi(v(k-1-i))``: the basis passed through the identified numerator, the filtered-regressor
    form of least squares. RLS with directional forgetting (``friction_rls_tau_s``) fits
    ``w`` at every step once the identifier is ready, at all speeds and whether the
    compensation is applied or not (the compensation is part of ``u``, so ``e`` does not
    depend on it), while the model keeps the input's lasting effect (``|sum a| >= |a_0| /
    2``). Then the basis of this step's rate joins the history.
    """
    nb = FRICTION_BASIS
    r = int(p[P_I_R])
    hist = field(buf, off, F_FRH)
    training = 0.0
    iw = field(buf, off, F_IW)
    # a model whose numerator sums to about 0 has no lasting effect of the input (the fit that
    # cancels it, reading 6): the friction's level is then not in its error
    if (p[P_F_TRAIN] > 0.5 and sc[S_IREADY] > 0.5 and sc[S_FFROZEN] < 0.5
            and sc[S_STEP] > r and abs(numerator_sum(iw, r)) >= 0.5 * abs(iw[0])):
        fq = field(buf, off, F_FRQ)
        q = fq[:nb]
        pq = fq[nb:]
        for j in range(nb):
            s = 0.0
            for i in range(r + 1):
                s += iw[i] * hist[i * nb + j]
            q[j] = s
        w = field(buf, off, F_FRW)
        err = fb / p[P_I_YSCALE] - arx_predict(iw, field(buf, off, F_IU), field(buf, off, F_IY), r)
        for j in range(nb):
            err -= w[j] * q[j]
        if rls_step(w, field(buf, off, F_FRP), nb, q, pq, nb, err, 1.0 - p[P_DT] / p[P_F_RTAU],
                    nb * p[P_F_RP0], p[P_WMAX]):
            training = 1.0
        else:
            sc[S_FFROZEN] = 1.0
            flags |= FLAG_FRICTION
    for i in range(r, 0, -1):
        for j in range(nb):
            hist[i * nb + j] = hist[(i - 1) * nb + j]
    friction_basis(buf, off, p, rel, hist[:nb])
    friction_advance(buf, off, p, rel)
    return training, flags


def steady_curve(p, weights, rates) -> np.ndarray:
    """The curve with ``weights`` (the signals ``friction_w*``) while sliding steadily at each
    of ``rates`` (rad/s; the pre-sliding states at the rate's sign), in command units: the
    friction as an input, ``u_friction = -`` this. ``p`` is the axis' :class:`AxisParams`."""
    offsets, size = field_offsets([p])
    off = offsets[0]
    buf = np.zeros(size)
    row = param_row(p, 1e-3)
    z = buf[off[F_FRZ]:off[F_FRZ + 1]]
    phi = np.zeros(FRICTION_BASIS)
    w = np.asarray(weights, dtype=np.float64)
    out = np.empty(len(rates))
    for i, v in enumerate(np.asarray(rates, dtype=np.float64)):
        z[:] = np.sign(v)
        friction_basis(buf, off, row, float(v), phi)
        out[i] = w @ phi
    return out
