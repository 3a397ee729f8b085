"""``cosim sweep SWEEP``: run a grid of scenario variants on a local pool or a Dask cluster.

Exit codes: 0 every run completed, 1 some runs failed (their rows say why), 2 sweep or config
error (nothing ran), 130 interrupted (finished rows kept in sweep.csv).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cosim.commands.common import add_output_arguments, add_stop_time_argument, check_stop_time

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sweep", help="sweep file (TOML): base scenario, [grid], [set]; "
                        "see docs/sweep.md")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="Dask scheduler address (e.g. tcp://host:8786); default: a local "
                        "process pool")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="local pool size (default: number of CPUs)")
    add_stop_time_argument(parser)
    add_output_arguments(parser, "runs/<sweep stem>-<timestamp>", "no per-run lines")


def main(args: argparse.Namespace) -> int:
    from cosim.errors import ConfigError
    from cosim.sweep import format_table, load_sweep, progress_printer, run_sweep

    sweep = load_sweep(args.sweep)
    check_stop_time(args.stop_time)
    if args.stop_time is not None:
        sweep.stop_time_s = args.stop_time
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", f"expected an integer >= 1, found {args.workers}")
    out = args.out or Path("runs") / f"{sweep.path.stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    result = run_sweep(sweep, out, workers=args.workers, scheduler=args.scheduler,
                       progress=None if args.quiet else progress_printer(sweep.keys))
    print(format_table(result))
    print(f"{result['finished']}/{result['runs']} runs in {result['wall_s']:.1f} s "
          f"({result['executor']}); results: {out / 'sweep.csv'}"
          + (f", figure: {result['plot']}" if result.get("plot") else ""))
    if result["status"] == "interrupted":
        return 130
    failed = [r for r in result["rows"] if r["status"] != "completed"]
    return 1 if failed else 0
