"""``analyze_run``: the whole linear analysis of a run directory, as JSON, a table and figures.

Per analysed axis:

1. the loop at a time (default: the end): identified plant G (3.27, python-control TF with
   ``dt`` = controller period), incremental PID C (eq. 3.1) with the recorded gains times
   ``gain_scale``, L = C G; poles/zeros/DC gain/time constants of G, closed-loop poles,
   margins, Ms, bandwidth, step responses;
2. margins along the run on a time grid, with unstable / low-margin intervals;
3. optionally the measured frequency response of the run's plant (multisine experiment on the
   FMU, :mod:`cosim.freqresp`) and the plant's documented linearization ``Tmax / (J s + c)``
   from the FMU's parameters, with fit figures of the identified model against the measurement;
4. the sensitivity analysis of 6.1 (6.7, 6.8) along the run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from cosim.analysis import plots
from cosim.analysis.linear import freqresp, json_float, omega_grid, step_responses
from cosim.analysis.run import (
    axis_data,
    format_table,
    loop_at,
    margins_along,
    table_rows,
    trajectory_summary,
)
from cosim.recording import jsonable
from cosim.sensitivity import SensorErrors, sensitivity_series

__all__ = [
    "EXPERIMENT_DEFAULTS", "json_ready", "measure_for_run", "documented_for_run", "analyze_run",
    "print_report",
]

#: operating point of the frequency-response experiment per axis (built-in plant)
EXPERIMENT_DEFAULTS = {
    "elevation": {"bias_rate": 0.04, "parameters": {"initial_elevation_deg": -8.0}},
    "traverse": {"bias_rate": 0.04, "parameters": {}},
}


def json_ready(x: Any) -> Any:
    """JSON-ready; infinite margins are kept as the strings "inf" / "-inf" (and "nan")."""
    return jsonable(x, nonfinite=json_float)


def measure_for_run(run, axis: str, *, amplitude: float = 0.1, periods: int = 3) -> tuple:
    """Frequency-response experiment on the run's FMU plant for ``axis``.

    Uses the run's ``[plant]`` FMU, parameters and mapping (command input, gyro output);
    operating point: hull at rest on flat ground, axis sliding at a constant rate bias.
    Returns ``(experiment, documented_values, G_zoh)`` (the last two ``None`` when the FMU
    lacks the parameters of the documented model).
    """
    from cosim.freqresp import (
        documented_from_plant,
        measure_frequency_response,
        multisine,
    )
    from cosim.plant import load_plant

    pc = dict(run.config.get("plant", {}) or {})
    if pc.get("kind", "fmu") != "fmu":
        raise ValueError(f"plant kind {pc.get('kind')!r} is not an FMU: no experiment")
    mapping = (pc.get("mapping", {}) or {}).get(axis, {}) or {}
    u_name = mapping.get("u", {"elevation": "u_el", "traverse": "u_tr"}[axis])
    y_name = mapping.get("gyro", {"elevation": "gyro_el", "traverse": "gyro_tr"}[axis])
    rel_name = mapping.get("rel_rate")
    defaults = EXPERIMENT_DEFAULTS.get(axis, {"bias_rate": 0.04, "parameters": {}})
    section = {"fmu": pc.get("fmu", "builtin"), "fmi_version": pc.get("fmi_version", 2)}
    params = dict(pc.get("parameters", {}) or {})
    from fmpy import read_model_description

    from cosim.fmu_plant import resolve_fmu_path

    known = {v.name for v in read_model_description(
        str(resolve_fmu_path(section["fmu"], int(section["fmi_version"]))),
        validate=False).modelVariables}
    op = {"terrain": 0, "gyro_noise_sigma_dps": 0.0, "dac_bits": 0, **defaults["parameters"]}
    params.update({k: v for k, v in op.items() if k in known})
    section["parameters"] = params
    plant = load_plant("fmu", section, path="plant", rate_hz=1.0 / run.dt, seed=0, out_dir=None)
    try:
        dt = run.dt
        ex = multisine(dt, 2.0, 0.5, min(200.0, 0.4 / dt), n_lines=40, amplitude=amplitude)
        extra = {"speed_kmh": 0.0} if "speed_kmh" in known else {}
        aux = (rel_name,) if isinstance(rel_name, str) else ()
        res = measure_frequency_response(
            plant, dt=dt, input_name=u_name, output_name=y_name, excitation=ex,
            periods=periods, bias_rate=defaults["bias_rate"], extra_inputs=extra,
            aux_outputs=aux)
        res.operating_point.update({"axis": axis, "fmu": section["fmu"], "parameters": params,
                                    "input": u_name, "output": y_name})
        if aux:
            r = res.aux[aux[0]][-periods * len(ex.signal):]
            res.operating_point["rel_rate_min_rad_s"] = float(np.min(r))
            res.operating_point["rel_rate_max_rad_s"] = float(np.max(r))
        try:
            vals, _, gd = documented_from_plant(plant, axis, dt)
        except KeyError:
            vals, gd = None, None
    finally:
        plant.close()
    return res, vals, gd


def documented_for_run(run, axis: str):
    """``(values, G_zoh)`` of the documented linearization from the run's FMU parameters."""
    from cosim.freqresp import documented_from_plant
    from cosim.plant import load_plant

    pc = dict(run.config.get("plant", {}) or {})
    section = {"fmu": pc.get("fmu", "builtin"), "fmi_version": pc.get("fmi_version", 2),
               "parameters": dict(pc.get("parameters", {}) or {})}
    plant = load_plant("fmu", section, path="plant", rate_hz=1.0 / run.dt, seed=0, out_dir=None)
    try:
        vals, _, gd = documented_from_plant(plant, axis, run.dt)
    finally:
        plant.close()
    return vals, gd


