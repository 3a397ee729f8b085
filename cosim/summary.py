"""Run summary: stabilization accuracy per axis and window, gains, friction, identifier, timing.

The stabilization accuracy is thesis eq. 3.26: the standard deviation of the integral of the
rate error ``command - feedback gyro``, in mrad (:func:`controller.metrics.stabilization_
accuracy_mrad`). It is computed on the full-rate (controller period) error even when the
recording is decimated. Windows:

- ``whole``: the run;
- ``last_quarter``: the last ``metrics.last_fraction`` of the run (0.25 by default);
- ``settled``: from ``metrics.settle_s`` to the end (when ``settle_s`` > 0: leaves out the
  start-up transient of gains that begin at zero);
- ``before_friction`` / ``after_friction``: before and after the friction compensator starts
  acting — the first period in which its training is on (the emulator runs and the axis is below
  the activation speed), or the time a ``friction_enabled = true`` event switches it on;
- one ``segments`` entry per interval between plant events (e.g. each vehicle speed of 6.2.1);
- the ``[[metrics.windows]]`` of the config.

With ``[metrics.sliding]``, ``sliding`` lists the accuracy of windows slid over the run (the
results page's compensator checks read them).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from cosim.scenario_spec import MetricsSpec

__all__ = ["accuracy_mrad", "axis_summary", "format_table", "run_summary"]


def accuracy_mrad(rate_error: np.ndarray, dt: float) -> float:
    """Eq. 3.26: std of the integrated rate error (rad/s samples at period dt), in mrad."""
    e = np.asarray(rate_error, dtype=np.float64)
    if e.size < 2:
        return float("nan")
    try:
        from controller.metrics import stabilization_accuracy_mrad
    except ImportError:  # pragma: no cover - the controller package always ships metrics
        return float(np.std(np.cumsum(e) * dt) * 1e3)
    return float(stabilization_accuracy_mrad(e, dt))


def _value_text(v: Any) -> str:
    """An event value as the segment label shows it (numbers compactly, others as written)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        return str(v)
    return f"{v:g}"


def _window(err: np.ndarray, dt: float, t0: float, start: float, stop: float) -> dict:
    i0 = max(0, int(round((start - t0) / dt)))
    i1 = min(err.shape[0], int(round((stop - t0) / dt)))
    acc = accuracy_mrad(err[i0:i1], dt) if i1 - i0 >= 2 else float("nan")
    return {"start_s": t0 + i0 * dt, "stop_s": t0 + i1 * dt, "accuracy_mrad": acc}


def _sliding(err: np.ndarray, dt: float, t0: float, end: float, length: float,
             step: float) -> dict:
    """Complete windows of ``length`` s every ``step`` s from the run's start: their starts
    and accuracies as two lists (compact: a 350 s run has 65 windows of 30 s slid by 5 s)."""
    starts = t0 + step * np.arange(max(0, int(np.floor((end - t0 - length) / step + 1e-9)) + 1))
    return {"length_s": length, "step_s": step, "start_s": [float(a) for a in starts],
            "accuracy_mrad": [_window(err, dt, t0, a, a + length)["accuracy_mrad"]
                              for a in starts]}


def _first_time(t: np.ndarray, x: np.ndarray | None) -> float | None:
    if x is None or x.size == 0:
        return None
    idx = np.flatnonzero(x > 0.5)
    return float(t[idx[0]]) if idx.size else None


def _stats_last(x: np.ndarray | None, frac: float) -> float | None:
    if x is None or x.size == 0:
        return None
    n0 = int(x.size * (1 - frac))
    return float(np.sqrt(np.mean(x[n0:] ** 2)))


