"""Run directories: incremental time-series recording, exports and :func:`load_run`.

Layout of a run directory::

    config.resolved.toml   the scenario with every default filled in (controller parameters too)
    timeseries.json        column names, dtype, sample period (written before the first sample)
    timeseries.f64         the samples: float64 rows, appended about once per simulated second
    timeseries.csv         export at the end of the run (header = column names)
    timeseries.mat         export at the end (MATLAB structs: time, plant.*, elevation.*, ...)
    summary.json           accuracies, gains, friction, identifier, timing (also after Ctrl-C)
    plots/*.png            the figure set of :mod:`cosim.plots`

Column names: ``time``, ``plant.<variable>`` (plant outputs, inputs and diagnostics),
``<axis>.command`` and ``<axis>.<signal>`` (controller signals).

The recorder keeps a small pool of preallocated chunk buffers. The master writes each sample
into the current chunk; a full chunk is handed to a writer thread that appends it to
``timeseries.f64`` (the file is only ever appended to, so a SIGKILL leaves every flushed chunk
readable) while the master fills the next one. Per sample the master's cost is one row copy.

Every other file (header, resolved config, exports, summary, figures) is written through
:func:`atomic_open`: into a temporary name beside it (``.<name>.tmp-<pid>``), flushed to disk
and renamed into place, so a kill at any moment leaves either the complete file or none under
the final name. :func:`export_all` writes the exports of a finished run and keeps
``summary.json`` saying which of them are complete.

Why this module is long: the run directory's files are one contract (what is written when,
what a killed run leaves, what :func:`load_run` reads back), and each part of it is short.
"""

from __future__ import annotations

import json
import os
import queue
import threading
import tomllib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

DATA_FILE = "timeseries.f64"
HEADER_FILE = "timeseries.json"
CSV_FILE = "timeseries.csv"
MAT_FILE = "timeseries.mat"
SUMMARY_FILE = "summary.json"
CONFIG_FILE = "config.resolved.toml"
PLOTS_DIR = "plots"
#: marks the temporary name of a file being written (``.<name>.tmp-<pid>``)
TEMP_MARK = ".tmp-"
#: the exports :func:`export_all` can write, in the order it writes them
EXPORTS = ("csv", "mat", "plots")
#: every file a run writes into its directory (docs/config.md, "The run directory"); the
#: plant's own files (a bench's timing log, the virtual board's events) included
RUN_FILES = ("timeseries.*", SUMMARY_FILE, CONFIG_FILE, "config.replay.toml",
             "events.live.toml", "timing.npz", "timing.json", "virtual_board_events.jsonl",
             f"{PLOTS_DIR}/*.png")

__all__ = ["DATA_FILE", "HEADER_FILE", "CSV_FILE", "MAT_FILE", "SUMMARY_FILE", "CONFIG_FILE",
           "PLOTS_DIR", "TEMP_MARK", "EXPORTS", "Recorder", "Run", "atomic_open",
           "write_text_atomic", "temporary_name", "is_temporary", "temporary_files", "RUN_FILES",
           "clear_run",
           "read_header", "read_data", "load_run", "export_csv", "export_mat", "export_all",
           "jsonable", "write_summary"]


# --------------------------------------------------------------------------------------------
# atomic files


def temporary_name(path: Path) -> Path:
    """The temporary name :func:`atomic_open` writes ``path`` under (same directory)."""
    path = Path(path)
    return path.with_name(f".{path.name}{TEMP_MARK}{os.getpid()}")


def is_temporary(path: str | Path) -> bool:
    """True for a name :func:`temporary_name` makes (a file a kill may leave behind)."""
    name = Path(path).name
    return name.startswith(".") and TEMP_MARK in name


def temporary_files(run_dir: str | Path) -> list[Path]:
    """Temporary files left in a run directory (and its ``plots/``) by a killed run."""
    run_dir = Path(run_dir)
    found = [p for d in (run_dir, run_dir / PLOTS_DIR) if d.is_dir()
             for p in d.iterdir() if is_temporary(p)]
    return sorted(found)


def clear_run(run_dir: str | Path) -> None:
    """Remove a previous run's files (and what a killed one left half-written) from
    ``run_dir``; anything else in it stays."""
    run_dir = Path(run_dir)
    for f in [*temporary_files(run_dir), *(f for p in RUN_FILES for f in run_dir.glob(p))]:
        f.unlink(missing_ok=True)


