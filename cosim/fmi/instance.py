"""One FMU instance, co-simulation or model exchange, FMI 2.0 or 3.0, behind one interface.

:class:`FmuInstance` loads the binary (a load failure is a one-line :class:`FmuFileError`),
instantiates with a logger that keeps the FMU's messages formatted (the FMI 2.0 logger's
message is a printf format: FMPy's native proxy formats it with its arguments), offers typed
get/set of whole variables and of elements of every type, the lifecycle calls, and the raw
per-period calls through :class:`ReadPlan` / :class:`WritePlan` (one get or set per type
group) and :meth:`FmuInstance.do_step`.

Statuses (FMI 2.0 section 2.1.3, FMI 3.0 section 2.2.3): ``Warning`` is returned to the caller
to count; ``Discard``, ``Error`` and ``Fatal`` raise :class:`FmuCallError` with the FMU's last
log lines, and after ``Error`` only freeing, after ``Fatal`` nothing more is called.

Why this module is long: the instance and its per-period plans share the function table and
the status handling; apart they would each need the other's internals.
"""

from __future__ import annotations

import ctypes
import os
from collections import deque
from collections.abc import Sequence
from ctypes import POINTER, byref, c_bool, c_double, c_uint
from typing import Any

import numpy as np

from cosim.fmi.archive import FmuArchive, FmuFileError
from cosim.fmi.variables import FLOAT_TYPES, Element, Variable, VariableTable, start_as_float

STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}

_C3 = {"Float64": ctypes.c_double, "Float32": ctypes.c_float, "Int8": ctypes.c_int8,
       "UInt8": ctypes.c_uint8, "Int16": ctypes.c_int16, "UInt16": ctypes.c_uint16,
       "Int32": ctypes.c_int32, "UInt32": ctypes.c_uint32, "Int64": ctypes.c_int64,
       "UInt64": ctypes.c_uint64, "Boolean": ctypes.c_bool}
_C2 = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Boolean": ctypes.c_int}


def access_type(fmi_version: int, var_type: str) -> str:
    """The FMI get/set function family of a variable type (``Real``, ``Int64``, ...)."""
    if fmi_version == 2:
        return "Integer" if var_type == "Enumeration" else var_type
    return "Int64" if var_type == "Enumeration" else var_type


class FmuCallError(Exception):
    """An FMI call returned Discard, Error or Fatal (or the FMU asked to terminate).

    Attributes: ``call`` (what was called), ``status`` (2..4, or 0 for a termination
    request), ``messages`` (the FMU's log lines), ``time`` (simulation time or None).
    """

    def __init__(self, call: str, status: int, messages: Sequence[str], time: float | None = None,
                 text: str | None = None):
        self.call, self.status, self.messages, self.time = call, status, list(messages), time
        if text is None:
            name = STATUS_NAMES.get(status, str(status))
            what = "discarded the step" if status == 2 and call == "doStep" else f"returned {name}"
            text = f"FMU {call} {what} (status {name})"
        tail = ("; FMU log: " + " | ".join(self.messages[-5:])) if self.messages else ""
        super().__init__(text + tail)


class FmuLog:
    """The FMU's log messages, newest last (at most ``size``); ``lines`` reads them formatted
    ``[Status] message``, ``messages`` as the FMU wrote them."""

    def __init__(self, size: int = 200):
        self._entries: deque[tuple[int, str]] = deque(maxlen=size)

    def add(self, status: int, category: bytes | None, message: bytes | None) -> None:
        try:
            self._entries.append((int(status), message.decode("utf-8", "replace")
                                  if message else ""))
        except Exception:  # noqa: BLE001 - a logger must never raise into C
            pass

    def fmi2(self, env, instance_name, status, category, message) -> None:  # noqa: ANN001
        self.add(status, category, message)

    def fmi3(self, env, status, category, message) -> None:  # noqa: ANN001
        self.add(status, category, message)

    @property
    def lines(self) -> list[str]:
        return [f"[{STATUS_NAMES.get(s, s)}] {m}" for s, m in self._entries]

    @property
    def messages(self) -> list[str]:
        return [m for _, m in self._entries]

    def tail(self, n: int = 5) -> list[str]:
        return self.lines[-n:]


