"""LabJack T-series backend through LJM (command-response).

Every period is one LJM command-response (``ljm.eNames``: the DAC writes and the AIN reads in
one packet). A T7 needs 0.6-1.1 ms per round trip over USB, so the backend states which rate
it can hold (``max_rate_hz``: 500 Hz over USB and Ethernet, 100 Hz over WiFi by default) and
refuses a faster loop with a config error; ``rate_policy = "warn"`` runs anyway with a warning
(the overrun counters will then show what the device really holds). The loop is paced by the
host clock.

Channels: ``AIN0``.. (inputs), ``DAC0``/``DAC1`` (0-5 V, 12 bit) or ``TDAC0``.. (LJTick-DAC,
±10 V, 14 bit) outputs. Options (``[hil.labjack]``): ``device_type`` (T7), ``connection``
(USB), ``resolution_index`` (0 = device default), ``settling_us`` (0 = auto),
``negative_channel`` (199 = single ended), ``max_rate_hz``, ``rate_policy`` (refuse/warn).
"""

from __future__ import annotations

import re
import warnings

import numpy as np

from cosim.errors import ConfigError, PlantConfigError, PlantError
from hil.boards.base import Board, missing_driver

__all__ = ["LabJackBoard", "import_ljm", "INSTALL_HINT", "ROUND_TRIP_LIMIT_HZ", "DAC_RANGE"]

INSTALL_HINT = ("the labjack board needs LabJack LJM and its Python package: "
                "pip install 'turret-cosim[labjack]' (and the LJM library from labjack.com)")
ROUND_TRIP_LIMIT_HZ = {"USB": 500.0, "ETHERNET": 500.0, "ANY": 500.0, "WIFI": 100.0}
DAC_RANGE = {"DAC": (0.0, 5.0), "TDAC": (-10.0, 10.0)}


def import_ljm(path: str = "hil"):
    """The ``labjack.ljm`` module, or ConfigError with the install hint."""
    try:
        from labjack import ljm
    except Exception as exc:  # noqa: BLE001 - LJM raises LJMError when the C library is absent
        raise missing_driver(INSTALL_HINT, exc, path) from None
    return ljm


