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

import copy
import dataclasses
import math
import re
import tomllib
from collections.abc import Iterable
from difflib import get_close_matches
from pathlib import Path
from typing import Any

from cosim.errors import ConfigError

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
# small helpers


def did_you_mean(key: str, candidates: Iterable[str]) -> str:
    close = get_close_matches(key, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _type_name(v: Any) -> str:
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, int):
        return f"integer {v}"
    if isinstance(v, float):
        return f"number {v:g}"
    if isinstance(v, str):
        return f"string {v!r}"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an array"
    return type(v).__name__


def _join(path: str, key: str | int) -> str:
    return f"{path}[{key}]" if isinstance(key, int) else (f"{path}.{key}" if path else key)


def check_keys(table: dict, allowed: Iterable[str], path: str) -> None:
    allowed = list(allowed)
    for key in table:
        if key not in allowed:
            raise ConfigError(
                _join(path, key),
                f"unknown key{did_you_mean(key, allowed)}; expected one of: "
                + ", ".join(sorted(allowed)),
            )


def get_table(cfg: dict, key: str, path: str, required: bool = False) -> dict:
    if key not in cfg:
        if required:
            raise ConfigError(_join(path, key), "missing table: expected a table")
        return {}
    v = cfg[key]
    if not isinstance(v, dict):
        raise ConfigError(_join(path, key), f"expected a table, found {_type_name(v)}")
    return v


_MISSING = object()


def get_number(t: dict, key: str, path: str, default: Any = _MISSING, *, minimum=None,
               exclusive_min: bool = False, maximum=None, integer: bool = False):
    p = _join(path, key)
    if key not in t:
        if default is _MISSING:
            kind = "an integer" if integer else "a number"
            raise ConfigError(p, f"missing key: expected {kind}")
        return default
    v = t[key]
    kind = "an integer" if integer else "a number"
    if isinstance(v, bool) or not isinstance(v, int | float) or (integer and
                                                                  not isinstance(v, int)):
        raise ConfigError(p, f"expected {kind}, found {_type_name(v)}")
    if not integer:
        v = float(v)
        if not math.isfinite(v):
            raise ConfigError(p, f"expected a finite number, found {v}")
    if minimum is not None:
        if exclusive_min and not v > minimum:
            raise ConfigError(p, f"expected {kind} > {minimum:g}, found {v:g}")
        if not exclusive_min and not v >= minimum:
            raise ConfigError(p, f"expected {kind} >= {minimum:g}, found {v:g}")
    if maximum is not None and v > maximum:
        raise ConfigError(p, f"expected {kind} <= {maximum:g}, found {v:g}")
    return v


def get_bool(t: dict, key: str, path: str, default: Any = _MISSING) -> bool:
    p = _join(path, key)
    if key not in t:
        if default is _MISSING:
            raise ConfigError(p, "missing key: expected a boolean")
        return default
    v = t[key]
    if not isinstance(v, bool):
        raise ConfigError(p, f"expected a boolean (true/false), found {_type_name(v)}")
    return v


def get_str(t: dict, key: str, path: str, default: Any = _MISSING, choices=None) -> str:
    p = _join(path, key)
    if key not in t:
        if default is _MISSING:
            raise ConfigError(p, "missing key: expected a string")
        return default
    v = t[key]
    if not isinstance(v, str):
        raise ConfigError(p, f"expected a string, found {_type_name(v)}")
    if choices is not None and v not in choices:
        raise ConfigError(
            p, f"expected one of {', '.join(repr(c) for c in choices)}, found {v!r}"
            f"{did_you_mean(v, choices)}"
        )
    return v


# --------------------------------------------------------------------------------------------
# loading and overrides


