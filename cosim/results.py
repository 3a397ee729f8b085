"""The results page's figures: the scenario matrix, the thesis' claims and chapter 3's studies.

:func:`run_all` runs every part the page needs into one directory: the best-fixed-PID search
first (``examples/sweep_pid_<axis>.toml``), whose best gains per scenario go into the matrix's
``pid`` row as ``when`` tables, then the matrix (``examples/sweep_matrix_<axis>.toml``), the
design-study sweeps and the single runs behind the thesis' claims (a sweep of named runs, so
they too go to the local pool or a Dask cluster). :func:`collect` reads such a directory back
into plain tables; :mod:`cosim.results_page` writes them as markdown and figures. Every figure
comes from the runs' summaries and time series; the thesis' own values are quoted beside them
with the section they come from.

Why this module is long: it is the one place that knows what each part of the page is (file,
metric, thesis value) and how its figure is computed; each computation is a short function.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import ConfigError
from cosim.sweep import SUMMARY_FILE, Sweep, Variant, load_sweep, run_sweep

__all__ = [
    "EXAMPLES", "SWEEPS", "FROZEN_PARTS", "CLAIM_RUNS", "INDEX_FILE", "stats",
    "group_stats", "best_by", "apply_best_pid", "part_source", "frozen_sweep", "claims_sweep",
    "run_all", "collect", "verdict_value", "verdict_effect",
    "estimate_levels", "settling_time", "friction_figures", "matrix_tables", "hull_rate_growth",
    "window_series", "compensator_check", "compensator_checks",
]

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
#: part -> sweep file in examples/ (the PID searches run before their matrices)
SWEEPS = {
    "pid_elevation": "sweep_pid_elevation.toml",
    "pid_traverse": "sweep_pid_traverse.toml",
    "matrix_elevation": "sweep_matrix_elevation.toml",
    "matrix_traverse": "sweep_matrix_traverse.toml",
    "tuner_neurons": "sweep_tuner_neurons_eta.toml",
    "tuner_eta_alpha": "sweep_tuner_eta_alpha.toml",
    "ident_eta_alpha": "sweep_ident_eta_alpha.toml",
    "friction_eta_alpha": "sweep_friction_eta_alpha.toml",
    "friction_neurons": "sweep_friction_neurons.toml",
}
#: the single runs behind the claims: name -> (example, overrides); names ending in ``_tr``
#: are traverse runs, the others elevation runs
CLAIM_RUNS: dict[str, tuple[str, list[str]]] = {
    "tuner_el": ("elevation_apg_tuner.toml", []),
    "tuner_tr": ("traverse_sinus_tuner.toml", []),
    "friction_el": ("elevation_apg_friction.toml", []),
    "friction_tr": ("traverse_sinus_friction.toml", []),
    "speed_apg": ("speed_steps.toml", []),
    "speed_apg_frozen": ("speed_steps.toml", ["controller.freeze_gains_at_s=150"]),
    "speed_iso": ("speed_steps.toml", ["plant.parameters.terrain=3"]),
    "speed_iso_frozen": ("speed_steps.toml", ["plant.parameters.terrain=3",
                                              "controller.freeze_gains_at_s=150"]),
    "inertia": ("inertia_increase.toml", []),
    "inertia_frozen": ("inertia_increase.toml", ["controller.freeze_gains_at_s=100"]),
    "friction_down": ("friction_decrease.toml", []),
    "friction_up": ("friction_increase.toml", []),
    "design_el": ("elevation_apg_design.toml", []),
    "design_el_noise": ("elevation_apg_design.toml",
                        ["plant.parameters.gyro_noise_sigma_dps=0.14"]),
}
#: the frozen replays of the convergence check: part -> (its matrix part, what is frozen)
FROZEN_PARTS = {"frozen_elevation": ("matrix_elevation", "axis"),
                "frozen_traverse": ("matrix_traverse", "axis"),
                "frozen_friction_elevation": ("matrix_elevation", "friction"),
                "frozen_friction_traverse": ("matrix_traverse", "friction")}
#: the controller rows that run on the best fixed PID's gains
PID_ROWS = ("pid", "dob")
INDEX_FILE = "results.json"


# ------------------------------------------------------------------------------ statistics

def stats(values: Iterable[float]) -> dict[str, float]:
    """Mean, spread (sample standard deviation; 0 for one value) and count of the finite
    values; ``n_bad`` counts the others (failed or non-finite runs)."""
    vals = [float(v) for v in values]
    ok = [v for v in vals if math.isfinite(v)]
    mean = float(np.mean(ok)) if ok else math.nan
    sd = float(np.std(ok, ddof=1)) if len(ok) > 1 else (0.0 if ok else math.nan)
    return {"mean": mean, "sd": sd, "n": len(ok), "n_bad": len(vals) - len(ok)}


def _value(row: dict) -> float:
    v = float(row.get("metric_mrad", math.nan))
    return v if row.get("status") == "completed" else math.nan


def group_stats(rows: list[dict], keys: list[str],
                value: Callable[[dict], float] = _value) -> dict[tuple, dict[str, float]]:
    """:func:`stats` of ``value(row)`` per combination of ``keys`` (first-seen order)."""
    groups: dict[tuple, list[float]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(value(r))
    return {k: stats(v) for k, v in groups.items()}


def best_by(result: dict, group: str | None, keys: list[str]) -> dict[Any, dict]:
    """Per value of the ``group`` column (or once, for ``None``): the ``keys`` values with the
    lowest mean metric among points where every trial completed; ``mean`` holds that mean."""
    groups = [group] if group else []
    cells = group_stats(result["rows"], [*groups, *keys])
    best: dict[Any, dict] = {}
    for cell, s in cells.items():
        g = cell[0] if group else None
        if s["n_bad"] or not math.isfinite(s["mean"]):
            continue
        if g not in best or s["mean"] < best[g]["mean"]:
            best[g] = {**dict(zip(keys, cell[len(groups):], strict=True)), "mean": s["mean"]}
    return best


def apply_best_pid(matrix: Sweep, best: dict[str, dict]) -> None:
    """Give the matrix's PID rows each scenario's best gains (``when`` tables)."""
    rows = [v for n, v in matrix.variants.get("controller", {}).items() if n in PID_ROWS]
    scenarios = matrix.variants.get("scenario", {})
    for name in scenarios:
        if name not in best:
            raise ConfigError(f"variants.scenario.{name}", "has no best fixed PID: the PID "
                              "search has no stable point for this scenario (or no such "
                              "scenario variant)")
        gains = {k: v for k, v in best[name].items() if k != "mean"}
        for row in rows:
            row.when[("scenario", name)] = gains


def part_source(part: str) -> str:
    """Where a part of the page comes from, for its header."""
    if part in SWEEPS:
        return f"examples/{SWEEPS[part]}"
    if part in FROZEN_PARTS:
        matrix, scope = FROZEN_PARTS[part]
        what = "frozen" if scope == "axis" else "compensation frozen"
        return f"examples/{SWEEPS[matrix]}, {what} {CONVERGE_S:g} s after its start"
    return "cosim/results.py, CLAIM_RUNS"


def frozen_sweep(matrix: Sweep, scope: str = "axis") -> Sweep:
    """The matrix's rows with a compensator (the first of each of ``COMPENSATOR_PAIRS``)
    frozen ``CONVERGE_S`` after the compensator starts (``controller.freeze_after_friction_s``,
    cosim.freeze_timer): the whole axis (``scope = "axis"``) or only its compensation
    (``"friction"``). Each run repeats its matrix run (the same seed) to that time, then holds
    what it has learned."""
    rows = {n: v for n, v in matrix.variants.get("controller", {}).items()
            if n in {w for w, _ in COMPENSATOR_PAIRS}}
    what = "frozen replays" if scope == "axis" else "compensation frozen"
    return dataclasses.replace(matrix, title=f"{matrix.title}, {what}",
                               variants={**matrix.variants, "controller": rows},
                               fixed={**matrix.fixed,
                                      "controller.freeze_after_friction_s": CONVERGE_S,
                                      "controller.freeze_scope": scope,
                                      # the check reads the windows alone, which the summary
                                      # takes at the full rate: 10 Hz records a tenth
                                      "recording.every": 100})


def claims_sweep(repeats: int = 1) -> Sweep:
    """The claim runs as one sweep of named variants, each with its own base."""
    runs = {name: Variant(name, dict(o.split("=", 1) for o in sets), EXAMPLES / ex)
            for name, (ex, sets) in CLAIM_RUNS.items()}
    for v in runs.values():  # overrides given as text: back to TOML values
        v.overrides = {k: _toml_value(x) for k, x in v.overrides.items()}
    return Sweep(path=EXAMPLES / "thesis_claims", base=None, title="Thesis claims", grid={},
                 repeats=repeats, variants={"run": runs})


def _toml_value(text: str) -> Any:
    import tomllib

    return tomllib.loads(f"v = {text}")["v"]


# ------------------------------------------------------------------------------ the driver

def run_all(out: Path, *, stop_time_s: float | None = None, repeats: int | None = None,
            workers: int | None = None, scheduler: str | None = None,
            parts: list[str] | None = None,
            progress: Callable[[str, int, int, dict], None] | None = None) -> dict:
    """Run every part of the page (or ``parts``) into ``out``; returns the index it writes.

    ``stop_time_s`` and ``repeats`` override every sweep's (a short look); a matrix's ``pid``
    row takes the best gains of its PID search in ``out`` (run first when both are asked).
    """
    names = [*SWEEPS, *FROZEN_PARTS, "claims"]
    for p in parts or []:
        if p not in names:
            raise ConfigError("--only", f"unknown part {p!r}; expected one of: "
                              + ", ".join(names))
    parts = [p for p in names if not parts or p in parts]  # a PID search before its matrix
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    index = _read_index(out)
    t_all = time.perf_counter()
    for part in parts:
        if part == "claims":
            sweep = claims_sweep()
        elif part in FROZEN_PARTS:
            matrix, scope = FROZEN_PARTS[part]
            sweep = frozen_sweep(load_sweep(EXAMPLES / SWEEPS[matrix]), scope)
        else:
            sweep = load_sweep(EXAMPLES / SWEEPS[part])
        if stop_time_s is not None:
            sweep.stop_time_s = stop_time_s
        file_repeats = sweep.repeats
        if repeats is not None:
            sweep.repeats = repeats
        if part.startswith("matrix_"):
            pid = _load_result(out / part.replace("matrix_", "pid_"))
            if pid is None:
                raise ConfigError("--only", f"{part} needs the PID search "
                                  f"{part.replace('matrix_', 'pid_')} run first")
            axis = part.split("_", 1)[1]
            apply_best_pid(sweep, best_by(pid, "scenario", [
                k for k in pid["grid"] if k.startswith(f"controller.{axis}.pid.")]))
        show = None if progress is None else (lambda d, n, r, _p=part: progress(_p, d, n, r))
        result = run_sweep(sweep, out / part, workers=workers, scheduler=scheduler,
                           progress=show)
        index["parts"][part] = {"runs": result["runs"],
                                "finished": result["finished"], "wall_s": result["wall_s"],
                                "stop_time_s": result["stop_time_s"],
                                "shortened": stop_time_s is not None,
                                "file_repeats": file_repeats,
                                "fewer_seeds": sweep.repeats < file_repeats,
                                "repeats": sweep.repeats, "base_seed": result["base_seed"],
                                "executor": result["executor"], "status": result["status"]}
        _write_index(out, index)
        if result["status"] == "interrupted":
            raise KeyboardInterrupt
    index["last_wall_s"] = time.perf_counter() - t_all
    _write_index(out, index)
    return index


def _read_index(out: Path) -> dict:
    p = out / INDEX_FILE
    return json.loads(p.read_text()) if p.exists() else {"parts": {}}


def _write_index(out: Path, index: dict) -> None:
    (out / INDEX_FILE).write_text(json.dumps(index, indent=2))


def _load_result(path: Path) -> dict | None:
    p = path / SUMMARY_FILE
    return json.loads(p.read_text()) if p.exists() else None


# ------------------------------------------------------------------------------ friction

def estimate_levels(run, axis: str, window_s: float = 2.0) -> tuple[np.ndarray, ...]:
    """The friction estimate's level and the true level per window: the rms of each.

    Both in command units (true torque / ``torque_max_nm``, as the estimate is). Returns window
    centres, estimate level, true level (empty without an estimate or a true friction).
    """
    t = run.time
    est = run.signals.get(f"{axis}.friction_estimate")
    ft = run.signals.get(f"plant.friction_torque_{'el' if axis == 'elevation' else 'tr'}")
    tmax = float(run.config.get("controller", {}).get(axis, {}).get("torque_max_nm", 0) or 0)
    if est is None or ft is None or tmax <= 0 or t.size < 2:
        return np.array([]), np.array([]), np.array([])
    k = np.floor((t - t[0]) / window_s).astype(np.int64)
    n = np.bincount(k)
    keep = n > 0

    def rms(x):
        return np.sqrt(np.bincount(k, weights=x * x)[keep] / n[keep])

    centres = t[0] + (np.flatnonzero(keep) + 0.5) * window_s
    return centres, rms(np.nan_to_num(est, nan=np.inf)), rms(ft / tmax)


def settling_time(t: np.ndarray, level: np.ndarray, t0: float, t1: float,
                  band: float = 0.1) -> float:
    """Seconds after ``t0`` until ``level`` stays within ``band`` of its final value (the mean
    over the last fifth of ``[t0, t1)``); NaN without data."""
    m = (t >= t0) & (t < t1) & np.isfinite(level)
    if m.sum() < 5:
        return math.nan
    tt, x = t[m], level[m]
    final = float(np.mean(x[int(0.8 * x.size):]))
    out = np.flatnonzero(np.abs(x - final) > band * abs(final))
    return 0.0 if out.size == 0 else float(tt[min(out[-1] + 1, tt.size - 1)] - t0)


#: the window the friction figures take levels over (a shorter one follows the estimate's
#: ripple with the axis' motion, which is not what Tables 5-6 and 6.2.2 measure)
LEVEL_WINDOW_S = 5.0


def friction_figures(run, axis: str = "elevation") -> dict[str, float]:
    """Table 6's figures of a run's friction estimate against the truth, in % and s:
    ``steady_error`` (last quarter), ``max_error`` (after the rise), ``rise_s`` (from the
    compensator's start to 90 % of the true level) and ``settling_s`` (to within 10 % of the
    final level)."""
    tc, le, lt = estimate_levels(run, axis, LEVEL_WINDOW_S)
    nan = {"steady_error": math.nan, "max_error": math.nan, "rise_s": math.nan,
           "settling_s": math.nan}
    if tc.size < 4:
        return nan
    start = (run.summary.get("axes", {}).get(axis, {}).get("friction_start_s")
             or float(tc[0]))
    err = np.abs(le / lt - 1.0) * 100.0
    q = tc >= tc[0] + 0.75 * (tc[-1] - tc[0])
    out = dict(nan)
    out["steady_error"] = float(np.nanmedian(err[q])) if np.isfinite(err[q]).any() else math.nan
    risen = np.flatnonzero((tc >= start) & (le >= 0.9 * lt))
    if risen.size:
        out["rise_s"] = float(tc[risen[0]] - start)
        after = err[risen[0]:]
        out["max_error"] = float(np.nanmax(after)) if np.isfinite(after).any() else math.nan
    out["settling_s"] = settling_time(tc, le, start, float(tc[-1]) + 1.0)
    return out


def relearn_times(run, axis: str = "elevation") -> list[float]:
    """6.2.2: seconds the friction estimate takes to settle after each friction event."""
    tc, le, _ = estimate_levels(run, axis, LEVEL_WINDOW_S)
    cuts = sorted(e["time_s"] for e in run.summary.get("events", [])
                  if e.get("kind") == "plant" and "friction" in str(e.get("target")))
    bounds = [*cuts, float(run.time[-1]) if run.time.size else 0.0]
    return [settling_time(tc, le, a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


# ------------------------------------------------------------------------------ verdicts

def verdict_value(thesis: float, ours: float, tol: float = 0.2) -> str:
    """An accuracy (lower is better) against the thesis' value, within ``tol`` relative."""
    if not (math.isfinite(thesis) and math.isfinite(ours)):
        return "no data"
    if abs(ours - thesis) <= tol * abs(thesis):
        return "reproduced"
    return "better" if ours < thesis else "worse"