def _fsync_dir(directory: Path) -> None:
    # the rename itself is durable only once the directory entry is on disk; best effort
    # (some file systems refuse to open a directory)
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_open(path: str | Path, mode: str = "w") -> Iterator[Any]:
    """Open a temporary file beside ``path``; on success it replaces ``path``.

    The file is flushed and fsynced before :func:`os.replace`, so the final name only ever
    names a complete file. On any exception (KeyboardInterrupt too) the temporary file is
    removed and ``path`` is left as it was.

    Parameters
    ----------
    path : str or Path
        Final name of the file.
    mode : {"w", "wb"}
        Text (UTF-8) or binary.

    Yields
    ------
    file object
        Open for writing; pass it to ``np.savetxt``, ``scipy.io.savemat``, ``fig.savefig``...
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', not {mode!r}")
    path = Path(path)
    tmp = temporary_name(path)
    f = open(tmp, mode, encoding="utf-8" if mode == "w" else None)  # noqa: SIM115
    try:
        yield f
        f.flush()
        os.fsync(f.fileno())
        f.close()
        os.replace(tmp, path)
    except BaseException:
        f.close()
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through :func:`atomic_open` (e.g. ``config.resolved.toml``)."""
    with atomic_open(path, "w") as f:
        f.write(text)
    return Path(path)


class Recorder:
    """Append-only chunked recorder with a writer thread.

    Parameters
    ----------
    run_dir : Path
        Directory to write into (created).
    names : sequence of str
        Column names; the first must be ``time``.
    chunk_rows : int
        Rows per chunk (one flush each); about one simulated second of samples.
    sample_dt : float
        Time between recorded samples (controller period times the decimation).
    meta : dict
        Extra header entries.
    n_buffers : int
        Chunks in the pool; the master waits for the writer only if all are in flight.
    """

    def __init__(self, run_dir: Path, names: list[str], *, chunk_rows: int, sample_dt: float,
                 meta: dict | None = None, n_buffers: int = 4):
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if names[0] != "time":
            raise ValueError("the first column must be 'time'")
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"duplicate column names: {dup}")
        self.names = list(names)
        self.ncols = len(names)
        self.chunk_rows = max(1, int(chunk_rows))
        header = {"columns": self.names, "dtype": "<f8", "sample_dt": sample_dt,
                  "chunk_rows": self.chunk_rows, **(meta or {})}
        # the data file first: a header on disk always has its (maybe empty) data file
        self._file = open(self.run_dir / DATA_FILE, "wb", buffering=0)  # noqa: SIM115
        try:
            write_text_atomic(self.run_dir / HEADER_FILE, json.dumps(header, indent=1))
        except BaseException:
            self._file.close()
            raise
        self._free: queue.Queue = queue.Queue()
        for _ in range(max(2, n_buffers)):
            self._free.put(np.zeros((self.chunk_rows, self.ncols)))
        self._todo: queue.Queue = queue.Queue()
        self._error: BaseException | None = None
        self.rows_written = 0
        self.wait_s = 0.0  # time the master waited for a free chunk
        self._thread = threading.Thread(target=self._writer, name="recorder", daemon=True)
        self._thread.start()
        #: current chunk and the next free row in it (the master writes ``buf[row]``)
        self.buf: np.ndarray = self._free.get()
        self.row = 0
        self.closed = False

    def _writer(self) -> None:
        while True:
            item = self._todo.get()
            if item is None:
                return
            buf, n = item
            try:
                if self._error is None:
                    self._file.write(memoryview(buf[:n]).cast("B"))
                    self.rows_written += n
            except BaseException as exc:  # noqa: BLE001 - reported by flush()/close()
                self._error = exc
            finally:
                self._free.put(buf)

    def flush(self) -> None:
        """Hand the current chunk to the writer and continue in a fresh one."""
        if self._error is not None:
            raise OSError(f"recording to {self.run_dir} failed: {self._error}")
        if self.row == 0:
            return
        self._todo.put((self.buf, self.row))
        try:
            self.buf = self._free.get_nowait()
        except queue.Empty:
            import time

            t0 = time.perf_counter()
            self.buf = self._free.get()
            self.wait_s += time.perf_counter() - t0
        self.row = 0

    def append(self, values: np.ndarray) -> None:
        """Append one sample (slow path; the master writes into ``buf[row]`` itself)."""
        self.buf[self.row] = values
        self.row += 1
        if self.row == self.chunk_rows:
            self.flush()

    def close(self) -> None:
        """Flush what is left and stop the writer. Safe to call more than once."""
        if self.closed:
            return
        self.closed = True
        try:
            if self.row:
                self._todo.put((self.buf, self.row))
                self.row = 0
        finally:
            self._todo.put(None)
            self._thread.join()
            self._file.close()
        if self._error is not None:
            raise OSError(f"recording to {self.run_dir} failed: {self._error}")


# --------------------------------------------------------------------------------------------
# reading


