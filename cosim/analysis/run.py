"""Linear analysis of a recorded run: the loop at a time, margins along the run, sensitivity.

Reads a run directory only through :func:`cosim.recording.load_run`. Per axis it needs the
recorded controller signals ``<axis>.kp``, ``.ki``, ``.kd``, ``.gain_scale`` (optional, 1; the
PID applies ``K * gain_scale * pid_gain_unit``),
``.ident_ready`` (optional), ``.ident_y`` (for 6.1) and the identifier's weights
``.arx_a0 .. .arx_a{r}``, ``.arx_b1 .. .arx_b{r}`` (3.27, in the identifier's normalised
units: the model maps the command to ``y / ident_y_scale``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller import AxisParams
from cosim.analysis.linear import LoopAnalysis, analyze_loop, json_float
from cosim.errors import CosimError

__all__ = [
    "AxisData", "axis_params", "axis_data", "loop_at",
    "margins_along", "intervals", "trajectory_summary", "table_rows", "format_table",
]

#: what a run's config leaves out is the controller's own default (older run directories)
_DEFAULTS = AxisParams()


@dataclass
class AxisData:
    """The recorded trajectories one axis' analysis needs."""

    axis: str
    time: np.ndarray
    dt: float
    a: np.ndarray  # (n, r+1)
    b: np.ndarray  # (n, r)
    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    gain_scale: np.ndarray
    ready: np.ndarray
    ident_y: np.ndarray | None
    y_scale: float
    gain_unit: float
    gm_min_db: float
    pm_min_deg: float
    params: dict[str, Any]
    #: plant model used instead of the ARX weights (identifier off), and its name
    G_override: Any = None
    model_name: str = "identified ARX (eq. 3.27)"

    def index_at(self, t: float | None) -> int:
        """Sample index at time ``t`` (default: the last sample)."""
        if t is None:
            return len(self.time) - 1
        i = int(np.searchsorted(self.time, t, side="right")) - 1
        return min(max(i, 0), len(self.time) - 1)


def axis_params(run, axis: str) -> dict[str, Any]:
    """Flat AxisParams values of ``axis`` from the run's resolved config (defaults filled in).

    Accepts the resolved layouts ``controller.<axis>.<block>.<param>`` (nested tables),
    ``controller.<axis>.params`` / ``.overrides`` (flat field names) and falls back to the
    controller's thesis defaults for the axis.
    """
    import dataclasses

    import controller

    try:
        base = (controller.AxisParams.elevation() if axis == "elevation"
                else controller.AxisParams.traverse())
        flat = dataclasses.asdict(base)
    except Exception:  # noqa: BLE001 - controller without that axis preset
        flat = {}
    sec = (run.config.get("controller", {}) or {}).get(axis, {}) or {}
    for key in ("params", "overrides"):
        if isinstance(sec.get(key), dict):
            flat.update(sec[key])
    for block, val in sec.items():
        if isinstance(val, dict) and block not in ("params", "overrides"):
            for k, v in val.items():
                flat[f"{block}_{k}"] = v
    return flat


