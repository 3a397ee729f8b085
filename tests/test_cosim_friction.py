"""The friction compensator on the built-in plant: thesis 5.1.2, and the guard's do-no-harm.

Thesis 5.1.2: full-length (350 s) elevation runs on the APG course with the same seed, once
with the neural friction compensator and once without; the last quarter of the run (after the
compensator has learnt the friction) must be more accurate with it.

The guard (``[controller.<axis>.friction] guard = true`` on the RLS identifier,
docs/controller.md, reading 17):
compensator off against on over the friction laws of the plant and the drive family, judged as
``benchmarks/friction_harm.py`` does (30 s windows slid by 5 s from the start of acting, ratio
of the accuracies on / off; the convergence on the compensated run's own accuracy, the course
taken out by a fixed-gain run). At 2 % of the maximum torque, where the thesis' compensator makes
some windows several times worse, the guarded one stays within 2 % of "off" in every window,
also with the drive family's current-loop lag and gear backlash and on the ISO 8608 terrain;
at 10-25 % it still helps, and on the traverse at 40 km/h it is within 10 % of its final
accuracy 60 s after it starts acting.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from cosim import config, scenario

ROOT = Path(__file__).parent.parent
EXAMPLE = ROOT / "examples" / "elevation_apg_friction.toml"
FAST = ["recording.plots=false", "recording.csv=false", "recording.mat=false",
        "recording.every=50"]


def _harm():
    spec = importlib.util.spec_from_file_location("friction_harm",
                                                  ROOT / "benchmarks" / "friction_harm.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _figures(tmp_path, axis, law, level, variant, stop, condition="course10", fixed=False):
    """Window figures of one variant against the compensator off (same plant, same seed);
    with ``fixed`` also its convergence (on the fixed-gain run)."""
    fh = _harm()
    base = fh.plant_overrides(axis, law, level) + fh.condition_overrides(axis, condition)
    errs = {}
    for name in ("off", variant, *(("fixed",) if fixed else ())):
        errs[name] = fh.run_error(axis, base + fh.variant_overrides(axis, name), stop,
                                  tmp_path / name)
    dt, start = errs[variant][1], errs[variant][2]
    assert start is not None and start < 60.0, start  # the compensator starts acting
    return fh.cell_figures(errs[variant][0], errs["off"][0],
                           errs["fixed"][0] if fixed else None, dt, start)


@pytest.mark.parametrize("variant", ["guarded", "curve"])
@pytest.mark.parametrize("law", [0, 1, 2])
def test_guarded_compensator_does_no_harm_at_2_percent(tmp_path, law, variant):
    fig = _figures(tmp_path, "elevation", law, 2.0, variant, 120.0)
    assert fig["worst"] <= 1.02, fig


@pytest.mark.parametrize("condition", ["lag", "backlash", "iso10", "iso40"])
def test_guarded_compensator_does_no_harm_with_the_drive_family(tmp_path, condition):
    """Stribeck at 2 % with a 5 ms current-loop lag, 0.05 deg of gear backlash, or on the ISO
    8608 terrain at 10 and 40 km/h (judged on the LMS model and on the raw ratio, the guard
    made a window there 1.74 and 1.31 x worse than off)."""
    fig = _figures(tmp_path, "elevation", 1, 2.0, "guarded", 120.0, condition)
    assert fig["worst"] <= 1.02, fig


def test_thesis_compensator_harms_at_2_percent(tmp_path):
    """The case the guard is for: with Stribeck friction at 2 %, the thesis' compensator makes
    a 30 s window far worse than the loop without it (measured: 9 x)."""
    fig = _figures(tmp_path, "elevation", 1, 2.0, "thesis", 120.0)
    assert fig["worst"] > 1.5, fig


@pytest.mark.parametrize(("axis", "law", "level"), [("elevation", 0, 25.0),
                                                     ("elevation", 1, 10.0),
                                                     ("traverse", 2, 10.0)])
def test_guarded_compensator_still_helps_at_10_to_25_percent(tmp_path, axis, law, level):
    fig = _figures(tmp_path, axis, law, level, "guarded", 200.0)
    assert fig["worst"] <= 1.02, fig
    assert fig["final"] < 0.8, fig  # the last 60 s at least 20 % better than without


def test_guarded_compensator_converges_within_60_s(tmp_path):
    """Traverse, Stribeck 10 %, 40 km/h: the window ending 60 s after the start of acting is
    within 10 % of the final accuracy, the mean over the last 60 s (each window over the fixed
    PID's, the course out)."""
    fig = _figures(tmp_path, "traverse", 1, 10.0, "guarded", 150.0, "course40", fixed=True)
    assert fig["worst"] <= 1.02, fig
    assert fig["final"] < 0.5, fig
    assert fig["r60"] <= 1.1 and fig["conv_s"] <= 60.0, fig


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
