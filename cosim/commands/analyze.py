"""``cosim analyze RUN_DIR``: linear analysis of the identified models of a run.

Prints a table per axis (identified plant, closed loop, margins, fit against the measured
frequency response, 6.1 sensitivity percentages) and writes ``analysis.json`` and the figures
(Bode, fit, Nyquist, pole-zero map, step, margins vs time, sensitivity) into
``RUN_DIR/analysis`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", type=Path, help="a run directory written by cosim run")
    parser.add_argument("--axis", action="append", choices=("elevation", "traverse"),
                        help="axis to analyse (repeatable; default: every identified axis)")
    parser.add_argument("--at", type=float, default=None, metavar="TIME",
                        help="time (s) of the loop snapshot (default: the end of the run)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="output directory (default RUN_DIR/analysis)")
    parser.add_argument("--points", type=int, default=120,
                        help="points of the margins-vs-time grid (default 120)")
    parser.add_argument("--frd", type=Path, action="append", default=[], metavar="FILE",
                        help="measured response frd_<axis>.json from cosim identify "
                             "(repeatable); replaces the experiment for that axis")
    parser.add_argument("--no-measure", action="store_true",
                        help="skip the frequency-response experiment on the run's FMU")
    parser.add_argument("--no-plots", action="store_true", help="table and JSON only")
    parser.add_argument("--gyro-max-dps", type=float, default=0.95,
                        help="gyro maximum error for 6.7 (deg/s, default 0.95)")
    parser.add_argument("--gyro-sigma-dps", type=float, default=0.14,
                        help="gyro noise standard deviation for 6.8 (deg/s, default 0.14)")
    parser.add_argument("--dac-bits", type=int, default=12, help="DAC resolution (default 12)")
    parser.add_argument("--dac-sigma", default="uniform",
                        help="quantization error std in volts, or 'uniform' (LSB/sqrt 12, "
                             "default); the thesis uses 0")


def main(args: argparse.Namespace) -> int:
    from cosim.analysis.report import analyze_run, print_report
    from cosim.errors import ConfigError, CosimError
    from cosim.sensitivity import SensorErrors

    if not args.run_dir.is_dir():
        raise CosimError(f"analyze: {args.run_dir} is not a run directory")
    frd = {}
    for p in args.frd:
        try:
            d = json.loads(Path(p).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ConfigError("--frd", f"cannot read {p}: {exc}") from None
        axis = (d.get("operating_point") or {}).get("axis")
        if axis is None:
            raise ConfigError("--frd", f"{p}: no operating_point.axis in the file")
        frd[axis] = d
    sigma = args.dac_sigma if args.dac_sigma == "uniform" else float(args.dac_sigma)
    errors = SensorErrors(gyro_max_error_dps=args.gyro_max_dps,
                          gyro_sigma_dps=args.gyro_sigma_dps, dac_bits=args.dac_bits,
                          dac_sigma=sigma)
    try:
        report = analyze_run(args.run_dir, axes=args.axis, at=args.at, out_dir=args.out,
                             points=args.points, measure=False if args.no_measure else None,
                             frd=frd or None, errors=errors, make_plots=not args.no_plots)
    except FileNotFoundError as exc:
        raise CosimError(f"analyze: {exc}") from None
    print(print_report(report))
    print(f"written: {Path(report['out_dir']) / 'analysis.json'}")
    for rep in report["axes"].values():
        for name in (rep.get("figures") or {}).values():
            print(f"  {Path(report['out_dir']) / name}")
    return 0