def load_toml(path: str | Path) -> dict:
    """Parse a TOML file; syntax errors become ConfigError with the line and column."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("", f"config file {str(path)!r} not found") from None
    except OSError as exc:
        raise ConfigError("", f"cannot read config file {str(path)!r}: {exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("", f"{path.name}: invalid TOML: {exc}") from None


def parse_override(item: str) -> tuple[list[str | int], Any]:
    """``"a.b.c=value"`` -> (["a", "b", "c"], value); the value is read as TOML, else string."""
    if "=" not in item:
        raise ConfigError("--set", f"expected key.path=value, found {item!r}")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key or not re.fullmatch(r"[A-Za-z0-9_\-.\[\]]+", key):
        raise ConfigError("--set", f"expected a dotted key path before '=', found {key!r}")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    parts: list[str | int] = []
    for part in re.split(r"\.|\[|\]", key):
        if part == "":
            continue
        parts.append(int(part) if part.isdigit() else part)
    return parts, value


def apply_overrides(cfg: dict, overrides: Iterable[str]) -> dict:
    """Apply ``--set key.path=value`` items (list items by index: ``events.0.value=3``)."""
    cfg = copy.deepcopy(cfg)
    for item in overrides or ():
        parts, value = parse_override(item)
        node: Any = cfg
        path = ""
        for part in parts[:-1]:
            path = _join(path, part)
            if isinstance(node, list):
                if not isinstance(part, int) or part >= len(node):
                    raise ConfigError(path, f"--set: no list item {part!r}")
                node = node[part]
            else:
                if isinstance(part, int):
                    raise ConfigError(path, "--set: not a list")
                node = node.setdefault(part, {})
                if not isinstance(node, dict | list):
                    raise ConfigError(path, f"--set: expected a table, found {_type_name(node)}")
        last = parts[-1]
        if isinstance(node, list):
            if not isinstance(last, int) or last >= len(node):
                raise ConfigError(_join(path, last), "--set: no such list item")
        node[last] = value
    return cfg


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


def _check_param_value(name: str, value: Any, default: Any, path: str) -> Any:
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(path, f"expected a boolean, found {_type_name(value)}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(path, f"expected an integer, found {_type_name(value)}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(path, f"expected a number, found {_type_name(value)}")
        if not math.isfinite(float(value)):
            raise ConfigError(path, f"expected a finite number, found {value}")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(path, f"expected a string, found {_type_name(value)}")
        return value
    if isinstance(default, tuple | list):
        if not isinstance(value, list):
            raise ConfigError(path, f"expected an array, found {_type_name(value)}")
        return tuple(value)
    return value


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
        p = _join(path, key)
        if key in ("enabled", "mode", "from_plant"):  # from_plant: written by resolved configs
            continue
        if key in BLOCKS:
            if not isinstance(value, dict):
                raise ConfigError(p, f"expected a table of {key} parameters, found "
                                     f"{_type_name(value)}")
            check_keys(value, sorted(by_block[key]), p)
            for sub, v in value.items():
                name = f"{key}_{sub}"
                out[name] = _check_param_value(name, v, getattr(base, name), _join(p, sub))
        else:  # axis-level field (torque_max_nm, sign_dydu) or a flat block field
            out[key] = _check_param_value(key, value, getattr(base, key), p)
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
                              f"expected a number, boolean or string, found {_type_name(v)}")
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
                raise ConfigError(_join(p, k), "expected an FMU variable name (string) or a "
                                  f"constant (number), found {_type_name(v)}")
            if k == "u" and not isinstance(v, str):
                raise ConfigError(_join(p, k), f"expected an FMU input name, found "
                                  f"{_type_name(v)}")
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
                          f"{_type_name(ev)}")
    out = []
    for i, e in enumerate(ev):
        p = f"events[{i}]"
        if not isinstance(e, dict):
            raise ConfigError(p, f"expected a table, found {_type_name(e)}")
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
                raise ConfigError(f"{p}.value", f"expected a number, found {_type_name(v)}")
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
                                      f"{_type_name(v)}")
            else:
                default = getattr(base_axis_params(axis), option)
                v = _check_param_value(option, v, default, f"{p}.value")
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
                          f"{_type_name(sig)}")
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
                          f"{_type_name(wins)}")
    out_w = []
    for i, w in enumerate(wins):
        wp = f"{p}.windows[{i}]"
        if not isinstance(w, dict):
            raise ConfigError(wp, f"expected a table, found {_type_name(w)}")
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


# --------------------------------------------------------------------------------------------
# TOML output (the resolved config is written as TOML; tomllib only reads)


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else '"' + k.replace('"', '\\"') + '"'


def toml_value(v: Any) -> str:
    """One value in TOML syntax (also the form `--set` takes)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {toml_value(x)}" for k, x in v.items()
                               if x is not None) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps_toml(data: dict) -> str:
    """Serialize nested dicts/lists/scalars to TOML (None values are omitted)."""
    lines: list[str] = []

    def table(d: dict, prefix: str) -> None:
        scalars = [(k, v) for k, v in d.items() if v is not None and not isinstance(v, dict)
                   and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))]
        subs = [(k, v) for k, v in d.items() if isinstance(v, dict)]
        arrays = [(k, v) for k, v in d.items() if isinstance(v, list) and v
                  and all(isinstance(x, dict) for x in v)]
        if prefix and (scalars or not (subs or arrays)):
            lines.append(f"\n[{prefix}]")
        for k, v in scalars:
            lines.append(f"{_toml_key(k)} = {toml_value(v)}")
        for k, v in subs:
            table(v, f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k))
        for k, v in arrays:
            name = f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k)
            for item in v:
                lines.append(f"\n[[{name}]]")
                for ik, iv in item.items():
                    if iv is not None:
                        lines.append(f"{_toml_key(ik)} = {toml_value(iv)}")

    table(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"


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
