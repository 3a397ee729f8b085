"""``cosim plot RUN_DIR``: (re)draw the figure set of a run directory into RUN_DIR/plots."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", type=Path, help="a run directory written by cosim run")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="where to write the PNGs (default RUN_DIR/plots)")


def main(args: argparse.Namespace) -> int:
    from cosim.errors import CosimError
    from cosim.plots import plot_run

    try:
        paths = plot_run(args.run_dir, args.out)
    except FileNotFoundError as exc:
        raise CosimError(str(exc)) from None
    for p in paths:
        print(p)
    if not paths:
        print(f"{args.run_dir}: nothing to plot")
    return 0
