"""FMI behaviour of the TurretPlant FMU: step-size independence, FMU state, versions, errors."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from cosim.fmi.runner import FmuCallError, PlantRunner

SIGNALS = ["gyro_el", "gyro_tr", "rel_rate_el", "hull_pitch_rate", "hull_bounce", "accel_el",
           "friction_torque_el", "rel_angle_tr", "distance"]
SCENARIO = {"terrain": 1, "path": 1, "speed_kmh": 20.0}


def held_inputs(t: float) -> dict[str, float]:
    """Commands that change every 2 ms (held between), the same for every step size."""
    k = math.floor(t / 2e-3 + 1e-9)
    return {"u_el": 0.3 * math.sin(0.011 * k) + 0.25, "u_tr": 0.2 * math.sin(0.007 * k)}


def run_with_step(step: float, version: int = 2, stop: float = 3.0, **extra) -> dict:
    with PlantRunner(version, {**SCENARIO, **extra}) as p:
        r = p.run(stop, step, SIGNALS, inputs=held_inputs)
    every = int(round(2e-3 / step))
    return {k: v[::every] for k, v in r.items()} if every > 1 else r


@pytest.fixture(scope="module")
def reference(turret_fmu2):
    return run_with_step(1e-3)


@pytest.mark.parametrize("step", [0.5e-3, 2e-3])
def test_result_does_not_depend_on_the_communication_step(reference, step):
    """Steps that are multiples of the 0.25 ms sub-step give the same trajectory (1e-9)."""
    other = run_with_step(step)
    ref = reference
    n = min(len(ref["time"]), len(other["time"]))
    np.testing.assert_allclose(other["time"][:n], ref["time"][:n], atol=1e-9)
    for name in SIGNALS:
        scale = max(np.max(np.abs(ref[name])), 1e-6)
        np.testing.assert_allclose(other[name][:n], ref[name][:n], atol=1e-9 * scale,
                                   err_msg=name)


def test_odd_communication_steps_stay_within_tolerance(reference):
    """A 0.4 ms step (0.2 ms sub-steps) stays within 0.5 % of each signal's range."""
    other = run_with_step(0.4e-3)
    ref = reference
    n = min(len(ref["time"]), len(other["time"]))
    for name in ("gyro_el", "hull_pitch_rate", "hull_bounce", "accel_el", "rel_angle_tr"):
        span = np.ptp(ref[name])
        assert np.max(np.abs(other[name][:n] - ref[name][:n])) < 0.005 * span, name


def test_resuming_from_a_saved_state_is_bit_identical():
    noisy = {**SCENARIO, "gyro_noise_sigma_dps": 0.14, "terrain": 3, "seed": 11}
    with PlantRunner(2, noisy) as p:
        p.run(0.5, 1e-3, [], inputs=held_inputs)
        state = p.slave.getFMUstate()
        t0 = p.time
        first = p.run(0.5, 1e-3, SIGNALS, inputs=held_inputs)
        p.slave.setFMUstate(state)
        p.time = t0
        again = p.run(0.5, 1e-3, SIGNALS, inputs=held_inputs)
        p.slave.freeFMUstate(state)
    for name in SIGNALS:
        np.testing.assert_array_equal(again[name], first[name], err_msg=name)


@pytest.mark.parametrize("version", [2, 3])
def test_serialized_state_forks_a_new_instance(version):
    """Serialize a warmed-up state, restore it into a fresh instance, get the same run."""
    params = {**SCENARIO, "terrain": 3, "seed": 4, "gyro_noise_sigma_dps": 0.1}
    with PlantRunner(version, params) as a:
        a.run(0.5, 1e-3, [], inputs=held_inputs)
        get_state = a.slave.getFMUState if version == 3 else a.slave.getFMUstate
        serialize = a.slave.serializeFMUState if version == 3 else a.slave.serializeFMUstate
        blob = bytes(serialize(get_state()))
        t0 = a.time
        expected = a.run(0.3, 1e-3, SIGNALS, inputs=held_inputs)
    with PlantRunner(version, {}) as b:  # default parameters: the state carries them
        deserialize = b.slave.deserializeFMUState if version == 3 else b.slave.deSerializeFMUstate
        set_state = b.slave.setFMUState if version == 3 else b.slave.setFMUstate
        set_state(deserialize(blob))
        b.time = t0
        got = b.run(0.3, 1e-3, SIGNALS, inputs=held_inputs)
    for name in SIGNALS:
        np.testing.assert_array_equal(got[name], expected[name], err_msg=name)


