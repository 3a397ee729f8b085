"""The ``[plant]`` section of the ``fmu`` plant kind: keys, defaults and checked parameters.

:func:`read_section` does every check that needs no binary loaded, so a bad key, a bad value or
an unusable FMU file fails before anything is instantiated, with the key path of what is wrong:

* ``fmu`` (``"builtin"`` or a path), ``fmi_version`` (which built-in FMU), ``instance_name``;
* ``interface`` (``"cs"`` / ``"me"``; default ``"cs"`` when the FMU has it, else ``"me"``);
* model exchange: ``solver`` (``"cvode"``, ``"euler"``, ``"rk4"``), ``rel_tol`` (1e-6),
  ``abs_tol`` (1e-8, scaled by each state's nominal value), ``max_step_s`` (0 = CVode
  chooses, never beyond the period; the fixed-step solvers take a tenth of the period);
* ``parameters``: name -> value, type-checked against the FMU's variable (a list sets a whole
  array, ``name[i]`` one element, 0-based); structural parameters size the arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.errors import ConfigError, PlantConfigError
from cosim.fmi import (
    SOLVERS,
    FmuArchive,
    FmuCallError,
    FmuFileError,
    FmuInstance,
    VariableProblem,
    VariableTable,
)
from cosim.fmi.variables import describe
from cosim.validation import closest

__all__ = ["SECTION_KEYS", "FmuSection", "raise_all", "read_section", "resolve_fmu_path",
           "set_parameter"]

SECTION_KEYS = ("kind", "fmu", "fmi_version", "parameters", "mapping", "instance_name",
                "interface", "solver", "rel_tol", "abs_tol", "max_step_s")


def resolve_fmu_path(fmu: str, fmi_version: int = 2, base_dir: Path | None = None) -> Path:
    """Return the .fmu file for ``fmu`` (``"builtin"`` builds the built-in plant on first use)."""
    if fmu == "builtin":
        from fmu_plants.build import ensure_built

        return Path(ensure_built(fmi_version))
    p = Path(fmu).expanduser()
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    return p


def raise_all(problems: list[tuple[str, str]]) -> None:
    """Raise one PlantConfigError for every (key path, message), the first one's path first."""
    if problems:
        raise PlantConfigError(problems[0][0], "; ".join(
            p[1] if i == 0 else f"{p[0]}: {p[1]}" for i, p in enumerate(problems)))


@dataclass
class FmuSection:
    """A checked ``[plant]`` section with the opened (not extracted) FMU."""

    path: str
    fmu_path: Path
    archive: FmuArchive
    interface: str
    solver: str
    rel_tol: float
    abs_tol: float
    max_step_s: float
    instance_name: str
    table: VariableTable
    #: name -> checked values (one per element set; a whole array for array variables)
    parameters: dict[str, list[Any]] = field(default_factory=dict)
    #: structural parameters set in configuration mode
    structural: dict[str, int] = field(default_factory=dict)


def _number(section: dict, key: str, path: str, default: float) -> float:
    v = section.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or v < 0:
        raise ConfigError(f"{path}.{key}", f"expected a number >= 0, found {describe(v)}")
    return float(v)


def read_section(section: dict, path: str, seed: int) -> FmuSection:
    """Check ``section`` (see the module docstring); ConfigError with a key path otherwise."""
    section = dict(section or {})
    for key in section:
        if key not in SECTION_KEYS:
            raise ConfigError(f"{path}.{key}", f"unknown key{closest(key, SECTION_KEYS)}; "
                              "expected one of " + ", ".join(sorted(SECTION_KEYS)))
    fmi_version = section.get("fmi_version", 2)
    if fmi_version not in (2, 3):
        raise ConfigError(f"{path}.fmi_version", f"expected 2 or 3, found {fmi_version!r}")
    fmu_path = resolve_fmu_path(str(section.get("fmu", "builtin")), fmi_version)
    try:
        archive = FmuArchive.open(fmu_path)
    except FmuFileError as exc:
        raise ConfigError(f"{path}.fmu", str(exc)) from None
    have = archive.interfaces()
    interface = section.get("interface", "cs" if "cs" in have else "me")
    if interface not in ("cs", "me"):
        raise ConfigError(f"{path}.interface", f"expected 'cs' or 'me', found "
                          f"{describe(interface)}")
    if interface not in have:
        name = {"cs": "co-simulation", "me": "model-exchange"}[interface]
        raise ConfigError(f"{path}.interface", f"{fmu_path.name} has no {name} interface (it "
                          f"has: {', '.join(have)})")
    problem = archive.binary_problem(interface)
    if problem:
        raise ConfigError(f"{path}.fmu", problem)
    solver = section.get("solver", "cvode")
    if solver not in SOLVERS:
        raise ConfigError(f"{path}.solver", f"expected one of {', '.join(SOLVERS)}, found "
                          f"{describe(solver)}{closest(str(solver), SOLVERS)}")
    params = dict(section.get("parameters", {}) or {})
    md = archive.model_description
    structural = _structural(params, md, path)
    table = VariableTable(md, structural)
    out = FmuSection(path=path, fmu_path=fmu_path, archive=archive, interface=interface,
                     solver=solver, rel_tol=_number(section, "rel_tol", path, 1e-6),
                     abs_tol=_number(section, "abs_tol", path, 1e-8),
                     max_step_s=_number(section, "max_step_s", path, 0.0),
                     instance_name=str(section.get("instance_name", "plant")), table=table,
                     parameters=_parameters(params, table, path), structural=structural)
    seed_var = table.by_name.get("seed")
    if seed_var is not None and "seed" not in params and seed_var.causality == "parameter":
        out.parameters["seed"] = [table.coerce(seed_var, int(seed), lenient=True)]
    return out


def _structural(params: dict, md: Any, path: str) -> dict[str, int]:
    out, problems = {}, []
    plain = VariableTable(md)
    for v in plain.variables:
        if v.causality == "structuralParameter" and v.name in params:
            try:
                out[v.name] = plain.coerce(v, params[v.name])
            except VariableProblem as exc:
                problems.append((f"{path}.parameters.{v.name}", str(exc)))
    raise_all(problems)
    return out


def _parameters(params: dict, table: VariableTable, path: str) -> dict[str, list[Any]]:
    out, problems = {}, []
    for name, value in params.items():
        try:
            var = table.by_name.get(name)
            el = None if var is not None and var.is_array else table.resolve(name)
            var = var if el is None else el.var
            if var.causality not in ("parameter", "structuralParameter", "input"):
                raise VariableProblem(f"FMU variable {var.name!r} has causality "
                                      f"{var.causality!r}, expected a parameter or an input")
            if var.variability == "constant":
                raise VariableProblem(f"FMU variable {var.name!r} is a constant")
            out[name] = table.coerce_all(var, value) if el is None else [table.coerce(var, value)]
        except VariableProblem as exc:
            problems.append((f"{path}.parameters.{name}", str(exc)))
    raise_all(problems)
    return out


def set_parameter(inst: FmuInstance, table: VariableTable, name: str, vals: list,
                  where: str) -> None:
    """Set the checked ``vals`` of parameter ``name`` on ``inst`` (a whole variable, or one
    element ``x[i]``); the FMU refusing it is a PlantConfigError at key path ``where``."""
    try:
        var = table.by_name.get(name)
        if var is not None and (var.is_array or len(vals) != 1):
            inst.set_variable(var, vals)
        else:
            inst.set_element(table.resolve(name), vals[0])
    except FmuCallError as exc:
        raise PlantConfigError(where, f"the FMU rejected {vals if len(vals) > 1 else vals[0]!r}: "
                               f"{exc}") from None