def verdict_effect(thesis: float, ours: float, floor: float = 0.05) -> str:
    """A claimed relative effect (e.g. -0.57 = 57 % better) against ours: ``holds`` with the
    same sign and at least half the size, ``partly`` with the same sign and less, ``does not
    hold`` otherwise (or when ours is within ``floor`` of no effect)."""
    if not (math.isfinite(thesis) and math.isfinite(ours)):
        return "no data"
    if abs(ours) < floor or (ours > 0) != (thesis > 0):
        return "does not hold"
    return "holds" if abs(ours) >= 0.5 * abs(thesis) else "partly"


# ------------------------------------------------------------------------------ collect

def matrix_tables(result: dict) -> dict:
    """One axis' matrix: per scenario cell (every dimension but the controller) the stats of
    each controller, the best controller and its change against the thesis row and the best
    fixed PID."""
    dims = [d for d in result["dimensions"] if d != "controller"]
    ctrls = list(result["dimensions"]["controller"])
    cells = group_stats(result["rows"], [*dims, "controller"])
    table = []
    for cell in dict.fromkeys(k[:-1] for k in cells):
        by = {c: cells.get((*cell, c)) for c in ctrls}
        ok = {c: s["mean"] for c, s in by.items() if s and s["n_bad"] == 0
              and math.isfinite(s["mean"])}
        best = min(ok, key=ok.get) if ok else None
        rel = {ref: (ok[best] / ok[ref] - 1.0 if best and ok.get(ref) else math.nan)
               for ref in ("thesis", "pid", "tuner")}
        harm = (ok["thesis"] / ok["tuner"] - 1.0) if ok.get("thesis") and ok.get("tuner") \
            else math.nan
        table.append({"cell": dict(zip(dims, cell, strict=True)), "stats": by, "best": best,
                      "vs_thesis": rel["thesis"], "vs_pid": rel["pid"],
                      "compensator_effect": harm})
    return {"dims": dims, "controllers": ctrls, "rows": table}


