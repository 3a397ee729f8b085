"""Command line: ``python -m fmu_plants build --out DIR [--fmi 2 3]``."""

from __future__ import annotations

import argparse
import sys

from fmu_plants import build


def main(argv: list[str] | None = None) -> int:
    """Build and export the TurretPlant FMUs; returns the process exit code."""
    parser = argparse.ArgumentParser(
        prog="python -m fmu_plants", description="Build the TurretPlant FMUs."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("build", help="build and export TurretPlant_fmi<N>.fmu files")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument(
        "--fmi", type=int, nargs="+", choices=build.VERSIONS, default=list(build.VERSIONS),
        help="FMI versions to export (default: 2 3)",
    )
    args = parser.parse_args(argv)
    try:
        paths = build.export(args.out, args.fmi)
    except (build.BuildError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for path in paths:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
