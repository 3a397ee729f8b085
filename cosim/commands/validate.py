"""``cosim validate CONFIG``: every check of ``cosim run`` without running.

Reads and validates the config (key paths, types, unknown keys), builds the plant (the built-in
FMU is built if needed), checks every mapped FMU variable, its causality and type, the event
targets and the controller parameters, then closes the plant. Exit 0 when valid, 2 otherwise.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", help="scenario config (TOML)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY.PATH=VALUE", help="override a config value (repeatable)")
    parser.add_argument("--stop-time", type=float, default=None, metavar="S")
    parser.epilog = "Exit codes: 0 valid, 2 config error, 3 the plant failed to load."


def main(args: argparse.Namespace) -> int:
    from cosim import config as C
    from cosim import scenario

    cfg = C.load(args.config, args.overrides, args.stop_time)
    info = scenario.validate_only(cfg)
    print(f"{args.config}: valid")
    print(f"  axes: {', '.join(info['axes'])}; {info['steps']} periods of "
          f"{1e3 / cfg['simulation']['rate_hz']:g} ms; {info['events']} events")
    print(f"  plant inputs: {', '.join(info['inputs'])}")
    print(f"  plant outputs recorded: {len(info['outputs'])}")
    if info.get("plant"):
        print(f"  {info['plant']}")
    return 0
