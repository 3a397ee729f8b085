"""Comedi backend: Linux Comedi drivers (the family that covers PC/104 boards like the thesis').

Uses Debian's ``python3-comedilib`` bindings (``from comedi import comedi as c``): the
channels' ranges are chosen with ``comedi_find_range`` for each channel's volt range,
conversion goes through ``comedi_to_phys`` / ``comedi_from_phys`` with the channel's range and
``maxdata``, and I/O is synchronous ``comedi_data_read`` / ``comedi_data_write`` per channel
(each a single short system call; for the few channels of a turret bench this costs a few
microseconds per period). The loop is paced by the host clock.

Options (``[hil.comedi]``): ``aref`` (ground/common/diff/other, default ground),
``ai_subdevice`` / ``ao_subdevice`` (default: the first of their type).
"""

from __future__ import annotations

import numpy as np

from cosim.errors import PlantConfigError, PlantError
from hil.boards.base import Board, missing_driver

__all__ = ["ComediBoard", "import_comedi", "INSTALL_HINT", "AREFS"]

INSTALL_HINT = ("the comedi board needs the Comedi library bindings: "
                "apt-get install python3-comedilib (and the kernel driver for the board)")
AREFS = {"ground": "AREF_GROUND", "common": "AREF_COMMON", "diff": "AREF_DIFF",
         "other": "AREF_OTHER"}


def import_comedi(path: str = "hil"):
    """The comedilib module, or ConfigError with the install hint."""
    try:
        from comedi import comedi as c  # Debian's python3-comedilib
    except ImportError:
        try:
            import comedi as c
            c.comedi_open  # noqa: B018 - the SWIG module itself
        except (ImportError, AttributeError) as exc:
            raise missing_driver(INSTALL_HINT, exc, path) from None
    return c


def _channel_index(name: str) -> int | None:
    s = name.lower()
    for prefix in ("ai", "ao", "ch"):
        if s.startswith(prefix):
            s = s[len(prefix):]
            break
    return int(s) if s.isdigit() else None


