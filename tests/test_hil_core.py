"""Bench core: config validation, scaling, safety functions, pacing (software loopback board)."""

from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pytest

from cosim.errors import ConfigError, PlantConfigError, PlantError, PlantFault
from cosim.plant import Plant, load_plant
from hil.board_plant import BoardPlant
from hil.config import parse_bench_config
from hil.loopback import LoopbackBoard
from hil.rt import Pacer
from hil.safety import FaultCheck, FaultLatch, OutputLimiter, SensorSanity
from hil.timing import timing_summary, worst_streak

RATE = 1000.0


def section(**over):
    s = {
        "board": "virtual",
        "channels": {
            "feedback_tr": {"direction": "in", "physical": "ai0", "signal": "gyro_tr",
                            "scale": 0.2, "offset": 0.01},
            "disturbance_tr": {"direction": "in", "physical": "ai1", "signal": "hull_rate_tr",
                               "scale": 0.2},
            "rel_tr": {"direction": "difference", "signal": "rel_rate_tr",
                       "of": ["feedback_tr", "disturbance_tr"]},
            "motor_tr": {"direction": "out", "physical": "ao0", "signal": "u_tr",
                         "scale": 10.0},
        },
    }
    s.update(over)
    return s


def make(respond=None, rate=RATE, tmp_path=None, files=False, **over):
    cfg = parse_bench_config(section(**over), rate_hz=rate)
    board = LoopbackBoard(respond)
    plant = BoardPlant(cfg, board, out_dir=tmp_path if files else None, latch_dir=tmp_path)
    return plant, board


# --------------------------------------------------------------------------- config


@pytest.mark.parametrize(
    ("edit", "path"),
    [
        (lambda s: s["channels"]["feedback_tr"].update(scale=0), "hil.channels.feedback_tr.scale"),
        (lambda s: s["channels"]["feedback_tr"].update(scale="1"),
         "hil.channels.feedback_tr.scale"),
        (lambda s: s["channels"]["feedback_tr"].pop("physical"),
         "hil.channels.feedback_tr.physical"),
        (lambda s: s["channels"]["feedback_tr"].update(scal=1), "hil.channels.feedback_tr.scal"),
        (lambda s: s["channels"]["motor_tr"].update(max=2.0), "hil.channels.motor_tr.max"),
        (lambda s: s["channels"]["motor_tr"].update(safe=5.0), "hil.channels.motor_tr.safe"),
        (lambda s: s["channels"]["rel_tr"].update(of=["feedback_tr", "nope"]),
         "hil.channels.rel_tr.of"),
        (lambda s: s["channels"]["disturbance_tr"].update(physical="ai0"),
         "hil.channels.disturbance_tr.physical"),
        (lambda s: s.update(board="nidaq"), "hil.board"),
        (lambda s: s.update(overrun_policy="halt"), "hil.overrun_policy"),
        (lambda s: s.update(realtime={"spin_us": 5000}), "hil.realtime.spin_us"),
        (lambda s: s.update(realtime={"sched_fifo_priority": 120}),
         "hil.realtime.sched_fifo_priority"),
        (lambda s: s.update(safety={"fault_time_s": -1}), "hil.safety.fault_time_s"),
        (lambda s: s.update(labjack={}), "hil.labjack"),
    ],
)
def test_config_errors_name_the_key(edit, path):
    s = section()
    edit(s)
    with pytest.raises(ConfigError) as exc:
        parse_bench_config(s, rate_hz=RATE)
    assert exc.value.path == path


def test_unknown_key_suggests_the_right_one():
    s = section()
    s["channels"]["feedback_tr"]["ofset"] = 0.0
    with pytest.raises(ConfigError, match="did you mean 'offset'"):
        parse_bench_config(s, rate_hz=RATE)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda s: s["channels"]["feedback_tr"].update(scale=0),
         "hil.channels.feedback_tr.scale: expected a non-zero number, found 0"),
        (lambda s: s.update(realtime={"spin_us": "x"}),
         "hil.realtime.spin_us: expected a number, found string 'x'"),
        (lambda s: s["channels"].update(extra=3), "hil.channels.extra: expected a table, found"),
        (lambda s: s["channels"]["motor_tr"].update(safe=5.0),
         r"hil.channels.motor_tr.safe: expected a value inside \[min, max\] = \[-1, 1\], found 5"),
    ],
)
def test_config_errors_say_what_was_expected_and_found(edit, message):
    s = section()
    edit(s)
    with pytest.raises(ConfigError, match=message):
        parse_bench_config(s, rate_hz=RATE)


