"""The ``fmu`` plant kind: any FMI 2.0 / 3.0 co-simulation FMU behind the plant seam.

The adapter uses FMPy's low-level classes (:class:`fmpy.fmi2.FMU2Slave`,
:class:`fmpy.fmi3.FMU3Slave`) for loading and instantiation, and calls the raw ctypes
functions ``fmi2GetReal`` / ``fmi2SetReal`` / ``fmi2DoStep`` (``fmi3GetFloat64`` /
``fmi3SetFloat64`` / ``fmi3DoStep``) in the per-period path with value-reference arrays and
value pointers bound once in :meth:`FmuPlant.configure`: one get, one set and one step call per
period, no dictionary look-ups and no allocations.

Status handling (FMI 2.0 section 2.1.3, FMI 3.0 section 2.2.3): ``OK`` continues; ``Warning``
continues and is counted (reported in the summary); ``Discard``, ``Error`` and ``Fatal`` stop the
run with a :class:`cosim.errors.PlantError` naming the call, the status, the time and the FMU's
last log messages. An FMI 3.0 ``terminateSimulation`` request stops the run the same way.

The entry point ``cosim.fmu_plant:FmuPlant`` is the class itself: its constructor has the
factory signature ``FmuPlant(section, *, path, rate_hz, seed, out_dir)`` of
:func:`cosim.plant.load_plant`.

``[plant]`` keys used here (the schema is in docs/config.md): ``fmu`` (``"builtin"`` or a path to
an ``.fmu``), ``fmi_version`` (2 or 3; which built-in FMU to use), ``parameters`` (name -> value,
set after instantiation, before initialization: parameters and inputs alike), ``instance_name``.
``kind`` and ``mapping`` belong to the scenario and are ignored here.
"""

from __future__ import annotations

import ctypes
import shutil
from collections import deque
from collections.abc import Sequence
from ctypes import POINTER, byref, c_double, c_uint, c_void_p
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import ConfigError, PlantConfigError, PlantError
from cosim.plant import PlantBase
from cosim.validation import closest

STATUS_NAMES = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}

_REAL_TYPES = {"Real", "Float64", "Float32"}
_INT_TYPES = {"Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
              "UInt64", "Enumeration"}
_SECTION_KEYS = {"kind", "fmu", "fmi_version", "parameters", "mapping", "instance_name"}


def resolve_fmu_path(fmu: str, fmi_version: int = 2, base_dir: Path | None = None) -> Path:
    """Return the .fmu file for ``fmu`` (``"builtin"`` builds the built-in plant on first use)."""
    if fmu == "builtin":
        from fmu_plants.build import ensure_built

        return Path(ensure_built(fmi_version))
    p = Path(fmu).expanduser()
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    return p


class FmuVariables:
    """Variable table of a model description: name -> (vr, causality, variability, type, start)."""

    def __init__(self, model_description: Any):
        self.md = model_description
        self.fmi_version = int(str(model_description.fmiVersion).split(".")[0])
        self.by_name = {v.name: v for v in model_description.modelVariables}

    def names(self, causality: str | None = None) -> list[str]:
        return [
            n for n, v in self.by_name.items() if causality is None or v.causality == causality
        ]

    def start(self, name: str) -> float | None:
        v = self.by_name.get(name)
        if v is None or v.start is None:
            return None
        try:
            if v.type == "Boolean":
                return float(str(v.start).lower() in ("true", "1"))
            return float(v.start)
        except (TypeError, ValueError):
            return None

    def check(self, name: str, role: str) -> str | None:
        """Problem with using ``name`` as ``role`` ('input', 'output', 'settable'), or None."""
        v = self.by_name.get(name)
        if v is None:
            return f"FMU has no variable {name!r}{closest(name, list(self.by_name))}"
        if role == "input":
            if v.causality != "input":
                return (
                    f"FMU variable {name!r} has causality {v.causality!r}, expected 'input'"
                    f"{closest(name, self.names('input'))}"
                )
        elif role == "output":
            if v.causality != "output":
                return (
                    f"FMU variable {name!r} has causality {v.causality!r}, expected 'output'"
                    f"{closest(name, self.names('output'))}"
                )
        elif role == "settable":
            ok = v.causality == "input" or (
                v.causality == "parameter" and v.variability == "tunable"
            )
            if not ok:
                return (
                    f"FMU variable {name!r} (causality {v.causality!r}, variability "
                    f"{v.variability!r}) cannot be changed during a run: expected an input or "
                    "a tunable parameter"
                )
        if role in ("input", "output") and v.type not in _REAL_TYPES:
            return f"FMU variable {name!r} has type {v.type}, expected a Real (Float64)"
        return None


