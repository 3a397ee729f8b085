"""Speed of ``cosim run`` on the full two-axis scenario (all networks on), with its split.

Runs ``examples/two_axis_friction.toml`` (both axes: neural PID tuner, LMS identifier and
emulator, friction compensator; built-in FMI 2.0 plant; ``--config`` for another scenario, e.g.
the elevation example) for a fixed simulated time and prints:

1. the whole run as ``cosim run`` does it (recording as configured; exports and plots are timed
   separately because they do not scale with the loop): wall time and real-time factor;
2. the split per period from the run's own timers: controller (timed around
   ``controller.step``), FMU + recording (the compiled glue call) and the loop; the FMU alone is
   the same run with the recorder detached (set inputs + doStep + get outputs + gather), the
   recording's marginal cost (sample copy and flushes) is measured apart;
3. the FMU alone: the master with a null controller, next to ``fmpy.simulate_fmu`` stepping the
   same FMU with the same step, so the master's overhead is a ratio measured in one run.
4. the live page's cost (docs/live.md): the same run with ``--live`` and a page connected from
   another process (:func:`cosim.live.probe.run_with_page`), next to the run without it,
   interleaved; ``--live-repeat 0`` skips it.

Each measurement is repeated (``--repeat``, default 2) and the fastest kept: the machine is
shared, and interference only ever adds time. Usage: ``python benchmarks/run_speed.py
[--stop-time 350] [--every N] [--repeat 2]``. Ends with ``RESULT`` lines.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "two_axis_friction.toml"


class NullController:
    """Zero commands, no signals: isolates the FMU and the master's glue."""

    def __init__(self, axes):
        self._sig = np.zeros((len(axes), 1))
        self.signals = [self._sig[i] for i in range(len(axes))]
        self.signal_names = {a: ("u",) for a in axes}
        self._u = np.zeros(len(axes))

    def step(self, meas):
        return self._u

    def set_option(self, axis, name, value):
        pass


def _master(prep, ctrl, with_recorder: bool, run_dir: Path | None):
    from cosim.recording import Recorder
    from cosim.run_dir import select_columns
    from cosim.scenario import make_master

    rec = prep.scenario.recording
    rate = prep.scenario.simulation.rate_hz
    m = make_master(prep, ctrl)
    if with_recorder:
        m.select(select_columns(m.column_names, rec.signals))
        m.attach(Recorder(run_dir, m.recorded_names, chunk_rows=max(1, int(rate / rec.every)),
                          sample_dt=rec.every / rate))
    return m