#: (with, without) compensator rows the do-no-harm check compares, where both exist
COMPENSATOR_PAIRS = (("thesis", "tuner"), ("thesis_guard", "tuner"), ("design_comp", "design"))
#: do-no-harm and convergence (benchmarks/friction_harm.py uses the same bounds): at most 2 %
#: worse in any 30 s window; by 60 s within 10 % of final, the mean over the last FINAL_S
HARM_MAX, CONVERGE_S, CONVERGE_TOL, FINAL_S = 0.02, 60.0, 0.10, 60.0


def window_series(summary: dict, axis: str) -> list[tuple[float, float, float]]:
    """(start, stop, accuracy) of the run's sliding windows (``[metrics.sliding]``), in time
    order; empty without them."""
    sl = ((summary.get("axes") or {}).get(axis) or {}).get("sliding") or {}
    length = sl.get("length_s")
    return [(float(a), float(a) + float(length), float(x))
            for a, x in zip(sl.get("start_s", []), sl.get("accuracy_mrad", []), strict=True)
            if x is not None and math.isfinite(x)]


def compensator_check(with_s: dict, without_s: dict, replays: dict[str, dict],
                      axis: str) -> dict[str, float]:
    """The compensator's do-no-harm and convergence in one run triple (same scenario and seed),
    on the sliding windows after the compensator's start:

    - ``worst``: the largest ratio with / without less 1 (the hull motion is the same in both
      runs, so the ratio takes the course's own changes out);
    - ``early``: the compensated run frozen whole 60 s after the start (the replay
      ``replays["axis"]``, :func:`frozen_sweep`) against the same run adapting on, over the
      windows in the last 60 s, less 1 (within ``CONVERGE_TOL``: the loop converged within
      60 s). Both runs see the same course, so its own changes are out, and nothing but what
      the loop learns after 60 s differs;
    - ``early_effect``: the same with only the compensation frozen (``replays["friction"]``:
      its curve or network and the guard's gain), the loop adapting on: the compensator
      converged within 60 s, whatever the loop's design still learns.

    benchmarks/friction_harm.py uses the same bounds, with a window reading of convergence (it
    runs no replays). NaN without windows or start (the convergence also without its replay,
    or with one frozen later than 60 s after the start)."""
    nan = {"worst": math.nan, "early": math.nan, "early_effect": math.nan}
    start = ((with_s.get("axes") or {}).get(axis) or {}).get("friction_start_s")
    a, b = window_series(with_s, axis), window_series(without_s, axis)
    if start is None or not a or len(a) != len(b):
        return nan
    after = [(wa[2], wb[2]) for wa, wb in zip(a, b, strict=True)
             if wa[0] >= start - 1e-9 and wb[2] > 0]
    if not after:
        return nan
    return {"worst": max(x / y for x, y in after) - 1.0,
            "early": _frozen_early(a, replays.get("axis"), axis, start),
            "early_effect": _frozen_early(a, replays.get("friction"), axis, start)}


