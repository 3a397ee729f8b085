"""The board interface every backend implements (volts in, volts out).

Lifecycle: ``open()`` -> ``configure(inputs, outputs, rate_hz)`` -> ``start()`` -> per period
``read(volts)`` / ``write(volts)`` (and ``wait_for_next_period()`` when the board paces the
loop with its own sample clock) -> ``write_safe()`` -> ``close()``. Scaling to engineering
units, safety and pacing are not the board's business: :class:`hil.plant.BoardPlant` does them
the same way for every backend.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cosim.errors import PlantConfigError


@dataclass(frozen=True)
class PhysicalChannel:
    """A channel as the board sees it."""

    name: str  # config channel name (for messages)
    physical: str  # the board's channel, e.g. "ai0", "Dev1/ai0", "AIN0"
    volt_range: tuple[float, float]
    path: str  # config key path, for errors


class MissingDriver(ImportError):
    """A vendor library is not installed; the message says how to install it."""


class Board:
    """Base class of the analog I/O backends."""

    #: backend name (``hil.board``)
    kind = "board"
    #: True when ``wait_for_next_period`` paces the loop with the board's own sample clock
    hw_timed = False
    #: highest loop rate this backend can hold (None = no known limit)
    max_rate_hz: float | None = None

    def __init__(self, device: str, options: dict, *, path: str = "hil"):
        self.device = device
        self.options = options
        self.path = path
        self.inputs: tuple[PhysicalChannel, ...] = ()
        self.outputs: tuple[PhysicalChannel, ...] = ()
        self.safe_volts = np.zeros(0)

    # ---- lifecycle ---------------------------------------------------------------------
    def open(self) -> None:
        """Open the device (no output is written here)."""

    def configure(self, inputs, outputs, rate_hz: float, safe_volts: np.ndarray) -> None:
        """Set up the channels; raise PlantConfigError for a channel the board does not have."""
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self.safe_volts = np.asarray(safe_volts, dtype=float).copy()

    def start(self) -> None:
        """Start the I/O (after the safe outputs are written)."""

    def stop(self) -> None:
        """Stop the I/O (after the safe outputs are written); the board stays open."""

    def read(self, volts: np.ndarray) -> None:
        """Fill ``volts`` with the current input voltages, in configure order."""
        raise NotImplementedError

    def write(self, volts: np.ndarray) -> None:
        """Write the output voltages, in configure order."""
        raise NotImplementedError

    def wait_for_next_period(self, timeout_s: float) -> bool:
        """Block until the board's next sample clock tick; return True if the loop was late."""
        raise NotImplementedError

    def write_safe(self) -> None:
        """Write the safe voltages to every output. Must not raise if the board is half open."""
        if self.outputs:
            self.write(self.safe_volts)

    def close(self) -> None:
        """Release the device. Safe to call more than once."""

    # ---- optional ----------------------------------------------------------------------
    def applied_volts(self) -> np.ndarray | None:
        """The output voltages actually applied (after the DAC), if the board can tell."""
        return None

    def set_value(self, name: str, value: float) -> bool:
        """Set a named quantity of the board (virtual board: plant parameters). False if none."""
        return False

    def check_settable(self, name: str) -> str | None:
        """Why ``name`` cannot be set by a scenario event (None: it can)."""
        return (f"the {self.kind} board drives a physical turret: {name!r} cannot be set by "
                f"an event (only the virtual board forwards plant inputs and parameters)")

    def start_value(self, name: str) -> float | None:
        """Start value of a plant variable if the board knows its plant (virtual board)."""
        return None

    def summary(self) -> dict:
        return {}

    # ---- helpers -----------------------------------------------------------------------
    def unknown_channel(self, ch: PhysicalChannel, available) -> PlantConfigError:
        from cosim.validation import did_you_mean

        available = list(available)
        hint = did_you_mean(ch.physical, available)
        return PlantConfigError(
            f"{ch.path}.physical",
            f"{self.kind} board {self.device!r} has no channel {ch.physical!r}{hint}; "
            f"available: {', '.join(available) if available else 'none'}",
        )


def quantize(volts: np.ndarray, bits: int, lo: float, hi: float) -> np.ndarray:
    """Converter codes ``0 .. 2**bits - 1`` for ``volts`` over ``[lo, hi)``.

    Bipolar convention of real converters: the step is ``(hi - lo) / 2**bits``, so 0 V is a code
    (``2**(bits - 1)`` for a symmetric range) and the top code is ``hi - step``. For a 12-bit
    ±10 V DAC the step is 4.88 mV and the largest rounding error 2.44 mV (thesis 6.1).
    """
    n = 1 << bits
    code = np.rint((np.asarray(volts, dtype=float) - lo) * (n / (hi - lo)))
    return np.clip(code, 0, n - 1)


def dequantize(code: np.ndarray, bits: int, lo: float, hi: float) -> np.ndarray:
    """Volts of converter codes (inverse of :func:`quantize`)."""
    return lo + np.asarray(code, dtype=float) * ((hi - lo) / (1 << bits))
