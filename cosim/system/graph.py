"""A system's connections resolved to FMU elements, checked, and the order its instances step.

:func:`resolve_links` turns each connection into element pairs (:class:`Link`) with the one
affine map ``to = a * from + b`` applied per period, after checking:

* the ends: ``instance.variable`` (or ``instance.y[i]``), ``from`` an output, ``to`` an input,
  each input fed by one connection at most;
* types: a Float (Real, Float32, Float64) feeds a Float, an integer type an integer type, a
  Boolean a Boolean, an Enumeration an Enumeration; String, Binary and Clock never connect;
  a whole array feeds a whole array of the same number of elements (row-major), element by
  element; ``gain`` / ``offset`` and unit conversion are for Floats only;
* units: equal names, or an undeclared unit at either end, pass as is; other units must both
  be defined (FMI unit definitions or the SSP's units: base-unit exponents, factor, offset)
  with the same exponents, and convert once: ``a = f_from / f_to``, ``b = (o_from - o_to) /
  f_to``; the connection's ``gain`` and ``offset`` then apply in the input's unit.

:func:`algebraic_loop` finds a cycle of direct dependencies: connection edges output -> input
and, inside an instance, input -> output where the FMU declares that the output depends on the
input (``ModelStructure``: an output without a ``dependencies`` attribute depends on every
input, as FMI 2.0 and 3.0 say; ``dependencies=""`` on none). :func:`step_order` is Gauss-Seidel
along the connections: repeatedly the first instance in declaration order all of whose source
instances have stepped; when a cycle of connections (not an algebraic loop) leaves none, the
first remaining one in declaration order steps and its inputs from the cycle carry the previous
period's values (listed as *delayed*).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from cosim.errors import ConfigError
from cosim.fmi import Element, VariableProblem, VariableTable
from cosim.fmi.variables import FLOAT_TYPES, INT_RANGES
from cosim.system.spec import ConnectionSpec, EndUnit, split_name
from cosim.units import unit_definition
from cosim.validation import did_you_mean, join_path

__all__ = ["Link", "Node", "algebraic_loop", "declared_unit", "depends_on", "resolve_links",
           "step_order", "type_class", "unit_affine"]


@dataclass(frozen=True)
class Node:
    """An opened instance as the graph sees it."""

    name: str
    path: str
    table: VariableTable


@dataclass(frozen=True)
class Link:
    """One element pair of a connection: ``dst = a * src + b`` every period."""

    src: int
    src_el: Element
    dst: int
    dst_el: Element
    a: float
    b: float
    path: str
    label: str  # "a.y -> b.u"


def type_class(var_type: str) -> str | None:
    """What a variable type connects to: "Float", "integer", "Boolean", "Enumeration", None."""
    if var_type in FLOAT_TYPES:
        return "Float"
    if var_type in INT_RANGES:
        return "integer"
    if var_type in ("Boolean", "Enumeration"):
        return var_type
    return None


def declared_unit(table: VariableTable, unit_name: str | None) -> EndUnit | None:
    """The unit an FMU declares under ``unit_name``, with its definition when it has one."""
    u = unit_definition(table.md, unit_name)
    if u is None:
        return None
    defined = any(d.name == unit_name and d.baseUnit is not None
                  for d in table.md.unitDefinitions or ())
    return EndUnit(u, defined)


def unit_affine(su: EndUnit | None, du: EndUnit | None) -> tuple[float, float]:
    """``(a, b)`` with ``to = a * from + b`` between two declared units; ValueError if none."""
    if su is None or du is None or su.unit.name == du.unit.name:
        return 1.0, 0.0
    missing = [e.unit.name for e in (su, du) if not e.defined]
    if missing:
        raise ValueError(f"the units differ and {missing[0]!r} has no unit definition (base "
                         "units, factor, offset) to convert with; set convert_units = false to "
                         "connect the values as they are")
    s, d = su.unit, du.unit
    if s.exponents != d.exponents:
        raise ValueError(f"{s.name!r} ({s.dimension()}) does not convert to {d.name!r} "
                         f"({d.dimension()})")
    return s.factor / d.factor, (s.offset - d.offset) / d.factor


def _end(nodes: Sequence[Node], index: dict[str, int], name: str, role: str, path: str
         ) -> tuple[int, list[Element]]:
    inst, var = split_name(name)
    if inst not in index:
        raise ConfigError(path, f"no instance {inst!r}{did_you_mean(inst, index)}; instances: "
                          f"{', '.join(index)}")
    i = index[inst]
    table = nodes[i].table
    v = table.by_name.get(var)
    try:
        els = table.elements(v) if v is not None else [table.resolve(var)]
    except VariableProblem as exc:
        raise ConfigError(path, f"instance {inst!r}: {exc}") from None
    v = els[0].var
    if v.causality != role:
        raise ConfigError(path, f"{name!r} has causality {v.causality!r}; a connection goes "
                          "from an output to an input")
    if type_class(v.type) is None:
        raise ConfigError(path, f"{name!r} has type {v.type}, which cannot be connected")
    return i, els


def resolve_links(nodes: Sequence[Node], connections: Sequence[ConnectionSpec]) -> list[Link]:
    """Every connection as element links (see the module docstring); ConfigError otherwise."""
    index = {n.name: i for i, n in enumerate(nodes)}
    links: list[Link] = []
    fed: dict[str, str] = {}
    for c in connections:
        si, s_els = _end(nodes, index, c.src, "output", join_path(c.path, "from"))
        di, d_els = _end(nodes, index, c.dst, "input", join_path(c.path, "to"))
        sv, dv = s_els[0].var, d_els[0].var
        if len(s_els) != len(d_els):
            raise ConfigError(c.path, f"{c.src!r} has {len(s_els)} element(s) and {c.dst!r} "
                              f"{len(d_els)}: a connection joins equal sizes")
        sk, dk = type_class(sv.type), type_class(dv.type)
        if sk != dk:
            raise ConfigError(c.path, f"{c.src!r} ({sv.type}) cannot feed {c.dst!r} "
                              f"({dv.type}): connect a Float to a Float, an integer to an "
                              "integer, a Boolean to a Boolean, an Enumeration to an Enumeration")
        a, b = 1.0, 0.0
        if c.convert_units and sk == "Float":
            su = c.src_unit or declared_unit(nodes[si].table, sv.unit)
            du = c.dst_unit or declared_unit(nodes[di].table, dv.unit)
            try:
                a, b = unit_affine(su, du)
            except ValueError as exc:
                raise ConfigError(c.path, f"{c.src!r} [{su.unit.name}] cannot feed {c.dst!r} "
                                  f"[{du.unit.name}]: {exc}") from None
        if sk != "Float" and (c.gain, c.offset) != (1.0, 0.0):
            raise ConfigError(join_path(c.path, "gain" if c.gain != 1.0 else "offset"),
                              f"gain and offset scale Floats; {c.src!r} is {sv.type}")
        a, b = c.gain * a, c.gain * b + c.offset
        for se, de in zip(s_els, d_els, strict=True):
            dst = f"{nodes[di].name}.{de.name}"
            if dst in fed:
                raise ConfigError(join_path(c.path, "to"), f"{dst!r} is already fed by "
                                  f"{fed[dst]}")
            fed[dst] = c.path
            links.append(Link(si, se, di, de, a, b, c.path,
                              f"{nodes[si].name}.{se.name} -> {dst}"))
    return links


def depends_on(table: VariableTable, output: str, input_: str) -> bool:
    """Whether the FMU declares (or, by omission, implies) that ``output`` depends directly on
    ``input_`` (variable names)."""
    for unknown in table.md.outputs or ():
        if unknown.variable.name == output:
            if unknown.dependencies is None:
                return True  # no dependencies attribute: every input (FMI 2.0 / 3.0)
            return any(d.name == input_ for d in unknown.dependencies)
    return True  # an output the model structure does not list: assume the worst


def algebraic_loop(nodes: Sequence[Node], links: Sequence[Link]) -> list[str] | None:
    """A cycle of direct dependencies, as ``["a.y", "b.u", "b.z", "a.v"]``, or None."""
    edges: dict[str, list[str]] = {}

    def add(a: str, b: str) -> None:
        edges.setdefault(a, [])
        if b not in edges[a]:
            edges[a].append(b)
        edges.setdefault(b, [])

    for ln in links:
        add(f"{nodes[ln.src].name}.{ln.src_el.var.name}",
            f"{nodes[ln.dst].name}.{ln.dst_el.var.name}")
    ins = {(ln.dst, ln.dst_el.var.name) for ln in links}
    outs = {(ln.src, ln.src_el.var.name) for ln in links}
    for i, iv in sorted(ins, key=lambda x: (x[0], x[1])):
        for j, ov in sorted(outs, key=lambda x: (x[0], x[1])):
            if i == j and depends_on(nodes[i].table, ov, iv):
                add(f"{nodes[i].name}.{iv}", f"{nodes[i].name}.{ov}")
    state: dict[str, int] = {}
    for start in edges:
        if state.get(start):
            continue
        stack, path = [(start, iter(edges[start]))], [start]
        state[start] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[node] = 2
                stack.pop()
                path.pop()
            elif state.get(nxt) == 1:
                cycle = path[path.index(nxt):]
                outs_named = {f"{nodes[j].name}.{v}" for j, v in outs}
                k = next(i for i, n in enumerate(cycle) if n in outs_named)
                return cycle[k:] + cycle[:k]
            elif not state.get(nxt):
                state[nxt] = 1
                stack.append((nxt, iter(edges[nxt])))
                path.append(nxt)
    return None


def step_order(n: int, links: Sequence[Link]) -> tuple[list[int], list[Link]]:
    """Instance indices in stepping order, and the links that carry last period's value."""
    preds = [{ln.src for ln in links if ln.dst == i and ln.src != i} for i in range(n)]
    order: list[int] = []
    remaining = list(range(n))
    while remaining:
        done = set(order)
        ready = [i for i in remaining if preds[i] <= done]
        pick = ready[0] if ready else remaining[0]
        order.append(pick)
        remaining.remove(pick)
    pos = {i: k for k, i in enumerate(order)}
    delayed = [ln for ln in links if pos[ln.src] >= pos[ln.dst]]
    return order, delayed
