"""The master against fake plants and the test FMU: lifecycle, statuses, diagnostics."""

from __future__ import annotations

import time

import numpy as np
import pytest

from cosim.errors import PlantConfigError, PlantError, PlantFault
from cosim.fmu_plant import FmuPlant
from cosim.frame import Wiring
from cosim.master import Event, Master
from cosim.plant import PlantBase
from cosim.recording import Recorder, load_run, read_data


class FakeController:
    """Proportional controller with two signals per axis (same interface as the real one)."""

    def __init__(self, naxes: int):
        self._sig = np.zeros((naxes, 2))
        self.signals = [self._sig[i] for i in range(naxes)]
        self.signal_names = {a: ("u", "error") for a in ("elevation", "traverse")[:naxes]}
        self.options: list = []

    def step(self, meas):
        e = meas[:, 0] - meas[:, 1]
        u = np.clip(5.0 * e, -1, 1)
        self._sig[:, 0] = u
        self._sig[:, 1] = e
        return u

    def set_option(self, axis, name, value):
        self.options.append((axis, name, value))


class FakePlant(PlantBase):
    """First-order rate plant; logs lifecycle calls; optionally fails or sleeps."""

    diagnostic_names = ("period_us", "late")

    def __init__(self, fail_at: int | None = None, exc=PlantError, sleep_s: float = 0.0):
        self.calls: list[str] = []
        self.k = 0
        self.w = 0.0
        self.u = 0.0
        self.fail_at, self.exc, self.sleep_s = fail_at, exc, sleep_s
        self.realtime = sleep_s > 0
        self.values: dict[str, float] = {}

    def configure(self, inputs, outputs, key_paths=None):
        self.calls.append("configure")
        self.outputs = list(outputs)

    def activate(self, start_time):
        self.calls.append("activate")

    def read(self, out):
        for i, n in enumerate(self.outputs):
            out[i] = self.w if n == "gyro" else 0.0

    def write(self, values):
        self.u = float(values[0])

    def advance(self, t, h):
        if self.fail_at is not None and self.k == self.fail_at:
            raise self.exc("board stopped answering", t) if self.exc is not KeyboardInterrupt \
                else KeyboardInterrupt()
        if self.sleep_s:
            time.sleep(self.sleep_s)
        self.w += h * (10.0 * self.u - self.w)
        self.k += 1

    def set_value(self, name, value):
        self.values[name] = value
        self.calls.append(f"set {name}={value}")

    def deactivate(self):
        self.calls.append("deactivate")

    def close(self):
        self.calls.append("close")

    def diagnostics(self, out):
        out[0] = 1000.0 + self.k
        out[1] = 0.0

    def summary(self):
        return {"late_periods": 0}

    def report(self):
        return "fake board: 0 late periods"


def _master(plant, tmp_path, n=500, events=(), every=1):
    plant.configure(["u"], ["gyro"])
    ctrl = FakeController(1)
    cmd = np.full((n, 1), 0.1)
    wiring = Wiring.of(["elevation"], ["u"], ["gyro"], [["gyro", "gyro", 0.0, 0.0]], ["gyro"])
    m = Master(plant, ctrl, wiring, cmd, rate_hz=1000.0, events=events, record_every=every)
    rec = Recorder(tmp_path, m.recorded_names, chunk_rows=100, sample_dt=every * 1e-3)
    m.attach(rec)
    return m, ctrl


def test_generic_plant_runs_and_records_diagnostics(tmp_path):
    plant = FakePlant()
    m, ctrl = _master(plant, tmp_path)
    r = m.run()
    assert r.status == "completed" and r.steps == 500
    assert plant.calls[-2:] == ["deactivate", "close"]
    assert not r.timing["fast_path"]
    names = m.recorded_names
    assert names[0] == "time" and "plant.period_us" in names and "elevation.error" in names
    data = read_data(tmp_path)
    assert data.shape == (500, len(names))
    assert data[-1, names.index("plant.period_us")] == 1499.0
    # the loop closed: the rate approaches the command
    assert abs(data[-1, names.index("plant.gyro")] - 0.1) < 0.05
    assert np.allclose(r.command[:, 0] - r.gyro[:, 0], data[:, names.index("elevation.error")])


