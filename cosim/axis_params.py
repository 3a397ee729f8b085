"""Controller parameters in scenario configs: ``[controller.<axis>]`` and its block tables.

Every field of :class:`controller.AxisParams` can be set, in nested block tables
(``[controller.elevation.tuner] eta = 0.025`` sets ``tuner_eta``); each value is checked
against the field's default type (:func:`cosim.validation.check_like`). Events and the live
page change the options of :data:`controller.OPTION_NAMES` during a run, with the same checks
(:func:`check_controller_option`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from cosim.errors import ConfigError
from cosim.validation import check_keys, check_like, did_you_mean, join_path, type_name

__all__ = ["BLOCKS", "FREEZE", "FREEZE_FRICTION", "FREEZE_GAINS", "FRICTION_RESTART",
           "PLANT_DEFAULTS", "PSEUDO_OPTIONS", "controller_options", "axis_param_fields",
           "base_axis_params", "parse_axis_params", "nest_axis_params", "check_controller_option",
           "axis_params", "restart_refusal"]

#: AxisParams field prefixes that become nested tables
BLOCKS = ("pid", "unbalance", "tuner", "ident", "emulator", "friction", "ff", "dob",
          "supervisor", "health")
#: pseudo-option of controller events: fix the PID gains at the tuner's current values (the
#: thesis' "fixed PID parameters" of 6.2.1): pid_kp/ki/kd := current gains, tuner_enabled off
FREEZE_GAINS = "freeze_gains"
#: pseudo-option of controller events: fix the friction compensation where it is: its curve or
#: network (friction_train off) and the guard's gain (friction_guard_hold on)
FREEZE_FRICTION = "freeze_friction"
#: pseudo-option of controller events: fix everything the axis learns at its current value:
#: the gains (as FREEZE_GAINS), the identified model (ident_train off), the friction
#: compensation (as FREEZE_FRICTION), and the loop designer hands nothing over from then on --
#: the frozen replay of the results page
FREEZE = "freeze"
#: pseudo-option of controller events: the 'rls' friction curve forgets how sure it is (its
#: covariance back to friction_rls_p0 I, its weights kept), so that it fits the loop in force
#: and not the one before (the design's first hand-over, docs/controller.md reading 22)
FRICTION_RESTART = "friction_restart"
PSEUDO_OPTIONS = (FREEZE_GAINS, FREEZE_FRICTION, FREEZE, FRICTION_RESTART)


def restart_refusal(estimator: str) -> str | None:
    """Why a friction restart cannot apply to an axis with this ``friction_estimator``, or
    None (the config's check and the live page's)."""
    if estimator == "rls":
        return None
    return (f"expected friction.estimator = 'rls' (only its curve has a covariance to "
            f"restart), found {estimator!r}")

#: controller parameters that default to the plant's start values, per axis
PLANT_DEFAULTS = {
    "elevation": {"torque_max_nm": "max_torque_el_nm", "unbalance_mass_kg": "gun_mass_kg",
                  "unbalance_cog_m": "gun_cog_m", "dob_inertia_kgm2": "j_el_kgm2"},
    "traverse": {"torque_max_nm": "max_torque_tr_nm", "dob_inertia_kgm2": "j_tr_kgm2"},
}

def controller_options() -> tuple[str, ...]:
    """Options ``MultiAxisController.set_option`` accepts (events may change them)."""
    from controller import OPTION_NAMES

    return tuple(OPTION_NAMES)


def axis_param_fields() -> dict[str, dataclasses.Field]:
    from controller.params import AxisParams

    return {f.name: f for f in dataclasses.fields(AxisParams)}


def base_axis_params(axis: str):
    from controller.params import AxisParams

    return AxisParams.elevation() if axis == "elevation" else AxisParams.traverse()


def axis_params(axis: str, overrides: dict[str, Any], path: str):
    """The axis' :class:`controller.AxisParams` with ``overrides``; a value out of its range is
    a :class:`ConfigError` at its key (``controller.elevation.supervisor.min_scale``)."""
    from controller.params import ParamError

    try:
        return dataclasses.replace(base_axis_params(axis), **overrides)
    except ParamError as exc:
        block, rest = _split_field(exc.field)
        raise ConfigError(join_path(join_path(path, block) if block else path, rest),
                          exc.message) from None


def _split_field(name: str) -> tuple[str | None, str]:
    for b in BLOCKS:
        if name.startswith(b + "_"):
            return b, name[len(b) + 1:]
    return None, name


def parse_axis_params(table: dict, axis: str, path: str) -> dict[str, Any]:
    """Controller overrides of one axis: nested block tables and axis-level fields -> flat dict.

    Returns only the fields the config sets (``{"tuner_eta": 0.025, ...}``).
    """
    fields = axis_param_fields()
    base = base_axis_params(axis)
    by_block: dict[str, set[str]] = {b: set() for b in BLOCKS}
    top: set[str] = set()
    for name in fields:
        b, rest = _split_field(name)
        (by_block[b] if b else top).add(rest if b else name)
    out: dict[str, Any] = {}
    allowed_top = {"enabled", "mode", "from_plant"} | set(BLOCKS) | top
    check_keys(table, allowed_top | set(fields), path)
    for key, value in table.items():
        p = join_path(path, key)
        if key in ("enabled", "mode", "from_plant"):  # from_plant: written by resolved configs
            continue
        if key in BLOCKS:
            if not isinstance(value, dict):
                raise ConfigError(p, f"expected a table of {key} parameters, found "
                                     f"{type_name(value)}")
            check_keys(value, sorted(by_block[key]), p)
            for sub, v in value.items():
                name = f"{key}_{sub}"
                out[name] = check_like(v, getattr(base, name), join_path(p, sub))
        else:  # axis-level field (torque_max_nm, sign_dydu) or a flat block field
            out[key] = check_like(value, getattr(base, key), p)
    return out


def check_controller_option(axis: str, option: str, value: Any, path: str) -> Any:
    """``value`` for the controller option ``option`` of ``axis`` (events, the live page)."""
    options = (*controller_options(), *PSEUDO_OPTIONS)
    if option not in options:
        raise ConfigError(path, f"expected an option, one of {', '.join(options)}; found "
                          f"{option!r}{did_you_mean(option, options)}")
    if option in PSEUDO_OPTIONS:
        if value is not True:
            what = {FREEZE_GAINS: "freeze the gains", FREEZE_FRICTION: "freeze the compensation",
                    FRICTION_RESTART: "restart the friction curve"}.get(
                option, "freeze what the axis learns")
            raise ConfigError(path, f"expected true ({what}), found {type_name(value)}")
        return True
    return check_like(value, getattr(base_axis_params(axis), option), path)


def nest_axis_params(params: dict[str, Any]) -> dict[str, Any]:
    """Flat AxisParams fields -> nested block tables (the config's own layout)."""
    out: dict[str, Any] = {}
    for name, value in params.items():
        b, rest = _split_field(name)
        if isinstance(value, tuple):
            value = list(value)
        if b:
            out.setdefault(b, {})[rest] = value
        else:
            out[name] = value
    return out
