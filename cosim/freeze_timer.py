"""Freeze each axis a set time after its friction compensator starts.

``[controller] freeze_after_friction_s = T`` adds this monitor. It looks at every period for an
axis' compensator to be first on and training (``friction_enabled`` and its
``friction_training`` signal: the summary's ``friction_start_s``). At the last check (every
0.05 s) before ``T`` s later, never after, it fires a ``<axis>.freeze`` event
(``freeze_scope = "axis"``, :data:`cosim.axis_params.FREEZE`: gains, model, compensation and
design held) or ``<axis>.freeze_friction`` (``"friction"``: the compensation alone, its curve
or network and the guard's gain). A run so frozen holds what it had learned within ``T`` s of
the start. The results page's convergence check replays the matrix's compensated rows both
ways (cosim.results.frozen_sweep); compensators start at different times in different runs,
so no fixed freeze time would do.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cosim.axis_params import FREEZE, FREEZE_FRICTION
from cosim.events import Event

__all__ = ["FreezeTimer"]

#: scope -> (pseudo-option, event name); the event's value is True
_EVENTS = {"axis": (FREEZE, "freeze"), "friction": (FREEZE_FRICTION, "freeze friction")}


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
        self._check = max(1, int(round(self.check_s * master.rate_hz)))
        self._period = self._check * master.h
        self._h = master.h
        self._params = master.controller.params  # the options in force (events change them)
        # per axis: the training signal's index, its start, frozen yet, the last look and
        # whether the compensator was on then
        self._axes = [{"axis": a, "ai": i, "train": master.signal_names[i].index(
            "friction_training"), "start": None, "done": False, "look": None, "on": False}
            for i, a in enumerate(master.axes)]
        self.every = self._check

    def exchange(self, k: int, t: float, frame: np.ndarray, signals: np.ndarray) -> Sequence:
        out = []
        option, name = _EVENTS[self.scope]
        waiting = False  # an axis whose compensator is on but has not trained yet
        for ax in self._axes:
            if ax["done"]:
                continue
            if ax["start"] is None:
                was_on, look = ax["on"], ax["look"]
                ax["on"], ax["look"] = self._params[ax["axis"]].friction_enabled, t
                if not ax["on"]:
                    continue
                if signals[ax["ai"]][ax["train"]] > 0.5:  # it trained in the last period
                    # switched on since the last look (a hand-over's event): from that look
                    ax["start"] = t - self._h if was_on or look is None else look
                else:
                    # the network trains only below its activation speed: look at every
                    # period until it first does, not only at the checks
                    waiting = True
                    continue
            if t + self._period > ax["start"] + self.after_s:  # the next check would be late
                ax["done"] = True
                out.append(Event(step=k, time_s=t, kind="controller",
                                 target=f"{ax['axis']}.{option}", value=True, name=name,
                                 axis=ax["axis"], option=option, origin="freeze"))
        self.every = 1 if waiting else self._check
        return out

    def finish(self, result) -> None:
        pass
