"""SIGKILL at each stage of a run leaves exactly what docs/config.md promises.

Stages: start-up (before the first flush), mid-run, and during each export (CSV, .mat,
figures). Each test waits for an observable sign of its stage (a file appearing, a size
reached), kills ``cosim run`` with SIGKILL and checks the run directory:

- only the documented files, plus temporary files named after the killed process;
- every file under its own name complete (no truncated CSV, .mat, PNG, JSON or TOML);
- ``summary.json`` absent before the exports, ``"exporting"`` during them, each export it
  marks as done complete, never ``completed``;
- ``load_run`` reads the time series up to the last flush.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import tomllib
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from cosim.recording import (
    CONFIG_FILE,
    CSV_FILE,
    DATA_FILE,
    HEADER_FILE,
    MAT_FILE,
    PLOTS_DIR,
    SUMMARY_FILE,
    is_temporary,
    load_run,
    temporary_files,
)

#: the files docs/config.md lists for a run directory
DOCUMENTED = {CONFIG_FILE, HEADER_FILE, DATA_FILE, CSV_FILE, MAT_FILE, SUMMARY_FILE, PLOTS_DIR}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_END = b"IEND\xaeB`\x82"

#: a long run, recorded at every period, flushed twice per simulated second
MID_RUN = """
[simulation]
stop_time_s = 600.0
[plant.parameters]
terrain = 1
[controller.elevation]
[controller.traverse]
[recording]
every = 1
flush_interval_s = 0.5
"""

#: no flush before the end of the run: the whole run is "before the first flush"
START_UP = """
[simulation]
stop_time_s = 600.0
[controller.elevation]
[recording]
every = 100
flush_interval_s = 600.0
"""

#: runs to its end quickly and has large exports (every period of both axes recorded)
EXPORTS = MID_RUN.replace("stop_time_s = 600.0", "stop_time_s = 40.0")


def start(tmp_path: Path, text: str, *extra: str, quiet: bool = True
          ) -> tuple[subprocess.Popen, Path]:
    """Start ``cosim run`` on ``text`` into ``tmp_path/run`` (temporary files kept inside)."""
    cfg = tmp_path / "scenario.toml"
    cfg.write_text(textwrap.dedent(text))
    out = tmp_path / "run"
    scratch = tmp_path / "tmp"
    scratch.mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(scratch)}
    cmd = [sys.executable, "-m", "cosim.cli", "run", str(cfg), "--out", str(out),
           *(["-q"] if quiet else []), *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=tmp_path)
    return proc, out


def wait_for(proc: subprocess.Popen, condition: Callable[[], bool], what: str,
             timeout: float = 600.0) -> None:
    """Poll until ``condition()``; a run that ends first fails the test.

    The timeout only guards against a hang (a cold numba cache compiles for a while first).
    """
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        try:
            if condition():
                return
        except (OSError, ValueError):  # a file read while it is being replaced
            pass
        if proc.poll() is not None:
            out, err = proc.communicate()
            raise AssertionError(f"the run ended before {what} (exit {proc.returncode}): {err}")
        time.sleep(0.001)
    proc.kill()
    raise AssertionError(f"no {what} in time")


def kill(proc: subprocess.Popen) -> None:
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL


def temp_of(out: Path, name: str) -> Callable[[], bool]:
    """True once the temporary file of ``name`` (in ``out`` or ``out/plots``) exists."""
    return lambda: any(p.name.startswith(f".{name}") for p in temporary_files(out))


def rows_flushed(out: Path, chunks: int) -> Callable[[], bool]:
    def cond() -> bool:
        header = json.loads((out / HEADER_FILE).read_text())
        size = (out / DATA_FILE).stat().st_size
        return size >= chunks * header["chunk_rows"] * len(header["columns"]) * 8
    return cond


def csv_complete(path: Path, data: np.ndarray, columns: list[str]) -> None:
    """The CSV has the header, one line per recorded row and ends with the last row."""
    text = path.read_text()
    assert text.endswith("\n")
    lines = text.splitlines()
    assert lines[0].split(",") == columns
    assert len(lines) == data.shape[0] + 1
    if data.shape[0]:
        last = np.array([float(x) for x in lines[-1].split(",")])
        np.testing.assert_allclose(last, data[-1], rtol=1e-9, atol=0)


def mat_complete(path: Path, data: np.ndarray) -> None:
    from scipy.io import loadmat

    m = loadmat(path, squeeze_me=True, struct_as_record=False)
    assert np.asarray(m["time"]).size == data.shape[0]
    np.testing.assert_array_equal(np.atleast_1d(m["time"]), data[:, 0])


def png_complete(path: Path) -> None:
    b = path.read_bytes()
    assert b.startswith(PNG_SIGNATURE) and b.endswith(PNG_END), f"{path.name} is truncated"


def check_promise(out: Path, pid: int) -> dict:
    """What docs/config.md promises about a run directory at any moment; returns the summary.

    Holds for a finished run and for one killed at any point (``pid`` is the process that
    wrote it: only its temporary files may be left).
    """
    if not out.exists():
        return {}
    names = {p.name for p in out.iterdir()}
    for t in temporary_files(out):  # a kill cannot clean up; its temporary files name the process
        assert t.name.endswith(f".tmp-{pid}"), t
    assert {n for n in names if not is_temporary(n)} <= DOCUMENTED
    if (out / PLOTS_DIR).exists():
        for p in (out / PLOTS_DIR).iterdir():
            assert is_temporary(p) or p.suffix == ".png", p
    if (out / CONFIG_FILE).exists():
        tomllib.loads((out / CONFIG_FILE).read_text())
    if not (out / HEADER_FILE).exists():
        assert not names & {SUMMARY_FILE, CSV_FILE, MAT_FILE, PLOTS_DIR}
        return {}
    run = load_run(out)
    columns = run.header["columns"]
    data = np.column_stack([run.signals[c] for c in columns]) if run.time.size \
        else np.zeros((0, len(columns)))
    if run.time.size > 1:
        np.testing.assert_allclose(np.diff(run.time), run.sample_dt, rtol=1e-9)  # no torn rows
    summary = json.loads((out / SUMMARY_FILE).read_text()) if (out / SUMMARY_FILE).exists() \
        else {}
    exports = summary.get("exports", {})
    if summary:
        # every summary on disk says which exports are complete ...
        assert set(exports) <= {"csv", "mat", "plots"}, summary.get("exports")
        assert "exports" in summary, f"status {summary.get('status')!r} without 'exports'"
        assert summary.get("run_status") in ("completed", "failed", "interrupted")
        assert summary.get("status") in ("exporting", summary["run_status"], "failed",
                                         "interrupted")
        # ... and is written once the whole run is on disk
        assert run.time.size == summary.get("samples_recorded")
        if summary["status"] == "completed":
            assert all(exports.values()), exports
    if (out / CSV_FILE).exists():
        csv_complete(out / CSV_FILE, data, columns)
    else:
        assert not exports.get("csv")
    if (out / MAT_FILE).exists():
        mat_complete(out / MAT_FILE, data)
    else:
        assert not exports.get("mat")
    for png in (out / PLOTS_DIR).glob("*.png"):
        png_complete(png)
    if exports.get("plots"):
        for name in summary["plots"]:
            png_complete(out / PLOTS_DIR / name)
    return summary


def killed_summary(out: Path, pid: int) -> dict:
    """:func:`check_promise` for a killed run: never ``completed``, ``exporting`` if any."""
    summary = check_promise(out, pid)
    assert summary.get("status", "exporting") == "exporting", summary.get("status")
    return summary


@pytest.mark.parametrize("when", ["run directory created", "header written"])
def test_kill_during_start_up(tmp_path, when):
    proc, out = start(tmp_path, START_UP)
    cond = out.exists if when == "run directory created" else (out / HEADER_FILE).exists
    wait_for(proc, cond, when)
    kill(proc)
    assert killed_summary(out, proc.pid) == {}
    if (out / HEADER_FILE).exists():
        run = load_run(out)
        assert run.time.size == 0 and run.summary == {}
        assert "elevation.kp" in run.signals
    assert not (out / CSV_FILE).exists() and not (out / MAT_FILE).exists()


def test_kill_mid_run_keeps_the_flushed_data(tmp_path):
    proc, out = start(tmp_path, MID_RUN, "--no-plots")
    wait_for(proc, rows_flushed(out, 3), "three flushed chunks")
    kill(proc)
    assert killed_summary(out, proc.pid) == {}
    run = load_run(out)
    header = json.loads((out / HEADER_FILE).read_text())
    assert run.summary == {}  # killed: no summary, but the data are readable
    assert run.time.size >= 3 * header["chunk_rows"]
    assert run.time[0] == 0.0
    for name in ("plant.gyro_el", "elevation.kp", "traverse.u"):
        assert np.all(np.isfinite(run.signals[name]))
    assert not (out / CSV_FILE).exists() and not (out / MAT_FILE).exists()
    assert temporary_files(out) == []
    # the killed run's extracted FMU is left behind; the next process that opens an FMU
    # removes it (its owner is gone), and nothing of a live process
    scratch = tmp_path / "tmp"
    left = list(scratch.glob(f"cosim-fmu-{proc.pid}-*"))
    assert left, sorted(p.name for p in scratch.iterdir())
    alive = scratch / f"cosim-fmu-{os.getpid()}-mine"
    alive.mkdir()
    again = subprocess.run([sys.executable, "-m", "cosim.cli", "validate", "scenario.toml"],
                           env={**os.environ, "TMPDIR": str(scratch)}, capture_output=True,
                           text=True, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert not any(p.exists() for p in left)
    assert alive.is_dir()


@pytest.mark.parametrize("stage", ["csv", "mat", "plots"])
def test_kill_during_the_exports(tmp_path, stage):
    proc, out = start(tmp_path, EXPORTS)
    if stage == "csv":
        wait_for(proc, temp_of(out, CSV_FILE), "the CSV's temporary file")
    elif stage == "mat":
        wait_for(proc, temp_of(out, MAT_FILE), "the .mat's temporary file")
    else:
        wait_for(proc, lambda: any((out / PLOTS_DIR).glob("*.png")), "a first figure")
    kill(proc)
    summary = killed_summary(out, proc.pid)
    assert summary["status"] == "exporting" and summary["run_status"] == "completed"
    assert summary["exports"] == {"csv": stage != "csv", "mat": stage == "plots",
                                  "plots": False}
    run = load_run(out)
    assert run.time.size == summary["steps"] == 40000  # every period up to the end
    if stage == "csv":
        assert not (out / CSV_FILE).exists()
    if stage == "plots":
        assert (out / CSV_FILE).exists() and (out / MAT_FILE).exists()


def test_a_kill_between_any_two_file_writes_keeps_the_promise(tmp_path, monkeypatch):
    """In-process run: after every file renamed into place, the directory keeps the promise.

    Every file but ``timeseries.f64`` goes through ``atomic_open``; between two of its renames
    nothing else changes under a final name, so this covers a kill at any moment.
    """
    import cosim.recording as recording
    from cosim.cli import main

    cfg = tmp_path / "short.toml"
    cfg.write_text(textwrap.dedent(EXPORTS).replace("40.0", "2.0"))
    out = tmp_path / "run"
    real = recording.atomic_open
    committed: list[tuple[str, str | None]] = []
    broken: list[str] = []  # promises broken after a write (the run itself must go on)

    @contextmanager
    def spy(path, mode="w"):
        with real(path, mode) as f:
            yield f
        try:
            assert temporary_files(out) == []  # one file at a time, cleaned up
            summary = check_promise(out, os.getpid())
        except AssertionError as exc:
            broken.append(f"after writing {Path(path).name}: {exc}")
            summary = {}
        committed.append((Path(path).name, summary.get("status")))

    monkeypatch.setattr(recording, "atomic_open", spy)
    assert main(["run", str(cfg), "--out", str(out), "-q"]) == 0
    assert broken == []
    names = [n for n, _ in committed]
    assert names[:2] == [CONFIG_FILE, HEADER_FILE]
    assert names.index(CSV_FILE) < names.index(MAT_FILE) < names.index("elevation_gyro.png")
    assert committed[-1] == (SUMMARY_FILE, "completed")
    statuses = [st for n, st in committed if n == SUMMARY_FILE]
    assert statuses == ["exporting"] * 4 + ["completed"]  # start, after each export, final
    summary = json.loads((out / SUMMARY_FILE).read_text())
    assert summary["exports"] == {"csv": True, "mat": True, "plots": True}
    assert len(summary["plots"]) >= 3


def _tiny_run(run_dir: Path, rows: int = 50) -> None:
    """A run directory written by the recorder alone (one axis, its gyro mapped)."""
    from cosim.recording import Recorder, write_text_atomic

    run_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(run_dir / CONFIG_FILE, 'axes = ["elevation"]\n'
                      '[plant.mapping.elevation]\ngyro = "gyro_el"\n')
    rec = Recorder(run_dir, ["time", "plant.gyro_el", "elevation.command"], chunk_rows=16,
                   sample_dt=1e-3)
    for k in range(rows):
        rec.append(np.array([k * 1e-3, np.sin(k), 0.0]))
    rec.close()


def test_atomic_open_leaves_the_old_file_on_an_error(tmp_path):
    from cosim.recording import atomic_open, write_text_atomic

    path = write_text_atomic(tmp_path / "a.txt", "old")
    with pytest.raises(RuntimeError), atomic_open(path) as f:
        f.write("half of the new")
        assert temporary_files(tmp_path) == [Path(f.name)] and is_temporary(f.name)
        raise RuntimeError
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_export_all_marks_each_export_and_survives_a_failing_one(tmp_path, monkeypatch):
    import cosim.recording as recording

    _tiny_run(tmp_path)
    written = []
    real = recording.write_summary
    monkeypatch.setattr(recording, "write_summary",
                        lambda d, s: (written.append(json.loads(json.dumps(s))), real(d, s))[1])

    def full_disk(run_dir):
        with recording.atomic_open(Path(run_dir) / MAT_FILE, "wb") as f:
            f.write(b"MATLAB 5.0 half")
            raise OSError(28, "No space left on device")

    monkeypatch.setattr(recording, "export_mat", full_disk)
    summary = recording.export_all(tmp_path, {"status": "completed", "samples_recorded": 50},
                                   csv=True, mat=True, plots=True)
    assert [w["status"] for w in written] == ["exporting"] * 3 + ["failed"]
    assert [w["exports"] for w in written[:3]] == [
        {"csv": False, "mat": False, "plots": False},
        {"csv": True, "mat": False, "plots": False},
        {"csv": True, "mat": False, "plots": True}]
    assert summary["status"] == "failed" and summary["run_status"] == "completed"
    assert "No space left" in summary["export_errors"]["mat"]
    assert "mat" in summary["error"]
    assert not (tmp_path / MAT_FILE).exists() and temporary_files(tmp_path) == []
    assert summary["plots"] == ["elevation_gyro.png", "elevation_stab_error.png"]
    assert check_promise(tmp_path, os.getpid()) == summary


def test_export_all_of_a_run_without_exports_writes_its_status_once(tmp_path):
    from cosim.recording import export_all

    _tiny_run(tmp_path)
    summary = export_all(tmp_path, {"status": "interrupted", "samples_recorded": 50},
                         csv=False, mat=False, plots=False)
    assert summary["status"] == summary["run_status"] == "interrupted"
    assert summary["exports"] == {}
    assert json.loads((tmp_path / SUMMARY_FILE).read_text())["status"] == "interrupted"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([CONFIG_FILE, HEADER_FILE,
                                                                 SUMMARY_FILE, DATA_FILE])
