"""Timing of the bench loop: the full two-axis controller against the virtual board at 1 kHz.

Runs ``examples/bench_two_axis_stabilization.toml`` through the same code as ``cosim run`` (the
master, the recording, the board plant) for ``--duration`` seconds and prints the period jitter,
wake-up latency, compute and board I/O percentiles and the overrun count, ending with
``RESULT`` lines. The virtual board's server runs the plant FMU in its own process, so the two
processes share the machine's cores with whatever else runs on it: say what else ran when you
quote the figures.

    python benchmarks/hil_timing.py                       # 600 s, SCHED_FIFO 80 if permitted
    python benchmarks/hil_timing.py --duration 60 --fifo 0  # normal scheduling

Before the run a bare pacing loop (same real-time settings, nothing else) runs for
``--baseline-s`` seconds: its figures are what the machine itself allows at that moment (a VM
whose host is busy stalls every process for milliseconds, whatever its priority).

After the run, the live page's cost (docs/live.md): the same scenario for ``--live-s`` seconds
without the page, then with ``--live`` and a page connected from another process, and both
jitter figures (``--live-s 0`` skips it).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "examples" / "bench_two_axis_stabilization.toml"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0, help="seconds (default 600)")
    ap.add_argument("--rate", type=float, default=1000.0, help="loop rate in Hz (default 1000)")
    ap.add_argument("--fifo", type=int, default=80,
                    help="SCHED_FIFO priority of the controller loop and the virtual board's "
                         "server (0 = normal scheduling; degrades with a warning if not "
                         "permitted; default 80)")
    ap.add_argument("--spin-us", type=float, default=250.0, help="busy-wait before deadlines")
    ap.add_argument("--mlockall", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--cpu", type=int, action="append", default=[],
                    help="pin the controller loop to this CPU (repeatable)")
    ap.add_argument("--out", type=Path, default=None, help="run directory (default: temporary)")
    ap.add_argument("--baseline-s", type=float, default=30.0,
                    help="first time a bare pacing loop (same real-time settings, no controller, "
                         "no board) for this long: what the machine itself does (0 = skip)")
    ap.add_argument("--live-s", type=float, default=60.0,
                    help="then this long without and with the live page connected (0 = skip)")
    args = ap.parse_args(argv)

    from cosim import config, scenario

    sets = [
        f"simulation.rate_hz={args.rate}",
        f"hil.realtime.sched_fifo_priority={args.fifo}",
        f"hil.realtime.spin_us={args.spin_us}",
        f"hil.realtime.mlockall={'true' if args.mlockall else 'false'}",
        f"hil.realtime.cpu_affinity={json.dumps(args.cpu)}",
        f"hil.virtual.sched_fifo_priority={max(args.fifo - 1, 0)}",
        "hil.overrun_policy=\"count\"",
        "recording.every=100",
        "recording.csv=false",
        "recording.plots=false",
    ]
    cfg = config.load(CONFIG, sets, args.duration)
    tmp = None
    if args.out is None:
        tmp = tempfile.TemporaryDirectory(prefix="hil_timing_")
        run_dir = Path(tmp.name) / "run"
    else:
        run_dir = args.out
    print(f"hil_timing: two-axis controller (all blocks) against the virtual board, "
          f"{args.duration:g} s at {args.rate:g} Hz; SCHED_FIFO {args.fifo or 'off'}, "
          f"spin {args.spin_us:g} us, mlockall {args.mlockall}, cpus {args.cpu or 'any'}; "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at start", flush=True)
    base = baseline(args) if args.baseline_s > 0 else None
    wall0 = time.perf_counter()
    outcome = scenario.run(cfg, run_dir, progress=False, plots=False)
    wall = time.perf_counter() - wall0
    s = outcome.summary
    hil = s["plant"]["hil"]
    t = hil["timing"]
    print(s.get("plant_report") or "")
    print(f"status {s['status']} after {s.get('simulated_s', 0):.1f} s simulated in {wall:.1f} s "
          f"wall; load average at end {os.getloadavg()[0]:.2f}")
    if hil.get("realtime_degraded"):
        print("real-time degraded: " + "; ".join(hil["realtime_degraded"]))
    if s.get("error"):
        print(f"error: {s['error']}")
    if t.get("periods", 0) < 2:
        print("RESULT overruns=nan count")
        return 1
    if base is not None:
        print(f"RESULT baseline_jitter_p99_us={base['p99']:.1f} us")
        print(f"RESULT baseline_jitter_max_us={base['max']:.1f} us")
        print(f"RESULT baseline_periods_over_2ms={base['over2']} count")
    print(f"RESULT period_jitter_p50_us={t['period_jitter_p50_us']:.1f} us")
    print(f"RESULT period_jitter_p99_us={t['period_jitter_p99_us']:.1f} us")
    print(f"RESULT period_jitter_max_us={t['period_jitter_max_us']:.1f} us")
    print(f"RESULT period_max_us={t['period_max_us']:.1f} us")
    print(f"RESULT periods_over_2ms={sum_over(run_dir, 2000.0)} count")
    print(f"RESULT compute_p50_us={t['compute_p50_us']:.1f} us")
    print(f"RESULT compute_p99_us={t['compute_p99_us']:.1f} us")
    print(f"RESULT compute_max_us={t['compute_max_us']:.1f} us")
    print(f"RESULT worst_overrun_streak={t['worst_overrun_streak']} count")
    print(f"RESULT overruns={t['overruns']} count")
    if args.live_s > 0:
        live_page_cost(config.load(CONFIG, sets, args.live_s),
                       run_dir.with_name(run_dir.name + "-live"))
    if tmp is not None:
        tmp.cleanup()
    return 0 if s["status"] == "completed" else 1


def live_page_cost(cfg, out: Path) -> None:
    """The bench run without the live page and with a page connected, one after the other."""
    from cosim import scenario
    from cosim.live.probe import run_with_page

    o = scenario.run(cfg, out / "without", progress=False, plots=False)
    t0 = o.summary["plant"]["hil"]["timing"]
    o, counts = run_with_page(cfg, out / "with_page")
    t1 = o.summary["plant"]["hil"]["timing"]
    d = t1["period_jitter_p99_us"] - t0["period_jitter_p99_us"]
    print(f"live page, {cfg.simulation.stop_time_s:g} s each: jitter p99 without "
          f"{t0['period_jitter_p99_us']:.1f} us, with a page connected "
          f"{t1['period_jitter_p99_us']:.1f} us (the page received "
          f"{counts.get('data_rows', 0)} rows)")
    print(f"RESULT live_jitter_p99_without_us={t0['period_jitter_p99_us']:.1f} us")
    print(f"RESULT live_jitter_p99_with_page_us={t1['period_jitter_p99_us']:.1f} us")
    print(f"RESULT live_jitter_p99_delta_us={d:.1f} us")
    print(f"RESULT live_overruns_without={t0['overruns']} count")
    print(f"RESULT live_overruns_with_page={t1['overruns']} count")


def baseline(args) -> dict:
    """A bare loop on the same pacer and real-time settings: the machine's own stalls."""
    import numpy as np

    from hil.config import RealtimeConfig
    from hil.rt import Pacer, enter_realtime, leave_realtime

    st = enter_realtime(RealtimeConfig(sched_fifo_priority=args.fifo, mlockall=args.mlockall,
                                       cpu_affinity=tuple(args.cpu), spin_us=args.spin_us))
    try:
        pacer = Pacer(1.0 / args.rate, args.spin_us * 1e-6)
        n = int(args.baseline_s * args.rate)
        wake = np.empty(n, dtype=np.int64)
        pacer.start()
        for k in range(n):
            wake[k] = pacer.wait()[1]
    finally:
        leave_realtime(st)
    per = np.diff(wake) * 1e-3
    jit = np.abs(per - 1e6 / args.rate)
    out = {"p99": float(np.percentile(jit, 99)), "max": float(jit.max()),
           "over2": int((per > 2000.0).sum())}
    print(f"baseline: bare pacing loop {args.baseline_s:g} s: jitter p50 "
          f"{np.percentile(jit, 50):.1f} p99 {out['p99']:.1f} max {out['max']:.0f} us, "
          f"{out['over2']} periods > 2 ms", flush=True)
    return out


def sum_over(run_dir: Path, limit_us: float) -> int:
    """Periods longer than ``limit_us`` in the run's timing log."""
    import numpy as np

    f = run_dir / "timing.npz"
    if not f.exists():
        return -1
    log = np.load(f)["timing"]
    return int((log[1:, 2] > limit_us).sum())


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
