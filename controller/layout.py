"""Layout of one axis' state, parameters and signals: the index tables the compiled step reads.

The per-axis state lives in one flat float64 buffer (so a snapshot is an array copy). Its
fields (``FIELD_NAMES``, indices ``F_*``) are contiguous slices whose bounds the controller
passes per axis as an offset row (:func:`field_offsets`); the scalar field holds the slots
``S_*``. The parameters of an axis are one float64 row (:func:`param_row`, indices ``P_*``);
the signals of a step are one float64 row (``G_*``, then the ARX weights).

The compiled blocks take views of the buffer with :func:`field` and are compiled with
:data:`BLOCK_JIT`, which turns numba's runtime (its reference counting) off for them. Why:
numba counts references to arrays atomically, for every view made and for every array passed
into a function with branches, and its optimiser removes these counts only within simple
code; a step of per-block functions with the counting on measured a quarter slower than the
single function it replaced. The blocks only use arrays their caller owns, never allocate
or return one (numba refuses to compile a block that would, e.g. a slice assignment ``a[:] =
b``: use :func:`controller.low_level.copy_into`), so there is nothing to count. The numerics
they call (:mod:`controller.networks`, :func:`controller.identifier.lms_update`, ...) keep the
runtime and take separate arrays, which lets the compiler vectorise their loops. ``_nrt`` is
numba's switch for its runtime but not among its documented options; should a numba release
drop it, remove it from :data:`BLOCK_JIT` (the results stay the same, the step gets slower).

Adding a parameter the compiled step reads: append its name to ``PARAM_NAMES`` and its index
to the ``P_*`` unpacking (same position). Adding a state field: append to ``FIELD_NAMES``,
``F_*`` and :func:`field_sizes`. Adding a signal: append to ``SIGNAL_NAMES`` and ``G_*``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numba import njit

from .estimators import ALGORITHMS
from .params import DOB_MODELS, FRICTION_ESTIMATORS, AxisParams

__all__ = [
    "BLOCK_JIT", "FIELD_NAMES", "FLAG_EMULATOR", "FLAG_FRICTION", "FLAG_IDENT", "FLAG_MEASUREMENT",
    "FRICTION_BASIS", "FLAG_OUTPUT", "FLAG_TUNER", "INPUT_NAMES", "N_FIELDS", "N_FIXED_SIGNALS",
    "N_PARAMS", "N_SCALARS", "PARAM_NAMES", "SCALAR_NAMES", "SIGNAL_NAMES", "field",
    "field_offsets", "field_sizes",
    "param_row", "signal_names_for",
    # parameter row indices
    "P_TMAX", "P_SIGN", "P_KP", "P_KI", "P_KD", "P_UMIN", "P_UMAX", "P_UNB_ON", "P_UNB_M",
    "P_UNB_L", "P_T_ON", "P_T_TRAIN", "P_T_N", "P_T_H", "P_T_ETA", "P_T_ALPHA", "P_KP_MIN",
    "P_KP_MAX", "P_KI_MIN", "P_KI_MAX", "P_KD_MIN", "P_KD_MAX", "P_T_ELIM", "P_T_LAM",
    "P_T_THR", "P_I_ON", "P_I_TRAIN", "P_I_R", "P_I_ETA", "P_I_ALPHA", "P_I_VACT",
    "P_I_YSCALE", "P_I_LAM", "P_I_THR", "P_I_MINTRAIN", "P_E_ON", "P_E_YLIM", "P_F_ON",
    "P_F_TRAIN", "P_F_N", "P_F_H", "P_F_ETA", "P_F_ALPHA", "P_F_GAIN", "P_F_VACT",
    "P_F_VSCALE", "P_FF_ON", "P_FF_GAIN", "P_WMAX", "P_GUNIT", "P_DT", "P_F_CLIP", "P_I_FTERM",
    "P_I_LEAK", "P_T_RANGE", "P_I_ALG", "P_I_NMU", "P_I_RLAM", "P_I_RTRMAX",
    "P_F_GUARD", "P_F_GTAU", "P_F_GHP", "P_F_GSLEW", "P_F_GLEVEL", "P_F_GZ", "P_F_GSEED",
    "P_F_GSPEED", "P_F_EST", "P_F_RTAU", "P_F_RPRE", "P_F_RP0", "P_F_RSTEP", "P_F_GHOLD",
    "P_PF_ON",
    "P_PF_B0", "P_PF_B1", "P_PF_B2", "P_PF_A1", "P_PF_A2",
    # state fields
    "F_SC", "F_TX", "F_TW1", "F_TB1", "F_TW2", "F_TB2", "F_TDW1", "F_TDB1", "F_TDW2", "F_TDB2",
    "F_TH", "F_TO", "F_TD", "F_IU", "F_IY", "F_IW", "F_IDW", "F_EU", "F_EY", "F_FX", "F_FW1",
    "F_FB1", "F_FW2", "F_FB2", "F_FDW1", "F_FDB1", "F_FDW2", "F_FDB2", "F_FH", "F_FO", "F_FXP",
    "F_FHP", "F_FOP", "F_MLAST", "F_IP", "F_IQ", "F_DU", "F_DY", "F_DQ", "F_FGU",
    "F_FGY", "F_PF", "F_EPF", "F_GPF", "F_FRW", "F_FRP", "F_FRH", "F_FRQ", "F_FRZ",
    # scalar slots
    "S_STEP", "S_E1", "S_E2", "S_UPID", "S_KP", "S_KI", "S_KD", "S_TSUM", "S_TFROZEN", "S_ISUM",
    "S_IFROZEN", "S_ITRAINED", "S_IREADY", "S_ERUN", "S_EU", "S_EE1", "S_EE2", "S_FFROZEN",
    "S_FPREV", "S_FLAGS", "S_U", "S_TPREV", "S_RELP", "S_FGGAIN", "S_FGU", "S_FGE1", "S_FGE2",
    "S_FGTN", "S_FGT1", "S_FGS11", "S_FGSN1", "S_FGSNN", "S_FGFULL", "S_FGAGREE",
    # signal slots
    "G_U", "G_UPID", "G_UUNB", "G_UFRIC", "G_UFF", "G_ERR", "G_KP", "G_KI", "G_KD", "G_GSCALE",
    "G_TSUM", "G_TTRAIN", "G_IY", "G_IERR", "G_ISUM", "G_ITRAIN", "G_IREADY", "G_EY", "G_EU",
    "G_EERR", "G_FEST", "G_FTRAIN", "G_FLAGS", "G_SUPN", "G_UDOB", "G_FFGAIN", "G_FGGAIN",
    "FLAG_DOB",
]

#: numba options of the block functions of the step (see the module docstring)
BLOCK_JIT = {"cache": True, "_nrt": False}

#: basis functions of the "rls" friction curve (controller.friction_curve.friction_basis)
FRICTION_BASIS = 10

#: columns of the measurement matrix passed to the step (one row per axis)
INPUT_NAMES = ("command", "feedback", "rel_rate", "accel", "hull_rate")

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
    "ident_algorithm", "ident_nlms_mu", "ident_rls_lambda", "ident_rls_trace_max",
    "dob_enabled", "dob_model", "dob_inertia_kgm2", "dob_cutoff_hz", "dob_order", "dob_limit",
    "ff_from_model",
    "friction_guard", "friction_guard_tau_s", "friction_guard_hp_s", "friction_guard_slew",
    "friction_guard_level", "friction_guard_z", "friction_guard_seed",
    "pid_filter_enabled", "pid_filter_b0", "pid_filter_b1", "pid_filter_b2", "pid_filter_a1",
    "pid_filter_a2", "friction_guard_seed_speed",
    "friction_estimator", "friction_rls_tau_s", "friction_rls_presliding_rad", "friction_rls_p0",
    "friction_rls_step_speed", "friction_guard_hold",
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
 P_T_RANGE, P_I_ALG, P_I_NMU, P_I_RLAM, P_I_RTRMAX,
 P_D_ON, P_D_MODEL, P_D_J, P_D_FC, P_D_N, P_D_LIM, P_FF_MODEL, P_F_GUARD, P_F_GTAU, P_F_GHP,
 P_F_GSLEW, P_F_GLEVEL, P_F_GZ, P_F_GSEED,
 P_PF_ON, P_PF_B0, P_PF_B1, P_PF_B2, P_PF_A1, P_PF_A2, P_F_GSPEED,
 P_F_EST, P_F_RTAU, P_F_RPRE, P_F_RP0, P_F_RSTEP, P_F_GHOLD) = range(len(PARAM_NAMES))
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
    # identifier alternatives: RLS covariance (flat n x n), scratch regressors (2 x n)
    "i_p", "i_q",
    # disturbance observer: input history u(k-1)..u(k-1-r), output history y(k-1)..y(k-r),
    # the Q filter's sections
    "d_u", "d_y", "d_q",
    # friction guard: input and output histories of the compensation's response loop
    "f_gu", "f_gy",
    # section on the PID output: its two states (transposed direct form II), and those of its
    # copies in the emulator's and the guard's PID copies
    "p_f", "e_pf", "g_pf",
    # friction curve of the "rls" estimator: weights, covariance (flat n x n), the basis'
    # history phi(v(k-1)) .. phi(v(k-1-r)) (row-major, r + 1 rows), scratch regressors (2 x n)
    "f_rw", "f_rp", "f_rh", "f_rq",
    # its pre-sliding states (controller.friction_curve.friction_basis)
    "f_rz",
)
(F_SC, F_TX, F_TW1, F_TB1, F_TW2, F_TB2, F_TDW1, F_TDB1, F_TDW2, F_TDB2, F_TH, F_TO, F_TD,
 F_IU, F_IY, F_IW, F_IDW, F_EU, F_EY,
 F_FX, F_FW1, F_FB1, F_FW2, F_FB2, F_FDW1, F_FDB1, F_FDW2, F_FDB2, F_FH, F_FO, F_FXP, F_FHP,
 F_FOP, F_MLAST, F_IP, F_IQ, F_DU, F_DY, F_DQ, F_FGU, F_FGY,
 F_PF, F_EPF, F_GPF, F_FRW, F_FRP, F_FRH, F_FRQ, F_FRZ) = range(len(FIELD_NAMES))
N_FIELDS = len(FIELD_NAMES)

# ---- scalar slots inside the "scalars" field ---------------------------------------------------
SCALAR_NAMES = (
    "step", "e1", "e2", "u_pid", "kp", "ki", "kd", "tuner_sum", "tuner_frozen", "ident_sum",
    "ident_frozen", "ident_trained_steps", "ident_ready", "emu_running", "emu_u", "emu_e1",
    "emu_e2", "friction_frozen", "friction_have_prev", "health_flags", "u", "tuner_have_prev",
    "rel_prev",
    # friction guard: applied gain, response loop's PID copy (u, e1, e2), leaky pointing errors
    # without compensation and of the full compensation's response, their forgetting sums
    "fguard_gain", "fguard_u", "fguard_e1", "fguard_e2", "fguard_theta_n", "fguard_theta_1",
    "fguard_s11", "fguard_sn1",
    # friction guard: forgetting sum of the squared pointing error without compensation, the
    # full (seeded, clamped) estimate of the step, the forgetting sum of its agreement with
    # the identifier's Coulomb friction while sliding
    "fguard_snn", "fguard_full", "fguard_agree",
)
(S_STEP, S_E1, S_E2, S_UPID, S_KP, S_KI, S_KD, S_TSUM, S_TFROZEN, S_ISUM, S_IFROZEN,
 S_ITRAINED, S_IREADY, S_ERUN, S_EU, S_EE1, S_EE2, S_FFROZEN, S_FPREV, S_FLAGS, S_U,
 S_TPREV, S_RELP, S_FGGAIN, S_FGU, S_FGE1, S_FGE2, S_FGTN, S_FGT1, S_FGS11,
 S_FGSN1, S_FGSNN, S_FGFULL, S_FGAGREE) = range(len(SCALAR_NAMES))
N_SCALARS = len(SCALAR_NAMES)

# ---- health flag bits (latched until reset) --------------------------------------------------
FLAG_MEASUREMENT = 1  # a non-finite measurement was replaced by the last finite one
FLAG_TUNER = 2  # tuner diverged (non-finite or huge weights/gains): frozen at last good state
FLAG_IDENT = 4  # identifier diverged: frozen at last good weights
FLAG_EMULATOR = 8  # emulator left its range: re-synchronised to the real loop
FLAG_FRICTION = 16  # friction network diverged: frozen, compensation kept at last good weights
FLAG_OUTPUT = 32  # the command was non-finite and replaced by 0
FLAG_DOB = 64  # the disturbance observer's estimate was non-finite: its Q filter restarted

# ---- signal slots (fixed part; the ARX coefficients follow) -----------------------------------
SIGNAL_NAMES = (
    "u", "u_pid", "u_unbalance", "u_friction", "u_ff", "error", "kp", "ki", "kd", "gain_scale",
    "tuner_sum", "tuner_training", "ident_y", "ident_error", "ident_sum", "ident_training",
    "ident_ready", "emulator_y", "u_emulator", "emulator_error", "friction_estimate",
    "friction_training", "health_flags", "supervisor_interventions", "u_dob", "ff_gain_applied",
    "friction_guard_gain",
)
(G_U, G_UPID, G_UUNB, G_UFRIC, G_UFF, G_ERR, G_KP, G_KI, G_KD, G_GSCALE, G_TSUM, G_TTRAIN,
 G_IY, G_IERR, G_ISUM, G_ITRAIN, G_IREADY, G_EY, G_EU, G_EERR, G_FEST, G_FTRAIN, G_FLAGS,
 G_SUPN, G_UDOB, G_FFGAIN, G_FGGAIN) = range(len(SIGNAL_NAMES))
N_FIXED_SIGNALS = len(SIGNAL_NAMES)


@njit(cache=True, inline="always")
def field(buf, off, f):
    """View of state field ``f`` of one axis (``off`` = that axis' offset row).

    Inlined into the caller, so that a block compiled without numba's runtime can take views.
    """
    return buf[off[f]:off[f + 1]]


def field_sizes(p: AxisParams) -> list[int]:
    """Number of float64 slots of each state field of an axis, in ``FIELD_NAMES`` order."""
    n, h = p.tuner_inputs, p.tuner_hidden
    r = p.ident_order
    fn, fh = p.friction_inputs, p.friction_hidden
    nb = FRICTION_BASIS if p.friction_estimator == "rls" else 0
    sizes = {
        "scalars": N_SCALARS,
        "t_x": n, "t_w1": h * n, "t_b1": h, "t_w2": 3 * h, "t_b2": 3,
        "t_dw1": h * n, "t_db1": h, "t_dw2": 3 * h, "t_db2": 3, "t_h": h, "t_o": 3, "t_d": 3,
        # ARX weights a_0..a_r, b_1..b_r and the friction offset weight
        "i_u": r + 1, "i_y": r, "i_w": 2 * r + 2, "i_dw": 2 * r + 2,
        "e_u": r + 1, "e_y": r,
        "f_x": fn, "f_w1": fh * fn, "f_b1": fh, "f_w2": fh, "f_b2": 1,
        "f_dw1": fh * fn, "f_db1": fh, "f_dw2": fh, "f_db2": 1, "f_h": fh, "f_o": 1,
        "f_xp": fn, "f_hp": fh, "f_op": 1,
        "m_last": len(INPUT_NAMES),
        "i_p": (2 * r + 2) ** 2 if p.ident_algorithm == "rls" else 0,
        "i_q": 2 * (2 * r + 2) if p.ident_algorithm != "lms" else 0,
        "d_u": r + 1, "d_y": r, "d_q": p.dob_order,
        "f_gu": r + 1 if p.friction_guard else 0, "f_gy": r if p.friction_guard else 0,
        "p_f": 2, "e_pf": 2, "g_pf": 2 if p.friction_guard else 0,
        "f_rw": nb, "f_rp": nb * nb, "f_rh": (r + 1) * nb, "f_rq": 2 * nb, "f_rz": 2 if nb else 0,
    }
    return [sizes[name] for name in FIELD_NAMES]


def field_offsets(axes: list[AxisParams]) -> tuple[np.ndarray, int]:
    """Offset rows of the axes' fields in one buffer, and the buffer's length.

    Row ``i`` has ``N_FIELDS + 1`` entries: field ``f`` of axis ``i`` is
    ``buf[row[f]:row[f + 1]]``; the axes follow each other.
    """
    offsets = np.zeros((len(axes), N_FIELDS + 1), dtype=np.int64)
    pos = 0
    for i, p in enumerate(axes):
        for f, n in enumerate(field_sizes(p)):
            offsets[i, f] = pos
            pos += n
        offsets[i, N_FIELDS] = pos
    return offsets, pos


def param_row(p: AxisParams, dt: float) -> np.ndarray:
    """The float64 parameter row the compiled step reads (order = ``PARAM_NAMES``)."""
    values = dataclasses.asdict(p)
    values["dt"] = dt
    values["ident_algorithm"] = ALGORITHMS.index(p.ident_algorithm)
    values["dob_model"] = DOB_MODELS.index(p.dob_model)
    values["friction_estimator"] = FRICTION_ESTIMATORS.index(p.friction_estimator)
    return np.array([float(values[name]) for name in PARAM_NAMES], dtype=np.float64)


def signal_names_for(p: AxisParams) -> tuple[str, ...]:
    """Names of an axis' signal row: ``SIGNAL_NAMES``, then the ARX weights of its order, then
    with ``friction_estimator = "rls"`` the friction curve's weights
    (:func:`controller.friction_curve.friction_basis`)."""
    r = p.ident_order
    curve = (tuple(f"friction_w{j}" for j in range(FRICTION_BASIS))
             if p.friction_estimator == "rls" else ())
    return (SIGNAL_NAMES + tuple(f"arx_a{i}" for i in range(r + 1))
            + tuple(f"arx_b{i}" for i in range(1, r + 1)) + curve)
