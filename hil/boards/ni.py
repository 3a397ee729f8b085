"""NI-DAQmx backend: hardware-timed single-point analog I/O paced by the board's sample clock.

Two tasks: analog inputs with a sample clock at the loop rate in
``AcquisitionType.HW_TIMED_SINGLE_POINT`` mode, and analog outputs on the same clock
(``/<device>/ai/SampleClock``). The loop waits with ``DAQmxWaitForNextSampleClock``, which
the nidaqmx Python package does not wrap: it is called through the package's own library
handle with ctypes, and its ``isLate`` flag as well as the missed-sample-clock errors
(-209802, -209803) count as overruns. PCIe/PXI devices support HW-timed single point; USB
X-series devices do not: set ``hw_timed = false`` there and the loop is paced by the host
clock (software-timed on-demand I/O).

Options (``[hil.nidaqmx]``): ``terminal_config`` (default/rse/nrse/diff/pseudo_diff),
``hw_timed`` (true), ``timeout_s`` (1.0).
"""

from __future__ import annotations

import ctypes
import sys

import numpy as np

from cosim.errors import PlantConfigError, PlantError
from hil.boards.base import Board, missing_driver

__all__ = ["NidaqmxBoard", "import_nidaqmx", "INSTALL_HINT", "MISSED_SAMPLE_CLOCK", "TERMINALS"]

INSTALL_HINT = ("the nidaqmx board needs NI-DAQmx and its Python package: "
                "pip install 'turret-cosim[nidaqmx]' (and the NI-DAQmx driver from ni.com)")
MISSED_SAMPLE_CLOCK = (-209802, -209803)
TERMINALS = {"default": "DEFAULT", "rse": "RSE", "nrse": "NRSE", "diff": "DIFF",
             "pseudo_diff": "PSEUDO_DIFF"}


def import_nidaqmx(path: str = "hil"):
    """Import nidaqmx or raise ConfigError with the install hint."""
    try:
        import nidaqmx
        import nidaqmx.constants  # noqa: F401
        import nidaqmx.stream_readers  # noqa: F401
        import nidaqmx.stream_writers  # noqa: F401
    except ImportError as exc:
        raise missing_driver(INSTALL_HINT, exc, path) from None
    return nidaqmx