def _final(series: list[tuple[float, float, float]]) -> float:
    """The mean over the windows in the last ``FINAL_S``."""
    end = series[-1][1]
    return float(np.mean([q for t0, _, q in series if t0 >= end - FINAL_S - 1e-9]))


def _frozen_early(own: list, frozen_s: dict | None, axis: str, start: float) -> float:
    """The frozen replay's :func:`_final` against the adapting run's, less 1; NaN without the
    replay, its windows, or a freeze (the freeze timer's event) within ``CONVERGE_S`` of
    ``start``."""
    if frozen_s is None:
        return math.nan
    frozen = window_series(frozen_s, axis)
    at = [e["time_s"] for e in frozen_s.get("events") or []
          if e.get("origin") == "freeze" and str(e.get("target")).startswith(f"{axis}.")]
    final = _final(own) if own else math.nan
    if len(frozen) != len(own) or not at or at[0] > start + CONVERGE_S + 1e-9 or not final > 0:
        return math.nan
    return _final(frozen) / final - 1.0


def compensator_checks(out: Path, part: str) -> list[dict] | None:
    """:func:`compensator_check` per matrix cell and pair, worst over the seeds: per row the
    cell, ``with`` and ``without``, the figures, and ``no_harm``, ``converged`` (the loop) and
    ``effect`` (the compensation converged) as booleans, None without the figure; the replays
    are read from the ``FROZEN_PARTS`` of ``part``."""
    res = _load_result(out / part)
    if res is None:
        return None
    axis = part.split("_", 1)[1]
    dims = [d for d in res["dimensions"] if d != "controller"]
    summaries = _summaries(out / part, res, dims)
    replays: dict[str, dict] = {}  # scope -> the replays' summaries
    for name, (matrix, scope) in FROZEN_PARTS.items():
        frozen = _load_result(out / name) if matrix == part else None
        if frozen:
            replays[scope] = _summaries(out / name, frozen, dims)
    ctrls = res["dimensions"]["controller"]
    pairs = [p for p in COMPENSATOR_PAIRS if p[0] in ctrls and p[1] in ctrls]
    cells: dict[tuple, dict] = {}
    for key, s_with in summaries.items():
        for w, wo in pairs:
            if key[-1] != w or (*key[:-1], wo) not in summaries:
                continue
            c = compensator_check(s_with, summaries[(*key[:-1], wo)],
                                  {k: v[key] for k, v in replays.items() if key in v}, axis)
            cell = cells.setdefault((*key[:-2], w, wo), {k: [] for k in c})
            for k, v in c.items():
                cell[k].append(v)
    def within(x, tol):
        return x <= tol if math.isfinite(x) else None

    rows = []
    for key, c in cells.items():
        # the worst seed; NaN when a seed has no figure
        f = {k: max(v) if v and all(map(math.isfinite, v)) else math.nan for k, v in c.items()}
        rows.append({"cell": dict(zip(dims, key[:-2], strict=True)), "with": key[-2],
                     "without": key[-1], **f, "no_harm": within(f["worst"], HARM_MAX),
                     "converged": within(f["early"], CONVERGE_TOL),
                     "effect": within(f["early_effect"], CONVERGE_TOL)})
    return rows


