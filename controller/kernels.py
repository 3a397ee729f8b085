"""Numba kernels of the axis controller: one compiled call steps every axis.

The per-axis state lives in one flat float64 buffer; :mod:`controller.core` lays it out and
passes the offsets of each named field (``F_*`` below) per axis, and the parameters as a
float64 row (``P_*`` below). The building blocks (:func:`pid_increment`, :func:`mlp_forward`,
:func:`mlp_update`, :func:`arx_predict`) are small njit functions that the tests call directly.

Order of one axis step ``k`` (thesis Figure 3.1):

1. measurement guard (non-finite inputs are replaced by the last finite value, flagged);
2. error ``e(k) = command - feedback``; forgetting sum (3.25); tuner update with ``e(k)`` as the
   ``e(k+1)`` of the activations stored at ``k-1`` (3.16, 3.23), then the forward pass that gives
   ``Kp, Ki, Kd`` for step ``k``;
3. unbalance (3.2), feed-forward, friction network forward pass (3.44-3.46);
4. PID increment (3.1), clamped so that the total command stays in the actuator range;
5. identifier: one-step prediction, error, forgetting sum, LMS (3.31) above the activation
   speed; readiness; emulator (identified model + PID copy);
6. friction network update with ``e~(k) = u(k) - u~(k)`` on the activations of ``k-1`` (3.48)
   below the activation speed.

Deviations from the thesis and readings of its open points (details: docs/controller.md):

- "N input neurons" = a tapped delay line of N past values (tuner: errors; friction: relative
  rates).
- Tuner inputs are ``e / (2 * 0.05 rad/s)`` (3.2.2); ``e(k+1)`` and the rho factors of
  3.18-3.21 enter the update as ``e / 0.05 rad/s`` (the thesis gives no units; raw rad/s barely
  moves the gains, this reproduces 5.1.1's "Ki final within about 3 s").
- Gains ``K = K_min + (K_max - K_min) * clip(out, 0, 1)``: zero output = lower limit. The
  chain rule through this mapping keeps each gain's range in ``du/dout`` (3.9), expressed
  relative to the range of Ki (``tuner_range_gradient``; Ki's step is as with the range merged
  into eta): on the built-in plant the merged form left Kp at 0.25 after 60 s (elevation) and
  the loop integral-dominated, with the ranges Kp rises within seconds (traverse) to a minute
  (elevation), as 5.1.1 describes. The gradient passes through the clip inwards only: an
  output at or beyond a limit is not pushed further out (projection), so a pinned output
  cannot drift without bound and drag the shared hidden layer.
- Updates at step k+1 use the activations of step k (e(k+1) timing).
- The tuner trains while ``|sum|`` of 3.25 exceeds the threshold.
- Identifier: output = feedback / 0.05 rad/s, input = command minus unbalance compensation,
  ``a_0`` pairs with ``u(k-1)`` (one sample transport delay); the LMS step is bounded by
  ``1 / |q|^2`` when ``2 eta |q|^2 > 1`` (stability on large regressors). Two additions make
  its DC behaviour right in closed loop (``ident_friction_term``, ``ident_leakage``): an offset
  regressor ``sign(v(k-1))`` whose weight is the constant Coulomb torque while sliding (3.3.3:
  "only a constant torque" above the activation speed - 3.27 has no term for it, so the fit
  cancelled u's lasting effect, sum a ~ 0), and a ridge leak on the taps beyond first order
  (``a_1..a_r``, ``b_2..b_r``) so that no pole-zero pair near z = 1 absorbs slow disturbances.
  The emulator runs the model without the offset term.
- Readiness: forgetting sum below the threshold after a minimum training time (the sum starts
  at zero), latched. The emulator starts from the real loop's state and re-synchronises when
  its output leaves ``emulator_y_limit``.
- Friction inputs are ``clip(v, +-friction_input_clip) / friction_speed_scale`` (1 deg/s,
  0.5 deg/s): saturated at the edge of the training region, where Coulomb friction is constant
  anyway, so the network is never evaluated where it does not learn (unclipped, its output at
  3 deg/s drifted to 3.6 x the true friction with the wrong sign); e~ is in command units;
  the update sign is derived for the negated estimate being added (3.48 with its minus sign);
  it trains only while its output is applied and the emulator runs.
- PID state clamped to the room the other contributions leave (no windup); gains applied as
  ``K * gain_scale * pid_gain_unit``.
- Health guards: non-finite measurements replaced by the last finite value; updates producing
  non-finite or huge weights refused (network frozen, flagged); non-finite command -> 0.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# ---- parameter row indices (order = PARAM_NAMES) --------------------------------------------
PARAM_NAMES = (
    "torque_max_nm", "sign_dydu", "pid_kp", "pid_ki", "pid_kd", "pid_u_min", "pid_u_max",
    "unbalance_enabled", "unbalance_mass_kg", "unbalance_cog_m",
    "tuner_enabled", "tuner_train", "tuner_inputs", "tuner_hidden", "tuner_eta", "tuner_alpha",
    "tuner_kp_min", "tuner_kp_max", "tuner_ki_min", "tuner_ki_max", "tuner_kd_min",
    "tuner_kd_max", "tuner_error_limit", "tuner_lambda", "tuner_threshold",
    "ident_enabled", "ident_train", "ident_order", "ident_eta", "ident_alpha",
    "ident_activation_speed", "ident_y_scale", "ident_lambda", "ident_ready_threshold",
    "ident_ready_min_train_s",
    "emulator_enabled", "emulator_y_limit",
    "friction_enabled", "friction_train", "friction_inputs", "friction_hidden", "friction_eta",
    "friction_alpha", "friction_gain", "friction_activation_speed", "friction_speed_scale",
    "ff_enabled", "ff_gain", "health_weight_max", "pid_gain_unit", "dt",
    "friction_input_clip",
    "ident_friction_term", "ident_leakage", "tuner_range_gradient",
)
(P_TMAX, P_SIGN, P_KP, P_KI, P_KD, P_UMIN, P_UMAX,
 P_UNB_ON, P_UNB_M, P_UNB_L,
 P_T_ON, P_T_TRAIN, P_T_N, P_T_H, P_T_ETA, P_T_ALPHA,
 P_KP_MIN, P_KP_MAX, P_KI_MIN, P_KI_MAX, P_KD_MIN, P_KD_MAX, P_T_ELIM, P_T_LAM, P_T_THR,
 P_I_ON, P_I_TRAIN, P_I_R, P_I_ETA, P_I_ALPHA, P_I_VACT, P_I_YSCALE, P_I_LAM, P_I_THR,
 P_I_MINTRAIN,
 P_E_ON, P_E_YLIM,
 P_F_ON, P_F_TRAIN, P_F_N, P_F_H, P_F_ETA, P_F_ALPHA, P_F_GAIN, P_F_VACT, P_F_VSCALE,
 P_FF_ON, P_FF_GAIN, P_WMAX, P_GUNIT, P_DT,
 P_F_CLIP, P_I_FTERM, P_I_LEAK,
 P_T_RANGE) = range(len(PARAM_NAMES))
N_PARAMS = len(PARAM_NAMES)

# ---- state fields (offset table columns) ------------------------------------------------------
FIELD_NAMES = (
    "scalars",
    # tuner: delay line, weights (flat, row-major W[i, j] = W[i*ncols + j]), momentum, activations
    "t_x", "t_w1", "t_b1", "t_w2", "t_b2", "t_dw1", "t_db1", "t_dw2", "t_db2", "t_h", "t_o",
    "t_d",
    # identifier: input history u(k-1)..u(k-1-r), output history y(k-1)..y(k-r), weights
    "i_u", "i_y", "i_w", "i_dw",
    # emulator histories
    "e_u", "e_y",
    # friction network: delay line, weights, momentum, activations of k and of k-1
    "f_x", "f_w1", "f_b1", "f_w2", "f_b2", "f_dw1", "f_db1", "f_dw2", "f_db2", "f_h", "f_o",
    "f_xp", "f_hp", "f_op",
    # last finite measurement
    "m_last",
)
(F_SC, F_TX, F_TW1, F_TB1, F_TW2, F_TB2, F_TDW1, F_TDB1, F_TDW2, F_TDB2, F_TH, F_TO, F_TD,
 F_IU, F_IY, F_IW, F_IDW, F_EU, F_EY,
 F_FX, F_FW1, F_FB1, F_FW2, F_FB2, F_FDW1, F_FDB1, F_FDW2, F_FDB2, F_FH, F_FO, F_FXP, F_FHP,
 F_FOP, F_MLAST) = range(len(FIELD_NAMES))
N_FIELDS = len(FIELD_NAMES)

# ---- scalar slots inside the "scalars" field ---------------------------------------------------
SCALAR_NAMES = (
    "step", "e1", "e2", "u_pid", "kp", "ki", "kd", "tuner_sum", "tuner_frozen", "ident_sum",
    "ident_frozen", "ident_trained_steps", "ident_ready", "emu_running", "emu_u", "emu_e1",
    "emu_e2", "friction_frozen", "friction_have_prev", "health_flags", "u", "tuner_have_prev",
    "rel_prev",
)
(S_STEP, S_E1, S_E2, S_UPID, S_KP, S_KI, S_KD, S_TSUM, S_TFROZEN, S_ISUM, S_IFROZEN,
 S_ITRAINED, S_IREADY, S_ERUN, S_EU, S_EE1, S_EE2, S_FFROZEN, S_FPREV, S_FLAGS, S_U,
 S_TPREV, S_RELP) = range(len(SCALAR_NAMES))
N_SCALARS = len(SCALAR_NAMES)

# ---- health flag bits (latched until reset) --------------------------------------------------
FLAG_MEASUREMENT = 1  # a non-finite measurement was replaced by the last finite one
FLAG_TUNER = 2  # tuner diverged (non-finite or huge weights/gains): frozen at last good state
FLAG_IDENT = 4  # identifier diverged: frozen at last good weights
FLAG_EMULATOR = 8  # emulator left its range: re-synchronised to the real loop
FLAG_FRICTION = 16  # friction network diverged: frozen, compensation kept at last good weights
FLAG_OUTPUT = 32  # the command was non-finite and replaced by 0

# ---- signal slots (fixed part; the ARX coefficients follow) -----------------------------------
SIGNAL_NAMES = (
    "u", "u_pid", "u_unbalance", "u_friction", "u_ff", "error", "kp", "ki", "kd", "gain_scale",
    "tuner_sum", "tuner_training", "ident_y", "ident_error", "ident_sum", "ident_training",
    "ident_ready", "emulator_y", "u_emulator", "emulator_error", "friction_estimate",
    "friction_training", "health_flags", "supervisor_interventions",
)
(G_U, G_UPID, G_UUNB, G_UFRIC, G_UFF, G_ERR, G_KP, G_KI, G_KD, G_GSCALE, G_TSUM, G_TTRAIN,
 G_IY, G_IERR, G_ISUM, G_ITRAIN, G_IREADY, G_EY, G_EU, G_EERR, G_FEST, G_FTRAIN, G_FLAGS,
 G_SUPN) = range(len(SIGNAL_NAMES))
N_FIXED_SIGNALS = len(SIGNAL_NAMES)

_ONE = np.ones(1)  # d f~/d out of the single friction output (eq 3.44)


# ============================================================================================
# building blocks
# ============================================================================================
@njit(cache=True)
def clip(x, lo, hi):
    """Clamp ``x`` into ``[lo, hi]``."""
    return lo if x < lo else (hi if x > hi else x)


@njit(cache=True)
def pid_increment(kp, ki, kd, e, e1, e2):
    """Increment of the incremental PID, eq 3.1: ``u(k) - u(k-1)``."""
    return kp * (e - e1) + ki * e + kd * (e - 2.0 * e1 + e2)


@njit(cache=True)
def shift_in(hist, n, value):
    """Push ``value`` into the first ``n`` slots of a delay line (``hist[0]`` = newest)."""
    for i in range(n - 1, 0, -1):
        hist[i] = hist[i - 1]
    hist[0] = value


@njit(cache=True)
def mlp_forward(x, w1, b1, w2, b2, h, o, nin, nh, nout):
    """Forward pass of a one-hidden-layer tanh network (Figures 3.5 and 3.19).

    ``h[i] = tanh(b1[i] + sum_j w1[i*nin + j] x[j])``,
    ``o[m] = tanh(b2[m] + sum_i w2[m*nh + i] h[i])``.
    """
    for i in range(nh):
        s = b1[i]
        row = i * nin
        for j in range(nin):
            s += w1[row + j] * x[j]
        h[i] = math.tanh(s)
    for m in range(nout):
        s = b2[m]
        row = m * nh
        for i in range(nh):
            s += w2[row + i] * h[i]
        o[m] = math.tanh(s)


@njit(cache=True)
def mlp_update(x, h, o, dout, coef, alpha, w1, b1, w2, b2, dw1, db1, dw2, db2,
               nin, nh, nout, wmax):
    """One back-propagation step with momentum (eqs 3.4, 3.9-3.16, 3.22-3.23, 3.44-3.48).

    Every parameter ``theta`` moves by ``dtheta = coef * d(sum_m dout[m] o[m])/dtheta
    + alpha * dtheta_prev``, with ``x, h, o`` the activations of the forward pass the update
    refers to. The output-layer common term is ``rho_m = dout[m] * (1 - o[m]^2)`` (3.18-3.21,
    3.44) and the hidden one ``rho_i = (sum_m rho_m w2[m, i]) (1 - h[i]^2)`` (3.13, 3.46).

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


