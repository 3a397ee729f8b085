"""``cosim identify``: measure a plant's frequency response on the FMU (multisine experiment).

Writes ``frd_<axis>.json`` (readable by ``cosim analyze --frd``) and ``bode_<axis>.png``
(measured vs the documented linearization ``Tmax / (J s + c)``), and prints the fit.
"""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, nargs="?", default=None,
                        help="scenario TOML whose [plant] fmu/parameters to use "
                             "(default: the built-in plant)")
    parser.add_argument("--axis", default="elevation", choices=("elevation", "traverse"))
    parser.add_argument("--fmu", default=None, help="'builtin' or a path to an .fmu")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="FMU parameter for the experiment (repeatable)")
    parser.add_argument("--out", type=Path, default=Path("identify"), metavar="DIR",
                        help="output directory (default ./identify)")
    parser.add_argument("--rate-hz", type=float, default=1000.0, help="loop rate (default 1000)")
    parser.add_argument("--bias-rate", type=float, default=0.04,
                        help="operating point: rate the axis is held at (rad/s, default 0.04)")
    parser.add_argument("--amplitude", type=float, default=0.1,
                        help="multisine peak, in units of the normalised command (default 0.1)")
    parser.add_argument("--f-min", type=float, default=0.5, help="lowest line (Hz)")
    parser.add_argument("--f-max", type=float, default=200.0, help="highest line (Hz)")
    parser.add_argument("--period", type=float, default=2.0, help="multisine period (s)")
    parser.add_argument("--periods", type=int, default=3, help="periods averaged")
    parser.add_argument("--lines", type=int, default=40, help="number of lines (log-spaced)")
    parser.add_argument("--friction-scale", type=float, default=None,
                        help="value of the friction-scale input (default: as modelled)")
    parser.add_argument("--no-plots", action="store_true")


def _value(s: str):
    for conv in (int, float):
        try:
            return conv(s)
        except ValueError:
            pass
    return s


def main(args: argparse.Namespace) -> int:
    import numpy as np

    from cosim.errors import ConfigError, PlantError
    from cosim.freqresp import documented_from_plant, fit_figures, fmu_experiment

    fmu, params = "builtin", {}
    if args.config is not None:
        try:
            cfg = tomllib.loads(args.config.read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(str(args.config), f"cannot read the config: {exc}") from None
        plant = cfg.get("plant", {})
        fmu = plant.get("fmu", "builtin")
        if fmu != "builtin" and not Path(fmu).is_absolute():
            fmu = str((args.config.parent / fmu).resolve())
        params.update(plant.get("parameters", {}) or {})
    if args.fmu:
        fmu = args.fmu
    if args.axis == "elevation":
        params.setdefault("initial_elevation_deg", -8.0)  # room to slide up at the bias rate
    for item in args.param:
        if "=" not in item:
            raise ConfigError("--param", f"expected NAME=VALUE, found {item!r}")
        k, v = item.split("=", 1)
        params[k.strip()] = _value(v.strip())
    dt = 1.0 / args.rate_hz
    try:
        res, plant = fmu_experiment(
            args.axis, fmu=fmu, parameters=params, dt=dt, f_min_hz=args.f_min,
            f_max_hz=args.f_max, period_s=args.period, periods=args.periods,
            amplitude=args.amplitude, bias_rate=args.bias_rate,
            friction_scale=args.friction_scale, n_lines=args.lines)
    except ValueError as exc:
        raise ConfigError("identify", str(exc)) from None
    except RuntimeError as exc:
        raise PlantError(str(exc)) from None
    try:
        try:
            vals, _, gd = documented_from_plant(plant, args.axis, dt)
        except KeyError as exc:
            vals, gd = None, None
            print(f"documented model: {exc}")
    finally:
        plant.close()
    args.out.mkdir(parents=True, exist_ok=True)
    d = res.as_dict()
    if vals is not None:
        d["documented"] = vals
    from cosim.analysis.report import json_ready

    path = args.out / f"frd_{args.axis}.json"
    path.write_text(json.dumps(json_ready(d), indent=1))
    print(f"{args.axis}: {len(res.omega)} lines {res.omega[0] / 2 / np.pi:.3g}-"
          f"{res.omega[-1] / 2 / np.pi:.3g} Hz, bias {args.bias_rate} rad/s, relative rate "
          f"{res.operating_point['rel_rate_min_rad_s']:.4g}.."
          f"{res.operating_point['rel_rate_max_rad_s']:.4g} rad/s")
    if gd is not None:
        from cosim.analysis.linear import freqresp

        fit = fit_figures(res.omega, res.response, freqresp(gd, res.omega))["all"]
        print(f"documented {vals['Tmax']:.6g}/({vals['J']:.6g} s + {vals['c']:.6g}) vs measured:"
              f" |G| err median {100 * fit['mag_rel_err_median']:.3g} % (max "
              f"{100 * fit['mag_rel_err_max']:.3g} %), phase err median "
              f"{fit['phase_err_median_deg']:.3g} deg (max {fit['phase_err_max_deg']:.3g} deg)")
    print(f"written: {path}")
    if not args.no_plots:
        from cosim.analysis import plots
        from cosim.analysis.linear import freqresp, omega_grid

        curves = [("measured (multisine)", res.omega, res.response,
                   {"color": "k", "ls": "none", "marker": "o", "ms": 4})]
        if gd is not None:
            w = omega_grid(dt, 600, w_min=2 * np.pi * 0.1)
            curves.insert(0, ("documented Tmax/(J s + c), ZOH", w, freqresp(gd, w),
                              {"color": "C2", "ls": "--"}))
        p = plots.bode(args.out / f"bode_{args.axis}.png", dt, curves,
                       f"{args.axis}: measured frequency response")
        print(f"written: {p}")
    return 0
