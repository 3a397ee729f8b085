"""Bode data of the identified model now, from the existing python-control analysis.

The identifier's ARX weights (``arx_a0..``, ``arx_b1..``, eq. 3.27) and the PID gains of the
latest frame go through :func:`cosim.analysis.linear.analyze_loop` (the model ``G`` as
``cosim analyze`` builds it, the loop ``L = C G`` and its margins); the page plots ``|G|`` and
``arg G`` and prints the margins.
"""

from __future__ import annotations

import math
import re

import numpy as np

__all__ = ["bode_of_row", "N_POINTS"]

N_POINTS = 200


def _finite(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def bode_of_row(axis: str, row: dict[str, float], dt: float, y_scale: float,
                gain_unit: float = 1.0) -> dict:
    """Frequency response of the identified plant of ``axis`` from one frame's values.

    Parameters
    ----------
    axis : str
    row : dict
        Column name -> value of the latest frame (``<axis>.arx_a0`` .., ``<axis>.kp`` ..).
    dt : float
        Controller period (s).
    y_scale : float
        The identifier's output normalisation ``ident_y_scale``.
    gain_unit : float
        ``pid_gain_unit`` of the axis.

    Returns
    -------
    dict
        ``f_hz``, ``mag_db``, ``phase_deg`` (lists), ``ready``, margins ``gm_db``, ``pm_deg``,
        or ``error`` when there is no model yet.
    """
    pre = re.escape(axis) + r"\.arx_([ab])(\d+)$"
    a, b = {}, {}
    for name, v in row.items():
        m = re.match(pre, name)
        if m:
            (a if m.group(1) == "a" else b)[int(m.group(2))] = v
    if not a or not b:
        return {"error": "the identifier's weights are not recorded"}
    av = np.array([a[i] for i in sorted(a)])
    bv = np.array([b[i] for i in sorted(b)])
    if not (np.all(np.isfinite(av)) and np.all(np.isfinite(bv))) or not np.any(av):
        return {"error": "no identified model yet (the weights are zero)"}
    from cosim.analysis.linear import analyze_loop, freqresp

    pre_ = f"{axis}."
    kp, ki, kd = (float(row.get(pre_ + g, 0.0)) for g in ("kp", "ki", "kd"))
    scale = float(row.get(pre_ + "gain_scale", 1.0) or 1.0) * gain_unit
    la = analyze_loop(av, bv, kp, ki, kd, dt, scale=scale, y_scale=y_scale)
    w = np.logspace(math.log10(2 * math.pi * 0.01), math.log10(math.pi / dt * 0.999), N_POINTS)
    g = freqresp(la.G, w)
    mag = 20 * np.log10(np.maximum(np.abs(g), 1e-300))
    phase = np.degrees(np.unwrap(np.angle(g)))
    mg = la.margins
    return {"f_hz": (w / (2 * math.pi)).round(6).tolist(), "mag_db": mag.round(3).tolist(),
            "phase_deg": phase.round(2).tolist(),
            "ready": bool(row.get(pre_ + "ident_ready", 0.0) > 0.5),
            "stable": bool(la.stable), "gm_db": _finite(mg.gm_db), "pm_deg": _finite(mg.pm_deg),
            "kp": kp, "ki": ki, "kd": kd}
