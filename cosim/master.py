"""The co-simulation master: a fixed-step loop at the controller period, for any plant.

Per period ``k`` (``t = t0 + k h``, DESIGN.md "data flow of one control period"):

1. scenario events due at step ``k`` (plant inputs/parameters via ``set_value``, controller
   options via ``set_option``), and active ramps;
2. ``plant.read`` -> the outputs land in a preallocated *frame* vector;
3. the controller's measurement matrix (axes x ``controller.INPUT_NAMES``) is gathered from the
   frame (command, feedback, relative rate, accelerometer, hull rate;
   constants such as a missing accelerometer sit in fixed frame slots);
4. ``controller.step`` -> actuator commands, copied into the frame and ``plant.write``;
5. recording: the frame (time, plant outputs, commands, actuator commands, plant diagnostics,
   controller signals) is copied into the recorder's current chunk (every ``record_every``
   periods); the feedback gyros are kept at full rate for the accuracy metric (3.26);
6. ``plant.advance(t, h)`` — an FMU's ``doStep``, or a board's wait for its next period.

Before the plant is activated the compiled kernels are loaded and the controller takes one
throw-away step (its state restored), so the first period does not wait for code to load and the
reported wall time and real-time factor are those of the loop.

The master knows nothing of the plant's kind; real-time pacing lives in the plant. It always
calls ``deactivate()`` and then ``close()`` (in a ``finally``), on normal ends, plant errors,
``KeyboardInterrupt`` and SIGTERM. The first SIGINT/SIGTERM ends the run after the current
period; a second one raises ``KeyboardInterrupt`` at once.

Every period's work is O(1): no allocation, no dictionary look-up, no per-step Python loop over
signals (a few NumPy slice copies and one gather).
"""

from __future__ import annotations

import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.errors import PlantError
from cosim.interrupts import StopSignals


@dataclass
class Event:
    """A scenario event resolved to a step index."""

    step: int
    time_s: float
    kind: str  # "plant" or "controller"
    target: str  # plant variable, or "<axis>.<option>"
    value: Any
    name: str | None = None
    axis: str | None = None
    option: str | None = None
    ramp_steps: int = 0
    fired_at_s: float | None = None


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


