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

from collections.abc import Mapping, Sequence
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from cosim.errors import ConfigError
from cosim.units import Unit

ENTRY_POINT_GROUP = "turret_cosim.plants"


@runtime_checkable
class Plant(Protocol):
    """What the master drives. Inputs/outputs are addressed by position after ``configure``.

    Everything the scenario builder and the master need to know of a plant is here, so neither
    probes a plant for optional attributes; :class:`PlantBase` gives the defaults.
    """

    #: True for plants whose ``advance`` waits for wall-clock time (boards).
    realtime: bool
    #: every output the plant offers (all are recorded as ``plant.<name>``)
    output_names: Sequence[str]
    #: every input the plant offers
    input_names: Sequence[str]
    #: names of extra per-period signals the plant records (e.g. board timing)
    diagnostic_names: Sequence[str]
    #: a real-time plant's per-period wall-clock log (``len()`` and ``tail(start, n)`` rows of
    #: wake, read, step, write, late), for the live page; None when it keeps none
    timing_log: Any

    def start_value(self, name: str) -> float | None:
        """The value ``name`` starts with in this run (config override, else declared start),
        or None when the plant does not know ``name`` or it is not numeric."""

    def check_settable(self, name: str) -> str | None:
        """Why ``name`` cannot be changed during the run (scenario events), or None."""

    def check_value(self, name: str, value: Any) -> str | None:
        """Why ``name`` cannot be set to ``value`` during the run (type, range), or None."""

    def unit(self, name: str) -> Unit | None:
        """The unit the plant declares for ``name`` (:mod:`cosim.units`), or None."""

    def configure(self, inputs: Sequence[str], outputs: Sequence[str],
                  key_paths: Mapping[str, str] | None = None) -> None:
        """Open, resolve the named signals; raise PlantConfigError before anything moves.

        ``key_paths`` maps a signal name to the config key that asked for it, for messages.
        """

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

    def diagnostics(self, out: np.ndarray) -> None:
        """Fill ``out`` (len(diagnostic_names)) with this period's diagnostics."""

    def deactivate(self) -> None:
        """Put the outputs to their safe values. Must be safe to call more than once."""

    def close(self) -> None:
        """Release the plant. Must be safe to call more than once."""

    def summary(self) -> dict[str, Any]:
        """Extra entries for summary.json (e.g. timing report, FMU warnings)."""

    def report(self) -> str:
        """Extra text for the end-of-run report."""


@runtime_checkable
class FastPlant(Protocol):
    """A plant whose whole side of a period the master runs as one compiled call.

    Offered by co-simulation FMUs and systems of them: the per-period set inputs / doStep /
    get outputs go through the FMUs' C function addresses (:mod:`cosim.fastpath`,
    :mod:`cosim.system.fastpath`), together with the recording and the next gather.
    """

    #: the compiled post function: ``post(ctx, frame, ts, ix, fs, u, buf, sig, k, row, t, h,
    #: record) -> code`` (0, or a code for :meth:`fast_status`)
    fast_post: Any

    def fast_warm_up(self) -> None:
        """Load (or compile) the plant's kernels before the first period."""

    def fast_context(self, frame: np.ndarray, out_slot: int, in_slot: int) -> np.ndarray | None:
        """The context of :attr:`fast_post` (outputs to ``frame[out_slot:]``, inputs from
        ``frame[in_slot:]``), or None when the compiled path cannot be used now."""

    def fast_status(self, code: int, t: float, warnings: int) -> None:
        """Account ``warnings`` Warning statuses; raise the PlantError for a non-zero ``code``."""

    def fast_finish(self, ctx: np.ndarray, t: float) -> None:
        """After the last period: account what the context counted (warnings)."""


class PlantBase:
    """Defaults of the optional parts of :class:`Plant` (a plant overrides what it has)."""

    realtime = False
    output_names: Sequence[str] = ()
    input_names: Sequence[str] = ()
    diagnostic_names: Sequence[str] = ()
    timing_log = None

    def start_value(self, name: str) -> float | None:
        return None

    def check_settable(self, name: str) -> str | None:
        return None

    def check_value(self, name: str, value: Any) -> str | None:
        return self.check_settable(name)

    def unit(self, name: str) -> Unit | None:
        return None

    def diagnostics(self, out: np.ndarray) -> None:
        """No diagnostics by default."""

    def summary(self) -> dict[str, Any]:
        return {}

    def report(self) -> str:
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


__all__ = ["ENTRY_POINT_GROUP", "Plant", "FastPlant", "PlantBase", "plant_kinds", "load_plant"]