@pytest.mark.parametrize("exc", [PlantError, PlantFault, KeyboardInterrupt, RuntimeError])
def test_deactivate_then_close_on_every_failure(tmp_path, exc):
    plant = FakePlant(fail_at=250, exc=exc)
    m, _ = _master(plant, tmp_path)
    if exc is RuntimeError:
        with pytest.raises(RuntimeError):
            m.run()
    else:
        r = m.run()
        assert r.status == ("interrupted" if exc is KeyboardInterrupt else "failed")
        assert r.steps == 250
        if exc is PlantFault:
            assert r.error.exit_code == 4
    assert plant.calls[-2:] == ["deactivate", "close"]
    # the data up to the failing period are on disk
    data = read_data(tmp_path)
    assert data.shape[0] == 251 and data[-1, 0] == pytest.approx(0.25)


def test_realtime_plant_is_paced_by_its_advance(tmp_path):
    plant = FakePlant(sleep_s=0.001)
    m, _ = _master(plant, tmp_path, n=200)
    r = m.run()
    assert r.status == "completed" and plant.k == 200
    assert not r.timing["fast_path"]  # a real-time plant always goes through advance()


def test_request_stop_ends_after_the_current_period(tmp_path):
    plant = FakePlant()
    m, _ = _master(plant, tmp_path, n=1000)
    orig = plant.advance

    def advance(t, h):
        orig(t, h)
        if plant.k == 300:
            m.request_stop("operator")

    plant.advance = advance
    r = m.run()
    assert r.status == "interrupted" and r.steps == 300 and r.interrupt == "operator"
    assert plant.calls[-2:] == ["deactivate", "close"]


def test_events_fire_at_their_step(tmp_path):
    plant = FakePlant()
    evs = [Event(step=100, time_s=0.1, kind="plant", target="speed_kmh", value=30.0),
           Event(step=100, time_s=0.1, kind="controller", target="elevation.tuner_train",
                 value=False, axis="elevation", option="tuner_train"),
           Event(step=300, time_s=0.3, kind="plant", target="friction_scale_el", value=2.0,
                 ramp_steps=4)]
    orig = plant.set_value
    seen = []

    def set_value(name, value):
        seen.append((plant.k, name, value))
        orig(name, value)

    plant.set_value = set_value
    m, ctrl = _master(plant, tmp_path, events=evs)
    r = m.run()
    assert seen[0] == (100, "speed_kmh", 30.0)  # before period 100's doStep
    assert ctrl.options == [("elevation", "tuner_train", False)]
    ramp = [(k, v) for k, n, v in seen if n == "friction_scale_el"]
    assert [k for k, _ in ramp] == [300, 301, 302, 303]
    assert [v for _, v in ramp] == pytest.approx([0.5, 1.0, 1.5, 2.0])  # from 0 (no start)
    assert [e.fired_at_s for e in r.events] == pytest.approx([0.1, 0.1, 0.3])


def test_decimated_recording(tmp_path):
    plant = FakePlant()
    m, _ = _master(plant, tmp_path, n=500, every=5)
    r = m.run()
    data = read_data(tmp_path)
    assert data.shape[0] == 100
    assert np.allclose(np.diff(data[:, 0]), 5e-3)
    assert r.gyro.shape == (500, 1)  # the metric still sees every period


# ---- the FMU adapter on the test FMU ------------------------------------------------------


@pytest.fixture(scope="module")
def test_fmu(tmp_path_factory):
    from support_fmu import build_test_fmu

    return build_test_fmu(tmp_path_factory.mktemp("fmu"))


def _fmu_master(fmu, tmp_path, params=None, fast=True, n=1000):
    plant = FmuPlant({"fmu": str(fmu), "parameters": params or {}})
    outs = plant.output_names
    plant.configure(["u_el"], outs)
    ctrl = FakeController(1)
    wiring = Wiring.of(["elevation"], ["u_el"], outs,
                       [["gyro_el", "rel_rate_el", "accel_el", "hull_rate_el"]], ["gyro_el"])
    m = Master(plant, ctrl, wiring, np.zeros((n, 1)), rate_hz=1000.0)
    m.use_fast_path = fast
    m.attach(Recorder(tmp_path, m.recorded_names, chunk_rows=100, sample_dt=1e-3))
    return m, plant


