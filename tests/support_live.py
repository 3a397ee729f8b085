"""Helpers of the live-page and bench tests: poll until a condition holds."""

from __future__ import annotations

import time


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
