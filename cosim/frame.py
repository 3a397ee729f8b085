"""The master's frame: which plant signal feeds which controller input, and where it lives.

A run keeps one float64 vector, the *frame*, per period::

    [time | plant outputs | constants | commands | actuator inputs | diagnostics |
     controller signals | measurement matrix (naxes x 5)]

:class:`Wiring` says which plant variable (or constant) feeds each controller input of each axis,
with the mapping's gain and offset; :class:`FrameLayout` turns it into the frame's columns and
the index and scale tables the compiled kernels of :mod:`cosim.fastpath` read.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.scenario_spec import MappedSignal

__all__ = ["N_INPUTS", "Wiring", "FrameLayout"]

#: controller measurement inputs per axis (``controller.INPUT_NAMES``: command, feedback,
#: relative rate, accelerometer, hull rate)
N_INPUTS = 5


def _tap(src: Any, role: str) -> MappedSignal:
    if isinstance(src, MappedSignal):
        return src
    if isinstance(src, str):
        return MappedSignal(role, role, name=src)
    return MappedSignal(role, role, constant=float(src))


@dataclass(frozen=True)
class Wiring:
    """Which plant signal feeds which controller input, per axis.

    ``outputs`` are the plant outputs in configure order (all recorded as ``plant.<name>``),
    ``inputs`` the actuator inputs (one per axis). ``measured[a]`` are the feedback, relative
    rate, accelerometer and hull-rate taps of axis ``a`` and ``gyro[a]`` the signal the accuracy
    is measured on; ``actuator[a]`` scales the command written to ``inputs[a]``.
    """

    axes: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    measured: tuple[tuple[MappedSignal, ...], ...]
    gyro: tuple[MappedSignal, ...]
    actuator: tuple[MappedSignal, ...]

    @classmethod
    def of(cls, axes: Sequence[str], inputs: Sequence[Any], outputs: Sequence[str],
           measured: Sequence[Sequence[Any]], gyro: Sequence[Any]) -> Wiring:
        """From names (plant variables), numbers (constants) or :class:`MappedSignal` s."""
        roles = ("feedback", "rel_rate", "accel", "hull_rate")
        acts = tuple(_tap(i, "u") for i in inputs)
        return cls(axes=tuple(axes), inputs=tuple(a.name for a in acts), outputs=tuple(outputs),
                   measured=tuple(tuple(_tap(s, r) for s, r in zip(m, roles, strict=True))
                                  for m in measured),
                   gyro=tuple(_tap(g, "gyro") for g in gyro), actuator=acts)


class FrameLayout:
    """Columns of the frame and the kernels' tables for one wiring.

    Parameters
    ----------
    wiring : Wiring
    signal_names : per axis, the controller's signal names
    diag_names : the plant's diagnostic signals
    """

    def __init__(self, wiring: Wiring, signal_names: Sequence[Sequence[str]],
                 diag_names: Sequence[str]):
        w = wiring
        axes, outputs, inputs = list(w.axes), list(w.outputs), list(w.inputs)
        naxes = len(axes)
        names = ["time", *(f"plant.{o}" for o in outputs)]
        self.sl_out = slice(1, 1 + len(outputs))
        consts: list[float] = []

        def slot(tap: MappedSignal) -> int:
            if tap.name is not None:
                try:
                    return 1 + outputs.index(tap.name)
                except ValueError:
                    raise ValueError(f"{tap.name!r} is not a configured plant output") from None
            consts.append(float(tap.constant or 0.0))
            return -len(consts)  # resolved below

        raw_meas = [[slot(t) for t in m] for m in w.measured]
        raw_gyro = [slot(g) for g in w.gyro]
        c0 = len(names)
        names += [f"const.{i}" for i in range(len(consts))]
        cmd0 = len(names)
        names += [f"{a}.command" for a in axes]
        self.sl_cmd = slice(cmd0, cmd0 + naxes)
        u0 = len(names)
        names += [f"plant.{i}" for i in inputs]
        self.sl_u = slice(u0, u0 + naxes)
        d0 = len(names)
        names += [f"plant.{d}" for d in diag_names]
        self.sl_diag = slice(d0, d0 + len(diag_names))
        self.sl_sig = []
        for a, sn in zip(axes, signal_names, strict=True):
            s0 = len(names)
            names += [f"{a}.{s}" for s in sn]
            self.sl_sig.append(slice(s0, len(names)))
        m0 = len(names)
        names += [f"meas.{a}.{c}" for a in axes for c in range(N_INPUTS)]
        self.sl_meas = slice(m0, m0 + N_INPUTS * naxes)

        def fix(i: int) -> int:
            return i if i >= 0 else c0 + (-i - 1)

        midx = np.zeros((naxes, N_INPUTS), dtype=np.intp)
        for ai, m in enumerate(raw_meas):
            midx[ai, 0] = cmd0 + ai
            for j in range(1, N_INPUTS):
                midx[ai, j] = fix(m[j - 1])
        self.meas_index = midx.reshape(-1)
        self.gyro_index = np.array([fix(g) for g in raw_gyro], dtype=np.intp)
        self.names = names
        self.consts = slice(c0, c0 + len(consts))
        self.const_values = np.asarray(consts, dtype=np.float64)
        # gains and offsets: measurements (naxes*5, the command unscaled), gyros, actuators
        taps = [[None, *m] for m in w.measured]
        gains = [1.0 if t is None else t.gain for m in taps for t in m]
        offs = [0.0 if t is None else t.offset for m in taps for t in m]
        gains += [g.gain for g in w.gyro] + [a.gain for a in w.actuator]
        offs += [g.offset for g in w.gyro] + [a.offset for a in w.actuator]
        self.fs = np.asarray(gains + offs, dtype=np.float64)


    def new_frame(self) -> np.ndarray:
        """A zero frame with the constants in their slots."""
        frame = np.zeros(len(self.names))
        frame[self.consts] = self.const_values
        return frame

    def int_layout(self, record_columns: Sequence[int]) -> np.ndarray:
        """The integer table ``ix`` of :mod:`cosim.fastpath` for these recorded columns."""
        naxes = len(self.sl_sig)
        ix = [naxes, len(record_columns), self.sl_cmd.start, self.sl_u.start,
              self.sl_meas.start, self.sl_out.start]
        ix += list(self.meas_index)
        ix += list(self.gyro_index)
        ix += [s.start for s in self.sl_sig]
        ix += [s.stop - s.start for s in self.sl_sig]
        ix += list(record_columns)
        return np.asarray(ix, dtype=np.int64)