class FmuInstance:
    """An instantiated FMU (``interface`` ``"cs"`` or ``"me"``) of an opened archive.

    Parameters
    ----------
    archive : FmuArchive
        Extracted here if it is not yet; :meth:`close` removes the files.
    table : VariableTable
    interface : {"cs", "me"}
    instance_name : str
    logging_on : bool
        Passed to instantiate (the FMU may then log more categories).
    """

    def __init__(self, archive: FmuArchive, table: VariableTable, interface: str = "cs",
                 instance_name: str = "instance", logging_on: bool = False):
        self.archive, self.table, self.interface = archive, table, interface
        self.fmi_version = archive.fmi_version
        self.log = FmuLog()
        self.fmu: Any = None
        self.failed_status = 0
        self.initialized = False
        problem = archive.binary_problem(interface)
        if problem:
            raise FmuFileError(problem)
        unzip = archive.extract()
        try:
            self._load(unzip, instance_name)
            self._instantiate(logging_on)
        except BaseException:
            if self.fmu is not None and getattr(self.fmu, "dll", None) is not None \
                    and not self.fmu.component:
                _free_library(self.fmu)
            self.fmu = None
            archive.cleanup()
            raise

    def _load(self, unzip, instance_name: str) -> None:
        from fmpy.fmi2 import FMU2Model, FMU2Slave
        from fmpy.fmi3 import FMU3Model, FMU3Slave

        cls = {(2, "cs"): FMU2Slave, (2, "me"): FMU2Model, (3, "cs"): FMU3Slave,
               (3, "me"): FMU3Model}[(self.fmi_version, self.interface)]
        md = self.archive.model_description
        lib = unzip / self.archive.library_name(self.interface)
        kwargs = dict(guid=md.guid, unzipDirectory=str(unzip), libraryPath=str(lib),
                      modelIdentifier=self.archive.model_identifier(self.interface),
                      instanceName=instance_name)
        cwd = os.getcwd()  # FMPy changes into the library's folder and not back on failure
        try:
            self.fmu = cls(**kwargs)
        except Exception as exc:  # noqa: BLE001 - ctypes OSError or a missing FMI function
            text = str(exc).replace(str(lib), lib.name).replace(str(unzip) + "/", "")
            text = text.replace(f"Failed to load shared library {lib.name}. ", "")
            raise FmuFileError(f"{self.archive.path.name}: cannot load its binary "
                               f"{lib.name}: {text}") from None
        finally:
            os.chdir(cwd)

    def _instantiate(self, logging_on: bool) -> None:
        fmu = self.fmu
        try:
            if self.fmi_version == 2:
                self._callbacks = cb = fmi2_callbacks(self.log.fmi2)
                fmu.instantiate(callbacks=cb, loggingOn=logging_on)
            else:
                fmu.instantiate(loggingOn=logging_on, logMessage=self.log.fmi3)
        except Exception:  # noqa: BLE001 - FMPy raises a plain Exception for NULL
            log = ("; FMU log: " + " | ".join(self.log.tail())) if self.log.lines else ""
            token = "GUID" if self.fmi_version == 2 else "instantiation token"
            raise FmuFileError(f"{self.archive.path.name}: the FMU refused to instantiate "
                               f"(instantiate returned NULL; a {token} that does not match the "
                               f"binary is a common cause){log}") from None
        self.component = fmu.component
        f = fmu._functions  # noqa: SLF001 - FMPy's table of loaded C functions
        self.functions = f
        if self.interface == "cs":
            self._step = f["fmi2DoStep" if self.fmi_version == 2 else "fmi3DoStep"]
        if self.fmi_version == 3 and self.interface == "cs":
            self._ev, self._term, self._early, self._last = c_bool(), c_bool(), c_bool(), \
                c_double()
            self._step_refs = (byref(self._ev), byref(self._term), byref(self._early),
                               byref(self._last))

    # -- status ----------------------------------------------------------------------------

    def call(self, what: str, fn, *args, t: float | None = None) -> Any:
        """Run an FMPy wrapper ``fn(*args)``; a Discard/Error/Fatal becomes FmuCallError."""
        from fmpy.fmi1 import FMICallException

        try:
            return fn(*args)
        except FMICallException as exc:
            self.failed_status = max(self.failed_status, exc.status)
            raise FmuCallError(what, exc.status, self.log.tail(), t) from None

    def check(self, what: str, status: int, t: float | None = None) -> int:
        """1 for Warning, 0 for OK; raise FmuCallError for anything worse."""
        if status <= 1:
            return status
        self.failed_status = max(self.failed_status, status)
        raise FmuCallError(what, status, self.log.tail(), t)

    # -- typed access (slow path: parameters, events, reports) -------------------------------

    def _accessor(self, verb: str, var: Variable):
        return getattr(self.fmu, verb + access_type(self.fmi_version, var.type))

    def get_variable(self, var: Variable) -> list[Any]:
        """Every value of ``var`` (one for scalars), as Python values."""
        get = self._accessor("get", var)
        if self.fmi_version == 2:
            out = self.call(f"get {var.name}", get, [var.vr])
        else:
            out = self.call(f"get {var.name}", get, [var.vr], self.table.size(var) or 1)
        return list(out)

    def get_element(self, el: Element) -> Any:
        return self.get_variable(el.var)[el.index]

    def set_variable(self, var: Variable, values: Sequence[Any]) -> None:
        """Set all of ``var`` (values already checked by :meth:`VariableTable.coerce`)."""
        s = self._accessor("set", var)
        vals = list(values)
        if var.type == "String":
            vals = [v if isinstance(v, bytes | str) else str(v) for v in vals]
        self.call(f"set {var.name}", s, [var.vr], vals)

    def set_element(self, el: Element, value: Any, current: Sequence[Any] | None = None) -> None:
        """Set one element; an array element is set by writing the whole array (FMI 3.0)."""
        if not el.var.is_array:
            self.set_variable(el.var, [value])
            return
        vals = list(current) if current is not None else self.get_variable(el.var)
        vals[el.index] = value
        self.set_variable(el.var, vals)

    # -- lifecycle ---------------------------------------------------------------------------

    def enter_configuration_mode(self) -> None:
        self.call("enterConfigurationMode", self.fmu.enterConfigurationMode)

    def exit_configuration_mode(self) -> None:
        self.call("exitConfigurationMode", self.fmu.exitConfigurationMode)

    def enter_initialization_mode(self, start_time: float, tolerance: float | None = None
                                  ) -> None:
        fmu = self.fmu
        if self.fmi_version == 2:
            self.call("setupExperiment", fmu.setupExperiment, tolerance, start_time, t=start_time)
            self.call("enterInitializationMode", fmu.enterInitializationMode, t=start_time)
        else:
            self.call("enterInitializationMode", fmu.enterInitializationMode, tolerance,
                      start_time, t=start_time)
        self.initialized = True

    def exit_initialization_mode(self, t: float | None = None) -> None:
        self.call("exitInitializationMode", self.fmu.exitInitializationMode, t=t)

    def do_step(self, t: float, h: float) -> int:
        """One co-simulation step (raw call). Returns 1 for Warning; raises otherwise."""
        if self.fmi_version == 2:
            st = self._step(self.component, t, h, 1)
            if st == 2 and self.terminated():
                raise FmuCallError("doStep", 0, self.log.tail(), t,
                                   text="the FMU terminated the simulation (fmi2Terminated)")
            return self.check("doStep", st, t) if st else 0
        st = self._step(self.component, t, h, True, *self._step_refs)
        w = self.check("doStep", st, t) if st else 0
        if self._term.value:
            raise FmuCallError("doStep", 0, self.log.tail(), t,
                               text="the FMU requested termination (terminateSimulation)")
        return w

    def terminated(self) -> bool:
        """FMI 2.0 co-simulation: after a Discard, whether the FMU ended the simulation."""
        if self.fmi_version != 2 or self.interface != "cs":
            return False
        from fmpy.fmi2 import fmi2Boolean

        flag = fmi2Boolean()
        st = self.functions["fmi2GetBooleanStatus"](self.component, 3, byref(flag))  # Terminated
        return st == 0 and bool(flag.value)

    def close(self) -> None:
        """Terminate (if initialized and allowed), free the instance, remove the files."""
        fmu, self.fmu = self.fmu, None
        if fmu is not None:
            try:
                if self.initialized and self.failed_status < 3:
                    fmu.terminate()
            except Exception:  # noqa: BLE001 - closing after an error: keep going
                pass
            try:
                if self.failed_status < 4:  # after Fatal no function may be called
                    fmu.freeInstance()  # also unloads the library
                else:
                    _free_library(fmu)
            except Exception:  # noqa: BLE001
                pass
        self.initialized = False
        self.archive.cleanup()


