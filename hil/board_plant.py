"""A board as a plant: scaling, safety and real-time pacing around any :class:`Board`.

This is the seam's board side (cosim/plant.py): the master calls ``read`` -> controller ->
``write`` -> ``advance`` every period, exactly as with an FMU; ``advance`` waits for the next
absolute deadline (or the board's own sample clock), so the master never knows it drives a
bench. Per period the plant records wake-up latency, period, compute time (between the board
read and the board write, i.e. the controller) and I/O time, exposed through
``diagnostic_names``/``diagnostics`` and summarized by ``summary``/``report``.

Safety (thesis 5.2 and what a bench needs): every output is clamped and slew limited; the
FAULT CHECK trips when ``|u|`` stays above its threshold too long; every input is checked for
NaN, range and a stuck value. A trip writes the safe outputs at once, latches the board on
disk and raises :class:`cosim.errors.PlantFault` (exit code 4). Ctrl-C and SIGTERM write the
safe outputs inside the signal handler before anything else happens (installed with
:class:`cosim.interrupts.StopSignals` while the plant is active), then hand over to the handler
it replaced, the master's orderly stop, or raise KeyboardInterrupt when there is none;
``deactivate`` and ``close`` write them again, so the outputs are safe on every exit path.

The ``[hil]`` factories that build it (the entry points) are in :mod:`hil.plant`.

Why one module of over 400 lines: it is one class, and all its methods keep the same two
things right, the safe state on every exit path and the buffers the per-period path reuses.
Its factories (:mod:`hil.plant`), the timing report and files (:mod:`hil.timing`) and the
safety rules with their messages (:mod:`hil.safety`) live apart already; splitting the class
itself would spread the safe-state handling over several files. (Why this module is long:
see above.)
"""

from __future__ import annotations

import math
import signal
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import CosimError, PlantConfigError, PlantError, PlantFault
from cosim.interrupts import StopSignals
from cosim.plant import PlantBase
from hil.board_kernels import read_kernel, warm_up, write_kernel
from hil.boards.base import Board, PhysicalChannel
from hil.config import BenchConfig
from hil.rt import Pacer, RealtimeState, TimingLog, enter_realtime, leave_realtime
from hil.safety import SAFE_STATE, FaultCheck, FaultLatch, OutputLimiter, SensorSanity
from hil.timing import format_bench_report, timing_summary, write_timing_files

__all__ = ["BoardPlant", "TIMING_NAMES"]

#: the per-period timing diagnostics, in the order of a :class:`hil.rt.TimingLog` row
TIMING_NAMES = ("hil.period_us", "hil.latency_us", "hil.compute_us", "hil.io_us",
                "hil.overrun")