@njit(cache=True)
def arx_predict(w, uh, yh, r):
    """ARX prediction of eq 3.27: ``sum_i a_i u[i] - sum_i b_i y[i-1]``.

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
def lms_update(w, dw, uh, yh, r, err, eta, alpha, wmax, q_off=0.0, n_off=0, leak=0.0):
    """LMS step of eq 3.31 with momentum (Table 8): ``w += 2 eta q err + alpha dw_prev``.

    When ``2 eta |q|^2 > 1`` the step ``2 eta`` is replaced by ``1 / |q|^2`` (a normalized-LMS
    bound) so that a large regressor cannot make the update diverge.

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


# ============================================================================================
# the axis step
# ============================================================================================
@njit(cache=True)
def _fld(buf, off, f):
    return buf[off[f]:off[f + 1]]


@njit(cache=True)
def axis_step(buf, off, p, meas, gscale, sig):
    """Advance one axis by one sample; returns the actuator command (see module docstring)."""
    sc = _fld(buf, off, F_SC)
    mlast = _fld(buf, off, F_MLAST)
    flags = int(sc[S_FLAGS])
    k = sc[S_STEP]

    # 1. measurement guard ------------------------------------------------------------------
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
    if not math.isfinite(gscale):
        gscale = 1.0

    sign = p[P_SIGN]
    wmax = p[P_WMAX]
    e = cmd - fb
    e1 = sc[S_E1]
    e2 = sc[S_E2]

    # 2. neural PID tuner -------------------------------------------------------------------
    elim = p[P_T_ELIM]
    sc[S_TSUM] = p[P_T_LAM] * sc[S_TSUM] + e  # eq 3.25
    tuner_training = 0.0
    if p[P_T_ON] > 0.5:
        nin = int(p[P_T_N])
        nh = int(p[P_T_H])
        tx = _fld(buf, off, F_TX)
        tw1 = _fld(buf, off, F_TW1)
        tb1 = _fld(buf, off, F_TB1)
        tw2 = _fld(buf, off, F_TW2)
        tb2 = _fld(buf, off, F_TB2)
        th = _fld(buf, off, F_TH)
        to = _fld(buf, off, F_TO)
        td = _fld(buf, off, F_TD)
        if (p[P_T_TRAIN] > 0.5 and sc[S_TFROZEN] < 0.5 and sc[S_TPREV] > 0.5
                and abs(sc[S_TSUM]) > p[P_T_THR]):
            tuner_training = 1.0
            coef = p[P_T_ETA] * (e / elim) * sign  # eq 3.16: + eta e(k+1) sign(dy/du) rho out
            # projection onto the gain limits: an output at or beyond a limit of its gain is not
            # pushed further out (it may still move back in)
            for m in range(3):
                if (to[m] <= 0.0 and coef * td[m] < 0.0) or (to[m] >= 1.0 and coef * td[m] > 0.0):
                    td[m] = 0.0
            ok = mlp_update(tx, th, to, td, coef, p[P_T_ALPHA], tw1, tb1, tw2, tb2,
                            _fld(buf, off, F_TDW1), _fld(buf, off, F_TDB1),
                            _fld(buf, off, F_TDW2), _fld(buf, off, F_TDB2), nin, nh, 3, wmax)
            if not ok:
                sc[S_TFROZEN] = 1.0
                flags |= FLAG_TUNER
        shift_in(tx, nin, e / (2.0 * elim))  # inputs in about [-0.5, 0.5] (3.2.2)
        td[0] = (e - e1) / elim  # du/dKp, eq 3.18
        td[1] = e / elim  # du/dKi, eq 3.19
        td[2] = (e - 2.0 * e1 + e2) / elim  # du/dKd, eq 3.21
        if p[P_T_RANGE] > 0.5:
            # chain rule through the gain mapping: du/dout_m = (K_max - K_min)_m du/dK_m,
            # relative to the range of Ki (whose step therefore stays as it was)
            rki = p[P_KI_MAX] - p[P_KI_MIN]
            if rki > 0.0:
                td[0] *= (p[P_KP_MAX] - p[P_KP_MIN]) / rki
                td[2] *= (p[P_KD_MAX] - p[P_KD_MIN]) / rki
        mlp_forward(tx, tw1, tb1, tw2, tb2, th, to, nin, nh, 3)
        sc[S_TPREV] = 1.0
        kp = p[P_KP_MIN] + (p[P_KP_MAX] - p[P_KP_MIN]) * clip(to[0], 0.0, 1.0)
        ki = p[P_KI_MIN] + (p[P_KI_MAX] - p[P_KI_MIN]) * clip(to[1], 0.0, 1.0)
        kd = p[P_KD_MIN] + (p[P_KD_MAX] - p[P_KD_MIN]) * clip(to[2], 0.0, 1.0)
        if (math.isfinite(kp) and math.isfinite(ki) and math.isfinite(kd)
                and p[P_KP_MIN] <= kp <= p[P_KP_MAX] and p[P_KI_MIN] <= ki <= p[P_KI_MAX]
                and p[P_KD_MIN] <= kd <= p[P_KD_MAX]):
            sc[S_KP] = kp
            sc[S_KI] = ki
            sc[S_KD] = kd
        else:  # keep the last good gains
            sc[S_TFROZEN] = 1.0
            flags |= FLAG_TUNER
    else:
        sc[S_KP] = p[P_KP]
        sc[S_KI] = p[P_KI]
        sc[S_KD] = p[P_KD]
        sc[S_TPREV] = 0.0
    gunit = gscale * p[P_GUNIT]
    kpa = sc[S_KP] * gunit
    kia = sc[S_KI] * gunit
    kda = sc[S_KD] * gunit

    # 3. unbalance, feed-forward, friction forward pass --------------------------------------
    u_unb = 0.0
    if p[P_UNB_ON] > 0.5:
        u_unb = acc * p[P_UNB_L] * p[P_UNB_M] / p[P_TMAX]  # eq 3.2 in command units
    u_ff = 0.0
    if p[P_FF_ON] > 0.5:
        u_ff = -p[P_FF_GAIN] * hull
    u_fric = 0.0
    f_est = 0.0
    f_on = p[P_F_ON] > 0.5
    fnin = int(p[P_F_N])
    fnh = int(p[P_F_H])
    if f_on:
        fx = _fld(buf, off, F_FX)
        fh = _fld(buf, off, F_FH)
        fo = _fld(buf, off, F_FO)
        # keep the activations of k-1 for the update with e~(k) (step 6)
        _fld(buf, off, F_FXP)[:] = fx
        _fld(buf, off, F_FHP)[:] = fh
        _fld(buf, off, F_FOP)[:] = fo
        # input saturated at the edge of the training region (Coulomb friction is constant
        # beyond it): the network is never evaluated where it was not trained
        vclip = p[P_F_CLIP]
        shift_in(fx, fnin, clip(rel, -vclip, vclip) / p[P_F_VSCALE])
        mlp_forward(fx, _fld(buf, off, F_FW1), _fld(buf, off, F_FB1), _fld(buf, off, F_FW2),
                    _fld(buf, off, F_FB2), fh, fo, fnin, fnh, 1)
        f_est = p[P_F_GAIN] * fo[0]
        u_fric = -f_est  # the negated estimate is added to the command (3.3.2)
    else:
        sc[S_FPREV] = 0.0

    # 4. PID (eq 3.1), clamped so that the total stays in range: no windup --------------------
    umin = p[P_UMIN]
    umax = p[P_UMAX]
    u_add = clip(u_unb + u_ff + u_fric, umin, umax)
    u_pid = clip(sc[S_UPID] + pid_increment(kpa, kia, kda, e, e1, e2), umin - u_add, umax - u_add)
    if not math.isfinite(u_pid):
        u_pid = 0.0
        flags |= FLAG_OUTPUT
    u = clip(u_pid + u_add, umin, umax)
    if not math.isfinite(u):
        u = 0.0
        flags |= FLAG_OUTPUT
    sc[S_UPID] = u_pid
    sc[S_E2] = e1
    sc[S_E1] = e

    # 5. identifier and emulator ---------------------------------------------------------------
    ident_y = 0.0
    ident_err = 0.0
    ident_training = 0.0
    emu_y = 0.0
    emu_err = 0.0
    r = int(p[P_I_R])
    iw = _fld(buf, off, F_IW)
    if p[P_I_ON] > 0.5:
        yscale = p[P_I_YSCALE]
        iu = _fld(buf, off, F_IU)
        iy = _fld(buf, off, F_IY)
        yn = fb / yscale
        pred = arx_predict(iw, iu, iy, r)
        n_off = 0
        q_off = 0.0
        if p[P_I_FTERM] > 0.5:  # constant friction torque while sliding (3.3: "only a
            n_off = 1          # constant torque" at high speeds) -> offset regressor
            q_off = 1.0 if sc[S_RELP] > 0.0 else (-1.0 if sc[S_RELP] < 0.0 else 0.0)
            pred += iw[2 * r + 1] * q_off
        err_n = yn - pred
        ident_y = pred * yscale
        ident_err = err_n * yscale
        sc[S_ISUM] = p[P_I_LAM] * sc[S_ISUM] + abs(ident_err)
        if (p[P_I_TRAIN] > 0.5 and sc[S_IFROZEN] < 0.5 and abs(rel) > p[P_I_VACT]
                and k > r):
            ident_training = 1.0
            ok = lms_update(iw, _fld(buf, off, F_IDW), iu, iy, r, err_n, p[P_I_ETA],
                            p[P_I_ALPHA], wmax, q_off, n_off, p[P_I_LEAK])
            if ok:
                sc[S_ITRAINED] += 1.0
            else:
                sc[S_IFROZEN] = 1.0
                flags |= FLAG_IDENT
        if (sc[S_IREADY] < 0.5 and sc[S_ISUM] < p[P_I_THR]
                and sc[S_ITRAINED] * p[P_DT] >= p[P_I_MINTRAIN]):
            sc[S_IREADY] = 1.0  # latched: the emulator keeps running once started
        # the input the identified model sees: everything but the unbalance compensation
        # (which cancels the unbalance torque) -> histories for the next prediction
        shift_in(iu, r + 1, u - u_unb)
        shift_in(iy, r, yn)
        sc[S_RELP] = rel

        if p[P_E_ON] > 0.5 and sc[S_IREADY] > 0.5:
            eu = _fld(buf, off, F_EU)
            ey = _fld(buf, off, F_EY)
            if sc[S_ERUN] < 0.5:  # start from the real loop's state (3.3: same initial values)
                eu[:] = iu
                ey[:] = iy
                # the step's PID output is the emulator PID's starting point
                sc[S_EU] = u_pid
                sc[S_EE1] = e
                sc[S_EE2] = e1
                sc[S_ERUN] = 1.0
            ypred = arx_predict(iw, eu, ey, r)
            ey_rad = ypred * yscale
            if math.isfinite(ey_rad) and abs(ey_rad) <= p[P_E_YLIM]:
                ee = cmd - ey_rad
                ue = clip(sc[S_EU] + pid_increment(kpa, kia, kda, ee, sc[S_EE1], sc[S_EE2]),
                          umin, umax)
                sc[S_EU] = ue
                sc[S_EE2] = sc[S_EE1]
                sc[S_EE1] = ee
                shift_in(eu, r + 1, ue)
                shift_in(ey, r, ypred)
                emu_y = ey_rad
                emu_err = u_pid - ue  # e~ = u - u~, eq 3.32
            else:  # re-synchronise next step
                sc[S_ERUN] = 0.0
                flags |= FLAG_EMULATOR
        else:
            sc[S_ERUN] = 0.0

    # 6. friction network update (eq 3.48) ----------------------------------------------------
    friction_training = 0.0
    if f_on:
        if (p[P_F_TRAIN] > 0.5 and sc[S_FFROZEN] < 0.5 and sc[S_ERUN] > 0.5
                and sc[S_FPREV] > 0.5 and abs(rel) < p[P_F_VACT]):
            friction_training = 1.0
            coef = -p[P_F_ETA] * emu_err * sign
            ok = mlp_update(_fld(buf, off, F_FXP), _fld(buf, off, F_FHP), _fld(buf, off, F_FOP),
                            _ONE, coef, p[P_F_ALPHA], _fld(buf, off, F_FW1),
                            _fld(buf, off, F_FB1), _fld(buf, off, F_FW2), _fld(buf, off, F_FB2),
                            _fld(buf, off, F_FDW1), _fld(buf, off, F_FDB1),
                            _fld(buf, off, F_FDW2), _fld(buf, off, F_FDB2), fnin, fnh, 1, wmax)
            if not ok:
                sc[S_FFROZEN] = 1.0
                flags |= FLAG_FRICTION
        sc[S_FPREV] = 1.0

    sc[S_FLAGS] = flags
    sc[S_U] = u
    sc[S_STEP] = k + 1.0

    # signals ---------------------------------------------------------------------------------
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
    for i in range(2 * r + 1):
        sig[N_FIXED_SIGNALS + i] = iw[i]
    return u


@njit(cache=True)
def step_all(buf, offsets, params, meas, gain_scale, u_out, signals):
    """Step every axis once: ``u_out[a]`` = command of axis ``a``, ``signals[a]`` its signals."""
    for a in range(params.shape[0]):
        u_out[a] = axis_step(buf, offsets[a], params[a], meas[a], gain_scale[a], signals[a])
