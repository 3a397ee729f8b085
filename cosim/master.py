"""The co-simulation master: a fixed-step loop at the controller period, for any plant.

Per period ``k`` (``t = t0 + k h``; docs/architecture.md, "one control period"):

1. scenario events due at step ``k`` (plant inputs/parameters via ``set_value``, controller
   options via ``set_option``, rate commands), active ramps, and the monitor's changes;
2. ``plant.read`` -> the outputs land in a preallocated *frame* vector;
3. the controller's measurement matrix (axes x ``controller.INPUT_NAMES``) is gathered from the
   frame (command, feedback, relative rate, accelerometer, hull rate, each with the mapping's
   gain and offset; constants such as a missing accelerometer sit in fixed frame slots);
4. ``controller.step`` -> actuator commands, copied into the frame and ``plant.write``;
5. recording: the frame (time, plant outputs, commands, actuator commands, plant diagnostics,
   controller signals) is copied into the recorder's current chunk (every ``record_every``
   periods); the feedback gyros are kept at full rate for the accuracy metric (eq. 3.26);
6. ``plant.advance(t, h)`` -- an FMU's ``doStep``, or a board's wait for its next period.

One loop skeleton (:meth:`Master._periods`) serves every plant; what a period does with the
plant is a :class:`ProtocolStepper`: through the :class:`cosim.plant.Plant` protocol, or, for a
:class:`cosim.plant.FastPlant` that is not real time, one compiled call of
:mod:`cosim.fastpath` (set inputs, doStep, get outputs, record, gather).

Before the plant is activated the compiled kernels are loaded and the controller takes one
throw-away step (its state restored), so the first period does not wait for code to load and the
reported wall time and real-time factor are those of the loop.

The master knows nothing of the plant's kind; real-time pacing lives in the plant. It always
calls ``deactivate()`` and then ``close()`` (in a ``finally``), on normal ends, plant errors,
``KeyboardInterrupt`` and SIGTERM. The first SIGINT/SIGTERM ends the run after the current
period; a second one raises ``KeyboardInterrupt`` at once.

A *monitor* (the live page) is called every ``monitor.every`` periods at a period boundary with
the frame; it must not block. The changes it hands back are applied at that boundary and
recorded as events, like the scenario's own.

Every period's work is O(1): no allocation, no dictionary look-up, no per-step Python loop over
signals (a few NumPy slice copies and one gather).
"""

from __future__ import annotations

import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from cosim import fastpath
from cosim.errors import PlantError
from cosim.events import Event, EventApplier
from cosim.frame import N_INPUTS, FrameLayout, Wiring
from cosim.interrupts import StopSignals
from cosim.plant import FastPlant
from cosim.steppers import FastStepper, ProtocolStepper

__all__ = ["Event", "MasterResult", "Monitor", "Master"]


@dataclass
class MasterResult:
    """What a run did (the summary is computed from this and the recorded data)."""

    status: str  # "completed", "interrupted", "failed"
    steps: int
    simulated_s: float
    wall_s: float
    error: BaseException | None = None
    interrupt: str | None = None
    timing: dict[str, float] = field(default_factory=dict)
    events: list[Event] = field(default_factory=list)
    gyro: np.ndarray | None = None  # (steps, naxes) full-rate feedback gyro (rad/s)
    command: np.ndarray | None = None  # (steps, naxes) full-rate command (rad/s)


class Monitor(Protocol):
    """Watches a run from outside the loop (the live page); never blocks the loop."""

    #: periods between two calls of :meth:`exchange`
    every: int

    def start(self, master: Master) -> None:
        """Before the first period (the plant is not active yet); may wait for a start."""

    def exchange(self, k: int, t: float, frame: np.ndarray, signals: np.ndarray) -> Sequence:
        """At the boundary before period ``k``: take a copy of what to show (``frame`` as
        :attr:`Master.column_names`, ``signals`` the controller's (naxes, nsig) signals), and
        return the changes to apply now: :class:`Event` s (their ``step`` is ignored), or the
        string ``"stop"`` to end the run through the plant's safe path."""

    def finish(self, result: MasterResult) -> None:
        """After the run (the plant is closed)."""


