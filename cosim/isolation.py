"""Crash isolation: a plant in a child process behind shared memory (``[plant] isolate = true``).

:class:`IsolatedPlant` is a :class:`cosim.plant.Plant` whose real plant (any registered kind,
usually an :class:`cosim.fmu_plant.FmuPlant`) lives in a child process,
``python -m cosim.isolation_child``, built there from the same factory arguments. An FMU that
segfaults, aborts, exits, hangs or is killed takes only the child with it; the parent turns
that into a :class:`cosim.errors.PlantError` naming what happened, in which call and at which
time, so the master keeps the data up to the failing step and the run exits 3.

Transport (:mod:`cosim.isolation_transport`):

* per period, one round trip through a shared block of float64 values: header (counters,
  ``t``, ``h``, status, phase, sleeping flags), then the inputs, outputs and diagnostics.
  :meth:`IsolatedPlant.write` copies the inputs into the block, :meth:`IsolatedPlant.advance`
  publishes ``t``, ``h`` and the request counter and waits for the acknowledgement; the child
  writes the inputs, advances and reads the outputs straight into the block, so
  :meth:`IsolatedPlant.read` is a copy. Both sides spin for ``spin_s`` (1 ms) before they
  sleep on the doorbell socket;
* control calls (configure, activate, set_value, deactivate, close, the start-value, unit and
  settable queries, summary) are pickled messages on a socket, announced through the block's
  control counter once the block exists;
* a read that fails after a step (a non-finite output) is raised by the next
  :meth:`IsolatedPlant.read`, as in-process; outputs are re-read after ``activate`` and after
  ``set_value`` so the FMI call sequence is the in-process one.

Failures: the child's death is seen at once (its socket ends); its return code names the
signal. A step that takes longer than ``step_timeout_s`` (10 s) and a start-up or lifecycle
call longer than ``startup_timeout_s`` (60 s) kill the child's process group. The child's
temporary directory (``TMPDIR``, where the FMU layer extracts the FMU) is the parent's, removed
at :meth:`IsolatedPlant.close` whatever became of the child; the shared block is unlinked as
soon as the child has mapped it; the child is always reaped.

Diagnostics (boards) are those the plant gave after its last read, one call later than
in-process. The compiled fast path of :mod:`cosim.fastpath` is not used across the boundary.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import ConfigError, PlantConfigError, PlantError
from cosim.isolation_child import HEADER, MAGIC, PHASES, ST_OK, H
from cosim.isolation_transport import (
    READY,
    TIMEOUT,
    ChildProcess,
    Doorbell,
    SharedBlock,
    describe_signal,
    exit_signal,
    exit_text,
    unpack_error,
)
from cosim.plant import PlantBase
from cosim.units import Unit

__all__ = ["ISOLATION_KEYS", "IsolatedPlant", "isolated_factory",
           "split_section"]

#: the ``[plant]`` keys of isolation (the plant in the child never sees them)
ISOLATION_KEYS = ("isolate", "step_timeout_s")
_FMU_PHASES = {"write": "set inputs", "advance": "doStep", "read": "get outputs"}
_REQ, _ACK, _CTRL, _T, _H, _STATUS, _PHASE = (H[k] for k in (
    "req", "ack", "ctrl", "t", "h", "status", "phase"))


def split_section(section: Mapping | None, path: str = "plant") -> tuple[bool, float, dict]:
    """``isolate``, ``step_timeout_s`` (checked, with key paths) and the rest of ``section``."""
    from cosim.validation import get_bool, get_number

    s = dict(section or {})
    isolate = get_bool(s, "isolate", path, False)
    timeout = get_number(s, "step_timeout_s", path, 10.0, minimum=0.0, exclusive_min=True)
    return isolate, float(timeout), {k: v for k, v in s.items() if k not in ISOLATION_KEYS}


class IsolatedPlant(PlantBase):
    """A plant of registered ``kind`` (or ``"module:factory"``) served by a child process.

    Parameters
    ----------
    kind : str
        Plant kind (entry point name) or ``"module:attribute"`` of a factory.
    section, path, rate_hz, seed, out_dir
        The factory's arguments (``section`` without the isolation keys).
    step_timeout_s : float
        Longest wall time of one step (or one event's ``set_value``).
    startup_timeout_s : float
        Longest start-up, configure, activate and close.
    label : str, optional
        What the messages call the plant (``"FMU"`` for the ``fmu`` kind).
    config_key : str, optional
        Key path of a crash while configuring (default ``path``).
    spin_s : float
        How long each side spins before it sleeps.
    """

    def __init__(self, kind: str, section: Mapping | None, *, path: str = "plant",
                 rate_hz: float = 1000.0, seed: int = 0, out_dir: Path | None = None,
                 step_timeout_s: float = 10.0, startup_timeout_s: float = 60.0,
                 label: str | None = None, config_key: str | None = None,
                 spin_s: float = 1e-3):
        self.kind, self.path = kind, path
        self.label = label or ("FMU" if kind == "fmu" else f"{kind} plant")
        self.config_key = config_key or path
        self.step_timeout_s = float(step_timeout_s)
        self.lifecycle_timeout_s = max(float(startup_timeout_s), self.step_timeout_s)
        self.spin_s = float(spin_s)
        self.child: ChildProcess | None = None
        self.block: SharedBlock | None = None
        self.child_exit: str | None = None  # how the child ended, once it has
        self._hdr: Any = None
        self._pending: BaseException | None = None
        self._info: dict = {"summary": {}, "report": ""}
        self._closed = self._started = False
        self._req = self._t = 0.0
        spec = {"kind": kind, "section": dict(section or {}), "path": path,
                "rate_hz": float(rate_hz), "seed": int(seed), "spin_s": self.spin_s,
                "out_dir": None if out_dir is None else str(out_dir)}
        try:
            ready = self._start(spec)
        except BaseException:
            self.close()
            raise
        self.output_names = tuple(ready["output_names"])
        self.input_names = tuple(ready["input_names"])
        self.diagnostic_names = tuple(ready["diagnostic_names"])
        self.realtime = bool(ready["realtime"])
        self.pid = int(ready["pid"])
        #: what the plant's advance calls (an FMU's doStep, or its model-exchange integration)
        self._phases = dict(_FMU_PHASES, advance=ready.get("advance_call") or "doStep")
        self._started = True

    # -- the child process ---------------------------------------------------------------------

    def _start(self, spec: dict) -> dict:
        self.child = ChildProcess("cosim.isolation_child")
        self.proc, self._conn = self.child.proc, self.child.conn
        self._conn.send(("start", spec))
        return self._reply("start-up", self.lifecycle_timeout_s)

    def _alive(self) -> bool:
        return self.child is not None and self.child.alive()

    def _fail(self, text: str, what: str, t: float | None, signame: str | None = None) -> None:
        """Raise the error of a child that ended (``text``: "died with SIGSEGV (...) during
        doStep") while it was doing ``what``."""
        self.child_exit = text + ("" if t is None else f" at t = {t:.6g} s")
        tail = self.child.stderr_tail()
        tail = f"; its last output: {tail}" if tail else ""
        if what == "configure" and self.label == "FMU" and signame:
            raise PlantConfigError(self.config_key, f"the FMU's binary crashed on load "
                                   f"({signame}); it was loaded and instantiated in an isolated "
                                   f"process, which {text}{tail}")
        msg = f"the isolated {self.label} process {text}{tail}"
        if what in ("start-up", "configure"):
            raise PlantConfigError(self.config_key, msg)
        raise PlantError(msg, t)

    def _died(self, what: str, t: float | None = None) -> None:
        rc = self.child.reap(5.0)
        sig = exit_signal(rc)
        signame = None if sig is None or sig == signal.SIGKILL else describe_signal(sig)
        self._fail(f"{exit_text(rc)} during {what}", what, t, signame)

    def _hung(self, what: str, timeout_s: float, key: str | None, t: float | None) -> None:
        self.child.reap(0.0)
        limit = f"{timeout_s:g} s" + (f" ({key})" if key else "")
        self._fail(f"hung: {what} did not finish within {limit}, so it was killed", what, t)

    def _check_usable(self) -> None:
        if self._closed or self.child_exit is not None:
            raise PlantError(f"the isolated {self.label} process is gone "
                             f"({self.child_exit or 'closed'})")

    def _reply(self, what: str, timeout_s: float, t: float | None = None,
               key: str | None = None) -> Any:
        conn = self._conn
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                self._hung(what, timeout_s, key, t)
            try:
                if conn.poll(min(left, 0.25)) or not self._alive() and conn.poll(0):
                    kind, value = conn.recv()
                    if kind == "ok":
                        return value
                    if kind == "err":
                        raise unpack_error(value)
                    continue  # a step's late report, after an interrupted wait
            except (EOFError, OSError):
                self._died(what, t)
            if not self._alive():
                self._died(what, t)

    def _control(self, op: str, *args: Any, timeout_s: float | None = None,
                 what: str | None = None, t: float | None = None) -> Any:
        self._check_usable()
        try:
            self._conn.send((op, args))
        except OSError:
            self._died(what or op, t)
        if self._hdr is not None:  # the child waits on the block: announce the message
            self._hdr[_CTRL] += 1.0
            self._bell.ring()
        if timeout_s is None:
            return self._reply(what or op, self.step_timeout_s, t, f"{self.path}.step_timeout_s")
        return self._reply(what or op, timeout_s, t)

    # -- Plant ---------------------------------------------------------------------------------

    def start_value(self, name: str) -> float | None:
        return self._control("start_value", name)

    def check_settable(self, name: str) -> str | None:
        return self._control("check_settable", name)

    def check_value(self, name: str, value: Any) -> str | None:
        return self._control("check_value", name, value)

    def unit(self, name: str) -> Unit | None:
        """The unit the plant in the child declares for ``name`` (the mapping converts it)."""
        return self._control("unit", name)

    def configure(self, inputs: Sequence[str], outputs: Sequence[str],
                  key_paths: Mapping[str, str] | None = None) -> None:
        """Configure the plant in the child and map the shared block of this configuration."""
        if self.block is not None:
            raise PlantError("configure() called twice on an isolated plant")
        ni, no, nd = len(inputs), len(outputs), len(self.diagnostic_names)
        block = SharedBlock.create(HEADER + ni + no + nd)
        try:
            block.array[0] = MAGIC
            self._control("configure", list(inputs), list(outputs), dict(key_paths or {}),
                          str(block.path), block.n, timeout_s=self.lifecycle_timeout_s)
        except BaseException:
            block.close()
            raise
        finally:
            block.unlink()  # mapped by the child (or never to be): nothing left in /dev/shm
        self.block = block
        b = block.array
        self._u, self._y = b[HEADER:HEADER + ni], b[HEADER + ni:HEADER + ni + no]
        self._d = b[HEADER + ni + no:HEADER + ni + no + nd]
        self._hdr = block.header(HEADER)
        self._bell = Doorbell(self.child.bell_fd, self._hdr, H["parent_sleeps"], H["child_sleeps"])
        self._info = self._control("info")

    def activate(self, start_time: float) -> None:
        self._t = float(start_time)
        self._pending = self._unpack(self._control(
            "activate", float(start_time), timeout_s=self.lifecycle_timeout_s,
            what="activate (initialization)", t=float(start_time)))

    @staticmethod
    def _unpack(info: dict | None) -> BaseException | None:
        return None if info is None else unpack_error(info)

    def read(self, out: np.ndarray) -> None:
        if self._pending is not None:
            exc, self._pending = self._pending, None
            raise exc
        out[:] = self._y

    def write(self, values: np.ndarray) -> None:
        self._u[:] = values

    def _acked(self) -> bool:
        return self._hdr[_ACK] == self._req

    def advance(self, t: float, h: float) -> None:
        """One step in the child: inputs, advance, outputs (one round trip)."""
        hdr = self._hdr
        hdr[_T] = t
        hdr[_H] = h
        self._req += 1.0
        hdr[_REQ] = self._req
        self._bell.ring()
        self._t = t + h
        if hdr[_ACK] != self._req:
            r = self._bell.wait(self._acked, self.spin_s, self.step_timeout_s, self._alive)
            if r != READY:
                self._lost(r, t, h)
        if hdr[_STATUS] != ST_OK:
            kind, value = self._conn.recv()  # sent before the acknowledgement
            exc = unpack_error(value["error"])
            if not value["read"]:
                raise exc
            self._pending = exc  # as in-process: the next read raises

    def _lost(self, why: str, t: float, h: float) -> None:
        phase = PHASES.get(self._hdr[_PHASE], "advance")
        what = self._phases[phase] if self.label == "FMU" else f"{phase}()"
        at = t + h if phase == "read" else t
        if why == TIMEOUT:
            self._hung(what, self.step_timeout_s, f"{self.path}.step_timeout_s", at)
        self._died(what, at)

    def set_value(self, name: str, value: Any) -> None:
        self._pending = self._unpack(self._control("set_value", name, value,
                                                   what=f"set_value({name!r})", t=self._t))

    def diagnostics(self, out: np.ndarray) -> None:
        out[:] = self._d

    def deactivate(self) -> None:
        """Safe outputs in the child; a child that is gone has nothing left to deactivate."""
        if self._closed or self.child_exit is not None or self.block is None:
            return
        try:
            self._control("deactivate", timeout_s=self.lifecycle_timeout_s)
        except PlantError:
            pass  # recorded in child_exit; deactivate must not raise

    def close(self) -> None:
        """Close the plant in the child, reap it, remove its files. Safe to call again."""
        if self._closed:
            return
        try:
            if self._started and self.child_exit is None and self._alive():
                try:
                    self._info = self._control("close", timeout_s=self.lifecycle_timeout_s) \
                        or self._info
                except (PlantError, ConfigError):
                    pass
        finally:
            self._closed = True
            if self.child is not None:
                rc = self.child.reap(10.0)
                if self.child_exit is None and rc:
                    self.child_exit = f"{exit_text(rc)} during close"
            if self.block is not None:
                self._hdr = self._u = self._y = self._d = None
                self.block.close()
            if self.child is not None:
                self.child.close()  # its files and its temporary directory

    def summary(self) -> dict[str, Any]:
        out = dict(self._info.get("summary") or {})
        out["isolation"] = {"step_timeout_s": self.step_timeout_s,
                            "child": self.child_exit or "ended normally"}
        bell = getattr(self, "_bell", None)
        if bell is not None:  # how the waits for the other side ended: spinning or asleep
            out["isolation"]["waits"] = {"parent": {"spun": bell.spun, "slept": bell.slept},
                                         "child": self._info.get("waits", {})}
        return out

    def report(self) -> str:
        rep = self._info.get("report") or f"plant: {self.kind}"
        return f"{rep} [isolated process]"


def isolated_factory(section: dict, *, path: str = "plant", rate_hz: float = 1000.0,
                     seed: int = 0, out_dir: Path | None = None) -> Any:
    """The ``fmu`` plant kind with ``isolate = true``: an :class:`IsolatedPlant` serving the
    plant (one FMU or a system) built in the child; ``isolate = false``: that plant itself."""
    isolate, timeout, rest = split_section(section, path)
    if not isolate:
        from cosim.plant import load_plant

        return load_plant("fmu", rest, path=path, rate_hz=rate_hz, seed=seed, out_dir=out_dir)
    return IsolatedPlant("fmu", rest, path=path, rate_hz=rate_hz, seed=seed, out_dir=out_dir,
                         step_timeout_s=timeout, label="FMU", config_key=f"{path}.fmu")
