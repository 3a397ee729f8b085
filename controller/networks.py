"""The one-hidden-layer tanh network of the tuner and of the friction compensator, compiled.

Weights are flat row-major arrays: ``w1[i*nin + j]`` joins input ``j`` to hidden neuron
``i``, ``w2[m*nh + i]`` hidden neuron ``i`` to output ``m``. :func:`mlp_forward` is the forward
pass of Figures 3.5 and 3.19, :func:`mlp_update` one back-propagation step with momentum; the
caller supplies the derivative of its objective with respect to each output (``dout``) and
the step size including its sign (``coef``): the tuner's ``du/dout`` of eq. 3.18 to
eq. 3.21, the friction compensator's 1 (eq. 3.44).

Health guard (not in the thesis): an update whose new weights would be non-finite or exceed
``wmax`` in magnitude is refused, the weights are left as they were and the momenta zeroed.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["mlp_forward", "mlp_update"]


@njit(cache=True)
def mlp_forward(x, w1, b1, w2, b2, h, o, nin, nh, nout):
    """Forward pass of a one-hidden-layer tanh network (Figures 3.5 and 3.19).

    ``h[i] = tanh(b1[i] + sum_j w1[i*nin + j] x[j])``,
    ``o[m] = tanh(b2[m] + sum_i w2[m*nh + i] h[i])``.
    """
    _tanh_layer(x, w1, b1, h, nin, nh)
    _tanh_layer(h, w2, b2, o, nh, nout)


@njit(cache=True, inline="always")
def _tanh_layer(x, w, b, out, nin, nout):
    """``out[i] = tanh(b[i] + sum_j w[i*nin + j] x[j])`` for ``i < nout``."""
    for i in range(nout):
        s = b[i]
        row = i * nin
        for j in range(nin):
            s += w[row + j] * x[j]
        out[i] = math.tanh(s)


@njit(cache=True)
def mlp_update(x, h, o, dout, coef, alpha, w1, b1, w2, b2, dw1, db1, dw2, db2,
               nin, nh, nout, wmax):
    """One back-propagation step with momentum.

    Every parameter ``theta`` moves by ``dtheta = coef * d(sum_m dout[m] o[m])/dtheta
    + alpha * dtheta_prev`` (weights: eq. 3.4, eq. 3.14, eq. 3.16, eq. 3.33, eq. 3.47,
    eq. 3.48; biases: eq. 3.22, eq. 3.23), with ``x, h, o`` the activations of the forward
    pass the update refers to; the gradient follows the chain rule of eq. 3.6 from the outputs
    inwards. ``dn/dw = out_j`` (eq. 3.7), ``dn/db = 1`` (eq. 3.24) and
    ``f'(n) = 1 - tanh(n)^2`` (eq. 3.8). The output-layer common term is
    ``rho_m = dout[m] * (1 - o[m]^2)`` (eq. 3.9, eq. 3.44) and the hidden one
    ``rho_i = (sum_m rho_m w2[m, i]) (1 - h[i]^2)`` (eq. 3.10, eq. 3.11, eq. 3.12, eq. 3.13,
    eq. 3.45, eq. 3.46).

    The new momenta are computed first; the weights are committed only if every new weight is
    finite and within ``wmax`` (health guard). Returns True when committed, False when the
    update was refused (weights untouched, momenta zeroed).
    """
    ok = True
    # hidden common terms use the weights before this update (standard back-propagation)
    for i in range(nh):
        back = 0.0
        for m in range(nout):
            back += dout[m] * (1.0 - o[m] * o[m]) * w2[m * nh + i]
        rho_h = back * (1.0 - h[i] * h[i])
        g = coef * rho_h
        d = g + alpha * db1[i]
        db1[i] = d
        nb = b1[i] + d
        if not (abs(nb) <= wmax):
            ok = False
        row = i * nin
        for j in range(nin):
            d = g * x[j] + alpha * dw1[row + j]
            dw1[row + j] = d
            nw = w1[row + j] + d
            if not (abs(nw) <= wmax):
                ok = False
    for m in range(nout):
        g = coef * dout[m] * (1.0 - o[m] * o[m])
        d = g + alpha * db2[m]
        db2[m] = d
        if not (abs(b2[m] + d) <= wmax):
            ok = False
        row = m * nh
        for i in range(nh):
            d = g * h[i] + alpha * dw2[row + i]
            dw2[row + i] = d
            if not (abs(w2[row + i] + d) <= wmax):
                ok = False
    if ok:
        for i in range(nh):
            b1[i] += db1[i]
            row = i * nin
            for j in range(nin):
                w1[row + j] += dw1[row + j]
        for m in range(nout):
            b2[m] += db2[m]
            row = m * nh
            for i in range(nh):
                w2[row + i] += dw2[row + i]
    else:
        dw1[:] = 0.0
        db1[:] = 0.0
        dw2[:] = 0.0
        db2[:] = 0.0
    return ok
