"""Parameter sweeps: many scenario runs fanned out over a local process pool or a Dask cluster.

A sweep file names a base scenario, a grid of ``--set`` overrides and the figure to tabulate;
each grid point (times ``repeats`` seeds) is one ordinary run in its own process, so a sweep
reproduces the thesis' design tables and surfaces (Tables 1-6, Figures 3.11-3.13) with the
same code path as ``cosim run``. Locally the runs go to a ``ProcessPoolExecutor``; given a
scheduler address they go to a Dask distributed cluster (``distributed.Client``), whose workers
need this package installed. Results are appended to ``sweep.csv`` as each run finishes, so an
interrupted sweep keeps every finished point; ``sweep.json`` and the figure are written at the end.

Sweep file (TOML)::

    base = "elevation_apg_tuner.toml"   # scenario, relative to the sweep file
    stop_time_s = 60.0                  # optional: shorten every run
    repeats = 2                         # trials per point; trial i uses seed base_seed + i
    metric = "elevation.last_quarter"   # <axis>.<window> of the run summary
    unstable_above_mrad = 0.3           # optional: a point above this counts as unstable
    [set]                               # fixed overrides for every run
    "controller.elevation.ident.enabled" = false
    [grid]                              # one or two (or more) swept keys
    "controller.elevation.tuner.eta" = [0.001, 0.01, 0.025, 0.05]
    "controller.elevation.tuner.alpha" = [0.0, 0.4, 0.9]

A scenario matrix crosses named variant dimensions with the grid (docs/sweep.md)::

    [variants.scenario.apg10]           # dimension "scenario", variant "apg10"
    base = "elevation_apg_tuner.toml"   # optional: this variant's own scenario
    "plant.parameters.speed_kmh" = 10.0
    [variants.controller.pid]
    "controller.elevation.tuner.enabled" = false
    [variants.controller.pid.when.scenario.apg10]   # only together with scenario apg10
    "controller.elevation.pid.kp" = 2.0

Why this module is long: a sweep is one pipeline (file, grid, executors, incremental table,
summary, figure) and each step is short; the runs themselves are ordinary ``cosim run`` runs.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.errors import ConfigError
from cosim.recording import jsonable
from cosim.tomlio import load_toml, toml_value
from cosim.validation import check_keys, did_you_mean, get_number, get_str, type_name

__all__ = [
    "SWEEP_KEYS", "RESULT_FILE", "SUMMARY_FILE", "LEAN", "MAX_RUNS", "Variant", "Sweep",
    "load_sweep", "point_base", "point_overrides", "run_point", "metric_of", "run_sweep",
    "format_table", "progress_printer", "plot_sweep",
]

SWEEP_KEYS = ("title", "base", "stop_time_s", "repeats", "metric", "unstable_above_mrad",
              "set", "grid", "variants")
RESULT_FILE = "sweep.csv"
SUMMARY_FILE = "sweep.json"
#: every run in a sweep is lean: no exports or figures per point (the sweep has its own)
LEAN = ("recording.csv=false", "recording.mat=false", "recording.plots=false")
#: the most runs one sweep file may ask for (checked before any point list is built)
MAX_RUNS = 100_000
#: row columns a variant dimension may not be named after
RESERVED = ("index", "trial", "status", "metric_mrad", "unstable", "wall_s", "error")
_DIM_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


@dataclass
class Variant:
    """One named entry of a variant dimension: overrides, an optional own base scenario, and
    overrides that apply only together with a variant of another dimension (``when``)."""

    name: str
    overrides: dict[str, Any]
    base: Path | None = None
    when: dict[tuple[str, str], dict[str, Any]] = field(default_factory=dict)


@dataclass
class Sweep:
    """A parsed sweep file."""

    path: Path
    base: Path | None
    title: str
    grid: dict[str, list[Any]]
    fixed: dict[str, Any] = field(default_factory=dict)
    repeats: int = 1
    stop_time_s: float | None = None
    metric: str | None = None
    unstable_above_mrad: float | None = None
    #: dimension -> variant name -> variant, in file order
    variants: dict[str, dict[str, Variant]] = field(default_factory=dict)

    @property
    def keys(self) -> list[str]:
        """The row columns that name a point: variant dimensions, then swept keys."""
        return [*self.variants, *self.grid]

    @property
    def dimensions(self) -> dict[str, list[Any]]:
        """Every axis of the sweep and its values (variant names for a dimension)."""
        return {**{d: list(vs) for d, vs in self.variants.items()}, **self.grid}

    def points(self) -> list[dict]:
        """Every run: variants x grid values x repeats, in a fixed order (the index names it)."""
        out = []
        dims = list(self.variants)
        for names in itertools.product(*self.variants.values()):
            for values in itertools.product(*self.grid.values()):
                for trial in range(self.repeats):
                    out.append({"index": len(out), "variants": dict(zip(dims, names, strict=True)),
                                "values": dict(zip(self.grid, values, strict=True)),
                                "trial": trial})
        return out


def _flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}``: bare dotted TOML keys read as key paths."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}.{k}" if prefix else k
        out.update(_flatten(v, key) if isinstance(v, dict) else {key: v})
    return out


def _load_variants(raw: Any, path: Path) -> dict[str, dict[str, Variant]]:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ConfigError("variants", f"expected a table of dimensions, found {type_name(raw)}")
    out: dict[str, dict[str, Variant]] = {}
    for dim, table in raw.items():
        where = f"variants.{dim}"
        if not _DIM_NAME.match(dim) or dim in RESERVED:
            raise ConfigError(where, "expected a dimension name (letters, digits, _) other than "
                              + ", ".join(RESERVED))
        if not isinstance(table, dict) or not table:
            raise ConfigError(where, "expected a table of named variants with at least one")
        out[dim] = {}
        for name, body in table.items():
            vpath = f"{where}.{name}"
            if not isinstance(body, dict):
                raise ConfigError(vpath, f"expected a table of 'key.path' = value, found "
                                  f"{type_name(body)}")
            body = dict(body)
            base = body.pop("base", None)
            when = body.pop("when", {})
            if base is not None:
                if not isinstance(base, str):
                    raise ConfigError(f"{vpath}.base", f"expected a string, found "
                                      f"{type_name(base)}")
                base = _base_path(path, base, f"{vpath}.base")
            if not isinstance(when, dict) or not all(isinstance(n, dict) for n in when.values()):
                raise ConfigError(f"{vpath}.when", "expected tables [..when.<dimension>."
                                  "<variant>] of 'key.path' = value")
            out[dim][name] = Variant(name, _flatten(body), base, {
                (d, n): over for d, names in when.items() for n, over in names.items()})
    for dim, variants in out.items():  # `when` names variants of other dimensions
        for v in variants.values():
            for (d, n), over in v.when.items():
                wpath = f"variants.{dim}.{v.name}.when.{d}"
                if d not in out or d == dim:
                    raise ConfigError(wpath, "expected another variant dimension"
                                      + did_you_mean(d, [x for x in out if x != dim]))
                if n not in out[d]:
                    raise ConfigError(wpath, f"unknown variant {n!r}{did_you_mean(n, out[d])}")
                if not isinstance(over, dict):
                    raise ConfigError(f"{wpath}.{n}", "expected a table of 'key.path' = value")
                v.when[(d, n)] = _flatten(over)
    return out


def _base_path(sweep_path: Path, base: str, where: str) -> Path:
    base_path = (sweep_path.parent / base).resolve()
    if not base_path.is_file():
        raise ConfigError(where, f"scenario file {base!r} not found next to {sweep_path.name}")
    return base_path


def _check_size(grid: dict, variants: dict, repeats: int) -> None:
    """Bound the number of runs before anything is expanded (a typo must not fill memory)."""
    sizes = [len(v) for v in variants.values()] + [len(v) for v in grid.values()]
    n = math.prod(sizes) * repeats
    if n > MAX_RUNS:
        where = "repeats" if repeats > MAX_RUNS else ("grid" if grid else "variants")
        raise ConfigError(where, f"expected at most {MAX_RUNS} runs, found {n} "
                          f"({' x '.join(map(str, sizes + [repeats]))})")


def _check_overlaps(sweep: Sweep) -> None:
    owner: dict[str, str] = {}
    base_dims = [d for d, vs in sweep.variants.items() if any(v.base for v in vs.values())]
    if len(base_dims) > 1:
        raise ConfigError(f"variants.{base_dims[1]}", f"names a base, as variants."
                          f"{base_dims[0]} does: only one dimension may name bases")
    if sweep.base is None and (not base_dims or not all(
            v.base for v in sweep.variants[base_dims[0]].values())):
        raise ConfigError("base", "missing key: expected a scenario file (or a base in every "
                          "variant of one dimension)")
    for dim, variants in sweep.variants.items():
        for v in variants.values():
            keys = set(v.overrides) | {k for over in v.when.values() for k in over}
            for key in sorted(keys):
                where = f"variants.{dim}.{v.name}.{key}"
                if key in sweep.grid:
                    raise ConfigError(where, "is also swept in [grid]")
                other = owner.setdefault(key, dim)
                if other != dim:
                    raise ConfigError(where, f"is also set by variants of {other!r}: a key "
                                      "belongs to one dimension")


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file; errors name the key path like scenario configs do."""
    path = Path(path)
    raw = load_toml(path)
    check_keys(raw, SWEEP_KEYS, "")
    base = None if "base" not in raw else _base_path(path, get_str(raw, "base", ""), "base")
    variants = _load_variants(raw.get("variants"), path)
    grid = raw.get("grid", {})
    if not isinstance(grid, dict) or not (grid or variants):
        raise ConfigError("grid", "expected a table of 'key.path' = [values...] with at least "
                          "one swept key (or a [variants.<dimension>.<name>] table)")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"grid.{key}", f"expected a non-empty array of values, found "
                              f"{type(values).__name__}")
    fixed = raw.get("set", {})
    if not isinstance(fixed, dict):
        raise ConfigError("set", "expected a table of 'key.path' = value")
    overlap = set(fixed) & set(grid)
    if overlap:
        raise ConfigError(f"set.{sorted(overlap)[0]}", "is also swept in [grid]")
    repeats = get_number(raw, "repeats", "", 1, minimum=1, integer=True)
    _check_size(grid, variants, repeats)
    stop = raw.get("stop_time_s")
    sweep = Sweep(
        path=path, base=base, title=raw.get("title", path.stem), grid=grid, fixed=fixed,
        repeats=repeats,
        stop_time_s=None if stop is None else get_number(raw, "stop_time_s", "", minimum=0,
                                                         exclusive_min=True),
        metric=raw.get("metric"),
        unstable_above_mrad=raw.get("unstable_above_mrad"),
        variants=variants,
    )
    _check_overlaps(sweep)
    return sweep


