"""SIGINT and SIGTERM handlers that are installed for a while and then put back.

The master ends a run after the current period on the first signal (a second one interrupts at
once); a board plant writes its safe outputs inside the handler first and then hands over to
the handler it replaced (the master's). Both use :class:`StopSignals`, so the handlers are
always restored, also on errors, and only the main thread touches them.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable

__all__ = ["StopSignals"]

Handler = Callable[[int, object], None]


class StopSignals:
    """Install ``handler`` for SIGINT and SIGTERM; :meth:`restore` puts the previous ones back.

    Usable as a context manager. Outside the main thread nothing is installed (Python only
    delivers signals to the main thread).
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, handler: Handler):
        self.handler = handler
        self.previous: dict[int, object] = {}

    def install(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                try:
                    self.previous[s] = signal.signal(s, self.handler)
                except (ValueError, OSError):
                    pass
        return self

    def restore(self) -> None:
        for s, old in self.previous.items():
            try:
                signal.signal(s, old)
            except (ValueError, OSError, TypeError):
                pass
        self.previous.clear()

    def chain(self, signum: int, frame) -> bool:
        """Call the handler this one replaced, if it is a Python handler; True if called."""
        old = self.previous.get(signum)
        if callable(old) and old is not signal.default_int_handler:
            old(signum, frame)
            return True
        return False

    def __enter__(self) -> StopSignals:
        return self.install()

    def __exit__(self, *exc) -> None:
        self.restore()