def analyze_run(
    run_dir: str | Path,
    *,
    axes: list[str] | None = None,
    at: float | None = None,
    out_dir: str | Path | None = None,
    points: int = 120,
    measure: bool | None = None,
    frd: dict[str, dict] | None = None,
    errors: SensorErrors | None = None,
    make_plots: bool = True,
) -> dict[str, Any]:
    """Analyse a run directory; writes ``analysis.json`` and the figures into ``out_dir``.

    Parameters
    ----------
    run_dir : path
        Run directory (read with :func:`cosim.recording.load_run`).
    axes : list of str, optional
        Axes to analyse (default: every axis with recorded identifier weights).
    at : float, optional
        Time of the loop snapshot (default: end of the run).
    out_dir : path, optional
        Output directory (default ``RUN_DIR/analysis``).
    points : int
        Points of the margins-vs-time grid.
    measure : bool, optional
        Run the frequency-response experiment on the run's FMU (default: when the plant is an
        FMU and no ``frd`` is given).
    frd : dict, optional
        Measured responses per axis, as written by ``cosim identify`` (``frd_<axis>.json``).
    errors : SensorErrors, optional
        Input error model of 6.1 (default: the thesis' bench values).
    """
    from cosim.recording import load_run

    run = load_run(run_dir)
    out = Path(out_dir) if out_dir is not None else Path(run_dir) / "analysis"
    out.mkdir(parents=True, exist_ok=True)
    errors = errors or SensorErrors()
    if axes is None:
        axes = [a for a in ("elevation", "traverse") if f"{a}.arx_a0" in run.signals]
        if not axes:
            axes = [a for a in run.axes]
    plant_kind = (run.config.get("plant", {}) or {}).get("kind", "fmu")
    if measure is None:
        measure = plant_kind == "fmu" and not frd and "hil" not in run.config
    report: dict[str, Any] = {"run_dir": Path(run_dir).name, "dt": run.dt, "axes": {},
                              "sensor_errors": errors.as_dict()}
    for axis in axes:
        ad = axis_data(run, axis)
        doc_early = None
        if not np.any(ad.a) and plant_kind == "fmu":
            # identifier off: analyse the recorded gains on the documented linearization
            try:
                doc_early = documented_for_run(run, axis)
                ad.G_override = doc_early[1]
                ad.model_name = ("documented Tmax/(J s + c), ZOH (identifier off: no ARX "
                                 "weights recorded)")
            except Exception as exc:  # noqa: BLE001 - reported below
                report.setdefault("notes", []).append(f"{axis}: no model ({exc})")
        i, la = loop_at(ad, at)
        t_at = float(ad.time[i])
        ax_rep: dict[str, Any] = {"time": t_at, "ready": bool(ad.ready[i]),
                                  "model": ad.model_name,
                                  "y_scale": ad.y_scale, "loop": la.as_dict()}
        rows = table_rows(axis, t_at, la, ad.model_name)
        if not ad.ready[i] and ad.G_override is None:
            rows.append(("note", "identifier not ready at this time: model not meaningful"))
        ready_t = ad.time[ad.ready]
        tr = margins_along(ad, points, t_start=None)
        ax_rep["margins_along_run"] = trajectory_summary(tr)
        ax_rep["unstable_intervals"] = tr["unstable"]
        ax_rep["low_margin_intervals"] = tr["low_margin"]
        ax_rep["ready_from_s"] = float(ready_t[0]) if len(ready_t) else None
        rows.append(("unstable intervals (model ready)", _ivals(tr["unstable"])))
        rows.append((f"low-margin intervals (< {tr['gm_req_db']:.3g} dB or "
                     f"< {tr['pm_req_deg']:.3g} deg)", _ivals(tr["low_margin"])))
        # --- measured frequency response and documented linearization -------------------
        w_id = omega_grid(run.dt, 800, w_min=2 * math.pi * 0.1)
        g_id = freqresp(la.G, w_id)
        curves = []
        if ad.G_override is None:
            curves.append(("identified ARX (eq. 3.27)", w_id, g_id, {"color": "C0"}))
        meas = None
        doc = None if doc_early is None else (doc_early[0], doc_early[1])
        if frd and axis in frd:
            d = frd[axis]
            meas = (np.asarray(d["omega_rad_s"]), np.asarray(d["re"]) + 1j * np.asarray(d["im"]))
            ax_rep["measured"] = {"source": "file", "operating_point": d.get("operating_point")}
        elif measure:
            try:
                res, vals, gd = measure_for_run(run, axis)
                meas = (res.omega, res.response)
                ax_rep["measured"] = {"source": "experiment", **res.as_dict()}
                (out / f"frd_{axis}.json").write_text(json.dumps(json_ready(res.as_dict())))
                if gd is not None and doc is None:
                    doc = (vals, gd)
            except Exception as exc:  # noqa: BLE001 - report, keep the rest of the analysis
                ax_rep["measured"] = {"error": f"{type(exc).__name__}: {exc}"}
                rows.append(("measured response", f"not measured ({exc})"))
        if doc is None and plant_kind == "fmu" and (meas is not None or measure):
            try:
                doc = documented_for_run(run, axis)
            except Exception:  # noqa: BLE001 - a third-party FMU without these parameters
                doc = None
        if doc is not None:
            vals, gd = doc
            ax_rep["documented"] = {k: v for k, v in vals.items()}
            curves.append(("documented Tmax/(J s + c), ZOH", w_id, freqresp(gd, w_id),
                           {"color": "C2", "ls": "--"}))
        if meas is not None:
            from cosim.freqresp import fit_figures

            wm, gm = meas
            curves.append(("measured (multisine on the FMU)", wm, gm,
                           {"color": "k", "ls": "none", "marker": "o", "ms": 4}))
            wgc = la.margins.w_gc
            band = (wgc / 3, wgc * 3) if math.isfinite(wgc) else None
            fits = {}
            if ad.G_override is None:
                fits["identified"] = fit_figures(wm, gm, freqresp(la.G, wm), band)
            if doc is not None:
                fits["documented"] = fit_figures(wm, gm, freqresp(doc[1], wm), band)
            ax_rep["fit"] = fits
            for name, ff in fits.items():
                sel = ff.get("band") or ff["all"]
                where = "near crossover" if ff.get("band") else "all lines"
                if sel:
                    rows.append((f"fit {name} vs measured ({where})",
                                 f"|G| err median {100 * sel['mag_rel_err_median']:.3g} % "
                                 f"(max {100 * sel['mag_rel_err_max']:.3g} %), phase err "
                                 f"median {sel['phase_err_median_deg']:.3g} deg (max "
                                 f"{sel['phase_err_max_deg']:.3g} deg)"))
        # --- sensitivity 6.1 -----------------------------------------------------------------
        sens = None
        if ad.ident_y is not None and ad.G_override is None:
            mask = ad.ready if np.any(ad.ready) else None
            sens = sensitivity_series(ad.time, ad.a, ad.b, ad.ident_y, y_scale=ad.y_scale,
                                      errors=errors, mask=mask)
            pct = sens.percentages()
            ax_rep["sensitivity"] = pct
            if pct:
                from cosim.sensitivity import monte_carlo

                # the formulas against Monte-Carlo on the weights of the snapshot
                ax_rep["sensitivity_monte_carlo"] = monte_carlo(
                    ad.a[i], ad.b[i], errors, ad.y_scale, n=20000, seed=0)
            if pct:
                rows.append(("6.7 max error / output (thesis < 1 %)",
                             f"{pct['max_error_pct_rms']:.3g} % of RMS, "
                             f"{pct['max_error_pct_peak']:.3g} % of peak"))
                rows.append(("6.8 std / output (thesis ~ 0 %)",
                             f"{pct['std_pct_rms']:.3g} % of RMS, "
                             f"{pct['std_pct_peak']:.3g} % of peak"))
                mc = ax_rep["sensitivity_monte_carlo"]
                rows.append(("6.7 / 6.8 vs Monte-Carlo at this time",
                             f"bound {mc['bound_6_7'] * ad.y_scale:.4g} rad/s (MC max "
                             f"{mc['mc_max_abs'] * ad.y_scale:.4g}), std "
                             f"{mc['std_6_8'] * ad.y_scale:.4g} rad/s (MC "
                             f"{mc['mc_std'] * ad.y_scale:.4g})"))
        ax_rep["table"] = rows
        # --- figures -------------------------------------------------------------------------
        if make_plots:
            figs = {}
            title = f"t = {t_at:.2f} s"
            figs["bode"] = plots.bode(out / f"bode_{axis}.png", run.dt, curves,
                                      f"{axis}: identified vs measured vs documented",
                                      la.margins.w_gc)
            if "fit" in ax_rep:
                errs = {k: (np.asarray(v["rel_mag_err"]), np.asarray(v["phase_err_deg"]))
                        for k, v in ax_rep["fit"].items()}
                first = next(iter(ax_rep["fit"].values()))
                figs["fit"] = plots.fit(out / f"fit_{axis}.png", meas[0], errs,
                                        first.get("band_rad_s"),
                                        f"{axis}: model error against the measured response")
            figs["nyquist"] = plots.nyquist(out / f"nyquist_{axis}.png", la, f"{axis}: L = C G, "
                                            f"t = {t_at:.2f} s")
            figs["pzmap"] = plots.pzmap(out / f"pzmap_{axis}.png", la, f"{axis}: {title}")
            t, yg, yt = step_responses(la, 0.5)
            figs["step"] = plots.step(out / f"step_{axis}.png", t, yg, yt, f"{axis}: {title}")
            figs["margins"] = plots.margins_vs_time(out / f"margins_{axis}.png", tr,
                                                    f"{axis}: margins along the run")
            if sens is not None:
                figs["sensitivity"] = plots.sensitivity(
                    out / f"sensitivity_{axis}.png", sens,
                    f"{axis}: identifier output and error bounds (6.7, 6.8)")
            ax_rep["figures"] = {k: p.name for k, p in figs.items()}
        report["axes"][axis] = ax_rep
    (out / "analysis.json").write_text(json.dumps(json_ready(report), indent=1))
    report["out_dir"] = str(out)
    return report


def _ivals(iv: list[list[float]]) -> str:
    if not iv:
        return "none"
    s = ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in iv[:6])
    return s + (f" (+{len(iv) - 6} more)" if len(iv) > 6 else "")


def print_report(report: dict[str, Any]) -> str:
    """The printed table of :func:`analyze_run`."""
    parts = []
    for axis, rep in report["axes"].items():
        parts.append(f"{axis}:")
        parts.append(format_table(rep["table"]))
    return "\n".join(parts)