def point_base(sweep: Sweep, point: dict) -> Path:
    """The scenario file of one run: its variant's own base, else the sweep's."""
    for dim, name in point.get("variants", {}).items():
        if sweep.variants[dim][name].base is not None:
            return sweep.variants[dim][name].base
    assert sweep.base is not None  # load_sweep checked that every point has a base
    return sweep.base


def _variant_items(sweep: Sweep, point: dict) -> list[tuple[str, str, str, Any]]:
    """(dimension, variant, key, value) of every variant override of one point, in order."""
    chosen = point.get("variants", {})
    out = []
    for dim, name in chosen.items():
        v = sweep.variants[dim][name]
        out += [(dim, name, k, x) for k, x in v.overrides.items()]
        for (d, n), over in v.when.items():
            if chosen.get(d) == n:
                out += [(dim, name, k, x) for k, x in over.items()]
    return out


def point_overrides(sweep: Sweep, point: dict, base_seed: int) -> list[str]:
    """The ``--set`` overrides of one run: [set], its variants, its grid values, its seed."""
    items = dict(sweep.fixed)
    items.update({k: x for _, _, k, x in _variant_items(sweep, point)})
    items.update(point["values"])
    sets = [f"{k}={toml_value(v)}" for k, v in items.items()]
    sets.append(f"simulation.seed={base_seed + point['trial']}")
    return [*LEAN, *sets]