class NidaqmxBoard(Board):
    """NI-DAQmx analog inputs and outputs."""

    kind = "nidaqmx"
    option_keys = ("terminal_config", "hw_timed", "timeout_s")

    def __init__(self, device: str, options: dict, *, path: str = "hil",
                 rate_hz: float = 1000.0):
        super().__init__(device, options, path=path)
        opt = self.read_options()
        self.terminal = TERMINALS[opt.string("terminal_config", "default",
                                             choices=tuple(TERMINALS))]
        self.hw_timed = opt.boolean("hw_timed", True)
        self.timeout = opt.number("timeout_s", 1.0, minimum=0.0, exclusive_min=True)
        self.rate_hz = rate_hz
        # before anything is opened: the install hint, no traceback
        self.nidaqmx = import_nidaqmx(path)
        self.ai_task = self.ao_task = None
        self.reader = self.writer = None
        self._started = False
        self._wait = None
        self._late = ctypes.c_uint32(0)

    def _phys(self, name: str) -> str:
        return name if "/" in name else f"{self.device}/{name}"

    def open(self) -> None:
        system = self.nidaqmx.system.System.local()
        names = [d.name for d in system.devices]
        if self.device not in names:
            raise PlantConfigError(f"{self.path}.device", f"no NI-DAQmx device {self.device!r}; "
                                   f"found: {', '.join(names) if names else 'none'}")
        self._dev = system.devices[self.device]

    def configure(self, inputs, outputs, rate_hz, safe_volts) -> None:
        super().configure(inputs, outputs, rate_hz, safe_volts)
        nd = self.nidaqmx
        const = nd.constants
        ai_avail = list(self._dev.ai_physical_chans.channel_names)
        ao_avail = list(self._dev.ao_physical_chans.channel_names)
        for ch in self.inputs:
            if self._phys(ch.physical) not in ai_avail:
                raise self.unknown_channel(ch, ai_avail)
        for ch in self.outputs:
            if self._phys(ch.physical) not in ao_avail:
                raise self.unknown_channel(ch, ao_avail)
        term = getattr(const.TerminalConfiguration, self.terminal)
        self.ai_task = nd.Task("turret_cosim_ai")
        self.ao_task = nd.Task("turret_cosim_ao")
        for ch in self.inputs:
            self.ai_task.ai_channels.add_ai_voltage_chan(
                self._phys(ch.physical), terminal_config=term, min_val=ch.volt_range[0],
                max_val=ch.volt_range[1])
        for ch in self.outputs:
            self.ao_task.ao_channels.add_ao_voltage_chan(
                self._phys(ch.physical), min_val=ch.volt_range[0], max_val=ch.volt_range[1])
        if self.hw_timed:
            mode = const.AcquisitionType.HW_TIMED_SINGLE_POINT
            self.ai_task.timing.cfg_samp_clk_timing(rate_hz, sample_mode=mode)
            self.ao_task.timing.cfg_samp_clk_timing(
                rate_hz, source=f"/{self.device}/ai/SampleClock", sample_mode=mode)
            self._wait = self._wait_function()
        from nidaqmx.stream_readers import AnalogMultiChannelReader
        from nidaqmx.stream_writers import AnalogMultiChannelWriter

        self.reader = AnalogMultiChannelReader(self.ai_task.in_stream)
        self.writer = AnalogMultiChannelWriter(self.ao_task.out_stream, auto_start=False)
        self._buf_in = np.zeros(len(self.inputs))
        self._buf_out = np.zeros(len(self.outputs))

    def _wait_function(self):
        """``DAQmxWaitForNextSampleClock`` from the nidaqmx package's library handle."""
        from nidaqmx._lib import lib_importer

        lib = lib_importer.windll if sys.platform.startswith("win") else lib_importer.cdll
        try:
            f = lib.DAQmxWaitForNextSampleClock
        except AttributeError as exc:
            raise PlantError(f"NI-DAQmx library has no DAQmxWaitForNextSampleClock ({exc})"
                             ) from exc
        f.argtypes = [lib_importer.task_handle, ctypes.c_double, ctypes.POINTER(ctypes.c_uint32)]
        f.restype = ctypes.c_int32
        return f

    def start(self) -> None:
        self.writer.write_one_sample(np.ascontiguousarray(self.safe_volts), timeout=self.timeout)
        self.ao_task.start()
        self.ai_task.start()
        self._started = True

    def read(self, volts: np.ndarray) -> None:
        self.reader.read_one_sample(self._buf_in, timeout=self.timeout)
        volts[:] = self._buf_in

    def write(self, volts: np.ndarray) -> None:
        self._buf_out[:] = volts
        self.writer.write_one_sample(self._buf_out, timeout=self.timeout)

    def wait_for_next_period(self, timeout_s: float) -> bool:
        if self._wait is None:
            raise PlantError("nidaqmx: not hardware timed")
        self._late.value = 0
        code = self._wait(self.ai_task._handle, float(timeout_s), ctypes.byref(self._late))
        if code in MISSED_SAMPLE_CLOCK:
            return True
        if code < 0:
            raise PlantError(f"NI-DAQmx: DAQmxWaitForNextSampleClock failed with error {code}")
        return bool(self._late.value)

    def _on_demand_safe(self) -> None:
        """Safe voltages through a fresh software-timed task (the clocked tasks are gone)."""
        try:
            with self.nidaqmx.Task("turret_cosim_safe") as t:
                for ch in self.outputs:
                    t.ao_channels.add_ao_voltage_chan(self._phys(ch.physical),
                                                      min_val=ch.volt_range[0],
                                                      max_val=ch.volt_range[1])
                t.write([float(v) for v in self.safe_volts], auto_start=True)
        except Exception:  # noqa: BLE001 - nothing more can be done
            pass

    def write_safe(self) -> None:
        if not self.outputs:
            return
        if self.writer is None or not self._started:
            return  # start() writes the safe sample first; close() writes it on demand
        try:
            self._buf_out[:] = self.safe_volts
            self.writer.write_one_sample(self._buf_out, timeout=self.timeout)
        except Exception:  # noqa: BLE001 - the on-demand write after stop() covers it
            pass

    def stop(self) -> None:
        if self._started:
            if self._wait is not None:  # let the clock take the safe sample out
                try:
                    self.wait_for_next_period(self.timeout)
                except Exception:  # noqa: BLE001
                    pass
            for task in (self.ai_task, self.ao_task):
                try:
                    task.stop()
                except Exception:  # noqa: BLE001
                    pass
            self._started = False

    def close(self) -> None:
        if self.ao_task is None and self.ai_task is None:
            return
        self.write_safe()
        self.stop()
        for task in (self.ai_task, self.ao_task):
            if task is not None:
                try:
                    task.close()
                except Exception:  # noqa: BLE001
                    pass
        self.ai_task = self.ao_task = None
        self.writer = self.reader = None
        if self.outputs:
            self._on_demand_safe()