def test_both_fmi_versions_give_the_same_outputs():
    a = run_with_step(1e-3, version=2, stop=1.0, gyro_noise_sigma_dps=0.14, seed=2)
    b = run_with_step(1e-3, version=3, stop=1.0, gyro_noise_sigma_dps=0.14, seed=2)
    for name in SIGNALS:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_instances_are_independent_across_threads(reference):
    """Four instances stepped concurrently each reproduce the single-threaded run."""
    results: dict[int, dict] = {}

    def work(i: int) -> None:
        results[i] = run_with_step(1e-3)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(results) == [0, 1, 2, 3]
    for r in results.values():
        for name in SIGNALS:
            np.testing.assert_array_equal(r[name], reference[name], err_msg=name)


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name,value", [("u_el", math.nan), ("speed_kmh", math.inf),
                                        ("inertia_scale_tr", 0.0),
                                        ("friction_scale_el", -1.0)])
def test_bad_inputs_are_fmi_errors_with_a_message(version, name, value):
    with PlantRunner(version, {}) as p:
        with pytest.raises(Exception, match="failed with status 3"):
            p.set(name, value)
        assert any(name in m for m in p.messages), p.messages
        p.step(1e-3)  # the rejected value was not taken: the instance keeps working
        assert np.isfinite(p.get(["gyro_el"])[0])


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("params,word", [
    ({"terrain": 7}, "terrain"), ({"j_el_kgm2": -1.0}, "j_el_kgm2"),
    ({"elevation_min_deg": 30.0}, "elevation_min_deg"), ({"iso_class": 0}, "iso_class"),
    ({"vehicle_mass_kg": 1000.0}, "vehicle_mass_kg"), ({"substep_s": 0.5}, "substep_s"),
])
def test_bad_parameters_fail_initialization_with_a_message(version, params, word):
    with pytest.raises(FmuCallError) as exc:
        PlantRunner(version, params)
    assert any(word in m for m in exc.value.messages), exc.value.messages


def test_parameters_are_fixed_after_initialization():
    with PlantRunner(2, {}) as p:
        with pytest.raises(Exception, match="status 3"):
            p.set("gun_mass_kg", 100.0)
        assert any("fixed after initialization" in m for m in p.messages)
        with pytest.raises(Exception, match="status 3"):
            p.set("terrain", 1)


def test_bad_step_size_is_an_error_not_a_crash():
    with PlantRunner(2, {}) as p:
        with pytest.raises(Exception, match="status 3"):
            p.slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=-1e-3)
        assert any("step size" in m for m in p.messages)
        p.step(1e-3)


@pytest.mark.parametrize("version", [2, 3])
def test_foreign_state_bytes_are_rejected_with_a_message(version):
    with PlantRunner(version, {}) as p:
        deserialize = p.slave.deserializeFMUState if version == 3 else p.slave.deSerializeFMUstate
        serialize = p.slave.serializeFMUState if version == 3 else p.slave.serializeFMUstate
        get_state = p.slave.getFMUState if version == 3 else p.slave.getFMUstate
        good = bytes(serialize(get_state()))
        for blob in (good[:-8], b"\0" * len(good)):
            with pytest.raises(Exception, match="status 3"):
                deserialize(blob)
        assert any("TurretPlant state" in m for m in p.messages), p.messages
        p.step(1e-3)