def _check_point(sweep: Sweep, point: dict, seed: int) -> None:
    """Load one point's config; an error in a variant's key names that variant's path."""
    from cosim import config

    try:
        config.load(point_base(sweep, point), point_overrides(sweep, point, seed),
                    sweep.stop_time_s)
    except ConfigError as exc:
        for dim, name, key, _ in _variant_items(sweep, point):
            if exc.path == key or exc.path.startswith(key + "."):
                raise ConfigError(f"variants.{dim}.{name}.{exc.path}", exc.message) from exc
        raise


def run_point(base: str, overrides: list[str], stop_time_s: float | None, run_dir: str
              ) -> dict:
    """Run one scenario in this process and return its summary (a worker's whole job).

    Module-level and argument-only, so a process pool or a Dask worker can import and call it.
    Config errors and failed runs come back as a summary with ``status`` and ``error`` rather
    than as exceptions: one bad point must not cost the others.
    """
    from cosim import config, scenario

    t0 = time.perf_counter()
    try:
        cfg = config.load(base, overrides, stop_time_s)
        outcome = scenario.run(cfg, Path(run_dir), progress=False, plots=False)
        summary = outcome.summary
    except ConfigError as exc:
        summary = {"status": "config error", "error": str(exc)}
    except Exception as exc:  # noqa: BLE001 - reported per point, the sweep goes on
        summary = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
    summary["worker_wall_s"] = time.perf_counter() - t0
    summary["worker"] = os.uname().nodename
    return summary


