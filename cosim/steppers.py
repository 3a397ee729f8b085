"""What one period does with the plant, for the master's loop skeleton.

:class:`ProtocolStepper` goes through the :class:`cosim.plant.Plant` protocol (read, write,
advance: any plant, boards included); :class:`FastStepper` makes one compiled call of
:mod:`cosim.fastpath` per period (set inputs, doStep, get outputs, record, gather) for a
:class:`cosim.plant.FastPlant` that is not real time. Both keep the same order of operations, so
they give the same samples (tests/test_cosim_run.py compares them).
"""

from __future__ import annotations

import time

import numpy as np

from cosim import fastpath

__all__ = ["ProtocolStepper", "FastStepper"]


class ProtocolStepper:
    """What one period does with the plant: the Plant protocol's read / write / advance."""

    fast = False

    def __init__(self, m):
        self.m = m
        self.acc = [0.0, 0.0, 0.0]  # plant, controller, recording seconds
        self.diag = len(m.diag_names) > 0
        self.warnings = 0

    def begin(self) -> None:
        """Before the first period."""

    def refresh(self, k: int) -> None:
        """After plant values changed at the boundary before period ``k``."""

    def period(self, k: int, t: float, h: float, record: bool, buf) -> int:
        m = self.m
        plant, acc = m.plant, self.acc
        perf = time.perf_counter
        a = perf()
        plant.read(m.y)
        b = perf()
        fastpath.gather(m.frame, m.ts, m.ix, m.fs, k)
        u = m.ctrl_step(m.meas)
        c = perf()
        fastpath.actuate(m.frame, m.ix, m.fs, u)
        plant.write(m.u_plant)
        d = perf()
        if record:
            m.refresh_signals()
            if self.diag:
                plant.diagnostics(m.diag_dst)
        fastpath.store_sample(m.frame, m.ts, m.ix, m.fs, u, buf, m.sig, k, m.row, t, record)
        if record:
            m.row += 1  # kept even if the step fails
        e = perf()
        m.done = k  # if advance fails, period k's sample is kept
        plant.advance(t, h)
        f = perf()
        acc[0] += (b - a) + (d - c) + (f - e)
        acc[1] += c - b
        acc[2] += e - d
        return 0

    def finish(self, t: float) -> None:
        """After the last period (also on errors)."""


class FastStepper(ProtocolStepper):
    """One compiled call per period besides the controller (:mod:`cosim.fastpath`)."""

    fast = True

    def __init__(self, m, ctx: np.ndarray):
        super().__init__(m)
        self.ctx = ctx
        self.post = m.plant.fast_post

    def begin(self) -> None:
        self.refresh(0)

    def refresh(self, k: int) -> None:
        m = self.m
        m.plant.read(m.y)
        fastpath.gather(m.frame, m.ts, m.ix, m.fs, k)

    def period(self, k: int, t: float, h: float, record: bool, buf) -> int:
        m, acc = self.m, self.acc
        perf = time.perf_counter
        a = perf()
        u = m.ctrl_step(m.meas)
        b = perf()
        if record:
            m.refresh_signals()
        code = self.post(self.ctx, m.frame, m.ts, m.ix, m.fs, u, buf, m.sig, k, m.row, t, h,
                         record)
        c = perf()
        if record:
            m.row += 1  # the sample is stored before the step: kept even if the step fails
        acc[0] += c - b
        acc[1] += b - a
        if code:
            m.done = k  # period k's step failed: its sample is kept
            m.plant.fast_status(code, t, 0)
        return code

    def finish(self, t: float) -> None:
        self.m.plant.fast_finish(self.ctx, t)
