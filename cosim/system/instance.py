"""One FMU instance of a system, and the layout of the system's values and context.

:class:`SystemInstance` is an instance as :class:`cosim.system.plant.FmuSystem` drives it:
opened and checked like a single FMU (:func:`cosim.fmu_section.read_section`), instantiated with
its parameters, and per period *pushed* (its inputs from their sources, one set), *stepped* (one
``doStep``, or the model-exchange integrator over the period) and *pulled* (one get of its
outputs). Statuses follow the single FMU's rules; messages start with the instance's name.

:func:`build_context` lays out the values (system inputs, then per instance its outputs, Float
inputs and other inputs) and fills the context of :mod:`cosim.system.fastpath`.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from ctypes import c_void_p

import numpy as np

from cosim.errors import ConfigError, PlantError
from cosim.fastpath import failure
from cosim.fmi import FmuCallError, FmuFileError, FmuInstance, MeIntegrator, ReadPlan, WritePlan
from cosim.fmi.instance import close_all
from cosim.fmi.model_exchange import start_integrator
from cosim.fmi.variables import FLOAT_TYPES, Element, start_as_float
from cosim.fmu_section import FmuSection, read_section, set_parameter
from cosim.system import fastpath
from cosim.system.graph import Link
from cosim.system.spec import InstanceSpec
from cosim.system.typed import TypedWriter

__all__ = ["SystemInstance", "build_context"]


class SystemInstance:
    """One instance: its checked section, the FMU, the per-period plans and its warnings."""

    def __init__(self, spec: InstanceSpec, seed: int):
        self.spec, self.name, self.path = spec, spec.name, spec.path
        self.cfg: FmuSection = _read(spec, seed)
        self.table = self.cfg.table
        self.fmu: FmuInstance | None = None
        self.me: MeIntegrator | None = None
        self.warnings = 0
        self.first_warning: str | None = None
        self.outs: list[Element] = []  # got every period (connection sources, configured)
        self.fins: list[Element] = []  # Float inputs set every period
        self.others: list[Element] = []  # other inputs fed by connections
        self.typed: TypedWriter | None = None

    @property
    def cs(self) -> bool:
        return self.cfg.interface == "cs"

    def add(self, group: list[Element], el: Element) -> None:
        if all(e.name != el.name for e in group):
            group.append(el)

    # -- instantiation ---------------------------------------------------------------------

    def instantiate(self) -> None:
        """Load and instantiate; structural parameters in configuration mode, then the rest."""
        cfg = self.cfg
        try:
            self.fmu = FmuInstance(cfg.archive, self.table, cfg.interface, self.name)
        except FmuFileError as exc:
            raise ConfigError(f"{self.path}.fmu", str(exc)) from None
        if cfg.structural and cfg.archive.fmi_version == 3:
            self.fmu.enter_configuration_mode()
            for name in cfg.structural:
                self._set_parameter(name)
            self.fmu.exit_configuration_mode()
        for name in cfg.parameters:
            if name not in cfg.structural:
                self._set_parameter(name)

    def _set_parameter(self, name: str) -> None:
        set_parameter(self.fmu, self.table, name, self.cfg.parameters[name],
                      self.spec.param_paths.get(name, f"{self.path}.parameters.{name}"))

    def plans(self, vals: np.ndarray, o0: int, f0: int, others: Sequence[int]) -> dict:
        """Read and write plans on the value slots; the compiled row's fields (empty when the
        instance cannot be stepped by the compiled path)."""
        inst = self.fmu
        self.out_view = vals[o0:o0 + len(self.outs)]
        self.in_view = vals[f0:f0 + len(self.fins)]
        self.reader = ReadPlan(inst, self.outs)
        self.writer = WritePlan(inst, self.fins)
        self.typed = TypedWriter(inst, self.others, others) if self.others else None
        if not (self.cs and self.reader.direct and self.writer.direct and self.typed is None):
            return {}
        addr = ctypes.cast
        step = inst.functions["fmi2DoStep" if inst.fmi_version == 2 else "fmi3DoStep"]
        return dict(comp=int(inst.component), set=addr(self.writer.function, c_void_p).value,
                    get=addr(self.reader.function, c_void_p).value,
                    step=addr(step, c_void_p).value, vr_in=ctypes.addressof(self.writer.vrs),
                    n_in=len(self.fins), in_off=f0, vr_out=ctypes.addressof(self.reader.vrs),
                    n_out=len(self.outs), out_off=o0)

    # -- per period ------------------------------------------------------------------------

    def push(self, ctx: np.ndarray, vals: np.ndarray, row: int) -> None:
        """Inputs from their sources (row ``row`` of the context), and one set of them."""
        fastpath.apply_links(ctx, row)
        if self.fins and self.writer.write(self.in_view):
            self.warn("set inputs")
        if self.typed is not None and self.typed.write(vals):
            self.warn("set inputs")

    def step(self, t: float, h: float) -> None:
        if self.me is not None:
            self.me.advance(t, h)
        elif self.fmu.do_step(t, h):
            self.warn("doStep", t)

    def pull(self, t: float | None = None) -> None:
        if self.outs and self.reader.read(self.out_view):
            self.warn("get outputs", t)

    def initialize(self, ctx: np.ndarray, vals: np.ndarray, row: int, t0: float,
                   rate_hz: float) -> None:
        """Initialization mode with the inputs pushed, then (model exchange) the integrator."""
        c = self.cfg
        me = c.interface == "me"
        try:
            self.fmu.enter_initialization_mode(t0, c.rel_tol if me else None)
            self.push(ctx, vals, row)
            self.fmu.exit_initialization_mode(t0)
            if me:
                self.me = start_integrator(self.fmu, t0, 1.0 / rate_hz, solver=c.solver,
                                           rel_tol=c.rel_tol, abs_tol=c.abs_tol,
                                           max_step_s=c.max_step_s)
            self.pull(t0)
        except FmuCallError as exc:
            raise PlantError(f"{self.name}: FMU initialization failed: {exc}", t0) from None

    def warn(self, call: str, t: float | None = None) -> None:
        self.warnings += 1
        if self.first_warning is None:
            logs = [m for m in self.fmu.log.lines if m.startswith("[Warning]")]
            at = f" at t = {t:.6g} s" if t is not None else ""
            self.first_warning = f"{call}{at}" + (f": {logs[0]}" if logs else "")

    def fast_error(self, rest: int, t: float) -> PlantError:
        """The PlantError of a compiled-path code (``call * 8 + status``, or 32)."""
        return PlantError(f"{self.name}: {failure(rest, self.fmu, t)}", t)

    def close(self) -> None:
        me, inst, self.me, self.fmu = self.me, self.fmu, None, None
        close_all(me, inst)
        self.cfg.archive.cleanup()

    # -- reports ---------------------------------------------------------------------------

    def summary(self) -> dict:
        c = self.cfg
        out = {"name": self.name, "fmu": c.fmu_path.name,
               "model_identifier": c.archive.model_identifier(c.interface),
               "fmi_version": c.archive.fmi_version, "interface": c.interface,
               "fmu_warnings": self.warnings, "first_warning": self.first_warning}
        if c.interface == "me":
            out.update(solver=c.solver, rel_tol=c.rel_tol, abs_tol=c.abs_tol,
                       max_step_s=c.max_step_s)
        return out

    def report(self) -> str:
        c = self.cfg
        kind = "CS" if self.cs else f"ME, {c.solver}"
        w = f", {self.warnings} FMU warnings (first: {self.first_warning})" \
            if self.warnings else ""
        return f"{self.name} = {c.fmu_path.name} (FMI {c.archive.fmi_version}.0 {kind}{w})"


def _read(spec: InstanceSpec, seed: int) -> FmuSection:
    try:
        return read_section(spec.section, spec.path, seed)
    except ConfigError as exc:  # a parameter from [plant.parameters]: name that key
        for name, where in spec.param_paths.items():
            if exc.path == f"{spec.path}.parameters.{name}":
                raise type(exc)(where, exc.message) from None
        raise


def build_context(instances: Sequence[SystemInstance], links: Sequence[Link],
                  order: Sequence[int], conf_in: Sequence[tuple[int, Element]],
                  conf_out: Sequence[tuple[int, Element]]) -> tuple[np.ndarray, bool]:
    """Value slots, every instance's plans and the context; and whether every instance can be
    stepped by the compiled path. ``conf_in`` / ``conf_out`` are (instance index, element)."""
    for ln in links:
        instances[ln.src].add(instances[ln.src].outs, ln.src_el)
        dst = instances[ln.dst]
        dst.add(dst.fins if ln.dst_el.var.type in FLOAT_TYPES else dst.others, ln.dst_el)
    for k, el in conf_in:
        instances[k].add(instances[k].fins, el)
    for k, el in conf_out:
        instances[k].add(instances[k].outs, el)
    slot: dict[tuple[int, str], int] = {}
    pos = len(conf_in)
    for k, ins in enumerate(instances):
        for group in (ins.outs, ins.fins, ins.others):
            for el in group:
                slot[(k, el.name)] = pos
                pos += 1
    feeds: list[list[tuple[int, int, float, float]]] = [[] for _ in instances]
    for ln in links:
        feeds[ln.dst].append((slot[(ln.src, ln.src_el.name)], slot[(ln.dst, ln.dst_el.name)],
                              ln.a, ln.b))
    for j, (k, el) in enumerate(conf_in):
        feeds[k].append((j, slot[(k, el.name)], 1.0, 0.0))
    n_links = sum(len(f) for f in feeds)
    ctx = fastpath.new_context(len(instances), n_links, pos, len(conf_in), len(conf_out))
    vals = fastpath.values_of(ctx)
    li = int(ctx[fastpath.H_LINKS])
    coef = ctx[ctx[fastpath.H_COEF]:ctx[fastpath.H_COEF] + 2 * n_links].view(np.float64)
    j, compiled = 0, True
    for r, k in enumerate(order):
        ins = instances[k]
        row = dict.fromkeys(fastpath.ROW_FIELDS, 0)
        row.update(link_lo=j, index=k, version=ins.cfg.archive.fmi_version)
        for src, dst, a, b in feeds[k]:
            ctx[li + 2 * j], ctx[li + 2 * j + 1] = src, dst
            coef[2 * j], coef[2 * j + 1] = a, b
            j += 1
        row["link_hi"] = j
        first = [slot[(k, g[0].name)] if g else 0 for g in (ins.outs, ins.fins)]
        fast = ins.plans(vals, first[0], first[1], [slot[(k, e.name)] for e in ins.others])
        compiled &= bool(fast)
        row.update(fast)
        base = int(ctx[fastpath.H_ROWS]) + r * fastpath.NCOL
        ctx[base:base + fastpath.NCOL] = [row[f] for f in fastpath.ROW_FIELDS]
    oi = int(ctx[fastpath.H_OUTIDX])
    for j, (k, el) in enumerate(conf_out):
        ctx[oi + j] = slot[(k, el.name)]
    for k, ins in enumerate(instances):  # outputs start at their start values
        for el in ins.outs:
            s = start_as_float(el.var, el.index)
            vals[slot[(k, el.name)]] = s if s is not None else 0.0
    return ctx, compiled
