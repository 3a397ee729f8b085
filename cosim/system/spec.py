"""A system of FMU instances as the scenario describes it: instances, connections, parameters.

Two ways in, one structure out (:class:`SystemSpec`):

* the config's ``[plant]`` table with ``[[plant.fmus]]`` (one table per instance: ``name``,
  ``fmu``, ``fmi_version``, ``parameters``, ``interface`` and the model-exchange keys) and
  ``[[plant.connections]]`` (``from = "a.y"``, ``to = "b.u"``, ``gain``, ``offset``,
  ``convert_units``): :func:`parse_system_section`;
* ``[plant] ssp = "system.ssp"``: :func:`cosim.system.ssp.read_ssp`.

Either form takes ``[plant.parameters]`` overrides addressed ``instance.variable`` (a quoted
``"drive.k" = 2.0`` or a table ``[plant.parameters.drive]``); they win over the instance's own
parameters and the SSP's bindings.

Relative paths (``fmus[i].fmu``, ``ssp``) are resolved against ``section["base_dir"]`` (the
config file's directory, set by the scenario) or, without it, the working directory.

Nothing here opens an FMU; :mod:`cosim.system.plant` checks variables, types and units.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.errors import ConfigError
from cosim.fmi.variables import describe
from cosim.units import Unit
from cosim.validation import check_keys, did_you_mean, join_path

__all__ = ["CONNECTION_KEYS", "FMU_KEYS", "SSP_KEYS", "SYSTEM_KEYS", "ConnectionSpec",
           "EndUnit", "InstanceSpec", "SystemSpec", "check_instance_name", "cleanup_temp",
           "is_system_section", "parse_system_section", "resolve_path", "split_name"]

#: keys of a ``[plant]`` table that declares a system in the config
SYSTEM_KEYS = ("kind", "fmus", "connections", "parameters", "base_dir")
#: keys of a ``[plant]`` table that imports an SSP file (the model-exchange keys apply to
#: every model-exchange component)
SSP_KEYS = ("kind", "ssp", "parameters", "base_dir", "solver", "rel_tol", "abs_tol",
            "max_step_s")
#: keys of one ``[[plant.fmus]]`` table
FMU_KEYS = ("name", "fmu", "fmi_version", "parameters", "interface", "solver", "rel_tol",
            "abs_tol", "max_step_s")
#: keys of one ``[[plant.connections]]`` table
CONNECTION_KEYS = ("from", "to", "gain", "offset", "convert_units")

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass
class InstanceSpec:
    """One FMU instance: its name, key path and the keys :func:`cosim.fmu_section.read_section`
    checks (``fmu`` already an absolute path or ``"builtin"``)."""

    name: str
    path: str
    section: dict[str, Any]
    #: parameter name -> key path, for parameters that did not come from ``section`` itself
    param_paths: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class EndUnit:
    """A declared unit; ``defined`` when a unit definition (base units, factor, offset) gave it
    (a bare name converts to nothing but itself)."""

    unit: Unit
    defined: bool


@dataclass(frozen=True)
class ConnectionSpec:
    """``dst = gain * convert(src) + offset``, ``convert`` the unit conversion (if any)."""

    src: str
    dst: str
    path: str
    gain: float = 1.0
    offset: float = 0.0
    convert_units: bool = True
    #: units the system description declares for the two ends (SSP connectors); None: the
    #: FMU's own declaration
    src_unit: EndUnit | None = None
    dst_unit: EndUnit | None = None


@dataclass
class SystemSpec:
    """Instances (in declaration order) and connections of one system."""

    path: str
    instances: list[InstanceSpec]
    connections: list[ConnectionSpec]
    #: where it came from, for the summary: ``"config"`` or the SSP file's name
    source: str = "config"
    #: a temporary directory holding the FMUs unpacked from an SSP file (removed on close)
    temp_dir: Path | None = None


def is_system_section(section: dict) -> bool:
    """True when a ``[plant]`` table of kind ``fmu`` declares a system (``fmus`` or ``ssp``)."""
    return "fmus" in section or "ssp" in section


def split_name(name: str) -> tuple[str, str]:
    """``"drive.hull_rate_in"`` -> ``("drive", "hull_rate_in")`` (split at the first dot)."""
    inst, dot, var = name.partition(".")
    if not dot or not inst or not var:
        raise ValueError(f"expected 'instance.variable', found {name!r}")
    return inst, var


def resolve_path(value: str, base_dir: Any) -> Path:
    """``value`` as a path; a relative one against ``base_dir`` (or the working directory)."""
    p = Path(value).expanduser()
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    return p.resolve()


def _string(t: dict, key: str, path: str) -> str:
    if key not in t:
        raise ConfigError(join_path(path, key), "missing (required)")
    v = t[key]
    if not isinstance(v, str) or not v:
        raise ConfigError(join_path(path, key), f"expected a non-empty string, found "
                          f"{describe(v)}")
    return v


def _finite(t: dict, key: str, path: str, default: float) -> float:
    v = t.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigError(join_path(path, key), f"expected a finite number, found {describe(v)}")
    return float(v)


def _list_of_tables(section: dict, key: str, path: str, required: bool) -> list[dict]:
    v = section.get(key, [] if not required else None)
    p = join_path(path, key)
    if v is None or (required and isinstance(v, list) and not v):
        raise ConfigError(p, f"expected at least one [[{p}]] table")
    if not isinstance(v, list) or not all(isinstance(x, dict) for x in v):
        raise ConfigError(p, f"expected an array of tables ([[{p}]]), found {describe(v)}")
    return v


def parse_system_section(section: dict, path: str = "plant") -> SystemSpec:
    """The :class:`SystemSpec` of a ``[plant]`` table with ``fmus`` or ``ssp``.

    Raises :class:`cosim.errors.ConfigError` naming the key (``plant.fmus[1].name: ...``).
    """
    if "fmus" in section and "ssp" in section:
        raise ConfigError(join_path(path, "ssp"), "give either [[plant.fmus]] or ssp, not both")
    if "fmu" in section:
        raise ConfigError(join_path(path, "fmu"), "a system names its FMUs in [[plant.fmus]] "
                          "(or an ssp file); remove plant.fmu")
    base = section.get("base_dir")
    if "ssp" in section:
        check_keys(section, SSP_KEYS, path)
        from cosim.system.ssp import read_ssp

        ssp = resolve_path(_string(section, "ssp", path), base)
        me = {k: section[k] for k in ("solver", "rel_tol", "abs_tol", "max_step_s")
              if k in section}
        spec = read_ssp(ssp, path, me_options=me)
    else:
        check_keys(section, SYSTEM_KEYS, path)
        spec = SystemSpec(path, _instances(section, path, base),
                          _connections(section, path))
    try:
        _apply_overrides(spec, section.get("parameters", {}), join_path(path, "parameters"))
    except BaseException:
        cleanup_temp(spec)
        raise
    return spec


def cleanup_temp(spec: SystemSpec) -> None:
    """Remove the FMUs unpacked from an SSP file. Safe to call more than once."""
    import shutil

    d, spec.temp_dir = spec.temp_dir, None
    if d is not None:
        shutil.rmtree(d, ignore_errors=True)


def _instances(section: dict, path: str, base: Any) -> list[InstanceSpec]:
    out: list[InstanceSpec] = []
    seen: dict[str, str] = {}
    for i, t in enumerate(_list_of_tables(section, "fmus", path, True)):
        p = join_path(join_path(path, "fmus"), i)
        check_keys(t, FMU_KEYS, p)
        name = _string(t, "name", p)
        check_instance_name(name, join_path(p, "name"), seen)
        seen[name] = p
        fmu = _string(t, "fmu", p)
        sec = {k: v for k, v in t.items() if k != "name"}
        sec["fmu"] = fmu if fmu == "builtin" else str(resolve_path(fmu, base))
        sec["instance_name"] = name
        if "parameters" in sec and not isinstance(sec["parameters"], dict):
            raise ConfigError(join_path(p, "parameters"), f"expected a table, found "
                              f"{describe(sec['parameters'])}")
        sec["parameters"] = dict(sec.get("parameters") or {})
        out.append(InstanceSpec(name, p, sec))
    return out


def check_instance_name(name: str, path: str, seen: dict[str, str]) -> None:
    """An instance name is an identifier (it is the first part of ``instance.variable``)."""
    if not _NAME.match(name):
        raise ConfigError(path, f"instance name {name!r} must be an identifier (letters, digits, "
                          "'_'; no dots): it is the first part of 'instance.variable'")
    if name in seen:
        raise ConfigError(path, f"instance name {name!r} is already used by {seen[name]}")


def _connections(section: dict, path: str) -> list[ConnectionSpec]:
    out = []
    for i, t in enumerate(_list_of_tables(section, "connections", path, False)):
        p = join_path(join_path(path, "connections"), i)
        check_keys(t, CONNECTION_KEYS, p)
        ends = []
        for key in ("from", "to"):
            v = _string(t, key, p)
            try:
                split_name(v)
            except ValueError as exc:
                raise ConfigError(join_path(p, key), str(exc)) from None
            ends.append(v)
        conv = t.get("convert_units", True)
        if not isinstance(conv, bool):
            raise ConfigError(join_path(p, "convert_units"), f"expected true or false, found "
                              f"{describe(conv)}")
        out.append(ConnectionSpec(ends[0], ends[1], p, _finite(t, "gain", p, 1.0),
                                  _finite(t, "offset", p, 0.0), conv))
    return out


def _apply_overrides(spec: SystemSpec, table: Any, path: str) -> None:
    """``[plant.parameters]`` as ``"inst.var" = v`` or ``[plant.parameters.inst]`` tables."""
    if not isinstance(table, dict):
        raise ConfigError(path, f"expected a table, found {describe(table)}")
    by_name = {s.name: s for s in spec.instances}
    flat: list[tuple[str, str, Any]] = []
    for key, value in table.items():
        if isinstance(value, dict):
            flat += [(key, var, v) for var, v in value.items()]
        else:
            inst, _, var = key.partition(".")
            if not var:
                raise ConfigError(join_path(path, key), "a system's parameters are addressed "
                                  "'instance.variable' (or [plant.parameters.<instance>])")
            flat.append((inst, var, value))
    for inst, var, value in flat:
        where = join_path(join_path(path, inst), var)
        if inst not in by_name:
            raise ConfigError(where, f"no instance {inst!r}{did_you_mean(inst, by_name)}; "
                              f"instances: {', '.join(by_name)}")
        s = by_name[inst]
        s.section.setdefault("parameters", {})[var] = value
        s.param_paths[var] = where
