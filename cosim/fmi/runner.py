"""A small fixed-step driver for the TurretPlant FMU (or any CS FMU) on :mod:`cosim.fmi`.

Used by the plant's tests and benchmark, and handy for quick looks at the model::

    from cosim.fmi.runner import PlantRunner
    with PlantRunner(fmi_version=2, parameters={"terrain": 1}) as p:
        res = p.run(10.0, 1e-3, outputs=["hull_pitch_rate", "gyro_el"])

Parameters are set in initialization mode (so inputs and parameters alike); the FMPy object
of the instance is ``slave`` for what this driver does not wrap (FMU states).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from cosim.fmi import FmuArchive, FmuInstance, ReadPlan, VariableProblem, VariableTable  # noqa: N814
from cosim.fmi import FmuCallError as _LayerCallError
from cosim.fmi.instance import STATUS_NAMES
from fmu_plants.build import ensure_built

__all__ = ["FmuCallError", "PlantRunner"]


class FmuCallError(RuntimeError):
    """An FMI call failed; ``messages`` holds what the FMU logged."""

    def __init__(self, text: str, messages: list[str]) -> None:
        super().__init__(text)
        self.messages = messages


class PlantRunner:
    """One instantiated and initialized co-simulation FMU (TurretPlant by default).

    Parameters
    ----------
    fmi_version : int
        2 or 3 (which built-in FMU when ``fmu`` is not given).
    parameters : mapping, optional
        Start values of parameters and inputs by name (set in initialization mode; integer
        variables take the value rounded towards zero).
    fmu : path, optional
        FMU file (default: the built-in one from :func:`fmu_plants.build.ensure_built`).
    instance_name : str
        FMI instance name.
    """

    def __init__(
        self,
        fmi_version: int = 2,
        parameters: Mapping[str, float] | None = None,
        fmu: str | Path | None = None,
        instance_name: str = "plant",
    ) -> None:
        self.fmu_path = Path(fmu) if fmu else ensure_built(fmi_version)
        self.archive = FmuArchive.open(self.fmu_path)
        self.md = self.archive.model_description
        self.version = self.archive.fmi_version
        self.table = VariableTable(self.md)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.time = 0.0
        self.instance: FmuInstance | None = None
        self.slave = None
        self.instance = FmuInstance(self.archive, self.table, "cs", instance_name)
        self.slave = self.instance.fmu
        try:
            self.instance.enter_initialization_mode(0.0)
            for name, value in (parameters or {}).items():
                self.set(name, value)
            self.instance.exit_initialization_mode(0.0)
        except (_LayerCallError, FmuCallError) as exc:
            messages = self.messages
            self.close(terminate=False)
            raise FmuCallError(f"{exc}: {'; '.join(messages)}", messages) from None

    @property
    def messages(self) -> list[str]:
        """What the FMU logged, oldest first."""
        return self.instance.log.messages if self.instance is not None else []

    def vr(self, name: str) -> int:
        """Value reference of a variable (KeyError naming it if unknown)."""
        try:
            return self.vars[name].valueReference
        except KeyError:
            raise KeyError(f"{self.md.modelName} has no variable {name!r}") from None

    def set(self, name: str, value: float) -> None:
        """Set one variable by name (integer variables take ``int(value)``)."""
        if name not in self.vars:
            raise KeyError(f"{self.md.modelName} has no variable {name!r}")
        var = self.table.by_name[name]
        if var.type not in ("Real", "Float64", "Float32") and isinstance(value, float):
            value = int(value)
        try:
            # the FMU's own range checks are what this driver exercises
            v = self.table.coerce(var, value, lenient=True, declared_range=False)
        except VariableProblem as exc:
            raise ValueError(f"{name}: {exc}") from None
        try:
            self.instance.set_variable(var, [v])
        except _LayerCallError as exc:
            raise FmuCallError(f"setting {name} failed with status {exc.status} "
                               f"({STATUS_NAMES[exc.status].lower()})", self.messages) from None

    def get(self, names: Sequence[str]) -> np.ndarray:
        """Values of numeric variables by name, as float64."""
        out = np.empty(len(names))
        ReadPlan(self.instance, [self.table.resolve(n) for n in names]).read(out)
        return out

    def step(self, h: float) -> None:
        """One communication step of size ``h``."""
        try:
            self.instance.do_step(self.time, h)
        except _LayerCallError as exc:
            raise FmuCallError(f"doStep failed with status {exc.status}: {exc}",
                               self.messages) from None
        self.time += h

    def run(
        self,
        stop_time: float,
        step: float,
        outputs: Sequence[str],
        inputs: Callable[[float], Mapping[str, float]] | None = None,
    ) -> dict[str, np.ndarray]:
        """Step from the current time for ``stop_time`` seconds and record outputs.

        Parameters
        ----------
        stop_time : float
            Duration to simulate, s.
        step : float
            Communication step, s.
        outputs : sequence of str
            Numeric variables to record after every step (and once at the start).
        inputs : callable, optional
            ``inputs(t) -> {name: value}`` applied before each step at time ``t``.

        Returns
        -------
        dict
            ``"time"`` plus one array per output.
        """
        n = int(round(stop_time / step))
        plan = ReadPlan(self.instance, [self.table.resolve(o) for o in outputs])
        data = np.empty((n + 1, len(outputs)))
        times = np.empty(n + 1)
        plan.read(data[0])
        times[0] = self.time
        for k in range(n):
            if inputs is not None:
                for name, value in inputs(self.time).items():
                    self.set(name, value)
            self.step(step)
            plan.read(data[k + 1])
            times[k + 1] = self.time
        out = {"time": times}
        for j, name in enumerate(outputs):
            out[name] = data[:, j]
        return out

    def close(self, terminate: bool = True) -> None:
        """Terminate, free the instance and remove the extracted files."""
        inst, self.instance, self.slave = self.instance, None, None
        if inst is not None:
            if not terminate:
                inst.initialized = False
            inst.close()
        self.archive.cleanup()

    def __enter__(self) -> PlantRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
