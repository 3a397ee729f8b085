"""Arguments that several verbs share, defined once so they read and behave the same."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_scenario_arguments", "add_stop_time_argument", "add_output_arguments",
           "check_stop_time"]


def add_scenario_arguments(parser: argparse.ArgumentParser, what: str = "scenario config (TOML),"
                           " see docs/config.md") -> None:
    """``CONFIG``, ``--set KEY.PATH=VALUE`` (repeatable) and ``--stop-time S``."""
    parser.add_argument("config", type=Path, help=what)
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="KEY.PATH=VALUE",
                        help="override a config value (TOML syntax; repeatable), e.g. "
                        "--set controller.elevation.tuner.eta=0.01")
    add_stop_time_argument(parser)


def add_stop_time_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--stop-time", type=float, default=None, metavar="S",
                        help="override simulation.stop_time_s")


def add_output_arguments(parser: argparse.ArgumentParser, default: str, quiet: str) -> None:
    """``--out DIR`` (``default`` says where it goes without one) and ``--quiet`` (``quiet``
    says what it silences)."""
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help=f"output directory (default {default})")
    parser.add_argument("--quiet", "-q", action="store_true", help=quiet)


def check_stop_time(value: float | None) -> None:
    """``--stop-time`` must be a number > 0."""
    import math

    from cosim.errors import ConfigError

    if value is not None and not (math.isfinite(value) and value > 0):
        raise ConfigError("--stop-time", f"expected a number > 0, found {value:g}")