def axis_data(run, axis: str) -> AxisData:
    """Collect the trajectories of ``axis`` from a :class:`cosim.recording.Run`."""
    sig = run.signals
    pre = f"{axis}."
    na = sorted((int(m.group(1)), n) for n in sig
                if (m := re.fullmatch(re.escape(pre) + r"arx_a(\d+)", n)))
    nb = sorted((int(m.group(1)), n) for n in sig
                if (m := re.fullmatch(re.escape(pre) + r"arx_b(\d+)", n)))
    missing = [f"{pre}{s}" for s in ("kp", "ki", "kd") if f"{pre}{s}" not in sig]
    if not na or not nb:
        missing.append(f"{pre}arx_a0.. / {pre}arx_b1..")
    if missing:
        have = sorted({n.split(".", 1)[0] for n in sig if "." in n})
        raise CosimError(
            f"run {run.path}: axis {axis!r} lacks the recorded signals {missing} "
            f"(signal groups present: {have}); record the controller signals of the axis "
            "([recording] signals) to analyse it"
        )
    n = len(run.time)
    params = axis_params(run, axis)
    ones = np.ones(n)
    return AxisData(
        axis=axis,
        time=np.asarray(run.time, dtype=float),
        dt=float(run.dt),
        a=np.column_stack([sig[name] for _, name in na]),
        b=np.column_stack([sig[name] for _, name in nb]),
        kp=np.asarray(sig[pre + "kp"], dtype=float),
        ki=np.asarray(sig[pre + "ki"], dtype=float),
        kd=np.asarray(sig[pre + "kd"], dtype=float),
        gain_scale=np.asarray(sig.get(pre + "gain_scale", ones), dtype=float),
        ready=np.asarray(sig.get(pre + "ident_ready", ones), dtype=float) > 0.5,
        ident_y=np.asarray(sig[pre + "ident_y"], dtype=float) if pre + "ident_y" in sig
        else None,
        y_scale=float(params.get("ident_y_scale", _DEFAULTS.ident_y_scale)),
        gain_unit=float(params.get("pid_gain_unit", _DEFAULTS.pid_gain_unit)),
        gm_min_db=float(params.get("supervisor_gain_margin_db",
                                   _DEFAULTS.supervisor_gain_margin_db)),
        pm_min_deg=float(params.get("supervisor_phase_margin_deg",
                                      _DEFAULTS.supervisor_phase_margin_deg)),
        params=params,
    )


def loop_at(ad: AxisData, t: float | None = None) -> tuple[int, LoopAnalysis]:
    """The loop analysis (python-control) at time ``t`` (default: end of the run)."""
    i = ad.index_at(t)
    la = analyze_loop(ad.a[i], ad.b[i], ad.kp[i], ad.ki[i], ad.kd[i], ad.dt,
                      scale=float(ad.gain_scale[i]) * ad.gain_unit, y_scale=ad.y_scale,
                      G=ad.G_override)
    return i, la


def margins_along(ad: AxisData, n_points: int = 120, t_start: float | None = None) -> dict:
    """Stability and margins on a time grid over the recorded gain and model trajectories.

    Returns arrays (``time``, ``stable``, ``spectral_radius``, ``gm_db`` (python-control),
    ``gm_up_db``, ``pm_deg``, ``pm_min_deg``, ``ms``, ``w_gc``, ``bandwidth``, ``kp``, ``ki``,
    ``kd``, ``gain_scale``, ``ready``) and the marked intervals: ``unstable`` (closed-loop
    pole on or outside the unit circle) and ``low_margin`` (stable but upward gain margin
    below ``gm_req_db`` or phase margin below ``pm_req_deg``, the supervisor's settings of the
    run or 6 dB / 45 deg), as ``[t0, t1]`` pairs, only
    where the identifier's model is ready (before that the model is not meaningful).
    """
    t = ad.time
    lo = t[0] if t_start is None else t_start
    grid = np.unique(np.searchsorted(t, np.linspace(lo, t[-1], n_points), side="left").clip(
        0, len(t) - 1))
    keys = ("stable", "spectral_radius", "gm_db", "gm_up_db", "pm_deg", "pm_min_deg", "ms",
            "w_gc", "bandwidth")
    out: dict[str, Any] = {k: np.full(len(grid), np.nan) for k in keys}
    for j, i in enumerate(grid):
        if ad.G_override is None and (not np.any(ad.a[i]) or not np.all(np.isfinite(ad.a[i]))):
            continue
        la = analyze_loop(ad.a[i], ad.b[i], ad.kp[i], ad.ki[i], ad.kd[i], ad.dt,
                          scale=float(ad.gain_scale[i]) * ad.gain_unit, y_scale=ad.y_scale,
                          G=ad.G_override)
        m = la.margins
        vals = (float(la.stable), la.spectral_radius, m.gm_db, m.gm_up_db, m.pm_deg,
                m.pm_min_deg, m.ms, m.w_gc, m.bandwidth_rad_s)
        for k, v in zip(keys, vals, strict=True):
            out[k][j] = v
    out["time"] = t[grid]
    for k in ("kp", "ki", "kd", "gain_scale"):
        out[k] = getattr(ad, k)[grid]
    out["ready"] = ad.ready[grid] if ad.G_override is None else np.ones(len(grid), bool)
    valid = out["ready"] & np.isfinite(out["stable"])
    unstable = valid & (out["stable"] < 0.5)
    low = valid & ~unstable & ((out["gm_up_db"] < ad.gm_min_db)
                               | (out["pm_min_deg"] < ad.pm_min_deg))
    out["unstable_mask"] = unstable
    out["low_margin_mask"] = low
    out["unstable"] = intervals(out["time"], unstable)
    out["low_margin"] = intervals(out["time"], low)
    out["gm_req_db"] = ad.gm_min_db
    out["pm_req_deg"] = ad.pm_min_deg
    return out


