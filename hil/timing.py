"""Timing report of a bench run: period jitter, wake-up latency, compute and I/O time.

Also what a bench run leaves behind: its end-of-run text (:func:`format_bench_report`) and its
timing files (:func:`write_timing_files`).

Definitions (per control period ``k``, nominal period ``T``):

- period ``P_k = wake_k - wake_{k-1}``, jitter ``|P_k - T|``;
- wake-up latency: ``wake_k - deadline_k`` (how late the loop woke up);
- compute time: from the end of the board read to the start of the board write (controller);
- I/O time: board read plus board write;
- overrun: period ``k``'s work was not finished before deadline ``k + 1``; the worst streak is
  the longest run of consecutive overruns. Maxima are reported as measured, never trimmed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from hil.rt import TimingLog

__all__ = [
    "HISTOGRAM_MIN_PERIODS", "worst_streak", "timing_summary", "format_report",
    "format_bench_report", "plot_histogram", "write_timing_files",
]

#: shorter runs get no timing histogram (nothing to see, and plotting costs seconds)
HISTOGRAM_MIN_PERIODS = 500


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if x.size else float("nan")


def worst_streak(flags: np.ndarray) -> int:
    """Length of the longest run of nonzero entries."""
    f = np.asarray(flags) != 0
    if not f.any():
        return 0
    d = np.diff(np.concatenate(([0], f.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return int((ends - starts).max())


def timing_summary(log: np.ndarray, period_s: float, skipped: int = 0) -> dict[str, Any]:
    """Summary statistics of a :class:`hil.rt.TimingLog` array (microseconds)."""
    t_us = period_s * 1e6
    n = log.shape[0]
    out: dict[str, Any] = {"periods": int(n), "period_nominal_us": t_us}
    if n < 2:
        out.update(overruns=int(log[:, 5].sum()) if n else 0, worst_overrun_streak=0)
        return out
    per = log[1:, 2]
    jit = np.abs(per - t_us)
    lat, comp, io = log[1:, 1], log[:, 3], log[:, 4]
    comp = comp[np.isfinite(comp)]
    io = io[np.isfinite(io)]
    out.update(
        period_mean_us=float(per.mean()),
        period_max_us=float(per.max()),
        period_min_us=float(per.min()),
        period_jitter_p50_us=_pct(jit, 50),
        period_jitter_p99_us=_pct(jit, 99),
        period_jitter_p999_us=_pct(jit, 99.9),
        period_jitter_max_us=float(jit.max()),
        periods_over_2x=int((per > 2 * t_us).sum()),
        latency_p50_us=_pct(lat, 50),
        latency_p99_us=_pct(lat, 99),
        latency_max_us=float(lat.max()),
        compute_p50_us=_pct(comp, 50),
        compute_p99_us=_pct(comp, 99),
        compute_max_us=float(comp.max()) if comp.size else float("nan"),
        io_p50_us=_pct(io, 50),
        io_p99_us=_pct(io, 99),
        io_max_us=float(io.max()) if io.size else float("nan"),
        overruns=int(log[:, 5].sum()),
        worst_overrun_streak=worst_streak(log[:, 5]),
        skipped_periods=int(skipped),
    )
    return out


def format_report(s: dict[str, Any]) -> str:
    """Human-readable timing report."""
    if s.get("periods", 0) < 2:
        return f"timing: {s.get('periods', 0)} periods, not enough for statistics"
    lines = [
        f"timing: {s['periods']} periods of {s['period_nominal_us']:.0f} us "
        f"(mean {s['period_mean_us']:.3f} us, min {s['period_min_us']:.0f}, "
        f"max {s['period_max_us']:.0f})",
        f"  period jitter   p50 {s['period_jitter_p50_us']:8.1f}  p99 "
        f"{s['period_jitter_p99_us']:8.1f}  p99.9 {s['period_jitter_p999_us']:8.1f}  max "
        f"{s['period_jitter_max_us']:8.1f} us",
        f"  wake latency    p50 {s['latency_p50_us']:8.1f}  p99 {s['latency_p99_us']:8.1f}"
        f"  max {s['latency_max_us']:8.1f} us",
        f"  compute         p50 {s['compute_p50_us']:8.1f}  p99 {s['compute_p99_us']:8.1f}"
        f"  max {s['compute_max_us']:8.1f} us",
        f"  board I/O       p50 {s['io_p50_us']:8.1f}  p99 {s['io_p99_us']:8.1f}"
        f"  max {s['io_max_us']:8.1f} us",
        f"  overruns {s['overruns']} (worst streak {s['worst_overrun_streak']}, skipped "
        f"periods {s['skipped_periods']}, periods > 2T {s['periods_over_2x']})",
    ]
    return "\n".join(lines)


def format_bench_report(s: dict[str, Any], board_id: str) -> str:
    """The end-of-run text of a bench run from its summary (the board plant's ``"hil"`` entry).

    ``board_id`` names the fault latch, for the reset command printed with a fault.
    """
    lines = [f"bench: {s['board']} board {s['device']!r} at {s['rate_hz']:g} Hz"]
    if s["realtime_applied"]:
        lines.append(f"  real-time: {', '.join(s['realtime_applied'])}")
    for d in s["realtime_degraded"]:
        lines.append(f"  real-time degraded: {d}")
    if s["timing"].get("periods", 0):
        lines.append(format_report(s["timing"]))
    if s["startup_period_ms"] is not None:
        lines.append(f"  start-up period (not in the statistics): "
                     f"{s['startup_period_ms']:.1f} ms")
    if s["fault"]:
        lines.append(f"  FAULT: {s['fault']} (latched; reset with: python -m hil reset "
                     f"{board_id})")
    if s["stop_reason"]:
        lines.append(f"  stopped: {s['stop_reason']}")
    return "\n".join(lines)


def plot_histogram(log: np.ndarray, period_s: float, path: Path) -> Path | None:
    """Timing histogram (period, latency, compute, I/O) as a PNG; None if matplotlib fails."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except Exception:  # noqa: BLE001 - plotting is optional
        return None
    t_us = period_s * 1e6
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    data = [
        ("period (us)", log[1:, 2], t_us),
        ("wake-up latency (us)", log[1:, 1], None),
        ("compute time (us)", log[:, 3], None),
        ("board I/O time (us)", log[:, 4], None),
    ]
    for ax, (title, x, ref) in zip(axes.flat, data, strict=True):
        x = x[np.isfinite(x)]
        if x.size:
            ax.hist(x, bins=200, log=True, color="C0")
            if ref is not None:
                ax.axvline(ref, color="C3", lw=1)
        ax.set_title(f"{title}: max {x.max() if x.size else float('nan'):.0f}")
        ax.set_xlabel("us")
        ax.set_ylabel("periods")
    fig.suptitle(f"bench loop timing, {log.shape[0]} periods of {t_us:.0f} us")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def write_timing_files(out_dir: Path, log: np.ndarray, period_s: float,
                       summary: dict[str, Any]) -> None:
    """The timing files of a run in ``out_dir``; raises OSError when they cannot be written.

    ``timing.npz`` holds the per-period log (with its column names and the period),
    ``timing.json`` the ``summary`` (:func:`timing_summary`), and runs of
    :data:`HISTOGRAM_MIN_PERIODS` periods or more get ``plots/timing_histogram.png``.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out_dir / "timing.npz", timing=log, columns=np.array(TimingLog.COLUMNS),
                        period_s=period_s)
    (out_dir / "timing.json").write_text(json.dumps(summary, indent=1))
    if len(log) >= HISTOGRAM_MIN_PERIODS:
        plot_histogram(log, period_s, out_dir / "plots" / "timing_histogram.png")
