"""Crash isolation: an FMU in a child process; its crash, abort, exit, hang or death is a plant
error with the data up to the failing step kept, and nothing left behind.

The FMUs of ``tests/fmus/crash2`` (crashes in doStep on demand) and ``tests/fmus/crashload2``
(crashes while its binary is loaded) bring their process down for real; only the child dies.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from support_fmu import build_fmu

import cosim.scenario
from cosim import config
from cosim.cli import main
from cosim.errors import ConfigError, PlantConfigError, PlantError
from cosim.isolation import IsolatedPlant, isolated_factory
from cosim.isolation_transport import SharedBlock, pack_error, unpack_error
from cosim.probe import probe_plant
from cosim.recording import load_run

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "traverse_sinus_tuner.toml"

CONFIG = """
[simulation]
stop_time_s = 0.5
rate_hz = 1000.0

[plant]
fmu = "{fmu}"
{plant}

[plant.parameters]
{parameters}

[plant.mapping.traverse]
u = "u"
feedback = "y"
gyro = "y"
rel_rate = "y"
accel = 0.0
hull_rate = 0.0

[controller.traverse]
mode = "stab"

[command.traverse]
shape = "sinus"
amplitude_dps = 5.0
frequency_hz = 2.0

[recording]
every = 1
plots = false
"""


def write_config(path: Path, fmu: Path, isolate: bool = True, plant: str = "", **params) -> Path:
    lines = "\n".join(f"{k} = {json.dumps(v)}" for k, v in params.items())
    keys = (f"isolate = true\n{plant}" if isolate else plant)
    path.write_text(CONFIG.format(fmu=fmu, plant=keys, parameters=lines))
    return path


@pytest.fixture(autouse=True)
def isolated(monkeypatch):
    """Every isolated plant made, to check what it left behind: no child, zombie, temporary
    directory or shared-memory segment."""
    made: list[IsolatedPlant] = []
    init = IsolatedPlant.__init__

    def recording_init(self, *a, **k):
        made.append(self)
        init(self, *a, **k)

    monkeypatch.setattr(IsolatedPlant, "__init__", recording_init)
    shm_before = set(Path("/dev/shm").glob(f"cosim-shm-{os.getpid()}-*"))
    yield made
    for plant in made:
        assert plant.proc is not None
        with pytest.raises(ChildProcessError):  # reaped: no zombie
            os.waitpid(plant.proc.pid, os.WNOHANG)
        assert not Path(f"/proc/{plant.proc.pid}").exists()
        assert not plant.child.tmp.exists()  # the FMU's extraction included
        assert plant.block is None or not plant.block.path.exists()
    assert set(Path("/dev/shm").glob(f"cosim-shm-{os.getpid()}-*")) == shm_before
    assert not [p for p in _children() if "cosim.isolation_child" in p[1]]


def _children() -> list[tuple[int, str]]:
    """(pid, command line) of this process' children, from /proc."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[1]) == os.getpid():
                cmd = (stat.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode()
                out.append((int(stat.parent.name), cmd))
        except (OSError, IndexError, ValueError):
            pass
    return out


@pytest.fixture(scope="module")
def crash_fmu() -> Path:
    return build_fmu("crash2")


@pytest.fixture(scope="module")
def reference(tmp_path_factory, crash_fmu) -> dict:
    """The same scenario in-process, without a crash."""
    tmp = tmp_path_factory.mktemp("reference")
    cfg = write_config(tmp / "ref.toml", crash_fmu, isolate=False, crash_at_s=-1.0)
    assert main(["run", str(cfg), "--out", str(tmp / "run"), "-q"]) == 0
    return load_run(tmp / "run").signals


CRASHES = [
    (1, "died with SIGSEGV (segmentation fault) during doStep"),
    (2, "died with SIGABRT (aborted) during doStep"),
    (3, "hung: doStep did not finish within 1 s (plant.step_timeout_s), so it was killed"),
    (4, "exited with code 7 during doStep"),
    (5, "was killed (SIGKILL) during doStep"),
]


@pytest.mark.parametrize("mode,what", CRASHES, ids=["segv", "abort", "hang", "exit", "kill"])
def test_a_crash_in_do_step_is_a_plant_error_and_the_data_is_kept(
        tmp_path, capsys, crash_fmu, reference, isolated, mode, what):
    cfg = write_config(tmp_path / "c.toml", crash_fmu, plant="step_timeout_s = 1.0",
                       crash_at_s=0.2, crash_mode=mode)
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "-q"]) == 3
    message = f"t = 0.2 s: the isolated FMU process {what}"
    assert message in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["error"] == message
    assert summary["plant"]["isolation"]["child"] == f"{what} at t = 0.2 s"
    run = load_run(out)
    assert len(run.time) == 201 and run.time[-1] == pytest.approx(0.2)  # up to the failing step
    for name, ref in reference.items():  # and exactly what the same run gives in-process
        np.testing.assert_array_equal(run.signals[name], ref[:201], err_msg=name)
    assert len(isolated) == 1 and isolated[0].proc.returncode != 0


