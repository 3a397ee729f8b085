"""A software board for tests and dry runs: outputs loop back to inputs through a callback.

:class:`LoopbackBoard` needs no hardware and no server process. Its ``respond`` callback maps
the last written output volts to the input volts of the next read, so tests can build a plant
model, inject a NaN or a stuck sensor, or slow a period down.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hil.boards.base import Board

__all__ = ["LoopbackBoard"]


class LoopbackBoard(Board):
    """Inputs = ``respond(outputs_volts, k)`` (default: a little noise around 0 V)."""

    kind = "loopback"

    def __init__(self, respond: Callable[[np.ndarray, int], np.ndarray] | None = None,
                 seed: int = 0):
        super().__init__("loopback", {})
        self.respond = respond
        self.rng = np.random.default_rng(seed)
        self.k = 0
        self.out = np.zeros(0)
        self.writes: list[np.ndarray] = []
        self.safe_writes = 0
        self.closed = False
        self.started = False

    def configure(self, inputs, outputs, rate_hz, safe_volts) -> None:
        super().configure(inputs, outputs, rate_hz, safe_volts)
        self.out = self.safe_volts.copy()

    def start(self) -> None:
        self.started = True

    def read(self, volts: np.ndarray) -> None:
        if self.respond is None:
            volts[:] = self.rng.normal(0.0, 1e-3, volts.size)
        else:
            volts[:] = self.respond(self.out, self.k)
        self.k += 1

    def write(self, volts: np.ndarray) -> None:
        self.out = np.array(volts, dtype=float)
        self.writes.append(self.out)

    def write_safe(self) -> None:
        self.safe_writes += 1
        self.write(self.safe_volts)

    def close(self) -> None:
        self.closed = True