@pytest.mark.parametrize("status", [2, 3, 4], ids=["Discard", "Error", "Fatal"])
@pytest.mark.parametrize("fast", [True, False], ids=["fast", "protocol"])
def test_fmu_error_status_stops_the_run_and_keeps_the_data(test_fmu, tmp_path, fast, status):
    m, plant = _fmu_master(test_fmu, tmp_path, {"fail_at_s": 0.3, "fail_status": status},
                           fast=fast)
    r = m.run()
    assert r.status == "failed" and r.timing["fast_path"] == fast
    msg = str(r.error)
    word = {2: "discarded the step", 3: "returned Error", 4: "returned Fatal"}[status]
    assert "doStep" in msg and word in msg and "t = 0.3 s" in msg
    assert r.error.exit_code == 3
    assert "solver diverged" in msg  # the FMU's own log message
    assert r.steps == 300
    data = read_data(tmp_path)
    assert data.shape[0] == 301 and data[-1, 0] == pytest.approx(0.3)
    assert plant._fmu is None  # closed


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "protocol"])
def test_fmu_warnings_are_counted(test_fmu, tmp_path, fast):
    m, plant = _fmu_master(test_fmu, tmp_path, {"warn_at_s": 0.9}, fast=fast)
    r = m.run()
    assert r.status == "completed"
    assert plant.warnings == 100
    assert plant.summary()["fmu_warnings"] == 100


def test_fmu_adapter_reports_variables_with_closest_names(test_fmu):
    plant = FmuPlant({"fmu": str(test_fmu)})
    plant.key_paths = {"gyro_elx": "plant.mapping.elevation.feedback"}
    with pytest.raises(PlantConfigError) as exc:
        plant.configure(["u_el", "gyro_tr"], ["gyro_elx", "u_tr"])
    msg = str(exc.value)
    assert exc.value.path == "plant"  # first problem: gyro_tr as input has no key path here
    assert "'gyro_tr' has causality 'output', expected 'input'" in msg
    assert "plant.mapping.elevation.feedback: FMU has no variable 'gyro_elx'" in msg
    assert "'gyro_el'" in msg
    assert "'u_tr' has causality 'input', expected 'output'" in msg
    assert plant.check_settable("max_torque_el_nm").startswith("FMU variable")
    assert plant.check_settable("fail_at_s") is None  # tunable parameter
    assert plant.check_settable("speed_kmh") is None  # input
    plant.close()


def test_fmu_set_value_and_start_values(test_fmu):
    plant = FmuPlant({"fmu": str(test_fmu), "parameters": {"gun_mass_kg": 1500.0}})
    assert plant.start_value("gun_mass_kg") == 1500.0
    assert plant.start_value("gun_cog_m") == 0.12
    plant.configure(["u_el"], ["gyro_el"])
    plant.activate(0.0)
    plant.set_value("speed_kmh", 20.0)
    assert plant.get_value("speed_kmh") == 20.0
    with pytest.raises(PlantError, match="no variable 'sped_kmh'"):
        plant.set_value("sped_kmh", 1.0)
    plant.deactivate()
    plant.deactivate()  # idempotent
    plant.close()
    plant.close()


def test_fmu_run_through_load_run(test_fmu, tmp_path):
    m, _ = _fmu_master(test_fmu, tmp_path, n=200)
    m.run()
    run = load_run(tmp_path)
    assert "plant.friction_torque_el" in run.signals and run.time.size == 200


def test_realtime_warm_up_leaves_the_controller_untouched(tmp_path):
    import controller

    plant = FakePlant(sleep_s=1e-4)
    plant.configure(["u"], ["gyro"])
    ctrl = controller.MultiAxisController({"elevation": controller.AxisParams.elevation()},
                                          dt=1e-3, seed=0)
    ref = controller.MultiAxisController({"elevation": controller.AxisParams.elevation()},
                                         dt=1e-3, seed=0)
    wiring = Wiring.of(["elevation"], ["u"], ["gyro"], [["gyro", "gyro", 0.0, 0.0]], ["gyro"])
    m = Master(plant, ctrl, wiring, np.full((50, 1), 0.1), rate_hz=1000.0)
    m._warm_controller()
    meas = np.array([[0.1, 0.0, 0.0, 0.0, 0.0]])
    assert np.array_equal(ctrl.step(meas), ref.step(meas))
    assert np.array_equal(ctrl.signals[0], ref.signals[0])


