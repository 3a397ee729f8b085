"""One access layer for FMUs (FMI 2.0 and 3.0; co-simulation and model exchange).

* :mod:`cosim.fmi.archive` — opening a ``.fmu`` with clear one-line errors, safe extraction;
* :mod:`cosim.fmi.variables` — the variable table of every type, array elements ``x[i]``
  (0-based), structural parameters, checked values;
* :mod:`cosim.fmi.instance` — one instance (CS or ME) with typed get/set, lifecycle, status
  handling, the FMU's formatted log and per-period read/write plans;
* :mod:`cosim.fmi.model_exchange` — CVode / Euler / RK4 integration of a model-exchange
  instance between communication points, with time, state and step events.

Nothing here depends on the scenario config or the master, so a child process can use it on
its own.
"""

from cosim.fmi.archive import FmuArchive, FmuFileError, platform_dir
from cosim.fmi.instance import STATUS_NAMES, FmuCallError, FmuInstance, ReadPlan, WritePlan
from cosim.fmi.model_exchange import SOLVERS, MeIntegrator
from cosim.fmi.variables import Element, Variable, VariableProblem, VariableTable

__all__ = ["SOLVERS", "STATUS_NAMES", "Element", "FmuArchive", "FmuCallError", "FmuFileError",
           "FmuInstance", "MeIntegrator", "ReadPlan", "Variable", "VariableProblem",
           "VariableTable", "WritePlan", "platform_dir"]
