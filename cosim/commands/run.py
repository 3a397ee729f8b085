"""``cosim run CONFIG``: run a scenario, show progress and the summary table.

Exit codes: 0 completed, 1 unexpected error, 2 config error (nothing ran), 3 plant error during
the run (data up to the failing step kept), 4 safety fault (bench), 130 interrupted by Ctrl-C or
SIGTERM (data and the summary of what ran kept).
"""

from __future__ import annotations

import argparse
import sys

from cosim.commands.common import add_output_arguments, add_scenario_arguments, check_stop_time

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser)
    add_output_arguments(parser, "runs/<config stem>-<timestamp>",
                         "no progress bar and no summary table")
    parser.add_argument("--force", action="store_true",
                        help="allow --out to point at a directory that holds a previous run")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    from cosim.live import add_live_arguments

    add_live_arguments(parser)
    parser.epilog = ("Exit codes: 0 ok, 1 error, 2 config error, 3 plant error, "
                     "4 safety fault, 130 interrupted (data and summary kept).")


def main(args: argparse.Namespace) -> int:
    from cosim import config, scenario
    from cosim.errors import ConfigError
    from cosim.recording import HEADER_FILE
    from cosim.run_dir import check_run_dir, default_run_dir
    from cosim.summary import format_table

    check_stop_time(args.stop_time)
    cfg = config.load(args.config, args.overrides, args.stop_time)
    if args.out is not None:
        run_dir = args.out
        check_run_dir(run_dir, "--out")
        if (run_dir / HEADER_FILE).exists() and not args.force:
            raise ConfigError("--out", f"{run_dir} already holds a run; choose another "
                              "directory or pass --force")
    else:
        run_dir = default_run_dir(cfg)
        check_run_dir(run_dir, "simulation.out_dir")
    from cosim.live import monitor_from_args

    monitor = monitor_from_args(args, cfg)  # None without --live; prints the URL and token
    try:
        outcome = scenario.run(cfg, run_dir, progress=not args.quiet,
                               plots=False if args.no_plots else None, replace=args.force,
                               monitor=monitor)
    finally:
        if monitor is not None:
            monitor.close()
    s = outcome.summary
    if not args.quiet:
        print(format_table(s))
        if s.get("plant_report"):
            print(s["plant_report"])
        plots = s.get("plots") or []
        if plots:
            print(f"plots: {outcome.run_dir / 'plots'} ({', '.join(plots)})")
        print(f"run directory: {outcome.run_dir}")
    if s.get("status") == "failed":
        print(f"cosim run: plant error: {s.get('error')}", file=sys.stderr)
    elif s.get("status") == "interrupted":
        print(f"cosim run: interrupted ({s.get('interrupted_by')}) at "
              f"{s.get('simulated_s', 0):.3f} s; data and summary kept in {outcome.run_dir}",
              file=sys.stderr)
    return outcome.exit_code
