"""Does the friction compensator do harm? Compensator off vs on across the plant's friction family.

For each axis (elevation on the APG course, traverse on the sinus track, from
``examples/elevation_apg_friction.toml`` / ``examples/traverse_sinus_friction.toml``), each
friction law of the built-in plant (0 Coulomb/Karnopp, 1 Stribeck, 2 LuGre; laws 1 and 2 with a
breakaway 1.5 x the Coulomb level, else Stribeck is Coulomb), each friction level (in % of the
axis' maximum torque) and each condition (:data:`CONDITIONS`: the example's course at 10 and
40 km/h, the ISO 8608 terrain at 10 and 40 km/h, a current-loop lag, a gear backlash), the same
seed is run with the compensator off and with each compensator variant on (the traverse
sees no terrain, only the path's yaw: its ISO cells repeat its course cells). From the time the
compensator starts acting (the summary's ``friction_start_s``) to the end, 30 s windows slid by
5 s give the stabilization accuracy (eq. 3.26, :func:`controller.metrics.windowed_accuracy_mrad`
on the full-rate rate error) of each run, and per window the ratio on / off (the hull motion is
the same in both runs, so the ratio normalises out the course). A third run, ``fixed`` (the
matrix files' fixed PID row: Kp 5, Ki 0.5, nothing adaptive), takes the course out of the
compensated run's own accuracy for the convergence figures, as on the results page
(:func:`cosim.results.compensator_check`). Reported per cell:

- ``worst``: the largest window ratio on / off (the bound: never above 1.02);
- ``final``: the mean ratio on / off of the windows inside the run's last 60 s (a long run,
  ``--stop-time 300``, tells how final it is);
- ``r60``: the on-run's own accuracy (over the fixed run's) in the last window that ends within
  60 s of the start of acting, against its mean over the last 60 s (converged: at most 1.1);
- ``conv_s``: time from the start of acting to the end of the first window within 10 % of
  that final; 30 is the least;
- ``r60_effect``: the same for the ratio on / off, the compensator's effect (against
  ``final``): it converges where both runs adapt alike, as the own accuracy does not.

Variants (:data:`VARIANTS`): ``thesis`` (the example's compensator), ``guarded`` (the guard
on the network, reading 17), ``curve`` (the guard on the friction curve fitted by RLS,
reading 18), all in the tuner's loop. The default run is a short subset (Stribeck at 2 and
10 %, guarded, every condition, both axes: a few minutes on 2 cores); ``--full`` runs every
law, level, condition and variant.
Cells run in ``--jobs`` processes.

Usage: ``python benchmarks/friction_harm.py [--full] [--stop-time 150] [--axes elevation
traverse] [--laws 1] [--levels 2 10] [--conditions ...] [--variants guarded] [--jobs 2]
[--json out.json]``. Ends with one ``RESULT`` line per cell.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

# the bounds of the results page: final over the last FINAL_S, converged when a window that
# ends within CONVERGE_S of the start of acting is within CONVERGE_TOL of it
from cosim.results import CONVERGE_S, CONVERGE_TOL, FINAL_S

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = {"elevation": ROOT / "examples" / "elevation_apg_friction.toml",
            "traverse": ROOT / "examples" / "traverse_sinus_friction.toml"}
SUFFIX = {"elevation": "el", "traverse": "tr"}
MAX_TORQUE_NM = {"elevation": 10000.0, "traverse": 40000.0}  # docs/plant.md defaults
FAST = ["recording.plots=false", "recording.csv=false", "recording.mat=false",
        "recording.every=50"]
WINDOW_S = 30.0
SLIDE_S = 5.0
#: compensator variants: the [controller.<axis>] keys set on top of the example (the guard
#: judges on the identified model and assumes the RLS identifier, reading 17)
VARIANTS = {"off": {"friction.enabled": "false"}, "thesis": {},
            "fixed": {f"{k}.enabled": "false" for k in ("tuner", "ident", "emulator", "friction",
                                                          "design")}
            | {"pid.kp": "5.0", "pid.ki": "0.5", "pid.kd": "0.0"},
            "guarded": {"friction.guard": "true", "ident.algorithm": '"rls"'},
            # the guarded curve fitted by RLS through the identified model, on a model that
            # keeps the input's lasting effect (the matrix' ridge, reading 18)
            "curve": {"friction.guard": "true", "ident.algorithm": '"rls"',
                      "ident.rls_p0_high": "1.0", "friction.estimator": '"rls"',
                      "friction.guard_level": "2.0"}}
#: the scenario matrix's conditions and the drive family: plant parameters per axis suffix
#: (the lag and the backlash are estimates: a 5 ms current loop, 0.05 deg of backlash)
CONDITIONS = {
    "course10": {},
    "course40": {"speed_kmh": "40.0"},
    "iso10": {"terrain": "3"},
    "iso40": {"terrain": "3", "speed_kmh": "40.0"},
    "lag": {"current_loop_tau_{s}_s": "0.005"},
    "backlash": {"backlash_{s}_deg": "0.05"},
}
#: the default (short) subset and ``--full``
SHORT = {"laws": [1], "levels": [2.0, 10.0], "variants": ["guarded"],
         "conditions": list(CONDITIONS)}
FULL = {"laws": [0, 1, 2], "levels": [2.0, 4.0, 10.0, 25.0, 40.0],
        "variants": ["thesis", "guarded", "curve"], "conditions": list(CONDITIONS)}

__all__ = ["CONDITIONS", "VARIANTS", "cell_figures", "condition_overrides", "plant_overrides",
           "run_cell", "run_error", "variant_overrides", "window_accuracies"]


def plant_overrides(axis: str, law: int, level_pct: float) -> list[str]:
    """``--set`` entries for a friction law and level (% of the axis' maximum torque)."""
    s = SUFFIX[axis]
    out = [f"plant.parameters.friction_law_{s}={law}",
           f"plant.parameters.friction_{s}_nm={level_pct / 100.0 * MAX_TORQUE_NM[axis]!r}"]
    if law in (1, 2):
        out.append(f"plant.parameters.stiction_ratio_{s}=1.5")
    return out


def variant_overrides(axis: str, variant: str) -> list[str]:
    """``--set`` entries of one compensator variant of :data:`VARIANTS` for an axis."""
    return [f"controller.{axis}.{k}={v}" for k, v in VARIANTS[variant].items()]


def condition_overrides(axis: str, condition: str) -> list[str]:
    """``--set`` entries of one condition of :data:`CONDITIONS` for an axis."""
    return [f"plant.parameters.{k.format(s=SUFFIX[axis])}={v}"
            for k, v in CONDITIONS[condition].items()]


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


def window_accuracies(errs: list[np.ndarray], dt: float, start_s: float
                      ) -> tuple[np.ndarray, list[np.ndarray]]:
    """Window starts (s from ``start_s``) and each run's accuracy per window (mrad)."""
    from controller.metrics import windowed_accuracy_mrad

    end = min(e.size for e in errs) * dt
    starts = np.arange(start_s, end - WINDOW_S + 1e-9, SLIDE_S)
    spans = [(a, a + WINDOW_S) for a in starts]
    return starts - start_s, [windowed_accuracy_mrad(e, dt, spans) for e in errs]


def cell_figures(err_on, err_off, err_fixed, dt, start_s) -> dict:
    """worst / final window ratio of one on-run against its off-run, and its convergence
    (``r60``, ``conv_s``: NaN without the fixed run, ``err_fixed`` None)."""
    if start_s is None:
        return {"start_s": None, "worst": float("nan"), "final": float("nan"),
                "r60": float("nan"), "r60_effect": float("nan"), "conv_s": float("nan")}
    rel, accs = window_accuracies([err_on, err_off, *([] if err_fixed is None else [err_fixed])],
                                  dt, start_s)
    on, off = accs[:2]
    ends = rel + WINDOW_S
    last = rel >= ends[-1] - FINAL_S - 1e-9  # the windows inside the run's last FINAL_S
    r = on / off
    own = on / accs[2] if err_fixed is not None else np.full(r.size, np.nan)  # the course out
    own = own / own[last].mean()
    within = np.flatnonzero(own <= 1.0 + CONVERGE_TOL)
    at60 = np.flatnonzero(ends <= CONVERGE_S + 1e-9)
    return {"start_s": start_s, "worst": float(r.max()), "final": float(r[last].mean()),
            "r60": float(own[at60[-1]]) if at60.size else float("nan"),
            "r60_effect": float(r[at60[-1]] / r[last].mean()) if at60.size else float("nan"),
            "conv_s": float(ends[within[0]]) if within.size else float("nan"),
            "off_mrad": float(off[-1]), "on_mrad": float(on[-1])}


def run_cell(axis: str, law: int, level: float, condition: str, variants: list[str],
             stop_time: float, extra: list[str]) -> list[dict]:
    """The off run and each variant of one cell; one row of figures per variant."""
    base = plant_overrides(axis, law, level) + condition_overrides(axis, condition) + extra
    rows = []
    with tempfile.TemporaryDirectory(prefix="friction_harm_") as tmp:
        def run(variant):
            return run_error(axis, base + variant_overrides(axis, variant), stop_time,
                             Path(tmp) / variant)

        err_off, dt, _ = run("off")
        err_fixed, _, _ = run("fixed")
        for variant in variants:
            err_on, _, start = run(variant)
            rows.append({"axis": axis, "law": law, "level_pct": level, "condition": condition,
                         "variant": variant,
                         **cell_figures(err_on, err_off, err_fixed, dt, start)})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--full", action="store_true", help="every law, level, condition, variant")
    ap.add_argument("--stop-time", type=float, default=150.0)
    ap.add_argument("--axes", nargs="+", default=list(EXAMPLES), choices=list(EXAMPLES))
    ap.add_argument("--laws", nargs="+", type=int, default=None)
    ap.add_argument("--levels", nargs="+", type=float, default=None)
    ap.add_argument("--conditions", nargs="+", default=None, choices=list(CONDITIONS))
    ap.add_argument("--variants", nargs="+", default=None,
                    choices=[v for v in VARIANTS if v not in ("off", "fixed")])
    ap.add_argument("--set", action="append", default=[], help="extra --set for every run")
    ap.add_argument("--jobs", type=int, default=2, help="cells run in parallel")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here")
    args = ap.parse_args(argv)
    sel = FULL if args.full else SHORT
    pick = {k: getattr(args, k) if getattr(args, k) is not None else v for k, v in sel.items()}

    cells = [(axis, law, level, cond) for axis in args.axes for law in pick["laws"]
             for level in pick["levels"] for cond in pick["conditions"]]
    rows = []
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futures = [pool.submit(run_cell, *cell, pick["variants"], args.stop_time, args.set)
                   for cell in cells]
        for fut in futures:
            for row in fut.result():
                rows.append(row)
                print(f"RESULT axis={row['axis']} law={row['law']} level={row['level_pct']:g}% "
                      f"condition={row['condition']} variant={row['variant']} "
                      f"start={row['start_s']} worst={row['worst']:.3f} "
                      f"final={row['final']:.3f} r60={row['r60']:.3f} conv={row['conv_s']:.0f}s "
                      f"r60_effect={row['r60_effect']:.3f} "
                      f"off={row.get('off_mrad', 0):.4f} on={row.get('on_mrad', 0):.4f}",
                      flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
