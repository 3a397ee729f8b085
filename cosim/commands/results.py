"""``cosim results``: run the scenario matrix, the thesis' claims and the design studies, and
write docs/results.md with its figures.

Exit codes: 0 page written, 1 some runs failed (the page says which cells), 2 config error,
130 interrupted (finished runs kept; run again with ``--run --only`` for the rest).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim.commands.common import add_stop_time_argument, check_stop_time

__all__ = ["add_arguments", "main"]

#: --quick: a short look at the whole page
QUICK_STOP_S = 5.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("runs/results"),
                        help="directory of the runs (default runs/results)")
    parser.add_argument("--run", action="store_true",
                        help="run the parts first (else: only write the page from --out)")
    parser.add_argument("--only", nargs="+", metavar="PART", default=None,
                        help="run only these parts (pid_elevation, matrix_elevation, ..., "
                        "frozen_elevation, frozen_friction_elevation, ..., claims)")
    add_stop_time_argument(parser)
    parser.add_argument("--repeats", type=int, default=None, metavar="N",
                        help="seeds per point in every sweep (default: each file's)")
    parser.add_argument("--quick", action="store_true",
                        help=f"a short look: --stop-time {QUICK_STOP_S:g} --repeats 1")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="local pool size (default: number of CPUs)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="Dask scheduler address; default: a local process pool")
    parser.add_argument("--page", type=Path, default=Path("docs/results.md"),
                        help="the page to write (figures go to <its dir>/results/)")
    parser.add_argument("--quiet", "-q", action="store_true", help="no per-run lines")


def main(args: argparse.Namespace) -> int:
    from cosim.errors import ConfigError
    from cosim.results import collect, run_all
    from cosim.results_page import write_page

    stop, repeats = args.stop_time, args.repeats
    if args.quick:
        stop = QUICK_STOP_S if stop is None else stop
        repeats = 1 if repeats is None else repeats
    check_stop_time(stop)
    if repeats is not None and repeats < 1:
        raise ConfigError("--repeats", f"expected an integer >= 1, found {repeats}")
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", f"expected an integer >= 1, found {args.workers}")
    if args.only and not args.run:
        raise ConfigError("--only", "selects the parts to run: give --run too")
    if args.run:
        def show(part: str, done: int, total: int, row: dict) -> None:
            print(f"[{part} {done}/{total}] run {row['index']} -> {row['metric_mrad']:.4f} "
                  f"mrad ({row['status']})", file=sys.stderr, flush=True)

        run_all(args.out, stop_time_s=stop, repeats=repeats, workers=args.workers,
                scheduler=args.scheduler, parts=args.only,
                progress=None if args.quiet else show)
    elif not args.out.is_dir():
        raise ConfigError("--out", f"no results directory {args.out} (run with --run first)")
    data = collect(args.out)
    page = write_page(data, args.page)
    failed = sum(p["finished"] < p["runs"] or p["status"] != "completed"
                 for p in data["index"].get("parts", {}).values())
    print(f"wrote {page} and its figures in {page.parent / 'results'}")
    return 1 if failed else 0
