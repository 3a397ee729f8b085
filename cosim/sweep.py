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

Why this module is long: a sweep is one pipeline (file, grid, executors, incremental table,
summary, figure) and each step is short; the runs themselves are ordinary ``cosim run`` runs.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.errors import ConfigError
from cosim.recording import jsonable
from cosim.tomlio import load_toml, toml_value
from cosim.validation import check_keys, get_number, get_str

__all__ = [
    "SWEEP_KEYS", "RESULT_FILE", "SUMMARY_FILE", "LEAN", "Sweep", "load_sweep", "point_overrides",
    "run_point", "metric_of", "run_sweep", "format_table", "progress_printer", "plot_sweep",
]

SWEEP_KEYS = ("title", "base", "stop_time_s", "repeats", "metric", "unstable_above_mrad",
              "set", "grid")
RESULT_FILE = "sweep.csv"
SUMMARY_FILE = "sweep.json"
#: every run in a sweep is lean: no exports or figures per point (the sweep has its own)
LEAN = ("recording.csv=false", "recording.mat=false", "recording.plots=false")


@dataclass
class Sweep:
    """A parsed sweep file."""

    path: Path
    base: Path
    title: str
    grid: dict[str, list[Any]]
    fixed: dict[str, Any] = field(default_factory=dict)
    repeats: int = 1
    stop_time_s: float | None = None
    metric: str | None = None
    unstable_above_mrad: float | None = None

    @property
    def keys(self) -> list[str]:
        return list(self.grid)

    def points(self) -> list[dict]:
        """Every run: grid values x repeats, in a fixed order (the index names the run)."""
        out = []
        for values in itertools.product(*self.grid.values()):
            for trial in range(self.repeats):
                values_by_key = dict(zip(self.keys, values, strict=True))
                out.append({"index": len(out), "values": values_by_key, "trial": trial})
        return out


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file; errors name the key path like scenario configs do."""
    path = Path(path)
    raw = load_toml(path)
    check_keys(raw, SWEEP_KEYS, "")
    base = get_str(raw, "base", "")
    base_path = (path.parent / base).resolve()
    if not base_path.is_file():
        raise ConfigError("base", f"scenario file {base!r} not found next to {path.name}")
    grid = raw.get("grid")
    if not isinstance(grid, dict) or not grid:
        raise ConfigError("grid", "expected a table of 'key.path' = [values...] with at least "
                          "one swept key")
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
    stop = raw.get("stop_time_s")
    return Sweep(
        path=path, base=base_path, title=raw.get("title", path.stem), grid=grid, fixed=fixed,
        repeats=get_number(raw, "repeats", "", 1, minimum=1, integer=True),
        stop_time_s=None if stop is None else get_number(raw, "stop_time_s", "", minimum=0,
                                                         exclusive_min=True),
        metric=raw.get("metric"),
        unstable_above_mrad=raw.get("unstable_above_mrad"),
    )


def point_overrides(sweep: Sweep, point: dict, base_seed: int) -> list[str]:
    """The ``--set`` overrides of one run."""
    items = {**sweep.fixed, **point["values"]}
    sets = [f"{k}={toml_value(v)}" for k, v in items.items()]
    sets.append(f"simulation.seed={base_seed + point['trial']}")
    return [*LEAN, *sets]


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
    row = {"index": point["index"], **point["values"], "trial": point["trial"],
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
    # check the base and every override once here, before any worker starts
    base_cfg = config.load(sweep.base, [f"{k}={toml_value(v)}" for k, v in sweep.fixed.items()],
                      sweep.stop_time_s)
    seed = base_cfg.simulation.seed if base_seed is None else base_seed
    points = sweep.points()
    for point in points:
        config.load(sweep.base, point_overrides(sweep, point, seed), sweep.stop_time_s)
    jobs = [(str(sweep.base), point_overrides(sweep, p, seed), sweep.stop_time_s,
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
        "title": sweep.title, "base": sweep.base.name, "status": status,
        "grid": sweep.grid, "fixed": sweep.fixed, "repeats": sweep.repeats,
        "stop_time_s": sweep.stop_time_s or base_cfg.simulation.stop_time_s,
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
    keys = list(result["grid"])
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
    keys = list(result["grid"])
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
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    if len(keys) == 1:
        xs = result["grid"][keys[0]]
        ys = [cells.get((x,), (math.nan, True))[0] for x in xs]
        ax.plot(range(len(xs)), ys, "o-", label="mean over trials")
        bad = [i for i, x in enumerate(xs) if cells.get((x,), (0, True))[1]]
        if bad:
            ax.plot(bad, [0] * len(bad), "rx", ms=10, label="unstable trial")
        ax.set_xticks(range(len(xs)), [str(x) for x in xs])
        ax.set_xlabel(keys[0])
        ax.legend()
    else:
        xs, ys = result["grid"][keys[0]], result["grid"][keys[1]]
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
