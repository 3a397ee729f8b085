"""Sweeps: grid expansion, checks before any run, local pool and a real Dask cluster agree."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from cosim.errors import ConfigError
from cosim.sweep import load_sweep, metric_of, point_overrides, run_sweep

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
