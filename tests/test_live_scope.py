"""``cosim scope RUN_DIR``: the page on a run directory, finished or still growing."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from cosim import config, scenario
from cosim.live import probe
from cosim.live.bode import bode_of_row
from cosim.live.sources import RunDirSource
from cosim.recording import CONFIG_FILE, DATA_FILE, HEADER_FILE, SUMMARY_FILE

ROOT = Path(__file__).resolve().parents[1]
QUIET = ["recording.plots=false", "recording.csv=false", "recording.mat=false"]

SCOPE = """
import argparse, sys
from cosim.commands import scope
p = argparse.ArgumentParser()
scope.add_arguments(p)
sys.exit(scope.main(p.parse_args(sys.argv[1:])))
"""


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("scope") / "run"
    sc = config.load(ROOT / "examples" / "elevation_apg_tuner.toml", QUIET, 30.0)
    scenario.run(sc, d, progress=False)
    return d


def test_follows_a_growing_run(finished_run, tmp_path):
    """Another process's run: the header and part of the samples, then more, then the end."""
    d = tmp_path / "growing"
    d.mkdir()
    for f in (HEADER_FILE, CONFIG_FILE):
        shutil.copy(finished_run / f, d / f)
    data = (finished_run / DATA_FILE).read_bytes()
    ncols = len(json.loads((d / HEADER_FILE).read_text())["columns"])
    row = 8 * ncols
    half = (len(data) // row // 2) * row
    (d / DATA_FILE).write_bytes(data[:half] + data[half:half + row // 2])  # a row cut short
    src = RunDirSource(d)
    src.poll()
    assert src.history.n == half // row and src.state()["loop"] == "following"
    (d / DATA_FILE).write_bytes(data)
    src.poll()
    assert src.history.n == len(data) // row
    shutil.copy(finished_run / SUMMARY_FILE, d / SUMMARY_FILE)
    src.poll()
    st = src.state()
    assert st["loop"] == "finished" and st["status"]["status"] == "completed"
    meta = src.meta()
    assert not meta["writable"] and meta["axes"] == ["elevation"]
    keys = [k for g in meta["groups"] for k in g["series"]]
    assert {"elevation:gyro", "elevation:ierr", "elevation:kp"} <= set(keys)
    ierr = src.model.compute("elevation:ierr", src.history.data[:src.history.n],
                             src.history.index)
    assert np.all(np.isfinite(ierr)) and np.any(ierr != 0)
    p = src.model.params["elevation"]
    b = bode_of_row("elevation", src.last_values(), src.dt, p.ident_y_scale, p.pid_gain_unit)
    assert len(b["f_hz"]) == len(b["mag_db"]) > 10 and b["ready"]


def test_scope_serves_the_page_read_only(finished_run):
    proc = subprocess.Popen([sys.executable, "-c", SCOPE, str(finished_run)],
                            stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        url = line.split(": ", 1)[1].split()[0]
        assert url.startswith("http://127.0.0.1:") and "token=" in url
        base, token = url.split("/?token=")
        with urllib.request.urlopen(f"{base}/api/meta?token={token}", timeout=10) as r:
            meta = json.loads(r.read())
        assert meta["source"] == "run directory" and not meta["writable"]
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(f"{base}/api/meta", timeout=10)
        assert e.value.code == 401
        s, status, rest = probe.connect(url)
        assert status == 101
        buf = bytearray(rest)
        probe.send_text(s, json.dumps({"type": "set", "target": "elevation.pid_kp",
                                       "value": 1.0, "token": token}))
        while True:
            op, payload = probe.read_message(s, buf)
            m = json.loads(payload) if op == 1 else {}
            if m.get("type") == "error":
                break
        s.close()
        assert "recorded run" in m["error"]
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(10) == 0
