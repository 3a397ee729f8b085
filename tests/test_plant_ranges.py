"""Every parameter and input of the built-in plant, set to absurd values, never crashes the FMU.

The list of variables comes from each FMU's own model description (FMI 2 and FMI 3). Every
value is tried in a fresh instance inside a child process, so that a segfault shows as a
negative return code instead of killing the test run. For every value the FMU must either

* refuse it in the set call with an Error status and a logged message naming the variable
  (and, for a value outside the declared range, the value and the range), and then still
  initialize and run with the value it had; or
* take it, then either refuse initialization with a logged message (a relation between
  parameters, only for values inside the declared range), or initialize and run 0.1 s at
  1 ms with every output finite.

Values outside the declared range and non-finite values must be refused in the set call;
the declared minimum and maximum themselves must be taken.

Run as a script, this file is the child: ``python test_plant_ranges.py FMU`` reads the cases
as JSON from stdin and writes one JSON line per case.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN_TIME, STEP = 0.1, 1e-3
INT32 = (-(2**31), 2**31 - 1)
#: inputs whose run-time changes are also checked against other values (axis stability)
RUNTIME_RELATIONS = {"inertia_scale_el", "inertia_scale_tr"}


# ------------------------------------------------------------------ the child


def _child(fmu: str) -> None:  # pragma: no cover - runs in the child process
    import tempfile

    from fmpy import extract, read_model_description

    md = read_model_description(fmu)
    unzip = extract(fmu, unzipdir=tempfile.mkdtemp(prefix="ranges-"))
    for k, case in enumerate(json.load(sys.stdin)):
        print(json.dumps({"start": k}), flush=True)
        print(json.dumps(_one_case(md, unzip, k, case)), flush=True)


def _status_of(call, *args) -> int:  # noqa: ANN001
    """0 if the FMI call succeeded, else the status it returned."""
    from fmpy.fmi1 import FMICallException

    try:
        call(*args)
    except FMICallException as exc:
        return exc.status
    return 0


def _one_case(md, unzip: str, k: int, case: dict) -> dict:  # noqa: ANN001
    """One fresh instance: the case's scenario and value, initialization, a short run."""
    import numpy as np
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    v3 = md.fmiVersion.startswith("3")
    by_name = {v.name: v for v in md.modelVariables}
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    messages: list[str] = []
    if v3:
        slave = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzip,
                          modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="ranges")

        def log3(env, status, category, message):  # noqa: ANN001 - ctypes callback
            messages.append(message.decode("utf-8", "replace"))

        slave.instantiate(logMessage=log3)
    else:
        from cosim.fmi.instance import fmi2_callbacks

        def log2(env, name, status, category, message):  # noqa: ANN001 - ctypes callback
            messages.append(message.decode("utf-8", "replace"))

        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                          modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="ranges")
        cb = fmi2_callbacks(log2)
        slave.instantiate(callbacks=cb)
        slave.setupExperiment(startTime=0.0)

    def set_value(name: str, value: float | int) -> int:
        var = by_name[name]
        if var.type in ("Integer", "Int32"):
            setter = slave.setInt32 if v3 else slave.setInteger
            return _status_of(setter, [var.valueReference], [int(value)])
        setter = slave.setFloat64 if v3 else slave.setReal
        return _status_of(setter, [var.valueReference], [float(value)])

    result: dict = {"case": k}
    slave.enterInitializationMode()
    for name, value in case.get("params", {}).items():  # the scenario: must be taken
        if set_value(name, value):
            raise RuntimeError(f"scenario value {name} = {value} refused: {messages}")
    when = case.get("when", "init")
    if when == "init":
        result["set"] = set_value(case["name"], case["value"])
    result["set_messages"] = list(messages)
    result["init"] = _status_of(slave.exitInitializationMode)
    result["init_messages"] = list(messages[len(result["set_messages"]):])
    if result["init"] == 0:
        get = slave.getFloat64 if v3 else slave.getReal
        finite, step_status, t = True, 0, 0.0
        h = case.get("step", STEP)
        n = int(round(case.get("time", RUN_TIME) / STEP))
        for i in range(n):
            if when == "run" and i == n // 2:
                result["set"] = set_value(case["name"], case["value"])
                result["set_messages"] = list(messages)
            step_status = _status_of(slave.doStep, t, h)
            t += STEP
            if step_status or i % 10 == 9:
                finite &= bool(np.all(np.isfinite(get(outputs))))
            if step_status:
                break
        result["step"] = step_status
        result["finite"] = finite
        result["step_messages"] = list(messages)
    slave.terminate()
    slave.freeInstance()
    return result