def metric_of(summary: dict, metric: str | None) -> float:
    """``<axis>.<window>`` accuracy in mrad from a run summary (NaN when absent)."""
    axes = summary.get("axes") or {}
    if not axes:
        return math.nan
    if metric is None:
        axis = next(iter(axes))
        wins = axes[axis].get("windows", {})
        window = "last_quarter" if "last_quarter" in wins else "whole"
    else:
        axis, _, window = metric.partition(".")
        window = window or "whole"
    try:
        value = axes[axis]["windows"][window]["accuracy_mrad"]
    except KeyError:
        return math.nan
    return math.nan if value is None else float(value)


def _row(sweep: Sweep, point: dict, summary: dict) -> dict:
    value = metric_of(summary, sweep.metric)
    status = summary.get("status", "?")
    unstable = status != "completed" or not math.isfinite(value) or (
        sweep.unstable_above_mrad is not None and value > sweep.unstable_above_mrad)
    row = {"index": point["index"], **point.get("variants", {}), **point["values"],
           "trial": point["trial"],
           "status": status, "metric_mrad": value, "unstable": unstable}
    for axis, a in (summary.get("axes") or {}).items():
        for g, v in (a.get("final_gains") or {}).items():
            row[f"{axis}.{g}"] = v
    row["wall_s"] = summary.get("worker_wall_s", math.nan)
    row["error"] = summary.get("error") or ""
    return row


class _Writer:
    """Appends one CSV line per finished run (so an interrupted sweep keeps its results).

    :attr:`next_index` is the grid point the file waits for, so that rows land in grid order.
    """

    def __init__(self, path: Path, keys: list[str]):
        self.path = path
        self.keys = keys
        self.fields: list[str] | None = None
        self.fh = None
        self.next_index = 0

    def write(self, row: dict) -> None:
        self.next_index = row["index"] + 1
        if self.fh is None:
            gains = sorted(k for k in row if k not in self.keys and "." in k)
            self.fields = ["index", *self.keys, "trial", "status", "metric_mrad", "unstable",
                           *gains, "wall_s", "error"]
            self.fh = self.path.open("w", newline="")
            self._csv = csv.DictWriter(self.fh, self.fields, extrasaction="ignore")
            self._csv.writeheader()
        self._csv.writerow(row)
        self.fh.flush()

    def close(self) -> None:
        if self.fh is not None:
            self.fh.close()


def _submit_local(jobs: list[tuple], workers: int) -> Iterable:
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context

    # spawn: every run starts from a clean interpreter (no inherited FMU handles or threads)
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(run_point, *args): i for i, args in enumerate(jobs)}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def _submit_dask(jobs: list[tuple], scheduler: str, timeout_s: float) -> Iterable:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - dask[distributed] is a dependency
        raise ConfigError("--scheduler", "needs dask.distributed: pip install "
                          "'dask[distributed]'") from exc
    try:
        client = Client(scheduler, timeout=f"{timeout_s}s")
    except OSError as exc:
        raise ConfigError("--scheduler", f"cannot reach the Dask scheduler at {scheduler}: "
                          f"{exc}") from exc
    try:
        futures = [client.submit(run_point, *args, key=f"cosim-sweep-{i}-{time.time_ns()}",
                                 pure=False) for i, args in enumerate(jobs)]
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in as_completed(futures):
                yield index[fut.key], fut.result()
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        client.close()


