"""Primitives of the child-process transport: a shared float64 block, doorbells, errors.

Used by :mod:`cosim.isolation` (an isolated plant) and by the virtual board
(:mod:`hil.boards.virtual`), so both move per-period data the same way:

* :class:`ChildProcess` -- the child, its sockets and its temporary directory;

* :class:`SharedBlock` -- ``n`` float64 values in a file-backed shared mapping, on tmpfs
  (``/dev/shm``) where it exists. The creating process unlinks the file as soon as the peer
  has mapped it, so a process that is killed later leaves no segment behind; no
  ``multiprocessing`` resource tracker is involved.
* :class:`Doorbell` -- a side that waits for a sequence counter spins briefly (yielding the
  CPU now and then, for a peer that shares it), then sleeps in ``select`` on one end of a
  socket pair after raising its *sleeping* flag in the block; the other side, after
  publishing, writes a byte only when that flag is up. How long it spins adapts: a spin that
  did not pay halves the next one, and a full-length probe now and then finds out when
  spinning pays again (on a loaded machine it rarely does, and the probes back off). A peer
  that dies closes its end, which wakes the sleeper at once (end of file).
* :func:`pack_error` / :func:`unpack_error` -- an exception raised in the child, rebuilt in
  the parent with its class, message and attributes (key path, time).

Counters and data are aligned 8-byte values: a reader sees each one whole, and on x86-64 the
stores of one side are seen by the other in program order (data first, then the counter).
Between raising a flag and reading the peer's counter (and between publishing a counter and
reading the peer's flag) :func:`fence` puts a full memory barrier, so a wake-up is not lost;
the sleeper also wakes every :data:`SLICE_S` seconds as a second line of defence.
"""

from __future__ import annotations

import builtins
import importlib
import mmap
import os
import secrets
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["GONE", "READY", "SLICE_S", "TIMEOUT", "ChildProcess", "Doorbell", "SharedBlock",
           "describe_signal", "exit_signal", "exit_text", "fence", "pack_error", "shm_dir",
           "unpack_error"]

#: name prefix of every shared block file (``/dev/shm/cosim-shm-<pid>-<hex>``)
PREFIX = "cosim-shm-"
#: longest single sleep of a waiting side (bounds a wake-up lost anyway)
SLICE_S = 0.02
READY, TIMEOUT, GONE = "ready", "timeout", "gone"
#: shortest spin before sleeping, and waits between two full-length probe spins
MIN_SPIN_S, PROBE_EVERY = 1e-5, 64

_barrier = threading.Lock()


def fence() -> None:
    """A full memory barrier: an uncontended lock is a locked instruction on x86-64."""
    _barrier.acquire()
    _barrier.release()


def shm_dir() -> Path:
    """Where shared blocks live: ``/dev/shm`` (tmpfs) when writable, else the temp dir."""
    d = Path("/dev/shm")
    return d if d.is_dir() and os.access(d, os.W_OK) else Path(tempfile.gettempdir())


class SharedBlock:
    """``n`` float64 values shared between processes through a mapped file.

    Make one with :meth:`create` (the owner, which unlinks the file) or :meth:`attach` (the
    peer, by path). :attr:`array` is the float64 view; :meth:`header` gives a faster
    ``memoryview`` of the first values for per-period counters.
    """

    def __init__(self, path: Path, n: int, mm: mmap.mmap, owner: bool):
        self.path, self.n, self.owner = Path(path), int(n), owner
        self._mm: mmap.mmap | None = mm
        self._views: list[memoryview] = []
        self.array: np.ndarray | None = np.frombuffer(mm, dtype=np.float64, count=self.n)

    @classmethod
    def create(cls, n: int, prefix: str = PREFIX) -> SharedBlock:
        """A new zeroed block of ``n`` values (at least one) in :func:`shm_dir`."""
        n = max(1, int(n))
        d = shm_dir()
        while True:
            path = d / f"{prefix}{os.getpid()}-{secrets.token_hex(6)}"
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o600)
                break
            except FileExistsError:
                continue
        try:
            os.ftruncate(fd, 8 * n)
            mm = mmap.mmap(fd, 8 * n)
        except BaseException:
            path.unlink(missing_ok=True)
            raise
        finally:
            os.close(fd)
        return cls(path, n, mm, owner=True)

    @classmethod
    def attach(cls, path: str | os.PathLike, n: int) -> SharedBlock:
        """Map the block another process created (``n`` values)."""
        fd = os.open(path, os.O_RDWR)
        try:
            mm = mmap.mmap(fd, 8 * max(1, int(n)))
        finally:
            os.close(fd)
        return cls(Path(path), n, mm, owner=False)

    def header(self, n: int) -> memoryview:
        """The first ``n`` values as a ``memoryview`` of doubles (cheaper to index)."""
        raw = memoryview(self._mm)[:8 * n]
        view = raw.cast("d")
        self._views += [view, raw]
        return view

    def unlink(self) -> None:
        """Remove the file (the mapping stays valid). Owner only; safe to call again."""
        if self.owner:
            self.path.unlink(missing_ok=True)

    def close(self) -> None:
        """Unmap. Views handed out must not be used afterwards. Safe to call again."""
        self.array = None
        for v in self._views:
            v.release()
        self._views = []
        mm, self._mm = self._mm, None
        if mm is not None:
            try:
                mm.close()
            except BufferError:  # a numpy view is still alive: unmapped when it goes
                pass