# ------------------------------------------------------------------ the parent


def _declared(fmu: Path) -> list:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return [v for v in md.modelVariables if v.causality in ("parameter", "input")]


def _bounds(v) -> tuple[float | int | None, float | int | None]:  # noqa: ANN001
    conv = int if v.type in ("Integer", "Int32") else float
    lo = None if v.min is None else conv(v.min)
    hi = None if v.max is None else conv(v.max)
    return lo, hi


def _values(v, exhaustive: bool) -> list[float | int]:  # noqa: ANN001
    lo, hi = _bounds(v)
    if v.type in ("Integer", "Int32"):
        vals = [INT32[1], INT32[0], 0, -1, lo, hi, lo - 1, hi + 1]
        if exhaustive:
            vals += list(range(lo - 3, min(hi, lo + 40) + 4)) + list(range(hi - 3, hi + 4))
            vals += [2**20, -(2**20), 1000]
        return [x for x in dict.fromkeys(vals) if INT32[0] <= x <= INT32[1]]
    vals = [1e300, -1e300, 0.0, -1.0, -abs(float(v.start)) - 1.0, math.nan, math.inf,
            -math.inf, lo, hi]
    if exhaustive:
        vals += [5e-324, -5e-324, -0.0, 1e-300, -1e-300, 1.7976931348623157e308,
                 math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf),
                 0.5 * (lo + hi), lo + 1e-6 * (hi - lo), hi - 1e-6 * (hi - lo)]
        vals += [s * 10.0**e for e in range(-12, 13, 3) for s in (1.0, -1.0)]
    return list(vals)


def _run_child(fmu: Path, cases: list[dict], timeout: float = 600) -> list[dict]:
    proc = subprocess.run([sys.executable, __file__, str(fmu)], input=json.dumps(cases),
                          capture_output=True, text=True, timeout=timeout)
    lines = [json.loads(x) for x in proc.stdout.splitlines() if x.startswith("{")]
    started = [x["start"] for x in lines if "start" in x]
    if proc.returncode != 0:
        last = cases[started[-1]] if started else None
        pytest.fail(f"child exited with {proc.returncode} (a negative code is a signal: the "
                    f"FMU crashed) during case {last}:\n{proc.stderr[-3000:]}")
    results = [x for x in lines if "case" in x]
    assert len(results) == len(cases), proc.stderr[-3000:]
    return results


def _fmt(x: float | int) -> str:
    """A number as the FMU's messages print it (C's %g, %d for integers)."""
    if isinstance(x, int):
        return str(x)
    return "nan" if x != x else f"{x:g}"


def _check(case: dict, r: dict, var) -> None:  # noqa: ANN001
    """The rules of the module docstring for one case and its result."""
    name, value = case["name"], case["value"]
    lo, hi = _bounds(var)
    finite_value = not (isinstance(value, float) and not math.isfinite(value))
    inside = finite_value and lo <= value <= hi
    where = f"{name} = {value!r} ({case.get('when', 'init')})"
    if not inside:
        assert r["set"] == 3, f"{where}: outside [{lo}, {hi}] but the set call gave {r['set']}"
    elif case.get("when", "init") == "init" or var.name not in RUNTIME_RELATIONS:
        assert r["set"] == 0, f"{where}: inside [{lo}, {hi}] but refused: {r['set_messages']}"
    if r["set"] != 0:
        assert r["set"] == 3, f"{where}: refused with status {r['set']}, not Error"
        text = " ".join(r["set_messages"])
        assert name in text, f"{where}: refused without naming it: {r['set_messages']}"
        if finite_value:
            assert f"[{_fmt(lo)}, {_fmt(hi)}]" in text, f"{where}: range not in {text!r}"
            assert f"= {_fmt(value)} " in text, f"{where}: value not in {text!r}"
        else:
            assert "not a finite number" in text, text
        # the refused value was not taken: the instance initializes and runs as before
        assert r["init"] == 0, f"{where}: after the refusal, initialization failed: {r}"
    if r["init"] != 0:
        assert inside, f"{where}: accepted outside its range, then initialization failed"
        assert r["init"] == 3, where
        assert r["init_messages"], f"{where}: initialization failed without a message"
        return
    assert r["step"] == 0, f"{where}: doStep failed: {r['step_messages'][-3:]}"
    assert r["finite"], f"{where}: non-finite outputs"