def test_a_binary_that_crashes_on_load_is_a_config_error(tmp_path, capsys):
    cfg = write_config(tmp_path / "c.toml", build_fmu("crashload2"))
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert "plant.fmu: the FMU's binary crashed on load (SIGSEGV, segmentation fault)" in err
    assert not out.exists()  # found before anything was written


def test_probe_plant_reports_a_crash_on_load_and_the_plants_own_errors(crash_fmu):
    err = probe_plant("fmu", {"fmu": str(build_fmu("crashload2"))}, path="plant")
    assert isinstance(err, PlantConfigError) and err.path == "plant.fmu"
    assert "crashed on load (SIGSEGV, segmentation fault)" in str(err)
    assert probe_plant("fmu", {"fmu": str(crash_fmu)}) is None
    err = probe_plant("fmu", {"fmu": str(crash_fmu), "parameters": {"crash_mod": 1}})
    assert isinstance(err, PlantConfigError) and err.path == "plant.parameters.crash_mod"
    assert "did you mean 'crash_mode'" in str(err) or "crash_mode" in str(err)
    err = probe_plant("fmu", {"fmu": str(crash_fmu)}, outputs=["nope"],
                      key_paths={"nope": "plant.mapping.traverse.gyro"})
    assert isinstance(err, PlantConfigError) and err.path == "plant.mapping.traverse.gyro"