class LabJackBoard(Board):
    """A LabJack T4/T7/T8."""

    kind = "labjack"
    option_keys = ("device_type", "connection", "resolution_index", "settling_us",
                   "negative_channel", "max_rate_hz", "rate_policy")

    def __init__(self, device: str, options: dict, *, path: str = "hil",
                 rate_hz: float = 1000.0):
        super().__init__(device, options, path=path)
        opt = self.read_options()
        p = opt.path
        self.device_type = opt.string("device_type", "T7", choices=("T4", "T7", "T8", "ANY"))
        self.connection = opt.string("connection", "USB",
                                     choices=("USB", "ETHERNET", "WIFI", "ANY"))
        self.resolution_index = opt.integer("resolution_index", 0, minimum=0, maximum=12)
        self.settling_us = opt.number("settling_us", 0.0, minimum=0.0, maximum=50000.0)
        self.negative_channel = opt.integer("negative_channel", 199, minimum=0, maximum=199)
        self.max_rate_hz = opt.number("max_rate_hz", ROUND_TRIP_LIMIT_HZ[self.connection],
                                      minimum=0.0, exclusive_min=True)
        policy = opt.string("rate_policy", "refuse", choices=("refuse", "warn"))
        if rate_hz > self.max_rate_hz:
            msg = (f"a LabJack {self.device_type} over {self.connection} needs 0.6-1.1 ms per "
                   f"command-response round trip and holds about {self.max_rate_hz:g} Hz, not "
                   f"{rate_hz:g} Hz; lower simulation.rate_hz, or set {p}.max_rate_hz if you "
                   f"measured more, or {p}.rate_policy = \"warn\" to run anyway")
            if policy == "refuse":
                raise ConfigError("simulation.rate_hz", msg)
            warnings.warn(f"labjack: {msg}", RuntimeWarning, stacklevel=2)
        self.ljm = import_ljm(path)

    def _check_name(self, ch, pattern: str, example: str) -> None:
        if not re.fullmatch(pattern, ch.physical):
            raise PlantConfigError(f"{ch.path}.physical",
                                   f"LabJack channel {ch.physical!r} is not {example}")
        try:
            self.ljm.nameToAddress(ch.physical)
        except Exception as exc:  # noqa: BLE001 - LJMError for names LJM does not know
            raise PlantConfigError(f"{ch.path}.physical",
                                   f"LabJack has no channel {ch.physical!r} ({exc})") from None

    def open(self) -> None:
        try:
            self.handle = self.ljm.openS(self.device_type, self.connection, self.device)
        except Exception as exc:  # noqa: BLE001 - LJMError: no device
            raise PlantConfigError(f"{self.path}.device",
                                   f"cannot open LabJack {self.device_type} {self.device!r} "
                                   f"over {self.connection} ({exc})") from None

    def configure(self, inputs, outputs, rate_hz, safe_volts) -> None:
        super().configure(inputs, outputs, rate_hz, safe_volts)
        names, values = [], []
        for ch in self.inputs:
            self._check_name(ch, r"AIN\d+", "an analog input like AIN0")
            lo, hi = ch.volt_range
            names += [f"{ch.physical}_RANGE", f"{ch.physical}_NEGATIVE_CH",
                      f"{ch.physical}_RESOLUTION_INDEX", f"{ch.physical}_SETTLING_US"]
            values += [max(abs(lo), abs(hi)), self.negative_channel, self.resolution_index,
                       self.settling_us]
        for ch in self.outputs:
            self._check_name(ch, r"T?DAC\d+", "an output like DAC0 or TDAC0")
            kind = "TDAC" if ch.physical.startswith("TDAC") else "DAC"
            lo, hi = DAC_RANGE[kind]
            if ch.volt_range[0] < lo or ch.volt_range[1] > hi:
                raise PlantConfigError(f"{ch.path}.volt_range",
                                       f"{ch.physical} outputs [{lo:g}, {hi:g}] V, not "
                                       f"[{ch.volt_range[0]:g}, {ch.volt_range[1]:g}]"
                                       + (" (use an LJTick-DAC, TDACn, for ±10 V)"
                                          if kind == "DAC" else ""))
        if names:
            self.ljm.eWriteNames(self.handle, len(names), names, values)
        # one packet per period: writes first, then reads
        w, r = self.ljm.constants.WRITE, self.ljm.constants.READ
        self._frame_names = [c.physical for c in self.outputs] + [c.physical for c in
                                                                  self.inputs]
        self._frame_writes = [w] * len(self.outputs) + [r] * len(self.inputs)
        self._frame_counts = [1] * len(self._frame_names)
        self._frame_values = [0.0] * len(self._frame_names)
        self._n_out = len(self.outputs)
        self._last_read = np.zeros(len(self.inputs))
        self._pending: np.ndarray | None = None

    def read(self, volts: np.ndarray) -> None:
        # the period's packet carries the previous write and this read (one round trip)
        vals = self._frame_values
        out = self._pending if self._pending is not None else self.safe_volts
        for i in range(self._n_out):
            vals[i] = float(out[i])
        try:
            res = self.ljm.eNames(self.handle, len(self._frame_names), self._frame_names,
                                  self._frame_writes, self._frame_counts, vals)
        except Exception as exc:  # noqa: BLE001 - LJMError
            raise PlantError(f"LabJack I/O failed: {exc}") from exc
        volts[:] = res[self._n_out:]

    def write(self, volts: np.ndarray) -> None:
        # queued for the next packet; written immediately when no input is read
        self._pending = np.array(volts, dtype=float)
        if not self.inputs:
            self.ljm.eWriteNames(self.handle, self._n_out, self._frame_names[: self._n_out],
                                 [float(v) for v in volts])

    def write_safe(self) -> None:
        if self.handle is None or not self.outputs:
            return
        self._pending = None
        try:
            self.ljm.eWriteNames(self.handle, len(self.outputs),
                                 [c.physical for c in self.outputs],
                                 [float(v) for v in self.safe_volts])
        except Exception:  # noqa: BLE001 - best effort
            pass

    def release(self, handle) -> None:
        self.ljm.close(handle)