def intervals(t: np.ndarray, mask: np.ndarray) -> list[list[float]]:
    """Runs of True in ``mask`` as ``[t_first, t_last]`` pairs."""
    out = []
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return out
    d = np.diff(np.r_[0, m.astype(int), 0])
    starts, ends = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0] - 1
    for s, e in zip(starts, ends, strict=True):
        out.append([float(t[s]), float(t[e])])
    return out


def trajectory_summary(tr: dict) -> dict:
    """JSON-ready digest of :func:`margins_along` (arrays as lists)."""
    out = {}
    for k, v in tr.items():
        if isinstance(v, np.ndarray):
            out[k] = [json_float(float(x)) for x in v.astype(float)]
        else:
            out[k] = v
    return out


def table_rows(axis: str, t: float, la: LoopAnalysis, model: str = "identified ARX (eq. 3.27)"
               ) -> list[tuple[str, str]]:
    """Rows ``(quantity, value)`` of the printed table."""
    m = la.margins

    def f(x, unit="", fmt="{:.4g}"):
        if x is None or (isinstance(x, float) and math.isnan(x)):
            return "-"
        if isinstance(x, float) and math.isinf(x):
            return "inf"
        return fmt.format(x) + (f" {unit}" if unit else "")

    tcs = la.plant_time_constants
    slow = ", ".join(f(d["tau_s"], "s") for d in tcs[:3]) if tcs else "-"
    dom_p = sorted(la.plant_poles, key=lambda p: -abs(p))[:3]
    rows = [
        ("axis / time", f"{axis} @ t = {t:.3f} s"),
        ("plant model", model),
        ("gains Kp Ki Kd (x gain_scale x unit)",
         f"{la.kp:.4g} {la.ki:.4g} {la.kd:.4g} (x {la.scale:.3g})"),
        ("plant order / poles (largest |p|)",
         f"{len(la.plant_poles)} / " + ", ".join(_c(p) for p in dom_p)),
        ("plant zeros (largest |z|)",
         ", ".join(_c(z) for z in sorted(la.plant_zeros, key=lambda z: -abs(z))[:3]) or "-"),
        ("plant DC gain", f(la.plant_dc_gain, "rad/s per unit command")),
        ("dominant time constants", slow),
        ("closed loop", ("stable" if la.stable else "UNSTABLE")
         + f" (spectral radius {la.spectral_radius:.6f})"),
        ("gain margin (python-control)",
         f(m.gm_db, "dB") + f" at {f(m.w_pc, 'rad/s')}"),
        ("upward gain margin", f(m.gm_up_db, "dB")),
        ("phase margin", f(m.pm_deg, "deg") + f" at {f(m.w_gc, 'rad/s')}"
         + f" (min over crossovers {f(m.pm_min_deg, 'deg')})"),
        ("Ms = max |1/(1+L)|", f(m.ms) + f" at {f(m.w_ms, 'rad/s')}"),
        ("closed-loop bandwidth (-3 dB)",
         f(m.bandwidth_rad_s, "rad/s") + (f" ({m.bandwidth_rad_s / 2 / math.pi:.3g} Hz)"
                                          if math.isfinite(m.bandwidth_rad_s) else "")),
    ]
    return rows


def _c(z) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12:
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.3g}j"


def format_table(rows: list[tuple[str, str]]) -> str:
    w = max(len(r[0]) for r in rows)
    return "\n".join(f"  {k:<{w}}  {v}" for k, v in rows)