def _free_library(fmu: Any) -> None:
    try:
        fmu.freeLibrary()
    except Exception:  # noqa: BLE001 - best effort while unwinding
        pass


# -- per-period I/O -------------------------------------------------------------------------


class _Group:
    """One type group of a plan: the variables' vrs, a value buffer and the element map."""

    def __init__(self, inst: FmuInstance, kind: str, verb: str,
                 elements: list[tuple[int, Element]]):
        v = inst.fmi_version
        prefix = "fmi2" if v == 2 else "fmi3"
        self.fn = inst.functions[f"{prefix}{verb}{kind}"]
        ctype = (_C2 if v == 2 else _C3)[kind]
        variables: list[Variable] = []
        offset: dict[str, int] = {}
        for _, el in elements:
            if el.var.name not in offset:
                offset[el.var.name] = sum(inst.table.size(x) or 1 for x in variables)
                variables.append(el.var)
        self.n_vr = len(variables)
        self.n_values = sum(inst.table.size(x) or 1 for x in variables)
        self.vrs = (c_uint * self.n_vr)(*[x.vr for x in variables])
        self.buf = (ctype * self.n_values)()
        self.view = np.ctypeslib.as_array(self.buf)
        self.src = np.array([offset[el.var.name] + el.index for _, el in elements], dtype=np.intp)
        self.dst = np.array([pos for pos, _ in elements], dtype=np.intp)
        self.v3 = v == 3
        self.variables = variables

    def call(self, c) -> int:
        """The group's one get or set between instance ``c`` and its buffer; the status."""
        if self.v3:
            return self.fn(c, self.vrs, self.n_vr, self.buf, self.n_values)
        return self.fn(c, self.vrs, self.n_vr, self.buf)


