"""The results page: statistics, verdicts, friction figures and the tables of a real sweep."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cosim.errors import ConfigError
from cosim.results import (
    apply_best_pid,
    best_by,
    claims,
    friction_figures,
    ident_final_sum,
    matrix_tables,
    settling_time,
    stats,
    verdict_effect,
    verdict_value,
)
from cosim.results_page import cell_text, md_table, render
from cosim.sweep import load_sweep, point_overrides, run_sweep

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

#: a matrix on the elevation axis' friction example, and its two thesis rows
MATRIX = f"""
base = "{(EXAMPLES / 'elevation_apg_friction.toml').as_posix()}"
metric = "elevation.whole"
"""
THESIS_ROWS = """
[variants.controller.tuner]
"controller.elevation.friction.enabled" = false
[variants.controller.thesis]
"controller.elevation.friction.enabled" = true
"""

TINY = MATRIX + """
stop_time_s = 2.0
repeats = 2
[variants.scenario.slow]
"plant.parameters.speed_kmh" = 10.0
[variants.scenario.fast]
"plant.parameters.speed_kmh" = 40.0
""" + THESIS_ROWS + """
[variants.controller.pid]
"controller.elevation.tuner.enabled" = false
"controller.elevation.pid.kp" = 1.0
"controller.elevation.pid.ki" = 0.1
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A real 2 x 3 x 2-seed matrix of 2 s runs, and its rows as sweep.csv has them."""
    d = tmp_path_factory.mktemp("tiny")
    (d / "m.toml").write_text(TINY)
    result = run_sweep(load_sweep(d / "m.toml"), d / "out", workers=2)
    with (d / "out" / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    return result, rows


def test_matrix_table_gives_mean_and_spread_of_each_cell(tiny):
    result, rows = tiny
    assert result["finished"] == 12
    table = matrix_tables(result)
    assert table["dims"] == ["scenario"] and table["controllers"] == ["tuner", "thesis", "pid"]
    assert [r["cell"]["scenario"] for r in table["rows"]] == ["slow", "fast"]
    for r in table["rows"]:
        means = {}
        for c in table["controllers"]:
            vals = [float(x["metric_mrad"]) for x in rows
                    if x["scenario"] == r["cell"]["scenario"] and x["controller"] == c]
            assert len(vals) == 2 and vals[0] != vals[1]  # the seeds differ
            s = r["stats"][c]
            assert s["mean"] == pytest.approx(np.mean(vals))
            assert s["sd"] == pytest.approx(np.std(vals, ddof=1))
            means[c] = s["mean"]
        assert r["best"] == min(means, key=means.get)
        assert r["vs_thesis"] == pytest.approx(means[r["best"]] / means["thesis"] - 1)
        assert r["compensator_effect"] == pytest.approx(means["thesis"] / means["tuner"] - 1)
    page = render({"index": {"parts": {}}, "table_elevation": table}, Path("/nonexistent"))
    first = table["rows"][0]["stats"]["pid"]
    assert cell_text(first) in page  # the page prints the same mean ± spread


def test_best_gains_go_to_the_pid_row_of_each_scenario(tiny, tmp_path):
    result, rows = tiny
    best = best_by(result, "scenario", ["controller"])
    for scen in ("slow", "fast"):
        mean = {c: np.mean([float(x["metric_mrad"]) for x in rows
                            if x["scenario"] == scen and x["controller"] == c])
                for c in ("tuner", "thesis", "pid")}
        assert best[scen]["controller"] == min(mean, key=mean.get)
    (tmp_path / "m.toml").write_text(TINY)
    matrix = load_sweep(tmp_path / "m.toml")
    apply_best_pid(matrix, {"slow": {"controller.elevation.pid.kp": 2.0, "mean": 0.1},
                            "fast": {"controller.elevation.pid.kp": 3.0, "mean": 0.2}})
    fast = next(p for p in matrix.points() if p["variants"] == {"scenario": "fast",
                                                                 "controller": "pid"})
    sets = point_overrides(matrix, fast, 1)
    assert "controller.elevation.pid.kp=3.0" in sets  # the best gain replaces the file's
    assert "controller.elevation.pid.kp=1.0" not in sets
    assert "controller.elevation.pid.ki=0.1" in sets  # and the rest stays
    with pytest.raises(ConfigError) as exc:
        apply_best_pid(matrix, {"slow": {"mean": 0.1}})
    assert exc.value.path == "variants.scenario.fast"


@pytest.mark.parametrize("thesis, ours, expected", [
    (0.2, 0.21, "reproduced"), (0.2, 0.1, "better"), (0.2, 0.3, "worse"),
    (0.2, math.nan, "no data"),
])
def test_value_verdict(thesis, ours, expected):
    assert verdict_value(thesis, ours) == expected


@pytest.mark.parametrize("thesis, ours, expected", [
    (-0.57, -0.40, "holds"), (-0.57, -0.1, "partly"), (-0.57, 0.3, "does not hold"),
    (3.7, 0.02, "does not hold"), (3.7, 2.0, "holds"),
])
def test_effect_verdict(thesis, ours, expected):
    assert verdict_effect(thesis, ours) == expected


def test_stats_count_failed_runs_apart():
    s = stats([1.0, 3.0, math.nan])
    assert (s["mean"], s["n"], s["n_bad"]) == (2.0, 2, 1)
    assert s["sd"] == pytest.approx(math.sqrt(2.0))
    assert stats([5.0])["sd"] == 0.0 and math.isnan(stats([math.nan])["mean"])
    assert cell_text(stats([math.nan])) == "failed"
    assert md_table(["a", "b"], [["1", "2"]]).splitlines() == ["| a | b |", "|---|---|",
                                                               "| 1 | 2 |"]


def test_settling_time_of_a_first_order_response():
    t = np.arange(0.0, 100.0, 0.5)
    tau = 7.0
    level = 1.0 - np.exp(-t / tau)
    # within 10 % of the final value (the mean of the last fifth, ~1) from t = tau ln 10
    assert settling_time(t, level, 0.0, 100.0) == pytest.approx(tau * math.log(10), abs=0.6)
    assert math.isnan(settling_time(t, level, 200.0, 300.0))


def _fake_run(truth, est, t, torque_max=100.0, start=None):
    return SimpleNamespace(
        time=t, signals={"plant.friction_torque_el": truth * torque_max,
                         "elevation.friction_estimate": est},
        config={"controller": {"elevation": {"torque_max_nm": torque_max}}},
        summary={"axes": {"elevation": {"friction_start_s": start}}})


def test_friction_figures_against_a_known_estimate():
    t = np.arange(0.0, 200.0, 0.01)
    truth = 0.1 * np.sign(np.sin(2 * np.pi * 0.5 * t))
    est = truth * 1.1 * (1 - np.exp(-t / 10.0))  # rises with tau 10 s to 110 %
    f = friction_figures(_fake_run(truth, est, t, start=0.0))
    assert f["steady_error"] == pytest.approx(10.0, abs=0.5)
    assert 10.0 < f["rise_s"] < 35.0  # 90 % of the truth near t = 10 ln(11/2) = 17 s
    assert f["max_error"] == pytest.approx(10.0, abs=1.0)


def test_ident_sum_diverging_is_unstable():
    t = np.linspace(0, 100, 1001)
    run = SimpleNamespace(signals={"elevation.ident_sum": 1.0 + np.exp(-t / 10)})
    assert ident_final_sum(run) == pytest.approx(np.mean(1.0 + np.exp(-t[750:] / 10)))
    run.signals["elevation.ident_sum"] = 0.5 + 0.05 * t  # rising: 4.3 against 1.7
    assert math.isnan(ident_final_sum(run))
    run.signals["elevation.ident_sum"] = np.where(t > 99, np.nan, 1.0)
    assert math.isnan(ident_final_sum(run))


def test_claims_without_runs_say_no_data(tmp_path):
    rows = claims(tmp_path)
    assert rows and all(r["verdict"] == "no data" for r in rows
                        if r["verdict"] not in ("reported",))


@pytest.mark.parametrize("argv, path", [
    (["results", "--run", "--only", "matrx_elevation"], "--only"),
    (["results", "--only", "claims"], "--only"),  # --only without --run
    (["results", "--out", "/nonexistent/results"], "--out"),
    (["results", "--run", "--repeats", "0"], "--repeats"),
])
def test_results_command_refuses_bad_arguments_with_one_line(argv, path, capsys, tmp_path):
    from cosim.cli import main

    code = main([*argv, "--page", str(tmp_path / "page.md")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith(f"cosim results: error: {path}:") and "\n" not in err
    assert not (tmp_path / "page.md").exists()


@pytest.mark.slow  # nine 1 s runs of a design-study file through the whole driver
def test_driver_runs_a_part_and_writes_the_page(tmp_path):
    from cosim.cli import main

    page = tmp_path / "docs" / "results.md"
    code = main(["results", "--run", "--only", "friction_neurons", "--stop-time", "1",
                 "--out", str(tmp_path / "runs"), "--page", str(page), "-q", "--workers", "2"])
    assert code == 0
    text = page.read_text()
    assert ("| friction_neurons | `examples/sweep_friction_neurons.toml` | 9/9 | 1 (shortened) "
            "| 1 |") in text
    assert "**Shortened runs**" in text
    table6 = text[text.index("### Table 6"):]
    assert sum(line.startswith(("| 5 |", "| 10 |", "| 15 |")) for line in
               table6.splitlines()) == 9
    assert "Not run (`cosim results --run --only matrix_elevation`)" in text


def test_hull_rate_growth_compares_the_last_segment_with_the_first():
    from cosim.results import hull_rate_growth

    t = np.arange(0.0, 30.0, 0.01)
    amp = np.where(t < 10, 1.0, np.where(t < 20, 2.0, 3.0))
    run = SimpleNamespace(time=t, signals={"plant.hull_rate_el": amp * np.sin(7 * t)},
                          summary={"events": [{"kind": "plant", "time_s": 10.0},
                                              {"kind": "plant", "time_s": 20.0}]})
    assert hull_rate_growth(run) == pytest.approx(2.0, rel=0.02)  # rms x 3
    run.summary["events"] = []
    assert math.isnan(hull_rate_growth(run))


def _windows_summary(accs, start=10.0, axis="elevation", frozen_at=None, scope="axis"):
    sliding = {"length_s": 30.0, "step_s": 30.0, "start_s": [30.0 * i for i in range(len(accs))],
               "accuracy_mrad": list(accs)}
    out = {"axes": {axis: {"friction_start_s": start, "sliding": sliding}}}
    if frozen_at is not None:  # the freeze timer's event
        target = f"{axis}.freeze" if scope == "axis" else f"{axis}.freeze_friction"
        out["events"] = [{"kind": "controller", "target": target, "time_s": frozen_at,
                          "origin": "freeze"}]
    return out


def test_compensator_check_finds_the_worst_window_after_the_start_and_the_convergence():
    from cosim.results import compensator_check

    flat = _windows_summary([1.0, 1.0, 1.0, 1.0, 1.0])
    # the first window (before the start at 10 s) is far worse and must not count
    with_ = _windows_summary([3.0, 1.05, 0.9, 0.5, 0.5])
    replays = {"axis": _windows_summary([3.0, 1.05, 0.9, 0.6, 0.5], frozen_at=70.0),
               "friction": _windows_summary([3.0, 1.05, 0.9, 0.52, 0.52], frozen_at=70.0,
                                            scope="friction")}
    c = compensator_check(with_, flat, replays, "elevation")
    assert c["worst"] == pytest.approx(0.05)  # the window at 30 s: +5 %, do-no-harm missed
    # frozen 60 s after the start at 10 s, the loop ends at 0.55 (the mean of the windows at
    # 90 and 120 s, the ones in the last 60 s) against 0.5 adapting on; the compensation
    # alone frozen, at 0.52
    assert c["early"] == pytest.approx(0.55 / 0.5 - 1)
    assert c["early_effect"] == pytest.approx(0.52 / 0.5 - 1)
    # a course that grows harder for every loop is no slow convergence: the replay sees it too
    harder = _windows_summary([3.0, 1.0, 1.0, 2.0, 2.0])
    c = compensator_check(harder, flat, {"axis": _windows_summary(
        [3.0, 1.0, 1.0, 2.1, 2.1], frozen_at=70.0)}, "elevation")
    assert c["early"] == pytest.approx(0.05) and math.isnan(c["early_effect"])
    # a replay frozen later than 60 s after the start, or one without windows, judges nothing
    late = _windows_summary([3.0, 1.05, 0.9, 0.5, 0.5], frozen_at=75.0)
    for replay in (late, _windows_summary([3.0, 1.0], frozen_at=70.0), with_):
        c = compensator_check(with_, flat, {"axis": replay, "friction": replay}, "elevation")
        assert math.isnan(c["early"]) and math.isnan(c["early_effect"])
        assert c["worst"] == pytest.approx(0.05)
    none = compensator_check(with_, _windows_summary([1.0, 1.0]), replays, "elevation")
    assert all(math.isnan(v) for v in none.values())


def test_compensator_checks_on_real_runs(tmp_path):
    """Real 95 s runs with and without the compensator, and the frozen replay of the one with
    it (results.frozen_sweep), checked window by window."""
    import json

    from cosim.results import compensator_checks, frozen_sweep

    (tmp_path / "m.toml").write_text(MATRIX + """