class ComediBoard(Board):
    """A Comedi device (``/dev/comediN``)."""

    kind = "comedi"
    option_keys = ("aref", "ai_subdevice", "ao_subdevice", "batch")

    def __init__(self, device: str, options: dict, *, path: str = "hil",
                 rate_hz: float = 1000.0):
        super().__init__(device, options, path=path)
        opt = self.read_options()
        self.aref_name = opt.string("aref", "ground", choices=tuple(AREFS))
        # -1: the first subdevice of its kind
        self.ai_subdevice = opt.integer("ai_subdevice", -1, minimum=-1, maximum=255)
        self.ao_subdevice = opt.integer("ao_subdevice", -1, minimum=-1, maximum=255)
        self.batch = opt.boolean("batch", True)
        self.c = import_comedi(path)
        self._read_list = self._write_list = None
        self._ai: list[tuple[int, int, object, int]] = []  # (chan, range index, range, maxdata)
        self._ao: list[tuple[int, int, object, int]] = []

    def _error(self, what: str) -> PlantError:
        c = self.c
        try:
            msg = c.comedi_strerror(c.comedi_errno())
        except Exception:  # noqa: BLE001
            msg = "unknown error"
        return PlantError(f"comedi {self.device}: {what} failed: {msg}")

    def open(self) -> None:
        self.handle = self.c.comedi_open(self.device)
        if not self.handle:
            self.handle = None
            raise PlantConfigError(f"{self.path}.device",
                                   f"cannot open Comedi device {self.device!r} (is the driver "
                                   f"loaded and the device readable?)")

    def _subdevice(self, given: int, kind: str) -> int:
        c = self.c
        stype = getattr(c, f"COMEDI_SUBD_{kind.upper()}")
        if given >= 0:
            if c.comedi_get_subdevice_type(self.handle, given) != stype:
                raise PlantConfigError(f"{self.path}.comedi.{kind}_subdevice",
                                       f"subdevice {given} of {self.device} is not an "
                                       f"analog {'input' if kind == 'ai' else 'output'}")
            return given
        sub = c.comedi_find_subdevice_by_type(self.handle, stype, 0)
        if sub < 0:
            raise PlantConfigError(f"{self.path}.board", f"{self.device} has no analog "
                                   f"{'input' if kind == 'ai' else 'output'} subdevice")
        return sub

    def _setup(self, channels, kind: str, sub: int):
        c = self.c
        n = c.comedi_get_n_channels(self.handle, sub)
        avail = [f"{kind}{i}" for i in range(n)]
        out = []
        for ch in channels:
            idx = _channel_index(ch.physical)
            if idx is None or not 0 <= idx < n:
                raise self.unknown_channel(ch, avail)
            lo, hi = ch.volt_range
            r = c.comedi_find_range(self.handle, sub, idx, c.UNIT_volt, lo, hi)
            if r < 0:
                raise PlantConfigError(f"{ch.path}.volt_range",
                                       f"{self.device} {kind}{idx} has no range covering "
                                       f"[{lo:g}, {hi:g}] V")
            out.append((idx, r, c.comedi_get_range(self.handle, sub, idx, r),
                        c.comedi_get_maxdata(self.handle, sub, idx)))
        return out

    def configure(self, inputs, outputs, rate_hz, safe_volts) -> None:
        super().configure(inputs, outputs, rate_hz, safe_volts)
        self.aref = getattr(self.c, AREFS[self.aref_name])
        self.ai_sub = self._subdevice(self.ai_subdevice, "ai") if self.inputs else -1
        self.ao_sub = self._subdevice(self.ao_subdevice, "ao") if self.outputs else -1
        self._ai = self._setup(self.inputs, "ai", self.ai_sub)
        self._ao = self._setup(self.outputs, "ao", self.ao_sub)
        c = self.c
        if self.batch and all(hasattr(c, n) for n in ("insn_array", "lsampl_array",
                                                      "comedi_insnlist_struct", "cr_pack",
                                                      "comedi_do_insnlist")):
            if self._ai:
                self._read_list = self._insnlist(self._ai, self.ai_sub, c.INSN_READ)
            if self._ao:
                self._write_list = self._insnlist(self._ao, self.ao_sub, c.INSN_WRITE)

    def _insnlist(self, entries, sub: int, kind: int):
        """One instruction per channel, each with a one-sample data array (SWIG helpers)."""
        c = self.c
        il = c.comedi_insnlist_struct()
        il.n_insns = len(entries)
        arr = c.insn_array(len(entries))
        arr.thisown = False
        data = []
        for i, (chan, r, _rng, _maxdata) in enumerate(entries):
            insn = arr[i]
            insn.insn = kind
            insn.n = 1
            d = c.lsampl_array(1)
            d.thisown = False
            d[0] = 0
            insn.data = d.cast()
            insn.subdev = sub
            insn.chanspec = c.cr_pack(chan, r, self.aref)
            arr[i] = insn
            data.append(d)
        il.insns = arr.cast()
        return il, arr, data

    def _do(self, lst, what: str) -> None:
        il = lst[0]
        ret = self.c.comedi_do_insnlist(self.handle, il)
        if ret != il.n_insns:
            raise self._error(what)

    def read(self, volts: np.ndarray) -> None:
        c = self.c
        if self._read_list is not None:
            self._do(self._read_list, "reading the inputs (comedi_do_insnlist)")
            for i, (d, (_chan, _r, rng, maxdata)) in enumerate(zip(self._read_list[2], self._ai,
                                                                   strict=True)):
                volts[i] = c.comedi_to_phys(d[0], rng, maxdata)
            return
        dev, sub, aref = self.handle, self.ai_sub, self.aref
        for i, (chan, r, rng, maxdata) in enumerate(self._ai):
            res = c.comedi_data_read(dev, sub, chan, r, aref)
            ret, data = res if isinstance(res, list | tuple) else (0, res)
            if ret < 0:
                raise self._error(f"reading ai{chan}")
            volts[i] = c.comedi_to_phys(data, rng, maxdata)

    def write(self, volts: np.ndarray) -> None:
        c = self.c
        if self._write_list is not None:
            for v, d, (_chan, _r, rng, maxdata) in zip(volts, self._write_list[2], self._ao,
                                                       strict=True):
                d[0] = c.comedi_from_phys(float(v), rng, maxdata)
            self._do(self._write_list, "writing the outputs (comedi_do_insnlist)")
            return
        dev, sub, aref = self.handle, self.ao_sub, self.aref
        for v, (chan, r, rng, maxdata) in zip(volts, self._ao, strict=True):
            data = c.comedi_from_phys(float(v), rng, maxdata)
            ret = c.comedi_data_write(dev, sub, chan, r, aref, data)
            if isinstance(ret, list | tuple):
                ret = ret[0]
            if ret < 0:
                raise self._error(f"writing ao{chan}")

    def write_safe(self) -> None:
        if self.handle is None or not self._ao:
            return
        try:
            self.write(self.safe_volts)
        except Exception:  # noqa: BLE001 - best effort
            pass

    def release(self, handle) -> None:
        self.c.comedi_close(handle)