def test_progress_lines(tmp_path):
    import io

    from cosim.progress import Progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    plain = io.StringIO()
    p = Progress(0.0, 10.0, stream=plain)
    for t in np.arange(0.5, 10.01, 0.5):
        p.update(float(t))
    p.close()
    lines = plain.getvalue().splitlines()
    assert 5 <= len(lines) <= 11  # about every 10 %, not every update
    assert "10.00/10.00 s" in lines[-1] and "RTF" in lines[-1] and "ETA" in lines[-1]
    tty = Tty()
    p = Progress(0.0, 10.0, stream=tty)
    p.update(10.0)
    p.close()
    assert tty.getvalue().startswith("\r[") and tty.getvalue().endswith("\n")


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "protocol"])
def test_non_finite_plant_output_stops_the_run(test_fmu, tmp_path, fast):
    m, plant = _fmu_master(test_fmu, tmp_path, fast=fast)
    m.events = [Event(step=500, time_s=0.5, kind="plant", target="hull_amp",
                      value=float("nan"))]
    r = m.run()
    assert r.status == "failed" and r.error.exit_code == 3
    assert "non-finite plant output 'plant.gyro_el'" in str(r.error)
    assert r.error.time == pytest.approx(0.501)  # the first sample after the event's doStep
    data = read_data(tmp_path)
    assert np.all(np.isfinite(data[:501, 1:]))  # everything before it is kept and finite


def test_mapping_gain_and_offset_scale_measurements_gyro_and_actuator(tmp_path):
    from cosim.scenario_spec import MappedSignal

    class Recording(FakeController):
        def step(self, meas):
            self.last = meas.copy()
            return super().step(meas)

    plant = FakePlant()
    plant.configure(["u"], ["gyro"])
    ctrl = Recording(1)
    gyro_dps = MappedSignal("gyro", "plant.mapping.elevation.gyro", name="gyro", gain=2.0,
                            offset=0.5)
    u = MappedSignal("u", "plant.mapping.elevation.u", name="u", gain=-3.0, offset=0.25)
    wiring = Wiring.of(["elevation"], [u], ["gyro"], [[gyro_dps, "gyro", 0.0, 0.0]], [gyro_dps])
    m = Master(plant, ctrl, wiring, np.full((200, 1), 0.1), rate_hz=1000.0)
    r = m.run()
    assert r.status == "completed"
    w = plant.w  # the plant's own value after the last step
    # the controller saw gain * value + offset (feedback) and the raw value (rel_rate)
    assert ctrl.last[0, 1] == pytest.approx(2.0 * ctrl.last[0, 2] + 0.5)
    # the full-rate gyro of the accuracy is scaled like the feedback
    assert r.gyro[-1, 0] == pytest.approx(ctrl.last[0, 1])
    # the plant got gain * u + offset
    assert plant.u == pytest.approx(-3.0 * ctrl._sig[0, 0] + 0.25)
    assert np.isfinite(w)


def test_command_event_moves_the_command_through_the_rate_limiter(tmp_path):
    plant = FakePlant()
    ev = Event(step=100, time_s=0.1, kind="command", target="elevation", value=5.0,
               axis="elevation")
    m, _ = _master(plant, tmp_path, n=400, events=[ev])
    m.rate_limits = [240.0 * np.pi / 180.0]
    r = m.run()
    cmd = r.command[:, 0]
    deg = np.pi / 180.0
    assert np.all(cmd[:100] == 0.1)  # before the event: the configured command
    step = 240.0 * deg * 1e-3
    assert cmd[100] == pytest.approx(0.1 - step)  # from 0.1 rad/s down at the limit
    assert cmd[-1] == pytest.approx(5.0 * deg)
    assert np.max(np.abs(np.diff(cmd[100:]))) <= step * (1 + 1e-12)
    assert r.events[0].fired_at_s == pytest.approx(0.1)