class Master:
    """Fixed-step master driving one plant and one multi-axis controller.

    Parameters
    ----------
    plant : cosim.plant.Plant
        Already configured with ``inputs`` / ``outputs``.
    controller : controller.MultiAxisController
        ``step(meas (naxes, 5)) -> u (naxes,)``, ``signals`` per axis, ``set_option``.
    outputs : sequence of str
        Plant outputs in configure order (recorded as ``plant.<name>``).
    inputs : sequence of str
        Plant inputs in configure order, one per axis (actuator commands).
    meas_sources : list of 5-tuples per axis
        For each controller input (``command``, ``feedback``, ``rel_rate``, ``accel``,
        ``hull_rate``): the plant output name, or a float constant; ``command`` is ignored
        (it comes from ``commands``).
    gyro_sources : list of str or float per axis
        Plant output (or constant) the stabilization accuracy is measured on.
    commands : ndarray (n_steps, naxes)
        The rate-limited command of every period (rad/s).
    rate_hz, start_time : float
        Controller rate and start time.
    events : list of Event
    recorder : cosim.recording.Recorder
        Its columns must be :meth:`column_names` filtered by ``record_columns``.
    record_every : int
        Record every n-th period.
    progress : object with ``update(t)`` / ``close()``, optional
    signal_names : per axis tuple of controller signal names
    """

    def __init__(self, plant, controller, *, axes: Sequence[str], outputs: Sequence[str],
                 inputs: Sequence[str], meas_sources: Sequence[Sequence[Any]],
                 gyro_sources: Sequence[Any], commands: np.ndarray, rate_hz: float,
                 start_time: float = 0.0, events: Sequence[Event] = (), recorder=None,
                 record_every: int = 1, record_columns: Sequence[int] | None = None,
                 progress=None, signal_names: Sequence[Sequence[str]] | None = None,
                 nonfinite_check: bool = True):
        self.plant = plant
        self.controller = controller
        self.axes = list(axes)
        self.outputs = list(outputs)
        self.inputs = list(inputs)
        self.h = 1.0 / float(rate_hz)
        self.rate_hz = float(rate_hz)
        self.t0 = float(start_time)
        self.commands = np.ascontiguousarray(commands, dtype=np.float64)
        if self.commands.ndim != 2 or self.commands.shape[1] != len(self.axes):
            raise ValueError("commands must have shape (n_steps, naxes)")
        self.n_steps = self.commands.shape[0]
        self.events = sorted(events, key=lambda e: e.step)
        self.recorder = recorder
        self.record_every = max(1, int(record_every))
        self.progress = progress
        self.nonfinite_check = nonfinite_check
        naxes = len(self.axes)
        if signal_names is None:
            signal_names = [tuple(controller.signal_names[a]) for a in self.axes]
        self.signal_names = [tuple(s) for s in signal_names]
        self.diag_names = tuple(getattr(plant, "diagnostic_names", ()) or ())

        # ---- frame layout --------------------------------------------------------------------
        names = ["time"]
        names += [f"plant.{o}" for o in self.outputs]
        self.sl_out = slice(1, 1 + len(self.outputs))
        consts: list[float] = []

        def slot(src: Any) -> int:
            if isinstance(src, str):
                try:
                    return 1 + self.outputs.index(src)
                except ValueError:
                    raise ValueError(f"{src!r} is not a configured plant output") from None
            consts.append(float(src))
            return -len(consts)  # resolved below

        raw_meas = [[None] + [slot(s) for s in list(m)[1:]] for m in meas_sources]
        raw_gyro = [slot(g) for g in gyro_sources]
        c0 = len(names)
        names += [f"const.{i}" for i in range(len(consts))]
        cmd0 = len(names)
        names += [f"{a}.command" for a in self.axes]
        self.sl_cmd = slice(cmd0, cmd0 + naxes)
        u0 = len(names)
        names += [f"plant.{i}" for i in self.inputs]
        self.sl_u = slice(u0, u0 + naxes)
        d0 = len(names)
        names += [f"plant.{d}" for d in self.diag_names]
        self.sl_diag = slice(d0, d0 + len(self.diag_names))
        self.sl_sig = []
        for a, sn in zip(self.axes, self.signal_names, strict=True):
            s0 = len(names)
            names += [f"{a}.{s}" for s in sn]
            self.sl_sig.append(slice(s0, len(names)))

        m0 = len(names)
        names += [f"meas.{a}.{c}" for a in self.axes for c in range(5)]
        self.sl_meas = slice(m0, m0 + 5 * naxes)

        def fix(i: int) -> int:
            return i if i >= 0 else c0 + (-i - 1)

        midx = np.zeros((naxes, 5), dtype=np.intp)
        for ai, m in enumerate(raw_meas):
            midx[ai, 0] = cmd0 + ai
            for j in range(1, 5):
                midx[ai, j] = fix(m[j])
        self.meas_index = midx.reshape(-1)
        self.gyro_index = np.array([fix(g) for g in raw_gyro], dtype=np.intp)
        self.column_names = names
        self.frame = np.zeros(len(names))
        for i, c in enumerate(consts):
            self.frame[c0 + i] = c
        self.consts = slice(c0, c0 + len(consts))
        if record_columns is None:
            record_columns = [i for i, n in enumerate(names)
                              if not n.startswith(("const.", "meas."))]
        self.record_columns = np.asarray(record_columns, dtype=np.intp)
        self.recorded_names = [names[i] for i in self.record_columns]
        self._stop = [False]
        self._interrupt: str | None = None
        #: use the compiled FMU glue (cosim.fastpath) when the plant offers it
        self.use_fast_path = True

    # -- events ---------------------------------------------------------------------------------

    def _fire(self, ev: Event, k: int) -> None:
        if ev.kind == "plant":
            if ev.ramp_steps > 0:
                start = self._plant_value(ev.target)
                self._ramps.append([ev.target, start, float(ev.value), k, ev.ramp_steps])
            else:
                self.plant.set_value(ev.target, float(ev.value))
                self._plant_values[ev.target] = float(ev.value)
        elif ev.option == "freeze_gains":
            self._freeze_gains(ev.axis)
        else:
            self.controller.set_option(ev.axis, ev.option, ev.value)
        ev.fired_at_s = self.t0 + k * self.h

    def _freeze_gains(self, axis: str) -> None:
        """Fix the PID gains at the values the tuner gave in the last period (6.2.1)."""
        ai = self.axes.index(axis)
        names = self.signal_names[ai]
        sig = self.controller.signals[ai]
        ctrl = self.controller
        for g in ("kp", "ki", "kd"):
            ctrl.set_option(axis, f"pid_{g}", float(sig[names.index(g)]))
        ctrl.set_option(axis, "tuner_enabled", False)

    def _plant_value(self, name: str) -> float:
        if name in self._plant_values:
            return self._plant_values[name]
        getter = getattr(self.plant, "start_value", None)
        v = getter(name) if getter else None
        return float(v) if v is not None else 0.0

    def _step_ramps(self, k: int) -> None:
        keep = []
        for r in self._ramps:
            name, v0, v1, k0, n = r
            frac = min(1.0, (k - k0 + 1) / n)
            v = v0 + (v1 - v0) * frac
            self.plant.set_value(name, v)
            self._plant_values[name] = v
            if frac < 1.0:
                keep.append(r)
        self._ramps = keep

    # -- signals ----------------------------------------------------------------------------------

    def _on_signal(self, signum, _frame) -> None:
        if self._stop[0]:
            raise KeyboardInterrupt
        self._stop[0] = True
        self._interrupt = signal.Signals(signum).name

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

    def _int_layout(self) -> np.ndarray:
        naxes = len(self.axes)
        ix = [naxes, len(self.record_columns), self.sl_cmd.start, self.sl_u.start,
              self.sl_meas.start, self.sl_out.start]
        ix += list(self.meas_index)
        ix += list(self.gyro_index)
        ix += [s.start for s in self.sl_sig]
        ix += [s.stop - s.start for s in self.sl_sig]
        ix += list(self.record_columns)
        return np.asarray(ix, dtype=np.int64)

    def run(self) -> MasterResult:
        """Run to the stop time (or until stopped / failed); always deactivate and close."""
        plant = self.plant
        n, h, t0 = self.n_steps, self.h, self.t0
        naxes = len(self.axes)
        # ts: commands (columns 0..naxes-1) and full-rate gyros (naxes..2 naxes-1)
        self.ts = ts = np.zeros((n, 2 * naxes))
        ts[:, :naxes] = self.commands
        self._ramps: list = []
        self._plant_values: dict[str, float] = {}
        self._stop[0] = False
        self._timing = {"plant_s": 0.0, "controller_s": 0.0, "recording_s": 0.0}
        self._done = 0
        self._row = self.recorder.row if self.recorder is not None else 0

        signals = StopSignals(self._on_signal).install()

        status, error = "completed", None
        fast = False
        from cosim import fastpath

        warm_up_s = activate_s = 0.0
        wall0 = time.perf_counter()
        try:
            fastpath.warm_up((getattr(plant, "fmi_version", 2),))
            self._warm_controller()
            warm_up_s = time.perf_counter() - wall0
            wall0 += warm_up_s
            plant.activate(t0)
            activate_s = time.perf_counter() - wall0
            wall0 += activate_s  # the loop's wall time starts with the first period
            if self.progress is not None and hasattr(self.progress, "restart"):
                self.progress.restart()
            fast = (self.use_fast_path and hasattr(plant, "fast_context")
                    and not getattr(plant, "realtime", False) and not self.diag_names)
            ctx = None
            if fast:
                try:
                    ctx = plant.fast_context(self.frame, self.sl_out.start, self.sl_u.start)
                except Exception:  # noqa: BLE001 - the protocol path always works
                    ctx = None
            if ctx is None:
                fast = False
                status = self._loop_generic()
            else:
                status = self._loop_fast(ctx)
        except PlantError as exc:
            status, error = "failed", exc
        except KeyboardInterrupt:
            status = "interrupted"
            self._interrupt = self._interrupt or "SIGINT"
        except BaseException as exc:
            status, error = "failed", exc
        finally:
            loop_end = time.perf_counter()
            rec = self.recorder
            if rec is not None:
                rec.row = self._row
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
                        self.progress.update(t0 + self._done * h)
                        self.progress.close()
        wall = loop_end - wall0
        close_s = time.perf_counter() - loop_end
        if status == "failed" and not isinstance(error, PlantError):
            raise error
        done = self._done
        timing = dict(self._timing)
        timing["wall_s"] = wall
        if self.recorder is not None:
            timing["recording_s"] += self.recorder.wait_s
        timing["other_s"] = max(0.0, wall - timing["plant_s"] - timing["controller_s"]
                                - timing["recording_s"])
        timing["fast_path"] = bool(fast)
        timing["warm_up_s"] = warm_up_s  # loading/compiling the kernels, not part of wall_s
        timing["activate_s"] = activate_s  # plant start-up, not part of wall_s
        timing["close_s"] = close_s  # deactivate, close, final flush
        return MasterResult(status=status, steps=done, simulated_s=done * h, wall_s=wall,
                            error=error, interrupt=self._interrupt if status == "interrupted"
                            else None, timing=timing, events=list(self.events),
                            gyro=ts[:done, naxes:], command=ts[:done, :naxes])

    def _warm_controller(self) -> None:
        """One throw-away controller step (state restored) before the plant starts: a real-time
        plant's first period must not wait for the controller's compiled code to load, and the
        loop's wall time (the real-time factor) should not include a first-use compilation."""
        ctrl = self.controller
        if not (hasattr(ctrl, "snapshot") and hasattr(ctrl, "restore")):
            return
        snap = ctrl.snapshot()
        try:
            ctrl.step(np.zeros((len(self.axes), 5)))
        finally:
            ctrl.restore(snap)

    def _flush(self, t_next: float) -> None:
        rec = self.recorder
        rec.row = self._row
        try:
            if self.nonfinite_check:
                self._check_finite(rec.buf, self._row, self._rec_out_cols)
        finally:
            rec.flush()
            self._row = 0
        if self.progress is not None:
            self.progress.update(t_next)

    def _events_at(self, k: int) -> bool:
        """Fire the events of step k; True if any plant value changed."""
        changed = False
        while self._ev_i < len(self.events) and self.events[self._ev_i].step == k:
            ev = self.events[self._ev_i]
            self._fire(ev, k)
            changed |= ev.kind == "plant"
            self._ev_i += 1
        self._next_ev = self.events[self._ev_i].step if self._ev_i < len(self.events) else -1
        return changed

    def _setup_recording(self) -> None:
        out_cols = np.arange(self.sl_out.start, self.sl_out.stop)
        self._rec_out_cols = np.nonzero(np.isin(self.record_columns, out_cols))[0]
        self._ev_i = 0
        self._next_ev = self.events[0].step if self.events else -1

    def _loop_fast(self, ctx: np.ndarray) -> str:
        """Periods with the compiled glue of :mod:`cosim.fastpath` (FMU plants)."""
        from cosim import fastpath as F

        plant, ctrl = self.plant, self.controller
        post = F.post_fmi2 if getattr(plant, "fmi_version", 2) == 2 else F.post_fmi3
        self._setup_recording()
        n, h, t0 = self.n_steps, self.h, self.t0
        frame, ts = self.frame, self.ts
        ix = self._int_layout()
        meas = self.frame[self.sl_meas].reshape(len(self.axes), 5)
        sig, own = self._signal_matrix()
        src = list(ctrl.signals)
        rec = self.recorder
        buf = rec.buf if rec is not None else np.zeros((1, len(self.record_columns)))
        chunk = rec.chunk_rows if rec is not None else 0
        every = self.record_every
        y = frame[self.sl_out]
        ctrl_step = ctrl.step
        perf = time.perf_counter
        stop = self._stop
        t_pl = t_ct = 0.0
        countdown = 0
        status = "completed"
        has_rec = rec is not None
        row = self._row
        done = self._done
        next_ev = self._next_ev
        ramping = False
        plant.read(y)
        F.gather(frame, ts, ix, 0)
        try:
            for k in range(n):
                if k == next_ev:
                    if self._events_at(k):
                        plant.read(y)
                        F.gather(frame, ts, ix, k)
                    next_ev = self._next_ev
                    ramping = bool(self._ramps)
                if ramping:
                    self._step_ramps(k)
                    plant.read(y)
                    F.gather(frame, ts, ix, k)
                    ramping = bool(self._ramps)
                t = t0 + k * h
                a = perf()
                u = ctrl_step(meas)
                b = perf()
                record = has_rec and countdown == 0
                if record and not own:
                    for i, s_ in enumerate(src):
                        sig[i, :len(s_)] = s_
                code = post(ctx, frame, ts, ix, u, buf, sig, k, row, t, h, record)
                c = perf()
                t_ct += b - a
                t_pl += c - b
                if record:
                    row += 1
                if code:
                    done = k  # period k's step failed: its sample is kept
                    plant.fast_status(code, t, 0)
                done = k + 1
                if countdown == 0:
                    countdown = every
                    if record and row == chunk:
                        self._row = row
                        row = 0  # the chunk is handed over even if the check below raises
                        self._flush(t + h)
                        buf = rec.buf
                countdown -= 1
                if stop[0]:
                    status = "interrupted"
                    break
            if has_rec and self.nonfinite_check and row:
                self._check_finite(rec.buf, row, self._rec_out_cols)
        finally:
            self._row = row
            self._done = done
            plant.warnings = getattr(plant, "warnings", 0) + int(ctx[F.CTX_WARN])
            ctx[F.CTX_WARN] = 0
            self._timing["plant_s"] += t_pl
            self._timing["controller_s"] += t_ct
        return status

    def _loop_generic(self) -> str:
        """Periods through the Plant protocol's read / write / advance (any plant)."""
        from cosim import fastpath as F

        plant, ctrl = self.plant, self.controller
        self._setup_recording()
        n, h, t0 = self.n_steps, self.h, self.t0
        naxes = len(self.axes)
        frame, ts = self.frame, self.ts
        ix = self._int_layout()
        meas = frame[self.sl_meas].reshape(naxes, 5)
        y = frame[self.sl_out]
        u_dst = frame[self.sl_u]
        diag_dst = frame[self.sl_diag]
        has_diag = len(self.diag_names) > 0
        sig, own = self._signal_matrix()
        src = list(ctrl.signals)
        rec = self.recorder
        buf = rec.buf if rec is not None else np.zeros((1, len(self.record_columns)))
        chunk = rec.chunk_rows if rec is not None else 0
        every = self.record_every
        ctrl_step = ctrl.step
        read, write, advance = plant.read, plant.write, plant.advance
        gather, record_fn = F.gather, F.store_sample
        perf = time.perf_counter
        stop = self._stop
        t_pl = t_ct = t_rc = 0.0
        countdown = 0
        status = "completed"
        try:
            for k in range(n):
                if k == self._next_ev:
                    self._events_at(k)
                if self._ramps:
                    self._step_ramps(k)
                t = t0 + k * h
                a = perf()
                read(y)
                b = perf()
                gather(frame, ts, ix, k)
                u = ctrl_step(meas)
                u_dst[:] = u
                c = perf()
                write(u_dst)
                d = perf()
                record = countdown == 0 and rec is not None
                if record:
                    if not own:
                        for i, s_ in enumerate(src):
                            sig[i, :len(s_)] = s_
                    if has_diag:
                        plant.diagnostics(diag_dst)
                record_fn(frame, ts, ix, u, buf, sig, k, self._row, t, record)
                if record:
                    self._row += 1
                e = perf()
                self._done = k  # if advance fails, period k's sample is kept
                advance(t, h)
                f = perf()
                self._done = k + 1
                t_pl += (b - a) + (d - c) + (f - e)
                t_ct += c - b
                t_rc += e - d
                if countdown == 0:
                    countdown = every
                    if record and self._row == chunk:
                        self._flush(t + h)
                        buf = rec.buf
                countdown -= 1
                if stop[0]:
                    status = "interrupted"
                    break
            if rec is not None and self.nonfinite_check and self._row:
                self._check_finite(rec.buf, self._row, self._rec_out_cols)
        finally:
            self._timing["plant_s"] += t_pl
            self._timing["controller_s"] += t_ct
            self._timing["recording_s"] += t_rc
        return status

    def _check_finite(self, buf: np.ndarray, nrows: int, cols: np.ndarray) -> None:
        block = buf[:nrows][:, cols] if len(cols) else None
        if block is None or np.isfinite(block).all():
            return
        bad_r, bad_c = np.argwhere(~np.isfinite(block))[0]
        name = self.recorded_names[cols[bad_c]]
        t = buf[bad_r, 0]
        raise PlantError(f"non-finite plant output {name!r}", float(t))
