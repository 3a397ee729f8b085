"""Freeze each axis a set time after its friction compensator starts.

``[controller] freeze_after_friction_s = T`` adds this monitor: when an axis' compensator is
first on and training (``friction_enabled`` and its ``friction_training`` signal: the summary's
``friction_start_s``), it fires, at the last check before ``T`` s later (never after), either a
``<axis>.freeze`` event (``freeze_scope = "axis"``, :data:`cosim.axis_params.FREEZE`: gains,
model, compensation and design held) or ``<axis>.friction_train = false`` (``"friction"``: the
compensation alone, with the guard's gain). A run so frozen holds what it had learned within
``T`` s of the start. The results page's convergence check replays the matrix's compensated
rows both ways (cosim.results.frozen_sweep); compensators start at different times in
different runs, so no fixed freeze time would do.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cosim.axis_params import FREEZE
from cosim.events import Event

__all__ = ["FreezeTimer"]

#: scope -> (option, value, event name)
_EVENTS = {"axis": (FREEZE, True, "freeze"), "friction": ("friction_train", False,
                                                         "freeze friction")}


class FreezeTimer:
    """Monitor that freezes every axis ``after_s`` after its compensator starts: the whole
    axis (``scope = "axis"``) or its friction compensation (``"friction"``)."""

    def __init__(self, after_s: float, scope: str = "axis", check_s: float = 0.05):
        if not after_s >= 0:
            raise ValueError(f"FreezeTimer: after_s must be >= 0, got {after_s!r}")
        if scope not in _EVENTS:
            raise ValueError(f"FreezeTimer: scope must be one of {tuple(_EVENTS)}, got "
                             f"{scope!r}")
        self.after_s, self.scope, self.check_s = float(after_s), scope, float(check_s)
        self.every = 1

    def start(self, master) -> None:
        self.every = max(1, int(round(self.check_s * master.rate_hz)))
        self._period = self.every * master.h
        self._params = master.controller.params  # the options in force (events change them)
        # per axis: the training signal's index, the last check before the start, frozen yet
        self._axes = [{"axis": a, "ai": i, "train": master.signal_names[i].index(
            "friction_training"), "start": None, "before": None, "done": False}
            for i, a in enumerate(master.axes)]

    def exchange(self, k: int, t: float, frame: np.ndarray, signals: np.ndarray) -> Sequence:
        out = []
        option, value, name = _EVENTS[self.scope]
        for ax in self._axes:
            if ax["done"]:
                continue
            if ax["start"] is None:
                if (self._params[ax["axis"]].friction_enabled
                        and signals[ax["ai"]][ax["train"]] > 0.5):
                    # it started after the previous check: count from there (never late)
                    ax["start"] = t - self._period if ax["before"] is None else ax["before"]
                else:
                    ax["before"] = t
                    continue
            if t + self._period > ax["start"] + self.after_s:  # the next check would be late
                ax["done"] = True
                out.append(Event(step=k, time_s=t, kind="controller",
                                 target=f"{ax['axis']}.{option}", value=value, name=name,
                                 axis=ax["axis"], option=option, origin="freeze"))
        return out

    def finish(self, result) -> None:
        pass
