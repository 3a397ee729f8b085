"""A plant made of several FMU instances with connections (the ``fmu`` kind's systems).

Built from a :class:`cosim.system.spec.SystemSpec` (``[[plant.fmus]]`` / ``[[plant.connections]]``
or an SSP file); each instance is checked like a single FMU, the connections by
:mod:`cosim.system.graph` (ends, types, sizes, units, one feed per input, algebraic loops), all
before anything is instantiated.

Names are ``instance.variable``: the numeric outputs of every instance are the plant's outputs
(recorded as ``plant.instance.variable``); the inputs no connection feeds are its inputs.

One period (``advance(t, h)``): every instance in the stepping order of
:func:`cosim.system.graph.step_order` (Gauss-Seidel along the connections) gets its inputs
(``a * source + b`` from the values the sources hold now: this period's if the source stepped
earlier, else last period's; system inputs as written), one set of its inputs, one ``doStep``
(a model-exchange instance is integrated over the period by :class:`cosim.fmi.MeIntegrator`),
one get of its outputs. ``write`` only stores the system inputs and ``read`` copies outputs, so
a period makes one get and one set per instance (per type group present) and no Python
allocation. When every instance is co-simulation and every element it sets or gets is a scalar
Float64, the whole period is one compiled call (:func:`cosim.system.fastpath.step_all`), on the
protocol path too; the master runs its compiled stepper through
:meth:`FmuSystem.fast_context` (the master's :class:`cosim.steppers.FastStepper`).

Activation initialises the instances in stepping order, each with its inputs taken from the
outputs of the instances initialised before it (start values otherwise; zero for the system
inputs, the safe command).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import ConfigError, PlantError
from cosim.fastpath import F_WARN
from cosim.fmi import FmuCallError, VariableProblem
from cosim.fmi.variables import FLOAT_TYPES, Element, start_as_float
from cosim.fmu_section import raise_all
from cosim.plant import PlantBase
from cosim.system import fastpath
from cosim.system.graph import Node, algebraic_loop, declared_unit, resolve_links, step_order
from cosim.system.instance import SystemInstance, build_context
from cosim.system.spec import SystemSpec, cleanup_temp, parse_system_section, split_name
from cosim.units import Unit
from cosim.validation import did_you_mean

__all__ = ["FmuSystem", "system_factory"]


class FmuSystem(PlantBase):
    """Several FMU instances with connections as one :class:`cosim.plant.Plant`.

    Parameters
    ----------
    spec : SystemSpec
        The parsed system (:func:`cosim.system.spec.parse_system_section`).
    rate_hz : float
        Controller rate (model-exchange instances with fixed-step solvers use it).
    seed : int
        Written to an FMU parameter named ``seed`` unless the instance's parameters set it.
    """

    realtime = False

    def __init__(self, spec: SystemSpec, *, rate_hz: float = 1000.0, seed: int = 0):
        self.spec, self.path = spec, spec.path
        self.rate_hz, self.seed = float(rate_hz), int(seed)
        self.instances: list[SystemInstance] = []
        self.key_paths: dict[str, str] = {}
        self.inputs: tuple[str, ...] = ()
        self.outputs: tuple[str, ...] = ()
        self.ctx: np.ndarray | None = None
        self.compiled = False
        self._active = False
        self._t = 0.0
        try:
            for s in spec.instances:
                self.instances.append(SystemInstance(s, seed))
            nodes = [Node(i.name, i.path, i.table) for i in self.instances]
            self.links = resolve_links(nodes, spec.connections)
            loop = algebraic_loop(nodes, self.links)
            if loop:
                pairs = set(zip(loop, loop[1:] + loop[:1], strict=True))
                used = sorted({ln.path for ln in self.links if (
                    f"{nodes[ln.src].name}.{ln.src_el.var.name}",
                    f"{nodes[ln.dst].name}.{ln.dst_el.var.name}") in pairs})
                raise ConfigError(used[0], f"algebraic loop {' -> '.join(loop)} (-> {loop[0]}):"
                                  " each output in it depends directly on the input before it "
                                  f"({', '.join(used)})")
            self.order, self.delayed = step_order(len(nodes), self.links)
            self._steps = [(r, self.instances[k]) for r, k in enumerate(self.order)]
        except BaseException:
            self.close()
            raise
        self._index = {i.name: k for k, i in enumerate(self.instances)}
        self._fed = {f"{self.instances[ln.dst].name}.{ln.dst_el.name}": ln for ln in self.links}

    @classmethod
    def from_section(cls, section: dict, *, path: str = "plant", rate_hz: float = 1000.0,
                     seed: int = 0, out_dir: Path | None = None) -> FmuSystem:
        """The plant-kind factory for a ``[plant]`` table with ``fmus`` or ``ssp``."""
        spec = parse_system_section(section, path)
        try:
            return cls(spec, rate_hz=rate_hz, seed=seed)
        except BaseException:
            cleanup_temp(spec)
            raise

    # -- names ------------------------------------------------------------------------------

    def _names(self, causality: str, **kw) -> list[str]:
        """``instance.element`` of every instance's elements of ``causality``."""
        return [f"{i.name}.{n}" for i in self.instances
                for n in i.table.element_names(causality, **kw)]

    @property
    def output_names(self) -> list[str]:
        return self._names("output", numeric=True)

    @property
    def input_names(self) -> list[str]:
        return [n for n in self._names("input") if n not in self._fed]

    @property
    def not_recorded(self) -> list[str]:
        return self._names("output", numeric=False)

    @property
    def step_order_names(self) -> list[str]:
        """Instance names in the order they step each period."""
        return [self.instances[k].name for k in self.order]

    def _split(self, name: str) -> tuple[SystemInstance, str]:
        try:
            inst, var = split_name(name)
        except ValueError:
            raise VariableProblem(f"a system's signals are named 'instance.variable', found "
                                  f"{name!r}") from None
        if inst not in self._index:
            raise VariableProblem(f"no instance {inst!r}{did_you_mean(inst, self._index)}; "
                                  f"instances: {', '.join(self._index)}")
        return self.instances[self._index[inst]], var

    def _element(self, name: str) -> tuple[SystemInstance, Element]:
        ins, var = self._split(name)
        return ins, ins.table.resolve(var)

    def start_value(self, name: str) -> float | None:
        try:
            ins, el = self._element(name)
        except VariableProblem:
            return None
        var = name.partition(".")[2]
        vals = ins.cfg.parameters.get(var) or ins.cfg.parameters.get(el.var.name)
        if vals is not None:
            v = vals[0] if var in ins.cfg.parameters else vals[el.index]
            return float(v) if isinstance(v, int | float) else None
        return start_as_float(el.var, el.index)

    def check_settable(self, name: str) -> str | None:
        if name in self._fed:
            return f"{name!r} is fed by {self._fed[name].path}: it is set every period"
        try:
            ins, var = self._split(name)
        except VariableProblem as exc:
            return str(exc)
        return ins.table.check_role(var, "settable")

    def check_value(self, name: str, value: Any) -> str | None:
        problem = self.check_settable(name)
        if problem:
            return problem
        ins, el = self._element(name)
        try:
            ins.table.coerce(el.var, value, lenient=True)
        except VariableProblem as exc:
            return str(exc)
        return None

    def unit(self, name: str) -> Unit | None:
        try:
            ins, el = self._element(name)
        except VariableProblem:
            return None
        u = declared_unit(ins.table, el.var.unit)
        return u.unit if u is not None else None

    # -- lifecycle --------------------------------------------------------------------------

    def configure(self, inputs: Sequence[str], outputs: Sequence[str],
                  key_paths: Mapping[str, str] | None = None) -> None:
        """Check the signals, instantiate every instance, set parameters, build the plans."""
        if key_paths:
            self.key_paths = dict(key_paths)
        problems = []
        for role, names in (("input", inputs), ("output", outputs)):
            for name in names:
                where = self.key_paths.get(name, self.path)
                if role == "input" and name in self._fed:
                    problems.append((where, f"plant input {name!r} is fed by "
                                     f"{self._fed[name].path}; map an unconnected input"))
                    continue
                try:
                    ins, var = self._split(name)
                except VariableProblem as exc:
                    problems.append((where, str(exc)))
                    continue
                msg = ins.table.check_role(var, role)
                if msg and role == "output" and name not in self.key_paths \
                        and "expected a Real" in msg and ins.table.resolve(var).var.numeric:
                    msg = None  # recorded only: any numeric type is read as float64
                if msg:
                    problems.append((where, f"instance {ins.name!r}: {msg}"))
        raise_all(problems)
        self.inputs, self.outputs = tuple(inputs), tuple(outputs)
        try:
            for ins in self.instances:
                ins.instantiate()
            idx = self._index
            conf = [[(idx[i.name], el) for i, el in map(self._element, names)]
                    for names in (self.inputs, self.outputs)]
            self.ctx, self.compiled = build_context(self.instances, self.links, self.order,
                                                    conf[0], conf[1])
            self.vals = fastpath.values_of(self.ctx)
            fastpath.warm_up()  # the first period must not wait for the kernels to load
        except BaseException:
            self.close()
            raise

    def activate(self, start_time: float) -> None:
        """Initialise every instance in stepping order (see the module docstring)."""
        if self.ctx is None:
            raise PlantError("activate() before configure()")
        t0 = self.start_time = self._t = float(start_time)
        self.vals[:len(self.inputs)] = 0.0
        for r, k in enumerate(self.order):
            self.instances[k].initialize(self.ctx, self.vals, r, t0, self.rate_hz)
        self._active = True

    def read(self, out: np.ndarray) -> None:
        """The configured outputs as the last step (or the initialisation) left them."""
        bad = fastpath.read_outputs(self.ctx, out)
        if bad >= 0:
            raise PlantError(f"non-finite plant output 'plant.{self.outputs[bad]}' "
                             f"({out[bad]}) after the system's step", self._t)

    def write(self, values: np.ndarray) -> None:
        """Store the system inputs; each instance gets them when it steps."""
        self.vals[:len(values)] = values

    def advance(self, t: float, h: float) -> None:
        """One period of every instance in stepping order."""
        if self.compiled:
            code = fastpath.step_all(self.ctx, t, h)
            if code:
                self.fast_status(code, t, 0)
        else:
            ctx, vals = self.ctx, self.vals
            for r, ins in self._steps:
                try:
                    ins.push(ctx, vals, r)
                    ins.step(t, h)
                    ins.pull(t + h)
                except FmuCallError as exc:
                    raise PlantError(f"{ins.name}: {exc}", t) from None
        self._t = t + h

    def set_value(self, name: str, value: Any) -> None:
        """Set an unconnected input or a tunable parameter of one instance now (events)."""
        problem = self.check_settable(name)
        if problem:
            raise PlantError(problem, self._t)
        try:
            ins, el = self._element(name)
            v = ins.table.coerce(el.var, value, lenient=True)
        except VariableProblem as exc:
            raise PlantError(f"{name}: {exc}", self._t) from None
        me = ins.me
        event = me is not None and not (el.var.causality == "input"
                                        and el.var.variability == "continuous")
        try:
            if event:
                me.enter_event_mode()
            ins.fmu.set_element(el, v)
            if event:
                me.event(self._t, "set")
        except FmuCallError as exc:
            raise PlantError(f"{ins.name}: setting {name} = {value!r} failed: {exc}",
                             self._t) from None
        if el.var.is_array and el.var.type in FLOAT_TYPES:
            ins.writer.note(el, float(v))

    def get_value(self, name: str) -> float:
        """Current value of a numeric element from its FMU (slow path: tests, reports)."""
        ins, el = self._element(name)
        return float(ins.fmu.get_element(el))

    def deactivate(self) -> None:
        """Zero the system inputs and set them (safe command). Safe to call more than once."""
        if not self._active:
            return
        self._active = False
        self.vals[:len(self.inputs)] = 0.0
        for r, k in enumerate(self.order):
            ins = self.instances[k]
            if ins.fmu is not None and ins.fmu.failed_status < 3:
                try:
                    ins.push(self.ctx, self.vals, r)
                except FmuCallError:
                    pass

    def close(self) -> None:
        """Free every instance and remove the extracted files. Safe to call more than once."""
        for ins in self.instances:
            ins.close()
        cleanup_temp(self.spec)

    # -- compiled path for the master --------------------------------------------------------

    @property
    def fast_post(self):
        return fastpath.post_system

    def fast_warm_up(self) -> None:
        fastpath.warm_up()

    def fast_finish(self, ctx: np.ndarray, t: float) -> None:
        """Warnings are counted per instance in the context; :attr:`warnings` reads them."""

    def fast_context(self, frame: np.ndarray, out_slot: int, in_slot: int
                     ) -> np.ndarray | None:
        """The context of :func:`cosim.system.fastpath.post_system` (which takes the system
        inputs from ``frame[ix[3]:]`` and puts the outputs at ``frame[ix[5]:]``, the slots
        the master passes here), or None when the compiled path cannot be used (model
        exchange, array or non-Float64 elements)."""
        if not (self.compiled and self._active and frame.flags.c_contiguous):
            return None
        return self.ctx

    def fast_status(self, code: int, t: float, warnings: int = 0) -> None:
        """Turn a non-zero code of the compiled path into the PlantError of its instance."""
        if code:
            r, rest = divmod(int(code), 256)
            raise self.instances[self.order[r - 1]].fast_error(rest, t)

    # -- reports ----------------------------------------------------------------------------

    def _compiled_warnings(self) -> None:
        """Move the compiled path's per-instance Warning counts to the instances."""
        if self.ctx is None:
            return
        for r, k in enumerate(self.order):
            at = int(self.ctx[fastpath.H_ROWS]) + r * fastpath.NCOL + F_WARN
            n, self.ctx[at] = int(self.ctx[at]), 0
            ins = self.instances[k]
            if n and ins.fmu is not None:
                ins.warn("doStep")
                ins.warnings += n - 1

    @property
    def warnings(self) -> int:
        """Warning statuses of every instance so far."""
        self._compiled_warnings()
        return sum(i.warnings for i in self.instances)

    def summary(self) -> dict[str, Any]:
        total = self.warnings
        return {
            "system": self.spec.source,
            "instances": [i.summary() for i in self.instances],
            "step_order": self.step_order_names,
            "connections": [dict(zip(("from", "to"), ln.label.split(" -> "), strict=True),
                                 a=ln.a, b=ln.b) for ln in self.links],
            "delayed": [ln.label for ln in self.delayed],
            "fmu_warnings": total,
            "not_recorded": self.not_recorded,
        }

    def report(self) -> str:
        self._compiled_warnings()
        delayed = f"; last period's value on {', '.join(ln.label for ln in self.delayed)}" \
            if self.delayed else ""
        return (f"plant: system of {len(self.instances)} FMUs ({self.spec.source}): "
                f"{'; '.join(i.report() for i in self.instances)}; {len(self.links)} "
                f"connection(s); steps {' -> '.join(self.step_order_names)}{delayed}")


def system_factory(section: dict, *, path: str, rate_hz: float, seed: int,
                   out_dir: Path | None) -> FmuSystem:
    """Plant-kind factory signature (``cosim.plant.load_plant``) for a system section."""
    return FmuSystem.from_section(section, path=path, rate_hz=rate_hz, seed=seed,
                                  out_dir=out_dir)