class Doorbell:
    """Wait for a peer's counter with spin-then-sleep; wake a sleeping peer (module docstring).

    Parameters
    ----------
    fd : int
        This side's end of a socket pair (made non-blocking here).
    flags : memoryview
        Shared doubles holding the sleeping flags.
    mine, peer : int
        Indices of this side's flag and of the peer's in ``flags``.
    """

    def __init__(self, fd: int, flags: memoryview, mine: int, peer: int):
        os.set_blocking(fd, False)
        self.fd, self.flags, self.mine, self.peer = fd, flags, mine, peer
        self._budget, self._every, self._waits = MIN_SPIN_S, PROBE_EVERY, 0
        #: waits satisfied at once or while spinning, and waits that slept
        self.spun = self.slept = 0

    def ring(self) -> None:
        """Call after publishing: wake the peer if it sleeps."""
        fence()
        if self.flags[self.peer]:
            try:
                os.write(self.fd, b"\1")
            except (BlockingIOError, BrokenPipeError, ConnectionError):
                pass  # a full buffer wakes it anyway; a gone peer is found by its waiter

    def wait(self, ready: Callable[[], bool], spin_s: float, timeout_s: float | None,
             alive: Callable[[], bool] | None = None) -> str:
        """Until ``ready()``: :data:`READY`, :data:`TIMEOUT`, or :data:`GONE` (the peer closed
        its end, or ``alive()`` turned false)."""
        if ready():
            self.spun += 1
            return READY
        perf = time.perf_counter
        start = perf()
        self._waits -= 1
        probe = self._waits <= 0
        end_spin = start + (spin_s if probe else self._budget)
        deadline = None if timeout_s is None else start + timeout_s
        n = 0
        while not ready():
            n += 1
            if not n & 7:
                if perf() > end_spin:
                    break
                os.sched_yield()  # lets a peer that shares this CPU run
        else:
            self.spun += 1
            if probe:  # spinning pays again: spin fully, probe rarely
                self._budget, self._every = spin_s, PROBE_EVERY
            self._waits = self._every if probe else self._waits
            return READY
        # spinning did not pay: spin less; a probe with the whole spin_s finds out when it
        # pays again (probes back off while they keep failing, e.g. on a loaded machine)
        self._budget = max(0.5 * self._budget, MIN_SPIN_S)
        if probe:
            self._every = min(2 * self._every, 64 * PROBE_EVERY)
            self._waits = self._every
        self.slept += 1
        flags, mine = self.flags, self.mine
        while True:
            flags[mine] = 1.0
            fence()
            if ready():
                flags[mine] = 0.0
                return READY
            left = SLICE_S if deadline is None else min(SLICE_S, deadline - perf())
            if left <= 0:
                flags[mine] = 0.0
                return TIMEOUT
            r, _, _ = select.select([self.fd], [], [], left)
            flags[mine] = 0.0
            if r:
                try:
                    if not os.read(self.fd, 4096):
                        return GONE
                except BlockingIOError:
                    pass
                except (ConnectionError, OSError):
                    return GONE
            elif alive is not None and not alive():
                return GONE