def _recording_cost_us(cfg, run_dir: Path, reps: int = 200000) -> float:
    """Per-period cost of recording: sample copy (record=True minus False) and flushes."""
    from cosim import fastpath, scenario

    prep = scenario.prepare(cfg)
    try:
        ctrl = scenario.make_controller(prep)
        m = _master(prep, ctrl, True, run_dir)
        rec = m.recorder
        ix = m.layout.int_layout(m.record_columns)
        sig, _ = m._signal_matrix()
        ts = np.zeros((2, 2 * len(prep.axes)))
        u = np.zeros(len(prep.axes))
        frame, buf, chunk = m.frame, rec.buf, rec.chunk_rows
        cost = {}
        for flag in (False, True, False, True):
            t0 = time.perf_counter()
            for i in range(reps):
                fastpath.store_sample(frame, ts, ix, m.fs, u, buf, sig, 0, i % chunk, 0.0, flag)
            cost[flag] = min(cost.get(flag, 1e9), time.perf_counter() - t0)
        copy_us = max(0.0, cost[True] - cost[False]) / reps * 1e6
        nflush = 50
        t0 = time.perf_counter()
        for _ in range(nflush):
            rec.row = chunk
            rec.flush()
        flush_us = (time.perf_counter() - t0) / nflush / chunk * 1e6
        rec.close()
    finally:
        prep.close()
    return (copy_us + flush_us) / cfg.recording.every


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=EXAMPLE,
                    help="scenario (default examples/two_axis_friction.toml; e.g. "
                    "examples/elevation_apg_friction.toml for one axis)")
    ap.add_argument("--stop-time", type=float, default=350.0)
    ap.add_argument("--every", type=int, default=None, help="override recording.every")
    ap.add_argument("--repeat", type=int, default=2,
                    help="repeat each measurement, keep the fastest (shared machine)")
    ap.add_argument("--fmpy-time", type=float, default=30.0,
                    help="simulated seconds for fmpy.simulate_fmu (slower; per-step figures)")
    ap.add_argument("--live-repeat", type=int, default=None,
                    help="pairs of runs with and without the live page (default --repeat)")
    args = ap.parse_args()

    from cosim import config, scenario
    from cosim.recording import export_csv, export_mat

    sets = ["recording.plots=false", "recording.csv=false", "recording.mat=false"]
    if args.every:
        sets.append(f"recording.every={args.every}")
    cfg = config.load(args.config, sets, args.stop_time)
    n = cfg.simulation.n_steps
    every = cfg.recording.every
    tmp = Path(tempfile.mkdtemp(prefix="cosim-speed-"))

    # warm-up: JIT caches, FMU build, imports (not timed)
    warm = config.load(args.config, sets, 1.0)
    scenario.run(warm, tmp / "warm", progress=False)

    # 1. the run as cosim run does it (best of --repeat: the machine is shared)
    best = None
    for i in range(args.repeat):
        t0 = time.perf_counter()
        o = scenario.run(cfg, tmp / f"run{i}", progress=False)
        w = time.perf_counter() - t0
        if best is None or o.summary["timing"]["wall_s"] < best[0].summary["timing"]["wall_s"]:
            best = (o, w)
    out, wall_total = best
    s = out.summary
    loop_wall = s["timing"]["wall_s"]
    rtf = s["simulated_s"] / loop_wall
    t1 = time.perf_counter()
    export_csv(out.run_dir)
    t_csv = time.perf_counter() - t1
    t1 = time.perf_counter()
    export_mat(out.run_dir)
    t_mat = time.perf_counter() - t1
    t1 = time.perf_counter()
    from cosim.plots import plot_run

    nplots = len(plot_run(out.run_dir))
    t_plots = time.perf_counter() - t1

    # 2. the same run without the recorder -> FMU cost; difference -> recording cost
    r_norec = None
    for _ in range(args.repeat):
        prep = scenario.prepare(cfg)
        m = _master(prep, scenario.make_controller(prep), False, None)
        r = m.run()
        if r_norec is None or r.wall_s < r_norec.wall_s:
            r_norec = r
    per = 1e6 / n
    # split from the run's own timers (the same periods, so load changes cannot skew it)
    ctrl_us = s["timing"]["controller_s"] * per
    glue_us = (s["timing"]["plant_s"] + s["timing"]["recording_s"]) * per
    step_us = loop_wall * per
    other_us = max(0.0, step_us - ctrl_us - glue_us)
    # FMU without the recorder (a second run)
    fmu_us = r_norec.timing["plant_s"] * per
    # recording: marginal cost of the sample copy in the compiled glue plus the flushes,
    # measured directly (a difference of two runs drowns in the load of a shared machine)
    rec_us = _recording_cost_us(cfg, tmp / "rec")

    # 3. the FMU alone: master with a null controller vs fmpy.simulate_fmu, same step
    r_null = None
    for _ in range(args.repeat):
        prep = scenario.prepare(cfg)
        m = _master(prep, NullController(prep.axes), False, None)
        r = m.run()
        if r_null is None or r.wall_s < r_null.wall_s:
            r_null = r
    master_fmu_us = r_null.wall_s * per

    from fmpy import simulate_fmu

    from fmu_plants.build import ensure_built

    fmu = str(ensure_built(2))
    params = cfg.plant.parameters
    tf = args.fmpy_time
    t1 = time.perf_counter()
    simulate_fmu(fmu, fmi_type="CoSimulation", stop_time=tf, step_size=1e-3,
                 output_interval=1e-3, start_values=params, output=list(prep.wiring.outputs))
    fmpy_wall = time.perf_counter() - t1
    fmpy_us = fmpy_wall / (tf * 1e3) * 1e6

    print(f"scenario: {args.config.name}, axes {', '.join(prep.axes)}, {args.stop_time:g} s "
          f"simulated at {cfg.simulation.rate_hz:g} Hz ({n} periods), recording every "
          f"{every} period(s)")
    print(f"whole run (cosim run loop, best of {args.repeat}): {loop_wall:6.2f} s wall, RTF "
          f"{rtf:6.1f}, {step_us:6.2f} us/period")
    print(f"  incl. set-up and summary:      {wall_total:8.2f} s")
    print(f"  exports: csv {t_csv:.2f} s, mat {t_mat:.2f} s; {nplots} plots {t_plots:.2f} s")
    print("split per period (timers of the run):")
    print(f"  controller (step, {len(prep.axes)} axes)      {ctrl_us:6.2f} us")
    print(f"  FMU + recording (compiled)     {glue_us:6.2f} us")
    print(f"    of which FMU (set + doStep + get, run without recorder) {fmu_us:6.2f} us")
    print(f"    of which recording (sample copy + flush, measured apart) {rec_us:6.2f} us")
    print(f"  loop, events, timers           {other_us:6.2f} us")
    print("FMU alone:")
    print(f"  master, null controller        {master_fmu_us:6.2f} us/period "
          f"(RTF {1e3 / master_fmu_us:7.1f})")
    print(f"  fmpy.simulate_fmu, same step   {fmpy_us:6.2f} us/period "
          f"(RTF {1e3 / fmpy_us:7.1f}, {tf:g} s simulated)")
    print(f"  ratio master / simulate_fmu    {master_fmu_us / fmpy_us:6.3f}")
    print(f"RESULT real_time_factor={rtf:.1f} x")
    print(f"RESULT run_wall_s={loop_wall:.2f} s")
    print(f"RESULT period_us={step_us:.2f} us")
    print(f"RESULT controller_us={ctrl_us:.2f} us")
    print(f"RESULT fmu_and_recording_us={glue_us:.2f} us")
    print(f"RESULT fmu_us={fmu_us:.2f} us")
    print(f"RESULT recording_us={rec_us:.2f} us")
    print(f"RESULT master_fmu_only_us={master_fmu_us:.2f} us")
    print(f"RESULT simulate_fmu_us={fmpy_us:.2f} us")
    print(f"RESULT master_over_simulate_fmu={master_fmu_us / fmpy_us:.3f} ratio")
    live_pairs = args.repeat if args.live_repeat is None else args.live_repeat
    if live_pairs > 0:
        live_page_cost(cfg, tmp, live_pairs)


