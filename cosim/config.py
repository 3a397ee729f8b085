"""Scenario configs: TOML in, a validated :class:`cosim.scenario_spec.Scenario` out.

The schema is documented in docs/config.md. Every error is a :class:`cosim.errors.ConfigError`
naming the dotted key path, what was expected and what was found; unknown keys get a
did-you-mean. Checks that need the plant (FMU variables, causalities, types, controller defaults
taken from the FMU's start values) are made by :mod:`cosim.scenario`, also before anything runs.

Sections: ``[simulation]``, ``[plant]`` (with ``[plant.parameters]`` and
``[plant.mapping.<axis>]``), ``[hil]`` (passed to the board factory unvalidated),
``[controller]`` with ``[controller.<axis>]`` and nested block tables (``[controller.elevation.
tuner] eta = 0.025`` -> ``AxisParams.tuner_eta``), ``[command.<axis>]``, ``[[events]]``,
``[recording]`` and ``[metrics]``.

Why this module is long: it is the schema, one short parser per section in the order
docs/config.md documents them; the controller parameters (:mod:`cosim.axis_params`), the
checks (:mod:`cosim.validation`) and the TOML I/O (:mod:`cosim.tomlio`) live apart already.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from cosim.axis_params import (
    FREEZE_GAINS,
    FRICTION_RESTART,
    PSEUDO_OPTIONS,
    base_axis_params,
    check_controller_option,
    controller_options,
    parse_axis_params,
    restart_refusal,
)
from cosim.errors import ConfigError
from cosim.scenario_spec import (
    AxisMapping,
    AxisSpec,
    CommandSpec,
    EventSpec,
    MappedSignal,
    MetricsSpec,
    MetricsWindow,
    PlantSpec,
    RecordingSpec,
    Scenario,
    Simulation,
    Source,
)
from cosim.tomlio import apply_overrides, load_toml
from cosim.validation import (
    MISSING,
    check_keys,
    did_you_mean,
    get_bool,
    get_number,
    get_str,
    get_table,
    get_table_array,
    join_path,
    type_name,
)

__all__ = [
    "AXES", "MODES", "SHAPES", "MAPPING_KEYS", "DEFAULT_MAPPING", "DEG", "check_command_value",
    "memory_ceiling_bytes", "TOP_KEYS", "RESOLVED_KEYS", "validate", "load",
]

AXES = ("elevation", "traverse")
MODES = ("stab", "nonstab")
SHAPES = ("zero", "constant", "sinus", "block", "sawtooth")
MAPPING_KEYS = ("u", "feedback", "gyro", "rel_rate", "accel", "hull_rate", "friction_torque")
#: defaults of [plant.mapping.<axis>] for the built-in plant; feedback depends on the mode
DEFAULT_MAPPING = {
    "elevation": {"u": "u_el", "gyro": "gyro_el", "rel_rate": "rel_rate_el",
                  "accel": "accel_el", "hull_rate": "hull_rate_el"},
    "traverse": {"u": "u_tr", "gyro": "gyro_tr", "rel_rate": "rel_rate_tr",
                 "accel": 0.0, "hull_rate": "hull_rate_tr"},
}
DEG = math.pi / 180.0


# --------------------------------------------------------------------------------------------
# sections


def _simulation(cfg: dict) -> Simulation:
    t = get_table(cfg, "simulation", "", required=True)
    p = "simulation"
    check_keys(t, ("stop_time_s", "rate_hz", "seed", "out_dir", "start_time_s"), p)
    return Simulation(
        stop_time_s=get_number(t, "stop_time_s", p, exclusive_min=True, minimum=0),
        rate_hz=get_number(t, "rate_hz", p, 1000.0, minimum=0, exclusive_min=True),
        seed=get_number(t, "seed", p, 0, minimum=0, maximum=2**31 - 1, integer=True),
        out_dir=get_str(t, "out_dir", p, None),
        start_time_s=get_number(t, "start_time_s", p, 0.0),
    )


def _mapped(axis: str, role: str, value: Any, path: str, explicit: bool) -> MappedSignal:
    """One mapping entry: a variable name, a constant, or ``{name, gain, offset}``."""
    if isinstance(value, dict):
        check_keys(value, ("name", "gain", "offset"), path)
        name = get_str(value, "name", path)
        gain = get_number(value, "gain", path, 1.0, nonzero=True)
        offset = get_number(value, "offset", path, 0.0)
        return MappedSignal(role, path, name=name, gain=gain, offset=offset, explicit=explicit)
    if isinstance(value, str):
        return MappedSignal(role, path, name=value, explicit=explicit)
    if role == "u":
        raise ConfigError(path, f"expected a plant input name (or {{name, gain, offset}}), "
                          f"found {type_name(value)}")
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not math.isfinite(float(value)):
        raise ConfigError(path, "expected a plant variable name (string), a constant (finite "
                          f"number) or {{name, gain, offset}}, found {type_name(value)}")
    return MappedSignal(role, path, constant=float(value), explicit=explicit)


def _mapping(t: dict, axes: list[AxisSpec]) -> dict[str, AxisMapping]:
    mapping = get_table(t, "mapping", "plant")
    check_keys(mapping, AXES, "plant.mapping")
    out = {}
    for ax in axes:
        m = get_table(mapping, ax.name, "plant.mapping")
        p = f"plant.mapping.{ax.name}"
        check_keys(m, MAPPING_KEYS, p)
        defaults = dict(DEFAULT_MAPPING[ax.name])
        # feedback follows the axis' mode (the gyro in stab mode) unless it is set
        follow = m.get("gyro" if ax.mode == "stab" else "rel_rate",
                       defaults["gyro" if ax.mode == "stab" else "rel_rate"])
        defaults["feedback"] = follow
        entries = {}
        for role in MAPPING_KEYS:
            if role in m:
                entries[role] = _mapped(ax.name, role, m[role], join_path(p, role), True)
            elif role in defaults:
                # a default that follows another key is reported under the key the user wrote
                src = ("gyro" if ax.mode == "stab" else "rel_rate") if role == "feedback" \
                    else role
                where = join_path(p, src if src in m else role)
                entries[role] = _mapped(ax.name, role, defaults[role], where, False)
        out[ax.name] = AxisMapping(axis=ax.name, **{k: entries.get(k) for k in MAPPING_KEYS})
    return out


def _plant(cfg: dict, axes: list[AxisSpec], base_dir: Path | None) -> PlantSpec:
    t = get_table(cfg, "plant", "")
    if "hil" in cfg:
        check_keys(t, ("kind", "fmu", "fmi_version", "parameters", "mapping",
                       "instance_name"), "plant")
        bench = get_table(cfg, "hil", "")
        board = get_str(bench, "board", "hil")
        return PlantSpec(kind=board, section=dict(bench), path="hil",
                         mapping=_mapping(t, axes))
    kind = get_str(t, "kind", "plant", "fmu")
    section = {k: v for k, v in t.items() if k != "mapping"}
    _check_finite_values(get_table(t, "parameters", "plant"), "plant.parameters")
    if kind == "fmu":
        if "fmu" in t or not ("fmus" in t or "ssp" in t):
            section["fmu"] = _file(t, "fmu", "plant", base_dir, ".fmu")
        if "ssp" in t:
            section["ssp"] = _file(t, "ssp", "plant", base_dir, ".ssp")
        fmus = t.get("fmus")
        if isinstance(fmus, list):  # the system's own checks come with the plant
            section["fmus"] = [dict(f) for f in fmus]
            for i, f in enumerate(section["fmus"]):
                if isinstance(f, dict) and "fmu" in f:
                    f["fmu"] = _file(f, "fmu", f"plant.fmus[{i}]", base_dir, ".fmu")
                if isinstance(f, dict):
                    _check_finite_values(get_table(f, "parameters", f"plant.fmus[{i}]"),
                                         f"plant.fmus[{i}].parameters")
    return PlantSpec(kind=kind, section=section, path="plant", mapping=_mapping(t, axes))


def _file(t: dict, key: str, path: str, base_dir: Path | None, suffix: str) -> str:
    """A file named in the config: ``"builtin"``, or a path relative to the config file (made
    absolute, so the resolved config runs from anywhere)."""
    name = get_str(t, key, path, "builtin" if suffix == ".fmu" else MISSING)
    if suffix == ".fmu" and name == "builtin":
        return name
    p = Path(name).expanduser()
    if not p.is_absolute() and base_dir is not None:
        p = (base_dir / p).resolve()
    if not p.is_file():
        want = "'builtin' or the path of an .fmu file" if suffix == ".fmu" else \
            f"the path of an {suffix} file"
        raise ConfigError(join_path(path, key), f"expected {want}, found {name!r}: no such file")
    return str(p)


def _check_finite_values(table: dict, path: str) -> None:
    """No NaN or inf among plant parameter values (no FMU takes them; arrays included)."""
    for k, v in table.items():
        if isinstance(v, dict):  # a system's [plant.parameters.<instance>]
            _check_finite_values(v, join_path(path, k))
            continue
        items = v if isinstance(v, list) else [v]
        for i, x in enumerate(items):
            if isinstance(x, float) and not math.isfinite(x):
                where = join_path(path, k) if not isinstance(v, list) else \
                    join_path(join_path(path, k), i)
                raise ConfigError(where, f"expected a finite value, found {x}")


#: ``[controller]`` times (s, >= 0; None when not set)
TIMES = ("freeze_gains_at_s", "freeze_after_friction_s", "design_latency_s")
#: what ``freeze_after_friction_s`` freezes: the whole axis, or its friction compensation alone
FREEZE_SCOPES = ("axis", "friction")


def _controller(cfg: dict) -> tuple[list[AxisSpec], list[AxisSpec], dict[str, Any]]:
    t = get_table(cfg, "controller", "")
    check_keys(t, [*AXES, *TIMES, "freeze_scope"], "controller")
    times = {k: get_number(t, k, "controller", minimum=0) if k in t else None for k in TIMES}
    times["freeze_scope"] = get_str(t, "freeze_scope", "controller", "axis",
                                    choices=FREEZE_SCOPES)
    if "freeze_scope" in t and times["freeze_after_friction_s"] is None:
        # a scope without its time freezes nothing: say so rather than run unfrozen
        raise ConfigError("controller.freeze_scope", "has no effect without "
                          "controller.freeze_after_friction_s: set the time, or remove the scope")
    on, off = [], []
    for axis in AXES:
        if axis not in t:
            continue
        a = dict(get_table(t, axis, "controller"))
        p = f"controller.{axis}"
        design = _design(a.pop("design", None), f"{p}.design")
        spec = AxisSpec(name=axis, mode=get_str(a, "mode", p, "stab", choices=MODES),
                        enabled=get_bool(a, "enabled", p, True),
                        overrides=parse_axis_params(a, axis, p), path=p, design=design)
        (on if spec.enabled else off).append(spec)
    if not on:
        raise ConfigError("controller", "no axis enabled: expected a [controller.elevation] "
                          "and/or [controller.traverse] table")
    return on, off, times


#: ``[controller.<axis>.design]`` keys: (minimum, exclusive, maximum) of each number; the
#: maxima keep a design's cost and its grids bounded
_DESIGN_BOUNDS = {"rate_hz": (0.0, True, 100.0), "gm_min_db": (0.0, False, 40.0),
                  "pm_min_deg": (0.0, False, 89.0), "ms_max": (1.0, False, 100.0),
                  "gain_uncertainty": (0.0, False, 0.95), "extra_delay": (0, False, 20),
                  "min_change": (0.0, False, 100.0), "model_pole_tol": (0.0, False, 1.0),
                  "n_grid": (2, False, 41), "n_omega": (50, False, 5000),
                  "tuner_box": (0.0, True, 0.9), "max_hf_gain": (0.0, True, 1e9),
                  "filter_min_gain_db": (0.0, False, 60.0), "ki_corner_min_hz": (0.0, False, 100.0),
                  "judge_s": (0.0, False, 600.0), "hold_models": (0, False, 100)}


#: ``[controller.<axis>.design]`` switches (cosim.loop_designer.DesignSettings)
_DESIGN_SWITCHES = ("friction_on_handover", "friction_restart_on_handover")


def _design(table: Any, path: str) -> dict | None:
    """The model-based loop design of one axis (docs/analysis.md), or None when it is off."""
    if table is None:
        return None
    if not isinstance(table, dict):
        raise ConfigError(path, f"expected a table, found {type_name(table)}")
    check_keys(table, ["enabled", "kinds", "filters", "tuner_ranges", *_DESIGN_SWITCHES,
                       *_DESIGN_BOUNDS], path)
    if not get_bool(table, "enabled", path, False):
        return None
    from cosim.loop_designer import TUNER_RANGES, DesignSettings

    defaults = DesignSettings()
    out: dict[str, Any] = {}
    for key, (lo, excl, hi) in _DESIGN_BOUNDS.items():
        if key in table:
            integer = isinstance(getattr(defaults, key), int)
            out[key] = get_number(table, key, path, minimum=lo, exclusive_min=excl,
                                  maximum=hi, integer=integer)
    for key, allowed in (("kinds", ("PI", "PID")), ("filters", ("notch", "lead"))):
        if key in table:
            v = table[key]
            if not (isinstance(v, list) and (v or key == "filters")
                    and all(isinstance(x, str) and x in allowed for x in v)):
                what = repr(v) if isinstance(v, list) else type_name(v)
                size = "n" if key == "filters" else " non-empty"
                raise ConfigError(f"{path}.{key}", f"expected a{size} array of {allowed[0]!r} "
                                  f"and/or {allowed[1]!r}, found {what}")
            out[key] = list(v)
    for key in _DESIGN_SWITCHES:
        if key in table:
            out[key] = get_bool(table, key, path, False)
    if "tuner_ranges" in table:
        out["tuner_ranges"] = get_str(table, "tuner_ranges", path, choices=TUNER_RANGES)
    return out


_COMMAND_KEYS = ("shape", "amplitude_dps", "offset_dps", "frequency_hz", "phase_deg",
                 "duty", "start_s", "stop_s", "rate_limit_dps2")


def _commands(cfg: dict, axes: list[str]) -> dict[str, CommandSpec]:
    t = get_table(cfg, "command", "")
    check_keys(t, AXES, "command")
    for axis in AXES:
        if axis in t and axis not in axes:
            raise ConfigError(f"command.{axis}", f"axis {axis!r} is not enabled in [controller]")
    out = {}
    for axis in axes:
        c = get_table(t, axis, "command")
        p = f"command.{axis}"
        check_keys(c, _COMMAND_KEYS, p)
        spec = CommandSpec(
            axis=axis, path=p,
            shape=get_str(c, "shape", p, "zero", choices=SHAPES),
            amplitude_dps=get_number(c, "amplitude_dps", p, 0.0),
            offset_dps=get_number(c, "offset_dps", p, 0.0),
            frequency_hz=get_number(c, "frequency_hz", p, 0.1, minimum=0),
            phase_deg=get_number(c, "phase_deg", p, 0.0),
            duty=get_number(c, "duty", p, 0.5, minimum=0, maximum=1),
            start_s=get_number(c, "start_s", p, 0.0, minimum=0),
            stop_s=get_number(c, "stop_s", p, None) if "stop_s" in c else None,
            rate_limit_dps2=get_number(c, "rate_limit_dps2", p, 240.0, minimum=0),
        )
        if spec.shape in ("sinus", "block", "sawtooth") and not spec.frequency_hz > 0:
            raise ConfigError(f"{p}.frequency_hz",
                              f"expected a number > 0 for shape {spec.shape!r}, found 0")
        out[axis] = spec
    return out


def check_command_value(value: Any, path: str) -> float:
    """A rate command (deg/s) for a ``command`` event or the live page."""
    return get_number({"value": value}, "value", path.rpartition(".")[0] or path)


_EVENT_KEYS = ("time_s", "plant", "controller", "command", "value", "ramp_s", "name")
_RESOLVED_EVENT_KEYS = ("axis", "option")  # written by older resolved configs, recomputed
_EVENT_KINDS = ("plant", "controller", "command")


def _events(cfg: dict, axes: list[str]) -> list[EventSpec]:
    out = []
    for p, e in get_table_array(cfg, "events", ""):
        check_keys(e, _EVENT_KEYS + _RESOLVED_EVENT_KEYS, p)
        time_s = get_number(e, "time_s", p, minimum=0)  # events after the stop never fire
        kinds = [k for k in _EVENT_KINDS if k in e]
        if len(kinds) != 1:
            raise ConfigError(p, "expected exactly one of 'plant' (an FMU input or tunable "
                              "parameter), 'controller' ('<axis>.<option>') or 'command' "
                              "('<axis>': its rate command in deg/s)")
        kind = kinds[0]
        if "value" not in e:
            raise ConfigError(f"{p}.value", "missing key: expected the value to set")
        name = get_str(e, "name", p, None)
        v = e["value"]
        if kind != "plant" and "ramp_s" in e:
            raise ConfigError(f"{p}.ramp_s", "only plant events can ramp")
        if kind == "plant":
            target = get_str(e, "plant", p)
            if isinstance(v, float) and not math.isfinite(v):
                raise ConfigError(f"{p}.value", f"expected a finite value, found {v}")
            if not isinstance(v, bool | int | float | str | list):
                raise ConfigError(f"{p}.value", f"expected a value of the plant variable's "
                                  f"type, found {type_name(v)}")
            out.append(EventSpec(time_s, "plant", target, v, p, name,
                                 ramp_s=get_number(e, "ramp_s", p, 0.0, minimum=0,
                                                   maximum=1e9)))
            continue
        target = get_str(e, kind, p)
        if kind == "command":
            if target not in axes:
                raise ConfigError(f"{p}.command", f"expected an enabled axis, one of "
                                  f"{', '.join(axes)}; found {target!r}"
                                  f"{did_you_mean(target, axes)}")
            v = check_command_value(v, f"{p}.value")
            out.append(EventSpec(time_s, "command", target, v, p, name, axis=target))
            continue
        axis, _, option = target.partition(".")
        if axis not in AXES:
            raise ConfigError(f"{p}.controller", f"expected '<axis>.<option>' with axis "
                              f"one of {', '.join(AXES)}, found {target!r}"
                              f"{did_you_mean(axis, AXES)}")
        if axis not in axes:
            raise ConfigError(f"{p}.controller", f"axis {axis!r} is not enabled")
        options = (*controller_options(), *PSEUDO_OPTIONS)
        if option not in options:
            raise ConfigError(f"{p}.controller", f"expected an option, one of "
                              f"{', '.join(options)}; found {option!r}"
                              f"{did_you_mean(option, options)}")
        v = check_controller_option(axis, option, v, f"{p}.value")
        out.append(EventSpec(time_s, "controller", target, v, p, name, axis=axis,
                             option=option))
    return out


def _check_restarts(axes: list[AxisSpec], events: list[EventSpec]) -> None:
    """A friction restart (the design's switch or an event) needs the 'rls' curve: the
    network has no covariance to restart."""
    wants = [(f"{a.path}.design.friction_restart_on_handover", a.name) for a in axes
             if a.design and a.design.get("friction_restart_on_handover")]
    wants += [(f"{e.path}.controller", e.axis) for e in events if e.option == FRICTION_RESTART]
    for path, axis in wants:
        spec = next(a for a in axes if a.name == axis)
        why = restart_refusal(spec.overrides.get("friction_estimator",
                                                 base_axis_params(axis).friction_estimator))
        if why:
            raise ConfigError(path, why)


def _recording(cfg: dict) -> RecordingSpec:
    t = get_table(cfg, "recording", "")
    p = "recording"
    check_keys(t, ("every", "flush_interval_s", "csv", "mat", "plots", "signals"), p)
    sig = t.get("signals", ["*"])
    if not isinstance(sig, list) or not all(isinstance(s, str) for s in sig):
        raise ConfigError(f"{p}.signals", f"expected an array of name patterns, found "
                          f"{type_name(sig)}")
    return RecordingSpec(
        every=get_number(t, "every", p, 1, minimum=1, integer=True),
        flush_interval_s=get_number(t, "flush_interval_s", p, 1.0, minimum=0,
                                    exclusive_min=True),
        csv=get_bool(t, "csv", p, True),
        mat=get_bool(t, "mat", p, True),
        plots=get_bool(t, "plots", p, True),
        signals=tuple(sig),
    )


def _metrics(cfg: dict, stop: float) -> MetricsSpec:
    t = get_table(cfg, "metrics", "")
    p = "metrics"
    check_keys(t, ("windows", "last_fraction", "settle_s", "sliding"), p)
    out_w = []
    for wp, w in get_table_array(t, "windows", p):
        check_keys(w, ("name", "start_s", "stop_s"), wp)
        start = get_number(w, "start_s", wp, 0.0, minimum=0)
        end = get_number(w, "stop_s", wp, stop, minimum=0)
        if not end > start:
            raise ConfigError(f"{wp}.stop_s", f"expected > start_s ({start:g}), found {end:g}")
        out_w.append(MetricsWindow(get_str(w, "name", wp), start, end))
    sliding = None
    if "sliding" in t:
        sp = f"{p}.sliding"
        st = get_table(t, "sliding", p)
        check_keys(st, ("length_s", "step_s"), sp)
        length = get_number(st, "length_s", sp, 30.0, minimum=0, exclusive_min=True)
        sliding = (length, get_number(st, "step_s", sp, length, minimum=0, exclusive_min=True))
    return MetricsSpec(
        windows=tuple(out_w),
        sliding=sliding,
        last_fraction=get_number(t, "last_fraction", p, 0.25, minimum=0, exclusive_min=True,
                                 maximum=1),
        settle_s=get_number(t, "settle_s", p, 0.0, minimum=0),
    )


def memory_ceiling_bytes() -> int:
    """What one run may allocate for its arrays: half the machine's physical memory."""
    import os

    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 4 << 30


#: columns a recorded sample has at most per axis (plant outputs, signals, ARX coefficients)
_COLUMNS_PER_AXIS = 200


def _check_size(sim: Simulation, naxes: int, rec: RecordingSpec) -> None:
    """At least one period, and arrays that fit the memory ceiling (before anything runs)."""
    periods = sim.stop_time_s * sim.rate_hz
    if not math.isfinite(periods) or periods > 1e15:
        raise ConfigError("simulation.stop_time_s", f"expected a run of at most 1e15 periods, "
                          f"found {sim.stop_time_s:g} s at {sim.rate_hz:g} Hz")
    if sim.n_steps < 1:
        raise ConfigError("simulation.stop_time_s",
                          f"expected at least one controller period ({sim.h:g} s), found "
                          f"{sim.stop_time_s:g}")
    # full-rate command, gyro and the command generator's work arrays, per axis and period
    full_rate = 8.0 * sim.n_steps * naxes * 4
    # the recorder's chunk pool (4 chunks of flush_interval_s)
    chunk = 8.0 * 4 * (rec.flush_interval_s * sim.rate_hz / rec.every) * naxes * _COLUMNS_PER_AXIS
    need, ceiling = full_rate + chunk, memory_ceiling_bytes()
    if need > ceiling:
        gib = 1 << 30
        key = "simulation.rate_hz" if chunk > full_rate else "simulation.stop_time_s"
        raise ConfigError(key, f"the run would need about {need / gib:.3g} GiB for its "
                          f"arrays ({sim.n_steps} periods at {sim.rate_hz:g} Hz, flushes every "
                          f"{rec.flush_interval_s:g} s), more than the ceiling of "
                          f"{ceiling / gib:.3g} GiB (half the machine's memory)")


TOP_KEYS = ("title", "description", "simulation", "plant", "hil", "controller", "command",
            "events", "recording", "metrics")
#: keys older resolved configs (config.resolved.toml) add; accepted and recomputed, so that a
#: run can be repeated from its run directory
RESOLVED_KEYS = ("axes", "source")


def validate(cfg: dict, base_dir: str | Path | None = None, source: Source | None = None
             ) -> Scenario:
    """Validate a parsed config and return the typed scenario (every default filled in).

    Parameters
    ----------
    cfg : dict
        Parsed TOML.
    base_dir : path, optional
        Directory relative FMU paths are resolved against (the config file's).
    """
    if not isinstance(cfg, dict):
        raise ConfigError("", "expected a TOML document")
    if "base" in cfg and "grid" in cfg:
        raise ConfigError("", "this is a sweep file (it has 'base' and 'grid'): run it with "
                          "cosim sweep")
    check_keys(cfg, TOP_KEYS + RESOLVED_KEYS, "")
    base = Path(base_dir) if base_dir is not None else None
    sim = _simulation(cfg)
    axes, disabled, times = _controller(cfg)
    names = [a.name for a in axes]
    plant = _plant(cfg, axes, base)
    events = _events(cfg, names)
    _check_restarts(axes, events)
    if times["freeze_gains_at_s"] is not None:
        for axis in names:
            events.append(EventSpec(times["freeze_gains_at_s"], "controller",
                                    f"{axis}.{FREEZE_GAINS}", True, "controller.freeze_gains_at_s",
                                    "freeze gains", axis=axis, option=FREEZE_GAINS))
    events.sort(key=lambda e: e.time_s)  # stable: same-time events keep their order
    recording = _recording(cfg)
    _check_size(sim, len(axes), recording)
    return Scenario(
        simulation=sim, plant=plant, axes=tuple(axes), disabled_axes=tuple(disabled),
        commands=_commands(cfg, names), events=tuple(events), recording=recording,
        metrics=_metrics(cfg, sim.stop_time_s),
        title=get_str(cfg, "title", "", None), description=get_str(cfg, "description", "", None),
        bench=dict(cfg["hil"]) if "hil" in cfg else None,
        source=source or Source(base_dir=base), design_latency_s=times["design_latency_s"],
        freeze_after_friction_s=times["freeze_after_friction_s"],
        freeze_scope=times["freeze_scope"],
    )


def load(path: str | Path, overrides: Iterable[str] = (), stop_time: float | None = None
         ) -> Scenario:
    """Read, override (``--set``, ``--stop-time``) and validate a scenario file."""
    path = Path(path)
    cfg = load_toml(path)
    cfg = apply_overrides(cfg, overrides)
    if stop_time is not None:
        cfg.setdefault("simulation", {})
        if not isinstance(cfg["simulation"], dict):
            raise ConfigError("simulation", "expected a table")
        cfg["simulation"]["stop_time_s"] = stop_time
    src = Source(file=path.name, stem=path.stem, overrides=tuple(overrides or ()),
                 base_dir=path.parent)
    return validate(cfg, base_dir=path.parent, source=src)