def test_bad_rate_is_a_config_error():
    with pytest.raises(ConfigError) as exc:
        parse_bench_config(section(), rate_hz=0)
    assert exc.value.path == "simulation.rate_hz"


def test_config_error_before_the_board_is_touched(monkeypatch):
    """The factory validates everything before a board (or server process) exists."""
    import hil.boards.virtual as virtual

    def boom(*a, **k):
        raise AssertionError("board started before the config was validated")

    monkeypatch.setattr(virtual.VirtualBoard, "_start_server", boom)
    s = section()
    s["channels"]["motor_tr"]["scale"] = 0.0
    with pytest.raises(ConfigError, match=r"motor_tr\.scale"):
        load_plant("virtual", s, path="hil", rate_hz=RATE, seed=0, out_dir=None)


def test_scaling_and_difference_channel():
    plant, board = make(lambda out, k: np.array([1.0, 0.5]))
    assert isinstance(plant, Plant)
    plant.configure(["u_tr"], ["gyro_tr", "hull_rate_tr", "rel_rate_tr"])
    plant.activate(0.0)
    out = np.zeros(3)
    plant.read(out)
    assert out == pytest.approx([0.2 * 1.0 + 0.01, 0.2 * 0.5, 0.2 + 0.01 - 0.1])
    plant.write(np.array([0.25]))
    assert board.out == pytest.approx([2.5])  # 10 V per unit
    plant.close()
    assert board.closed


def test_unknown_signal_is_a_plant_config_error():
    plant, _ = make()
    with pytest.raises(PlantConfigError, match="gyro_el") as exc:
        plant.configure(["u_tr"], ["gyro_el"])
    assert exc.value.path == "hil.channels"
    with pytest.raises(PlantConfigError, match="u_el"):
        plant.configure(["u_el"], ["gyro_tr"])
    # the master tells which mapping key asked for the signal
    plant.key_paths = {"accel_el": "plant.mapping.elevation.accel"}
    with pytest.raises(PlantConfigError, match="map a constant") as exc:
        plant.configure(["u_tr"], ["gyro_tr", "accel_el"])
    assert exc.value.path == "plant.mapping.elevation.accel"


# --------------------------------------------------------------------------- safety


def test_output_limiter_clamps_and_slews():
    lim = OutputLimiter([-1.0], [1.0], [100.0], 1e-3, [0.0])
    out = np.zeros(1)
    lim.apply(np.array([5.0]), out)
    assert out[0] == pytest.approx(0.1)  # 100 /s * 1 ms
    for _ in range(20):
        lim.apply(np.array([5.0]), out)
    assert out[0] == pytest.approx(1.0)
    lim.apply(np.array([np.nan]), out)
    assert out[0] == pytest.approx(0.9)  # NaN -> safe value 0, slew limited
    assert lim.clamped[0] > 0 and lim.slewed[0] > 0


def test_fault_check_trips_after_its_time_not_before():
    fc = FaultCheck(["u_tr"], 0.9, 0.05, 1e-3)
    u = np.array([0.95])
    for _ in range(49):
        fc.check(u, 0.0)
    with pytest.raises(PlantFault, match="FAULT CHECK"):
        fc.check(u, 0.0)
    fc.reset()
    for i in range(500):  # interrupted excursions never trip
        fc.check(np.array([0.95 if i % 40 else 0.0]), 0.0)


def test_sensor_sanity_nan_range_stuck():
    s = SensorSanity(["a"], [-1.0], [1.0], [0.01], 1e-3)
    with pytest.raises(PlantFault, match="nan"):
        s.check(np.array([0.0]), np.array([np.nan]), 0.0)
    s.reset()
    with pytest.raises(PlantFault, match="outside"):
        s.check(np.array([0.0]), np.array([2.0]), 0.0)
    s.reset()
    for i in range(100):
        s.check(np.array([i * 1e-3]), np.array([0.0]), 0.0)
    with pytest.raises(PlantFault, match="stuck"):
        for _ in range(20):
            s.check(np.array([0.5]), np.array([0.0]), 0.0)


def run_cycles(plant, n, values=0.0, slow_at=(), slow_s=0.0):
    out = np.zeros(len(plant.output_names))
    t = 0.0
    for k in range(n):
        plant.read(out)
        if k in slow_at:
            time.sleep(slow_s)
        plant.write(np.full(len(plant.input_names), values))
        plant.advance(t, plant.period)
        t += plant.period