def _variant_json(v: Variant) -> dict:
    out: dict[str, Any] = dict(v.overrides)
    if v.base is not None:
        out["base"] = v.base.name
    for (d, n), over in v.when.items():
        out.setdefault("when", {}).setdefault(d, {})[n] = over
    return out


def run_sweep(sweep: Sweep, out_dir: Path, *, workers: int | None = None,
              scheduler: str | None = None, base_seed: int | None = None,
              connect_timeout_s: float = 10.0,
              progress: Callable[[int, int, dict], None] | None = None) -> dict:
    """Run every point of ``sweep`` into ``out_dir``; returns the sweep summary.

    ``scheduler`` (a Dask scheduler address such as ``tcp://10.0.0.5:8786``) sends the runs to
    that cluster; otherwise they run on a local pool of ``workers`` processes (default: the
    number of CPUs). Ctrl-C cancels the pending runs and keeps the finished ones.
    """
    from cosim import config

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    # check every base and every override once here, before any worker starts; trials differ
    # only in their seed, so one check per point of the grid
    points = sweep.points()
    first = config.load(point_base(sweep, points[0]), point_overrides(sweep, points[0], 0)[:-1],
                        sweep.stop_time_s).simulation  # [:-1]: without the trial's seed
    seed = first.seed if base_seed is None else base_seed
    stop_s = first.stop_time_s
    for point in points:
        if point["trial"] == 0:
            _check_point(sweep, point, seed)
    jobs = [(str(point_base(sweep, p)), point_overrides(sweep, p, seed), sweep.stop_time_s,
             str(out_dir / "points" / f"{p['index']:04d}")) for p in points]
    workers = workers or os.cpu_count() or 1
    source = (_submit_dask(jobs, scheduler, connect_timeout_s) if scheduler
              else _submit_local(jobs, min(workers, len(jobs))))
    writer = _Writer(out_dir / RESULT_FILE, sweep.keys)
    rows: list[dict] = []
    status = "completed"
    t0 = time.perf_counter()
    pending: dict[int, dict] = {}  # finished rows waiting for an earlier grid point
    try:
        for i, summary in source:
            row = _row(sweep, points[i], summary)
            rows.append(row)
            pending[row["index"]] = row
            while writer.next_index in pending:  # sweep.csv in grid order
                writer.write(pending.pop(writer.next_index))
            if progress is not None:
                progress(len(rows), len(points), row)
    except KeyboardInterrupt:
        status = "interrupted"
    finally:
        for index in sorted(pending):  # an interrupted sweep keeps every finished point
            writer.write(pending[index])
        writer.close()
    rows.sort(key=lambda r: r["index"])
    result = {
        "title": sweep.title, "base": sweep.base.name if sweep.base else None,
        "status": status,
        "grid": sweep.grid, "fixed": sweep.fixed, "repeats": sweep.repeats,
        "variants": {d: {n: _variant_json(v) for n, v in vs.items()}
                     for d, vs in sweep.variants.items()},
        "dimensions": sweep.dimensions,
        "stop_time_s": sweep.stop_time_s or stop_s,
        "metric": sweep.metric or "first axis, last_quarter", "base_seed": seed,
        "executor": f"dask {scheduler}" if scheduler else f"local pool, {workers} processes",
        "runs": len(points), "finished": len(rows), "wall_s": time.perf_counter() - t0,
        "rows": rows,
    }
    (out_dir / SUMMARY_FILE).write_text(json.dumps(jsonable(result), indent=2))
    if rows and len(sweep.keys) <= 2:
        result["plot"] = str(plot_sweep(result, out_dir))
    return result


