"""SSP import: a ``.ssp`` file (``SystemStructure.ssd`` and its FMUs) as a :class:`SystemSpec`.

FMPy's SSP reader (``fmpy.ssp.ssd.read_ssd``) validates the SSD against the SSP 1.0 schema and
reads the system, its components, connectors, connections, parameter bindings (inline
``ssv:ParameterSet`` and ``.ssv`` files in the archive) and units. What it leaves out is read
from the same XML here: a component's ``implementation``, the connectors' types and units, a
connection's ``LinearTransformation`` and ``suppressUnitConversion``.

Supported: one system of FMU components (FMI 2.0 / 3.0, ``implementation`` ``any``,
``CoSimulation`` or ``ModelExchange``) whose sources are FMUs inside the archive, the same FMU
as several components; connections between component connectors (direction from the
connector kinds) with ``LinearTransformation`` (its factor and offset are the connection's gain
and offset) and ``suppressUnitConversion``; connector units defined in the SSD's ``Units`` (a
unit the SSD does not define: the FMU's declaration applies); parameter bindings of type
``application/x-ssp-parameter-set`` on components (bare names) and on the system
(``component.variable``), with ``prefix``, inline or from an ``.ssv``; system bindings win over
component bindings, later bindings over earlier ones; a Real value with a unit is converted to
the variable's unit. Refused by name: nested systems and referenced SSDs / SSPs, signal
dictionaries, connections to the system's own connectors, parameter connections, parameter
mappings (``.ssm``), Boolean / Integer / Enumeration mapping transformations, other binding
types, component sources outside the archive. Ignored: ``DefaultExperiment`` and
``SimulationInformation`` (the scenario sets time and rate), geometry, annotations.
"""

from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any

from cosim.errors import ConfigError
from cosim.fmi import FmuArchive, FmuFileError, VariableProblem, VariableTable
from cosim.system.graph import declared_unit, unit_affine
from cosim.system.spec import (
    ConnectionSpec,
    EndUnit,
    InstanceSpec,
    SystemSpec,
    check_instance_name,
    cleanup_temp,
)
from cosim.units import Unit

__all__ = ["read_ssp"]

