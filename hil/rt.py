"""Real-time pacing of the bench loop: absolute deadlines, sleep-then-spin, RT scheduling.

The loop never accumulates drift: deadline ``k`` is ``t0 + k * period`` on the monotonic clock
(integer nanoseconds), not "now + period". Each wait sleeps with ``clock_nanosleep`` on the
absolute time ``deadline - spin`` (falling back to ``time.sleep``) and then busy-waits the
last ``spin`` microseconds, which on a stock kernel cuts the wake-up latency from a few hundred
to a few tens of microseconds. The kernel's timer slack is set to 1 ns for the same reason.

Optional real-time settings (:func:`enter_realtime`) are SCHED_FIFO with a priority,
``mlockall`` and CPU affinity; each one that is not permitted degrades with a warning and is
listed in the summary. Garbage collection is kept out of the loop: a full collection and
``gc.freeze()`` before the first period, automatic collection disabled during the run and
restored afterwards.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import threading
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from hil.config import RealtimeConfig

__all__ = ["sleep_until_ns", "RealtimeState", "enter_realtime", "leave_realtime", "Pacer",
           "TimingLog"]

_CLOCK_MONOTONIC = 1
_TIMER_ABSTIME = 1
_PR_SET_TIMERSLACK = 29
_MCL_CURRENT, _MCL_FUTURE = 1, 2


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def _libc():
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    except OSError:
        return None


_LIBC = _libc()


def sleep_until_ns(t_ns: int) -> None:
    """Sleep until the monotonic clock (``time.monotonic_ns``) reads ``t_ns``."""
    if _LIBC is not None and hasattr(_LIBC, "clock_nanosleep"):
        ts = _Timespec(t_ns // 1_000_000_000, t_ns % 1_000_000_000)
        # returns EINTR on signals: Python's handlers then run on return; loop until reached
        while _LIBC.clock_nanosleep(_CLOCK_MONOTONIC, _TIMER_ABSTIME, ctypes.byref(ts), None):
            if time.monotonic_ns() >= t_ns:
                return
            # give Python a chance to run pending signal handlers (Ctrl-C)
            time.sleep(0)
        return
    dt = (t_ns - time.monotonic_ns()) * 1e-9
    if dt > 0:
        time.sleep(dt)


@dataclass
class RealtimeState:
    """What :func:`enter_realtime` managed to set, to be undone by :func:`leave_realtime`."""

    applied: list[str] = field(default_factory=list)
    degraded: list[str] = field(default_factory=list)
    old_sched: tuple | None = None
    old_affinity: set | None = None
    other_threads: list[int] = field(default_factory=list)
    gc_was_enabled: bool = True
    gc_frozen: bool = False
    mlocked: bool = False


def enter_realtime(cfg: RealtimeConfig) -> RealtimeState:
    """Apply the real-time options; each failure is a warning, never an error."""
    st = RealtimeState()

    def degrade(msg: str) -> None:
        st.degraded.append(msg)
        warnings.warn(f"real-time: {msg}", RuntimeWarning, stacklevel=3)

    if _LIBC is not None and hasattr(_LIBC, "prctl"):
        if _LIBC.prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0:
            st.applied.append("timer_slack=1ns")
    if cfg.cpu_affinity:
        try:
            st.old_affinity = os.sched_getaffinity(0)
            os.sched_setaffinity(0, set(cfg.cpu_affinity))
            st.applied.append(f"cpu_affinity={sorted(cfg.cpu_affinity)}")
        except (OSError, AttributeError, ValueError) as exc:
            st.old_affinity = None
            degrade(f"CPU affinity {list(cfg.cpu_affinity)} not set ({exc})")
    if cfg.mlockall:
        ok = _LIBC is not None and _LIBC.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0
        if ok:
            st.mlocked = True
            st.applied.append("mlockall")
        else:
            err = ctypes.get_errno() if _LIBC is not None else 0
            degrade(f"mlockall not permitted ({os.strerror(err) if err else 'no libc'}); "
                    "raise RLIMIT_MEMLOCK or run with CAP_IPC_LOCK")
    if cfg.sched_fifo_priority > 0:
        try:
            st.old_sched = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(cfg.sched_fifo_priority))
            st.applied.append(f"SCHED_FIFO priority {cfg.sched_fifo_priority}")
            _raise_other_threads(st, max(1, cfg.sched_fifo_priority - 1))
        except (OSError, AttributeError) as exc:
            st.old_sched = None
            degrade(f"SCHED_FIFO priority {cfg.sched_fifo_priority} not permitted ({exc}); "
                    "running with normal scheduling (needs CAP_SYS_NICE or rtprio limit)")
    st.gc_was_enabled = gc.isenabled()
    if cfg.gc == "freeze":
        gc.collect()
        gc.freeze()
        gc.disable()
        st.gc_frozen = True
        st.applied.append("gc frozen and disabled in the loop")
    return st


def _raise_other_threads(st: RealtimeState, prio: int) -> None:
    """Give the process' other threads SCHED_FIFO ``prio`` too.

    They share the GIL with the loop: a normal-priority thread (e.g. a recording writer) that
    holds the GIL and is preempted by other load would stall the real-time thread for
    milliseconds (priority inversion).
    """
    me = threading.get_native_id()
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return
    for tid in tids:
        if tid == me:
            continue
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(prio))
            st.other_threads.append(tid)
        except OSError:
            pass
    if st.other_threads:
        st.applied.append(f"{len(st.other_threads)} other thread(s) at SCHED_FIFO {prio} "
                          "(they share the GIL)")


def leave_realtime(st: RealtimeState) -> None:
    """Undo :func:`enter_realtime` (scheduling, affinity, memory lock, gc)."""
    for tid in st.other_threads:
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass
    st.other_threads.clear()
    if st.old_sched is not None:
        try:
            os.sched_setscheduler(0, st.old_sched[0], os.sched_param(st.old_sched[1]))
        except OSError:
            pass
        st.old_sched = None
    if st.old_affinity is not None:
        try:
            os.sched_setaffinity(0, st.old_affinity)
        except OSError:
            pass
        st.old_affinity = None
    if st.mlocked and _LIBC is not None:
        _LIBC.munlockall()
        st.mlocked = False
    if st.gc_frozen:
        gc.unfreeze()
        if st.gc_was_enabled:
            gc.enable()
        st.gc_frozen = False


class Pacer:
    """Absolute-deadline pacing on the monotonic clock.

    Parameters
    ----------
    period_s : float
        Loop period.
    spin_s : float
        Busy-wait this long before each deadline (0 = sleep only).
    resync_periods : int
        When the loop falls this many periods behind, the missed deadlines are skipped (the
        grid is kept, only whole periods are dropped) instead of being run back to back.
    """

    def __init__(self, period_s: float, spin_s: float = 250e-6, resync_periods: int = 3):
        self.period_ns = int(round(period_s * 1e9))
        self.spin_ns = int(round(spin_s * 1e9))
        self.resync_periods = resync_periods
        self.t0_ns = 0
        self.k = 0
        self.skipped = 0

    def start(self, now_ns: int | None = None) -> None:
        """Anchor deadline 0 at ``now`` (the first wait returns one period later)."""
        self.t0_ns = time.monotonic_ns() if now_ns is None else now_ns
        self.k = 0
        self.skipped = 0

    @property
    def next_deadline_ns(self) -> int:
        return self.t0_ns + (self.k + 1) * self.period_ns

    def wait(self) -> tuple[int, int, bool]:
        """Wait for the next deadline.

        Returns
        -------
        deadline_ns, wake_ns, overrun
            ``overrun`` is True when the deadline had already passed on entry (the period's
            work took longer than the period).
        """
        self.k += 1
        deadline = self.t0_ns + self.k * self.period_ns
        now = time.monotonic_ns()
        if now >= deadline:
            behind = (now - deadline) // self.period_ns
            if behind >= self.resync_periods:
                self.k += int(behind)
                self.skipped += int(behind)
                deadline = self.t0_ns + self.k * self.period_ns
            return deadline, now, True
        if deadline - now > self.spin_ns:
            sleep_until_ns(deadline - self.spin_ns)
        while (now := time.monotonic_ns()) < deadline:
            pass
        return deadline, now, False


class TimingLog:
    """Per-cycle timing in growing chunks (no allocation per cycle).

    Columns: wake time (ns since start), wake-up latency (us), period (us), compute time (us),
    I/O time (us), overrun flag.
    """

    COLUMNS = ("wake_s", "latency_us", "period_us", "compute_us", "io_us", "overrun")
    CHUNK = 65536

    def __init__(self):
        self._chunks: list[np.ndarray] = []
        self._cur = np.empty((self.CHUNK, len(self.COLUMNS)))
        self._n = 0

    def append(self, wake_s, latency_us, period_us, compute_us, io_us, overrun) -> None:
        if self._n == self.CHUNK:
            self._chunks.append(self._cur)
            self._cur = np.empty((self.CHUNK, len(self.COLUMNS)))
            self._n = 0
        row = self._cur[self._n]
        row[0] = wake_s
        row[1] = latency_us
        row[2] = period_us
        row[3] = compute_us
        row[4] = io_us
        row[5] = overrun
        self._n += 1

    def __len__(self) -> int:
        return len(self._chunks) * self.CHUNK + self._n

    def tail(self, start: int, limit: int) -> np.ndarray:
        """Rows ``start`` .. the newest, at most the last ``limit`` of them (a copy; cheap: at
        most one chunk boundary is crossed for ``limit`` <= ``CHUNK``)."""
        total = len(self)
        start = max(start, total - limit, 0)
        base = total - self._n
        parts = []
        if start < base:  # the end of the previous chunk
            parts.append(self._chunks[-1][self.CHUNK - (base - start):])
            start = base
        parts.append(self._cur[start - base:self._n])
        return np.concatenate(parts, axis=0) if len(parts) > 1 else parts[0].copy()

    def array(self) -> np.ndarray:
        return np.concatenate([*self._chunks, self._cur[: self._n]], axis=0)
