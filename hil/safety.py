"""Safety functions of the bench: output clamp and slew limit, FAULT CHECK, sensor sanity, latch.

Thesis 5.2: the bench's Simulink model has a FAULT CHECK block that "captures the case in
which the actuation signal is above a threshold for a time period", protecting the cables
from twisting when the traverse keeps turning one way. :class:`FaultCheck` is that block.
The other functions are what any bench adds: a clamp and slew limit on every output
(:class:`OutputLimiter`) and sanity checks on every sensor (:class:`SensorSanity`: NaN,
out of range, stuck value). Every trip puts the outputs to their safe values and raises
:class:`cosim.errors.PlantFault`; the trip is latched on disk (:class:`FaultLatch`) so a
restart needs an explicit reset (``python -m hil reset``), never silently.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

from cosim.errors import PlantFault

__all__ = [
    "SAFE_STATE", "OutputLimiter", "FaultCheck", "SensorSanity", "FaultLatch", "state_dir",
]

#: what every trip message ends with: the outputs are safe before the fault is raised
SAFE_STATE = "outputs set to their safe values"

class OutputLimiter:
    """Clamp each output to ``[lo, hi]`` and limit its rate of change (units per second).

    Parameters
    ----------
    lo, hi : array_like
        Per-channel limits in engineering units.
    slew_per_s : array_like
        Per-channel maximum rate of change (``inf`` = none).
    dt : float
        Control period in seconds.
    safe : array_like
        Safe values; the limiter starts from them.
    """

    def __init__(self, lo, hi, slew_per_s, dt: float, safe):
        self.lo = np.asarray(lo, dtype=float)
        self.hi = np.asarray(hi, dtype=float)
        self.step_max = np.asarray(slew_per_s, dtype=float) * dt
        self.safe = np.asarray(safe, dtype=float)
        self.last = self.safe.copy()
        self.clamped = np.zeros(self.lo.size, dtype=np.int64)
        self.slewed = np.zeros(self.lo.size, dtype=np.int64)

    def reset(self) -> None:
        self.last[:] = self.safe

    def apply(self, values: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the limited ``values`` into ``out`` (NaN commands become the safe value)."""
        np.copyto(out, values)
        bad = ~np.isfinite(out)
        if bad.any():
            out[bad] = self.safe[bad]
        c = (out < self.lo) | (out > self.hi)
        if c.any():
            self.clamped += c
            np.clip(out, self.lo, self.hi, out=out)
        d = out - self.last
        s = np.abs(d) > self.step_max
        if s.any():
            self.slewed += s
            out[s] = self.last[s] + np.sign(d[s]) * self.step_max[s]
        self.last[:] = out
        return out


class FaultCheck:
    """The thesis' FAULT CHECK: ``|u| > threshold`` for longer than ``time_s`` -> fault.

    Parameters
    ----------
    names : sequence of str
        Output channel names (for the message).
    threshold : float
        Actuation level (engineering units, e.g. normalized torque command).
    time_s : float
        How long the level may be exceeded without interruption.
    dt : float
        Control period.
    """

    def __init__(self, names, threshold: float, time_s: float, dt: float):
        self.names = tuple(names)
        self.threshold = float(threshold)
        self.limit = max(1, int(math.ceil(time_s / dt - 1e-9)))
        self.time_s = time_s
        self.count = np.zeros(len(self.names), dtype=np.int64)

    def reset(self) -> None:
        self.count[:] = 0

    def message(self, i: int, u: float) -> str:
        """The trip message of output ``i`` at the command ``u``."""
        return (f"FAULT CHECK: output {self.names[i]!r} |u| = {abs(u):.3g} above "
                f"{self.threshold:g} for {self.time_s:g} s; {SAFE_STATE}")

    def check(self, u: np.ndarray, t: float) -> None:
        """Count the periods above the threshold; raise PlantFault when one exceeds the time."""
        above = np.abs(u) > self.threshold
        self.count[above] += 1
        self.count[~above] = 0
        if (self.count >= self.limit).any():
            i = int(np.argmax(self.count))
            raise PlantFault(self.message(i, u[i]), t)