def read_header(run_dir: Path) -> dict:
    """``timeseries.json`` of a run directory: columns, dtype, sample period, chunk rows."""
    p = Path(run_dir) / HEADER_FILE
    return json.loads(p.read_text())


def read_data(run_dir: Path, mmap: bool = False) -> np.ndarray:
    """The recorded samples as an (n, ncols) array; a partly written last row is dropped."""
    run_dir = Path(run_dir)
    header = read_header(run_dir)
    ncols = len(header["columns"])
    path = run_dir / DATA_FILE
    size = path.stat().st_size if path.exists() else 0
    nrows = size // (8 * ncols)
    if nrows == 0:
        return np.zeros((0, ncols))
    if mmap:
        return np.memmap(path, dtype="<f8", mode="r", shape=(nrows, ncols))
    return np.fromfile(path, dtype="<f8", count=nrows * ncols).reshape(nrows, ncols)


@dataclass
class Run:
    """One run directory, as read by :func:`load_run`."""

    path: Path
    time: np.ndarray
    signals: dict[str, np.ndarray]
    config: dict
    summary: dict
    dt: float
    sample_dt: float
    header: dict = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return list(self.signals)

    @property
    def axes(self) -> list[str]:
        return list(self.config.get("axes", []))

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]


def load_run(run_dir: str | Path, mmap: bool = False) -> Run:
    """Read a run directory (complete, interrupted or killed).

    ``mmap=True`` maps the samples instead of reading them (long runs recorded at every
    period: the columns are read from disk when used).

    Returns
    -------
    Run
        ``.time`` (s), ``.signals`` (column name -> ndarray, including ``time``), ``.config``
        (resolved scenario), ``.summary`` (``{}`` if the run was killed before writing it),
        ``.dt`` (controller period, s) and ``.sample_dt`` (time between recorded samples).
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise FileNotFoundError(f"no run directory {run_dir}")
    config: dict[str, Any] = {}
    cp = run_dir / CONFIG_FILE
    if cp.exists():
        config = tomllib.loads(cp.read_text())
    elif (run_dir / "config.resolved.json").exists():
        config = json.loads((run_dir / "config.resolved.json").read_text())
    summary = {}
    sp = run_dir / SUMMARY_FILE
    if sp.exists():
        try:
            summary = json.loads(sp.read_text())
        except json.JSONDecodeError:
            summary = {}
    if (run_dir / HEADER_FILE).exists():  # a missing data file reads as zero samples
        header = read_header(run_dir)
        data = read_data(run_dir, mmap=mmap)
        names = header["columns"]
    elif (run_dir / CSV_FILE).exists():
        with open(run_dir / CSV_FILE) as f:
            names = f.readline().strip().split(",")
        data = np.loadtxt(run_dir / CSV_FILE, delimiter=",", skiprows=1, ndmin=2)
        header = {"columns": names}
    else:
        raise FileNotFoundError(f"{run_dir} holds no time series ({DATA_FILE} or {CSV_FILE})")
    signals = {n: data[:, i] for i, n in enumerate(names)}
    rate = float(config.get("simulation", {}).get("rate_hz", header.get("rate_hz", 1000.0)))
    dt = 1.0 / rate
    sample_dt = float(header.get("sample_dt", dt))
    return Run(path=run_dir, time=signals["time"], signals=signals, config=config,
               summary=summary, dt=dt, sample_dt=sample_dt, header=header)


# --------------------------------------------------------------------------------------------
# exports


def export_csv(run_dir: Path, rows_per_block: int = 20000) -> Path:
    """Write ``timeseries.csv`` from the recorded samples (streamed, block by block).

    Written through :func:`atomic_open`: a kill leaves the complete CSV or none.

    Returns
    -------
    Path
        The CSV file.
    """
    run_dir = Path(run_dir)
    header = read_header(run_dir)
    data = read_data(run_dir, mmap=True)
    out = run_dir / CSV_FILE
    with atomic_open(out, "w") as f:
        f.write(",".join(header["columns"]) + "\n")
        for i in range(0, data.shape[0], rows_per_block):
            np.savetxt(f, np.asarray(data[i:i + rows_per_block]), fmt="%.10g", delimiter=",")
    return out


def _mat_name(s: str) -> str:
    out = "".join(c if c.isalnum() or c == "_" else "_" for c in s)
    if not out or not out[0].isalpha():
        out = "x" + out
    return out[:63]


def export_mat(run_dir: Path) -> Path:
    """Write ``timeseries.mat``: ``time`` plus one struct per prefix (``plant``, axes).

    Written through :func:`atomic_open`: a kill leaves the complete file or none.

    Returns
    -------
    Path
        The .mat file.
    """
    from scipy.io import savemat

    run_dir = Path(run_dir)
    header = read_header(run_dir)
    data = read_data(run_dir, mmap=True)
    mdict: dict[str, Any] = {}
    for i, name in enumerate(header["columns"]):
        col = np.ascontiguousarray(data[:, i]).reshape(-1, 1)
        prefix, _, rest = name.partition(".")
        if rest:
            mdict.setdefault(_mat_name(prefix), {})[_mat_name(rest)] = col
        else:
            mdict[_mat_name(name)] = col
    mdict["column_names"] = np.array(header["columns"], dtype=object)
    out = run_dir / MAT_FILE
    with atomic_open(out, "wb") as f:
        savemat(f, mdict, do_compression=False, long_field_names=True)
    return out


def export_all(run_dir: Path, summary: dict, *, csv: bool = True, mat: bool = True,
               plots: bool = True, stream=None) -> dict:
    """Write the exports of a finished run, keeping ``summary.json`` in step with them.

    The sequence (each summary write is atomic):

    1. ``summary.json`` with ``status = "exporting"``, ``run_status`` = the run's own status
       (``completed``, ``failed``, ``interrupted``) and ``exports`` = each requested export
       mapped to false;
    2. per export (CSV, .mat, figures, in that order): write it atomically, set its entry to
       true and rewrite the summary;
    3. ``summary.json`` with ``status`` = the run's status.

    So ``status == "completed"`` is only ever on disk once every requested export is complete.
    An export that raises ``Exception`` is recorded in ``export_errors`` and the others are still
    written; the final status is then ``"failed"`` (a completed run) with the export named in
    ``error``. Ctrl-C during the exports ends them: the final status is ``"interrupted"``.

    Parameters
    ----------
    run_dir : Path
        The run directory (``timeseries.json`` and ``timeseries.f64`` written and closed).
    summary : dict
        The run's summary; ``summary["status"]`` is the run's status. Updated in place.
    csv, mat, plots : bool
        Which exports to write.
    stream : file object, optional
        Where to say what is being written (nothing when None).

    Returns
    -------
    dict
        The final summary (the same object), as written.
    """
    run_dir = Path(run_dir)
    wanted = [name for name, on in zip(EXPORTS, (csv, mat, plots), strict=True) if on]
    run_status = summary.get("run_status", summary.get("status"))
    summary["run_status"] = run_status
    summary["exports"] = {name: False for name in wanted}
    errors: dict[str, str] = {}
    interrupted = False
    if wanted:
        summary["status"] = "exporting"
        write_summary(run_dir, summary)
        if stream is not None:
            labels = {"csv": "CSV", "mat": ".mat", "plots": "plots"}
            stream.write(f"writing {', '.join(labels[w] for w in wanted)} ...\n")
            stream.flush()
    try:
        for name in wanted:
            try:
                if name == "csv":
                    export_csv(run_dir)
                elif name == "mat":
                    export_mat(run_dir)
                else:
                    from cosim.plots import plot_run

                    summary["plots"] = [p.name for p in plot_run(run_dir)]
            except Exception as exc:  # noqa: BLE001 - one failed export must not cost the others
                errors[name] = f"{type(exc).__name__}: {exc}"
                continue
            summary["exports"][name] = True
            write_summary(run_dir, summary)
    except KeyboardInterrupt:
        interrupted = True
    status = run_status
    if errors:
        summary["export_errors"] = errors
        if status == "completed":
            status = "failed"
            summary["error"] = "export failed: " + "; ".join(f"{k}: {v}"
                                                             for k, v in errors.items())
    if interrupted:
        status = "interrupted"
        summary["interrupted_during"] = "exports"
        if not summary.get("interrupted_by"):
            summary["interrupted_by"] = "SIGINT"  # no handler is installed after the run
    summary["status"] = status
    write_summary(run_dir, summary)
    return summary


def jsonable(x: Any, nonfinite: Callable[[float], Any] | None = None) -> Any:
    """``x`` with numpy values as plain Python, ready for ``json.dumps``.

    JSON has no inf or nan: a non-finite float becomes ``nonfinite(x)``, or None by default.
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v, nonfinite) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v, nonfinite) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist(), nonfinite)
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None if nonfinite is None else nonfinite(x)
    return x


def write_summary(run_dir: Path, summary: dict) -> Path:
    """Write ``summary.json`` through :func:`atomic_open` (a kill never leaves half a file).

    Returns
    -------
    Path
        The summary file.
    """
    return write_text_atomic(Path(run_dir) / SUMMARY_FILE, json.dumps(jsonable(summary), indent=2))