def test_a_passed_probe_is_remembered_until_the_file_changes(crash_fmu, tmp_path, monkeypatch):
    """The same plant, file and settings start no second child, but a file replaced at the
    same path (here by one that crashes on load and has no such parameter) is probed again."""
    import cosim.probe as probe

    started = []
    real = probe.IsolatedPlant

    def counted(*args, **kwargs):
        started.append(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(probe, "IsolatedPlant", counted)
    fmu = tmp_path / "plant.fmu"
    shutil.copy(crash_fmu, fmu)
    section = {"fmu": str(fmu), "parameters": {"crash_at_s": -1.0}}
    assert probe_plant("fmu", section) is None
    assert probe_plant("fmu", section) is None
    assert len(started) == 1
    assert probe_plant("fmu", {**section, "parameters": {"crash_at_s": -2.0}}) is None
    assert len(started) == 2  # other settings: probed
    shutil.copy(build_fmu("crashload2"), fmu)
    os.utime(fmu, ns=(1, 1))  # a different time even on a coarse clock
    assert isinstance(probe_plant("fmu", section), PlantConfigError)  # the new file's verdict
    assert len(started) == 3


def test_validate_reports_a_binary_that_crashes_on_load(tmp_path):
    cfg = write_config(tmp_path / "c.toml", build_fmu("crashload2"), isolate=False)
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "validate", str(cfg)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "plant.fmu: the FMU's binary crashed on load (SIGSEGV" in proc.stderr
    assert "Traceback" not in proc.stderr


EVENTS = """
[[events]]
time_s = 0.4
plant = "speed_kmh"
value = 20.0
ramp_s = 0.2

[[events]]
time_s = 0.9
plant = "speed_kmh"
value = 5.0
"""


def test_isolation_of_the_built_in_plant_gives_the_same_time_series_bit_for_bit(tmp_path):
    cfg = tmp_path / "tuner.toml"
    cfg.write_text(EXAMPLE.read_text() + EVENTS)
    runs = {}
    for iso in ("false", "true"):
        out = tmp_path / f"run-{iso}"
        assert main(["run", str(cfg), "--stop-time", "1.5", "--out", str(out), "-q",
                     "--no-plots", "--set", "recording.every=1",
                     *(["--set", "plant.isolate=true"] if iso == "true" else [])]) == 0
        runs[iso] = load_run(out)
    a, b = runs["false"].signals, runs["true"].signals
    assert sorted(a) == sorted(b) and len(a["time"]) == 1500
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    # the speed events (a ramp sets the value every period) changed the hull motion
    assert [e["target"] for e in runs["true"].summary["events"]] == ["speed_kmh"] * 2
    s = runs["true"].summary["plant"]
    assert s["isolation"]["child"] == "ended normally" and s["fmu"].startswith("TurretPlant")


@pytest.mark.parametrize("params", [{"fail_at_s": 0.1}, {"nan_at_s": 0.1},
                                    {"terminate_at_s": 0.1}],
                         ids=["error-status", "nan-output", "terminate"])
def test_the_fmus_own_failures_read_as_in_process(tmp_path, params):
    fmu = build_fmu("status2")
    got = {}
    for iso in (False, True):
        cfg = write_config(tmp_path / f"c{iso}.toml", fmu, isolate=iso, warn_at_s=0.05,
                           **params)
        # in-process through the Plant protocol, as the isolated plant is driven
        out = cosim.scenario.run(config.load(cfg, [], None), tmp_path / f"r{iso}",
                                 progress=False, fast_path=False)
        assert out.exit_code == 3
        got[iso] = (out.summary["error"], out.result.steps, len(load_run(out.run_dir).time),
                    out.summary["plant"]["fmu_warnings"])
    assert got[True] == got[False]


def test_isolation_keys_are_checked():
    with pytest.raises(ConfigError) as exc:
        isolated_factory({"isolate": "yes"}, path="plant")
    assert exc.value.path == "plant.isolate"
    with pytest.raises(ConfigError) as exc:
        isolated_factory({"isolate": True, "step_timeout_s": 0}, path="plant")
    assert exc.value.path == "plant.step_timeout_s" and "> 0" in str(exc.value)
    with pytest.raises(ConfigError) as exc:  # the plant's own check, made in the child
        isolated_factory({"isolate": True, "fmu": "builtin", "solver": "rk5"}, path="plant")
    assert exc.value.path == "plant.solver"


def test_the_proxy_forwards_queries_events_and_summary(crash_fmu):
    plant = isolated_factory({"fmu": str(crash_fmu), "isolate": True}, path="plant")
    try:
        assert plant.output_names == ("y",) and plant.input_names == ("u",)
        assert plant.start_value("crash_at_s") == -1.0 and plant.start_value("nope") is None
        assert plant.check_settable("u") is None
        assert "expected an integer" in plant.check_value("crash_mode", 1.5)
        plant.configure(["u"], ["y"])
        plant.activate(0.0)
        y = np.zeros(1)
        for k in range(10):
            plant.read(y)
            plant.write(np.array([2.0]))
            plant.advance(k * 1e-3, 1e-3)
        plant.read(y)
        assert y[0] == pytest.approx(0.02)
        plant.set_value("crash_at_s", 0.01)  # tunable: crashes the next step
        with pytest.raises(PlantError, match=r"t = 0\.01 s: .* died with SIGSEGV"):
            plant.advance(0.01, 1e-3)
        plant.deactivate()  # nothing left to deactivate: no error
    finally:
        plant.close()
    plant.close()  # safe twice
    assert "[isolated process]" in plant.report()
    assert plant.summary()["model_identifier"] == "Crash2"


PARENT = textwrap.dedent("""
    import sys
    import numpy as np
    from cosim.isolation import isolated_factory
    plant = isolated_factory({"fmu": sys.argv[1], "isolate": True, "step_timeout_s": 600,
                              "parameters": {"crash_at_s": 0.0, "crash_mode": 3}})
    plant.configure(["u"], ["y"])
    plant.activate(0.0)
    print(plant.pid, plant.child.tmp, flush=True)
    plant.advance(0.0, 1e-3)  # hangs
""")


def test_a_hung_child_dies_with_its_parent(tmp_path, crash_fmu):
    proc = subprocess.Popen([sys.executable, "-c", PARENT, str(crash_fmu)],
                            stdout=subprocess.PIPE, text=True)
    try:
        pid, tmp = proc.stdout.readline().split()
        time.sleep(0.2)
        proc.send_signal(signal.SIGKILL)  # no clean-up of any kind in the parent
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10
        while Path(f"/proc/{pid}").exists() and time.monotonic() < deadline:
            if (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]) == "Z":
                break  # dead, waiting for init to reap it
            time.sleep(0.05)
        assert not Path(f"/proc/{pid}").exists() or \
            Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)  # a killed parent cannot remove it