def test_fault_check_puts_outputs_safe_and_latches(tmp_path):
    plant, board = make(tmp_path=tmp_path, safety={"fault_time_s": 0.02})
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    with pytest.raises(PlantFault, match="FAULT CHECK") as exc:
        run_cycles(plant, 200, values=1.0)
    assert exc.value.exit_code == 4
    assert board.out == pytest.approx([0.0])  # safe state written at the trip
    plant.close()
    assert "FAULT CHECK" in plant.summary()["hil"]["fault"]
    # a restart needs the explicit reset
    plant2, _ = make(tmp_path=tmp_path)
    plant2.configure(["u_tr"], ["gyro_tr"])
    with pytest.raises(PlantFault, match="latched"):
        plant2.activate(0.0)
    assert FaultLatch(plant2.cfg.board_id(), tmp_path).get() is not None
    assert plant2.reset()
    plant2.activate(0.0)
    plant2.close()


def test_nan_sensor_trips_safe_state(tmp_path):
    def respond(out, k):
        return np.array([np.nan if k == 30 else 0.001 * (k % 7), 0.0 + 0.001 * (k % 5)])

    plant, board = make(respond, tmp_path=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    with pytest.raises(PlantFault, match="'feedback_tr' is nan; outputs set to their safe"):
        run_cycles(plant, 100, values=0.3)
    assert board.out == pytest.approx([0.0])
    plant.close()


def test_stuck_sensor_trips_safe_state(tmp_path):
    def respond(out, k):
        return np.array([0.123 if k > 20 else 0.001 * k, 0.001 * (k % 5)])

    plant, board = make(respond, tmp_path=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    with pytest.raises(PlantFault, match="stuck"):
        run_cycles(plant, 2000, values=0.3)  # default stuck time 0.5 s
    assert board.out == pytest.approx([0.0])
    assert 500 <= board.k <= 540
    plant.close()


@pytest.mark.parametrize("op", ["read", "write"])
@pytest.mark.parametrize("error", [RuntimeError("cable pulled"), PlantFault("board fault")])
def test_board_io_failure_writes_safe_outputs_first(tmp_path, op, error):
    plant, board = make(tmp_path=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    run_cycles(plant, 3, values=0.5)
    assert board.out[0] != 0.0
    safe_writes = board.safe_writes

    def fail(volts):
        raise error

    setattr(board, op, fail)
    out = np.zeros(1)
    # a board's own error goes on as it is, any other one becomes a PlantError naming the board
    with pytest.raises(PlantError, match="board fault" if isinstance(error, PlantFault)
                       else "loopback board .* failed: cable pulled"):
        plant.read(out)
        plant.write(np.array([0.5]))
    assert board.safe_writes == safe_writes + 1
    plant.close()


def test_sigint_handler_writes_safe_outputs_first(tmp_path):
    plant, board = make(tmp_path=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    out = np.zeros(1)
    with pytest.raises(KeyboardInterrupt):
        for _ in range(1000):
            plant.read(out)
            plant.write(np.array([0.5]))
            assert board.out[0] != 0.0
            os.kill(os.getpid(), signal.SIGINT)
            plant.advance(0.0, 1e-3)
    assert board.out == pytest.approx([0.0])
    plant.close()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# --------------------------------------------------------------------------- pacing


def test_pacer_has_no_drift():
    p = Pacer(1e-3, spin_s=200e-6)
    p.start()
    t0 = time.monotonic_ns()
    for _ in range(300):
        p.wait()
    # deadlines are absolute: the 300th wait ends at t0 + 300 ms whatever each wake cost
    # (plus whole periods dropped when the machine stalled the loop for several periods)
    assert p.next_deadline_ns - p.t0_ns == (301 + p.skipped) * 1_000_000
    elapsed = time.monotonic_ns() - t0
    assert elapsed >= 300 * 1_000_000 - 1_000_000


def test_mean_period_equals_configured(tmp_path):
    plant, _ = make(tmp_path=tmp_path, rate=500.0, files=True)
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    run_cycles(plant, 1000)  # 2 s
    plant.close()
    log = plant.timing_log.array()
    # the mean period over the run is the nominal one: wake times sit on the deadline grid
    # (periods the machine stalled for several periods are dropped whole and counted)
    s = plant.summary()["hil"]["timing"]
    mean = (log[-1, 0] - log[0, 0]) / (len(log) - 1 + s["skipped_periods"])
    assert mean == pytest.approx(2e-3, rel=0.01)
    assert s["periods"] == 999  # the start-up period is reported apart
    assert plant.summary()["hil"]["startup_period_ms"] is not None
    assert (tmp_path / "timing.npz").is_file()
    assert (tmp_path / "plots" / "timing_histogram.png").is_file()
    assert "period jitter" in plant.report()


@pytest.mark.parametrize("policy", ["count", "warn"])
def test_slow_step_counted_as_overrun(tmp_path, policy, capsys):
    plant, _ = make(tmp_path=tmp_path, overrun_policy=policy)
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    run_cycles(plant, 200, slow_at=(50, 120), slow_s=0.004)
    plant.close()
    s = plant.summary()["hil"]["timing"]
    assert s["overruns"] >= 2
    flags = plant.timing_log.array()[:, 5]
    assert flags[49] == 1 and flags[119] == 1  # period k is log row k - 1 (start-up apart)
    assert s["period_max_us"] > 3000
    err = capsys.readouterr().err
    assert ("overrun" in err) == (policy == "warn")


def test_overrun_policy_stop_after_n_consecutive(tmp_path):
    plant, board = make(tmp_path=tmp_path, overrun_policy="stop", overrun_stop_after=10)
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    try:
        # isolated slow periods are counted and tolerated
        run_cycles(plant, 60, values=0.2, slow_at=(10, 30), slow_s=0.0015)
        assert plant.summary()["hil"]["timing"]["overruns"] >= 2
        # a controller that is always too slow stops the run after 10 consecutive overruns
        with pytest.raises(PlantFault, match="10 consecutive overruns"):
            run_cycles(plant, 100, values=0.2, slow_at=range(100), slow_s=0.0015)
        assert board.out == pytest.approx([0.0])
        assert plant.stop_reason == "10 consecutive overruns"
    finally:
        plant.close()
    # an overrun stop is not a fault of the turret: no latch
    assert FaultLatch(plant.cfg.board_id(), tmp_path).get() is None


def test_timing_summary_and_streak():
    assert worst_streak(np.array([0, 1, 1, 0, 1, 1, 1, 0])) == 3
    assert worst_streak(np.zeros(5)) == 0
    log = np.zeros((5, 6))
    log[:, 2] = [0, 1000, 1100, 900, 3000]
    log[:, 5] = [0, 0, 0, 0, 1]
    s = timing_summary(log, 1e-3)
    assert s["period_jitter_max_us"] == pytest.approx(2000)
    assert s["overruns"] == 1 and s["periods_over_2x"] == 1


def test_realtime_options_degrade_with_a_warning(tmp_path, monkeypatch):
    import hil.rt as rt

    def deny(*a, **k):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(rt.os, "sched_setscheduler", deny)
    monkeypatch.setattr(rt.os, "sched_setaffinity", deny)
    plant, _ = make(tmp_path=tmp_path, realtime={"sched_fifo_priority": 50,
                                                 "cpu_affinity": [0]})
    plant.configure(["u_tr"], ["gyro_tr"])
    with pytest.warns(RuntimeWarning) as rec:
        plant.activate(0.0)
    msgs = " ".join(str(w.message) for w in rec)
    assert "SCHED_FIFO" in msgs and "affinity" in msgs
    run_cycles(plant, 10)
    plant.close()
    s = plant.summary()["hil"]
    assert any("SCHED_FIFO" in d for d in s["realtime_degraded"])
    assert any("affinity" in d for d in s["realtime_degraded"])


def test_gc_is_kept_out_of_the_loop(tmp_path):
    import gc

    plant, _ = make(tmp_path=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    assert gc.isenabled()
    plant.activate(0.0)
    assert not gc.isenabled()
    plant.close()
    assert gc.isenabled()


def test_real_board_cannot_set_parameters(tmp_path):
    plant, _ = make(tmp_path=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    with pytest.raises(PlantError, match="cannot set"):
        plant.set_value("speed_kmh", 10.0)
    plant.close()
    assert math.isfinite(plant.period)


def test_timing_log_tail_crosses_a_chunk_boundary_and_keeps_the_limit():
    from hil.rt import TimingLog

    log = TimingLog()
    n = TimingLog.CHUNK + 5
    for i in range(n):
        log.append(float(i), 0.0, float(i), 0.0, 0.0, float(i % 2))
    rows = log.tail(TimingLog.CHUNK - 3, 10)
    assert list(rows[:, 2]) == [float(i) for i in range(TimingLog.CHUNK - 3, n)]
    assert list(log.tail(0, 4)[:, 2]) == [float(i) for i in range(n - 4, n)]  # the last 4
    assert log.tail(n, 10).shape == (0, len(TimingLog.COLUMNS))
