"""The supervisor scenario end to end on the built-in FMU: bounded with it, diverging without.

examples/supervisor_{off,on}.toml, shortened: the identifier learns with a fixed PID, then the
tuner (eta 0.05, alpha 0.9, Kp band past the stability limit) takes over.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from cosim import config, scenario
from cosim.recording import load_run

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TUNER_ON_S = 9.0
STOP_S = 16.0


def run_example(name: str, out: Path):
    cfg = config.load(EXAMPLES / name, stop_time=STOP_S)
    cfg = dataclasses.replace(cfg, events=tuple(
        dataclasses.replace(ev, time_s=TUNER_ON_S) if ev.option == "tuner_enabled" else ev
        for ev in cfg.events))
    outcome = scenario.run(cfg, out, progress=False, plots=False)
    assert outcome.summary["status"] == "completed"
    r = load_run(out)
    last = r.time >= STOP_S - 4.0
    err = r.signals["elevation.error"][last]
    u = r.signals["elevation.u"][last]
    return r, {
        "err_rms": float(np.sqrt(np.mean(err**2))),
        "saturated": float(np.mean(np.abs(u) > 0.999)),
        "min_scale": float(np.min(r.signals["elevation.gain_scale"])),
        "interventions": float(r.signals["elevation.supervisor_interventions"][-1]),
        "ready_s": float(r.time[np.argmax(r.signals["elevation.ident_ready"] > 0.5)]),
    }


def test_supervisor_keeps_the_unstable_corner_bounded(tmp_path):
    r_off, off = run_example("supervisor_off.toml", tmp_path / "off")
    r_on, on = run_example("supervisor_on.toml", tmp_path / "on")
    assert on["ready_s"] < TUNER_ON_S  # the supervisor has a model when the tuner starts
    before = r_off.time < TUNER_ON_S
    err_before = float(np.sqrt(np.mean(r_off.signals["elevation.error"][before] ** 2)))
    # without: the tuner's Kp runs to its limit, the actuator saturates, the error explodes
    assert off["saturated"] > 0.5
    assert off["err_rms"] > 10 * err_before
    assert off["interventions"] == 0 and off["min_scale"] == 1.0
    # with: gains scaled back, no saturation, error no worse than in the fixed-gain phase
    assert on["interventions"] > 0 and on["min_scale"] < 1.0
    assert on["saturated"] < 0.01
    assert on["err_rms"] < 2 * err_before
    assert on["err_rms"] < 0.05 * off["err_rms"]