def axis_summary(axis: str, *, err: np.ndarray, dt: float, t0: float, stop: float,
                 signals: dict[str, np.ndarray], time: np.ndarray, params: dict[str, Any],
                 friction_truth: np.ndarray | None, metrics_cfg: MetricsSpec,
                 events: list[dict]) -> dict[str, Any]:
    """Summary entries of one axis.

    Parameters
    ----------
    err : ndarray
        Full-rate rate error ``command - gyro`` (rad/s).
    signals : dict
        Recorded (possibly decimated) signals, ``"<axis>.<signal>"`` -> array, on ``time``.
    friction_truth : ndarray or None
        Recorded true friction torque of the axis (N·m), on ``time``.
    events : list of dict
        Fired events (``time_s``, ``kind``, ``target``, ``value``).
    """
    end = t0 + err.shape[0] * dt
    out: dict[str, Any] = {"accuracy_mrad": accuracy_mrad(err, dt)}
    wins: dict[str, Any] = {"whole": _window(err, dt, t0, t0, end)}
    lf = float(metrics_cfg.last_fraction)
    wins["last_quarter" if lf == 0.25 else f"last_{lf:g}"] = _window(
        err, dt, t0, end - lf * (end - t0), end)

    settle = float(metrics_cfg.settle_s or 0.0)
    if 0 < settle < end - t0:
        wins["settled"] = _window(err, dt, t0, t0 + settle, end)

    def sig(name: str) -> np.ndarray | None:
        return signals.get(f"{axis}.{name}")

    # friction compensator start
    f_on_events = [e["time_s"] for e in events if e.get("target") == f"{axis}.friction_enabled"
                   and e.get("value") is True]
    f_train = _first_time(time, sig("friction_training"))
    f_start = None
    if params.get("friction_enabled", False):
        f_start = f_train
    elif f_on_events:
        f_start = max(f_on_events[0], f_train or f_on_events[0])
    out["friction_start_s"] = f_start
    if f_start is not None and t0 < f_start < end:
        wins["before_friction"] = _window(err, dt, t0, t0, f_start)
        wins["after_friction"] = _window(err, dt, t0, f_start, end)
    for w in metrics_cfg.windows:
        wins[w.name] = _window(err, dt, t0, w.start_s, min(w.stop_s, end))
    out["windows"] = wins
    if metrics_cfg.sliding is not None:
        out["sliding"] = _sliding(err, dt, t0, end, *metrics_cfg.sliding)

    # segments between plant events
    cuts = sorted({e["time_s"] for e in events if e.get("kind") == "plant"
                   and t0 < e["time_s"] < end})
    if cuts:
        bounds = [t0, *cuts, end]
        segs = []
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            lab = ", ".join(f"{e['target']}={_value_text(e['value'])}" for e in events
                            if e.get("kind") == "plant" and abs(e["time_s"] - a) < dt / 2)
            s = _window(err, dt, t0, a, b)
            s["label"] = lab or "start"
            segs.append(s)
        out["segments"] = segs

    # gains
    gains = {}
    for g in ("kp", "ki", "kd"):
        x = sig(g)
        if x is not None and x.size:
            gains[g] = float(x[-1])
    out["final_gains"] = gains
    gs = sig("gain_scale")
    if gs is not None and gs.size:
        out["final_gain_scale"] = float(gs[-1])
    sn = sig("supervisor_interventions")
    if sn is not None and sn.size:
        out["supervisor_interventions"] = float(sn[-1])

    # identifier
    ie = sig("ident_error")
    ident: dict[str, Any] = {}
    if ie is not None and ie.size:
        ident["error_rms_last_quarter_dps"] = (_stats_last(ie, 0.25) or 0.0) * 180 / np.pi
        ident["ready_s"] = _first_time(time, sig("ident_ready"))
        ar = sorted(k for k in signals if k.startswith(f"{axis}.arx_"))
        if ar:
            ident["final_arx"] = {k.split(".", 1)[1]: float(signals[k][-1]) for k in ar}
    if ident:
        out["identifier"] = ident

    # friction estimate vs truth (both in command units: estimate ~ F / torque_max)
    fe = sig("friction_estimate")
    if fe is not None and fe.size:
        fr: dict[str, Any] = {"estimate_rms_last_quarter": _stats_last(fe, 0.25)}
        tmax = float(params.get("torque_max_nm", 0) or 0)
        if friction_truth is not None and tmax > 0:
            truth_u = friction_truth / tmax
            n0 = int(fe.size * 0.75)
            x, yv = truth_u[n0:], fe[n0:]
            fr["truth_rms_last_quarter"] = float(np.sqrt(np.mean(x ** 2)))
            if np.std(x) > 0 and np.std(yv) > 0:
                fr["correlation_last_quarter"] = float(np.corrcoef(x, yv)[0, 1])
                fr["slope_last_quarter"] = float(np.dot(x - x.mean(), yv - yv.mean())
                                                 / np.dot(x - x.mean(), x - x.mean()))
            fr["truth_convention"] = "friction_torque / torque_max_nm (u_friction = -estimate)"
        out["friction"] = fr
    hf = sig("health_flags")
    if hf is not None and hf.size:
        out["health_flags"] = int(np.max(hf)) if np.all(np.isfinite(hf)) else -1
    return out