def format_table(result: dict) -> str:
    """Mean metric per grid point (over trials), the best point marked."""
    keys = list(result.get("dimensions", result["grid"]))
    groups: dict[tuple, list[dict]] = {}
    for r in result["rows"]:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    lines = []
    header = [*(k.rsplit(".", 1)[-1] for k in keys), "mean [mrad]", "trials", "unstable"]
    best = None
    table = []
    for values, rs in groups.items():
        vals = [r["metric_mrad"] for r in rs if not r["unstable"]]
        mean = sum(vals) / len(vals) if vals else math.nan
        n_unst = sum(r["unstable"] for r in rs)
        table.append([*map(str, values), f"{mean:.4f}", str(len(rs)), str(n_unst)])
        if n_unst == 0 and math.isfinite(mean) and (best is None or mean < best[0]):
            best = (mean, len(table) - 1)
    widths = [max(len(h), *(len(row[i]) for row in table)) for i, h in enumerate(header)]
    lines.append("  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)))
    for j, row in enumerate(table):
        mark = "  <- best" if best and best[1] == j else ""
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) + mark)
    return "\n".join(lines)


def progress_printer(keys: list[str]) -> Callable[[int, int, dict], None]:
    """A progress callback printing one line per finished run to stderr."""

    def show(done: int, total: int, row: dict) -> None:
        values = ", ".join(f"{k.rsplit('.', 1)[-1]}={row[k]}" for k in keys)
        print(f"[{done}/{total}] run {row['index']}: {values}, trial {row['trial']} -> "
              f"{row['metric_mrad']:.4f} mrad ({row['status']})", file=sys.stderr, flush=True)

    return show


def _cell_means(result: dict) -> tuple[list[str], dict[tuple, tuple[float, bool]]]:
    keys = list(result.get("dimensions", result["grid"]))
    cells: dict[tuple, list[dict]] = {}
    for r in result["rows"]:
        cells.setdefault(tuple(r[k] for k in keys), []).append(r)
    out = {}
    for values, rs in cells.items():
        ok = [r["metric_mrad"] for r in rs if not r["unstable"]]
        out[values] = (sum(ok) / len(ok) if ok else math.nan, len(ok) < len(rs))
    return keys, out


def plot_sweep(result: dict, out_dir: Path) -> Path:
    """Accuracy over the grid: a line for one swept key, a map for two (cf. Figure 3.12).

    Points where any trial was unstable (failed, non-finite or above ``unstable_above_mrad``)
    are drawn hatched, as the thesis draws its unstable cases at 0.3 mrad.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    keys, cells = _cell_means(result)
    dims = result.get("dimensions", result["grid"])
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    if len(keys) == 1:
        xs = dims[keys[0]]
        ys = [cells.get((x,), (math.nan, True))[0] for x in xs]
        ax.plot(range(len(xs)), ys, "o-", label="mean over trials")
        bad = [i for i, x in enumerate(xs) if cells.get((x,), (0, True))[1]]
        if bad:
            ax.plot(bad, [0] * len(bad), "rx", ms=10, label="unstable trial")
        ax.set_xticks(range(len(xs)), [str(x) for x in xs])
        ax.set_xlabel(keys[0])
        ax.legend()
    else:
        xs, ys = dims[keys[0]], dims[keys[1]]
        z = np.full((len(ys), len(xs)), np.nan)
        unstable = np.zeros_like(z, dtype=bool)
        for i, y in enumerate(ys):
            for j, x in enumerate(xs):
                m, u = cells.get((x, y), (math.nan, True))
                z[i, j], unstable[i, j] = m, u
        im = ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap="viridis_r")
        fig.colorbar(im, ax=ax, label="stabilization accuracy [mrad]")
        for i in range(len(ys)):
            for j in range(len(xs)):
                if unstable[i, j]:
                    ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False,
                                               hatch="xx", edgecolor="red", lw=0))
                elif np.isfinite(z[i, j]):
                    # viridis_r is bright at low values: dark text there, light text elsewhere
                    dark = im.norm(z[i, j]) < 0.6
                    ax.text(j, i, f"{z[i, j]:.3f}", ha="center", va="center", fontsize=7,
                            color="black" if dark else "white")
        ax.set_xticks(range(len(xs)), [str(x) for x in xs], rotation=45)
        ax.set_yticks(range(len(ys)), [str(y) for y in ys])
        ax.set_xlabel(keys[0])
        ax.set_ylabel(keys[1])
    ax.set_title(f"{result['title']}\n{result['metric']} (hatched/x: unstable)", fontsize=10)
    if len(keys) == 1:
        ax.set_ylabel("stabilization accuracy [mrad]")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(out_dir) / "sweep.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
