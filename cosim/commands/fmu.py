"""``cosim fmu build [--out DIR]``: build the built-in plant FMUs (FMI 2.0 and 3.0 CS).

Without ``--out`` the FMUs are built into the cache (as on first use) and their paths printed;
with ``--out`` they are exported as ``TurretPlant_fmi2.fmu`` / ``TurretPlant_fmi3.fmu``.
``cosim fmu info FMU`` lists the variables of any FMU (``builtin`` for the built-in one).
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    b = sub.add_parser("build", help="build / export the built-in plant FMUs",
                       description="build / export the built-in plant FMUs")
    b.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="export the .fmu files into DIR")
    b.add_argument("--fmi-version", type=int, choices=(2, 3), action="append", default=None,
                   help="only this FMI version (repeatable; default both)")
    i = sub.add_parser("info", help="list the variables of an FMU",
                       description="list the variables of an FMU")
    i.add_argument("fmu", help="path to an .fmu, or 'builtin'")
    i.add_argument("--fmi-version", type=int, choices=(2, 3), default=2)


def main(args: argparse.Namespace) -> int:
    from cosim.errors import CosimError

    versions = tuple(args.fmi_version or (2, 3)) if args.action == "build" else ()
    if args.action == "build":
        try:
            from fmu_plants import build
        except ImportError as exc:
            raise CosimError(f"the built-in plant package is not available: {exc}") from None
        if args.out is not None:
            paths = build.export(args.out, versions=versions)
        else:
            paths = [build.ensure_built(v) for v in versions]
        for p in paths:
            print(p)
        return 0
    from fmpy import read_model_description

    from cosim.fmu_plant import resolve_fmu_path

    path = resolve_fmu_path(args.fmu, args.fmi_version)
    if not Path(path).is_file():
        raise CosimError(f"no such FMU: {args.fmu}")
    md = read_model_description(str(path), validate=False)
    print(f"{Path(path).name}: {md.modelName}, FMI {md.fmiVersion}")
    for v in md.modelVariables:
        start = f" = {v.start}" if v.start is not None else ""
        unit = f" [{v.unit}]" if getattr(v, "unit", None) else ""
        print(f"  {v.causality:<10} {v.variability:<10} {v.type:<8} {v.name}{start}{unit}")
    return 0
