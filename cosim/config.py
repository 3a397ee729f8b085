"""Scenario configs: TOML in, a validated and fully resolved dict out.

The schema is documented in docs/config.md. Every error is a :class:`cosim.errors.ConfigError`
naming the dotted key path, what was expected and what was found; unknown keys get a
did-you-mean. Checks that need the plant (FMU variables, causalities, types, controller defaults
taken from the FMU's start values) are made by :mod:`cosim.scenario`, also before anything runs.

Sections: ``[simulation]``, ``[plant]`` (with ``[plant.parameters]`` and
``[plant.mapping.<axis>]``), ``[hil]`` (passed to the board factory unvalidated),
``[controller]`` with ``[controller.<axis>]`` and nested block tables (``[controller.elevation.
tuner] eta = 0.025`` -> ``AxisParams.tuner_eta``), ``[command.<axis>]``, ``[[events]]``,
``[recording]`` and ``[metrics]``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from cosim.errors import ConfigError
from cosim.tomlio import apply_overrides, load_toml
from cosim.validation import (
    check_keys,
    check_like,
    did_you_mean,
    get_bool,
    get_number,
    get_str,
    get_table,
    join_path,
    type_name,
)

AXES = ("elevation", "traverse")
#: AxisParams field prefixes that become nested tables
BLOCKS = ("pid", "unbalance", "tuner", "ident", "emulator", "friction", "ff", "supervisor",
          "health")
MODES = ("stab", "nonstab")
SHAPES = ("zero", "constant", "sinus", "block", "sawtooth")
MAPPING_KEYS = ("u", "feedback", "gyro", "rel_rate", "accel", "hull_rate", "friction_torque")
#: controller options an event may change mid-run, if the controller does not list its own
#: (controller.OPTION_NAMES)
CONTROLLER_OPTIONS = ("tuner_train", "tuner_enabled", "ident_train", "friction_enabled",
                      "friction_train", "ff_enabled", "supervisor_enabled")

#: pseudo-option of controller events: fix the PID gains at the tuner's current values (the
#: thesis' "fixed PID parameters" of 6.2.1): pid_kp/ki/kd := current gains, tuner_enabled off
FREEZE_GAINS = "freeze_gains"

#: defaults of [plant.mapping.<axis>] for the built-in plant; feedback depends on the mode
DEFAULT_MAPPING = {
    "elevation": {"u": "u_el", "gyro": "gyro_el", "rel_rate": "rel_rate_el",
                  "accel": "accel_el", "hull_rate": "hull_rate_el"},
    "traverse": {"u": "u_tr", "gyro": "gyro_tr", "rel_rate": "rel_rate_tr",
                 "accel": 0.0, "hull_rate": "hull_rate_tr"},
}
#: controller parameters that default to the plant's start values, per axis
PLANT_DEFAULTS = {
    "elevation": {"torque_max_nm": "max_torque_el_nm", "unbalance_mass_kg": "gun_mass_kg",
                  "unbalance_cog_m": "gun_cog_m"},
    "traverse": {"torque_max_nm": "max_torque_tr_nm"},
}
DEG = math.pi / 180.0


# --------------------------------------------------------------------------------------------
# controller parameters


def controller_options() -> tuple[str, ...]:
    """Options ``MultiAxisController.set_option`` accepts (events may change them)."""
    try:
        from controller import OPTION_NAMES
    except ImportError:  # pragma: no cover - older controller packages
        return CONTROLLER_OPTIONS
    return tuple(OPTION_NAMES)


def axis_param_fields() -> dict[str, dataclasses.Field]:
    from controller.params import AxisParams

    return {f.name: f for f in dataclasses.fields(AxisParams)}


def base_axis_params(axis: str):
    from controller.params import AxisParams

    return AxisParams.elevation() if axis == "elevation" else AxisParams.traverse()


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


# --------------------------------------------------------------------------------------------
# sections


def _simulation(cfg: dict) -> dict:
    t = get_table(cfg, "simulation", "", required=True)
    check_keys(t, ("stop_time_s", "rate_hz", "seed", "out_dir", "start_time_s"), "simulation")
    return {
        "stop_time_s": get_number(t, "stop_time_s", "simulation", exclusive_min=True, minimum=0),
        "rate_hz": get_number(t, "rate_hz", "simulation", 1000.0, minimum=0, exclusive_min=True),
        "seed": get_number(t, "seed", "simulation", 0, minimum=0, integer=True),
        "out_dir": get_str(t, "out_dir", "simulation", None),
        "start_time_s": get_number(t, "start_time_s", "simulation", 0.0),
    }


def _plant(cfg: dict, axes: list[str], modes: dict[str, str], base_dir: Path | None) -> dict:
    uses_fmu = "hil" not in cfg
    t = get_table(cfg, "plant", "")
    check_keys(t, ("kind", "fmu", "fmi_version", "parameters", "mapping", "instance_name"),
               "plant")
    out: dict[str, Any] = {"kind": get_str(t, "kind", "plant", "fmu")}
    fmu = get_str(t, "fmu", "plant", "builtin")
    if fmu != "builtin":
        p = Path(fmu).expanduser()
        if not p.is_absolute() and base_dir is not None:
            p = (base_dir / p).resolve()
        if uses_fmu and out_kind_is_fmu(t) and not p.is_file():
            raise ConfigError("plant.fmu", f"expected 'builtin' or the path of an .fmu file, "
                              f"found {t['fmu']!r}: no such file")
        fmu = str(p)
    out["fmu"] = fmu
    out["fmi_version"] = get_number(t, "fmi_version", "plant", 2, integer=True)
    if out["fmi_version"] not in (2, 3):
        raise ConfigError("plant.fmi_version", f"expected 2 or 3, found {out['fmi_version']}")
    if "instance_name" in t:
        out["instance_name"] = get_str(t, "instance_name", "plant")
    params = get_table(t, "parameters", "plant")
    for k, v in params.items():
        if not isinstance(v, bool | int | float | str):
            raise ConfigError(f"plant.parameters.{k}",
                              f"expected a number, boolean or string, found {type_name(v)}")
    out["parameters"] = dict(params)
    mapping = get_table(t, "mapping", "plant")
    check_keys(mapping, AXES, "plant.mapping")
    resolved: dict[str, dict] = {}
    for axis in axes:
        m = get_table(mapping, axis, "plant.mapping")
        p = f"plant.mapping.{axis}"
        check_keys(m, MAPPING_KEYS, p)
        r = dict(DEFAULT_MAPPING[axis])
        r["feedback"] = r["gyro"] if modes[axis] == "stab" else r["rel_rate"]
        explicit_feedback = "feedback" in m
        for k, v in m.items():
            if isinstance(v, bool) or not isinstance(v, str | int | float):
                raise ConfigError(join_path(p, k), "expected an FMU variable name (string) or a "
                                  f"constant (number), found {type_name(v)}")
            if k == "u" and not isinstance(v, str):
                raise ConfigError(join_path(p, k), f"expected an FMU input name, found "
                                  f"{type_name(v)}")
            r[k] = float(v) if not isinstance(v, str) else v
        if not explicit_feedback:
            r["feedback"] = r["gyro"] if modes[axis] == "stab" else r["rel_rate"]
        resolved[axis] = r
    out["mapping"] = resolved
    return out


def out_kind_is_fmu(t: dict) -> bool:
    return t.get("kind", "fmu") == "fmu"


def _controller(cfg: dict) -> tuple[dict, list[str], dict[str, str]]:
    t = get_table(cfg, "controller", "")
    check_keys(t, list(AXES) + ["freeze_gains_at_s"], "controller")
    axes = []
    out: dict[str, Any] = {}
    modes = {}
    if "freeze_gains_at_s" in t:
        out["freeze_gains_at_s"] = get_number(t, "freeze_gains_at_s", "controller", minimum=0)
    for axis in AXES:
        if axis not in t:
            continue
        a = get_table(t, axis, "controller")
        p = f"controller.{axis}"
        enabled = get_bool(a, "enabled", p, True)
        mode = get_str(a, "mode", p, "stab", choices=MODES)
        overrides = parse_axis_params(a, axis, p)
        out[axis] = {"enabled": enabled, "mode": mode, "overrides": overrides}
        if enabled:
            axes.append(axis)
            modes[axis] = mode
    if not axes:
        raise ConfigError("controller", "no axis enabled: expected a [controller.elevation] "
                          "and/or [controller.traverse] table")
    return out, axes, modes


_COMMAND_KEYS = ("shape", "amplitude_dps", "offset_dps", "frequency_hz", "phase_deg",
                 "duty", "start_s", "stop_s", "rate_limit_dps2")


def _command(cfg: dict, axes: list[str]) -> dict:
    t = get_table(cfg, "command", "")
    check_keys(t, AXES, "command")
    out = {}
    for axis in AXES:
        if axis in t and axis not in axes:
            raise ConfigError(f"command.{axis}", f"axis {axis!r} is not enabled in [controller]")
    for axis in axes:
        c = get_table(t, axis, "command")
        p = f"command.{axis}"
        check_keys(c, _COMMAND_KEYS, p)
        r = {
            "shape": get_str(c, "shape", p, "zero", choices=SHAPES),
            "amplitude_dps": get_number(c, "amplitude_dps", p, 0.0),
            "offset_dps": get_number(c, "offset_dps", p, 0.0),
            "frequency_hz": get_number(c, "frequency_hz", p, 0.1, minimum=0),
            "phase_deg": get_number(c, "phase_deg", p, 0.0),
            "duty": get_number(c, "duty", p, 0.5, minimum=0, maximum=1),
            "start_s": get_number(c, "start_s", p, 0.0, minimum=0),
            "stop_s": get_number(c, "stop_s", p, None) if "stop_s" in c else None,
            "rate_limit_dps2": get_number(c, "rate_limit_dps2", p, 240.0, minimum=0),
        }
        if r["shape"] in ("sinus", "block", "sawtooth") and not r["frequency_hz"] > 0:
            raise ConfigError(f"{p}.frequency_hz",
                              f"expected a number > 0 for shape {r['shape']!r}, found 0")
        out[axis] = r
    return out


_EVENT_KEYS = ("time_s", "plant", "controller", "value", "ramp_s", "name")
_RESOLVED_EVENT_KEYS = ("axis", "option")  # written into resolved configs, recomputed


def _events(cfg: dict, axes: list[str], stop: float) -> list[dict]:
    if "events" not in cfg:
        return []
    ev = cfg["events"]
    if not isinstance(ev, list):
        raise ConfigError("events", f"expected an array of tables ([[events]]), found "
                          f"{type_name(ev)}")
    out = []
    for i, e in enumerate(ev):
        p = f"events[{i}]"
        if not isinstance(e, dict):
            raise ConfigError(p, f"expected a table, found {type_name(e)}")
        check_keys(e, _EVENT_KEYS + _RESOLVED_EVENT_KEYS, p)
        time_s = get_number(e, "time_s", p, minimum=0)  # events after the stop never fire
        has_plant, has_ctrl = "plant" in e, "controller" in e
        if has_plant == has_ctrl:
            raise ConfigError(p, "expected exactly one of 'plant' (an FMU input or tunable "
                              "parameter) or 'controller' ('<axis>.<option>')")
        if "value" not in e:
            raise ConfigError(f"{p}.value", "missing key: expected the value to set")
        r: dict[str, Any] = {"time_s": time_s, "name": get_str(e, "name", p, None)}
        v = e["value"]
        if has_plant:
            r["plant"] = get_str(e, "plant", p)
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ConfigError(f"{p}.value", f"expected a number, found {type_name(v)}")
            r["value"] = float(v)
            r["ramp_s"] = get_number(e, "ramp_s", p, 0.0, minimum=0)
        else:
            target = get_str(e, "controller", p)
            if "ramp_s" in e:
                raise ConfigError(f"{p}.ramp_s", "only plant events can ramp")
            axis, _, option = target.partition(".")
            if axis not in AXES:
                raise ConfigError(f"{p}.controller", f"expected '<axis>.<option>' with axis "
                                  f"one of {', '.join(AXES)}, found {target!r}"
                                  f"{did_you_mean(axis, AXES)}")
            if axis not in axes:
                raise ConfigError(f"{p}.controller", f"axis {axis!r} is not enabled")
            options = (*controller_options(), FREEZE_GAINS)
            if option not in options:
                raise ConfigError(f"{p}.controller", f"expected an option, one of "
                                  f"{', '.join(options)}; found {option!r}"
                                  f"{did_you_mean(option, options)}")
            if option == FREEZE_GAINS:
                if v is not True:
                    raise ConfigError(f"{p}.value", f"expected true (freeze the gains), found "
                                      f"{type_name(v)}")
            else:
                default = getattr(base_axis_params(axis), option)
                v = check_like(v, default, f"{p}.value")
            r.update(controller=target, axis=axis, option=option, value=v)
        out.append(r)
    return out


def _recording(cfg: dict) -> dict:
    t = get_table(cfg, "recording", "")
    p = "recording"
    check_keys(t, ("every", "flush_interval_s", "csv", "mat", "plots", "signals"), p)
    sig = t.get("signals", ["*"])
    if not isinstance(sig, list) or not all(isinstance(s, str) for s in sig):
        raise ConfigError(f"{p}.signals", f"expected an array of name patterns, found "
                          f"{type_name(sig)}")
    return {
        "every": get_number(t, "every", p, 1, minimum=1, integer=True),
        "flush_interval_s": get_number(t, "flush_interval_s", p, 1.0, minimum=0,
                                       exclusive_min=True),
        "csv": get_bool(t, "csv", p, True),
        "mat": get_bool(t, "mat", p, True),
        "plots": get_bool(t, "plots", p, True),
        "signals": list(sig),
    }


def _metrics(cfg: dict, stop: float) -> dict:
    t = get_table(cfg, "metrics", "")
    p = "metrics"
    check_keys(t, ("windows", "last_fraction", "settle_s"), p)
    wins = t.get("windows", [])
    if not isinstance(wins, list):
        raise ConfigError(f"{p}.windows", f"expected an array of tables, found "
                          f"{type_name(wins)}")
    out_w = []
    for i, w in enumerate(wins):
        wp = f"{p}.windows[{i}]"
        if not isinstance(w, dict):
            raise ConfigError(wp, f"expected a table, found {type_name(w)}")
        check_keys(w, ("name", "start_s", "stop_s"), wp)
        start = get_number(w, "start_s", wp, 0.0, minimum=0)
        end = get_number(w, "stop_s", wp, stop, minimum=0)
        if not end > start:
            raise ConfigError(f"{wp}.stop_s", f"expected > start_s ({start:g}), found {end:g}")
        out_w.append({"name": get_str(w, "name", wp), "start_s": start, "stop_s": end})
    return {
        "windows": out_w,
        "last_fraction": get_number(t, "last_fraction", p, 0.25, minimum=0, exclusive_min=True,
                                    maximum=1),
        "settle_s": get_number(t, "settle_s", p, 0.0, minimum=0),
    }


TOP_KEYS = ("title", "description", "simulation", "plant", "hil", "controller", "command",
            "events", "recording", "metrics")
#: keys a resolved config (config.resolved.toml) adds; accepted and recomputed, so that a run
#: can be repeated from its run directory
RESOLVED_KEYS = ("axes", "source")


def validate(cfg: dict, base_dir: str | Path | None = None) -> dict:
    """Validate a parsed config and return it resolved (every default filled in).

    Parameters
    ----------
    cfg : dict
        Parsed TOML.
    base_dir : path, optional
        Directory relative FMU paths are resolved against (the config file's).
    """
    if not isinstance(cfg, dict):
        raise ConfigError("", "expected a TOML document")
    check_keys(cfg, TOP_KEYS + RESOLVED_KEYS, "")
    base = Path(base_dir) if base_dir is not None else None
    sim = _simulation(cfg)
    ctrl, axes, modes = _controller(cfg)
    out: dict[str, Any] = {}
    for k in ("title", "description"):
        if k in cfg:
            out[k] = get_str(cfg, k, "")
    out["simulation"] = sim
    out["plant"] = _plant(cfg, axes, modes, base)
    if "hil" in cfg:
        out["hil"] = get_table(cfg, "hil", "")
        if "board" not in out["hil"]:
            raise ConfigError("hil.board", "missing key: expected the board name (e.g. "
                              "'virtual')")
    out["controller"] = ctrl
    out["command"] = _command(cfg, axes)
    events = _events(cfg, axes, sim["stop_time_s"])
    if "freeze_gains_at_s" in ctrl:
        for axis in axes:
            events.append({"time_s": ctrl["freeze_gains_at_s"], "name": "freeze gains",
                           "controller": f"{axis}.{FREEZE_GAINS}", "axis": axis,
                           "option": FREEZE_GAINS, "value": True})
    events.sort(key=lambda e: e["time_s"])  # stable: same-time events keep their order
    out["events"] = events
    out["recording"] = _recording(cfg)
    out["metrics"] = _metrics(cfg, sim["stop_time_s"])
    out["axes"] = axes
    return out


def load(path: str | Path, overrides: Iterable[str] = (), stop_time: float | None = None
         ) -> dict:
    """Read, override (``--set``, ``--stop-time``) and validate a scenario file."""
    path = Path(path)
    cfg = load_toml(path)
    cfg = apply_overrides(cfg, overrides)
    if stop_time is not None:
        cfg.setdefault("simulation", {})
        if not isinstance(cfg["simulation"], dict):
            raise ConfigError("simulation", "expected a table")
        cfg["simulation"]["stop_time_s"] = stop_time
    resolved = validate(cfg, base_dir=path.parent)
    resolved["source"] = {"file": path.name, "stem": path.stem,
                          "overrides": list(overrides or ())}
    return resolved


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
