"""The loop's one compiled call per frame: the row into the shared ring (:mod:`.handoff`).

Copying the frame, the controller signals and the full-rate sums in Python costs several
microseconds per frame; one compiled call costs about one, so a frame every 20 periods stays a
small fraction of a simulated period.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["write_frame", "warm_up"]

# header slots, as in cosim.live.handoff
_H_FRAMES, _H_MAIL_W, _H_MAIL_R, _H_STOP = 1, 2, 3, 6


@njit(cache=True)
def write_frame(ring, hdr, n, k, t, wall, ts, k_last, frame, sig, lay):
    """Row ``n`` of the ring: ``seq k t wall ts_sum n_sum frame signals [bench] seq``.

    ``lay`` = (ts0, nsum, frame0, sig0, nsig). The bench part is written by the caller
    before. The sequence number goes in first as 0 and last as ``n + 1``, so a reader can tell
    a row that was overwritten while it copied it. Returns whether the mailbox holds changes
    or a stop was asked for.
    """
    cap, w = ring.shape
    row = ring[n % cap]
    row[0] = 0.0
    row[w - 1] = 0.0
    row[1] = k
    row[2] = t
    row[3] = wall
    ts0, nsum, frame0, sig0, nsig = lay[0], lay[1], lay[2], lay[3], lay[4]
    for j in range(ts.shape[1]):
        s = 0.0
        for i in range(k_last, k):
            s += ts[i, j]
        row[ts0 + j] = s
    row[nsum] = k - k_last
    for i in range(frame.shape[0]):
        row[frame0 + i] = frame[i]
    for a in range(sig.shape[0]):
        for j in range(min(nsig, sig.shape[1])):
            row[sig0 + a * nsig + j] = sig[a, j]
    row[0] = n + 1
    row[w - 1] = n + 1
    hdr[_H_FRAMES] = n + 1
    return hdr[_H_MAIL_W] != hdr[_H_MAIL_R] or hdr[_H_STOP] != 0


def warm_up(width: int, naxes: int, nframe: int, nsig: int) -> None:
    """Compile (or load from the cache) before the loop starts."""
    ring = np.zeros((2, width))
    hdr = np.zeros(16, dtype=np.int64)
    lay = np.array([4, 4 + 2 * naxes, 5 + 2 * naxes, 5 + 2 * naxes + nframe, nsig],
                   dtype=np.int64)
    write_frame(ring, hdr, 0, 1, 0.0, 0.0, np.zeros((2, 2 * naxes)), 0, np.zeros(nframe),
                np.zeros((naxes, nsig)), lay)
