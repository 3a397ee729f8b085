"""The variable table of an FMU: every type, arrays, element names and checked values.

A *variable* is what the model description declares; an *element* is one scalar of it: the
variable itself when it is a scalar, or one entry of an FMI 3.0 array, named ``name[i]`` or
``name[i,j]`` with **0-based** indices in row-major order (``A[0,0]``, ``A[0,1]``, ...). A name
that the FMU itself declares (FMI 2.0 flattened arrays such as ``x[1]``) always means that
variable; the element syntax only applies to FMI 3.0 arrays.

Array sizes follow the structural parameters (``causality="structuralParameter"``): a dimension
that refers to one takes its configured value (or its start value), so ``VariableTable(md,
structural={"n": 5})`` sizes every array that depends on ``n``.

Values are checked against the declared type before anything is set (:meth:`VariableTable.coerce`)
and problems are one line that names the expected and the found value, e.g. ``expected an
integer (Int32), found number 1.5``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from cosim.validation import closest, type_name

#: integer types and their ranges (FMI 2.0 Integer is a 32-bit int)
INT_RANGES = {
    "Integer": (-2**31, 2**31 - 1), "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1),
    "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1), "Int32": (-2**31, 2**31 - 1),
    "UInt32": (0, 2**32 - 1), "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1),
}
FLOAT_TYPES = frozenset({"Real", "Float64", "Float32"})
#: types recorded as float64 (everything but String, Binary and Clock)
NUMERIC_TYPES = FLOAT_TYPES | frozenset(INT_RANGES) | {"Boolean", "Enumeration"}

_ELEMENT = re.compile(r"^(.+)\[\s*(\d+(?:\s*,\s*\d+)*)\s*\]$")


class VariableProblem(ValueError):
    """A name or value that the FMU does not accept; the message is one line."""


@dataclass(frozen=True)
class Variable:
    """One declared variable (the model description's entry, normalised for both versions)."""

    name: str
    vr: int
    type: str
    causality: str
    variability: str
    start: Any  # the declared start literal(s), as in the model description
    dims: tuple[tuple[int | None, int | None], ...]  # (fixed size, structural parameter vr)
    unit: str | None
    items: tuple[tuple[str, int], ...]  # enumeration items (name, value)
    description: str | None
    minimum: float | None = None  # the declared range (min/max attributes or declared type)
    maximum: float | None = None

    @property
    def is_array(self) -> bool:
        return bool(self.dims)

    @property
    def numeric(self) -> bool:
        return self.type in NUMERIC_TYPES


@dataclass(frozen=True)
class Element:
    """One scalar of a variable: ``index`` is the flat row-major position (0 for scalars)."""

    name: str
    var: Variable
    index: int


def describe(value: Any) -> str:
    """How a config value reads in a message: :func:`cosim.validation.type_name` (``number
    1.5``, ``string 'x'``...), a list or tuple with its length (``a list of 3``)."""
    if isinstance(value, list | tuple):
        return f"a list of {len(value)}"
    if isinstance(value, Mapping):
        return "a table"
    return type_name(value)


def _variable(v: Any) -> Variable:
    dims = tuple(
        (int(d.start) if d.start is not None else None,
         int(d.valueReference) if d.valueReference is not None else None)
        for d in (v.dimensions or ()))
    declared = v.declaredType
    items: tuple[tuple[str, int], ...] = ()
    if v.type == "Enumeration" and declared is not None:
        items = tuple((it.name, int(it.value)) for it in declared.items)
    unit = v.unit or (declared.unit if declared is not None else None)
    return Variable(name=v.name, vr=int(v.valueReference), type=v.type, causality=v.causality,
                    variability=v.variability, start=v.start, dims=dims, unit=unit,
                    items=items, description=v.description,
                    minimum=_bound(v, declared, "min"), maximum=_bound(v, declared, "max"))


def _bound(v: Any, declared: Any, which: str) -> float | None:
    """A declared ``min`` or ``max`` of a numeric variable (its own, else its type's)."""
    if v.type not in NUMERIC_TYPES or v.type == "Enumeration":
        return None
    raw = getattr(v, which, None)
    if raw is None and declared is not None:
        raw = getattr(declared, which, None)
    try:
        return float(raw) if raw is not None else None
    except (TypeError, ValueError):
        return None


class VariableTable:
    """Every variable of a model description, with array shapes and checked values.

    Parameters
    ----------
    model_description : fmpy.model_description.ModelDescription
    structural : mapping, optional
        Values of structural parameters (name -> int) that override their start values.
    """

    def __init__(self, model_description: Any, structural: Mapping[str, Any] | None = None):
        self.md = model_description
        self.fmi_version = int(str(model_description.fmiVersion).split(".")[0])
        self.variables = [_variable(v) for v in model_description.modelVariables]
        self.by_name = {v.name: v for v in self.variables}
        self._by_vr = {v.vr: v for v in self.variables} if self.fmi_version == 3 else {}
        self.structural: dict[str, int] = {}
        for name, value in (structural or {}).items():
            self.structural[name] = int(value)

    # -- shapes and elements -------------------------------------------------------------------

    def shape(self, var: Variable) -> tuple[int, ...]:
        """Current shape of ``var`` (() for scalars), following the structural parameters."""
        out = []
        for fixed, vr in var.dims:
            if vr is not None:
                p = self._by_vr.get(vr)
                if p is None:
                    raise VariableProblem(f"array {var.name!r} refers to value reference {vr}, "
                                          "which the FMU does not declare")
                size = self.structural.get(p.name, p.start)
                out.append(int(size) if size is not None else 0)
            else:
                out.append(int(fixed or 0))
        return tuple(out)

    def size(self, var: Variable) -> int:
        return math.prod(self.shape(var))

    def elements(self, var: Variable) -> list[Element]:
        """Every scalar of ``var`` in row-major order (the variable itself if scalar)."""
        shape = self.shape(var)
        if not shape:
            return [Element(var.name, var, 0)]
        out = []
        for flat in range(math.prod(shape)):
            idx, rest = [], flat
            for n in reversed(shape):
                idx.append(rest % n)
                rest //= n
            out.append(Element(f"{var.name}[{','.join(map(str, reversed(idx)))}]", var, flat))
        return out

    def element_names(self, causality: str | None = None, numeric: bool | None = None
                      ) -> list[str]:
        """Names of every scalar (array elements expanded) of the given causality."""
        return [e.name for v in self.variables
                if (causality is None or v.causality == causality)
                and (numeric is None or v.numeric == numeric)
                for e in self.elements(v)]

    def names(self, causality: str | None = None) -> list[str]:
        """Declared variable names (arrays not expanded)."""
        return [v.name for v in self.variables if causality is None or v.causality == causality]

    def resolve(self, name: str) -> Element:
        """The element called ``name`` (``x``, ``x[2]``, ``A[0,1]``); VariableProblem if none."""
        v = self.by_name.get(name)
        if v is not None:
            if v.is_array:
                raise VariableProblem(
                    f"FMU variable {name!r} is an array of shape {self.shape(v)}: address an "
                    f"element as {name}[i] (0-based)")
            return Element(name, v, 0)
        m = _ELEMENT.match(name)
        if m and m.group(1) in self.by_name:
            v = self.by_name[m.group(1)]
            idx = [int(i) for i in m.group(2).split(",")]
            shape = self.shape(v)
            if not shape:
                raise VariableProblem(f"FMU variable {v.name!r} is a scalar, not an array")
            if len(idx) != len(shape) or any(i >= n for i, n in zip(idx, shape, strict=False)):
                raise VariableProblem(
                    f"{name!r} is out of range: {v.name!r} has shape {shape} (indices start "
                    "at 0)")
            flat = 0
            for i, n in zip(idx, shape, strict=True):
                flat = flat * n + i
            return Element(f"{v.name}[{','.join(map(str, idx))}]", v, flat)
        raise VariableProblem(f"FMU has no variable {name!r}"
                              f"{closest(name, self.element_names() + list(self.by_name))}")

    # -- roles ---------------------------------------------------------------------------------

    def check_role(self, name: str, role: str) -> str | None:
        """Problem with using ``name`` as ``role`` ('input', 'output', 'settable'), or None.

        Mapped inputs and outputs are controller signals and must be Real/Float.
        """
        try:
            el = self.resolve(name)
        except VariableProblem as exc:
            return str(exc)
        v = el.var
        if role in ("input", "output") and v.causality != role:
            return (f"FMU variable {name!r} has causality {v.causality!r}, expected {role!r}"
                    f"{closest(name, self.element_names(role))}")
        if role == "settable":
            ok = v.causality == "input" or (
                v.causality in ("parameter", "structuralParameter")
                and v.variability == "tunable")
            if not ok:
                return (f"FMU variable {name!r} (causality {v.causality!r}, variability "
                        f"{v.variability!r}) cannot be changed during a run: expected an input "
                        "or a tunable parameter")
            if not v.numeric:
                return f"FMU variable {name!r} has type {v.type}: events set numeric values"
        if role in ("input", "output") and v.type not in FLOAT_TYPES:
            return (f"FMU variable {name!r} has type {v.type}, expected a Real (Float64) for a "
                    "controller signal")
        return None

    # -- values --------------------------------------------------------------------------------

    def coerce(self, var: Variable, value: Any, *, lenient: bool = False,
               declared_range: bool = True) -> Any:
        """``value`` as the Python value to set for one scalar of ``var``.

        ``lenient`` accepts a float that is exactly an integer for integer types and 0/1 for a
        Boolean (the values scenario events carry); otherwise TOML types must match.
        ``declared_range`` checks the FMU's declared min/max (off only to test an FMU's own
        checks).
        Raises :class:`VariableProblem` naming the expected and the found value.
        """
        t = var.type
        if t in FLOAT_TYPES:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise VariableProblem(f"expected a number ({t}), found {describe(value)}")
            if declared_range:
                self._in_declared_range(var, float(value))
            return float(value)
        if t in INT_RANGES:
            lo, hi = INT_RANGES[t]
            iv = self._integer(value, lenient, f"an integer ({t})")
            if not lo <= iv <= hi:
                raise VariableProblem(f"expected an integer in {lo}..{hi} ({t}), found {iv}")
            if declared_range:
                self._in_declared_range(var, iv)
            return iv
        if t == "Boolean":
            if isinstance(value, bool):
                return value
            if lenient and isinstance(value, int | float) and value in (0, 1):
                return bool(value)
            raise VariableProblem(f"expected true or false (Boolean), found {describe(value)}")
        if t == "Enumeration":
            names = dict(var.items)
            if isinstance(value, str):
                if value in names:
                    return names[value]
                raise VariableProblem(
                    f"expected one of {', '.join(repr(n) for n in names)} (Enumeration), found "
                    f"{describe(value)}{closest(value, list(names))}")
            iv = self._integer(value, lenient, "an item name or number (Enumeration)")
            if names and iv not in names.values():
                raise VariableProblem(
                    "expected an item of " + ", ".join(f"{n} = {k}" for n, k in var.items)
                    + f" (Enumeration), found {iv}")
            return iv
        if t == "String":
            if not isinstance(value, str):
                raise VariableProblem(f"expected a string (String), found {describe(value)}")
            return value
        if t == "Binary":
            if isinstance(value, bytes):
                return value
            if isinstance(value, str):
                try:
                    return bytes.fromhex(value)
                except ValueError:
                    pass
            raise VariableProblem(f"expected hexadecimal bytes (Binary), found "
                                  f"{describe(value)}")
        raise VariableProblem(f"variables of type {t} cannot be set")

    @staticmethod
    def _in_declared_range(var: Variable, v: float) -> None:
        """The FMU's declared ``min`` / ``max``: checked before the FMU sees the value (an FMU
        need not check them itself)."""
        lo, hi = var.minimum, var.maximum
        if lo is None and hi is None:
            return
        if (lo is not None and v < lo) or (hi is not None and v > hi) or v != v:
            rng = f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
            unit = f" {var.unit}" if var.unit and var.unit != "1" else ""
            raise VariableProblem(f"expected a value in {rng}{unit} (the range the FMU declares "
                                  f"for {var.name!r}), found {v:g}")

    @staticmethod
    def _integer(value: Any, lenient: bool, expected: str) -> int:
        if isinstance(value, bool):
            raise VariableProblem(f"expected {expected}, found {describe(value)}")
        if isinstance(value, int):
            return value
        if lenient and isinstance(value, float) and value.is_integer():
            return int(value)
        raise VariableProblem(f"expected {expected}, found {describe(value)}")

    def coerce_all(self, var: Variable, value: Any, *, lenient: bool = False) -> list[Any]:
        """Values for every scalar of ``var``: a list for arrays (its length checked)."""
        if not var.is_array:
            if isinstance(value, list | tuple):
                raise VariableProblem(f"expected one value ({var.type}), found {describe(value)}")
            return [self.coerce(var, value, lenient=lenient)]
        n = self.size(var)
        flat = _flatten(value)
        if flat is None:
            raise VariableProblem(f"expected a list of {n} values for the array {var.name!r} "
                                  f"(shape {self.shape(var)}), found {describe(value)}")
        if len(flat) != n:
            raise VariableProblem(f"expected {n} values for the array {var.name!r} (shape "
                                  f"{self.shape(var)}), found {len(flat)}")
        out = []
        for i, x in enumerate(flat):
            try:
                out.append(self.coerce(var, x, lenient=lenient))
            except VariableProblem as exc:
                raise VariableProblem(f"element {i}: {exc}") from None
        return out

    def start(self, name: str) -> float | None:
        """Declared start of a numeric element as a float, or None."""
        try:
            el = self.resolve(name)
        except VariableProblem:
            return None
        return start_as_float(el.var, el.index)


def _flatten(value: Any) -> list | None:
    if not isinstance(value, list | tuple):
        return None
    out: list = []
    for x in value:
        if isinstance(x, list | tuple):
            out.extend(_flatten(x) or [])
        else:
            out.append(x)
    return out


def start_as_float(var: Variable, index: int = 0) -> float | None:
    """The declared start of element ``index`` of a numeric variable, as a float, or None."""
    s = var.start
    if s is None or not var.numeric:
        return None
    parts = s if isinstance(s, Sequence) and not isinstance(s, str) else str(s).split()
    parts = list(parts)
    if not parts:
        return None
    raw = parts[index] if index < len(parts) else parts[-1]
    text = str(raw).strip()
    if var.type == "Boolean":
        return float(text.lower() in ("true", "1"))
    if var.type == "Enumeration" and not _is_number(text):
        return float(dict(var.items).get(text, math.nan))
    try:
        return float(text)
    except ValueError:
        return None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


__all__ = ["FLOAT_TYPES", "INT_RANGES", "NUMERIC_TYPES", "Element", "Variable",
           "VariableProblem", "VariableTable", "describe", "start_as_float"]
