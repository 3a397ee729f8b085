"""``cosim validate CONFIG``: every check of ``cosim run`` without running.

Reads and validates the config (key paths, types, unknown keys), builds the plant (the built-in
FMU is built if needed), checks every mapped FMU variable, its causality and type, the event
targets and the controller parameters, then closes the plant. Exit 0 when valid, 2 otherwise.
"""

from __future__ import annotations

import argparse

from cosim.commands.common import add_scenario_arguments, check_stop_time

__all__ = ["add_arguments", "main", "is_sweep"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_arguments(parser, "scenario config or sweep file (TOML)")
    parser.epilog = "Exit codes: 0 valid, 2 config error, 3 the plant failed to load."


def main(args: argparse.Namespace) -> int:
    from cosim import config, scenario
    from cosim.run_dir import check_run_dir, default_run_dir

    check_stop_time(args.stop_time)
    if is_sweep(args.config):
        return _validate_sweep(args)
    cfg = config.load(args.config, args.overrides, args.stop_time)
    check_run_dir(default_run_dir(cfg), "simulation.out_dir")
    info = scenario.validate_only(cfg)
    print(f"{args.config}: valid")
    print(f"  axes: {', '.join(info['axes'])}; {info['steps']} periods of "
          f"{1e3 / cfg.simulation.rate_hz:g} ms; {info['events']} events")
    for line in info["blocks"]:
        print(f"  {line}")
    print("  mapped signals (plant variable [unit] -> controller unit):")
    for line in info["mapping"]:
        print(f"    {line}")
    print(f"  plant inputs: {', '.join(info['inputs'])}")
    print(f"  plant outputs recorded: {len(info['outputs'])}")
    if info.get("plant"):
        print(f"  {info['plant']}")
    return 0


def is_sweep(path) -> bool:
    """A sweep file names a grid or variant dimensions (docs/sweep.md)."""
    from cosim.tomlio import load_toml

    raw = load_toml(path)
    return "grid" in raw or "variants" in raw


def _validate_sweep(args: argparse.Namespace) -> int:
    """The sweep file, its base scenario with the plant, and every variant's config."""
    from cosim import config, scenario
    from cosim.errors import ConfigError
    from cosim.sweep import load_sweep, point_base, point_overrides
    from cosim.tomlio import toml_value

    sweep = load_sweep(args.config)
    stop = args.stop_time or sweep.stop_time_s
    fixed = [f"{k}={toml_value(v)}" for k, v in sweep.fixed.items()]
    points = sweep.points()
    base = config.load(point_base(sweep, points[0]), [*fixed, *args.overrides], stop)
    scenario.validate_only(base)
    for p in points:
        try:
            config.load(point_base(sweep, p), [*point_overrides(sweep, p, base.simulation.seed),
                                *args.overrides], stop)
        except ConfigError as exc:
            values = ", ".join([*(f"{d}={n}" for d, n in p["variants"].items()),
                                *(f"{k}={toml_value(v)}" for k, v in p["values"].items())])
            raise ConfigError(exc.path, f"{exc.message} (grid point {p['index']}: {values})"
                              ) from None
    print(f"{args.config}: valid sweep of {len(points)} runs on "
          f"{', '.join(sorted({point_base(sweep, p).name for p in points}))} "
          f"({', '.join(sweep.keys)})")
    return 0