class ChildProcess:
    """``python -m <module> CTRL_FD BELL_FD PPID`` in a session and a temporary directory of its
    own.

    ``CTRL_FD`` and ``BELL_FD`` are the child's ends of two socket pairs; :attr:`conn`
    (pickled messages) and :attr:`bell_fd` (a :class:`Doorbell`) are this side's. The child's
    ``TMPDIR`` is :attr:`tmp`, which this process owns: :meth:`close` removes it whatever
    became of the child, so a killed child leaves no extracted FMU. Its stderr goes to a file
    there (:meth:`stderr_tail` quotes the last line in a death message). Its own session keeps
    the terminal's Ctrl-C away from it: the parent stops the run and closes it.
    """

    def __init__(self, module: str, prefix: str = "cosim-isolated-"):
        self.tmp = Path(tempfile.mkdtemp(prefix=prefix))
        ctrl, ctrl_child = socket.socketpair()
        bell, bell_child = socket.socketpair()
        try:
            env = {**os.environ, "TMPDIR": str(self.tmp)}
            root = str(Path(__file__).resolve().parents[1])
            env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
            fds = (ctrl_child.fileno(), bell_child.fileno())
            self._stderr = open(self.tmp / "stderr.txt", "w+b")  # noqa: SIM115
            self.proc = subprocess.Popen(
                [sys.executable, "-m", module, *map(str, fds), str(os.getpid())],
                pass_fds=fds, stdin=subprocess.DEVNULL, stderr=self._stderr, env=env,
                start_new_session=True)
        except BaseException:
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise
        finally:
            ctrl_child.close()
            bell_child.close()
            self.conn = Connection(ctrl.detach())
            self.bell_fd: int | None = bell.detach()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def reap(self, grace_s: float) -> int:
        """Wait up to ``grace_s`` for the child to end, then kill its process group; reap it."""
        try:
            return self.proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            self.proc.kill()
        return self.proc.wait()

    def stderr_tail(self) -> str:
        """The last line the child wrote to stderr (at most 300 characters)."""
        try:
            self._stderr.seek(0, os.SEEK_END)
            self._stderr.seek(max(0, self._stderr.tell() - 4000))
            text = self._stderr.read().decode("utf-8", "replace")
        except (OSError, ValueError):
            return ""
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        return lines[-1][:300] if lines else ""

    def close(self) -> None:
        """Reap the child (killing it if need be), close the sockets, remove :attr:`tmp`."""
        self.reap(0.0 if not self.alive() else 10.0)
        self.conn.close()
        self._stderr.close()
        if self.bell_fd is not None:
            os.close(self.bell_fd)
            self.bell_fd = None
        shutil.rmtree(self.tmp, ignore_errors=True)


# -- how a process ended ---------------------------------------------------------------------


def exit_signal(rc: int | None) -> signal.Signals | None:
    """The signal that ended a process with return code ``rc``, or None."""
    try:
        return signal.Signals(-rc) if rc is not None and rc < 0 else None
    except ValueError:
        return None


def describe_signal(sig: signal.Signals) -> str:
    """``SIGSEGV, segmentation fault``."""
    desc = (signal.strsignal(sig) or "").lower()
    return f"{sig.name}, {desc}" if desc else sig.name


def exit_text(rc: int | None) -> str:
    """How a process with return code ``rc`` ended: ``died with SIGSEGV (segmentation
    fault)``, ``was killed (SIGKILL)``, ``exited with code 7``."""
    if rc is None:
        return "did not end"
    sig = exit_signal(rc)
    if sig == signal.SIGKILL:
        return "was killed (SIGKILL)"
    if sig is not None:
        name, _, desc = describe_signal(sig).partition(", ")
        return f"died with {name}" + (f" ({desc})" if desc else "")
    return f"died with signal {-rc}" if rc < 0 else f"exited with code {rc}"


# -- errors across the process boundary ------------------------------------------------------


def pack_error(exc: BaseException) -> dict[str, Any]:
    """What :func:`unpack_error` needs to rebuild ``exc`` in another process."""
    attrs = {}
    for k, v in vars(exc).items():
        if isinstance(v, str | int | float | bool | type(None)):
            attrs[k] = v
    cls = type(exc)
    return {"module": cls.__module__, "name": cls.__qualname__, "text": str(exc),
            "args": [a if isinstance(a, str | int | float) else str(a) for a in exc.args],
            "attrs": attrs, "traceback": "".join(traceback.format_exception(exc))}


def unpack_error(info: dict[str, Any]) -> BaseException:
    """The exception :func:`pack_error` described: the project's errors with their attributes
    (``path``, ``time``), built-in ones with the child's traceback as a note, anything else
    as a RuntimeError naming its class."""
    from cosim.errors import CosimError

    cls: Any = None
    try:
        mod = builtins if info["module"] == "builtins" else importlib.import_module(
            info["module"])
        cls = getattr(mod, info["name"])
    except (ImportError, AttributeError):
        pass
    if isinstance(cls, type) and issubclass(cls, CosimError):
        exc = cls.__new__(cls)
        BaseException.__init__(exc, *info["args"])
        exc.__dict__.update(info["attrs"])
        return exc
    if isinstance(cls, type) and issubclass(cls, Exception) and info["module"] == "builtins":
        try:
            exc = cls(*info["args"])
        except Exception:  # noqa: BLE001 - an unusual constructor
            exc = RuntimeError(info["text"])
    else:
        exc = RuntimeError(f"{info['module']}.{info['name']}: {info['text']}")
    exc.add_note("in the isolated plant process:\n" + info["traceback"].rstrip())
    return exc
