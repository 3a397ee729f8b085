"""The plant seam: one lifecycle for built-in FMUs, third-party FMUs and I/O boards.

A plant is anything with named real-valued inputs and outputs that advances in time,
with a lifecycle in the manner of ros2_control's hardware interface:

``configure`` (open, check every mapped signal, fail before anything moves) ->
``activate`` (safe outputs first) -> per period ``read`` -> ``write`` -> ``advance`` ->
``deactivate`` (safe outputs; always, also on errors and signals) -> ``close``.

An FMU's ``advance`` is its ``doStep``; a board's waits for its next period, so real-time
pacing lives in the board plant and the master never knows which kind it drives.

Plant kinds are found by name through the ``turret_cosim.plants`` entry-point group; each
entry point is a factory ``factory(section, *, path, rate_hz, seed, out_dir) -> Plant`` where
``section`` is the plant's own config table (``[plant]`` or ``[hil]``), which the factory
validates itself (raising :class:`cosim.errors.ConfigError` with key paths under ``path``).
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from cosim.errors import ConfigError

ENTRY_POINT_GROUP = "turret_cosim.plants"


@runtime_checkable
class Plant(Protocol):
    """What the master drives. Inputs/outputs are addressed by position after ``configure``."""

    #: True for plants whose ``advance`` waits for wall-clock time (boards).
    realtime: bool

    def configure(self, inputs: Sequence[str], outputs: Sequence[str]) -> None:
        """Open, resolve the named signals; raise PlantConfigError before anything moves."""

    def activate(self, start_time: float) -> None:
        """Bring the plant up with safe outputs (zero command) at ``start_time``."""

    def read(self, out: np.ndarray) -> None:
        """Fill ``out`` (float64, len(outputs)) with the current outputs, in configure order."""

    def write(self, values: np.ndarray) -> None:
        """Apply ``values`` (float64, len(inputs)) to the inputs, in configure order."""

    def advance(self, t: float, h: float) -> None:
        """Advance from ``t`` by ``h`` seconds (FMU doStep, or wait for the next board period)."""

    def set_value(self, name: str, value: float) -> None:
        """Set a named parameter or input now (scenario events)."""

    def deactivate(self) -> None:
        """Put the outputs to their safe values. Must be safe to call more than once."""

    def close(self) -> None:
        """Release the plant. Must be safe to call more than once."""


class PlantBase:
    """Optional defaults for the diagnostic hooks a plant may offer the master."""

    realtime = False

    #: names of extra per-period signals the plant records (e.g. board timing)
    diagnostic_names: tuple[str, ...] = ()

    def diagnostics(self, out: np.ndarray) -> None:
        """Fill ``out`` (len(diagnostic_names)) with this period's diagnostics."""

    def summary(self) -> dict[str, Any]:
        """Extra entries for summary.json (e.g. timing report)."""
        return {}

    def report(self) -> str:
        """Extra text for the end-of-run report."""
        return ""


def plant_kinds() -> dict[str, Any]:
    """All registered plant kinds, by name."""
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP)}


def load_plant(
    kind: str, section: dict, *, path: str, rate_hz: float, seed: int, out_dir: Path | None
) -> Plant:
    """Build a plant of the registered ``kind`` from its config ``section``."""
    kinds = plant_kinds()
    if kind not in kinds:
        from cosim.validation import did_you_mean

        hint = did_you_mean(kind, kinds)
        raise ConfigError(
            path, f"unknown plant kind {kind!r}{hint}; registered: {', '.join(sorted(kinds))}"
        )
    factory = kinds[kind].load()
    return factory(section, path=path, rate_hz=rate_hz, seed=seed, out_dir=out_dir)
