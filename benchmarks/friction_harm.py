"""Does the friction compensator do harm? Compensator off vs on across the plant's friction family.

For each axis (elevation on the APG course, traverse on the sinus track, both at 10 km/h, from
``examples/elevation_apg_friction.toml`` / ``examples/traverse_sinus_friction.toml``), each
friction law of the built-in plant (0 Coulomb/Karnopp, 1 Stribeck, 2 LuGre; laws 1 and 2 with a
breakaway 1.5 x the Coulomb level, else Stribeck is Coulomb) and each friction level (in % of
the axis' maximum torque), the same seed is run with the compensator off and with each
compensator variant on. From the time the compensator starts acting (the summary's
``friction_start_s``) to the end, 30 s windows slid by 5 s give the stabilization accuracy
(eq. 3.26, :func:`controller.metrics.windowed_accuracy_mrad` on the full-rate rate error) of
each run, and per window the ratio on / off (the hull motion is the same in both runs, so the
ratio normalises out the course). Reported per cell:

- ``worst``: the largest window ratio (issue: never above 1.02);
- ``final``: the ratio of the last window;
- ``conv_s``: time from the start of acting to the end of the first window from which every
  later window's ratio is within 10 % of ``final`` (issue: at most 60 s); 30 is the least.

Usage: ``python benchmarks/friction_harm.py [--stop-time 150] [--axes elevation traverse]
[--laws 0 1 2] [--levels 2 4 10 25 40] [--variants thesis guarded] [--json out.json]``.
Ends with one ``RESULT`` line per cell.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = {"elevation": ROOT / "examples" / "elevation_apg_friction.toml",
            "traverse": ROOT / "examples" / "traverse_sinus_friction.toml"}
SUFFIX = {"elevation": "el", "traverse": "tr"}
MAX_TORQUE_NM = {"elevation": 10000.0, "traverse": 40000.0}  # docs/plant.md defaults
FAST = ["recording.plots=false", "recording.csv=false", "recording.mat=false",
        "recording.every=50"]
WINDOW_S = 30.0
SLIDE_S = 5.0
#: compensator variants: the [controller.<axis>.friction] keys set on top of the example
VARIANTS = {"off": {"enabled": "false"}, "thesis": {}, "guarded": {"guard": "true"}}

__all__ = ["cell_figures", "plant_overrides", "run_error", "window_ratios"]


def plant_overrides(axis: str, law: int, level_pct: float) -> list[str]:
    """``--set`` entries for a friction law and level (% of the axis' maximum torque)."""
    s = SUFFIX[axis]
    out = [f"plant.parameters.friction_law_{s}={law}",
           f"plant.parameters.friction_{s}_nm={level_pct / 100.0 * MAX_TORQUE_NM[axis]!r}"]
    if law in (1, 2):
        out.append(f"plant.parameters.stiction_ratio_{s}=1.5")
    return out


def run_error(axis: str, overrides: list[str], stop_time: float, out_dir: Path
              ) -> tuple[np.ndarray, float, float | None]:
    """Run one scenario; returns (full-rate rate error, dt, friction_start_s)."""
    from cosim import config, scenario

    sc = config.load(EXAMPLES[axis], FAST + overrides, stop_time=stop_time)
    out = scenario.run(sc, out_dir, progress=False, replace=True)
    if out.exit_code != 0:
        raise RuntimeError(f"run {overrides} ended with exit code {out.exit_code}")
    i = list(out.summary["axes"]).index(axis)
    err = out.result.command[:, i] - out.result.gyro[:, i]
    return err, sc.simulation.h, out.summary["axes"][axis]["friction_start_s"]


def window_ratios(err_on: np.ndarray, err_off: np.ndarray, dt: float, start_s: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Window starts (s from ``start_s``), accuracy on / off per window (mrad)."""
    from controller.metrics import windowed_accuracy_mrad

    end = min(err_on.size, err_off.size) * dt
    starts = np.arange(start_s, end - WINDOW_S + 1e-9, SLIDE_S)
    spans = [(a, a + WINDOW_S) for a in starts]
    return (starts - start_s, windowed_accuracy_mrad(err_on, dt, spans),
            windowed_accuracy_mrad(err_off, dt, spans))


def cell_figures(err_on, err_off, dt, start_s) -> dict:
    """worst / final window ratio and the convergence time of one on-run against its off-run."""
    if start_s is None:
        return {"start_s": None, "worst": float("nan"), "final": float("nan"),
                "conv_s": float("nan")}
    rel, on, off = window_ratios(err_on, err_off, dt, start_s)
    r = on / off
    final = r[-1]
    ok = r <= 1.1 * final
    # the first window from which every later one is within 10 % of the final ratio
    bad = np.flatnonzero(~ok)
    first = bad[-1] + 1 if bad.size else 0
    return {"start_s": start_s, "worst": float(r.max()), "final": float(final),
            "conv_s": float(rel[first] + WINDOW_S),
            "off_mrad": float(off[-1]), "on_mrad": float(on[-1])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stop-time", type=float, default=150.0)
    ap.add_argument("--axes", nargs="+", default=list(EXAMPLES), choices=list(EXAMPLES))
    ap.add_argument("--laws", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--levels", nargs="+", type=float, default=[2, 4, 10, 25, 40])
    ap.add_argument("--variants", nargs="+", default=["thesis", "guarded"],
                    choices=[v for v in VARIANTS if v != "off"])
    ap.add_argument("--set", action="append", default=[], help="extra --set for every run")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = ap.parse_args(argv)

    rows = []
    with tempfile.TemporaryDirectory(prefix="friction_harm_") as tmp:
        for axis in args.axes:
            for law in args.laws:
                for level in args.levels:
                    base = plant_overrides(axis, law, level) + list(args.set)

                    def run(variant, axis=axis, base=base):
                        keys = [f"controller.{axis}.friction.{k}={v}"
                                for k, v in VARIANTS[variant].items()]
                        return run_error(axis, base + keys, args.stop_time,
                                         Path(tmp) / variant)

                    err_off, dt, _ = run("off")
                    for variant in args.variants:
                        err_on, _, start = run(variant)
                        fig = cell_figures(err_on, err_off, dt, start)
                        row = {"axis": axis, "law": law, "level_pct": level,
                               "variant": variant, **fig}
                        rows.append(row)
                        print(f"RESULT axis={axis} law={law} level={level:g}% "
                              f"variant={variant} start={fig['start_s']} "
                              f"worst={fig['worst']:.3f} final={fig['final']:.3f} "
                              f"conv={fig['conv_s']:.0f}s off={fig.get('off_mrad', 0):.4f} "
                              f"on={fig.get('on_mrad', 0):.4f}", flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
