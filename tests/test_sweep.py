"""Sweeps: grid expansion, checks before any run, local pool and a real Dask cluster agree."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from cosim.errors import ConfigError
from cosim.sweep import (
    MAX_RUNS,
    load_sweep,
    metric_of,
    point_base,
    point_overrides,
    run_sweep,
)

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def write_sweep(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "sweep.toml"
    base = (EXAMPLES / "elevation_apg_tuner.toml").as_posix()
    path.write_text(f'base = "{base}"\n' + body)
    return path


GRID = """
stop_time_s = 3.0
metric = "elevation.whole"
[grid]
"controller.elevation.tuner.eta" = [0.01, 0.04]
"""


def test_grid_expands_with_repeats_and_seeds(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, """
repeats = 2
[set]
"controller.elevation.ident.enabled" = false
[grid]
"controller.elevation.tuner.eta" = [0.01, 0.02, 0.03]
"controller.elevation.tuner.alpha" = [0.0, 0.5]
"""))
    points = sweep.points()
    assert len(points) == 3 * 2 * 2
    assert [p["index"] for p in points] == list(range(12))
    sets = point_overrides(sweep, points[3], base_seed=7)
    assert "controller.elevation.tuner.eta=0.01" in sets
    assert "controller.elevation.tuner.alpha=0.5" in sets
    assert "controller.elevation.ident.enabled=false" in sets
    assert "simulation.seed=8" in sets  # trial 1 of that point


@pytest.mark.parametrize("body, path", [
    ('[grid]\n"a.b" = []\n', "grid.a.b"),
    ("[grid]\n", "grid"),
    ('stop_tme_s = 1\n[grid]\n"a" = [1]\n', "stop_tme_s"),
    ('[set]\n"x.y" = 1\n[grid]\n"x.y" = [1, 2]\n', "set.x.y"),
])
def test_malformed_sweep_names_the_key(tmp_path, body, path):
    with pytest.raises(ConfigError) as exc:
        load_sweep(write_sweep(tmp_path, body))
    assert exc.value.path == path


def test_bad_override_is_reported_before_any_run(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, """
[grid]
"controller.elevation.tuner.etta" = [0.01]
"""))
    with pytest.raises(ConfigError) as exc:
        run_sweep(sweep, tmp_path / "out", workers=1)
    assert "etta" in str(exc.value) and "eta" in str(exc.value)
    assert not (tmp_path / "out" / "points").exists()


def test_metric_of_reads_windows():
    summary = {"axes": {"elevation": {"windows": {
        "whole": {"accuracy_mrad": 0.5}, "last_quarter": {"accuracy_mrad": 0.2}}}}}
    assert metric_of(summary, None) == 0.2
    assert metric_of(summary, "elevation.whole") == 0.5
    assert metric_of({"status": "failed"}, None) != metric_of({"status": "failed"}, None)  # NaN


@pytest.mark.slow  # starts a process pool and a Dask cluster
def test_local_pool_and_dask_cluster_give_the_same_table(tmp_path):
    distributed = pytest.importorskip("distributed")
    sweep = load_sweep(write_sweep(tmp_path, "unstable_above_mrad = 1e-6\n" + GRID))
    local = run_sweep(sweep, tmp_path / "local", workers=2)
    assert local["finished"] == 2 and local["status"] == "completed"
    rows = list(csv.DictReader((tmp_path / "local" / "sweep.csv").open()))
    assert len(rows) == 2
    assert all(r["unstable"] == "True" for r in rows)  # every run is above 1e-6 mrad
    assert (tmp_path / "local" / "sweep.png").stat().st_size > 0
    saved = json.loads((tmp_path / "local" / "sweep.json").read_text())
    assert [r["index"] for r in saved["rows"]] == [0, 1]

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        remote = run_sweep(sweep, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert remote["executor"].startswith("dask")
    a = [r["metric_mrad"] for r in local["rows"]]
    b = [r["metric_mrad"] for r in remote["rows"]]
    assert a == b  # same seeds, same runs, bit-identical figures wherever they ran
    assert a[0] != a[1]  # and the swept learning rate does change the result


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, GRID))
    with pytest.raises(ConfigError) as exc:
        run_sweep(sweep, tmp_path / "out", scheduler="tcp://127.0.0.1:9",
                  connect_timeout_s=1.0)
    assert exc.value.path == "--scheduler"


MATRIX = """
repeats = 2
[set]
"controller.elevation.ident.enabled" = false
[variants.scenario.slow]
"plant.parameters.speed_kmh" = 10.0
[variants.scenario.fast]
base = "{other}"
"plant.parameters.speed_kmh" = 40.0
[variants.controller.pid]
controller.elevation.tuner.enabled = false
[variants.controller.pid.when.scenario.fast]
"controller.elevation.pid.kp" = 2.5
[variants.controller.tuner]
"controller.elevation.tuner.enabled" = true
[grid]
"plant.parameters.friction_el_nm" = [400.0, 1000.0, 2500.0]
"""


def write_matrix(tmp_path: Path, body: str = MATRIX) -> Path:
    other = tmp_path / "other.toml"
    other.write_text((EXAMPLES / "elevation_apg_friction.toml").read_text())
    return write_sweep(tmp_path, body.replace("{other}", other.name))


def test_variants_cross_each_other_the_grid_and_the_repeats(tmp_path):
    sweep = load_sweep(write_matrix(tmp_path))
    assert sweep.keys == ["scenario", "controller", "plant.parameters.friction_el_nm"]
    points = sweep.points()
    assert len(points) == 2 * 2 * 3 * 2
    seen = {(p["variants"]["scenario"], p["variants"]["controller"],
             p["values"]["plant.parameters.friction_el_nm"], p["trial"]) for p in points}
    assert len(seen) == len(points)  # every combination exactly once
    by = {(p["variants"]["scenario"], p["variants"]["controller"], p["trial"]): p
          for p in points if p["values"]["plant.parameters.friction_el_nm"] == 1000.0}
    slow_pid = point_overrides(sweep, by["slow", "pid", 1], base_seed=3)
    fast_pid = point_overrides(sweep, by["fast", "pid", 0], base_seed=3)
    assert "controller.elevation.tuner.enabled=false" in slow_pid  # a bare dotted key
    assert "plant.parameters.speed_kmh=10.0" in slow_pid and "simulation.seed=4" in slow_pid
    assert not any(s.startswith("controller.elevation.pid.kp") for s in slow_pid)
    assert "controller.elevation.pid.kp=2.5" in fast_pid  # `when` applies to fast only
    assert "controller.elevation.ident.enabled=false" in fast_pid  # [set] everywhere
    # the variant's own base replaces the sweep's; the other variant keeps the sweep's
    assert point_base(sweep, by["fast", "pid", 0]).name == "other.toml"
    assert point_base(sweep, by["slow", "tuner", 0]).name == "elevation_apg_tuner.toml"


@pytest.mark.parametrize("edit, path", [
    (('"controller.elevation.tuner.enabled" = true',
      '"controller.elevation.tuner.enabled" = true\n"plant.parameters.friction_el_nm" = 1.0'),
     "variants.controller.tuner.plant.parameters.friction_el_nm"),  # also swept in [grid]
    (('"controller.elevation.tuner.enabled" = true',
      '"controller.elevation.tuner.enabled" = true\n"plant.parameters.speed_kmh" = 1.0'),
     "variants.controller.tuner.plant.parameters.speed_kmh"),  # set by another dimension
    (("when.scenario.fast", "when.scenario.fats"), "variants.controller.pid.when.scenario"),
    (("when.scenario.fast", "when.senario.fast"), "variants.controller.pid.when.senario"),
    (('base = "{other}"', 'base = "missing.toml"'), "variants.scenario.fast.base"),
    (("[variants.controller.pid]", "[variants.trial.pid]"), "variants.trial"),
    (("[variants.controller.tuner]\n", "[variants.controller.tuner]\nbase = 3\n"),
     "variants.controller.tuner.base"),  # not a string
])
def test_malformed_variants_name_their_key_path(tmp_path, edit, path):
    with pytest.raises(ConfigError) as exc:
        load_sweep(write_matrix(tmp_path, MATRIX.replace(*edit)))
    assert exc.value.path == path


def test_bad_variant_override_is_named_by_its_variant_before_any_run(tmp_path):
    sweep = load_sweep(write_matrix(tmp_path, MATRIX.replace(
        '"controller.elevation.pid.kp" = 2.5', '"controller.elevation.pid.kpp" = 2.5')))
    with pytest.raises(ConfigError) as exc:
        run_sweep(sweep, tmp_path / "out", workers=1)
    assert exc.value.path == "variants.controller.pid.controller.elevation.pid.kpp"
    assert "kp" in exc.value.message
    assert not (tmp_path / "out" / "points").exists()


@pytest.mark.parametrize("body, path", [
    ("repeats = 1099511627776\n" + GRID, "repeats"),  # 2**40
    ("repeats = 3\n[grid]\n" + "".join(f'"k{i}" = [{", ".join(["1"] * 10)}]\n'
                                       for i in range(6)), "grid"),  # 10**6 x 3
])
def test_astronomical_sweep_is_refused_before_it_is_expanded(tmp_path, body, path,
                                                            monkeypatch):
    monkeypatch.setattr("cosim.sweep.Sweep.points", lambda self: pytest.fail("expanded"))
    with pytest.raises(ConfigError) as exc:
        load_sweep(write_sweep(tmp_path, body))
    assert exc.value.path == path and str(MAX_RUNS) in exc.value.message


def test_astronomical_repeats_exit_2_with_one_line(tmp_path, capsys):
    from cosim.cli import main

    code = main(["sweep", str(write_sweep(tmp_path, "repeats = 1099511627776\n" + GRID))])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("cosim sweep: error: repeats:") and "\n" not in err
