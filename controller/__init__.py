"""Stabilization controller blocks of thesis chapter 3 (pure numerics: no FMI, files or boards).

- :class:`AxisParams` — parameters of one axis (Tables 7-9), flat ``<block>_<param>`` fields;
- :class:`MultiAxisController`, :class:`TwoAxisController` — Figure 3.1 per axis, stepped by one
  compiled call for all axes;
- :data:`INPUT_NAMES` — columns of the measurement matrix passed to ``step``;
- :mod:`controller.metrics` — stabilization accuracy (eq. 3.26) and forgetting sums
  (eq. 3.25).

See ``docs/controller.md`` for the equations, the readings of the thesis and the deviations.
"""

from . import metrics
from .layout import INPUT_NAMES, SIGNAL_NAMES
from .multi_axis import OPTION_NAMES, MultiAxisController, TwoAxisController
from .params import AxisParams

__all__ = [
    "AxisParams",
    "INPUT_NAMES",
    "OPTION_NAMES",
    "MultiAxisController",
    "SIGNAL_NAMES",
    "TwoAxisController",
    "metrics",
]