class SensorSanity:
    """Per-input sanity: non-finite value, outside the plausible range, or stuck.

    ``stuck``: a real converter always shows a little noise, so an input whose raw value does
    not change by a single bit for ``stuck_time_s`` is a broken wire or a dead sensor.

    Parameters
    ----------
    names : sequence of str
        Input channel names.
    lo, hi : array_like
        Plausible engineering range per input (``-inf``/``inf`` = none).
    stuck_time_s : array_like
        Per input, 0 disables the stuck test.
    dt : float
        Control period.
    """

    #: the failures, numbered as the compiled read kernel returns them (hil.board_kernels)
    NOT_FINITE, OUT_OF_RANGE, STUCK = 1, 2, 3

    def __init__(self, names, lo, hi, stuck_time_s, dt: float):
        self.names = tuple(names)
        self.lo = np.asarray(lo, dtype=float)
        self.hi = np.asarray(hi, dtype=float)
        st = np.asarray(stuck_time_s, dtype=float)
        self.stuck_limit = np.where(st > 0, np.ceil(st / dt - 1e-9), np.inf)
        self.same = np.zeros(len(self.names), dtype=np.int64)
        self.last = np.full(len(self.names), np.nan)

    def reset(self) -> None:
        self.same[:] = 0
        self.last[:] = np.nan

    def message(self, code: int, i: int, value: float, raw: float) -> str:
        """What failed on input ``i`` (``code``: NOT_FINITE, OUT_OF_RANGE or STUCK).

        ``value`` is the engineering value, ``raw`` the converter value in volts.
        """
        name = self.names[i]
        if code == self.NOT_FINITE:
            return f"sensor sanity: input {name!r} is {float(value)!r}"
        if code == self.OUT_OF_RANGE:
            return (f"sensor sanity: input {name!r} = {value:.6g} outside its range "
                    f"[{self.lo[i]:g}, {self.hi[i]:g}]")
        return (f"sensor sanity: input {name!r} stuck at {raw:.6g} V for "
                f"{int(self.same[i])} periods")

    def check(self, raw: np.ndarray, values: np.ndarray, t: float) -> None:
        """``raw`` are the converter values (volts), ``values`` the engineering values."""
        if not np.isfinite(values).all():
            i = int(np.argmin(np.isfinite(values)))
            raise PlantFault(self.message(self.NOT_FINITE, i, values[i], raw[i]), t)
        out = (values < self.lo) | (values > self.hi)
        if out.any():
            i = int(np.argmax(out))
            raise PlantFault(self.message(self.OUT_OF_RANGE, i, values[i], raw[i]), t)
        same = raw == self.last
        self.same[same] += 1
        self.same[~same] = 0
        self.last[:] = raw
        stuck = self.same >= self.stuck_limit
        if stuck.any():
            i = int(np.argmax(stuck))
            raise PlantFault(self.message(self.STUCK, i, values[i], raw[i]), t)


def state_dir() -> Path:
    """Where fault latches live: ``$TURRET_COSIM_STATE`` or the XDG state directory."""
    env = os.environ.get("TURRET_COSIM_STATE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_STATE_HOME") or os.path.join(
        os.path.expanduser("~"), ".local", "state"
    )
    return Path(base) / "turret-cosim" / "hil"


class FaultLatch:
    """A fault recorded on disk per board; cleared only by an explicit reset."""

    def __init__(self, board_id: str, directory: Path | None = None):
        self.board_id = board_id
        self.file = (directory or state_dir()) / f"{board_id}.fault.json"

    def get(self) -> dict | None:
        try:
            return json.loads(self.file.read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return {"message": f"unreadable fault latch {self.file.name}"}

    def set(self, message: str, time_s: float | None) -> None:
        try:
            self.file.parent.mkdir(parents=True, exist_ok=True)
            self.file.write_text(json.dumps({
                "board": self.board_id, "message": message, "time_s": time_s,
                "wall_time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            }))
        except OSError:  # the safe state is already applied; the latch is best effort
            pass

    def clear(self) -> bool:
        try:
            self.file.unlink()
            return True
        except FileNotFoundError:
            return False

    def check(self) -> None:
        """Raise PlantFault if the board is latched."""
        info = self.get()
        if info is not None:
            raise PlantFault(
                f"board {self.board_id!r} is latched after a fault ({info.get('message')}); "
                f"check the bench, then reset explicitly: python -m hil reset {self.board_id}"
            )
