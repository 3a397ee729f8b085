"""Series filters on the PID output for the model-based loop design: a notch, a lead.

A filter is the discrete section the controller applies to ``u_pid`` (the ``pid_filter_*``
parameters, :func:`controller.low_level.pid_filter`): ``F(z) = (b0 + b1 z^-1 + b2 z^-2) /
(1 + a1 z^-1 + a2 z^-2)``, with unit gain at DC so that the PID's integral action and its
anti-windup clamp keep their meaning. Both kinds are continuous prototypes mapped with the
bilinear transform, prewarped at their centre frequency (python-control's ``c2d``):

- **notch** at a resonance of the model (a lightly damped pole pair, :func:`resonances`):
  ``(s^2 + 2 zeta_r w s + w^2) / (s^2 + 2 zeta_p w s + w^2)``; the zeros' damping is the
  resonance's own (the notch cancels its peak), the poles' sets the width;
- **lead** centred on the loop's crossover ``w_c``: ``(1 + s/w_z) / (1 + s/w_p)``,
  ``w_z = w_c / sqrt(ratio)``, ``w_p = w_c sqrt(ratio)`` (the most phase, ``asin((ratio - 1) /
  (ratio + 1))``, at ``w_c``; the high-frequency gain grows by ``ratio``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np

__all__ = ["IDENTITY", "PidFilter", "lead", "notch", "resonances"]


@dataclass(frozen=True)
class PidFilter:
    """A section on the PID output: ``kind`` ("none", "notch", "lead"), coefficients, origin."""

    kind: str = "none"
    b: tuple[float, float, float] = (1.0, 0.0, 0.0)
    a: tuple[float, float, float] = (1.0, 0.0, 0.0)
    f_hz: float = 0.0
    detail: dict = field(default_factory=dict)

    def tf(self, dt: float) -> control.TransferFunction:
        """``F(z)`` (positive powers of z) with sample time ``dt``."""
        return control.tf(list(self.b), list(self.a), dt)

    def params(self) -> dict[str, float | bool]:
        """The controller's ``pid_filter_*`` values (controller/params.py)."""
        return {"pid_filter_enabled": self.kind != "none", "pid_filter_b0": self.b[0],
                "pid_filter_b1": self.b[1], "pid_filter_b2": self.b[2],
                "pid_filter_a1": self.a[1], "pid_filter_a2": self.a[2]}

    def nyquist_gain(self) -> float:
        """``|F(-1)|``: how much the filter raises (lead) or keeps the highest frequencies."""
        return abs(self.b[0] - self.b[1] + self.b[2]) / abs(self.a[0] - self.a[1] + self.a[2])


IDENTITY = PidFilter()


def _section(kind: str, sys: control.TransferFunction, dt: float, w: float, detail) -> PidFilter:
    d = control.c2d(sys, dt, method="bilinear", prewarp_frequency=w)
    num = np.atleast_1d(np.asarray(d.num[0][0], float))
    den = np.atleast_1d(np.asarray(d.den[0][0], float))
    n = max(len(num), len(den))
    num, den = np.pad(num, (n - len(num), 0)), np.pad(den, (n - len(den), 0))
    num, den = num / den[0], den / den[0]
    num = num * (np.sum(den) / np.sum(num))  # exactly unit DC gain
    b = tuple(float(x) for x in np.pad(num, (0, 3 - n)))
    a = tuple(float(x) for x in np.pad(den, (0, 3 - n)))
    return PidFilter(kind, b, a, w / (2 * math.pi), dict(detail))


def notch(f_hz: float, zeta_zero: float, zeta_pole: float, dt: float) -> PidFilter:
    """Notch at ``f_hz``: zeros damped ``zeta_zero`` (depth), poles ``zeta_pole`` (width)."""
    if not 0 < f_hz < 0.5 / dt or not 0 <= zeta_zero < zeta_pole:
        raise ValueError("notch: needs 0 < f_hz < Nyquist and 0 <= zeta_zero < zeta_pole")
    w = 2 * math.pi * f_hz
    sys = control.tf([1.0, 2 * zeta_zero * w, w * w], [1.0, 2 * zeta_pole * w, w * w])
    return _section("notch", sys, dt, w, {"zeta_zero": zeta_zero, "zeta_pole": zeta_pole})


def lead(f_hz: float, ratio: float, dt: float) -> PidFilter:
    """First-order lead with its most phase at ``f_hz`` and ``w_p / w_z = ratio``."""
    w = 2 * math.pi * f_hz
    if not ratio > 1 or not 0 < w * math.sqrt(ratio) < math.pi / dt:
        raise ValueError("lead: needs ratio > 1 and the pole below Nyquist")
    wz, wp = w / math.sqrt(ratio), w * math.sqrt(ratio)
    sys = control.tf([1.0 / wz, 1.0], [1.0 / wp, 1.0])
    return _section("lead", sys, dt, w, {"ratio": ratio})


def resonances(G, f_min_hz: float, zeta_max: float = 0.3) -> list[tuple[float, float]]:
    """``(f_hz, zeta)`` of the lightly damped pole pairs of a discrete model, least damped first.

    A pole pair counts when its damping is below ``zeta_max`` and its frequency between
    ``f_min_hz`` and 0.45 of the sample rate (a mode the controller can still act on).
    """
    dt = float(G.dt)
    out = []
    for p in np.asarray(G.poles()):
        if p.imag <= 0 or abs(p) >= 1.0 or abs(p) == 0.0:
            continue
        s = np.log(p) / dt
        wn = abs(s)
        zeta = -s.real / wn
        f = wn / (2 * math.pi)
        if 0 < zeta < zeta_max and f_min_hz <= f <= 0.45 / dt:
            out.append((float(f), float(zeta)))
    return sorted(out, key=lambda x: x[1])
