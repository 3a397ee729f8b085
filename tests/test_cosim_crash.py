"""SIGINT / SIGTERM end a run with a summary, during the run and during the exports.

(What a SIGKILL leaves at each stage: tests/test_cosim_kill.py.)
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from test_cosim_kill import EXPORTS, MID_RUN, check_promise, start, temp_of, wait_for

from cosim.recording import CSV_FILE, DATA_FILE, HEADER_FILE, load_run, temporary_files


def _wait_for_rows(proc, out: Path, chunks: int, timeout: float = 400.0) -> None:
    """Wait until ``chunks`` flushed chunks are on disk (a cold numba cache compiles first)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise AssertionError(f"run ended early: {proc.communicate()}")
        if (out / HEADER_FILE).exists() and (out / DATA_FILE).exists():
            header = json.loads((out / HEADER_FILE).read_text())
            size = (out / DATA_FILE).stat().st_size
            if size >= chunks * header["chunk_rows"] * len(header["columns"]) * 8:
                return
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("no data flushed in time")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupt_ends_cleanly_with_a_summary(tmp_path, sig):
    proc, out = start(tmp_path, MID_RUN, "--no-plots", quiet=False)
    _wait_for_rows(proc, out, 2)
    os.kill(proc.pid, sig)
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr
    assert "whole [mrad]" in stdout  # the summary table of what ran
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted"
    assert s["interrupted_by"] == signal.Signals(sig).name
    assert 0.5 < s["simulated_s"] < 600.0
    run = load_run(out)
    # everything up to the stop is recorded, the last period included
    assert run.time.size == s["steps"]
    assert run.time[-1] == pytest.approx(s["simulated_s"] - 1e-3)
    assert np.isfinite(s["axes"]["elevation"]["accuracy_mrad"])
    assert (out / "timeseries.csv").exists() and (out / "timeseries.mat").exists()
    assert s["run_status"] == "interrupted" and s["exports"] == {"csv": True, "mat": True}
    assert temporary_files(out) == []
    check_promise(out, proc.pid)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupt_during_the_exports(tmp_path, sig):
    """Ctrl-C / SIGTERM while the CSV is written: exit 130, no half CSV, no temporary file."""
    proc, out = start(tmp_path, EXPORTS)
    wait_for(proc, temp_of(out, CSV_FILE), "the CSV's temporary file")
    os.kill(proc.pid, sig)
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    s = check_promise(out, proc.pid)
    assert s["status"] == "interrupted" and s["run_status"] == "completed"
    assert s["interrupted_during"] == "exports"
    assert s["interrupted_by"] == signal.Signals(sig).name
    assert s["exports"] == {"csv": False, "mat": False, "plots": False}
    assert not (out / CSV_FILE).exists()
    assert temporary_files(out) == []  # removed on the way out
    assert load_run(out).time.size == s["steps"] == 40000
