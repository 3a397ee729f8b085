"""Thesis 5.1.2 on the built-in plant: the friction compensator improves the accuracy.

Full-length (350 s) elevation runs on the APG course with the same seed, once with the neural
friction compensator and once without; the last quarter of the run (after the compensator has
learnt the friction) must be more accurate with it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim import config, scenario

EXAMPLE = Path(__file__).parent.parent / "examples" / "elevation_apg_friction.toml"
FAST = ["recording.plots=false", "recording.csv=false", "recording.mat=false",
        "recording.every=50"]


@pytest.mark.slow
def test_friction_compensator_beats_the_tuner_alone(tmp_path):
    acc = {}
    for name, extra in (("with", []), ("without", ["controller.elevation.friction.enabled=false"])):
        cfg = config.load(EXAMPLE, FAST + extra)
        out = scenario.run(cfg, tmp_path / name, progress=False)
        assert out.exit_code == 0
        el = out.summary["axes"]["elevation"]
        acc[name] = el["windows"]["last_quarter"]["accuracy_mrad"]
        if name == "with":
            assert el["friction_start_s"] is not None and el["friction_start_s"] < 100.0
            fr = el["friction"]
            assert fr["correlation_last_quarter"] > 0.3  # the estimate follows the friction
    assert acc["with"] < 0.8 * acc["without"], acc