class FmuPlant(PlantBase):
    """A co-simulation FMU as a :class:`cosim.plant.Plant`.

    Parameters
    ----------
    section : dict
        The ``[plant]`` table (see module docstring).
    path : str
        Key path of ``section`` in the scenario, for error messages.
    rate_hz : float
        Controller rate; the FMU is stepped with ``h = 1 / rate_hz``.
    seed : int
        Run seed; written to an FMU parameter named ``seed`` unless ``parameters`` set it.
    out_dir : Path or None
        Run directory (unused; the FMU is extracted to a temporary directory).
    """

    realtime = False

    def __init__(
        self,
        section: dict,
        *,
        path: str = "plant",
        rate_hz: float = 1000.0,
        seed: int = 0,
        out_dir: Path | None = None,
    ):
        from fmpy import read_model_description

        section = dict(section or {})
        for key in section:
            if key not in _SECTION_KEYS:
                raise ConfigError(
                    f"{path}.{key}",
                    f"unknown key{closest(key, sorted(_SECTION_KEYS))}; expected one of "
                    + ", ".join(sorted(_SECTION_KEYS)),
                )
        self.path = path
        self.rate_hz = float(rate_hz)
        self.seed = int(seed)
        fmi_version = int(section.get("fmi_version", 2))
        if fmi_version not in (2, 3):
            raise ConfigError(f"{path}.fmi_version", f"expected 2 or 3, found {fmi_version!r}")
        fmu = section.get("fmu", "builtin")
        self.fmu_path = resolve_fmu_path(str(fmu), fmi_version)
        if not self.fmu_path.is_file():
            raise ConfigError(f"{path}.fmu", f"expected an .fmu file, found {str(fmu)!r}: no such "
                              "file")
        try:
            md = read_model_description(str(self.fmu_path), validate=False)
        except Exception as exc:  # noqa: BLE001 - any unreadable archive is a config error
            raise ConfigError(f"{path}.fmu", f"cannot read {self.fmu_path.name}: {exc}") from exc
        if md.coSimulation is None:
            raise ConfigError(f"{path}.fmu", f"{self.fmu_path.name} has no co-simulation interface")
        self.variables = FmuVariables(md)
        self.fmi_version = self.variables.fmi_version
        self.model_identifier = md.coSimulation.modelIdentifier
        self.instance_name = str(section.get("instance_name", "plant"))
        params = dict(section.get("parameters", {}) or {})
        problems = []
        for name, value in params.items():
            v = self.variables.by_name.get(name)
            if v is None:
                problems.append((f"{path}.parameters.{name}",
                                 f"FMU has no variable {name!r}"
                                 f"{closest(name, list(self.variables.by_name))}"))
            elif v.causality not in ("parameter", "input"):
                problems.append((f"{path}.parameters.{name}",
                                 f"FMU variable {name!r} has causality {v.causality!r}, expected "
                                 "a parameter or an input"))
            elif not isinstance(value, bool | int | float | str):
                problems.append((f"{path}.parameters.{name}",
                                 f"expected a number, boolean or string, found "
                                 f"{type(value).__name__}"))
        if problems:
            raise PlantConfigError(problems[0][0], "; ".join(
                p[1] if i == 0 else f"{p[0]}: {p[1]}" for i, p in enumerate(problems)))
        if "seed" in self.variables.by_name and "seed" not in params:
            if self.variables.by_name["seed"].causality == "parameter":
                params["seed"] = self.seed
        self.parameters = params
        #: optional name -> config key path, for error messages (set by the scenario builder)
        self.key_paths: dict[str, str] = {}
        self.inputs: tuple[str, ...] = ()
        self.outputs: tuple[str, ...] = ()
        self.warnings = 0
        self.log: deque[str] = deque(maxlen=20)
        self._fmu = None
        self._unzip_dir: str | None = None
        self._active = False
        self._initialized = False
        #: worst status seen (FMI 2.0 2.1.3: after Error only reset/free, after Fatal nothing)
        self._failed_status = 0

    # -- information ------------------------------------------------------------------------

    @property
    def output_names(self) -> list[str]:
        """Every output variable of the FMU (all of them are recorded)."""
        return self.variables.names("output")

    @property
    def input_names(self) -> list[str]:
        return self.variables.names("input")

    def start_value(self, name: str) -> float | None:
        """The value ``name`` starts with in this run (``parameters`` override, else start)."""
        if name in self.parameters:
            try:
                return float(self.parameters[name])
            except (TypeError, ValueError):
                return None
        return self.variables.start(name)

    def check_settable(self, name: str) -> str | None:
        """Problem with changing ``name`` during the run (events), or None."""
        return self.variables.check(name, "settable")

    # -- lifecycle --------------------------------------------------------------------------

    def configure(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        """Check every mapped signal, extract and instantiate the FMU, set the parameters."""
        problems = []
        for role, names in (("input", inputs), ("output", outputs)):
            for name in names:
                msg = self.variables.check(name, role)
                if msg:
                    problems.append((self.key_paths.get(name, self.path), msg))
        if problems:
            raise PlantConfigError(problems[0][0], "; ".join(
                p[1] if i == 0 else f"{p[0]}: {p[1]}" for i, p in enumerate(problems)))
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self._instantiate()

    def _log_message(self, *args) -> None:
        # FMI 2: (env, instanceName, status, category, message); FMI 3: (env, status, cat, msg)
        try:
            msg = args[-1].decode("utf-8", "replace") if args[-1] else ""
            status = args[2] if len(args) == 5 else args[1]
        except Exception:  # noqa: BLE001 - a logger must never raise into C
            return
        self.log.append(f"[{STATUS_NAMES.get(status, status)}] {msg}")

    def _instantiate(self) -> None:
        from fmpy import extract

        self._unzip_dir = extract(str(self.fmu_path))
        md = self.variables.md
        kwargs = dict(
            guid=md.guid,
            unzipDirectory=self._unzip_dir,
            modelIdentifier=self.model_identifier,
            instanceName=self.instance_name,
        )
        try:
            if self.fmi_version == 2:
                from fmpy import calloc, free
                from fmpy.fmi2 import (
                    FMU2Slave,
                    fmi2CallbackAllocateMemoryTYPE,
                    fmi2CallbackFreeMemoryTYPE,
                    fmi2CallbackFunctions,
                    fmi2CallbackLoggerTYPE,
                )

                fmu = FMU2Slave(**kwargs)
                cb = fmi2CallbackFunctions()
                cb.logger = fmi2CallbackLoggerTYPE(self._log_message)
                cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
                cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
                self._callbacks = cb
                fmu.instantiate(callbacks=cb, loggingOn=False)
            else:
                from fmpy.fmi3 import FMU3Slave

                fmu = FMU3Slave(**kwargs)
                fmu.instantiate(logMessage=self._log_message)
        except Exception as exc:  # noqa: BLE001
            self._cleanup_dir()
            raise PlantError(f"cannot instantiate {self.fmu_path.name}: {exc}{self._last_log()}"
                             ) from exc
        self._fmu = fmu
        self._c = fmu.component
        f = fmu._functions
        if self.fmi_version == 2:
            self._get = f["fmi2GetReal"]
            self._set = f["fmi2SetReal"]
            self._do_step = f["fmi2DoStep"]
        else:
            self._get = f["fmi3GetFloat64"]
            self._set = f["fmi3SetFloat64"]
            self._do_step = f["fmi3DoStep"]
            self._ev = ctypes.c_bool()
            self._term = ctypes.c_bool()
            self._early = ctypes.c_bool()
            self._last_t = c_double()
            self._ev_p, self._term_p = byref(self._ev), byref(self._term)
            self._early_p, self._last_t_p = byref(self._early), byref(self._last_t)
        vr = self.variables.by_name
        self._n_in = len(self.inputs)
        self._n_out = len(self.outputs)
        self._vr_in = (c_uint * max(1, self._n_in))(*[vr[n].valueReference for n in self.inputs])
        self._vr_out = (c_uint * max(1, self._n_out))(
            *[vr[n].valueReference for n in self.outputs])
        self._zero_in = np.zeros(max(1, self._n_in))
        self._in_arr = None
        self._out_arr = None
        self._one = (c_double * 1)()
        self._one_vr = (c_uint * 1)()
        try:
            for name, value in self.parameters.items():
                self._set_variable(name, value)
        except PlantError:
            self.close()
            raise

    def activate(self, start_time: float) -> None:
        """Initialize the FMU at ``start_time`` with zero commands on the mapped inputs."""
        if self._fmu is None:
            raise PlantError("activate() before configure()")
        self.start_time = float(start_time)
        fmu = self._fmu
        try:
            if self.fmi_version == 2:
                fmu.setupExperiment(startTime=start_time)
                fmu.enterInitializationMode()
                self.write(self._zero_in[: self._n_in])
                fmu.exitInitializationMode()
            else:
                fmu.enterInitializationMode(startTime=start_time)
                self.write(self._zero_in[: self._n_in])
                fmu.exitInitializationMode()
        except PlantError:
            raise
        except Exception as exc:  # noqa: BLE001 - fmpy raises FMICallException
            raise PlantError(f"FMU initialization failed: {exc}{self._last_log()}",
                             start_time) from exc
        self._initialized = True
        self._active = True

    def _bind_in(self, values: np.ndarray) -> None:
        if values.dtype != np.float64 or not values.flags.c_contiguous:
            raise TypeError("plant inputs must be a contiguous float64 array")
        self._in_arr = values
        self._in_ptr = values.ctypes.data_as(POINTER(c_double))

    def _bind_out(self, out: np.ndarray) -> None:
        if out.dtype != np.float64 or not out.flags.c_contiguous:
            raise TypeError("plant outputs must go to a contiguous float64 array")
        self._out_arr = out
        self._out_ptr = out.ctypes.data_as(POINTER(c_double))

    def read(self, out: np.ndarray) -> None:
        """Fill ``out`` with the configured outputs: one ``fmi2GetReal`` call."""
        if out is not self._out_arr:
            self._bind_out(out)
        if self.fmi_version == 2:
            st = self._get(self._c, self._vr_out, self._n_out, self._out_ptr)
        else:
            st = self._get(self._c, self._vr_out, self._n_out, self._out_ptr, self._n_out)
        if st:
            self._status("get outputs", st, None)

    def write(self, values: np.ndarray) -> None:
        """Apply ``values`` to the configured inputs: one ``fmi2SetReal`` call."""
        if values is not self._in_arr:
            self._bind_in(values)
        if self.fmi_version == 2:
            st = self._set(self._c, self._vr_in, self._n_in, self._in_ptr)
        else:
            st = self._set(self._c, self._vr_in, self._n_in, self._in_ptr, self._n_in)
        if st:
            self._status("set inputs", st, None)

    def advance(self, t: float, h: float) -> None:
        """``doStep(t, h)``; anything worse than Warning raises :class:`PlantError`."""
        if self.fmi_version == 2:
            st = self._do_step(self._c, t, h, 1)
            if st:
                self._status("doStep", st, t)
        else:
            st = self._do_step(self._c, t, h, True, self._ev_p, self._term_p, self._early_p,
                               self._last_t_p)
            if st:
                self._status("doStep", st, t)
            if self._term.value:
                raise PlantError(f"the FMU requested termination{self._last_log()}", t)

    def _last_log(self) -> str:
        return ("; FMU log: " + " | ".join(list(self.log)[-5:])) if self.log else ""

    def _status(self, call: str, st: int, t: float | None) -> None:
        if st == 1:
            self.warnings += 1
            return
        self._failed_status = max(self._failed_status, st)
        name = STATUS_NAMES.get(st, str(st))
        what = "discarded the step" if st == 2 else f"returned {name}"
        raise PlantError(f"FMU {call} {what} (status {name}){self._last_log()}", t)

    def _set_variable(self, name: str, value: Any) -> None:
        v = self.variables.by_name[name]
        fmu = self._fmu
        try:
            if v.type in _REAL_TYPES:
                fmu.setReal([v.valueReference], [float(value)]) if self.fmi_version == 2 else \
                    fmu.setFloat64([v.valueReference], [float(value)])
            elif v.type in _INT_TYPES:
                if isinstance(value, float) and not float(value).is_integer():
                    raise PlantError(f"{name} is an {v.type}, got {value!r}")
                if self.fmi_version == 2:
                    fmu.setInteger([v.valueReference], [int(value)])
                else:
                    setter = getattr(fmu, "set" + ("Int32" if v.type == "Enumeration"
                                                   else v.type))
                    setter([v.valueReference], [int(value)])
            elif v.type == "Boolean":
                fmu.setBoolean([v.valueReference], [bool(value)])
            elif v.type == "String":
                fmu.setString([v.valueReference], [str(value)])
            else:
                raise PlantError(f"cannot set {name}: unsupported type {v.type}")
        except PlantError:
            raise
        except Exception as exc:  # noqa: BLE001 - fmpy raises FMICallException
            raise PlantError(f"setting {name} = {value!r} failed: {exc}{self._last_log()}"
                             ) from exc

    def set_value(self, name: str, value: float) -> None:
        """Set a named input or tunable parameter now (scenario events)."""
        if name not in self.variables.by_name:
            raise PlantError(f"FMU has no variable {name!r}"
                             f"{closest(name, list(self.variables.by_name))}")
        self._set_variable(name, value)

    def get_value(self, name: str) -> float:
        """Current value of a Real variable (slow path, for tests and reports)."""
        v = self.variables.by_name[name]
        if self.fmi_version == 2:
            return float(self._fmu.getReal([v.valueReference])[0])
        return float(self._fmu.getFloat64([v.valueReference])[0])

    def deactivate(self) -> None:
        """Zero the mapped inputs (safe command). Safe to call more than once."""
        if self._active and self._fmu is not None:
            self._active = False
            if self._failed_status >= 3:
                return  # the instance may not be called any more
            try:
                self.write(np.zeros(max(1, self._n_in)))
            except PlantError:
                pass

    def _cleanup_dir(self) -> None:
        if self._unzip_dir:
            shutil.rmtree(self._unzip_dir, ignore_errors=True)
            self._unzip_dir = None

    def close(self) -> None:
        """Terminate and free the instance, remove the extracted FMU. Safe to call again."""
        fmu, self._fmu = self._fmu, None
        if fmu is not None:
            try:
                if self._initialized and self._failed_status < 3:
                    fmu.terminate()
            except Exception:  # noqa: BLE001 - closing after an error: keep going
                pass
            try:
                if self._failed_status < 4:  # after Fatal no function may be called
                    fmu.freeInstance()
            except Exception:  # noqa: BLE001
                pass
        self._initialized = False
        self._cleanup_dir()

    # -- compiled fast path (cosim.fastpath) --------------------------------------------------

    def fast_context(self, frame: np.ndarray, out_slot: int, in_slot: int) -> np.ndarray | None:
        """Addresses for :mod:`cosim.fastpath`: outputs go to ``frame[out_slot:]``, inputs are
        taken from ``frame[in_slot:]``. None if the fast path cannot be used."""
        from cosim import fastpath as F

        if self._fmu is None or not self._active or not frame.flags.c_contiguous:
            return None
        addr = ctypes.cast
        ctx = F.new_context()
        ctx[F.CTX_GET] = addr(self._get, c_void_p).value
        ctx[F.CTX_SET] = addr(self._set, c_void_p).value
        ctx[F.CTX_STEP] = addr(self._do_step, c_void_p).value
        ctx[F.CTX_COMP] = int(self._c)
        ctx[F.CTX_VR_OUT] = ctypes.addressof(self._vr_out)
        ctx[F.CTX_N_OUT] = self._n_out
        ctx[F.CTX_VR_IN] = ctypes.addressof(self._vr_in)
        ctx[F.CTX_N_IN] = self._n_in
        ctx[F.CTX_FRAME] = frame.ctypes.data
        self._fast_frame = frame  # keep it alive while the addresses are in use
        return ctx

    def fast_status(self, code: int, t: float, warnings: int) -> None:
        """Turn a fast-path return code into the PlantError :meth:`advance` would raise."""
        from cosim import fastpath as F

        self.warnings += int(warnings)
        if code == 32:
            raise PlantError(f"the FMU requested termination{self._last_log()}", t)
        call, st = divmod(int(code), 8)
        self._status(F.CALL_NAMES.get(call, "call"), st, t if call == 2 else t)

    # -- reports ----------------------------------------------------------------------------

    def summary(self) -> dict[str, Any]:
        return {
            "fmu": self.fmu_path.name,
            "model_identifier": self.model_identifier,
            "fmi_version": self.fmi_version,
            "generation_tool": getattr(self.variables.md, "generationTool", None),
            "fmu_warnings": self.warnings,
        }

    def report(self) -> str:
        w = f", {self.warnings} FMU warnings" if self.warnings else ""
        return f"plant: {self.fmu_path.name} (FMI {self.fmi_version}.0 CS){w}"


__all__ = ["FmuPlant", "FmuVariables", "resolve_fmu_path"]
