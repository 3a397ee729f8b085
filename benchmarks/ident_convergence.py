"""Does each axis' identifier reach the plant within 10 % at the crossover, and how fast?

Runs the scenario matrix of the identifier target (docs/controller.md, reading 16): friction
law {Coulomb, Stribeck, LuGre} x level {4, 10, 25 % of the maximum torque} x {elevation on the
APG course (``examples/elevation_apg_friction.toml``), traverse on the sinus track
(``examples/traverse_sinus_friction.toml``)} x {10, 40 km/h}, and both axes on the ISO 8608
terrain (``terrain = 3``, default friction) at 10 / 40 km/h; every run ``--stop-time`` s (60)
with ``ident.algorithm`` set to ``--algorithm`` (``rls``). Per run it prints the time from which
the identified model stays within ``--tol`` (10 %) of the reference at the loop's crossover
(:func:`cosim.analysis.model_fit.fit_along`, checked every second) and the gain / phase error at
the end. Reference: the documented linearization ``Tmax / (J s + c)`` from the FMU's values, or
with ``--measure`` the response measured on the FMU at the run's parameters (multisine,
``cosim identify``'s experiment; about 10 s more per run).

Usage: ``python benchmarks/ident_convergence.py [--algorithm rls|nlms|lms] [--stop-time 60]
[--tol 0.1] [--measure] [--only SUBSTRING] [--ident KEY=VALUE ...]`` (``--ident`` sets
``controller.AXIS.ident.KEY``, e.g. ``rls_p0_high=1e8`` for the uniform prior). Ends with
``RESULT`` lines.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
AXES = {  # axis: (example, plant suffix, maximum torque in N m, track)
    "elevation": ("elevation_apg_friction.toml", "el", 10000.0, "APG"),
    "traverse": ("traverse_sinus_friction.toml", "tr", 40000.0, "sinus"),
}
LAWS = {"coulomb": 0, "stribeck": 1, "lugre": 2}
LEVELS = (0.04, 0.10, 0.25)
SPEEDS = (10.0, 40.0)


def scenarios():
    """``(name, axis, overrides)`` for every cell of the matrix."""
    for axis, (_, sfx, tmax, track) in AXES.items():
        for law, code in LAWS.items():
            for level in LEVELS:
                for v in SPEEDS:
                    yield (f"{axis}/{track}/{law}/{level:.0%}/{v:g}kmh", axis,
                           [f"plant.parameters.friction_law_{sfx}={code}",
                            f"plant.parameters.friction_{sfx}_nm={level * tmax:g}",
                            f"plant.parameters.speed_kmh={v:g}"])
    for axis in AXES:
        for v in SPEEDS:
            yield (f"{axis}/ISO8608/coulomb/10%/{v:g}kmh", axis,
                   ["plant.parameters.terrain=3", f"plant.parameters.speed_kmh={v:g}"])


def run_one(axis, overrides, args, out: Path) -> dict:
    from cosim import config, scenario
    from cosim.analysis.model_fit import fit_along
    from cosim.analysis.report import documented_for_run, measure_for_run
    from cosim.analysis.run import axis_data
    from cosim.recording import load_run

    sets = list(overrides) + [f'controller.{axis}.ident.algorithm="{args.algorithm}"',
                              "recording.every=10"]
    sets += [f"controller.{axis}.ident.{kv}" for kv in args.ident]
    sc = config.load(ROOT / "examples" / AXES[axis][0], sets, stop_time=args.stop_time)
    outcome = scenario.run(sc, out, progress=False, plots=False)
    if outcome.exit_code != 0:
        raise RuntimeError(f"run ended with exit code {outcome.exit_code}")
    run = load_run(out)
    ad = axis_data(run, axis)
    if args.measure:
        exp, _, _ = measure_for_run(run, axis)
        ref = exp.frd
    else:
        _, ref = documented_for_run(run, axis)
    fa = fit_along(ad, ref, every_s=1.0, tol=args.tol)
    flags = int(run.signals[f"{axis}.health_flags"][-1])
    return {"t_conv": fa["t_converged"], "gain": fa["gain_err"][-1],
            "phase": fa["phase_err_deg"][-1], "rel": fa["rel_err"][-1],
            "wc": fa["omega_c"][-1], "flags": flags}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algorithm", default="rls", choices=("lms", "nlms", "rls"))
    ap.add_argument("--stop-time", type=float, default=60.0)
    ap.add_argument("--tol", type=float, default=0.10)
    ap.add_argument("--measure", action="store_true")
    ap.add_argument("--only", default="", help="run only the scenarios whose name has this")
    ap.add_argument("--ident", action="append", default=[], metavar="KEY=VALUE",
                    help="set controller.AXIS.ident.KEY in every run (repeatable)")
    args = ap.parse_args(argv)
    rows = []
    t0 = time.perf_counter()
    print(f"{'scenario':40s} {'t_conv [s]':>10s} {'gain err':>9s} {'phase err':>10s} "
          f"{'w_c [rad/s]':>11s} flags")
    with tempfile.TemporaryDirectory(prefix="ident_conv_") as tmp:
        for i, (name, axis, ov) in enumerate(s for s in scenarios() if args.only in s[0]):
            try:
                r = run_one(axis, ov, args, Path(tmp) / f"{i:03d}")
            except Exception as exc:  # noqa: BLE001 - a failed cell is reported, not fatal
                print(f"{name:40s} failed: {exc}")
                r = {"t_conv": math.nan, "gain": math.nan, "phase": math.nan,
                     "rel": math.nan, "wc": math.nan, "flags": -1}
            rows.append((name, axis, r))
            tc = "never" if not math.isfinite(r["t_conv"]) else f"{r['t_conv']:.0f}"
            print(f"{name:40s} {tc:>10s} {r['gain']:+9.1%} {r['phase']:+9.2f}° "
                  f"{r['wc']:11.1f} {r['flags']}", flush=True)
    wall = time.perf_counter() - t0
    for axis in AXES:
        sel = [r for _, a, r in rows if a == axis]
        if not sel:
            continue
        ok = [math.isfinite(r["t_conv"]) and r["t_conv"] <= args.stop_time
              and r["rel"] <= args.tol for r in sel]
        tconv = np.array([r["t_conv"] for r in sel])
        print(f"RESULT ident_{args.algorithm}_{axis}_cells_within={sum(ok)} of {len(sel)}")
        print(f"RESULT ident_{args.algorithm}_{axis}_t_conv_max="
              f"{np.max(tconv) if np.all(np.isfinite(tconv)) else math.inf:.0f} s")
        print(f"RESULT ident_{args.algorithm}_{axis}_gain_err_max="
              f"{np.nanmax([abs(r['gain']) for r in sel]) * 100:.2f} %")
        print(f"RESULT ident_{args.algorithm}_{axis}_phase_err_max="
              f"{np.nanmax([abs(r['phase']) for r in sel]):.2f} deg")
    print(f"RESULT ident_{args.algorithm}_matrix_wall={wall:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
