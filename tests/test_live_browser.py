"""The live page in a real browser: headless Chromium (Debian's ``chromium``) via Playwright.

A run in its own process (as ``cosim run CONFIG --live --wait-start`` makes it) waits for the
page's start button; the test starts it, watches the plotted data grow, changes the tuner's
learning rate on the page, checks the refused write, saves a screenshot, stops the run from the
page and finds the change in the run directory at the time the page reported.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]

pytestmark = pytest.mark.skipif(not os.path.exists(CHROMIUM),
                                reason="Debian's chromium is not installed (.ci/run installs it)")

RUNNER = """
import argparse, sys
from pathlib import Path
from cosim import config, scenario
from cosim.live import monitor_from_args
sc = config.load(Path(sys.argv[1]), ["recording.plots=false", "recording.csv=false",
                                     "recording.mat=false"], float(sys.argv[3]))
args = argparse.Namespace(live="127.0.0.1:0", live_public=False, wait_start=True)
mon = monitor_from_args(args, sc)
try:
    out = scenario.run(sc, Path(sys.argv[2]), progress=False, monitor=mon)
finally:
    mon.close()
sys.exit(out.exit_code)
"""


def _wait_js(page, expr: str, timeout: float = 60.0):
    """Poll a page expression (the page's CSP forbids the string evaluation that Playwright's
    own wait_for_function uses)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        v = page.evaluate(expr)
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {expr}")


def test_live_page_in_chromium(tmp_path):
    playwright = pytest.importorskip("playwright.sync_api")
    run_dir = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", RUNNER,
                             str(ROOT / "examples" / "elevation_apg_tuner.toml"), str(run_dir),
                             "3000"], stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        url = None
        for line in proc.stderr:
            if line.startswith("live page: http"):
                url = line.split(": ", 1)[1].strip()
                break
        assert url and "token=" in url and url.startswith("http://127.0.0.1:")
        errors: list[str] = []
        with playwright.sync_playwright() as p:
            ctx = p.chromium.launch_persistent_context(
                str(tmp_path / "profile"), executable_path=CHROMIUM, headless=True, args=ARGS,
                viewport={"width": 1400, "height": 1000})
            try:
                page = ctx.new_page()
                page.on("pageerror", lambda e: errors.append(str(e)))
                page.goto(url)
                page.wait_for_selector("#btn-start:not([hidden])", timeout=60000)
                assert page.inner_text("#state-loop") == "waiting for start"
                page.click("#btn-start")
                _wait_js(page, "window.cosimLive.points > 20")
                t1, d1 = page.evaluate("[window.cosimLive.lastT, window.cosimLive.draws]")
                _wait_js(page, f"window.cosimLive.lastT > {t1} + 1 && "
                         f"window.cosimLive.draws > {d1} + 2")  # the plots grow
                # a refused write: shown on the page, nothing applied
                page.fill('[data-option="elevation.pid_kp"]', "fast")
                page.click('[data-set="elevation.pid_kp"]')
                _wait_js(page, "window.cosimLive.errors.length > 0")
                assert "expected a number" in page.evaluate("window.cosimLive.errors[0]")
                # a good one: applied at a period boundary, listed with its time
                page.fill('[data-option="elevation.tuner_eta"]', "0.01")
                page.click('[data-set="elevation.tuner_eta"]')
                ev = _wait_js(page, "window.cosimLive.events[0]")
                assert ev["target"] == "elevation.tuner_eta" and ev["value"] == 0.01
                _wait_js(page, "window.cosimLive.bode && "
                         "window.cosimLive.bode.axes.elevation.f_hz")  # the identified model
                _wait_js(page, "window.cosimLive.state.t > "
                         f"{ev['time_s']} + 5")  # some plotted time after the change
                shot = tmp_path / "live_page.png"
                page.screenshot(path=str(shot), full_page=True)
                assert shot.stat().st_size > 10000
                page.click("#btn-stop")
                assert proc.wait(60) == 130  # stopped from the page: interrupted, data kept
                _wait_js(page, "window.cosimLive.state.status")
            finally:
                ctx.close()
        assert errors == []
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    tables = tomllib.loads((run_dir / "events.live.toml").read_text())["events"]
    assert tables == [{"time_s": ev["time_s"], "controller": "elevation.tuner_eta",
                       "value": 0.01, "name": "live"}]
    summary = json.loads((run_dir / "summary.json").read_text())
    live = [e for e in summary["events"] if e["origin"] == "live"]
    assert live == [{"time_s": ev["time_s"], "kind": "controller",
                     "target": "elevation.tuner_eta", "value": 0.01, "name": "live",
                     "origin": "live"}]
    # the change sits on a period boundary that the recorded time series passes through
    rate = summary["rate_hz"]
    assert abs(ev["time_s"] * rate - round(ev["time_s"] * rate)) < 1e-6
    assert summary["simulated_s"] > ev["time_s"]
