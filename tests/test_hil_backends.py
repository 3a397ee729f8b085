"""Vendor backends against fakes of the vendor libraries (NI-DAQmx, Comedi, LabJack LJM).

Only the vendor library calls are faked: the backend, the board plant, scaling and safety are
the real code. Each test checks that the backend issues the right configuration and I/O calls.
"""

from __future__ import annotations

import ctypes
import sys
import types
from enum import Enum

import numpy as np
import pytest

from cosim.errors import ConfigError, PlantConfigError, PlantFault
from cosim.plant import load_plant

GYRO = 0.17453293


def channels(in_phys="ai0", out_phys="ao0", out_range=None):
    out = {"direction": "out", "physical": out_phys, "signal": "u_tr", "scale": 10.0}
    if out_range is not None:
        out["volt_range"] = out_range
        out["scale"] = (out_range[1] - out_range[0]) / 2
        out["offset"] = (out_range[1] + out_range[0]) / 2
    return {
        "feedback_tr": {"direction": "in", "physical": in_phys, "signal": "gyro_tr",
                        "scale": GYRO},
        "motor_tr": out,
    }


def install(monkeypatch, tmp_path, fake: types.ModuleType) -> types.ModuleType:
    """Put ``fake`` (named ``package.module``) and its package in ``sys.modules``; fault latches
    go to ``tmp_path``."""
    package, module = fake.__name__.split(".")
    pkg = types.ModuleType(package)
    setattr(pkg, module, fake)
    monkeypatch.setitem(sys.modules, package, pkg)
    monkeypatch.setitem(sys.modules, fake.__name__, fake)
    monkeypatch.setenv("TURRET_COSIM_STATE", str(tmp_path))
    return fake


def cycle(plant, n=5, u=0.25):
    out = np.zeros(len(plant.output_names))
    for k in range(n):
        plant.read(out)
        plant.write(np.array([u]))
        plant.advance(k * 1e-3, 1e-3)
    return out


# ============================================================================ NI-DAQmx fake