NS = {"ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
_FMU = "application/x-fmu-sharedlibrary"
_IMPL = {"any": None, "CoSimulation": "cs", "ModelExchange": "me"}
_BASES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _no(where: str, what: str) -> ConfigError:
    return ConfigError(where, f"{what} is not supported (see docs/fmus.md, 'Systems of FMUs "
                       "and SSP')")


def _value(p: Any, where: str) -> Any:
    """An SSV parameter's text value as the TOML-like value the parameter checks expect."""
    v = p.value
    try:
        if p.type == "Real":
            return float(v)
        if p.type == "Integer":
            return int(v)
        if p.type == "Boolean":
            return {"true": True, "false": False, "1": True, "0": False}[str(v).strip()]
    except (KeyError, TypeError, ValueError):
        raise ConfigError(where, f"parameter {p.name!r}: {v!r} is not a {p.type}") from None
    return str(v)


def read_ssp(ssp: Path, path: str = "plant", me_options: dict | None = None) -> SystemSpec:
    """The system of ``ssp`` (see the module docstring); ConfigError under ``{path}.ssp``."""
    where = f"{path}.ssp"
    ssp = Path(ssp)
    if not ssp.is_file():
        raise ConfigError(where, f"{ssp.name}: no such file")
    if not zipfile.is_zipfile(ssp):
        raise ConfigError(where, f"{ssp.name} is not an SSP: not a zip archive")
    with zipfile.ZipFile(ssp) as zf:
        names = set(zf.namelist())
        if "SystemStructure.ssd" not in names:
            raise ConfigError(where, f"{ssp.name} is not an SSP: no SystemStructure.ssd at the "
                              "top level of the archive")
        xml = zf.read("SystemStructure.ssd")
    from fmpy.ssp.ssd import read_ssd
    from lxml import etree

    try:
        root = etree.fromstring(xml)
    except etree.XMLSyntaxError as exc:
        raise ConfigError(where, f"{ssp.name}: SystemStructure.ssd is not well-formed XML: "
                          f"{exc}") from None
    sys_el = root.find("ssd:System", NS)
    if sys_el is not None:  # refused by name before FMPy reads what they reference
        if sys_el.find("ssd:Elements/ssd:System", NS) is not None:
            raise _no(where, "a nested system")
        if sys_el.find("ssd:SignalDictionaries", NS) is not None or \
                sys_el.find("ssd:Elements/ssd:SignalDictionaryReference", NS) is not None:
            raise _no(where, "a signal dictionary")
    try:
        ssd = read_ssd(str(ssp), validate=True)
    except Exception as exc:  # noqa: BLE001 - FMPy raises plain exceptions (schema, XML)
        lines = [s.strip() for s in str(exc).splitlines() if s.strip()]
        raise ConfigError(where, f"{ssp.name}: SystemStructure.ssd: "
                          f"{' '.join(lines[:2]) or type(exc).__name__}") from None
    system = ssd.system
    units = {u.name: EndUnit(Unit(u.name, tuple(getattr(u, b) for b in _BASES), u.factor,
                                  u.offset), True) for u in ssd.units}
    comp_els = {c.get("name"): c for c in sys_el.findall("ssd:Elements/ssd:Component", NS)}
    spec = SystemSpec(path, [], [], source=ssp.name,
                      temp_dir=Path(tempfile.mkdtemp(prefix="cosim-ssp-")))
    try:
        tables = _components(spec, system, comp_els, names, ssp, where, me_options or {})
        kinds, cunits = _connectors(comp_els, units)
        _connections(spec, system, sys_el, kinds, cunits, where)
        _parameters(spec, system, tables, units, where)
    except BaseException:
        cleanup_temp(spec)
        raise
    return spec


def _components(spec: SystemSpec, system: Any, comp_els: dict, names: set, ssp: Path,
                where: str, me_options: dict) -> dict[str, VariableTable]:
    """One instance per component, its FMU unpacked from the archive; their variable tables."""
    tables: dict[str, VariableTable] = {}
    seen: dict[str, str] = {}
    with zipfile.ZipFile(ssp) as zf:
        for k, comp in enumerate(system.elements):
            name = comp.name
            p = f"{where}.{name}"
            check_instance_name(name, p, seen)
            seen[name] = p
            if (comp.type or _FMU) != _FMU:
                raise _no(p, f"a component of type {comp.type!r} (a referenced system)")
            src = str(comp.source or "")
            parts = PurePosixPath(src).parts
            if ":" in src or src.startswith("/") or ".." in parts or src not in names:
                raise _no(p, f"component source {src!r} (only FMUs inside the .ssp)")
            dest = spec.temp_dir / f"{k}-{PurePosixPath(src).name}"
            dest.write_bytes(zf.read(src))
            impl = comp_els[name].get("implementation", "any")
            if impl not in _IMPL:
                raise _no(p, f"implementation {impl!r}")
            section = {"fmu": str(dest), "instance_name": name, "parameters": {}, **me_options}
            if _IMPL[impl]:
                section["interface"] = _IMPL[impl]
            spec.instances.append(InstanceSpec(name, p, section))
            try:
                tables[name] = VariableTable(FmuArchive.open(dest).model_description)
            except FmuFileError as exc:
                raise ConfigError(p, f"source {src}: {exc}") from None
    return tables


def _connectors(comp_els: dict, units: dict) -> tuple[dict, dict]:
    """(component, connector) -> kind, and -> the unit the SSD defines for it (if any)."""
    kinds, cunits = {}, {}
    for cname, el in comp_els.items():
        for c in el.findall("ssd:Connectors/ssd:Connector", NS):
            key = (cname, c.get("name"))
            kinds[key] = c.get("kind")
            real = c.find("ssc:Real", NS)
            u = real.get("unit") if real is not None else None
            if u is not None and u in units:
                cunits[key] = units[u]
    return kinds, cunits


def _connections(spec: SystemSpec, system: Any, sys_el: Any, kinds: dict, cunits: dict,
                 where: str) -> None:
    raw = sys_el.findall("ssd:Connections/ssd:Connection", NS)
    for i, (c, x) in enumerate(zip(system.connections, raw, strict=True)):
        p = f"{where}.connections[{i}]"
        if c.startElement is None or c.endElement is None:
            raise _no(p, "a connection to the system's own connectors (connect components and "
                      "map 'instance.variable')")
        a, b = (c.startElement, c.startConnector), (c.endElement, c.endConnector)
        ka, kb = kinds.get(a), kinds.get(b)
        if "parameter" in (ka, kb) or "calculatedParameter" in (ka, kb):
            raise _no(p, "a parameter connection")
        if ka == "input" and kb == "output":
            a, b = b, a  # start and end do not give the direction; the kinds do
        gain, offset = 1.0, 0.0
        t = x.find("ssc:LinearTransformation", NS)
        for other in ("BooleanMappingTransformation", "IntegerMappingTransformation",
                      "EnumerationMappingTransformation"):
            if x.find(f"ssc:{other}", NS) is not None:
                raise _no(p, f"a {other}")
        if t is not None:
            gain, offset = float(t.get("factor", 1.0)), float(t.get("offset", 0.0))
        suppress = x.get("suppressUnitConversion", "false") in ("true", "1")
        spec.connections.append(ConnectionSpec(
            f"{a[0]}.{a[1]}", f"{b[0]}.{b[1]}", p, gain, offset, not suppress,
            cunits.get(a), cunits.get(b)))


def _parameters(spec: SystemSpec, system: Any, tables: dict, units: dict, where: str) -> None:
    """Component bindings first, then the system's (which win), each in document order."""
    by_name = {s.name: s for s in spec.instances}
    levels = [(comp, comp.name) for comp in system.elements] + [(system, None)]
    for element, comp in levels:
        for n, b in enumerate(element.parameterBindings):
            p = f"{where}.{comp + '.' if comp else ''}parameter_bindings[{n}]"
            if (b.type or "application/x-ssp-parameter-set") != \
                    "application/x-ssp-parameter-set":
                raise _no(p, f"a parameter binding of type {b.type!r}")
            if b.parameterMapping:
                raise _no(p, "a parameter mapping (.ssm)")
            for pset in b.parameterValues:
                for q in pset.parameters:
                    full = (b.prefix or "") + q.name
                    inst, var = (comp, full) if comp else full.partition(".")[::2]
                    if inst not in by_name or not var:
                        raise ConfigError(p, f"parameter {full!r} names no component "
                                          f"(components: {', '.join(by_name)})")
                    value = _value(q, p)
                    if q.type == "Real" and q.unit:
                        value = _convert(tables[inst], var, value, q.unit, units, p)
                    s = by_name[inst]
                    s.section["parameters"][var] = value
                    s.param_paths[var] = f"{p}.{full}"


def _convert(table: VariableTable, var: str, value: float, unit: str, units: dict,
             where: str) -> float:
    """A Real parameter value given in ``unit``, in the variable's own unit."""
    try:
        v = table.resolve(var).var
    except VariableProblem:
        return value  # the parameter checks report the name
    src = units.get(unit) or declared_unit(table, unit)
    try:
        a, b = unit_affine(src, declared_unit(table, v.unit))
    except ValueError as exc:
        raise ConfigError(where, f"parameter {var!r} in {unit!r}: {exc}") from None
    return a * value + b