def _cases(fmu: Path, exhaustive: bool) -> tuple[list[dict], dict]:
    vars_ = {v.name: v for v in _declared(fmu)}
    cases = [{"name": n, "value": x} for n, v in vars_.items() for x in _values(v, exhaustive)]
    # run-time inputs: the same values set in the middle of a run
    cases += [{"name": n, "value": x, "when": "run"} for n, v in vars_.items()
              if v.causality == "input" for x in _values(v, exhaustive)]
    return cases, vars_


@pytest.mark.parametrize("version", [2, 3])
def test_every_parameter_and_input_declares_a_range_holding_its_start(request, version):
    fmu = request.getfixturevalue(f"turret_fmu{version}")
    declared = _declared(fmu)
    assert len(declared) > 60
    for v in declared:
        lo, hi = _bounds(v)
        assert lo is not None and hi is not None, f"{v.name} declares no min/max"
        assert lo <= float(v.start) <= hi, f"{v.name}: start {v.start} outside [{lo}, {hi}]"
        assert lo < hi, v.name


@pytest.mark.parametrize("version", [2, 3])
def test_extreme_values_are_refused_or_run_never_crash(request, version):
    fmu = request.getfixturevalue(f"turret_fmu{version}")
    cases, vars_ = _cases(fmu, exhaustive=False)
    results = _run_child(fmu, cases)
    refused = 0
    for case, r in zip(cases, results, strict=True):
        _check(case, r, vars_[case["name"]])
        refused += r["set"] != 0
    assert refused > len(cases) // 2  # the sweep does reach the refusals


def test_out_of_range_message_names_variable_value_and_range(turret_fmu2):
    [r] = _run_child(turret_fmu2, [{"name": "j_el_kgm2", "value": 0.0}])
    assert r["set"] == 3
    assert r["set_messages"] == [
        "fmi2SetReal: j_el_kgm2 = 0 is outside its range [100, 1e+06] kg.m2"]
    [r] = _run_child(turret_fmu2, [{"name": "u_el", "value": math.nan, "when": "run"}])
    assert r["set"] == 3
    assert "fmi2SetReal: u_el = nan is not a finite number (range [-10, 10])" in \
        r["set_messages"]
    assert r["step"] == 0 and r["finite"]  # the rejected command was not taken


@pytest.mark.parametrize("version", [2, 3])
def test_communication_step_sizes_are_refused_or_run(request, version):
    fmu = request.getfixturevalue(f"turret_fmu{version}")
    steps = [1e300, math.inf, math.nan, -1e-3, 0.0, 5e-324, 1e-300, 1e-9, 2000.0]
    cases = [{"name": "speed_kmh", "value": 10.0, "step": h, "time": 5e-3} for h in steps]
    results = _run_child(fmu, cases)
    for h, r in zip(steps, results, strict=True):
        assert r["init"] == 0
        if r["step"] != 0:
            assert r["step"] == 3 and any("step size" in m for m in r["step_messages"]), (h, r)
            assert not (1e-300 <= h <= 1000.0), f"step {h} refused"
        else:
            assert 0.0 < h <= 1000.0 and r["finite"], (h, r)


@pytest.mark.parametrize("version", [2, 3])
def test_relations_between_parameters_fail_initialization_with_a_message(request, version):
    """Values inside their ranges that do not fit together: a clear refusal, not NaN."""
    fmu = request.getfixturevalue(f"turret_fmu{version}")
    combos = [
        ({"j_el_kgm2": 100.0}, "inertia_scale_el", 0.05, "elevation axis too stiff"),
        ({"wheel_mass_kg": 10.0}, "damper_nspm", 1e5, "wheel hop"),
        ({"substep_s": 2e-3}, "damper_nspm", 1e5, "substep_s"),
        ({}, "elevation_min_deg", 30.0, "elevation_max_deg"),
        ({}, "vehicle_mass_kg", 2e5, "wheel_travel_m"),
        ({"apg_spacing_m": 1.0}, "apg_length_m", 2.0, "apg_spacing_m"),
    ]
    cases = [{"params": p, "name": n, "value": x} for p, n, x, _ in combos]
    for (params, name, value, word), r in zip(combos, _run_child(fmu, cases), strict=True):
        assert r["set"] == 0 and r["init"] == 3, (params, name, value, r)
        assert any(word in m for m in r["init_messages"]), (name, value, r["init_messages"])


