"""The child side of an isolated plant: ``python -m cosim.isolation_child CTRL_FD BELL_FD PPID``.

Started by :class:`cosim.isolation.IsolatedPlant`. ``CTRL_FD`` is a socket carrying pickled
control messages (:class:`multiprocessing.connection.Connection` framing), ``BELL_FD`` the
doorbell socket (:class:`cosim.isolation_transport.Doorbell`). The first message is the spec;
the child builds the plant from it (a registered plant kind, or ``module:factory``) with the
factory signature ``factory(section, *, path, rate_hz, seed, out_dir)`` and answers with the
plant's signal names. Until ``configure`` succeeds it serves control messages one by one; from
then on it waits on the shared block (:mod:`cosim.isolation` documents its layout) for either
a step request (write the inputs, advance, read the outputs into the block) or a control
message, spinning briefly before it sleeps.

The child dies with its parent (``PR_SET_PDEATHSIG``), ignores SIGINT (the parent stops the
run and closes the plant), and closes its plant when the parent goes away.
"""

from __future__ import annotations

import ctypes
import importlib
import os
import signal
import sys
from multiprocessing.connection import Connection
from typing import Any

from cosim.isolation_transport import GONE, Doorbell, SharedBlock, pack_error

__all__ = ["main", "H", "HEADER", "MAGIC", "PHASES", "ST_FAILED", "ST_OK"]

#: header slots of the shared block (float64); inputs, outputs and diagnostics follow
H = {name: i for i, name in enumerate(
    ("magic", "req", "ack", "ctrl", "t", "h", "status", "phase", "parent_sleeps",
     "child_sleeps", "step_s"))}
HEADER = 16
MAGIC = 20260612.0
ST_OK, ST_FAILED = 0.0, 1.0
#: phase codes the child writes while it steps (named in a death message)
PHASES = {1.0: "write", 2.0: "advance", 3.0: "read"}

_REQ, _ACK, _CTRL, _T, _H, _STATUS, _PHASE, _STEP_S = (
    H["req"], H["ack"], H["ctrl"], H["t"], H["h"], H["status"], H["phase"], H["step_s"])


