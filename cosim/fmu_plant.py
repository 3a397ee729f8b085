"""The ``fmu`` plant kind: any FMI 2.0 / 3.0 FMU, co-simulation or model exchange.

Everything FMI goes through :mod:`cosim.fmi` (opening, variable table, typed access, instance,
model-exchange integration); this module is the :class:`cosim.plant.Plant` /
:class:`cosim.plant.FastPlant` on top: config checks with key paths, the lifecycle, status
handling, and the addresses for the compiled per-period path of :mod:`cosim.fastpath`.

Per period: one get and one set per type group present (usually only Float64, straight into
the master's frame) and one ``doStep``, or for model exchange one integration over the period
(:class:`cosim.fmi.MeIntegrator`). Status handling (FMI 2.0 section 2.1.3, FMI 3.0 section
2.2.3): ``OK`` continues; ``Warning`` continues and is counted (the first one's time and the
FMU's message are kept for the summary and the report); ``Discard``, ``Error``, ``Fatal`` and a
termination request stop the run with a :class:`cosim.errors.PlantError` naming the call, the
status, the time and the FMU's last (formatted) log lines. A NaN or infinity in an output
raises in the period it appears (in :meth:`FmuPlant.read`; the compiled path reports it as code
:data:`NONFINITE_CODE` to :meth:`FmuPlant.fast_status`).

Names: array elements of FMI 3.0 FMUs are ``name[i]`` / ``name[i,j]`` with 0-based indices
(:mod:`cosim.fmi.variables`), in the mapping, in events, in ``parameters`` and in the recorded
columns (``plant.y[0]``). Every numeric output (every integer type, Boolean, Enumeration,
Float32/64) is offered and read as float64; String and Binary outputs are listed in
``summary()["not_recorded"]``.

The ``[plant]`` keys (docs/config.md) are read and checked by :mod:`cosim.fmu_section`;
structural parameters are set in configuration mode, the others after instantiation.

The ``fmu`` plant kind's factory (:mod:`cosim.fmu_kind`) builds it; its constructor has the
factory signature ``FmuPlant(section, *, path, rate_hz, seed, out_dir)``.

Why this module is long: it is the whole Plant and FastPlant protocol of one FMU, each method
a few lines over :mod:`cosim.fmi`; the section's keys (:mod:`cosim.fmu_section`) live apart.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping, Sequence
from ctypes import c_void_p
from pathlib import Path
from typing import Any

import numpy as np

from cosim import fastpath
from cosim.errors import ConfigError, PlantError
from cosim.fmi import (
    FmuCallError,
    FmuFileError,
    FmuInstance,
    MeIntegrator,
    ReadPlan,
    VariableProblem,
    WritePlan,
)
from cosim.fmi.instance import close_all
from cosim.fmi.model_exchange import start_integrator
from cosim.fmi.variables import FLOAT_TYPES, start_as_float
from cosim.fmu_section import raise_all, read_section, resolve_fmu_path, set_parameter
from cosim.plant import PlantBase
from cosim.units import Unit, unit_definition

#: fast-path return code for a non-finite output (see :meth:`FmuPlant.fast_status`)
NONFINITE_CODE = 40


class FmuPlant(PlantBase):
    """An FMU as a :class:`cosim.plant.Plant` (see the module docstring).

    Parameters
    ----------
    section : dict
        The ``[plant]`` table.
    path : str
        Key path of ``section`` in the scenario, for error messages.
    rate_hz : float
        Controller rate; the FMU advances by ``h = 1 / rate_hz`` per period.
    seed : int
        Run seed; written to an FMU parameter named ``seed`` unless ``parameters`` set it.
    out_dir : Path or None
        Run directory (unused; the FMU is extracted to a temporary directory).
    """

    realtime = False

    def __init__(self, section: dict, *, path: str = "plant", rate_hz: float = 1000.0,
                 seed: int = 0, out_dir: Path | None = None):
        self.path, self.rate_hz, self.seed = path, float(rate_hz), int(seed)
        cfg = read_section(section, path, seed)
        self.fmu_path, self.archive, self.table = cfg.fmu_path, cfg.archive, cfg.table
        self.fmi_version = self.archive.fmi_version
        self.interface, self.solver, self.instance_name = cfg.interface, cfg.solver, \
            cfg.instance_name
        self.rel_tol, self.abs_tol, self.max_step_s = cfg.rel_tol, cfg.abs_tol, cfg.max_step_s
        self.model_identifier = self.archive.model_identifier(self.interface)
        #: the FMI call(s) one period's advance makes, for messages about it
        self.advance_call = "doStep" if self.interface == "cs" else \
            "the model-exchange integration"
        self.parameters, self._structural = cfg.parameters, cfg.structural
        #: signal name -> config key path, for messages (superseded by configure's key_paths)
        self.key_paths: dict[str, str] = {}
        self.inputs: tuple[str, ...] = ()
        self.outputs: tuple[str, ...] = ()
        self.warnings = 0
        self.first_warning: str | None = None
        self._fmu: FmuInstance | None = None
        self._me: MeIntegrator | None = None
        self._active = False
        self._t = 0.0

    # -- information ------------------------------------------------------------------------

    @property
    def output_names(self) -> list[str]:
        """Every numeric output element of the FMU (all of them are recorded)."""
        return self.table.element_names("output", numeric=True)

    @property
    def input_names(self) -> list[str]:
        return self.table.element_names("input")

    @property
    def not_recorded(self) -> list[str]:
        """String and Binary outputs (the recorder takes numbers only)."""
        return self.table.element_names("output", numeric=False)

    def start_value(self, name: str) -> float | None:
        """The value ``name`` starts with in this run (``parameters`` override, else start)."""
        try:
            el = self.table.resolve(name)
        except VariableProblem:
            return None
        vals = self.parameters.get(name) or self.parameters.get(el.var.name)
        if vals is not None:
            v = vals[0] if name in self.parameters else vals[el.index]
            return float(v) if isinstance(v, int | float) else None
        return start_as_float(el.var, el.index)

    def check_settable(self, name: str) -> str | None:
        """Problem with changing ``name`` during the run (events), or None."""
        return self.table.check_role(name, "settable")

    def check_value(self, name: str, value: Any) -> str | None:
        """Problem with setting ``name`` to ``value`` during the run, or None."""
        problem = self.check_settable(name)
        if problem:
            return problem
        try:
            self.table.coerce(self.table.resolve(name).var, value, lenient=True)
        except VariableProblem as exc:
            return str(exc)
        return None

    # -- lifecycle --------------------------------------------------------------------------

    def configure(self, inputs: Sequence[str], outputs: Sequence[str],
                  key_paths: Mapping[str, str] | None = None) -> None:
        """Check every signal, extract and instantiate the FMU, set the parameters.

        Mapped signals (those in ``key_paths``) and inputs must be Real/Float; other outputs
        (recorded only) must be numeric.
        """
        if key_paths:
            self.key_paths = dict(key_paths)
        problems = []
        for role, names in (("input", inputs), ("output", outputs)):
            for name in names:
                msg = self.table.check_role(name, role)
                if msg and role == "output" and name not in self.key_paths \
                        and "expected a Real" in msg and self.table.resolve(name).var.numeric:
                    msg = None  # recorded only: any numeric type is read as float64
                if msg:
                    problems.append((self.key_paths.get(name, self.path), msg))
        raise_all(problems)
        self.inputs, self.outputs = tuple(inputs), tuple(outputs)
        self._instantiate()

    def _instantiate(self) -> None:
        try:
            inst = FmuInstance(self.archive, self.table, self.interface, self.instance_name)
        except FmuFileError as exc:
            raise ConfigError(f"{self.path}.fmu", str(exc)) from None
        self._fmu = inst
        try:
            if self._structural and self.fmi_version == 3:
                inst.enter_configuration_mode()
                for name in self._structural:
                    self._set_parameter(name)
                inst.exit_configuration_mode()
            for name in self.parameters:
                if name not in self._structural:
                    self._set_parameter(name)
            self._in = [self.table.resolve(n) for n in self.inputs]
            self._reader = ReadPlan(inst, [self.table.resolve(n) for n in self.outputs])
            self._writer = WritePlan(inst, self._in)
        except BaseException:
            self.close()
            raise
        self._zero_in = np.zeros(len(self.inputs))

    def _set_parameter(self, name: str) -> None:
        set_parameter(self._fmu, self.table, name, self.parameters[name],
                      f"{self.path}.parameters.{name}")

    def activate(self, start_time: float) -> None:
        """Initialize the FMU at ``start_time`` with zero commands on the mapped inputs."""
        inst = self._fmu
        if inst is None:
            raise PlantError("activate() before configure()")
        self.start_time = self._t = float(start_time)
        try:
            tol = self.rel_tol if self.interface == "me" else None
            inst.enter_initialization_mode(start_time, tol)
            self.write(self._zero_in)
            inst.exit_initialization_mode(start_time)
            if self.interface == "me":
                self._me = start_integrator(inst, start_time, 1.0 / self.rate_hz,
                                            solver=self.solver, rel_tol=self.rel_tol,
                                            abs_tol=self.abs_tol, max_step_s=self.max_step_s)
        except FmuCallError as exc:
            raise PlantError(f"FMU initialization failed: {exc}", start_time) from None
        self._active = True

    def _warn(self, call: str, t: float | None) -> None:
        self.warnings += 1
        if self.first_warning is None:
            logs = [m for m in self._fmu.log.lines if m.startswith("[Warning]")]
            at = f" at t = {t:.6g} s" if t is not None else ""
            self.first_warning = f"{call}{at}" + (f": {logs[0]}" if logs else "")

    def _io(self, call: str, plan_call, values: np.ndarray) -> None:
        """``plan_call(values)`` of a read or write plan: a Warning counted, a failure raised
        as PlantError."""
        try:
            if plan_call(values):
                self._warn(call, self._t)
        except FmuCallError as exc:
            raise PlantError(str(exc), self._t) from None

    def read(self, out: np.ndarray) -> None:
        """Fill ``out`` with the configured outputs; a NaN or infinity raises PlantError."""
        self._io("get outputs", self._reader.read, out)
        s = out.sum()
        if s - s != 0.0:
            self._check_finite(out, self._t)

    def _check_finite(self, values: np.ndarray, t: float) -> None:
        bad = np.nonzero(~np.isfinite(values))[0]
        if bad.size:
            i = int(bad[0])
            raise PlantError(f"non-finite plant output 'plant.{self.outputs[i]}' "
                             f"({values[i]}) after the FMU's step", t)

    def write(self, values: np.ndarray) -> None:
        """Apply ``values`` to the configured inputs (one set per type group)."""
        self._io("set inputs", self._writer.write, values)

    def advance(self, t: float, h: float) -> None:
        """``doStep(t, h)``, or integrate a model-exchange FMU over the period."""
        try:
            if self._me is not None:
                self._me.advance(t, h)
            elif self._fmu.do_step(t, h):
                self._warn("doStep", t)
        except FmuCallError as exc:
            raise PlantError(str(exc), t) from None
        self._t = t + h

    def set_value(self, name: str, value: Any) -> None:
        """Set a named input or tunable parameter now (scenario events), type-checked."""
        try:
            el = self.table.resolve(name)
            v = self.table.coerce(el.var, value, lenient=True)
        except VariableProblem as exc:
            raise PlantError(f"{name}: {exc}", self._t) from None
        inst = self._fmu
        event = self._me is not None and not (el.var.causality == "input"
                                              and el.var.variability == "continuous")
        try:
            if event:
                self._me.enter_event_mode()
            inst.set_element(el, v)
            if event:
                self._me.event(self._t, "set")
        except FmuCallError as exc:
            raise PlantError(f"setting {name} = {value!r} failed: {exc}", self._t) from None
        if el.var.is_array and el.var.type in FLOAT_TYPES:
            self._writer.note(el, float(v))

    def get_value(self, name: str) -> float:
        """Current value of a numeric element (slow path, for tests and reports)."""
        return float(self._fmu.get_element(self.table.resolve(name)))

    @property
    def me_events(self) -> list[tuple[float, str]]:
        """(time, kind) of every model-exchange event handled so far."""
        return list(self._me.events) if self._me is not None else []

    def deactivate(self) -> None:
        """Zero the mapped inputs (safe command). Safe to call more than once."""
        if self._active and self._fmu is not None:
            self._active = False
            if self._fmu.failed_status >= 3:
                return  # the instance may not be called any more
            try:
                self.write(np.zeros(len(self.inputs)))
            except PlantError:
                pass

    def close(self) -> None:
        """Terminate and free the instance, remove the extracted FMU. Safe to call again."""
        me, inst, self._me, self._fmu = self._me, self._fmu, None, None
        close_all(me, inst)
        self.archive.cleanup()

    def unit(self, name: str) -> Unit | None:
        """The unit the FMU declares for ``name`` (with its definition, when it has one)."""
        try:
            el = self.table.resolve(name)
        except VariableProblem:
            return None
        return unit_definition(self.table.md, el.var.unit)

    # -- compiled fast path (cosim.fastpath) --------------------------------------------------

    @property
    def fast_post(self):
        return fastpath.post_fmi2 if self.fmi_version == 2 else fastpath.post_fmi3

    def fast_warm_up(self) -> None:
        fastpath.warm_up((self.fmi_version,))

    def fast_finish(self, ctx: np.ndarray, t: float) -> None:
        w = int(ctx[fastpath.F_WARN])
        ctx[fastpath.F_WARN] = 0
        self.fast_status(0, t, w)

    def fast_context(self, frame: np.ndarray, out_slot: int, in_slot: int) -> np.ndarray | None:
        """Addresses for :mod:`cosim.fastpath`: outputs go to ``frame[out_slot:]``, inputs are
        taken from ``frame[in_slot:]``. None when the fast path cannot be used: model exchange,
        or outputs/inputs that are not all scalar Float64 (the protocol path then reads one
        type group per call)."""
        inst = self._fmu
        if inst is None or not self._active or not frame.flags.c_contiguous \
                or self._me is not None or not (self._reader.direct and self._writer.direct):
            return None
        addr = ctypes.cast
        ctx = fastpath.new_context()
        ctx[fastpath.F_GET] = addr(self._reader.function, c_void_p).value
        ctx[fastpath.F_SET] = addr(self._writer.function, c_void_p).value
        ctx[fastpath.F_STEP] = addr(inst.functions["fmi2DoStep" if self.fmi_version == 2
                                              else "fmi3DoStep"], c_void_p).value
        ctx[fastpath.F_COMP] = int(inst.component)
        ctx[fastpath.F_VROUT] = ctypes.addressof(self._reader.vrs)
        ctx[fastpath.F_NOUT] = len(self.outputs)
        ctx[fastpath.F_VRIN] = ctypes.addressof(self._writer.vrs)
        ctx[fastpath.F_NIN] = len(self.inputs)
        ctx[fastpath.CTX_FRAME] = frame.ctypes.data
        self._fast_frame, self._fast_out = frame, out_slot  # alive while the addresses are used
        return ctx

    def fast_status(self, code: int, t: float, warnings: int) -> None:
        """Account ``warnings`` Warning statuses of the compiled path and turn a non-zero
        return ``code`` into the PlantError :meth:`advance` would raise.

        The master calls this with the code of every failing period, and once with code 0
        and ``ctx[F_WARN]`` when the loop ends.
        """
        warnings = int(warnings)
        if warnings:
            self._warn("doStep", None)  # keeps the first one's message
            self.warnings += warnings - 1
        if not code:
            return
        if code == NONFINITE_CODE:
            y = self._fast_frame[self._fast_out:self._fast_out + len(self.outputs)]
            self._check_finite(y, t + 1.0 / self.rate_hz)
            return
        raise PlantError(fastpath.failure(int(code), self._fmu, t), t)

    # -- reports ----------------------------------------------------------------------------

    def summary(self) -> dict[str, Any]:
        out = {
            "fmu": self.fmu_path.name,
            "model_identifier": self.model_identifier,
            "fmi_version": self.fmi_version,
            "interface": self.interface,
            "generation_tool": self.archive.model_description.generationTool,
            "fmu_warnings": self.warnings,
            "first_warning": self.first_warning,
            "not_recorded": self.not_recorded,
        }
        if self.interface == "me":
            out.update(solver=self.solver, rel_tol=self.rel_tol, abs_tol=self.abs_tol,
                       max_step_s=self.max_step_s, me_events=len(self.me_events))
        if self._structural:
            out["structural_parameters"] = dict(self._structural)
        return out

    def report(self) -> str:
        kind = "CS" if self.interface == "cs" else f"ME, {self.solver}"
        w = ""
        if self.warnings:
            w = f", {self.warnings} FMU warnings (first: {self.first_warning})"
        return f"plant: {self.fmu_path.name} (FMI {self.fmi_version}.0 {kind}){w}"


__all__ = ["FmuPlant", "NONFINITE_CODE", "resolve_fmu_path"]
