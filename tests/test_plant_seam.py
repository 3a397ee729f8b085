"""The plant seam: kinds found by name through entry points, and every kind (FMU, isolated FMU,
system of FMUs, board) through the same lifecycle."""

import pytest

from cosim.errors import ConfigError
from cosim.plant import load_plant, plant_kinds


def test_fmu_kind_is_registered():
    assert "fmu" in plant_kinds()


def test_unknown_kind_names_the_key_and_suggests():
    with pytest.raises(ConfigError) as exc:
        load_plant("fmv", {}, path="plant.kind", rate_hz=1000.0, seed=0, out_dir=None)
    assert exc.value.path == "plant.kind"
    assert "did you mean 'fmu'" in str(exc.value)


# --------------------------------------------------------------------------------------------
# every plant kind through the same lifecycle

import math  # noqa: E402

import numpy as np  # noqa: E402

from cosim.errors import PlantConfigError  # noqa: E402
from cosim.plant import Plant  # noqa: E402

H = 1e-3


def _fmu(tmp_path):
    return load_plant("fmu", {"fmu": "builtin"}, path="plant", rate_hz=1e3, seed=1,
                      out_dir=None), ["u_el"], ["gyro_el", "rel_rate_el"], "speed_kmh"


def _isolated(tmp_path):
    return load_plant("fmu", {"fmu": "builtin", "isolate": True}, path="plant", rate_hz=1e3,
                      seed=1, out_dir=None), ["u_el"], ["gyro_el", "rel_rate_el"], "speed_kmh"


def _system(tmp_path):
    from support_fmu import build_fmu

    section = {"fmus": [{"name": "drive", "fmu": str(build_fmu("sysgain2")),
                         "parameters": {"k": 2.0}},
                        {"name": "body", "fmu": str(build_fmu("sysint2"))}],
               "connections": [{"from": "drive.y", "to": "body.u"}]}
    plant = load_plant("fmu", section, path="plant", rate_hz=1e3, seed=1, out_dir=None)
    return plant, ["drive.u"], ["body.x"], None


def _board(tmp_path):
    from hil.board_plant import BoardPlant
    from hil.config import parse_bench_config
    from hil.loopback import LoopbackBoard

    cfg = parse_bench_config({"board": "virtual", "channels": {
        "feedback_tr": {"direction": "in", "physical": "ai0", "signal": "gyro_tr",
                        "scale": 0.2},
        "motor_tr": {"direction": "out", "physical": "ao0", "signal": "u_tr", "scale": 10.0}}},
        rate_hz=1e3)
    return BoardPlant(cfg, LoopbackBoard(), latch_dir=tmp_path), ["u_tr"], ["gyro_tr"], None


@pytest.mark.parametrize("build", [_fmu, _isolated, _system, _board],
                         ids=["fmu", "isolated fmu", "fmu system", "board (loopback)"])
def test_every_plant_kind_goes_through_the_same_lifecycle(build, tmp_path):
    plant, inputs, outputs, settable = build(tmp_path)
    try:
        assert isinstance(plant, Plant)
        assert set(outputs) <= set(plant.output_names)
        assert set(inputs) <= set(plant.input_names)
        # a signal the plant does not have is refused before anything moves, under its key
        with pytest.raises(PlantConfigError) as exc:
            plant.configure(inputs, [*outputs, "no_such_signal"],
                            {"no_such_signal": "plant.mapping.elevation.gyro"})
        assert exc.value.path == "plant.mapping.elevation.gyro"
    finally:
        plant.close()
    plant, inputs, outputs, settable = build(tmp_path)
    try:
        plant.configure(inputs, outputs, {})
        plant.activate(0.0)
        y = np.zeros(len(outputs))
        u = np.full(len(inputs), 0.6)  # past the built-in axis' friction and unbalance
        seen = []
        for k in range(50):
            plant.read(y)
            assert np.all(np.isfinite(y))
            seen.append(y.copy())
            plant.write(u)
            if k == 25 and settable is not None:
                assert plant.check_settable(settable) is None
                plant.set_value(settable, 5.0)
            plant.advance(k * H, H)
        assert isinstance(plant.summary(), dict) and isinstance(plant.report(), str)
        if not plant.realtime:  # a driven plant responds to its input
            assert not np.allclose(seen[0], seen[-1])
        plant.deactivate()
        plant.deactivate()  # safe to call again
    finally:
        plant.close()
        plant.close()  # and so is close
    assert math.isfinite(float(y[0]))
