"""Per-axis controller parameters: every entry of thesis Tables 7-9 plus block switches.

Field names are flat, ``<block>_<param>``, with blocks ``pid``, ``unbalance``, ``tuner``,
``ident``, ``emulator``, ``friction``, ``ff`` (disturbance feed-forward), ``dob``
(disturbance observer), ``supervisor`` and ``health``. Each field carries its unit and meaning
in ``dataclasses.fields(...)[i].metadata`` (keys ``unit`` and ``doc``). Rates are in rad/s,
torques in N·m, the actuator command ``u`` is a normalized torque demand in [-1, 1] (fraction
of ``torque_max_nm``).

``AxisParams.elevation()`` and ``AxisParams.traverse()`` return the thesis defaults (Tables 7,
8, 9); override with ``dataclasses.replace``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

__all__ = ["DEG", "DOB_MODELS", "FRICTION_ESTIMATORS", "AxisParams", "ParamError"]

DEG = math.pi / 180.0

#: ``dob_model`` choices, in the order of their code in the parameter row
DOB_MODELS = ("nominal", "identified")
#: ``friction_estimator`` choices, in the order of their code in the parameter row
FRICTION_ESTIMATORS = ("network", "rls")


class ParamError(ValueError):
    """A parameter outside its range; ``field`` names the :class:`AxisParams` field."""

    def __init__(self, field_name: str, message: str):
        self.field = field_name
        self.message = message
        super().__init__(f"AxisParams.{field_name}: {message}")


def _f(default, unit: str, doc: str):
    return field(default=default, metadata={"unit": unit, "doc": doc})


@dataclass(frozen=True)
class AxisParams:
    """Parameters of one stabilization axis (thesis Figure 3.1, Tables 7-9).

    See the module docstring for units; each field's ``metadata`` has ``unit`` and ``doc``.
    """

    # --- plant scaling and sign -------------------------------------------------------------
    torque_max_nm: float = _f(10000.0, "N·m", "torque that u = 1 commands (actuator range)")
    sign_dydu: float = _f(
        1.0, "-", "sign(dy(k+1)/du(k)) of eq. 3.15 and eq. 3.40; +1 if wired right"
    )

    # --- discrete PID (eq. 3.1) -------------------------------------------------------------
    pid_kp: float = _f(2.0, "1/(rad/s)", "fixed proportional gain used when the tuner is off")
    pid_ki: float = _f(0.1, "1/(rad/s)", "fixed integral gain (per sample) when the tuner is off")
    pid_kd: float = _f(0.0, "1/(rad/s)", "fixed derivative gain (per sample) when tuner is off")
    pid_gain_unit: float = _f(
        1.0, "1/(rad/s)", "command per (rad/s of error x unit gain): the gains of Table 7 are "
        "applied as K * pid_gain_unit (1: error in rad/s, command normalized)"
    )
    pid_u_min: float = _f(-1.0, "-", "lower actuator limit of the command u")
    pid_u_max: float = _f(1.0, "-", "upper actuator limit of the command u")
    pid_filter_enabled: bool = _f(
        False, "-", "pass the PID's output through the section pid_filter_b*/a* before it is "
        "added to the other contributions (a notch or lead of the model-based design)"
    )
    pid_filter_b0: float = _f(1.0, "-", "section numerator b0 of (b0 + b1/z + b2/z^2)")
    pid_filter_b1: float = _f(0.0, "-", "section numerator b1")
    pid_filter_b2: float = _f(0.0, "-", "section numerator b2")
    pid_filter_a1: float = _f(0.0, "-", "section denominator a1 of (1 + a1/z + a2/z^2)")
    pid_filter_a2: float = _f(0.0, "-", "section denominator a2")

    # --- unbalance compensation (eq. 3.2) ---------------------------------------------------
    unbalance_enabled: bool = _f(True, "-", "add u_unb = m*l*a_m/torque_max (eq. 3.2)")
    unbalance_mass_kg: float = _f(2200.0, "kg", "gun mass m of eq. 3.2")
    unbalance_cog_m: float = _f(0.12, "m", "COR-COG distance l along the line of sight, eq. 3.2")

    # --- neural PID tuner (section 3.2, Table 7) --------------------------------------------
    tuner_enabled: bool = _f(True, "-", "gains from the neural tuner (else pid_kp/ki/kd)")
    tuner_train: bool = _f(True, "-", "back-propagation on; False freezes the weights")
    tuner_inputs: int = _f(10, "-", "input neurons = taps of the error delay line (Table 7)")
    tuner_hidden: int = _f(20, "-", "tanh neurons of the single hidden layer (Table 7)")
    tuner_eta: float = _f(0.025, "-", "learning rate eta of eq. 3.16 and eq. 3.23 (Table 7)")
    tuner_alpha: float = _f(0.4, "-", "momentum alpha of eq. 3.16 and eq. 3.23 (Table 7)")
    tuner_kp_min: float = _f(0.0, "1/(rad/s)", "proportional gain lower limit (Table 7)")
    tuner_kp_max: float = _f(5.0, "1/(rad/s)", "proportional gain upper limit (Table 7)")
    tuner_ki_min: float = _f(0.0, "1/(rad/s)", "integral gain lower limit (Table 7)")
    tuner_ki_max: float = _f(0.5, "1/(rad/s)", "integral gain upper limit (Table 7)")
    tuner_kd_min: float = _f(0.0, "1/(rad/s)", "derivative gain lower limit (Table 7)")
    tuner_kd_max: float = _f(1.0, "1/(rad/s)", "derivative gain upper limit (Table 7)")
    tuner_init_range: float = _f(0.001, "-", "initial weights/biases uniform in +-this (Table 7)")
    tuner_error_limit: float = _f(
        0.05, "rad/s", "maximum allowable error (3.2.2): inputs are e/(2*limit), updates e/limit"
    )
    tuner_range_gradient: bool = _f(
        True, "-", "keep the gain ranges in du/dout (chain rule through K = K_min + range*out), "
        "relative to the range of Ki"
    )
    tuner_lambda: float = _f(0.95, "-", "forgetting term of the error sum, eq. 3.25")
    tuner_threshold: float = _f(
        0.015, "rad/s", "train while |forgetting sum of errors| exceeds this (5.1.1)"
    )

    # --- neural linear system identifier (section 3.3.1, Table 8) ---------------------------
    ident_enabled: bool = _f(True, "-", "run the ARX identifier")
    ident_train: bool = _f(True, "-", "LMS training on (only above the activation speed)")
    ident_order: int = _f(10, "-", "ARX order r of eq. 3.27 (Table 8)")
    ident_eta: float = _f(0.03, "-", "LMS learning rate eta of eq. 3.31 (Table 8)")
    ident_alpha: float = _f(0.4, "-", "momentum term of the LMS update (Table 8)")
    ident_activation_speed: float = _f(
        1.0 * DEG, "rad/s", "train only for |relative rate| above this (Table 8: 1 deg/s)"
    )
    ident_y_scale: float = _f(0.05, "rad/s", "rate that the model's output y is divided by")
    ident_friction_term: bool = _f(
        True, "-", "add an offset regressor sign(relative rate) to eq. 3.27 (the constant Coulomb "
        "torque while sliding); the emulator runs without it"
    )
    ident_leakage: float = _f(
        0.1, "-", "ridge weight on the taps beyond first order (a_1..a_r, b_2..b_r) in the "
        "LMS (0 = plain eq. 3.31)"
    )
    ident_algorithm: str = _f(
        "lms", "-", "training rule of the ARX weights: 'lms' (eq. 3.31 with momentum, the "
        "thesis), 'nlms' (normalized LMS, step ident_nlms_mu) or 'rls' (recursive least "
        "squares with forgetting ident_rls_lambda)"
    )
    ident_nlms_mu: float = _f(0.05, "-", "normalized LMS step (0 < mu < 2), 'nlms' only")
    ident_rls_lambda: float = _f(
        0.9995, "-", "directional forgetting factor of the RLS (memory dt/(1 - lambda) along "
        "the excited directions), 'rls' only"
    )
    ident_rls_p0: float = _f(
        1e8, "-", "initial RLS covariance of a_0, b_1 and the offset weight (its inverse is a "
        "ridge on them: large, so that it does not bias them), 'rls' only"
    )
    ident_rls_p0_high: float = _f(
        1e8, "-", "initial RLS covariance of the taps beyond first order (a_1..a_r, b_2..b_r): "
        "its inverse is a ridge towards the first-order model, kept along the directions the "
        "data do not excite (1: noise-free LuGre traverse at 10 km/h), 'rls' only"
    )
    ident_rls_trace_max: float = _f(
        1e12, "-", "bound on trace(P): no information forgotten while it is reached, 'rls'"
    )
    ident_lambda: float = _f(0.99, "-", "forgetting term of the |identification error| sum")
    ident_ready_threshold: float = _f(
        1.0, "rad/s", "identifier ready when the forgetting sum of |error| falls below this"
    )
    ident_ready_min_train_s: float = _f(
        5.0, "s", "and when it has trained at least this long (the sum starts at zero)"
    )

    # --- virtual linear emulator (section 3.3.1) --------------------------------------------
    emulator_enabled: bool = _f(True, "-", "run the emulator once the identifier is ready")
    emulator_y_limit: float = _f(
        2.0, "rad/s", "an emulator output beyond this re-synchronises the emulator (guard)"
    )

    # --- neural friction compensator (section 3.3.2, Table 9) -------------------------------
    friction_enabled: bool = _f(True, "-", "apply the compensation (and allow its training)")
    friction_train: bool = _f(True, "-", "back-propagation on (only below the activation speed)")
    friction_inputs: int = _f(15, "-", "taps of the relative-rate delay line (Table 9)")
    friction_hidden: int = _f(3, "-", "tanh neurons of the hidden layer (Table 9)")
    friction_eta: float = _f(0.003, "-", "learning rate eta of eq. 3.48 (Table 9)")
    friction_alpha: float = _f(0.4, "-", "momentum alpha of eq. 3.48 (Table 9)")
    friction_gain: float = _f(0.4, "-", "output gain: estimate = gain*tanh(.) (Table 9)")
    friction_init_range: float = _f(1e-4, "-", "initial weights uniform in +-this (Table 9)")
    friction_activation_speed: float = _f(
        1.0 * DEG, "rad/s", "train only for |relative rate| below this (Table 9: 1 deg/s)"
    )
    friction_speed_scale: float = _f(
        0.5 * DEG, "rad/s", "relative rate that the network inputs are divided by"
    )
    friction_input_clip: float = _f(
        1.0 * DEG, "rad/s", "relative rate at which the network inputs saturate (the edge of "
        "the training region: the network is not evaluated outside what it learns)"
    )
    friction_guard: bool = _f(
        False, "-", "apply the compensation through a gain judged on the identified model "
        "(off: the thesis' compensator, applied in full); assumes ident_algorithm 'rls'"
    )
    friction_guard_hold: bool = _f(
        False, "-", "hold the guard's gain where it is (it neither rises nor falls): with "
        "friction_train off, the compensation frozen whole (the freeze events)"
    )
    friction_guard_tau_s: float = _f(
        20.0, "s", "forgetting time of the guard's sums (how long an effect is judged over)"
    )
    friction_guard_hp_s: float = _f(
        1.0, "s", "leak time of the guard's pointing errors (slower drifts are not judged)"
    )
    friction_guard_slew: float = _f(
        0.1, "1/s", "fastest rise of the guard's gain (it falls at once)"
    )
    friction_guard_level: float = _f(
        1.0, "-", "with the guard, the compensation is clamped to this times the Coulomb level "
        "the identifier's offset weight gives (inf: no clamp; needs ident_friction_term)"
    )
    friction_guard_z: float = _f(
        0.5, "-", "the guard applies the least-squares gain less this many standard errors "
        "(from the fit's residual; 0: the raw ratio)"
    )
    friction_guard_seed: bool = _f(
        True, "-", "with the guard, add the identifier's Coulomb friction (its offset weight as "
        "an input, w_off / sum a_i) times tanh(relative rate / friction_guard_seed_speed) to the "
        "network's output, which then learns only the rest (needs ident_friction_term)"
    )
    friction_guard_seed_speed: float = _f(
        0.5 * DEG, "rad/s", "relative rate that the seed's tanh is divided by: its shape, "
        "sharper than the network's input scale where the friction law switches sharply"
    )
    friction_estimator: str = _f(
        "network", "-", "what learns the friction: 'network' (the thesis' network, trained on "
        "e~) or 'rls' (a curve linear in its parameters, fitted by RLS to the identifier's "
        "one-step error through the identified numerator: it learns whenever the identifier "
        "is ready, applied or not, while the model keeps the input's lasting effect: |sum a| >= "
        "|a_0| / 2, e.g. the RLS with ident_rls_p0_high 1)"
    )
    friction_rls_tau_s: float = _f(
        10.0, "s", "forgetting time of the 'rls' curve (directional: only along the basis "
        "functions the data excite)"
    )
    friction_rls_p0: float = _f(
        1e4, "-", "initial covariance of the 'rls' curve (its inverse is a ridge towards no "
        "friction)"
    )
    friction_rls_step_speed: float = _f(
        0.1 * DEG, "rad/s", "the 'rls' curve's Coulomb step is tanh(relative rate / this)"
    )
    friction_rls_presliding_rad: float = _f(
        1e-4, "rad", "the 'rls' curve's pre-sliding states switch over a travel of 1 and 10 x "
        "this (a bristle law's pre-sliding: the plant's LuGre default is 0.1 mrad)"
    )

    # --- disturbance feed-forward (thesis section 2.2, second generation) -------------------
    ff_enabled: bool = _f(False, "-", "feed the measured hull rate forward (off by default)")
    ff_gain: float = _f(1.0, "1/(rad/s)", "u_ff = -ff_gain * hull_rate")
    ff_from_model: bool = _f(
        False, "-", "set the gain from the identified model instead of ff_gain: the gain that "
        "cancels the bearing's viscous path from the hull rate at low frequency, "
        "(1 + sum b)/(ident_y_scale * sum a); 0 until the identifier is ready"
    )

    # --- disturbance observer (beyond the thesis, docs/controller.md) ----------------------
    dob_enabled: bool = _f(False, "-", "subtract the observer's input-equivalent disturbance")
    dob_model: str = _f(
        "nominal", "-", "plant model of the observer: 'nominal' (rigid body dob_inertia_kgm2 "
        "driven by torque_max_nm, one sample of delay) or 'identified' (the ARX identifier's "
        "current model once it is ready, the nominal one before)"
    )
    dob_inertia_kgm2: float = _f(
        3400.0, "kg·m²", "axis inertia of the nominal model (default: the plant's j_*_kgm2)"
    )
    dob_cutoff_hz: float = _f(40.0, "Hz", "cutoff of each first-order section of the Q filter")
    dob_order: int = _f(1, "-", "first-order sections of the Q filter (binomial low-pass)")
    dob_limit: float = _f(
        0.3, "-", "bound on |u_dob|, command units: a wrong model cannot push harder"
    )

    # --- gain supervisor hook ----------------------------------------------------------------
    supervisor_enabled: bool = _f(False, "-", "call controller.supervisor.GainSupervisor")
    supervisor_rate_hz: float = _f(10.0, "Hz", "how often the supervisor checks the gains")
    supervisor_gain_margin_db: float = _f(6.0, "dB", "required (upward) gain margin")
    supervisor_phase_margin_deg: float = _f(45.0, "deg", "required phase margin")
    supervisor_max_ms: float = _f(
        math.inf, "-", "largest allowed sensitivity peak max|1/(1 + L)| on the frequency grid "
        "(inf: no limit)"
    )
    supervisor_min_scale: float = _f(
        1e-3, "-", "smallest factor the supervisor applies to the gains (the end of its ladder "
        "1, 1/2, 1/4, ...)"
    )
    supervisor_model_pole_tol: float = _f(
        1e-3, "-", "an identified model with an open-loop pole beyond radius 1 + this is not "
        "used (an integrating axis identifies a pole at about 1)"
    )

    # --- health guards ------------------------------------------------------------------------
    health_weight_max: float = _f(
        1e6, "-", "a weight beyond this magnitude counts as diverged (network frozen)"
    )

    def __post_init__(self) -> None:
        # sizes: the upper bounds keep the state within memory (a network of 1000 x 1000)
        for name, hi in (("tuner_inputs", 1000), ("tuner_hidden", 1000), ("ident_order", 100),
                         ("friction_inputs", 1000), ("friction_hidden", 1000), ("dob_order", 8)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or not 1 <= v <= hi:
                raise ParamError(name, f"expected an integer in [1, {hi}], got {v!r}")
        for lo_name, hi_name in (("tuner_kp_min", "tuner_kp_max"), ("tuner_ki_min", "tuner_ki_max"),
                                 ("tuner_kd_min", "tuner_kd_max"), ("pid_u_min", "pid_u_max")):
            if not getattr(self, lo_name) <= getattr(self, hi_name):
                raise ParamError(lo_name, f"must not exceed {hi_name}")
        for name in ("torque_max_nm", "tuner_error_limit", "ident_y_scale",
                     "friction_speed_scale", "friction_input_clip", "supervisor_rate_hz",
                     "dob_inertia_kgm2", "dob_cutoff_hz", "friction_guard_tau_s",
                     "friction_guard_hp_s", "friction_guard_slew", "friction_guard_level",
                     "friction_guard_seed_speed", "friction_rls_tau_s", "friction_rls_p0",
                     "friction_rls_presliding_rad", "friction_rls_step_speed"):
            if not getattr(self, name) > 0:
                raise ParamError(name, f"expected > 0, got {getattr(self, name)!r}")
        if not self.friction_guard_z >= 0.0:
            raise ParamError("friction_guard_z", f"expected >= 0, got {self.friction_guard_z!r}")
        if not 0.0 < self.supervisor_min_scale < 1.0:
            raise ParamError("supervisor_min_scale", "expected in (0, 1), got "
                             f"{self.supervisor_min_scale!r}")
        if not self.supervisor_max_ms >= 1.0:
            raise ParamError("supervisor_max_ms", "expected >= 1 (a sensitivity peak "
                             f"is at least 1) or inf, got {self.supervisor_max_ms!r}")
        if not self.supervisor_model_pole_tol >= 0.0:
            raise ParamError("supervisor_model_pole_tol", "expected >= 0, got "
                             f"{self.supervisor_model_pole_tol!r}")
        from .estimators import ALGORITHMS

        if self.ident_algorithm not in ALGORITHMS:
            raise ParamError("ident_algorithm", f"expected one of {ALGORITHMS}, got "
                             f"{self.ident_algorithm!r}")
        if not 0.0 < self.ident_rls_lambda <= 1.0:
            raise ParamError("ident_rls_lambda", "expected in (0, 1], got "
                             f"{self.ident_rls_lambda!r}")
        if not 0.0 < self.ident_nlms_mu < 2.0:
            raise ParamError("ident_nlms_mu", "expected in (0, 2), got "
                             f"{self.ident_nlms_mu!r}")
        for name in ("ident_rls_p0", "ident_rls_p0_high", "ident_rls_trace_max"):
            if not getattr(self, name) > 0:
                raise ParamError(name, f"expected > 0, got {getattr(self, name)!r}")
        if not 0.0 <= self.supervisor_gain_margin_db <= 60.0:
            raise ParamError("supervisor_gain_margin_db", "expected in [0, 60] dB, got "
                             f"{self.supervisor_gain_margin_db!r}")
        if not 0.0 <= self.supervisor_phase_margin_deg < 180.0:
            raise ParamError("supervisor_phase_margin_deg", "expected in [0, 180) deg, got "
                             f"{self.supervisor_phase_margin_deg!r}")
        if self.friction_estimator not in FRICTION_ESTIMATORS:
            raise ParamError("friction_estimator", f"expected one of {FRICTION_ESTIMATORS}, got "
                             f"{self.friction_estimator!r}")
        if self.dob_model not in DOB_MODELS:
            raise ParamError("dob_model", f"expected one of {DOB_MODELS}, got {self.dob_model!r}")
        if not 0.0 <= self.dob_limit <= self.pid_u_max - self.pid_u_min:
            raise ParamError("dob_limit", "expected between 0 and the actuator range "
                             f"pid_u_max - pid_u_min, got {self.dob_limit!r}")
        if self.pid_filter_enabled and not (abs(self.pid_filter_a2) < 1.0 and
                                            abs(self.pid_filter_a1) < 1.0 + self.pid_filter_a2):
            raise ParamError("pid_filter_a1", "the section's poles must lie inside the unit "
                             f"circle (|a2| < 1, |a1| < 1 + a2), got a1 {self.pid_filter_a1!r}, "
                             f"a2 {self.pid_filter_a2!r}")
        if self.sign_dydu not in (1.0, -1.0):
            raise ParamError("sign_dydu", f"expected +1 or -1, got {self.sign_dydu!r}")

    @classmethod
    def elevation(cls, **overrides) -> AxisParams:
        """Thesis defaults for the elevation axis (Tables 7-9: Kp 0-5, friction gain 0.4)."""
        return dataclasses.replace(cls(), **overrides)

    @classmethod
    def traverse(cls, **overrides) -> AxisParams:
        """Thesis defaults for the traverse axis (Kp 0-10, friction gain 0.6, no unbalance)."""
        base = cls(
            torque_max_nm=40000.0,
            dob_inertia_kgm2=25000.0,
            tuner_kp_max=10.0,
            friction_gain=0.6,
            unbalance_enabled=False,
            unbalance_mass_kg=0.0,
            unbalance_cog_m=0.0,
        )
        return dataclasses.replace(base, **overrides)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of all fields, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))