def test_inertia_scale_that_would_destabilize_the_axis_is_refused_at_run_time(turret_fmu2):
    """At run time the inertia scale is checked against the axis' stiffest terms."""
    cases = [{"params": {"j_el_kgm2": 100.0}, "name": "inertia_scale_el", "value": v,
              "when": "run"} for v in (0.05, 1.0)]
    low, ok = _run_child(turret_fmu2, cases)
    assert low["set"] == 3 and any("elevation axis too stiff" in m
                                   for m in low["set_messages"]), low
    assert low["step"] == 0 and low["finite"]
    assert ok["set"] == 0 and ok["step"] == 0 and ok["finite"]


def test_documented_ranges_match_the_model_description(turret_fmu2):
    """docs/plant.md lists every parameter and input with the range the FMU declares."""
    text = (ROOT / "docs" / "plant.md").read_text()
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[0].startswith("`"):
            for name in re.findall(r"`([a-z0-9_]+)`", cells[0]):
                rows.setdefault(name, cells)
    for v in _declared(turret_fmu2):
        assert v.name in rows, f"{v.name} is not in the tables of docs/plant.md"
        lo, hi = _bounds(v)
        cells = rows[v.name]
        ranges = [c for c in cells if c.startswith("[") and c.endswith("]")]
        assert ranges, f"{v.name}: no range column in its docs/plant.md row {cells}"
        got = [float(x.replace("−", "-").replace("·10^", "e").strip())
               for x in ranges[0].strip("[]").split(",")]
        assert got == [lo, hi], f"{v.name}: docs say {ranges[0]}, the FMU declares [{lo}, {hi}]"


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_exhaustive_sweep_never_crashes(request, version):
    fmu = request.getfixturevalue(f"turret_fmu{version}")
    cases, vars_ = _cases(fmu, exhaustive=True)
    for terrain in (1, 2, 3):  # the same sweep on every course
        scenario = {"terrain": terrain, "path": 1, "speed_kmh": 40.0, "terrain_start_m": 0.0}
        results = _run_child(fmu, [dict(c, params=scenario) for c in cases], timeout=3000)
        for case, r in zip(cases, results, strict=True):
            _check(case, r, vars_[case["name"]])


@pytest.mark.parametrize("version", [2, 3])
def test_restored_state_with_an_absurd_parameter_is_refused(version):
    """State bytes pass the set calls' checks before they are taken: a serialized state
    whose j_el_kgm2 was overwritten with NaN is refused, and the instance keeps running."""
    import struct

    from cosim.fmi.runner import PlantRunner

    with PlantRunner(version, {}) as p:
        get_state = p.slave.getFMUState if version == 3 else p.slave.getFMUstate
        serialize = p.slave.serializeFMUState if version == 3 else p.slave.serializeFMUstate
        deserialize = p.slave.deserializeFMUState if version == 3 else p.slave.deSerializeFMUstate
        set_state = p.slave.setFMUState if version == 3 else p.slave.setFMUstate
        blob = bytearray(serialize(get_state()))
        j_el = p.get(["j_el_kgm2"])[0]
        offset = 8 + 8 * (p.vr("j_el_kgm2") - 1)  # magic, size, then the Real values
        assert struct.unpack_from("<d", blob, offset)[0] == j_el
        struct.pack_into("<d", blob, offset, math.nan)
        with pytest.raises(Exception, match="status 3"):
            set_state(deserialize(bytes(blob)))
        assert any("j_el_kgm2 = nan is not a finite number" in m for m in p.messages)
        p.step(1e-3)
        assert math.isfinite(p.get(["gyro_el"])[0]) and p.get(["j_el_kgm2"])[0] == j_el


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))  # the child imports this checkout's cosim
    _child(sys.argv[1])
