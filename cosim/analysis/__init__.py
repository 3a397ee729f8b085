"""Linear analysis of the identified models (python-control), along a run and from its files."""

from cosim.analysis.linear import (
    LoopAnalysis,
    Margins,
    analyze_loop,
    arx_tf,
    closed_loop_poles,
    dc_gain,
    margins,
    pid_tf,
    step_responses,
    time_constants,
)

__all__ = [
    "LoopAnalysis",
    "Margins",
    "analyze_loop",
    "arx_tf",
    "closed_loop_poles",
    "dc_gain",
    "margins",
    "pid_tf",
    "step_responses",
    "time_constants",
]