class FakeNI:
    """The parts of the nidaqmx package the backend uses, recording every call."""

    def __init__(self, ai=("Dev1/ai0", "Dev1/ai1"), ao=("Dev1/ao0", "Dev1/ao1")):
        self.calls: list[tuple] = []
        self.ai_volts = 1.0
        self.wait_codes: list[int] = []
        self.late_flags: list[int] = []
        calls = self.calls
        fake = self

        class AcquisitionType(Enum):
            HW_TIMED_SINGLE_POINT = 12522
            CONTINUOUS = 10123

        class TerminalConfiguration(Enum):
            DEFAULT = -1
            RSE = 10083
            NRSE = 10078
            DIFF = 10106
            PSEUDO_DIFF = 12529

        class Chans:
            def __init__(self, task, kind):
                self.task, self.kind = task, kind

            def add_ai_voltage_chan(self, phys, **kw):
                calls.append(("add_ai_voltage_chan", self.task.name, phys, kw))
                self.task.n += 1

            def add_ao_voltage_chan(self, phys, **kw):
                calls.append(("add_ao_voltage_chan", self.task.name, phys, kw))
                self.task.n += 1

        class Timing:
            def __init__(self, task):
                self.task = task

            def cfg_samp_clk_timing(self, rate, **kw):
                calls.append(("cfg_samp_clk_timing", self.task.name, rate, kw))

        class Task:
            def __init__(self, name=""):
                self.name = name
                self.n = 0
                self._handle = ctypes.c_void_p(id(self))
                self.ai_channels = Chans(self, "ai")
                self.ao_channels = Chans(self, "ao")
                self.timing = Timing(self)
                self.in_stream = ("in", self)
                self.out_stream = ("out", self)
                calls.append(("Task", name))

            def start(self):
                calls.append(("start", self.name))

            def stop(self):
                calls.append(("stop", self.name))

            def close(self):
                calls.append(("close", self.name))

            def write(self, data, auto_start=False):
                calls.append(("task_write", self.name, list(data), auto_start))

            def __enter__(self):
                return self

            def __exit__(self, *a):
                self.close()

        class Reader:
            def __init__(self, stream):
                self.task = stream[1]

            def read_one_sample(self, data, timeout=10.0):
                calls.append(("read_one_sample", self.task.name))
                data[:] = fake.ai_volts

        class Writer:
            def __init__(self, stream, auto_start=True):
                self.task = stream[1]
                calls.append(("Writer", self.task.name, auto_start))

            def write_one_sample(self, data, timeout=10.0):
                calls.append(("write_one_sample", self.task.name, list(np.asarray(data))))

        class PhysChans:
            def __init__(self, names):
                self.channel_names = list(names)

        class Device:
            def __init__(self, name):
                self.name = name
                self.ai_physical_chans = PhysChans(ai)
                self.ao_physical_chans = PhysChans(ao)

        class Devices(list):
            def __getitem__(self, key):
                if isinstance(key, str):
                    return next(d for d in self if d.name == key)
                return list.__getitem__(self, key)

        class System:
            @staticmethod
            def local():
                s = System()
                s.devices = Devices([Device("Dev1")])
                return s

        def wait(handle, timeout, is_late_ref):
            calls.append(("DAQmxWaitForNextSampleClock", timeout))
            is_late_ref._obj.value = fake.late_flags.pop(0) if fake.late_flags else 0
            return fake.wait_codes.pop(0) if fake.wait_codes else 0

        class Lib:
            pass

        lib = Lib()
        lib.DAQmxWaitForNextSampleClock = wait

        mod = types.ModuleType("nidaqmx")
        mod.Task = Task
        mod.constants = types.SimpleNamespace(AcquisitionType=AcquisitionType,
                                              TerminalConfiguration=TerminalConfiguration)
        mod.system = types.SimpleNamespace(System=System)
        readers = types.ModuleType("nidaqmx.stream_readers")
        readers.AnalogMultiChannelReader = Reader
        writers = types.ModuleType("nidaqmx.stream_writers")
        writers.AnalogMultiChannelWriter = Writer
        libmod = types.ModuleType("nidaqmx._lib")
        libmod.lib_importer = types.SimpleNamespace(windll=lib, cdll=lib,
                                                    task_handle=ctypes.c_void_p)
        mod.stream_readers, mod.stream_writers, mod._lib = readers, writers, libmod
        self.modules = {"nidaqmx": mod, "nidaqmx.constants": mod.constants,
                        "nidaqmx.stream_readers": readers, "nidaqmx.stream_writers": writers,
                        "nidaqmx._lib": libmod}
        self.AcquisitionType, self.TerminalConfiguration = AcquisitionType, TerminalConfiguration

    def names(self):
        return [c[0] for c in self.calls]


@pytest.fixture
def ni(monkeypatch, tmp_path):
    fake = FakeNI()
    for k, v in fake.modules.items():
        monkeypatch.setitem(sys.modules, k, v)
    monkeypatch.setenv("TURRET_COSIM_STATE", str(tmp_path))
    return fake


def ni_plant(tmp_path, **over):
    sec = {"board": "nidaqmx", "device": "Dev1", "channels": channels(), **over}
    return load_plant("nidaqmx", sec, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)