def _summaries(path: Path, res: dict, dims: list[str]) -> dict[tuple, dict]:
    """The completed runs' summaries of a sweep result by (*dims, trial, controller)."""
    out: dict[tuple, dict] = {}
    for r in res["rows"]:
        f = path / "points" / f"{r['index']:04d}" / "summary.json"
        if r["status"] == "completed" and f.exists():
            out[(*(r[d] for d in dims), r["trial"], r["controller"])] = json.loads(f.read_text())
    return out


def _run_dir(out: Path, name: str) -> Path | None:
    """The run directory of claim run ``name`` (trial 0) in ``out/claims``."""
    res = _load_result(out / "claims")
    if res is None:
        return None
    for r in res["rows"]:
        if r.get("run") == name and r["trial"] == 0 and r["status"] == "completed":
            return out / "claims" / "points" / f"{r['index']:04d}"
    return None


def _summary(out: Path, name: str) -> dict:
    d = _run_dir(out, name)
    return json.loads((d / "summary.json").read_text()) if d else {}


def _acc(summary: dict, axis: str, window: str) -> float:
    try:
        v = summary["axes"][axis]["windows"][window]["accuracy_mrad"]
    except (KeyError, TypeError):
        return math.nan
    return math.nan if v is None else float(v)


def _segments(summary: dict, axis: str) -> list[float]:
    segs = (summary.get("axes", {}).get(axis, {}) or {}).get("segments") or []
    return [float(s["accuracy_mrad"]) for s in segs]


