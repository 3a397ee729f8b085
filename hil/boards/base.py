"""The board interface every backend implements (volts in, volts out).

Lifecycle: ``open()`` -> ``configure(inputs, outputs, rate_hz)`` -> ``start()`` -> per period
``read(volts)`` / ``write(volts)`` (and ``wait_for_next_period()`` when the board paces the
loop with its own sample clock) -> ``write_safe()`` -> ``close()``. Scaling to engineering
units, safety and pacing are not the board's business: :class:`hil.plant.BoardPlant` does them
the same way for every backend.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.errors import ConfigError, PlantConfigError
from cosim.validation import MISSING, check_keys, did_you_mean, get_bool, get_number, get_str

__all__ = [
    "PhysicalChannel", "BoardOptions", "Board", "missing_driver", "quantize", "dequantize",
]


@dataclass(frozen=True)
class PhysicalChannel:
    """A channel as the board sees it."""

    name: str  # config channel name (for messages)
    physical: str  # the board's channel, e.g. "ai0", "Dev1/ai0", "AIN0"
    volt_range: tuple[float, float]
    path: str  # config key path, for errors


class BoardOptions:
    """A backend's option table (``[hil.nidaqmx]``, ...), read with :mod:`cosim.validation`.

    Unknown keys are rejected when the reader is made; each getter returns the value or its
    default, and a wrong one is a :class:`ConfigError` naming the key path, what was expected
    and what was found (``hil.comedi.ai_subdevice: expected an integer <= 255, found 300``).

    Parameters
    ----------
    table : dict
        The raw option table.
    allowed : iterable of str
        Its keys.
    path : str
        Key path of the table (for messages).
    """

    def __init__(self, table: dict, allowed: Iterable[str], path: str):
        check_keys(table, allowed, path)
        self.table = table
        self.path = path

    def string(self, key: str, default: Any = MISSING, choices=None) -> str:
        return get_str(self.table, key, self.path, default, choices)

    def boolean(self, key: str, default: Any = MISSING) -> bool:
        return get_bool(self.table, key, self.path, default)

    def number(self, key: str, default: Any = MISSING, *, minimum: float | None = None,
               exclusive_min: bool = False, maximum: float | None = None) -> float:
        return float(get_number(self.table, key, self.path, default, minimum=minimum,
                                exclusive_min=exclusive_min, maximum=maximum))

    def integer(self, key: str, default: Any = MISSING, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        return get_number(self.table, key, self.path, default, minimum=minimum,
                          maximum=maximum, integer=True)


def missing_driver(hint: str, exc: BaseException, path: str = "hil") -> ConfigError:
    """The config error of a backend whose vendor library does not import: how to install it.

    Raised before anything is opened, so a missing driver never leaves a half-open board.
    """
    return ConfigError(f"{path}.board", f"{hint} ({exc})")


class Board:
    """Base class of the analog I/O backends."""

    #: backend name (``hil.board``)
    kind = "board"
    #: True when ``wait_for_next_period`` paces the loop with the board's own sample clock
    hw_timed = False
    #: highest loop rate this backend can hold (None = no known limit)
    max_rate_hz: float | None = None
    #: keys of the backend's option table ``[hil.<kind>]`` (see :meth:`read_options`)
    option_keys: tuple[str, ...] = ()
    #: the driver's handle of the open device, for a board that keeps one (None: closed)
    handle: Any = None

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
        """Release the device (a board with one driver handle: the safe voltages written, then
        :meth:`release`). Safe to call more than once."""
        if self.handle is None:
            return
        self.write_safe()
        try:
            self.release(self.handle)
        finally:
            self.handle = None

    def release(self, handle) -> None:
        """Close the driver's ``handle`` (boards that keep one)."""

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
    def read_options(self) -> BoardOptions:
        """A reader of ``[hil.<kind>]``, its keys checked against :attr:`option_keys`."""
        return BoardOptions(self.options, self.option_keys, f"{self.path}.{self.kind}")

    def unknown_channel(self, ch: PhysicalChannel, available) -> PlantConfigError:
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