class Master:
    """Fixed-step master driving one plant and one multi-axis controller.

    Parameters
    ----------
    plant : cosim.plant.Plant
        Already configured with ``wiring.inputs`` / ``wiring.outputs``.
    controller : controller.MultiAxisController
        ``step(meas (naxes, 5)) -> u (naxes,)``, ``signals`` per axis, ``set_option``.
    wiring : Wiring
        Plant signals per controller input.
    commands : ndarray (n_steps, naxes)
        The rate-limited command of every period (rad/s).
    rate_hz, start_time : float
        Controller rate and start time.
    events : list of Event
    record_every : int
        Record every n-th period (a recorder is attached with :meth:`attach`).
    rate_limits : sequence of float, optional
        Per axis acceleration limit (rad/s^2, 0 = none) that command events go through.
    monitor : Monitor, optional
    """

    def __init__(self, plant, controller, wiring: Wiring, commands: np.ndarray, *,
                 rate_hz: float, start_time: float = 0.0, events: Sequence[Event] = (),
                 record_every: int = 1, rate_limits: Sequence[float] | None = None,
                 monitor: Monitor | None = None, nonfinite_check: bool = True):
        self.plant = plant
        self.controller = controller
        self.wiring = wiring
        self.axes = list(wiring.axes)
        self.outputs = list(wiring.outputs)
        self.inputs = list(wiring.inputs)
        self.h = 1.0 / float(rate_hz)
        self.rate_hz = float(rate_hz)
        self.t0 = float(start_time)
        self.commands = np.ascontiguousarray(commands, dtype=np.float64)
        if self.commands.ndim != 2 or self.commands.shape[1] != len(self.axes):
            raise ValueError("commands must have shape (n_steps, naxes)")
        self.n_steps = self.commands.shape[0]
        self.events = sorted(events, key=lambda e: e.step)
        self.record_every = max(1, int(record_every))
        self.rate_limits = [0.0] * len(self.axes) if rate_limits is None else list(rate_limits)
        self.monitor = monitor
        self.nonfinite_check = nonfinite_check
        self.signal_names = [tuple(controller.signal_names[a]) for a in self.axes]
        self.diag_names = tuple(plant.diagnostic_names)
        self.recorder = None
        self.progress = None
        #: use the compiled FMU glue (cosim.fastpath) when the plant offers it
        self.use_fast_path = True
        self.layout = FrameLayout(wiring, self.signal_names, self.diag_names)
        self.column_names = self.layout.names
        self.frame = self.layout.new_frame()
        self.fs = self.layout.fs
        self.record_columns = np.asarray([i for i, n in enumerate(self.column_names)
                                          if not n.startswith(("const.", "meas."))], np.intp)
        self._stop = [False]
        self._interrupt: str | None = None

    @property
    def recorded_names(self) -> list[str]:
        return [self.column_names[i] for i in self.record_columns]

    def select(self, columns: Sequence[int]) -> None:
        """Record only these frame columns (``time`` first)."""
        self.record_columns = np.asarray(columns, dtype=np.intp)

    def attach(self, recorder=None, progress=None) -> None:
        """The recorder (columns = :attr:`recorded_names`) and a progress display."""
        self.recorder = recorder
        self.progress = progress

    # -- events ---------------------------------------------------------------------------------

    def _boundary(self, k: int, stepper: ProtocolStepper) -> None:
        """Events, ramps and the monitor at the boundary before period ``k``."""
        changed = False
        fire = self.applier.fire
        while self._ev_i < len(self.events) and self.events[self._ev_i].step == k:
            ev = self.events[self._ev_i]
            fire(ev, k)
            changed |= ev.kind != "controller"  # the next period's inputs are gathered anew
            self._ev_i += 1
        if self.applier.ramps:
            self.applier.step_ramps(k)
            changed = True
        if self.monitor is not None and k >= self._next_mon:
            self._next_mon = k + self.monitor.every
            self.refresh_signals()
            for ch in self.monitor.exchange(k, self.t0 + k * self.h, self.frame, self.sig):
                if ch == "stop":
                    self.request_stop("safe stop from the live page")
                    continue
                ch.step = k
                fire(ch, k)
                self.fired_live.append(ch)
                changed |= ch.kind != "controller"
        if changed:
            stepper.refresh(k)
        nxt = self.events[self._ev_i].step if self._ev_i < len(self.events) else self.n_steps
        if self.monitor is not None:
            nxt = min(nxt, self._next_mon)
        self._next_point = k + 1 if self.applier.ramps else nxt

    def _on_signal(self, signum, _frame) -> None:
        if self._stop[0]:
            raise KeyboardInterrupt
        self._stop[0] = True
        self._interrupt = signal.Signals(signum).name

    @property
    def stop_requested(self) -> bool:  # a signal or request_stop
        return self._stop[0]

    def request_stop(self, reason: str = "stop requested") -> None:
        """End the run after the current period (thread-safe)."""
        self._interrupt = reason
        self._stop[0] = True

    # -- the loop ---------------------------------------------------------------------------------

    def _signal_matrix(self) -> tuple[np.ndarray, bool]:
        """The controller signals as one (naxes, nsig) array, and whether it is the controller's
        own storage (updated in place by ``step``) or a copy that must be refreshed."""
        src = list(self.controller.signals)
        base = getattr(src[0], "base", None)
        if isinstance(base, np.ndarray) and base.ndim == 2 and base.dtype == np.float64 \
                and base.flags.c_contiguous and base.shape[0] == len(src):
            ok = all(
                s.ndim == 1 and s.dtype == np.float64 and s.size <= base.shape[1]
                and s.__array_interface__["data"][0] == base[i].__array_interface__["data"][0]
                for i, s in enumerate(src))
            if ok:
                return base, True
        n = max(len(s) for s in src)
        return np.zeros((len(src), n)), False

    def refresh_signals(self) -> None:
        """Copy the controller's signals into :attr:`sig` when it is not their own storage."""
        if not self._sig_own:
            for i, s_ in enumerate(self.controller.signals):
                self.sig[i, :len(s_)] = s_

    def _stepper(self) -> ProtocolStepper:
        plant = self.plant
        if (self.use_fast_path and isinstance(plant, FastPlant) and not plant.realtime
                and not self.diag_names):
            try:
                ctx = plant.fast_context(self.frame, self.layout.sl_out.start,
                                         self.layout.sl_u.start)
            except Exception:  # noqa: BLE001 - the protocol path always works
                ctx = None
            if ctx is not None:
                return FastStepper(self, ctx)
        return ProtocolStepper(self)

    def run(self) -> MasterResult:
        """Run to the stop time (or until stopped / failed); always deactivate and close."""
        plant = self.plant
        n, h, t0 = self.n_steps, self.h, self.t0
        naxes = len(self.axes)
        # ts: commands (columns 0..naxes-1) and full-rate gyros (naxes..2 naxes-1)
        self.ts = ts = np.zeros((n, 2 * naxes))
        ts[:, :naxes] = self.commands
        self.applier = EventApplier(self.plant, self.controller, self.axes, self.signal_names,
                                    ts, self.h, self.t0, self.rate_limits)
        self.fired_live: list[Event] = []
        self._stop[0] = False
        self.done = 0
        signals = StopSignals(self._on_signal).install()
        status, error = "completed", None
        stepper: ProtocolStepper | None = None
        warm_up_s = activate_s = 0.0
        wall0 = time.perf_counter()
        try:
            fastpath.warm_up(())
            if isinstance(plant, FastPlant):
                plant.fast_warm_up()
            self._warm_controller()
            if self.monitor is not None:
                self.monitor.start(self)
            warm_up_s = time.perf_counter() - wall0
            wall0 += warm_up_s
            plant.activate(t0)
            activate_s = time.perf_counter() - wall0
            wall0 += activate_s  # the loop's wall time starts with the first period
            if self.progress is not None and hasattr(self.progress, "restart"):
                self.progress.restart()
            stepper = self._stepper()
            status = self._periods(stepper)
        except PlantError as exc:
            status, error = "failed", exc
        except KeyboardInterrupt:
            status = "interrupted"
            self._interrupt = self._interrupt or "SIGINT"
        except BaseException as exc:
            status, error = "failed", exc
        finally:
            loop_end = time.perf_counter()
            if stepper is not None:
                stepper.finish(t0 + self.done * h)
            rec = self.recorder
            try:
                plant.deactivate()
            except Exception as exc:  # noqa: BLE001 - must still close
                error = error or exc
            finally:
                try:
                    plant.close()
                finally:
                    signals.restore()
                    if rec is not None:
                        rec.close()
                    if self.progress is not None:
                        self.progress.update(t0 + self.done * h)
                        self.progress.close()
        wall = loop_end - wall0
        close_s = time.perf_counter() - loop_end
        if status == "failed" and not isinstance(error, PlantError):
            raise error
        done = self.done
        acc = stepper.acc if stepper is not None else [0.0, 0.0, 0.0]
        timing = {"plant_s": acc[0], "controller_s": acc[1], "recording_s": acc[2],
                  "wall_s": wall}
        if self.recorder is not None:
            timing["recording_s"] += self.recorder.wait_s
        timing["other_s"] = max(0.0, wall - timing["plant_s"] - timing["controller_s"]
                                - timing["recording_s"])
        timing["fast_path"] = bool(stepper is not None and stepper.fast)
        timing["warm_up_s"] = warm_up_s  # loading/compiling the kernels, not part of wall_s
        timing["activate_s"] = activate_s  # plant start-up, not part of wall_s
        timing["close_s"] = close_s  # deactivate, close, final flush
        events = sorted([*self.events, *self.fired_live], key=lambda e: e.step)
        result = MasterResult(status=status, steps=done, simulated_s=done * h, wall_s=wall,
                              error=error, interrupt=self._interrupt if status == "interrupted"
                              else None, timing=timing, events=events,
                              gyro=ts[:done, naxes:], command=ts[:done, :naxes])
        if self.monitor is not None:
            self.monitor.finish(result)
        return result

    def _warm_controller(self) -> None:
        """One throw-away controller step (state restored) before the plant starts: a real-time
        plant's first period must not wait for the controller's compiled code to load, and the
        loop's wall time (the real-time factor) should not include a first-use compilation."""
        ctrl = self.controller
        if not (hasattr(ctrl, "snapshot") and hasattr(ctrl, "restore")):
            return
        snap = ctrl.snapshot()
        try:
            ctrl.step(np.zeros((len(self.axes), N_INPUTS)))
        finally:
            ctrl.restore(snap)

    def _periods(self, stepper: ProtocolStepper) -> str:
        """The loop skeleton: boundaries, one stepper period, recording countdown, flushes."""
        n, h, t0 = self.n_steps, self.h, self.t0
        naxes = len(self.axes)
        frame, lay = self.frame, self.layout
        self.ix = lay.int_layout(self.record_columns)
        self.y = frame[lay.sl_out]
        self.u_plant = frame[lay.sl_u]
        self.diag_dst = frame[lay.sl_diag]
        self.meas = frame[lay.sl_meas].reshape(naxes, N_INPUTS)
        self.sig, self._sig_own = self._signal_matrix()
        self.ctrl_step = self.controller.step
        out_cols = np.arange(lay.sl_out.start, lay.sl_out.stop)
        rec_out = np.nonzero(np.isin(self.record_columns, out_cols))[0]
        rec = self.recorder
        has_rec = rec is not None
        buf = rec.buf if has_rec else np.zeros((1, len(self.record_columns)))
        chunk = rec.chunk_rows if has_rec else 0
        self.row = rec.row if has_rec else 0
        every = self.record_every
        stop = self._stop
        self._ev_i = 0
        self._next_mon = 0
        self._next_point = 0
        stepper.begin()
        period = stepper.period
        countdown = 0
        status = "completed"
        try:
            for k in range(n):
                if k == self._next_point:
                    self._boundary(k, stepper)
                record = has_rec and countdown == 0
                period(k, t0 + k * h, h, record, buf)
                self.done = k + 1
                if countdown == 0:
                    countdown = every
                    if record and self.row == chunk:
                        rec.row, self.row = chunk, 0  # handed over even if the check raises
                        self._flush(buf, chunk, rec_out, t0 + (k + 1) * h)
                        buf = rec.buf
                countdown -= 1
                if stop[0]:
                    status = "interrupted"
                    break
            if has_rec and self.nonfinite_check and self.row:
                self._check_finite(buf, self.row, rec_out)
        finally:
            if has_rec:
                rec.row = self.row
        return status

    def _flush(self, buf: np.ndarray, nrows: int, cols: np.ndarray, t_next: float) -> None:
        try:
            if self.nonfinite_check:
                self._check_finite(buf, nrows, cols)
        finally:
            self.recorder.flush()
        if self.progress is not None:
            self.progress.update(t_next)

    def _check_finite(self, buf: np.ndarray, nrows: int, cols: np.ndarray) -> None:
        block = buf[:nrows][:, cols] if len(cols) else None
        if block is None or np.isfinite(block).all():
            return
        bad_r, bad_c = np.argwhere(~np.isfinite(block))[0]
        name = self.recorded_names[cols[bad_c]]
        t = buf[bad_r, 0]
        raise PlantError(f"non-finite plant output {name!r}", float(t))