def hull_rate_growth(run, axis: str = "elevation") -> float:
    """rms of the hull rate on ``axis`` in the last plant-event segment (40 km/h in
    speed_steps) against the first, minus 1; NaN without events."""
    x = run.signals.get(f"plant.hull_rate_{'el' if axis == 'elevation' else 'tr'}")
    cuts = sorted(e["time_s"] for e in run.summary.get("events", []) if e.get("kind") == "plant")
    if x is None or not cuts:
        return math.nan
    t = run.time
    first, last = x[t < cuts[0]], x[t >= cuts[-1]]
    if first.size < 2 or last.size < 2:
        return math.nan
    return float(np.sqrt(np.mean(last ** 2)) / np.sqrt(np.mean(first ** 2)) - 1.0)


def _last(segments: list[float]) -> float:
    """The 40 km/h segment of a 10 -> 30 -> 40 km/h run (NaN when the run is shorter)."""
    return segments[-1] if len(segments) >= 3 else math.nan


def _gain(summary: dict, g: str) -> float:
    return float(((summary.get("axes") or {}).get("elevation", {}).get("final_gains") or {})
                 .get(g, math.nan))


def _ratio(a: float, b: float) -> float:
    return a / b - 1.0 if math.isfinite(a) and math.isfinite(b) and b > 0 else math.nan


