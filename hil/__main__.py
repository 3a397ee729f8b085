"""``python -m hil``: bench utilities.

``python -m hil reset BOARD_ID`` clears a latched fault (the explicit reset a restart needs
after a safety trip; the id is printed with the fault, e.g. ``virtual-local``).
``python -m hil status`` lists latched boards.
``python -m hil plot RUN_DIR`` redraws a bench run's timing histogram from its ``timing.npz``.
"""

from __future__ import annotations

import argparse
import sys

from hil.safety import FaultLatch, state_dir

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hil", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("reset", help="clear the latched fault of a board")
    r.add_argument("board_id", help="board id printed with the fault, e.g. virtual-local")
    sub.add_parser("status", help="list boards latched after a fault")
    pl = sub.add_parser("plot", help="redraw the timing histogram of a bench run")
    pl.add_argument("run_dir")
    args = parser.parse_args(argv)
    if args.cmd == "plot":
        from pathlib import Path

        import numpy as np

        from hil.timing import plot_histogram

        f = Path(args.run_dir) / "timing.npz"
        if not f.is_file():
            print(f"{f}: no timing log (not a bench run?)", file=sys.stderr)
            return 2
        data = np.load(f)
        out = plot_histogram(data["timing"], float(data["period_s"]),
                             Path(args.run_dir) / "plots" / "timing_histogram.png")
        print(out)
        return 0
    if args.cmd == "reset":
        latch = FaultLatch(args.board_id)
        info = latch.get()
        if latch.clear():
            print(f"reset {args.board_id}: cleared fault: {info.get('message') if info else ''}")
        else:
            print(f"{args.board_id}: no latched fault")
        return 0
    files = sorted(state_dir().glob("*.fault.json"))
    for f in files:
        info = FaultLatch(f.name[: -len(".fault.json")]).get() or {}
        print(f"{f.name[: -len('.fault.json')]}: {info.get('message')}")
    if not files:
        print("no latched boards")
    return 0


if __name__ == "__main__":
    sys.exit(main())
