"""Progress display on stderr: simulated time, real-time factor, ETA.

On a terminal one line is redrawn in place (at most five times a second); otherwise a plain line
is printed about every ten percent (or every 30 s of wall time), so logs stay readable.
"""

from __future__ import annotations

import sys
import time

__all__ = ["Progress"]


def _fmt_s(s: float) -> str:
    if s != s or s == float("inf"):
        return "--"
    s = int(round(s))
    if s >= 3600:
        return f"{s // 3600}h{s % 3600 // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


class Progress:
    """Progress of a run from ``start`` to ``stop`` simulated seconds."""

    def __init__(self, start: float, stop: float, stream=None, enabled: bool = True,
                 label: str = ""):
        self.start, self.stop = float(start), float(stop)
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.label = label
        self.wall0 = time.perf_counter()
        self._last_draw = 0.0
        self._last_frac = -1.0
        self._drawn = False

    def restart(self) -> None:
        """Start the clock now (after the plant's start-up)."""
        self.wall0 = time.perf_counter()

    def line(self, t: float) -> str:
        wall = time.perf_counter() - self.wall0
        span = max(self.stop - self.start, 1e-12)
        done = max(0.0, t - self.start)
        frac = min(1.0, done / span)
        rtf = done / wall if wall > 0 else float("inf")
        eta = (span - done) / rtf if rtf > 0 and rtf != float("inf") else float("nan")
        width = 24
        filled = int(round(frac * width))
        bar = "#" * filled + "-" * (width - filled)
        lab = f"{self.label} " if self.label else ""
        return (f"{lab}[{bar}] {t:8.2f}/{self.stop:.2f} s  {frac * 100:5.1f} %  "
                f"RTF {rtf:7.1f}  ETA {_fmt_s(eta)}")

    def update(self, t: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        span = max(self.stop - self.start, 1e-12)
        frac = (t - self.start) / span
        if self.tty:
            if now - self._last_draw < 0.2 and frac < 1.0:
                return
            self.stream.write("\r" + self.line(t) + "\x1b[K")
            self.stream.flush()
            self._drawn = True
        else:
            if frac - self._last_frac < 0.1 and now - self._last_draw < 30 and frac < 1.0:
                return
            if frac >= 1.0 and self._last_frac >= 1.0:
                return
            self.stream.write(self.line(t) + "\n")
            self.stream.flush()
            self._last_frac = frac
        self._last_draw = now

    def close(self) -> None:
        if self.enabled and self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