def claims(out: Path) -> list[dict]:
    """The thesis' claims (5.1.1, 5.1.2, 6.2.1, 6.2.2, Table 6) with our figure each."""
    from cosim.recording import load_run

    s = {n: _summary(out, n) for n in CLAIM_RUNS}
    lq = {n: _acc(s[n], "traverse" if n.endswith("_tr") else "elevation", "last_quarter")
          for n in s}
    rows: list[dict] = []

    def value(claim, thesis, ours, unit="mrad"):
        rows.append({"claim": claim, "thesis": thesis, "ours": ours, "unit": unit,
                     "verdict": verdict_value(thesis, ours)})

    def effect(claim, thesis, ours):
        rows.append({"claim": claim, "thesis": thesis, "ours": ours, "unit": "%",
                     "verdict": verdict_effect(thesis, ours)})

    value("5.1.1 elevation, APG 10 km/h, tuner: accuracy", 0.1679, lq["tuner_el"])
    value("5.1.1 traverse, sinus 10 km/h, tuner: accuracy", 0.2441, lq["tuner_tr"])
    value("5.1.2 elevation, tuner + compensator: accuracy", 0.13, lq["friction_el"])
    effect("5.1.2 elevation: compensator's change (0.3 -> 0.13 mrad)", 0.13 / 0.3 - 1,
           _ratio(lq["friction_el"], lq["tuner_el"]))
    value("5.1.2 traverse, tuner + compensator: accuracy", 0.04, lq["friction_tr"])
    effect("5.1.2 traverse: compensator's change (0.39 -> 0.04 mrad)", 0.04 / 0.39 - 1,
           _ratio(lq["friction_tr"], lq["tuner_tr"]))
    for course, label in (("iso", "ISO 8608 class D"), ("apg", "APG")):
        d = _run_dir(out, f"speed_{course}")
        grow = hull_rate_growth(load_run(d)) if d else math.nan
        rows.append({"claim": f"6.2.1 {label}: rms hull rate at 40 km/h against 10 km/h "
                     "(Figure 6.4: grows considerably)", "thesis": math.nan, "ours": grow,
                     "unit": "%", "verdict": "no data" if not math.isfinite(grow) else
                     ("grows" if grow > 0.05 else "does not grow")})
        ad = _segments(s[f"speed_{course}"], "elevation")
        fz = _segments(s[f"speed_{course}_frozen"], "elevation")
        effect(f"6.2.1 speed 10 -> 40 km/h, {label}: adaptive change (0.30 -> 0.32)",
               0.32 / 0.30 - 1, _ratio(_last(ad), ad[0] if ad else math.nan))
        effect(f"6.2.1 speed 10 -> 40 km/h, {label}: frozen gains' change (0.30 -> 1.43)",
               1.43 / 0.30 - 1, _ratio(_last(fz), fz[0] if fz else math.nan))
        effect(f"6.2.1 at 40 km/h, {label}: adaptive against frozen (0.32 vs 1.43)",
               0.32 / 1.43 - 1, _ratio(_last(ad), _last(fz)))
        rows[-1]["gains"] = {  # what the tuner still changed after the freeze time
            g: (_gain(s[f"speed_{course}_frozen"], g), _gain(s[f"speed_{course}"], g))
            for g in ("kp", "ki", "kd")}
    ia = [_acc(s["inertia"], "elevation", w) for w in ("original_inertia", "inertia_x4")]
    iz = [_acc(s["inertia_frozen"], "elevation", w) for w in ("original_inertia", "inertia_x4")]
    effect("6.2.1 inertia x4: adaptive change (0.30 -> 0.88)", 0.88 / 0.30 - 1,
           _ratio(ia[1], ia[0]))
    effect("6.2.1 inertia x4: frozen gains' change (+370 %)", 3.70, _ratio(iz[1], iz[0]))
    effect("6.2.1 inertia x4: adaptive against frozen (0.88 vs 1.41)", 0.88 / (0.30 * 4.7) - 1,
           _ratio(ia[1], iz[1]))
    for name, label, thesis in (("friction_down", "-25 %, then -50 %", (20.0, 5.0)),
                                ("friction_up", "+50 %, then +100 %", (35.0, 30.0))):
        d = _run_dir(out, name)
        times = relearn_times(load_run(d)) if d else []
        for i, th in enumerate(thesis):
            ours = times[i] if i < len(times) else math.nan
            rows.append({"claim": f"6.2.2 friction {label}: re-learning time, step {i + 1}",
                         "thesis": th, "ours": ours, "unit": "s",
                         "verdict": verdict_value(th, ours, tol=0.5)})
    d = _run_dir(out, "friction_el")
    ff = friction_figures(load_run(d)) if d else {"steady_error": math.nan}
    rows.append({"claim": "Table 6 (15 inputs, 3 hidden): friction estimate's steady-state "
                 "error [%]", "thesis": 6.7, "ours": ff["steady_error"], "unit": "pct",
                 "verdict": verdict_value(6.7, ff["steady_error"], tol=0.5)})
    value("Target: elevation APG 10 km/h, best configuration (<= 0.05 mrad)", 0.05,
          lq["design_el"])
    rows[-1]["verdict"] = ("met" if lq["design_el"] <= 0.05 else "missed") \
        if math.isfinite(lq["design_el"]) else "no data"
    rows.append({"claim": "the same with gyro noise sigma 0.14 deg/s", "thesis": math.nan,
                 "ours": lq["design_el_noise"], "unit": "mrad", "verdict": "reported"})
    return rows


