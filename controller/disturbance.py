"""Disturbance rejection from a plant model, beyond the thesis: the disturbance observer and
the model-set hull-rate feed-forward gain, compiled blocks.

**Disturbance observer** (``dob_*``). The rate plant as the controller sees it, in the ARX form
of eq. 3.27 with the input-equivalent disturbance ``d`` added to the command:
``A(q^-1) y(k) = q^-1 B(q^-1) (u(k) + d(k))``, ``A = 1 + b_1 q^-1 + ... + b_r q^-r``,
``B = a_0 + a_1 q^-1 + ... + a_r q^-r`` (``y`` in rad/s, ``u`` in command units, one sample of
transport delay). The equation error ``eps(k) = A y(k) - q^-1 B u(k)`` is then
``q^-1 B d(k)``: known from measured data alone, and causal (``y(k)`` is measured before
``u(k)`` is computed). The estimate is

    d^(k) = Q(q) eps(k) / B(1),        u_dob(k) = -clip(d^(k), +-dob_limit),

with ``Q`` a unit-gain binomial low-pass (``dob_order`` first-order sections of cutoff
``dob_cutoff_hz``). On the model itself ``d^ = Q q^-1 B~ d`` with ``B~ = B / B(1)``: this is
the classic observer ``Q' [P^-1 y - u]`` with ``Q' = Q q^-1 B~``, where only the static gain of
``B`` is inverted: the delay and the zeros of ``B`` (minimum-phase or not) stay in ``Q'``, so
``Q' P^-1 = Q A / B(1)`` is proper and nothing unstable is inverted. ``Q'`` has unit gain at
low frequency, so a step disturbance is rejected without error in the steady state (the plant
input is ``u_c + (1 - Q') d``). On a plant ``P (1 + D)``, ``D`` the model error, the inner loop
is ``u (1 + Q' D) = u_c - Q' (1 + D) d``: stable while ``|Q' D| < 1``, e.g. for any gain error
within a factor 2 (``|Q| <= 1``); a model of the wrong sign (``D = -2``) makes it positive
feedback, which ``dob_limit`` bounds.

The model (``dob_model``): ``"nominal"``, the rigid body ``A = 1 - q^-1``,
``B = sign_dydu * torque_max_nm * dt / dob_inertia_kgm2``; or ``"identified"``, the identifier's
current ``a_0..a_r``, ``b_1..b_r`` (in its units: ``y / ident_y_scale``) once it is ready and its
gain ``B(1)`` has the sign of ``sign_dydu`` and at least a tenth of the nominal magnitude, the
nominal model otherwise. The model's input is the applied command minus the unbalance
compensation, as the identifier's (the compensation cancels the unbalance torque: counted as
an input, the observer would cancel it twice).

**Model-set feed-forward** (``ff_from_model``). The bearing's viscous torque ``-c (w - h)``
(``w`` the gyro rate, ``h`` the hull rate) is in the model's pole: discretised,
``y(k) = p y(k-1) + g u(k-1) + (1 - p) h(k-1)`` with ``1 - p = A(1)`` and ``g = B(1)``, so the
hull rate drives the axis through the same ``A(1)`` that damps it. ``u_ff = -K h`` with
``K = A(1) / B(1)`` (= ``c / torque_max`` on the model) cancels that path at low frequency
(and at every frequency, the path being a constant gain); ``K`` follows the identified model
at every step, ``0`` until the identifier is ready or when the model's gain has the wrong sign
or its pole is unstable (``A(1) < 0``).
"""

from __future__ import annotations

import math

from numba import njit

from .identifier import numerator_sum
from .layout import (
    BLOCK_JIT,
    F_DQ,
    F_DU,
    F_DY,
    F_IW,
    FLAG_DOB,
    P_D_FC,
    P_D_J,
    P_D_LIM,
    P_D_MODEL,
    P_D_N,
    P_DT,
    P_FF_GAIN,
    P_FF_MODEL,
    P_I_ON,
    P_I_R,
    P_I_YSCALE,
    P_SIGN,
    P_TMAX,
    S_IREADY,
    field,
)
from .low_level import clip, shift_in

