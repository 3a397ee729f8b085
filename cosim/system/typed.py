"""Setting the non-Float inputs that connections feed (integer types, Boolean, Enumeration).

:class:`cosim.fmi.WritePlan` writes Floats; a system also connects integers to integers and
Booleans to Booleans. :class:`TypedWriter` sets those: one call per type group present, from
preallocated buffers that hold whole variables (an array element keeps the other elements at
their start values), the values taken from the system's float64 value slots (exact for every
integer up to 2**53, Booleans as 0/1).
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence

import numpy as np

from cosim.fmi import Element, FmuInstance
from cosim.fmi.instance import access_type
from cosim.fmi.variables import start_as_float

__all__ = ["TypedWriter"]

_C2 = {"Integer": ctypes.c_int, "Boolean": ctypes.c_int}
_C3 = {"Int8": ctypes.c_int8, "UInt8": ctypes.c_uint8, "Int16": ctypes.c_int16,
       "UInt16": ctypes.c_uint16, "Int32": ctypes.c_int32, "UInt32": ctypes.c_uint32,
       "Int64": ctypes.c_int64, "UInt64": ctypes.c_uint64, "Boolean": ctypes.c_bool}


class _Group:
    def __init__(self, inst: FmuInstance, kind: str, pairs: list[tuple[Element, int]]):
        v3 = inst.fmi_version == 3
        self.fn = inst.functions[("fmi3Set" if v3 else "fmi2Set") + kind]
        variables = []
        for el, _ in pairs:
            if el.var not in variables:
                variables.append(el.var)
        sizes = [inst.table.size(x) or 1 for x in variables]
        offset = {x.name: sum(sizes[:i]) for i, x in enumerate(variables)}
        n = sum(sizes)
        self.vrs = (ctypes.c_uint * len(variables))(*[x.vr for x in variables])
        self.buf = ((_C3 if v3 else _C2)[kind] * n)()
        self.view = np.ctypeslib.as_array(self.buf)
        k = 0
        for x, size in zip(variables, sizes, strict=True):
            for i in range(size):
                s = start_as_float(x, i)
                self.view[k] = s if s is not None else 0
                k += 1
        self.pos = np.array([offset[el.var.name] + el.index for el, _ in pairs], dtype=np.intp)
        self.src = np.array([slot for _, slot in pairs], dtype=np.intp)
        self.tmp = np.zeros(len(pairs))
        self.args = (self.vrs, len(variables), self.buf) + ((n,) if v3 else ())


class TypedWriter:
    """Sets ``elements`` (non-Float inputs) from ``vals[slots]``.

    Parameters
    ----------
    inst : FmuInstance
    elements : the inputs, each a scalar or an element of an array
    slots : the position of each element's value in the system's value array
    """

    def __init__(self, inst: FmuInstance, elements: Sequence[Element], slots: Sequence[int]):
        self.inst = inst
        by_kind: dict[str, list[tuple[Element, int]]] = {}
        for el, slot in zip(elements, slots, strict=True):
            by_kind.setdefault(access_type(inst.fmi_version, el.var.type), []).append((el, slot))
        self.groups = [_Group(inst, k, p) for k, p in by_kind.items()]

    def write(self, vals: np.ndarray) -> int:
        """Set every group; the worst status (<= Warning)."""
        worst = 0
        c = self.inst.component
        for g in self.groups:
            np.take(vals, g.src, out=g.tmp)
            g.view[g.pos] = g.tmp
            st = g.fn(c, *g.args)
            if st:
                worst = max(worst, self.inst.check("set inputs", st))
        return worst
