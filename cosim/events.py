"""Scenario events, resolved to periods, and what applies them at a period boundary.

Plant events set an input or tunable parameter (at once, or along a ramp over ``ramp_steps``
periods); controller events change an option of one axis (``freeze_gains`` fixes the PID at
the tuner's current gains, thesis 6.2.1; ``freeze_friction`` the compensation; ``freeze``
everything the axis learns); command events move an axis' rate command to a new value through
its rate limiter from that period on. The live page's changes are events too
(``origin = "live"``), so a run replays from its resolved config and its events.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.axis_params import FREEZE, FREEZE_FRICTION, FREEZE_GAINS, FRICTION_RESTART
from cosim.command import rate_limited

__all__ = ["Event", "EventApplier"]


@dataclass
class Event:
    """A scenario event resolved to a step index."""

    step: int
    time_s: float
    kind: str  # "plant", "controller" or "command"
    target: str  # plant variable, "<axis>.<option>", or "<axis>" (command)
    value: Any
    name: str | None = None
    axis: str | None = None
    option: str | None = None
    ramp_steps: int = 0
    fired_at_s: float | None = None
    origin: str = "config"  # "config", or "live" for a change made during the run


class EventApplier:
    """Applies events to a plant and a controller during a run.

    ``ts`` is the master's full-rate table (commands in its first ``naxes`` columns), which
    command events rewrite from their period on.
    """

    def __init__(self, plant, controller, axes, signal_names, ts: np.ndarray, h: float,
                 t0: float, rate_limits):
        self.plant, self.controller = plant, controller
        self.axes, self.signal_names = list(axes), list(signal_names)
        self.ts, self.h, self.t0 = ts, h, t0
        self.rate_limits = list(rate_limits)
        self.ramps: list = []  # [name, start value, end value, first period, periods]
        self.values: dict[str, float] = {}  # plant values set so far (ramps start from them)
        self.frozen: set[str] = set()  # axes frozen whole: the loop designer leaves them alone

    def fire(self, ev: Event, k: int) -> None:
        """Apply ``ev`` at the boundary before period ``k``."""
        if ev.kind == "plant":
            if ev.ramp_steps > 0:
                start = self._value_of(ev.target)
                self.ramps.append([ev.target, start, float(ev.value), k, ev.ramp_steps])
            else:
                self.plant.set_value(ev.target, ev.value)
                if isinstance(ev.value, int | float):
                    self.values[ev.target] = float(ev.value)
        elif ev.kind == "command":
            self.set_command(self.axes.index(ev.axis), k, float(ev.value) * np.pi / 180.0)
        elif ev.option == FREEZE_GAINS:
            self.freeze_gains(ev.axis)
        elif ev.option == FREEZE_FRICTION:
            self.freeze_friction(ev.axis)
        elif ev.option == FREEZE:
            self.freeze(ev.axis)
        elif ev.option == FRICTION_RESTART:
            self.controller.restart_friction_curve(ev.axis)
        else:
            self.controller.set_option(ev.axis, ev.option, ev.value)
        ev.fired_at_s = self.t0 + k * self.h

    def set_command(self, ai: int, k: int, target: float) -> None:
        """From period ``k`` on, the command of axis ``ai`` goes to ``target`` (rad/s) through
        the axis' rate limiter, and stays there."""
        start = self.ts[k - 1, ai] if k > 0 else self.ts[0, ai]
        n = self.ts.shape[0] - k
        self.ts[k:, ai] = rate_limited(np.full(n, target), self.h, self.rate_limits[ai], start)

    def freeze_gains(self, axis: str) -> None:
        """Fix the PID gains at the values the tuner gave in the last period (6.2.1)."""
        ai = self.axes.index(axis)
        names = self.signal_names[ai]
        sig = self.controller.signals[ai]
        ctrl = self.controller
        for g in ("kp", "ki", "kd"):
            ctrl.set_option(axis, f"pid_{g}", float(sig[names.index(g)]))
        ctrl.set_option(axis, "tuner_enabled", False)

    def freeze_friction(self, axis: str) -> None:
        """Fix the friction compensation: its curve or network, and the guard's gain."""
        self.controller.set_option(axis, "friction_train", False)
        self.controller.set_option(axis, "friction_guard_hold", True)

    def freeze(self, axis: str) -> None:
        """Fix everything ``axis`` learns: the gains, the identified model, the friction
        compensation; the loop designer hands nothing over after."""
        self.freeze_gains(axis)
        self.controller.set_option(axis, "ident_train", False)
        self.freeze_friction(axis)
        self.frozen.add(axis)

    def _value_of(self, name: str) -> float:
        if name in self.values:
            return self.values[name]
        v = self.plant.start_value(name)
        return float(v) if v is not None else 0.0

    def step_ramps(self, k: int) -> None:
        keep = []
        for r in self.ramps:
            name, v0, v1, k0, n = r
            frac = min(1.0, (k - k0 + 1) / n)
            v = v0 + (v1 - v0) * frac
            self.plant.set_value(name, v)
            self.values[name] = v
            if frac < 1.0:
                keep.append(r)
        self.ramps = keep
