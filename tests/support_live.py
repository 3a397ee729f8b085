"""Helpers of the live-page and bench tests: poll until a condition holds, run a scenario
behind a page that holds its start."""

from __future__ import annotations

import io
import threading
import time
from contextlib import contextmanager

from cosim import scenario
from cosim.live.monitor import LiveMonitor


def wait_for(pred, what: str = "condition", timeout: float = 30.0, poll: float = 0.05):
    """The first true value of ``pred()``, polled every ``poll`` seconds; an AssertionError
    naming ``what`` if none comes within ``timeout`` seconds."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        v = pred()
        if v:
            return v
        time.sleep(poll)
    raise AssertionError(f"timed out waiting for {what}")


@contextmanager
def held_run(sc, run_dir):
    """Run scenario ``sc`` into ``run_dir`` in a thread, behind a live page that holds the start
    until the page says start; yields ``(monitor, thread, out)``, ``out["o"]`` being the run's
    outcome once the thread has ended. The page is closed on leaving."""
    mon = LiveMonitor(sc, wait_start=True, stream=io.StringIO())
    out: dict = {}
    th = threading.Thread(target=lambda: out.setdefault(
        "o", scenario.run(sc, run_dir, progress=False, monitor=mon)), daemon=True)
    th.start()
    try:
        yield mon, th, out
    finally:
        mon.close(0)