__all__ = ["MIN_MODEL_GAIN", "dob_command", "dob_record", "ff_gain", "model_gains",
           "nominal_gain"]

#: the observer uses the identified model only while its gain ``B(1)`` is at least this
#: fraction of the nominal one (a model that has lost the input would make ``1 / B(1)`` huge)
MIN_MODEL_GAIN = 0.1


@njit(cache=True)
def nominal_gain(p):
    """``B(1)`` of the nominal rigid-body model: rad/s per unit command per sample."""
    return p[P_SIGN] * p[P_TMAX] * p[P_DT] / p[P_D_J]


@njit(cache=True)
def model_gains(w, r, yscale):
    """``(B(1), A(1))`` of the identified ARX model ``w = (a_0..a_r, b_1..b_r, ...)``, ``B`` in
    rad/s per unit command (the identifier's output is ``y / yscale``)."""
    bsum = numerator_sum(w, r)
    asum = 1.0
    for i in range(r):
        asum += w[r + 1 + i]
    return bsum * yscale, asum


@njit(**BLOCK_JIT)
def dob_command(buf, off, p, sc, y, k, flags):
    """The observer's command ``u_dob(k)`` from ``y(k)`` and the inputs up to ``u(k-1)``;
    returns ``(u_dob, flags)`` (see the module docstring). No estimate until the histories are
    full; a non-finite estimate restarts the Q filter (flag 64)."""
    r = int(p[P_I_R])
    du = field(buf, off, F_DU)
    dy = field(buf, off, F_DY)
    dq = field(buf, off, F_DQ)
    n = int(p[P_D_N])
    g = nominal_gain(p)
    raw = (y - dy[0] - g * du[0]) / g
    if p[P_D_MODEL] > 0.5 and p[P_I_ON] > 0.5 and sc[S_IREADY] > 0.5:
        iw = field(buf, off, F_IW)
        ys = p[P_I_YSCALE]
        gm, _ = model_gains(iw, r, ys)
        if gm * g > 0.0 and abs(gm) >= MIN_MODEL_GAIN * abs(g):
            eps = y
            for i in range(r):
                eps += iw[r + 1 + i] * dy[i]
            for i in range(r + 1):
                eps -= ys * iw[i] * du[i]
            raw = eps / gm
    if k < r + 1:
        return -dq[n - 1], flags  # histories not yet full: no estimate
    if not math.isfinite(raw):
        for i in range(n):
            dq[i] = 0.0
        return 0.0, flags | FLAG_DOB
    alpha = 1.0 - math.exp(-2.0 * math.pi * p[P_D_FC] * p[P_DT])
    x = raw
    for i in range(n):
        dq[i] += alpha * (x - dq[i])
        x = dq[i]
    lim = p[P_D_LIM]
    return -clip(x, -lim, lim), flags


@njit(**BLOCK_JIT)
def dob_record(buf, off, p, y, u_model):
    """Shift this step's output ``y(k)`` and model input ``u(k)`` into the observer's
    histories."""
    r = int(p[P_I_R])
    shift_in(field(buf, off, F_DU), r + 1, u_model)
    shift_in(field(buf, off, F_DY), r, y)


@njit(**BLOCK_JIT)
def ff_gain(buf, off, p, sc):
    """The feed-forward gain: ``ff_gain``, or with ``ff_from_model`` ``A(1) / B(1)`` of the
    identified model (0 until it is ready, with a gain of the wrong sign or an unstable
    pole)."""
    if p[P_FF_MODEL] < 0.5:
        return p[P_FF_GAIN]
    if p[P_I_ON] < 0.5 or sc[S_IREADY] < 0.5:
        return 0.0
    gm, am = model_gains(field(buf, off, F_IW), int(p[P_I_R]), p[P_I_YSCALE])
    if not (gm * p[P_SIGN] > 0.0 and am >= 0.0):
        return 0.0
    kff = am / gm
    return kff if math.isfinite(kff) else 0.0