def test_shared_block_and_errors_cross_the_boundary():
    block = SharedBlock.create(4)
    try:
        peer = SharedBlock.attach(block.path, 4)
        block.unlink()
        assert not block.path.exists()
        peer.array[2] = 1.5  # the mapping outlives the file
        assert block.array[2] == 1.5 and block.header(4)[2] == 1.5
        peer.close()
    finally:
        block.close()
    e = unpack_error(pack_error(PlantConfigError("plant.fmu", "bad")))
    assert type(e) is PlantConfigError and e.path == "plant.fmu" and str(e) == "plant.fmu: bad"
    e = unpack_error(pack_error(PlantError("doStep failed", 0.25)))
    assert type(e) is PlantError and e.time == 0.25 and str(e) == "t = 0.25 s: doStep failed"
    e = unpack_error(pack_error(ValueError("odd")))
    assert type(e) is ValueError and "in the isolated plant process" in e.__notes__[0]


def _system(crash_fmu, **crash_params):
    return {"fmus": [{"name": "drive", "fmu": str(build_fmu("sysgain2")),
                      "parameters": {"k": 2.0}},
                     {"name": "body", "fmu": str(crash_fmu), "parameters": crash_params}],
            "connections": [{"from": "drive.y", "to": "body.u"}]}


def _steps(plant, n: int) -> np.ndarray:
    plant.configure(["drive.u"], ["drive.y", "body.y"])
    plant.activate(0.0)
    y, out = np.zeros(2), np.zeros((n, 2))
    for k in range(n):
        plant.read(y)
        out[k] = y
        plant.write(np.array([np.sin(0.05 * k)]))
        plant.advance(k * 1e-3, 1e-3)
    return out


def test_a_system_of_fmus_is_isolated_as_a_whole(crash_fmu):
    from cosim.plant import load_plant

    runs = []
    for isolate in (False, True):
        plant = load_plant("fmu", {**_system(crash_fmu), "isolate": isolate}, path="plant",
                           rate_hz=1000.0, seed=0, out_dir=None)
        assert isinstance(plant, IsolatedPlant) == isolate
        try:
            runs.append(_steps(plant, 200))
        finally:
            plant.close()
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.ptp(runs[1][:, 1]) > 0
    plant = load_plant("fmu", {**_system(crash_fmu, crash_at_s=0.05), "isolate": True},
                       path="plant", rate_hz=1000.0, seed=0, out_dir=None)
    try:
        with pytest.raises(PlantError, match=r"t = 0\.05 s: the isolated FMU process died "
                                             r"with SIGSEGV \(segmentation fault\)"):
            _steps(plant, 200)
    finally:
        plant.close()
