"""The server's memory of a run: the frames it has seen, and the bench's period statistics."""

from __future__ import annotations

import collections
import time

import numpy as np

__all__ = ["History", "PeriodStats", "RateMeter"]


class History:
    """Rows of named columns, oldest dropped past ``max_rows``; rows are numbered from the
    start of the run so that a client's cursor survives the dropping."""

    def __init__(self, names: list[str], max_rows: int = 300_000):
        self.names = list(names)
        self.index = {n: i for i, n in enumerate(self.names)}
        self.max_rows = int(max_rows)
        self.data = np.zeros((min(4096, self.max_rows), len(self.names)))
        self.n = 0  # rows held
        self.first = 0  # number of the first held row

    @property
    def total(self) -> int:
        """Rows appended since the start."""
        return self.first + self.n

    def append(self, block: np.ndarray) -> None:
        m = block.shape[0]
        if m == 0:
            return
        if m > self.max_rows:
            self.first += self.n + m - self.max_rows
            self.n = 0
            block = block[-self.max_rows:]
            m = self.max_rows
        need = self.n + m
        cap = self.data.shape[0]
        if need > cap and cap < self.max_rows:
            grown = np.zeros((min(self.max_rows, max(2 * cap, need)), len(self.names)))
            grown[:self.n] = self.data[:self.n]
            self.data = grown
        if need > self.data.shape[0]:  # full: drop the oldest half
            drop = max(self.n // 2, need - self.data.shape[0])
            self.data[:self.n - drop] = self.data[drop:self.n]
            self.n -= drop
            self.first += drop
        self.data[self.n:self.n + m] = block
        self.n += m

    def last(self) -> np.ndarray | None:
        return self.data[self.n - 1] if self.n else None

    def since(self, cursor: int, t_from: float | None, max_rows: int) -> tuple[np.ndarray, int]:
        """Rows after ``cursor`` (and not older than ``t_from``), thinned to ``max_rows``."""
        i0 = max(cursor - self.first, 0)
        rows = self.data[i0:self.n]
        if t_from is not None and rows.shape[0]:
            rows = rows[np.searchsorted(rows[:, 0], t_from):]
        if rows.shape[0] > max_rows:
            step = -(-rows.shape[0] // max_rows)
            rows = rows[::-1][::step][::-1]  # keep the newest row
        return rows, self.total


class PeriodStats:
    """Period jitter and overruns of a bench, per period: whole run and the last seconds."""

    BIN_US = 1.0
    NBINS = 50_000

    def __init__(self, period_us: float, recent_s: float = 10.0):
        self.period_us = float(period_us)
        self.hist = np.zeros(self.NBINS, dtype=np.int64)
        self.count = 0
        self.overruns = 0
        self.max_us = 0.0
        self.recent: collections.deque = collections.deque(
            maxlen=max(1, int(recent_s * 1e6 / self.period_us)))

    def add(self, periods_us: np.ndarray, overrun: np.ndarray) -> None:
        if periods_us.size == 0:
            return
        jit = np.abs(periods_us - self.period_us)
        b = np.minimum((jit / self.BIN_US).astype(np.int64), self.NBINS - 1)
        np.add.at(self.hist, b, 1)
        self.count += jit.size
        self.overruns += int(np.count_nonzero(overrun > 0.5))
        self.max_us = max(self.max_us, float(jit.max()))
        self.recent.extend(jit.tolist())

    def _pct(self, q: float) -> float | None:
        if self.count == 0:
            return None
        c = np.cumsum(self.hist)
        return float(np.searchsorted(c, q * self.count) + 0.5) * self.BIN_US

    def as_dict(self) -> dict:
        rec = np.fromiter(self.recent, dtype=float) if self.recent else None
        return {"periods": self.count, "overruns": self.overruns,
                "jitter_p50_us": self._pct(0.50), "jitter_p99_us": self._pct(0.99),
                "jitter_max_us": self.max_us if self.count else None,
                "recent_p99_us": float(np.percentile(rec, 99)) if rec is not None else None,
                "recent_max_us": float(rec.max()) if rec is not None else None}


class RateMeter:
    """Simulated seconds per wall second over the last few wall seconds."""

    def __init__(self, span_s: float = 2.0):
        self.span_s = span_s
        self.points: collections.deque = collections.deque()

    def add(self, wall: float, t: float) -> None:
        self.points.append((wall, t))
        while len(self.points) > 2 and wall - self.points[0][0] > self.span_s:
            self.points.popleft()

    def value(self, now: float | None = None) -> float | None:
        if len(self.points) < 2:
            return None
        (w0, t0), (w1, t1) = self.points[0], self.points[-1]
        now = time.perf_counter() if now is None else now
        if now - w1 > self.span_s:  # no frame for a while: the loop is not advancing
            return 0.0
        return (t1 - t0) / (w1 - w0) if w1 > w0 else None