class BoardPlant(PlantBase):
    """A :class:`Board` behind the Plant protocol.

    Parameters
    ----------
    cfg : BenchConfig
        The validated ``[hil]`` table.
    board : Board
        The backend.
    out_dir : Path, optional
        Run directory: the timing log (``timing.npz``, ``timing.json``) and histogram
        (``plots/timing_histogram.png``)
        are written there on close.
    latch_dir : Path, optional
        Where the fault latch lives (default :func:`hil.safety.state_dir`).
    """

    realtime = True

    def __init__(self, cfg: BenchConfig, board: Board, *, out_dir: Path | None = None,
                 latch_dir: Path | None = None):
        self.cfg = cfg
        self.board = board
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.period = 1.0 / cfg.rate_hz
        self.latch = FaultLatch(cfg.board_id(), latch_dir)
        ins, outs = cfg.inputs, cfg.outputs
        self._ins, self._outs, self._diffs = ins, outs, cfg.differences
        self.diagnostic_names = TIMING_NAMES + tuple(f"hil.{c.name}_volts" for c in outs)
        # scaling vectors
        self._in_scale = np.array([c.scale for c in ins])
        self._in_off = np.array([c.offset for c in ins])
        self._out_scale = np.array([c.scale for c in outs])
        self._out_off = np.array([c.offset for c in outs])
        self._safe = np.array([c.safe_value for c in outs])
        self._safe_volts = self._out_scale * self._safe + self._out_off
        idx = {c.name: i for i, c in enumerate(ins)}
        self._diff_a = np.array([idx[c.of[0]] for c in self._diffs], dtype=np.intp)
        self._diff_b = np.array([idx[c.of[1]] for c in self._diffs], dtype=np.intp)
        # buffers
        self._volts_in = np.zeros(len(ins))
        self._values = np.zeros(len(ins) + len(self._diffs))
        self._cmd = self._safe.copy()
        self._lim = self._safe.copy()
        self._volts_out = self._safe_volts.copy()
        self._out_map: np.ndarray = np.zeros(0, dtype=np.intp)
        self._in_map: np.ndarray = np.zeros(0, dtype=np.intp)
        # safety
        dt = self.period
        self.limiter = OutputLimiter([c.limits[0] for c in outs], [c.limits[1] for c in outs],
                                     [c.slew_per_s for c in outs], dt, self._safe)
        self.fault_check = (FaultCheck([c.name for c in outs], cfg.safety.fault_threshold,
                                       cfg.safety.fault_time_s, dt)
                            if cfg.safety.fault_check else None)
        fcc = self.fault_check
        self._fc_threshold = fcc.threshold if fcc else math.inf
        self._fc_limit = fcc.limit if fcc else 1 << 62
        self._fc_count = fcc.count if fcc else np.zeros(len(outs), dtype=np.int64)
        ranges = [c.plausible_range() for c in ins]
        self.sanity = SensorSanity([c.name for c in ins], [r[0] for r in ranges],
                                   [r[1] for r in ranges], [c.stuck_time_s for c in ins], dt)
        # timing
        self.pacer = Pacer(self.period, cfg.realtime.spin_us * 1e-6)
        self.timing_log = TimingLog()
        self._t_read0 = self._t_read1 = self._t_write0 = self._t_write1 = 0
        self._last_wake = 0
        self._last_row = np.full(len(TIMING_NAMES), np.nan)
        self._streak = 0
        self._warned = 0
        #: every signal the board offers (the master records them all)
        self.output_names = tuple(c.signal for c in (*ins, *self._diffs))
        self.input_names = tuple(c.signal for c in outs)
        self.key_paths: dict[str, str] = {}
        self._stopping = False
        self._startup = True
        self._activated_ns = 0
        self.startup_period_ms: float | None = None
        # state
        self.t = 0.0
        self.configured = self.active = self.closed = False
        self.fault: str | None = None
        self.stop_reason: str | None = None
        self.rt_state: RealtimeState | None = None
        self._signals = StopSignals(self._on_signal)
        self._written_files = False
        self._summary_cache: dict | None = None

    # ------------------------------------------------------------------ lifecycle
    def configure(self, inputs, outputs, key_paths=None) -> None:
        """Resolve the master's signal names against the channels, then open the board."""
        if key_paths:
            self.key_paths = dict(key_paths)
        by_out = {}
        for i, c in enumerate(self._outs):
            by_out[c.signal] = i
            by_out.setdefault(c.name, i)
        by_in = {}
        for i, c in enumerate((*self._ins, *self._diffs)):
            by_in[c.signal] = i
            by_in.setdefault(c.name, i)
        path = f"{self.cfg.path}.channels"
        missing_in = [n for n in inputs if n not in by_out]
        missing_out = [n for n in outputs if n not in by_in]
        first = (missing_in or missing_out or [None])[0]
        if first in self.key_paths:  # the mapping key that asked for it
            path = self.key_paths[first]
        if missing_in:
            raise PlantConfigError(
                path, f"no output channel (direction = \"out\") in {self.cfg.path}.channels "
                      f"for plant input(s) "
                      f"{', '.join(map(repr, missing_in))}; output channels give: "
                      f"{', '.join(sorted(c.signal for c in self._outs))}")
        if missing_out:
            raise PlantConfigError(
                path, f"no input channel in {self.cfg.path}.channels for plant output(s) "
                      f"{', '.join(map(repr, missing_out))} (add a channel with that signal, "
                      f"or map a constant); input channels give: "
                      f"{', '.join(sorted(c.signal for c in (*self._ins, *self._diffs)))}")
        self._out_map = np.array([by_out[n] for n in inputs], dtype=np.intp)
        self._in_map = np.array([by_in[n] for n in outputs], dtype=np.intp)
        self.input_names, self.output_names = tuple(inputs), tuple(outputs)
        phys_in = [PhysicalChannel(c.name, c.physical, c.volt_range, c.path) for c in self._ins]
        phys_out = [PhysicalChannel(c.name, c.physical, c.volt_range, c.path)
                    for c in self._outs]
        try:
            self.board.open()
            self.board.configure(phys_in, phys_out, self.cfg.rate_hz, self._safe_volts)
        except BaseException:
            self.board.close()
            raise
        self.configured = True

    def activate(self, start_time: float) -> None:
        """Check the fault latch, write the safe outputs, enter real time, start the clock."""
        if not self.configured:
            raise PlantError("board plant activated before configure")
        self.latch.check()
        self.t = float(start_time)
        self.fault = None
        self.stop_reason = None
        self._stopping = False
        self.limiter.reset()
        self.sanity.reset()
        if self.fault_check is not None:
            self.fault_check.reset()
        self._fc_count[:] = 0
        self._cmd[:] = self._safe
        warm_up()
        self.board.write_safe()
        self.rt_state = enter_realtime(self.cfg.realtime)
        self._signals.install()
        self.active = True
        self.board.start()  # last: a board with a watchdog expects commands from now on
        now = time.monotonic_ns()
        self.pacer.start(now)
        self._last_wake = self._activated_ns = now
        self._startup = not self.board.hw_timed
        self._t_read0 = self._t_read1 = self._t_write0 = self._t_write1 = now

    def read(self, out: np.ndarray) -> None:
        t0 = time.monotonic_ns()
        try:
            self.board.read(self._volts_in)
        except Exception as exc:
            self._board_failed(exc, "read")
            raise
        sn = self.sanity
        code, i = read_kernel(self._volts_in, self._in_scale, self._in_off, sn.lo, sn.hi,
                              sn.last, sn.same, sn.stuck_limit, self._diff_a, self._diff_b,
                              self._values, self._in_map, out)
        if code:
            msg = sn.message(code, i, self._values[i], self._volts_in[i])
            fault = PlantFault(f"{msg}; {SAFE_STATE}", self.t)
            self._trip(fault)
            raise fault
        self._t_read0 = t0
        self._t_read1 = time.monotonic_ns()

    def write(self, values: np.ndarray) -> None:
        t0 = time.monotonic_ns()
        if self._stopping:  # after Ctrl-C / SIGTERM only safe values go out
            self._safe_now()
            self._t_write0 = t0
            self._t_write1 = time.monotonic_ns()
            return
        self._cmd[self._out_map] = values
        lm, fc = self.limiter, self.fault_check
        code, i = write_kernel(self._cmd, lm.lo, lm.hi, lm.step_max, lm.safe, lm.last,
                               lm.clamped, lm.slewed, fc is not None, self._fc_threshold,
                               self._fc_count, self._fc_limit, self._out_scale, self._out_off,
                               self._lim, self._volts_out)
        if code:
            fault = PlantFault(fc.message(i, self._lim[i]), self.t)
            self._trip(fault)
            raise fault
        try:
            self.board.write(self._volts_out)
        except Exception as exc:
            self._board_failed(exc, "write")
            raise
        self._t_write0 = t0
        self._t_write1 = time.monotonic_ns()

    def advance(self, t: float, h: float) -> None:
        """Wait for the next period; record its timing; apply the overrun policy."""
        if self.board.hw_timed:
            try:
                late = self.board.wait_for_next_period(max(10 * self.period, 0.1))
            except CosimError:
                self._safe_now()
                raise
            wake = time.monotonic_ns()
            self.pacer.k += 1
            deadline = self.pacer.t0_ns + self.pacer.k * self.pacer.period_ns
            overrun = bool(late)
        else:
            if self._startup:
                # the first period carries one-off costs (lazy imports, first calls of compiled
                # code): the clock starts at its end, and it is reported apart
                self._startup = False
                now = time.monotonic_ns()
                self.startup_period_ms = (now - self._activated_ns) * 1e-6
                self.pacer.start(now)
                self._last_wake = now
                self.t = t + h
                return
            deadline, wake, overrun = self.pacer.wait()
        row = self._last_row
        row[0] = (wake - self._last_wake) * 1e-3
        row[1] = (wake - deadline) * 1e-3
        row[2] = (self._t_write0 - self._t_read1) * 1e-3
        row[3] = ((self._t_read1 - self._t_read0) + (self._t_write1 - self._t_write0)) * 1e-3
        row[4] = float(overrun)
        self.timing_log.append((wake - self.pacer.t0_ns) * 1e-9, row[1], row[0], row[2], row[3],
                        row[4])
        self._last_wake = wake
        self.t = t + h
        if overrun:
            self._streak += 1
            policy = self.cfg.overrun_policy
            if policy == "warn" and (self._warned < 10 or self._warned % 1000 == 0):
                print(f"hil: overrun at t = {self.t:.4f} s (period {row[0]:.0f} us, "
                      f"streak {self._streak})", file=sys.stderr)
            if policy == "warn":
                self._warned += 1
            if policy == "stop" and self._streak >= self.cfg.overrun_stop_after:
                self.stop_reason = f"{self._streak} consecutive overruns"
                self._safe_now()
                raise PlantFault(
                    f"{self._streak} consecutive overruns (hil.overrun_stop_after = "
                    f"{self.cfg.overrun_stop_after}); the loop cannot hold "
                    f"{self.cfg.rate_hz:g} Hz; outputs set to their safe values", self.t)
        else:
            self._streak = 0

    def set_value(self, name: str, value: float) -> None:
        if not self.board.set_value(name, value):
            raise PlantError(f"the {self.board.kind} board cannot set {name!r} (a bench has "
                             f"no such parameter; only the virtual board forwards plant "
                             f"inputs and parameters)", self.t)

    def check_settable(self, name: str) -> str | None:
        """Why an event cannot set ``name`` on this board (None: it can)."""
        return self.board.check_settable(name)

    def start_value(self, name: str) -> float | None:
        """Start value of a plant variable, when the board knows its plant (virtual board)."""
        return self.board.start_value(name)

    def deactivate(self) -> None:
        """Safe outputs first, then leave real time and restore the signal handlers."""
        self._safe_now()
        try:
            self.board.stop()
        except Exception:  # noqa: BLE001 - the safe values are written already
            pass
        if self.rt_state is not None:
            leave_realtime(self.rt_state)
        self._signals.restore()
        self.active = False

    def close(self) -> None:
        if self.closed:
            return
        try:
            if self.active:
                self.deactivate()
            else:
                self._safe_now()
        finally:
            self.closed = True
            try:
                self._summary_cache = self._build_summary()
            finally:
                try:
                    self.board.close()
                finally:
                    self._write_files()

    def reset(self) -> bool:
        """Clear a latched fault of this board (the explicit reset). True if one was set."""
        self.fault = None
        return self.latch.clear()

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self, out: np.ndarray) -> None:
        n = len(TIMING_NAMES)
        out[:n] = self._last_row
        applied = self.board.applied_volts()
        out[n:] = self._volts_out if applied is None else applied

    def timing(self) -> dict[str, Any]:
        return timing_summary(self.timing_log.array(), self.period, self.pacer.skipped)

    def _build_summary(self) -> dict[str, Any]:
        rt = self.rt_state
        lim = self.limiter
        return {
            "hil": {
                "board": self.cfg.board,
                "device": self.cfg.device,
                "rate_hz": self.cfg.rate_hz,
                "overrun_policy": self.cfg.overrun_policy,
                "realtime_applied": list(rt.applied) if rt else [],
                "realtime_degraded": list(rt.degraded) if rt else [],
                "fault": self.fault,
                "stop_reason": self.stop_reason,
                "startup_period_ms": self.startup_period_ms,
                "clamped_periods": {c.name: int(n) for c, n in zip(self._outs, lim.clamped,
                                                                   strict=True)},
                "slew_limited_periods": {c.name: int(n) for c, n in zip(self._outs,
                                                                        lim.slewed,
                                                                        strict=True)},
                "timing": self.timing(),
                **self.board.summary(),
            }
        }

    def summary(self) -> dict[str, Any]:
        if self.closed and self._summary_cache is not None:
            return self._summary_cache
        return self._build_summary()

    def report(self) -> str:
        return format_bench_report(self.summary()["hil"], self.cfg.board_id())

    def _write_files(self) -> None:
        if self._written_files or self.out_dir is None or len(self.timing_log) == 0:
            return
        self._written_files = True
        s = self._summary_cache or self._build_summary()
        try:
            write_timing_files(self.out_dir, self.timing_log.array(), self.period,
                               s["hil"]["timing"])
        except OSError as exc:
            warnings.warn(f"hil: could not write the timing files: {exc}", RuntimeWarning,
                          stacklevel=2)

    # ------------------------------------------------------------------ safety helpers
    def _safe_now(self) -> None:
        """Write the safe outputs; never raises."""
        self._cmd[:] = self._safe
        self._volts_out[:] = self._safe_volts
        self.limiter.reset()
        try:
            self.board.write_safe()
        except Exception:  # noqa: BLE001 - best effort, nothing else can be done here
            pass

    def _board_failed(self, exc: Exception, what: str) -> None:
        """Safe outputs first; a board error that is not the project's becomes a PlantError
        (a :class:`CosimError` goes on as it is)."""
        self._safe_now()
        if not isinstance(exc, CosimError):
            raise PlantError(f"{self.board.kind} board {what} failed: {exc}", self.t) from exc

    def _trip(self, exc: PlantFault) -> None:
        self._safe_now()
        self.fault = str(exc)
        self.latch.set(self.fault, self.t)

    def _on_signal(self, signum, frame) -> None:
        """Safe outputs at once; then the previous handler (the master's orderly stop)."""
        self._safe_now()
        self._stopping = True
        self.stop_reason = f"signal {signal.Signals(signum).name}"
        if not self._signals.chain(signum, frame):
            raise KeyboardInterrupt(self.stop_reason)