stop_time_s = 95.0
[set]
"metrics.sliding" = {length_s = 30.0, step_s = 30.0}
[variants.scenario.apg10]
"plant.parameters.speed_kmh" = 10.0
""" + THESIS_ROWS)
    out = tmp_path / "runs"
    sweep = load_sweep(tmp_path / "m.toml")
    run_sweep(sweep, out / "matrix_elevation", workers=2)
    replay = frozen_sweep(sweep)
    assert list(replay.variants["controller"]) == ["thesis"]  # the row with the compensator
    run_sweep(replay, out / "frozen_elevation", workers=2)
    run_sweep(frozen_sweep(sweep, "friction"), out / "frozen_friction_elevation", workers=2)
    (check,) = compensator_checks(out, "matrix_elevation")
    assert (check["with"], check["without"], check["cell"]) == ("thesis", "tuner",
                                                                {"scenario": "apg10"})

    def summary(part, i):
        return json.loads((out / part / "points" / f"{i:04d}" / "summary.json").read_text())

    s = [summary("matrix_elevation", i)["axes"]["elevation"] for i in (0, 1)]  # tuner, thesis
    frozen, comp = summary("frozen_elevation", 0), summary("frozen_friction_elevation", 0)
    start = s[1]["friction_start_s"]
    assert 0 < start < 30  # the compensator starts in the first window
    acc = [x["sliding"]["accuracy_mrad"] for x in (*s, frozen["axes"]["elevation"],
                                                   comp["axes"]["elevation"])]
    assert [len(a) for a in acc] == [3, 3, 3, 3]  # windows at 0, 30 and 60 s
    # each replay is the same run up to its freeze 60 s after the start, and not after it
    for replay, target, i in ((frozen, "elevation.freeze", 2),
                              (comp, "elevation.freeze_friction", 3)):
        (at,) = [e["time_s"] for e in replay["events"] if e["origin"] == "freeze"]
        assert [e["target"] for e in replay["events"] if e["origin"] == "freeze"] == [target]
        assert start + 59.9 <= at <= start + 60.0 and 60.0 < at < 90.0
        assert acc[i][:2] == acc[1][:2] and acc[i][2] != acc[1][2]
    assert acc[2][2] != acc[3][2]  # the tuner learns on in the second
    assert check["worst"] == pytest.approx(max(acc[1][k] / acc[0][k] - 1 for k in (1, 2)))
    # both the windows at 30 and 60 s lie in the last 60 s
    assert check["early"] == pytest.approx((acc[2][1] + acc[2][2]) / (acc[1][1] + acc[1][2]) - 1)
    assert check["early_effect"] == pytest.approx(
        (acc[3][1] + acc[3][2]) / (acc[1][1] + acc[1][2]) - 1)
    assert check["no_harm"] == (check["worst"] <= 0.02)
    assert check["converged"] == (check["early"] <= 0.1)


def test_the_checks_section_shows_both_convergence_readings():
    from cosim.results_page import _checks_section

    def row(scen, worst, early, effect):
        return {"cell": {"scenario": scen}, "with": "design_comp", "without": "design",
                "worst": worst, "early": early, "early_effect": effect,
                "no_harm": worst <= 0.02, "converged": early <= 0.1, "effect": effect <= 0.1}

    text = "\n".join(_checks_section("elevation", [row("apg10", -0.5, 0.4, 0.05),
                                                    row("apg40", 0.03, 0.02, 0.3)]))
    assert "| apg10 | -50 % | +40 % | +5 % |" in text.replace("−", "-")
    assert ("design_comp against design: do-no-harm missed in 1 of 2 cells; 60 s convergence "
            "missed in 1 (the loop) and 1 (the compensation) of 2.") in text


def test_the_page_says_which_parts_ran_shorter_or_on_fewer_seeds():
    part = {"runs": 9, "finished": 9, "wall_s": 60.0, "stop_time_s": 350.0, "repeats": 2,
            "file_repeats": 2, "base_seed": 1, "executor": "local pool, 2 processes",
            "shortened": False}
    full = render({"index": {"parts": {"friction_neurons": part}}}, Path("/nonexistent"))
    assert "| 350 | 1-2 |" in full and "**Shortened runs**" not in full
    fewer = {**part, "repeats": 1, "fewer_seeds": True}
    page = render({"index": {"parts": {"friction_neurons": fewer}}}, Path("/nonexistent"))
    assert "| 350 | 1 (shortened: the file has 2) |" in page and "**Shortened runs**" in page
    shorter = {**part, "stop_time_s": 5.0, "shortened": True}
    page = render({"index": {"parts": {"friction_neurons": shorter}}}, Path("/nonexistent"))
    assert "| 5 (shortened) | 1-2 |" in page and "**Shortened runs**" in page