def _die_with_parent(ppid: int) -> None:
    """SIGKILL this process when its parent ends (Linux), so a hung FMU never outlives it."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != ppid:  # the parent was gone before the signal was armed
        os._exit(0)


def _build(spec: dict) -> Any:
    kind = spec["kind"]
    kw = dict(path=spec["path"], rate_hz=spec["rate_hz"], seed=spec["seed"],
              out_dir=spec["out_dir"])
    if ":" in kind:
        mod, attr = kind.split(":", 1)
        return getattr(importlib.import_module(mod), attr)(spec["section"], **kw)
    from cosim.plant import load_plant

    return load_plant(kind, spec["section"], **kw)


class _Server:
    def __init__(self, conn: Connection, bell_fd: int, ppid: int):
        self.conn, self.bell_fd, self.ppid = conn, bell_fd, ppid
        self.plant: Any = None
        self.block: SharedBlock | None = None
        self.closed = False

    # -- replies ---------------------------------------------------------------------------

    def _send(self, kind: str, value: Any) -> None:
        self.conn.send((kind, value))

    def _read_outputs(self) -> dict | None:
        """Outputs into the block after a control call; the error is the parent's next read's."""
        if self.block is None:
            return None
        try:
            self.plant.read(self.y)
            if self.nd:
                self.plant.diagnostics(self.d)
        except BaseException as exc:  # noqa: BLE001 - delivered to the parent
            return pack_error(exc)
        return None

    # -- control calls -----------------------------------------------------------------------

    def configure(self, inputs, outputs, key_paths, block_path, n) -> None:
        self.plant.configure(list(inputs), list(outputs), key_paths)
        self.block = SharedBlock.attach(block_path, n)
        b = self.block.array
        if b[H["magic"]] != MAGIC:
            raise RuntimeError(f"{block_path} is not an isolated plant's shared block")
        ni, no = len(inputs), len(outputs)
        self.nd = len(self.plant.diagnostic_names)
        self.u = b[HEADER:HEADER + ni]
        self.y = b[HEADER + ni:HEADER + ni + no]
        self.d = b[HEADER + ni + no:HEADER + ni + no + self.nd]
        self.hdr = self.block.header(HEADER)
        self.req, self.ctrl = self.hdr[_REQ], self.hdr[_CTRL]
        self.bell = Doorbell(self.bell_fd, self.hdr, H["child_sleeps"], H["parent_sleeps"])

    def activate(self, start_time: float) -> dict | None:
        self.plant.activate(start_time)
        return self._read_outputs()

    def set_value(self, name: str, value: Any) -> dict | None:
        self.plant.set_value(name, value)
        return self._read_outputs()

    def info(self) -> dict:
        bell = getattr(self, "bell", None)
        waits = {"spun": bell.spun, "slept": bell.slept} if bell is not None else {}
        return {"summary": self.plant.summary(), "report": self.plant.report(), "waits": waits}

    def _close(self) -> dict:
        self.closed = True
        self.plant.close()
        try:
            return self.info()
        except Exception:  # noqa: BLE001 - the parent keeps what it had
            return {}

    def handle(self, msg: tuple) -> bool:
        """Serve one control message; True after ``close``."""
        op, args = msg
        try:
            if op == "close":
                value = self._close()
            elif op in ("configure", "activate", "set_value", "info"):
                value = getattr(self, op)(*args)
            elif op in ("start_value", "unit", "check_settable", "check_value", "deactivate"):
                value = getattr(self.plant, op)(*args)
            else:
                raise ValueError(f"unknown control message {op!r}")
        except BaseException as exc:  # noqa: BLE001 - delivered to the parent
            self._send("err", pack_error(exc))
            return False
        self._send("ok", value)
        return op == "close"

    # -- the step ------------------------------------------------------------------------------

    def step(self) -> None:
        hdr, plant = self.hdr, self.plant
        self.req = req = hdr[_REQ]
        t, h = hdr[_T], hdr[_H]
        status = ST_OK
        try:
            hdr[_PHASE] = 1.0
            plant.write(self.u)
            hdr[_PHASE] = 2.0
            plant.advance(t, h)
            hdr[_PHASE] = 3.0
            failure = self._read_outputs()
        except BaseException as exc:  # noqa: BLE001 - delivered to the parent
            failure = pack_error(exc)
            status = ST_FAILED
        if failure is not None:  # sent before the acknowledgement that announces it
            self._send("step_err", {"error": failure, "read": status == ST_OK})
            status = ST_FAILED
        hdr[_PHASE] = 0.0
        hdr[_STATUS] = status
        hdr[_ACK] = req
        self.bell.ring()

    # -- the loop --------------------------------------------------------------------------

    def _ready(self) -> bool:
        hdr = self.hdr
        return hdr[_REQ] != self.req or hdr[_CTRL] != self.ctrl

    def _parent_alive(self) -> bool:
        return os.getppid() == self.ppid

    def _take(self) -> bool:
        """Receive one message on the pipe and handle it: True when serving ends (the pipe is
        closed, or the message ends it)."""
        try:
            msg = self.conn.recv()
        except (EOFError, OSError):
            return True
        return bool(self.handle(msg))

    def serve(self, spin_s: float) -> None:
        while True:
            if self.block is None:
                if self._take():
                    return
                continue
            if self.bell.wait(self._ready, spin_s, None, self._parent_alive) == GONE:
                return
            hdr = self.hdr
            if hdr[_REQ] != self.req:
                self.step()
            while hdr[_CTRL] != self.ctrl:
                self.ctrl += 1.0
                if self._take():
                    return

    def run(self) -> int:
        try:
            op, spec = self.conn.recv()
        except (EOFError, OSError):
            return 0
        try:
            self.plant = _build(spec)
            p = self.plant
            ready = {"output_names": list(p.output_names), "input_names": list(p.input_names),
                     "diagnostic_names": list(p.diagnostic_names), "realtime": bool(p.realtime),
                     "pid": os.getpid(), "advance_call": getattr(p, "advance_call", None)}
        except BaseException as exc:  # noqa: BLE001 - delivered to the parent
            self._send("err", pack_error(exc))
            return 2
        self._send("ok", ready)
        try:
            self.serve(float(spec.get("spin_s", 1e-3)))
        finally:
            if not self.closed:
                self.plant.close()  # the parent went away: remove what the plant made
            if self.block is not None:
                self.hdr = self.y = self.u = self.d = None
                self.block.close()
        return 0


def main(argv: list[str]) -> int:
    ctrl_fd, bell_fd, ppid = (int(a) for a in argv[1:4])
    _die_with_parent(ppid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn = Connection(ctrl_fd)
    try:
        return _Server(conn, bell_fd, ppid).run()
    finally:
        conn.close()


if __name__ == "__main__":
    sys.exit(main(sys.argv))