def close_all(*parts) -> None:
    """``close()`` each of ``parts`` that is not None, in order (an integrator before its
    instance)."""
    for part in parts:
        if part is not None:
            part.close()


def fmi2_callbacks(logger):
    """FMI 2.0 callbacks with FMPy's memory functions and ``logger(env, name, status, category,
    message)``, which receives the message formatted with its printf arguments (FMPy's native
    proxy); keep the returned structure alive as long as the instance."""
    from fmpy.fmi2 import (
        calloc,
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
        free,
    )
    from fmpy.logging import addLoggerProxy

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))
    return cb


def _groups(inst: FmuInstance, elements: Sequence[Element], verb: str) -> list[_Group]:
    by_kind: dict[str, list[tuple[int, Element]]] = {}
    for pos, el in enumerate(elements):
        by_kind.setdefault(access_type(inst.fmi_version, el.var.type), []).append((pos, el))
    return [_Group(inst, k, verb, els) for k, els in by_kind.items()]


def _direct(inst: FmuInstance, elements: Sequence[Element]) -> bool:
    """True when the elements are scalar Reals/Float64s: one call straight into the array."""
    return all(not e.var.is_array and e.var.type in ("Real", "Float64") for e in elements)


class _Plan:
    """What the read and the write plan share: the elements' type groups, and for the usual
    all-Float64 scalar case one get or set straight between the FMU and the caller's array."""

    def __init__(self, inst: FmuInstance, elements: Sequence[Element], verb: str):
        self.inst, self.n, self.sets = inst, len(elements), verb == "Set"
        self.direct = _direct(inst, elements)
        self.groups = [] if self.direct else _groups(inst, elements, verb)
        self.function = inst.functions[f"fmi2{verb}Real" if inst.fmi_version == 2
                                       else f"fmi3{verb}Float64"]
        self.vrs = (c_uint * max(1, self.n))(*[e.var.vr for e in elements])
        self._arr: np.ndarray | None = None
        self._ptr = None

    def _exchange(self, arr: np.ndarray) -> int:
        """Get into or set from ``arr`` (contiguous float64); the worst status (<= Warning)."""
        what = "set inputs" if self.sets else "get outputs"
        c = self.inst.component
        if self.direct:
            if arr is not self._arr:
                if arr.dtype != np.float64 or not arr.flags.c_contiguous:
                    raise TypeError(f"{what}: expected a contiguous float64 array")
                self._arr, self._ptr = arr, arr.ctypes.data_as(POINTER(c_double))
            if self.inst.fmi_version == 2:
                st = self.function(c, self.vrs, self.n, self._ptr)
            else:
                st = self.function(c, self.vrs, self.n, self._ptr, self.n)
            return self.inst.check(what, st) if st else 0
        worst = 0
        for g in self.groups:
            if self.sets:
                g.view[g.src] = arr[g.dst]
            st = g.call(c)
            if st:
                worst = max(worst, self.inst.check(what, st))
            if not self.sets:
                arr[g.dst] = g.view[g.src]
        return worst


