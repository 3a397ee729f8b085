"""The ``fmu`` plant kind: one FMU, a system of FMUs or an SSP file, in this process or isolated.

``[plant]`` with ``fmu`` is one FMU (:class:`cosim.fmu_plant.FmuPlant`); with ``fmus`` /
``connections`` or ``ssp`` a system (:class:`cosim.system.plant.FmuSystem`); ``isolate = true``
serves either from a child process behind shared memory (:class:`cosim.isolation.IsolatedPlant`),
so a crash, abort or hang of an FMU is a plant error of the run, not the end of ``cosim``.
"""

from __future__ import annotations

from pathlib import Path

from cosim.plant import Plant

__all__ = ["fmu_plant"]


def fmu_plant(section: dict, *, path: str = "plant", rate_hz: float = 1000.0, seed: int = 0,
              out_dir: Path | None = None) -> Plant:
    """The factory of the ``fmu`` kind (entry point ``turret_cosim.plants``)."""
    from cosim.isolation import IsolatedPlant, split_section

    isolate, timeout, rest = split_section(section, path)
    if isolate:  # the child builds the same kind from the same table, minus the isolation keys
        return IsolatedPlant("fmu", rest, path=path, rate_hz=rate_hz, seed=seed,
                             out_dir=out_dir, step_timeout_s=timeout, label="FMU",
                             config_key=f"{path}.fmu")
    from cosim.system.spec import is_system_section

    if is_system_section(rest):
        from cosim.system.plant import FmuSystem

        return FmuSystem.from_section(rest, path=path, rate_hz=rate_hz, seed=seed,
                                      out_dir=out_dir)
    from cosim.fmu_plant import FmuPlant

    return FmuPlant(rest, path=path, rate_hz=rate_hz, seed=seed, out_dir=out_dir)
