"""Shared steps of the FMU tests: a one-axis scenario file on a plant table, and a plant
configured, activated and stepped through an input sequence."""

from __future__ import annotations

from pathlib import Path

import numpy as np

H = 1e-3


def write_scenario(path: Path, plant: str, mapping: str, stop: float = 0.2) -> Path:
    """A one-axis (elevation) P-loop scenario on the plant table ``plant``."""
    path.write_text(f"""
[simulation]
stop_time_s = {stop}
[plant]
{plant}
[plant.mapping.elevation]
{mapping}
accel = 0.0
hull_rate = 0.0
[controller.elevation]
tuner.enabled = false
ident.enabled = false
friction.enabled = false
unbalance.enabled = false
[command.elevation]
shape = "constant"
amplitude_dps = 20.0
rate_limit_dps2 = 0.0
[recording]
every = 1
plots = false
csv = false
mat = false
""")
    return path


def run_plant(plant, inputs, u, outputs=None, h: float = H):
    """Configure, activate, and step ``len(u)`` periods; the outputs after every step."""
    outputs = list(outputs or plant.output_names)
    plant.configure(inputs, outputs)
    plant.activate(0.0)
    y = np.zeros(len(outputs))
    rows = []
    try:
        for k, uk in enumerate(u):
            plant.write(np.atleast_1d(np.asarray(uk, dtype=float)))
            plant.advance(k * h, h)
            plant.read(y)
            rows.append(y.copy())
    finally:
        plant.deactivate()
        plant.close()
    return {n: np.array(rows)[:, i] for i, n in enumerate(outputs)}