def format_table(summary: dict) -> str:
    """The end-of-run table printed by ``cosim run``."""
    lines = []
    st = summary.get("status", "?")
    sim = summary.get("simulated_s", 0.0)
    wall = summary.get("wall_s", 0.0)
    rtf = summary.get("real_time_factor")
    lines.append(f"status {st}: {sim:.3f} s simulated in {wall:.2f} s wall"
                 + (f" (real-time factor {rtf:.1f})" if rtf else ""))
    if summary.get("error"):
        lines.append(f"error: {summary['error']}")
    axes = summary.get("axes", {})
    if axes:
        win_names: list[str] = []
        for a in axes.values():
            for w in a.get("windows", {}):
                if w not in win_names:
                    win_names.append(w)
        head = ["axis", *[f"{w} [mrad]" for w in win_names], "Kp", "Ki", "Kd"]
        rows = []
        for name, a in axes.items():
            w = a.get("windows", {})
            g = a.get("final_gains", {})
            rows.append([name, *[_f(w.get(n, {}).get("accuracy_mrad")) for n in win_names],
                         _f(g.get("kp")), _f(g.get("ki")), _f(g.get("kd"))])
        widths = [max(len(str(r[i])) for r in [head, *rows]) for i in range(len(head))]
        lines.append("  ".join(h.ljust(wd) for h, wd in zip(head, widths, strict=True)))
        for r in rows:
            lines.append("  ".join(str(c).ljust(wd) for c, wd in zip(r, widths, strict=True)))
        for name, a in axes.items():
            for s in a.get("segments", []):
                lines.append(f"  {name} {s['start_s']:8.2f}-{s['stop_s']:8.2f} s "
                             f"{s['label']:<32} {_f(s['accuracy_mrad'])} mrad")
            fr = a.get("friction")
            if fr and fr.get("slope_last_quarter") is not None:
                lines.append(f"  {name} friction estimate vs truth (last quarter): slope "
                             f"{fr['slope_last_quarter']:.2f}, correlation "
                             f"{fr.get('correlation_last_quarter', float('nan')):.2f}")
            ident = a.get("identifier") or {}
            if ident.get("ready_s") is not None:
                lines.append(f"  {name} identifier ready at {ident['ready_s']:.2f} s, error "
                             f"{ident.get('error_rms_last_quarter_dps', float('nan')):.3f} deg/s "
                             "rms (last quarter)")
            if a.get("friction_start_s") is not None:
                lines.append(f"  {name} friction compensator active from "
                             f"{a['friction_start_s']:.2f} s")
    late = summary.get("events_after_stop") or []
    if late:
        lines.append(f"note: {len(late)} event(s) after the stop time did not fire: "
                     + ", ".join(str(x) for x in late))
    t = summary.get("timing", {})
    if t:
        lines.append("time split: " + ", ".join(
            f"{k[:-2]} {v:.2f} s" for k, v in t.items()
            if k.endswith("_s") and k not in ("wall_s", "activate_s", "close_s", "warm_up_s")))
    return "\n".join(lines)


def _f(x: Any) -> str:
    if x is None:
        return "-"
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if x != x:
        return "-"
    return f"{x:.4f}" if abs(x) < 100 else f"{x:.1f}"


def run_summary(prep, master, result, run_dir) -> dict[str, Any]:
    """summary.json of a run: status, accuracy per axis and window, events, timing, plant."""
    from cosim.recording import read_data

    sc = prep.scenario
    sim = sc.simulation
    data = read_data(run_dir, mmap=True)
    names = master.recorded_names
    sig = {n: data[:, i] for i, n in enumerate(names)}
    time_col = sig.get("time", np.zeros(0))
    fired = [{"time_s": e.fired_at_s, "kind": e.kind, "target": e.target, "value": e.value,
              "name": e.name, "origin": e.origin}
             for e in result.events if e.fired_at_s is not None]
    axes = {}
    for i, axis in enumerate(prep.axes):
        err = result.command[:, i] - result.gyro[:, i]
        ft = prep.friction_truth.get(axis)
        truth = sig.get(f"plant.{ft.name}") if ft is not None else None
        if truth is not None and (ft.gain != 1.0 or ft.offset != 0.0):
            truth = ft.gain * truth + ft.offset
        axes[axis] = axis_summary(
            axis, err=err, dt=sim.h, t0=sim.start_time_s, stop=sim.stop_time_s, signals=sig,
            time=time_col, params=dataclasses.asdict(prep.params[axis]),
            friction_truth=truth, metrics_cfg=sc.metrics, events=fired)
        axes[axis]["mode"] = sc.axis(axis).mode
        axes[axis]["gyro"] = prep.wiring.gyro[i].source
    wall = result.wall_s
    summary: dict[str, Any] = {
        "status": result.status,
        "error": str(result.error) if result.error is not None else None,
        "error_time_s": getattr(result.error, "time", None),
        "interrupted_by": result.interrupt,
        "config": sc.source.file,
        "title": sc.title,
        "stop_time_s": sim.stop_time_s,
        "simulated_s": result.simulated_s,
        "steps": result.steps,
        "rate_hz": sim.rate_hz,
        "seed": sim.seed,
        "wall_s": wall,
        "real_time_factor": result.simulated_s / wall if wall > 0 else None,
        "timing": result.timing,
        "samples_recorded": int(data.shape[0]),
        "record_every": sc.recording.every,
        "axes": axes,
        "events": fired,
        "events_after_stop": prep.skipped_events,
        "plant": {},
    }
    plant = prep.plant
    try:
        summary["plant"] = dict(plant.summary())
    except Exception as exc:  # noqa: BLE001 - a report hook must not lose the summary
        summary["plant"] = {"summary_error": str(exc)}
    try:
        rep = plant.report()
    except Exception as exc:  # noqa: BLE001
        rep = f"(plant report failed: {exc})"
    summary["plant_report"] = rep or None
    return summary