def _point_metric(out: Path, part: str, fn: Callable[[Any], float]) -> dict | None:
    """A sweep's result with each row's ``metric_mrad`` replaced by ``fn(run)`` of its point."""
    from cosim.recording import load_run

    res = _load_result(out / part)
    if res is None:
        return None
    rows = []
    for r in res["rows"]:
        d = out / part / "points" / f"{r['index']:04d}"
        v = math.nan
        if r["status"] == "completed" and d.is_dir():
            v = fn(load_run(d))
        rows.append({**r, "metric_mrad": v, "unstable": not math.isfinite(v)})
    return {**res, "rows": rows}


def ident_final_sum(run, axis: str = "elevation") -> float:
    """Table 4: the identifier's forgetting sum at the end of the run, as the mean over the
    last quarter (the sum jumps with each bump of the course, its last sample is chance);
    NaN ("U") when the learning diverges: not finite, or the last quarter's mean above twice
    the second quarter's."""
    x = run.signals.get(f"{axis}.ident_sum")
    if x is None or x.size < 8 or not np.all(np.isfinite(x)):
        return math.nan
    q = x.size // 4
    last, second = float(np.mean(x[3 * q:])), float(np.mean(x[q:2 * q]))
    return math.nan if last > 2.0 * second else last


def friction_error(run, axis: str = "elevation") -> float:
    """Table 5: percentage error of the estimated friction level over the last quarter;
    NaN when the estimate is not finite."""
    return friction_figures(run, axis)["steady_error"]


def collect(out: Path) -> dict:
    """Everything the page shows, read from ``out`` (missing parts are ``None``)."""
    out = Path(out)
    data: dict[str, Any] = {"index": _read_index(out)}
    for part in SWEEPS:
        data[part] = _load_result(out / part)
    for axis in ("elevation", "traverse"):
        m = data[f"matrix_{axis}"]
        data[f"table_{axis}"] = matrix_tables(m) if m else None
        data[f"checks_{axis}"] = compensator_checks(out, f"matrix_{axis}")
    data["claims"] = claims(out) if (out / "claims").is_dir() else None
    data["ident_eta_alpha"] = _point_metric(out, "ident_eta_alpha", ident_final_sum)
    data["friction_eta_alpha"] = _point_metric(out, "friction_eta_alpha", friction_error)
    data["friction_neurons_figures"] = _friction_neuron_figures(out)
    return data


def _friction_neuron_figures(out: Path) -> list[dict] | None:
    from cosim.recording import load_run

    res = _load_result(out / "friction_neurons")
    if res is None:
        return None
    rows = []
    for r in res["rows"]:
        d = out / "friction_neurons" / "points" / f"{r['index']:04d}"
        f = friction_figures(load_run(d)) if r["status"] == "completed" else {}
        rows.append({**{k: r[k] for k in res["grid"]}, "trial": r["trial"], **f})
    return rows