class ReadPlan(_Plan):
    """Reads fixed numeric elements into a float64 array: one get per type group present.

    For the usual all-Float64 scalar case the get writes straight into the destination array.
    """

    def __init__(self, inst: FmuInstance, elements: Sequence[Element]):
        super().__init__(inst, elements, "Get")

    def read(self, out: np.ndarray) -> int:
        """Fill ``out`` (contiguous float64); returns the worst status (<= Warning)."""
        return self._exchange(out)


class WritePlan(_Plan):
    """Writes a float64 array to fixed Real/Float elements: one set per type group present.

    Array elements are set by writing their whole array from a buffer that starts at the
    declared start values (:meth:`note` keeps it current when an event sets another element).
    """

    def __init__(self, inst: FmuInstance, elements: Sequence[Element]):
        bad = [e.name for e in elements if e.var.type not in FLOAT_TYPES]
        if bad:
            raise ValueError(f"write plans take Real/Float elements only: {bad}")
        super().__init__(inst, elements, "Set")
        for g in self.groups:
            k = 0
            for var in g.variables:
                for i in range(inst.table.size(var) or 1):
                    s = start_as_float(var, i)
                    g.view[k] = s if s is not None else 0.0
                    k += 1

    def note(self, el: Element, value: float) -> None:
        """An element of a planned array was set elsewhere: keep the buffer in step."""
        for g in self.groups:
            k = 0
            for var in g.variables:
                if var.name == el.var.name:
                    g.view[k + el.index] = value
                k += self.inst.table.size(var) or 1

    def write(self, values: np.ndarray) -> int:
        """Apply ``values`` (contiguous float64); returns the worst status (<= Warning)."""
        return self._exchange(values)


__all__ = ["STATUS_NAMES", "FmuCallError", "FmuInstance", "FmuLog", "ReadPlan", "WritePlan",
           "access_type", "close_all", "fmi2_callbacks"]