class _LoopClock:
    """A monitor that only reads the loop thread's CPU clock at the first and last period."""

    every = 1 << 62

    def start(self, master) -> None:
        self.loop_cpu_s = -time.thread_time()

    def exchange(self, k, t, frame, signals):
        return ()

    def finish(self, result) -> None:
        self.loop_cpu_s += time.thread_time()


def live_page_cost(cfg, tmp: Path, pairs: int) -> None:
    """The run without the live page and with it and a reading page connected, interleaved
    (best of ``pairs`` each): the real-time factors, and the loop thread's CPU time per
    period, which other load on the machine does not inflate."""
    from cosim import scenario
    from cosim.live.probe import run_with_page

    wall: dict[str, float] = {}
    cpu: dict[str, float] = {}
    rows = 0
    for i in range(pairs):
        clock = _LoopClock()
        o = scenario.run(cfg, tmp / f"nolive{i}", progress=False, monitor=clock)
        wall["none"] = min(wall.get("none", 1e9), o.summary["timing"]["wall_s"])
        cpu["none"] = min(cpu.get("none", 1e9), clock.loop_cpu_s / o.result.steps)
        o, counts = run_with_page(cfg, tmp / f"live{i}")
        wall["page"] = min(wall.get("page", 1e9), o.summary["timing"]["wall_s"])
        cpu["page"] = min(cpu.get("page", 1e9), counts["loop_cpu_s"] / o.result.steps)
        rows = max(rows, counts.get("data_rows", 0))
    sim = cfg.simulation.stop_time_s
    rtf_none, rtf_page = sim / wall["none"], sim / wall["page"]
    us_none, us_page = cpu["none"] * 1e6, cpu["page"] * 1e6
    print(f"live page (best of {pairs}): RTF without {rtf_none:6.1f}, with a page connected "
          f"{rtf_page:6.1f} (ratio {rtf_page / rtf_none:.3f}); loop CPU per period "
          f"{us_none:.2f} us without, {us_page:.2f} us with (ratio {us_page / us_none:.3f}); "
          f"the page received {rows} rows")
    print(f"RESULT live_rtf_without={rtf_none:.1f} x")
    print(f"RESULT live_rtf_with_page={rtf_page:.1f} x")
    print(f"RESULT live_rtf_ratio={rtf_page / rtf_none:.3f} ratio")
    print(f"RESULT live_loop_cpu_us_without={us_none:.3f} us")
    print(f"RESULT live_loop_cpu_us_with_page={us_page:.3f} us")
    print(f"RESULT live_loop_cpu_ratio={us_page / us_none:.3f} ratio")

if __name__ == "__main__":
    main()
