"""The shared-memory handoff between the control loop and the live page's server process.

One block of shared memory holds

* a header of int64 counters and flags (who writes each is said below),
* a ring of frame rows (float64) that the loop writes and the server reads; the loop never
  waits: it overwrites the oldest row, and a server that falls behind skips rows,
* a mailbox of validated changes (JSON, fixed-size slots) that the server writes and the loop
  reads at a period boundary,
* the loop's acknowledgements (which change was applied at which step and time),
* a small area for the run's final status (JSON).

Every slot has a single writer, so no lock is needed. A frame row carries its own sequence
number, written before and after the data: a reader that sees a different number at the end
knows the row was overwritten while it copied it and drops it.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from multiprocessing import shared_memory

import numpy as np

__all__ = ["Layout", "Handoff", "H_FRAMES", "H_MAIL_W", "H_MAIL_R", "H_ACK_W", "H_START",
           "H_STOP", "H_STATE", "H_SEEN", "STATE_PREPARING", "STATE_WAITING", "STATE_RUNNING",
           "STATE_FINISHED"]

MAGIC = 0x636F73696D6C7631  # "cosimlv1"
N_HEADER = 16
# header slots: writer in brackets
H_MAGIC = 0
H_FRAMES = 1  # frames written [loop]
H_MAIL_W = 2  # changes written [server]
H_MAIL_R = 3  # changes taken [loop]
H_ACK_W = 4  # acknowledgements written [loop]
H_START = 5  # 1: the page pressed start [server]
H_STOP = 6  # 1: the page asked for a (safe) stop [server]
H_STATE = 7  # STATE_* [loop]
H_SEEN = 8  # frames the server has read [server]
H_STATUS = 9  # bytes of the final status JSON [loop]

STATE_PREPARING, STATE_WAITING, STATE_RUNNING, STATE_FINISHED = 0, 1, 2, 3

MAIL_SLOTS = 64
MAIL_BYTES = 1024
ACK_SLOTS = 256
STATUS_BYTES = 16384


@dataclass(frozen=True)
class Layout:
    """Where each part of a frame row sits.

    A row is ``seq, k, t, wall, ts_sum (2 naxes), n_sum, frame (nframe), signals (naxes nsig),
    bench (1 + 2 nbench), seq`` -- ``ts_sum`` the sums of the full-rate commands and gyros over
    the periods since the previous row (the integrated error is exact at any decimation),
    ``bench`` the number of new periods and their period (us) and overrun flags.
    """

    naxes: int
    nframe: int
    nsig: int
    nbench: int
    capacity: int = 4096

    @property
    def ts0(self) -> int:
        return 4

    @property
    def nsum(self) -> int:
        return self.ts0 + 2 * self.naxes

    @property
    def frame0(self) -> int:
        return self.nsum + 1

    @property
    def sig0(self) -> int:
        return self.frame0 + self.nframe

    @property
    def bench0(self) -> int:
        return self.sig0 + self.naxes * self.nsig

    @property
    def width(self) -> int:
        return self.bench0 + 1 + 2 * self.nbench + 1

    def nbytes(self) -> int:
        return (8 * N_HEADER + 8 * self.capacity * self.width + MAIL_SLOTS * (8 + MAIL_BYTES)
                + ACK_SLOTS * 3 * 8 + STATUS_BYTES)

    def as_dict(self) -> dict:
        return {"naxes": self.naxes, "nframe": self.nframe, "nsig": self.nsig,
                "nbench": self.nbench, "capacity": self.capacity}


class Handoff:
    """Views into the shared block; :meth:`create` on the loop's side, :meth:`attach` on the
    server's. The loop side owns the block and removes it in :meth:`close`."""

    def __init__(self, shm: shared_memory.SharedMemory, layout: Layout, owner: bool):
        self.shm = shm
        self.layout = layout
        self.owner = owner
        buf = shm.buf
        off = 0

        def take(dtype, shape):
            nonlocal off
            a = np.ndarray(shape, dtype=dtype, buffer=buf, offset=off)
            off += a.nbytes
            return a

        self.header = take(np.int64, (N_HEADER,))
        self.ring = take(np.float64, (layout.capacity, layout.width))
        self.mail_len = take(np.int64, (MAIL_SLOTS,))
        self.mail = take(np.uint8, (MAIL_SLOTS, MAIL_BYTES))
        self.acks = take(np.float64, (ACK_SLOTS, 3))
        self.status = take(np.uint8, (STATUS_BYTES,))

    @classmethod
    def create(cls, layout: Layout) -> Handoff:
        shm = shared_memory.SharedMemory(create=True, size=layout.nbytes())
        h = cls(shm, layout, owner=True)
        h.header[:] = 0
        h.header[H_MAGIC] = MAGIC
        return h

    @classmethod
    def attach(cls, name: str, layout: Layout) -> Handoff:
        shm = shared_memory.SharedMemory(name=name)
        if sys.version_info < (3, 13):
            # the owner removes the block; this process's resource tracker must not
            from multiprocessing import resource_tracker

            resource_tracker.unregister(shm._name, "shared_memory")  # noqa: SLF001
        h = cls(shm, layout, owner=False)
        if int(h.header[H_MAGIC]) != MAGIC:
            raise ValueError(f"shared memory {name!r} is not a live-page handoff")
        return h

    @property
    def name(self) -> str:
        return self.shm.name

    # -- server side ----------------------------------------------------------------------

    def read_frames(self, since: int, max_rows: int | None = None) -> tuple[np.ndarray, int]:
        """Rows written after frame ``since`` (oldest dropped when the ring lapped the reader)
        and the count to pass next time."""
        cap = self.layout.capacity
        n = int(self.header[H_FRAMES])
        first = max(since, n - cap + 1, 0)  # the slot being overwritten next is not read
        if max_rows is not None:
            first = max(first, n - max_rows)
        if first >= n:
            return np.zeros((0, self.layout.width)), n
        idx = np.arange(first, n) % cap
        rows = self.ring[idx].copy()
        want = np.arange(first, n, dtype=np.float64) + 1.0
        ok = (rows[:, 0] == want) & (rows[:, -1] == want)
        return rows[ok], n

    def post_change(self, change: dict) -> int | None:
        """Put a validated change in the mailbox; its sequence number, or None when full."""
        w, r = int(self.header[H_MAIL_W]), int(self.header[H_MAIL_R])
        if w - r >= MAIL_SLOTS:
            return None
        data = json.dumps(change).encode()
        if len(data) > MAIL_BYTES:
            raise ValueError("change too large for the mailbox")
        slot = w % MAIL_SLOTS
        self.mail[slot, :len(data)] = np.frombuffer(data, dtype=np.uint8)
        self.mail_len[slot] = len(data)
        self.header[H_MAIL_W] = w + 1
        return w + 1

    def read_acks(self, since: int) -> tuple[list[tuple[int, int, float]], int]:
        """(change sequence number, step, time) of the changes applied after ack ``since``."""
        n = int(self.header[H_ACK_W])
        first = max(since, n - ACK_SLOTS)
        out = []
        for i in range(first, n):
            seq, k, t = self.acks[i % ACK_SLOTS]
            out.append((int(seq), int(k), float(t)))
        return out, n

    def read_status(self) -> dict | None:
        n = int(self.header[H_STATUS])
        if n <= 0:
            return None
        try:
            return json.loads(bytes(self.status[:n]).decode())
        except (ValueError, UnicodeDecodeError):
            return None

    # -- loop side ------------------------------------------------------------------------

    def take_changes(self) -> list[tuple[int, dict]]:
        """The changes posted since the last call (sequence number, change)."""
        w, r = int(self.header[H_MAIL_W]), int(self.header[H_MAIL_R])
        out = []
        for seq in range(r, w):
            slot = seq % MAIL_SLOTS
            n = int(self.mail_len[slot])
            try:
                out.append((seq + 1, json.loads(bytes(self.mail[slot, :n]).decode())))
            except (ValueError, UnicodeDecodeError):
                pass  # the server only posts what it encoded; never fail the loop on it
        self.header[H_MAIL_R] = w
        return out

    def ack(self, seq: int, k: int, t: float) -> None:
        n = int(self.header[H_ACK_W])
        row = self.acks[n % ACK_SLOTS]
        row[0], row[1], row[2] = seq, k, t
        self.header[H_ACK_W] = n + 1

    def write_status(self, status: dict) -> None:
        data = json.dumps(status, default=str).encode()[:STATUS_BYTES]
        self.status[:len(data)] = np.frombuffer(data, dtype=np.uint8)
        self.header[H_STATUS] = len(data)

    def close(self) -> None:
        """Release the views; the owner also removes the block."""
        for name in ("header", "ring", "mail_len", "mail", "acks", "status"):
            setattr(self, name, None)
        if self.owner:  # the name goes now; the memory when the last mapping does
            try:
                self.shm.unlink()
            except FileNotFoundError:
                pass
            self.owner = False
        try:
            self.shm.close()
        except BufferError:  # a view is still held somewhere: unmapped with the process
            pass