def test_nidaqmx_hw_timed_single_point_setup(ni, tmp_path):
    plant = ni_plant(tmp_path, nidaqmx={"terminal_config": "diff"})
    plant.configure(["u_tr"], ["gyro_tr"])
    ai = [c for c in ni.calls if c[0] == "add_ai_voltage_chan"]
    assert ai == [("add_ai_voltage_chan", "turret_cosim_ai", "Dev1/ai0",
                   {"terminal_config": ni.TerminalConfiguration.DIFF, "min_val": -10.0,
                    "max_val": 10.0})]
    ao = [c for c in ni.calls if c[0] == "add_ao_voltage_chan"]
    assert ao[0][2] == "Dev1/ao0"
    clk = [c for c in ni.calls if c[0] == "cfg_samp_clk_timing"]
    hwtsp = ni.AcquisitionType.HW_TIMED_SINGLE_POINT
    assert clk[0] == ("cfg_samp_clk_timing", "turret_cosim_ai", 1000.0,
                      {"sample_mode": hwtsp})
    assert clk[1] == ("cfg_samp_clk_timing", "turret_cosim_ao", 1000.0,
                      {"source": "/Dev1/ai/SampleClock", "sample_mode": hwtsp})
    assert ("Writer", "turret_cosim_ao", False) in ni.calls
    assert plant.board.hw_timed
    # nothing has been written before activation
    assert "write_one_sample" not in ni.names()
    plant.activate(0.0)
    names = ni.names()
    # the safe sample goes out before the tasks start
    first_write = names.index("write_one_sample")
    assert ni.calls[first_write][2] == [0.0]
    assert first_write < names.index("start")
    ni.calls.clear()
    out = cycle(plant, n=3, u=0.25)
    assert out[0] == pytest.approx(GYRO * 1.0)
    writes = [c for c in ni.calls if c[0] == "write_one_sample"]
    assert writes[-1][2] == [pytest.approx(2.5)]  # 10 V per unit
    # the loop is paced by the board: one DAQmxWaitForNextSampleClock per period
    assert ni.names().count("DAQmxWaitForNextSampleClock") == 3
    plant.close()
    names = ni.names()
    assert ("stop", "turret_cosim_ao") in ni.calls and ("close", "turret_cosim_ai") in ni.calls
    # safe state on close: a fresh on-demand task writes 0 V after the clocked tasks are gone
    last = [c for c in ni.calls if c[0] == "task_write"][-1]
    assert last[2] == [0.0] and last[3] is True
    assert names.index("task_write") > names.index("close")


