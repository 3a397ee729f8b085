"""A small fixed-step driver for the TurretPlant FMU through FMPy's low-level API.

Used by the plant's tests and benchmark, and handy for quick looks at the model::

    from fmu_plants.runner import PlantRunner
    with PlantRunner(fmi_version=2, parameters={"terrain": 1}) as p:
        res = p.run(10.0, 1e-3, outputs=["hull_pitch_rate", "gyro_el"])
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from ctypes import byref
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from fmu_plants.build import ensure_built


class FmuCallError(RuntimeError):
    """An FMI call failed; ``messages`` holds what the FMU logged."""

    def __init__(self, text: str, messages: list[str]) -> None:
        super().__init__(text)
        self.messages = messages


class PlantRunner:
    """One instantiated and initialized TurretPlant FMU.

    Parameters
    ----------
    fmi_version : int
        2 or 3.
    parameters : mapping, optional
        Start values of parameters and inputs by name (set before initialization).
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
        self.md = read_model_description(str(self.fmu_path))
        self.version = 3 if self.md.fmiVersion.startswith("3") else 2
        self.vars = {v.name: v for v in self.md.modelVariables}
        self._tmp = tempfile.mkdtemp(prefix="turret-plant-")
        self.slave = None
        self._instantiated = False
        self.messages: list[str] = []
        self.time = 0.0
        try:
            unzipdir = extract(str(self.fmu_path), unzipdir=self._tmp)
            cls = FMU3Slave if self.version == 3 else FMU2Slave
            self.slave = cls(
                guid=self.md.guid if self.version == 2 else self.md.instantiationToken,
                unzipDirectory=unzipdir,
                modelIdentifier=self.md.coSimulation.modelIdentifier,
                instanceName=instance_name,
            )
            self._instantiate()
            self._instantiated = True
            if self.version == 2:
                self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
            for name, value in (parameters or {}).items():
                self.set(name, value)
            self.slave.exitInitializationMode()
        except Exception as exc:
            messages = list(self.messages)
            self.close(terminate=False)
            raise FmuCallError(f"{exc}: {'; '.join(messages)}", messages) from exc

    def _instantiate(self) -> None:
        """Instantiate with a logger that keeps the FMU's messages in ``self.messages``."""
        if self.version == 3:

            def log3(env, status, category, message):  # noqa: ANN001 - ctypes callback
                self.messages.append(message.decode("utf-8", "replace"))

            self.slave.instantiate(logMessage=log3)
            return
        from fmpy.fmi2 import (
            calloc,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
            free,
        )
        from fmpy.logging import addLoggerProxy

        def log2(env, name, status, category, message):  # noqa: ANN001 - ctypes callback
            self.messages.append(message.decode("utf-8", "replace"))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log2)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        self._callbacks = cb  # keep the ctypes objects alive with the instance
        self.slave.instantiate(callbacks=cb)

    def vr(self, name: str) -> int:
        """Value reference of a variable (KeyError naming it if unknown)."""
        try:
            return self.vars[name].valueReference
        except KeyError:
            raise KeyError(f"TurretPlant has no variable {name!r}") from None

    def set(self, name: str, value: float) -> None:
        """Set one variable by name (Integer variables are rounded)."""
        v = self.vars[name] if name in self.vars else None
        if v is None:
            raise KeyError(f"TurretPlant has no variable {name!r}")
        if v.type in ("Integer", "Int32"):
            if self.version == 3:
                self.slave.setInt32([v.valueReference], [int(value)])
            else:
                self.slave.setInteger([v.valueReference], [int(value)])
        elif self.version == 3:
            self.slave.setFloat64([v.valueReference], [float(value)])
        else:
            self.slave.setReal([v.valueReference], [float(value)])

    def get(self, names: Sequence[str]) -> np.ndarray:
        """Values of Real variables by name."""
        vrs = [self.vr(n) for n in names]
        if self.version == 3:
            return np.array(self.slave.getFloat64(vrs))
        return np.array(self.slave.getReal(vrs))

    def step(self, h: float) -> None:
        """One communication step of size ``h``."""
        self.slave.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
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
            Real variables to record after every step (and once at the start).
        inputs : callable, optional
            ``inputs(t) -> {name: value}`` applied before each step at time ``t``.

        Returns
        -------
        dict
            ``"time"`` plus one array per output.
        """
        n = int(round(stop_time / step))
        vrs = [self.vr(n_) for n_ in outputs]
        get = self.slave.getFloat64 if self.version == 3 else self.slave.getReal
        data = np.empty((n + 1, len(vrs)))
        times = np.empty(n + 1)
        data[0] = get(vrs)
        times[0] = self.time
        for k in range(n):
            if inputs is not None:
                for name, value in inputs(self.time).items():
                    self.set(name, value)
            self.step(step)
            data[k + 1] = get(vrs)
            times[k + 1] = self.time
        out = {"time": times}
        for j, name in enumerate(outputs):
            out[name] = data[:, j]
        return out

    def close(self, terminate: bool = True) -> None:
        """Terminate, free the instance and remove the extracted files."""
        try:
            if self.slave is not None and self._instantiated:
                try:
                    if terminate:
                        self.slave.terminate()
                finally:
                    self.slave.freeInstance()
        finally:
            self.slave = None
            self._instantiated = False
            shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> PlantRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