def test_nidaqmx_late_and_missed_sample_clock_count_as_overruns(ni, tmp_path):
    plant = ni_plant(tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    ni.wait_codes = [0, -209802, 0, 0]
    ni.late_flags = [0, 0, 1, 0]
    cycle(plant, n=4)
    plant.close()
    t = plant.summary()["hil"]["timing"]
    assert t["overruns"] == 2


def test_nidaqmx_unknown_channel_and_device(ni, tmp_path):
    sec = {"board": "nidaqmx", "device": "Dev1", "channels": channels(in_phys="ai7")}
    plant = load_plant("nidaqmx", sec, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)
    with pytest.raises(PlantConfigError, match="Dev1/ai0") as exc:
        plant.configure(["u_tr"], ["gyro_tr"])
    assert exc.value.path == "hil.channels.feedback_tr.physical"
    sec = {"board": "nidaqmx", "device": "Dev9", "channels": channels()}
    plant = load_plant("nidaqmx", sec, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)
    with pytest.raises(PlantConfigError, match="Dev1") as exc:
        plant.configure(["u_tr"], ["gyro_tr"])
    assert exc.value.path == "hil.device"
    assert "write_one_sample" not in ni.names()


def test_nidaqmx_software_timed_for_usb_devices(ni, tmp_path):
    plant = ni_plant(tmp_path, nidaqmx={"hw_timed": False})
    plant.configure(["u_tr"], ["gyro_tr"])
    assert "cfg_samp_clk_timing" not in ni.names()
    plant.activate(0.0)
    cycle(plant, n=3)
    plant.close()
    assert "DAQmxWaitForNextSampleClock" not in ni.names()


# ============================================================================ Comedi fake


class _SwigArray(list):
    thisown = True

    def cast(self):
        return self


class _Insn:
    insn = n = subdev = 0
    chanspec = (0, 0, 0)
    data = None


class _InsnList:
    n_insns = 0
    insns = None


class FakeComedi(types.ModuleType):
    """Debian's comedilib SWIG module, with AO looped back to AI like the comedi_test driver."""

    COMEDI_SUBD_AI, COMEDI_SUBD_AO = 1, 2
    UNIT_volt = 0
    AREF_GROUND, AREF_COMMON, AREF_DIFF, AREF_OTHER = 0, 1, 2, 3

    INSN_READ, INSN_WRITE = 0x04000000, 0x05000000

    def __init__(self, helpers=True):
        super().__init__("comedi.comedi")
        self.calls: list[tuple] = []
        self.maxdata = 65535
        self.ao = {}
        self.ranges = {(1, 0): (-10.0, 10.0), (1, 1): (-5.0, 5.0), (2, 0): (-10.0, 10.0)}
        if helpers:  # the SWIG array helpers of the bindings
            self.insn_array = lambda n: _SwigArray(_Insn() for _ in range(n))
            self.lsampl_array = lambda n: _SwigArray(0 for _ in range(n))
            self.comedi_insnlist_struct = _InsnList
            self.cr_pack = lambda chan, rng, aref: (chan, rng, aref)
            self.comedi_do_insnlist = self._do_insnlist

    def _do_insnlist(self, dev, il):
        done = []
        for insn in il.insns[: il.n_insns]:
            chan = insn.chanspec[0]
            if insn.insn == self.INSN_READ:
                insn.data[0] = self.ao.get(chan, self.maxdata // 2 + len(self.calls) % 13)
            else:
                self.ao[chan] = insn.data[0]
            done.append((insn.insn, insn.subdev, insn.chanspec, insn.data[0]))
        self.calls.append(("do_insnlist", done))
        return il.n_insns

    def comedi_open(self, dev):
        self.calls.append(("open", dev))
        return "DEV" if dev == "/dev/comedi0" else None

    def comedi_find_subdevice_by_type(self, dev, t, start):
        return {1: 0, 2: 1}[t]

    def comedi_get_subdevice_type(self, dev, sub):
        return {0: 1, 1: 2}.get(sub, 0)

    def comedi_get_n_channels(self, dev, sub):
        return 8 if sub == 0 else 2

    def comedi_find_range(self, dev, sub, chan, unit, lo, hi):
        # comedilib: the smallest range that contains [lo, hi]
        t = 1 if sub == 0 else 2
        fits = [(b - a, r) for (tt, r), (a, b) in self.ranges.items()
                if tt == t and a <= lo and b >= hi]
        if not fits:
            return -1
        r = min(fits)[1]
        self.calls.append(("find_range", sub, chan, lo, hi, r))
        return r

    def comedi_get_range(self, dev, sub, chan, r):
        return self.ranges[(1 if sub == 0 else 2, r)]

    def comedi_get_maxdata(self, dev, sub, chan):
        return self.maxdata

    def comedi_to_phys(self, data, rng, maxdata):
        lo, hi = rng
        return lo + data * (hi - lo) / maxdata

    def comedi_from_phys(self, v, rng, maxdata):
        lo, hi = rng
        return int(round((v - lo) / (hi - lo) * maxdata))

    def comedi_data_read(self, dev, sub, chan, r, aref):
        self.calls.append(("data_read", sub, chan, r, aref))
        return [1, self.ao.get(chan, self.maxdata // 2 + 7 * len(self.calls) % 13)]

    def comedi_data_write(self, dev, sub, chan, r, aref, data):
        self.calls.append(("data_write", sub, chan, r, aref, data))
        self.ao[chan] = data
        return 1

    def comedi_close(self, dev):
        self.calls.append(("close", dev))
        return 0

    def comedi_errno(self):
        return 5

    def comedi_strerror(self, e):
        return "I/O error"


@pytest.fixture
def comedi(monkeypatch, tmp_path):
    return install(monkeypatch, tmp_path, FakeComedi())


def test_comedi_ranges_batched_io_and_safe_close(comedi, tmp_path):
    ch = channels()
    ch["feedback_tr"]["volt_range"] = [-5.0, 5.0]
    sec = {"board": "comedi", "channels": ch, "comedi": {"aref": "diff"}}
    plant = load_plant("comedi", sec, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    assert ("open", "/dev/comedi0") in comedi.calls
    # the ±5 V input range is picked (range 1), the output gets ±10 V (range 0)
    assert ("find_range", 0, 0, -5.0, 5.0, 1) in comedi.calls
    assert ("find_range", 1, 0, -10.0, 10.0, 0) in comedi.calls
    assert not [c for c in comedi.calls if c[0] == "do_insnlist"]  # nothing written yet
    plant.activate(0.0)
    cycle(plant, n=3, u=0.5)
    lists = [c[1] for c in comedi.calls if c[0] == "do_insnlist"]
    zero = comedi.comedi_from_phys(0.0, (-10.0, 10.0), 65535)
    half = comedi.comedi_from_phys(5.0, (-10.0, 10.0), 65535)
    # safe value first, then per period one system call for the reads, one for the writes
    assert lists[0] == [(comedi.INSN_WRITE, 1, (0, 0, comedi.AREF_DIFF), zero)]
    reads = [lst for lst in lists if lst[0][0] == comedi.INSN_READ]
    assert len(reads) == 3 and reads[0][0][1:3] == (0, (0, 1, comedi.AREF_DIFF))
    assert lists[-1] == [(comedi.INSN_WRITE, 1, (0, 0, comedi.AREF_DIFF), half)]
    assert not [c for c in comedi.calls if c[0] in ("data_read", "data_write")]
    plant.close()
    last = [c[1] for c in comedi.calls if c[0] == "do_insnlist"][-1]
    assert last == [(comedi.INSN_WRITE, 1, (0, 0, comedi.AREF_DIFF), zero)]  # safe on close
    assert comedi.calls[-1] == ("close", "DEV")


@pytest.mark.parametrize("how", ["option", "old bindings"])
def test_comedi_per_channel_io(monkeypatch, tmp_path, how):
    fake = install(monkeypatch, tmp_path, FakeComedi(helpers=how != "old bindings"))
    sec = {"board": "comedi", "channels": channels()}
    if how == "option":
        sec["comedi"] = {"batch": False}
    plant = load_plant("comedi", sec, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    cycle(plant, n=3, u=0.5)
    writes = [c for c in fake.calls if c[0] == "data_write"]
    assert writes[0][5] == fake.comedi_from_phys(0.0, (-10.0, 10.0), 65535)  # safe first
    assert writes[-1][5] == fake.comedi_from_phys(5.0, (-10.0, 10.0), 65535)
    reads = [c for c in fake.calls if c[0] == "data_read"]
    assert len(reads) == 3 and reads[0] == ("data_read", 0, 0, 0, fake.AREF_GROUND)
    plant.close()
    assert [c for c in fake.calls if c[0] == "data_write"][-1][5] == writes[0][5]
    assert not [c for c in fake.calls if c[0] == "do_insnlist"]


def test_comedi_scaling_of_readings(comedi, tmp_path):
    sec = {"board": "comedi", "channels": channels()}
    plant = load_plant("comedi", sec, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    comedi.ao[0] = comedi.comedi_from_phys(2.0, (-10.0, 10.0), 65535)  # wire: ai0 reads 2 V
    out = np.zeros(1)
    plant.read(out)
    assert out[0] == pytest.approx(GYRO * 2.0, abs=GYRO * 20 / 65535)
    plant.close()


def test_comedi_errors(comedi, tmp_path):
    sec = {"board": "comedi", "channels": channels(in_phys="ai12")}
    plant = load_plant("comedi", sec, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)
    with pytest.raises(PlantConfigError, match="ai7") as exc:
        plant.configure(["u_tr"], ["gyro_tr"])
    assert exc.value.path == "hil.channels.feedback_tr.physical"
    ch = channels()
    ch["feedback_tr"]["volt_range"] = [-20.0, 20.0]
    sec = {"board": "comedi", "channels": ch}
    plant = load_plant("comedi", sec, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)
    with pytest.raises(PlantConfigError) as exc:
        plant.configure(["u_tr"], ["gyro_tr"])
    assert exc.value.path == "hil.channels.feedback_tr.volt_range"
    sec = {"board": "comedi", "device": "/dev/comedi3", "channels": channels()}
    plant = load_plant("comedi", sec, path="hil", rate_hz=1000.0, seed=0, out_dir=tmp_path)
    with pytest.raises(PlantConfigError, match="comedi3"):
        plant.configure(["u_tr"], ["gyro_tr"])


# ============================================================================ LJM fake


class FakeLJM(types.ModuleType):
    def __init__(self):
        super().__init__("labjack.ljm")
        self.calls: list[tuple] = []
        self.constants = types.SimpleNamespace(READ=0, WRITE=1)
        self.ain = 1.5

    def openS(self, device_type, connection, identifier):  # noqa: N802 - LJM's name
        self.calls.append(("openS", device_type, connection, identifier))
        return 7

    def nameToAddress(self, name):  # noqa: N802
        import re

        if not re.fullmatch(r"AIN([0-9]|1[0-3])|DAC[01]|TDAC\d+", name):
            raise RuntimeError(f"LJME_INVALID_NAME {name}")
        return (0, 3)

    def eWriteNames(self, handle, n, names, values):  # noqa: N802
        self.calls.append(("eWriteNames", list(names), [float(v) for v in values]))

    def eNames(self, handle, n, names, writes, counts, values):  # noqa: N802
        self.calls.append(("eNames", list(names), list(writes), [float(v) for v in values]))
        return [v if w == 1 else self.ain for v, w in zip(values, writes, strict=True)]

    def close(self, handle):
        self.calls.append(("close", handle))


@pytest.fixture
def ljm(monkeypatch, tmp_path):
    return install(monkeypatch, tmp_path, FakeLJM())


def lj_section(**over):
    return {"board": "labjack", "channels": channels(in_phys="AIN0", out_phys="TDAC0"), **over}


def test_labjack_refuses_a_rate_it_cannot_hold(ljm, tmp_path):
    with pytest.raises(ConfigError, match="500 Hz") as exc:
        load_plant("labjack", lj_section(), path="hil", rate_hz=1000.0, seed=0,
                   out_dir=tmp_path)
    assert exc.value.path == "simulation.rate_hz"
    with pytest.warns(RuntimeWarning, match="round trip"):
        load_plant("labjack", lj_section(labjack={"rate_policy": "warn"}), path="hil",
                   rate_hz=1000.0, seed=0, out_dir=tmp_path)
    assert not ljm.calls  # nothing opened


def test_labjack_configuration_and_one_round_trip_per_period(ljm, tmp_path):
    plant = load_plant("labjack", lj_section(labjack={"resolution_index": 1}), path="hil",
                       rate_hz=500.0, seed=0, out_dir=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    assert ljm.calls[0] == ("openS", "T7", "USB", "ANY")
    cfg = ljm.calls[1]
    assert cfg[0] == "eWriteNames"
    assert dict(zip(cfg[1], cfg[2], strict=True)) == {
        "AIN0_RANGE": 10.0, "AIN0_NEGATIVE_CH": 199.0, "AIN0_RESOLUTION_INDEX": 1.0,
        "AIN0_SETTLING_US": 0.0}
    plant.activate(0.0)
    ljm.calls.clear()
    out = cycle(plant, n=4, u=0.5)
    assert out[0] == pytest.approx(GYRO * 1.5)
    packets = [c for c in ljm.calls if c[0] == "eNames"]
    assert len(packets) == 4  # one command-response per period: the write and the read
    assert packets[0][1] == ["TDAC0", "AIN0"] and packets[0][2] == [1, 0]
    assert packets[-1][3][0] == pytest.approx(5.0)  # 0.5 * 10 V per unit
    plant.close()
    assert ljm.calls[-2] == ("eWriteNames", ["TDAC0"], [0.0])  # safe state on close
    assert ljm.calls[-1] == ("close", 7)


def test_labjack_dac_range_and_channel_names(ljm, tmp_path):
    sec = {"board": "labjack", "channels": channels(in_phys="AIN0", out_phys="DAC0")}
    plant = load_plant("labjack", sec, path="hil", rate_hz=500.0, seed=0, out_dir=tmp_path)
    with pytest.raises(PlantConfigError, match="TDAC") as exc:
        plant.configure(["u_tr"], ["gyro_tr"])
    assert exc.value.path == "hil.channels.motor_tr.volt_range"
    sec = {"board": "labjack", "channels": channels(in_phys="AIN0", out_phys="DAC0",
                                                    out_range=[0.0, 5.0])}
    plant = load_plant("labjack", sec, path="hil", rate_hz=500.0, seed=0, out_dir=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])  # 0-5 V amplifier input with 2.5 V = zero torque
    plant.activate(0.0)
    cycle(plant, n=2, u=0.0)
    plant.close()
    assert ljm.calls[-2] == ("eWriteNames", ["DAC0"], [2.5])
    sec = {"board": "labjack", "channels": channels(in_phys="AIN99", out_phys="TDAC0")}
    plant = load_plant("labjack", sec, path="hil", rate_hz=500.0, seed=0, out_dir=tmp_path)
    with pytest.raises(PlantConfigError, match="AIN99"):
        plant.configure(["u_tr"], ["gyro_tr"])


def test_safety_applies_to_vendor_boards_too(ljm, tmp_path):
    plant = load_plant("labjack", lj_section(safety={"fault_time_s": 0.01}), path="hil",
                       rate_hz=500.0, seed=0, out_dir=tmp_path)
    plant.configure(["u_tr"], ["gyro_tr"])
    plant.activate(0.0)
    with pytest.raises(PlantFault, match="FAULT CHECK"):
        cycle(plant, n=20, u=1.0)
    plant.close()
    assert [c for c in ljm.calls if c[0] == "eWriteNames"][-1][2] == [0.0]


# ============================================================================ missing libraries


@pytest.mark.parametrize(
    ("board", "modules", "hint"),
    [
        ("nidaqmx", ("nidaqmx",), "pip install 'turret-cosim[nidaqmx]'"),
        ("comedi", ("comedi",), "apt-get install python3-comedilib"),
        ("labjack", ("labjack", "labjack.ljm"), "pip install 'turret-cosim[labjack]'"),
    ],
)
def test_missing_vendor_library_gives_an_install_hint(monkeypatch, board, modules, hint):
    for m in modules:
        monkeypatch.setitem(sys.modules, m, None)  # import raises ImportError
    ch = channels(in_phys="AIN0", out_phys="TDAC0") if board == "labjack" else channels()
    with pytest.raises(ConfigError) as exc:
        load_plant(board, {"board": board, "channels": ch}, path="hil", rate_hz=500.0, seed=0,
                   out_dir=None)
    assert hint in str(exc.value)
    assert exc.value.path == "hil.board"


@pytest.mark.parametrize(
    ("board", "options", "path", "text"),
    [
        ("nidaqmx", {"timeout_s": 0}, "hil.nidaqmx.timeout_s", "expected a number > 0, found 0"),
        ("comedi", {"ai_subdevice": 300}, "hil.comedi.ai_subdevice",
         "expected an integer <= 255, found 300"),
        ("labjack", {"resolutin_index": 1}, "hil.labjack.resolutin_index",
         "did you mean 'resolution_index'"),
    ],
)
def test_vendor_options_are_checked_before_the_library_loads(monkeypatch, board, options, path,
                                                             text):
    for m in ("nidaqmx", "comedi", "labjack", "labjack.ljm"):
        monkeypatch.setitem(sys.modules, m, None)  # a missing library would be the next error
    ch = channels(in_phys="AIN0", out_phys="TDAC0") if board == "labjack" else channels()
    with pytest.raises(ConfigError, match=text) as exc:
        load_plant(board, {"board": board, "channels": ch, board: options}, path="hil",
                   rate_hz=500.0, seed=0, out_dir=None)
    assert exc.value.path == path
