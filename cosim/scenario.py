"""From a resolved scenario config to a finished run directory.

:func:`prepare` builds and checks everything before anything moves: the plant (FMU or board,
through :func:`cosim.plant.load_plant`), every mapped signal (``plant.configure`` reports missing
variables and wrong causalities/types with the closest names), the event targets, the
controller parameters (defaults from the plant's start values: ``max_torque_*_nm``,
``gun_mass_kg``, ``gun_cog_m``, unless the config sets them), the commands and the recording
columns. :func:`run` then drives the :class:`cosim.master.Master`, writes the summary, the
exports and the plots, also after Ctrl-C/SIGTERM and after a plant error.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import fnmatch
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim import config as C
from cosim.errors import ConfigError, PlantConfigError, PlantError
from cosim.master import Event, Master, MasterResult
from cosim.plant import load_plant
from cosim.recording import CONFIG_FILE, Recorder, export_csv, export_mat, write_summary
from cosim.signals import command as make_command
from cosim.tomlio import dumps_toml


@dataclass
class Prepared:
    cfg: dict
    plant: Any
    axes: list[str]
    inputs: list[str]
    outputs: list[str]
    meas_sources: list[list[Any]]
    gyro_sources: list[Any]
    friction_truth: dict[str, str | None]
    params: dict[str, Any]  # axis -> AxisParams
    events: list[Event]
    commands: np.ndarray
    n_steps: int
    resolved: dict = field(default_factory=dict)
    skipped_events: list = field(default_factory=list)  # after the stop time

    def close(self) -> None:
        try:
            self.plant.deactivate()
        finally:
            self.plant.close()


def _plant_section(cfg: dict) -> tuple[str, dict, str]:
    if "hil" in cfg:
        return str(cfg["hil"]["board"]), cfg["hil"], "hil"
    return cfg["plant"]["kind"], cfg["plant"], "plant"


def make_plant(cfg: dict, out_dir: Path | None):
    kind, section, path = _plant_section(cfg)
    sim = cfg["simulation"]
    return load_plant(kind, section, path=path, rate_hz=sim["rate_hz"], seed=sim["seed"],
                      out_dir=out_dir)


def prepare(cfg: dict, out_dir: Path | None = None) -> Prepared:
    """Build plant, controller parameters, commands and events; check all before running.

    The plant is configured (FMU instantiated, parameters set) but not activated; on any error
    it is closed again before the error propagates.
    """
    plant = make_plant(cfg, out_dir)
    try:
        return _prepare(cfg, plant)
    except BaseException:
        try:
            plant.deactivate()
        finally:
            plant.close()
        raise


def _prepare(cfg: dict, plant) -> Prepared:
    axes = list(cfg["axes"])
    mapping = cfg["plant"]["mapping"]
    plant_outputs = list(getattr(plant, "output_names", []) or [])
    has_list = bool(plant_outputs)
    inputs: list[str] = []
    mapped_outputs: list[str] = []
    key_paths: dict[str, str] = {}
    meas_sources, gyro_sources = [], []
    friction_truth: dict[str, str | None] = {}
    for axis in axes:
        m = mapping[axis]
        base = f"plant.mapping.{axis}"
        inputs.append(m["u"])
        key_paths.setdefault(m["u"], f"{base}.u")
        src = [None]
        for key in ("feedback", "rel_rate", "accel", "hull_rate"):
            v = m[key]
            src.append(v)
            if isinstance(v, str):
                mapped_outputs.append(v)
                key_paths.setdefault(v, f"{base}.{key}")
        meas_sources.append(src)
        g = m["gyro"]
        gyro_sources.append(g)
        if isinstance(g, str):
            mapped_outputs.append(g)
            key_paths.setdefault(g, f"{base}.gyro")
        ft = m.get("friction_torque")
        if ft is None:
            default = "friction_torque_el" if axis == "elevation" else "friction_torque_tr"
            ft = default if default in plant_outputs else None
        elif isinstance(ft, str):
            mapped_outputs.append(ft)
            key_paths.setdefault(ft, f"{base}.friction_torque")
        friction_truth[axis] = ft if isinstance(ft, str) else None
    if len(set(inputs)) != len(inputs):
        raise ConfigError("plant.mapping", f"two axes command the same plant input: {inputs}")
    outputs = list(plant_outputs) if has_list else []
    for o in mapped_outputs:
        if o not in outputs:
            outputs.append(o)
    if hasattr(plant, "key_paths"):
        plant.key_paths = key_paths
    plant.configure(inputs, outputs)

    sim = cfg["simulation"]
    rate = sim["rate_hz"]
    h = 1.0 / rate
    n_steps = int(round(sim["stop_time_s"] * rate))
    if n_steps < 1:
        raise ConfigError("simulation.stop_time_s",
                          f"expected at least one controller period ({h:g} s), found "
                          f"{sim['stop_time_s']:g}")

    # events
    events: list[Event] = []
    skipped: list[str] = []
    check = getattr(plant, "check_settable", None)
    src_events = cfg.get("events", [])
    for i, e in enumerate(src_events):
        p = f"events[{i}]"
        step = int(round((e["time_s"] - sim["start_time_s"]) / h))
        if step >= n_steps:
            skipped.append(e.get("name") or e.get("plant") or e.get("controller"))
            continue  # after the stop time: never fires
        if "plant" in e:
            name = e["plant"]
            if name in inputs:
                raise ConfigError(f"{p}.plant", f"{name!r} is the controller's actuator input "
                                  "(set every period by the master); an event cannot set it")
            if check is not None:
                msg = check(name)
                if msg:
                    raise PlantConfigError(f"{p}.plant", msg)
            events.append(Event(step=step, time_s=e["time_s"], kind="plant", target=name,
                                value=e["value"], name=e.get("name"),
                                ramp_steps=int(round(e.get("ramp_s", 0.0) / h))))
        else:
            events.append(Event(step=step, time_s=e["time_s"], kind="controller",
                                target=e["controller"], value=e["value"], name=e.get("name"),
                                axis=e["axis"], option=e["option"]))

    # controller parameters: thesis defaults <- plant start values <- config
    params = {}
    start_value = getattr(plant, "start_value", None)
    fields = C.axis_param_fields()
    defaults_used: dict[str, dict] = {}
    for axis in axes:
        base = C.base_axis_params(axis)
        ov: dict[str, Any] = {}
        if start_value is not None:
            for field_name, var in C.PLANT_DEFAULTS[axis].items():
                v = start_value(var)
                if v is not None and math.isfinite(v):
                    ov[field_name] = float(v)
                    defaults_used.setdefault(axis, {})[field_name] = var
        ov.update(cfg["controller"][axis]["overrides"])
        for k in list(defaults_used.get(axis, {})):
            if k in cfg["controller"][axis]["overrides"]:
                defaults_used[axis].pop(k)
        try:
            params[axis] = dataclasses.replace(base, **ov)
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"controller.{axis}", str(exc)) from None
        assert set(dataclasses.asdict(params[axis])) <= set(fields)

    # commands
    t0 = sim["start_time_s"]
    commands = np.zeros((n_steps, len(axes)))
    for i, axis in enumerate(axes):
        commands[:, i] = make_command(cfg["command"][axis], n_steps, h, t0)

    resolved = json.loads(json.dumps(cfg, default=str))
    resolved["controller"].pop("freeze_gains_at_s", None)  # its events are in the list
    for axis in axes:
        entry = resolved["controller"][axis]
        entry.pop("overrides", None)
        entry.update(C.nest_axis_params(dataclasses.asdict(params[axis])))
        if defaults_used.get(axis):
            entry["from_plant"] = defaults_used[axis]
    for axis, ft in friction_truth.items():
        if ft:
            resolved["plant"]["mapping"][axis]["friction_torque"] = ft
    return Prepared(cfg=cfg, plant=plant, axes=axes, inputs=inputs, outputs=outputs,
                    meas_sources=meas_sources, gyro_sources=gyro_sources,
                    friction_truth=friction_truth, params=params, events=events,
                    commands=commands, n_steps=n_steps, resolved=resolved,
                    skipped_events=skipped)


def make_controller(prep: Prepared):
    import controller

    sim = prep.cfg["simulation"]
    return controller.MultiAxisController({a: prep.params[a] for a in prep.axes},
                                          dt=1.0 / sim["rate_hz"], seed=sim["seed"])


def default_run_dir(cfg: dict, base: Path | None = None) -> Path:
    parent = Path(cfg["simulation"].get("out_dir") or "runs")
    if base is not None and not parent.is_absolute():
        parent = base / parent
    stem = cfg.get("source", {}).get("stem", "run")
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    d = parent / f"{stem}-{stamp}"
    i = 1
    while d.exists():
        d = parent / f"{stem}-{stamp}-{i}"
        i += 1
    return d


def select_columns(names: list[str], patterns: list[str]) -> list[int]:
    """Indices of the columns to record: ``time`` plus names matching any glob pattern."""
    out = []
    for i, n in enumerate(names):
        if n.startswith(("const.", "meas.")):
            continue
        if i == 0 or any(fnmatch.fnmatchcase(n, p) for p in patterns):
            out.append(i)
    return out


@dataclass
class RunOutcome:
    run_dir: Path
    summary: dict
    result: MasterResult
    exit_code: int


def run(cfg: dict, run_dir: Path, *, progress: bool = True, plots: bool | None = None,
        stream=None, controller_obj=None, fast_path: bool = True) -> RunOutcome:
    """Run a resolved scenario into ``run_dir``; returns the summary and the exit code.

    Exit codes as in :mod:`cosim.cli`: 0 completed, 3 plant error (4 safety fault), 130
    interrupted. Config errors are raised before anything is written.
    """
    from cosim.progress import Progress

    stream = stream if stream is not None else sys.stderr
    run_dir = Path(run_dir)
    prep = prepare(cfg, run_dir)  # every check before the run directory is created
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
        ctrl = controller_obj if controller_obj is not None else make_controller(prep)
        sim = cfg["simulation"]
        rec_cfg = cfg["recording"]
        rate = sim["rate_hz"]
        every = rec_cfg["every"]
        master = Master(prep.plant, ctrl, axes=prep.axes, outputs=prep.outputs,
                        inputs=prep.inputs, meas_sources=prep.meas_sources,
                        gyro_sources=prep.gyro_sources, commands=prep.commands, rate_hz=rate,
                        start_time=sim["start_time_s"], events=prep.events,
                        record_every=every)
        master.use_fast_path = fast_path
        cols = select_columns(master.column_names, rec_cfg["signals"])
        master.record_columns = np.asarray(cols, dtype=np.intp)
        master.recorded_names = [master.column_names[i] for i in cols]
        (run_dir / CONFIG_FILE).write_text(dumps_toml(prep.resolved))
        chunk = max(1, int(round(rec_cfg["flush_interval_s"] * rate / every)))
        rec = Recorder(run_dir, master.recorded_names, chunk_rows=chunk,
                       sample_dt=every / rate,
                       meta={"rate_hz": rate, "record_every": every,
                             "axes": prep.axes, "start_time_s": sim["start_time_s"]})
        master.recorder = rec
        master.progress = Progress(sim["start_time_s"], sim["start_time_s"] + prep.n_steps / rate,
                                   stream=stream, enabled=progress,
                                   label=cfg.get("source", {}).get("stem", ""))
    except BaseException:
        prep.close()
        raise
    result = master.run()  # always deactivates and closes the plant
    summary = build_summary(cfg, prep, master, result, run_dir)
    write_summary(run_dir, summary)
    code = 0
    if result.status == "interrupted":
        code = 130
    elif result.status == "failed":
        code = getattr(result.error, "exit_code", 3)
    try:
        do_plots = rec_cfg["plots"] if plots is None else plots
        if progress and (rec_cfg["csv"] or rec_cfg["mat"] or do_plots):
            what = [w for w, on in (("CSV", rec_cfg["csv"]), (".mat", rec_cfg["mat"]),
                                    ("plots", do_plots)) if on]
            stream.write(f"writing {', '.join(what)} ...\n")
            stream.flush()
        if rec_cfg["csv"]:
            export_csv(run_dir)
        if rec_cfg["mat"]:
            export_mat(run_dir)
        if do_plots and result.steps > 1:
            from cosim.plots import plot_run

            summary["plots"] = [p.name for p in plot_run(run_dir)]
            write_summary(run_dir, summary)
    except KeyboardInterrupt:
        code = 130
    return RunOutcome(run_dir=run_dir, summary=summary, result=result, exit_code=code)


def build_summary(cfg: dict, prep: Prepared, master: Master, result: MasterResult,
                  run_dir: Path) -> dict:
    from cosim.recording import read_data
    from cosim.summary import axis_summary

    sim = cfg["simulation"]
    rate = sim["rate_hz"]
    h = 1.0 / rate
    data = read_data(run_dir, mmap=True)
    names = master.recorded_names
    sig = {n: data[:, i] for i, n in enumerate(names)}
    time_col = sig.get("time", np.zeros(0))
    fired = [{"time_s": e.fired_at_s, "kind": e.kind, "target": e.target, "value": e.value,
              "name": e.name} for e in result.events if e.fired_at_s is not None]
    axes = {}
    for i, axis in enumerate(prep.axes):
        err = result.command[:, i] - result.gyro[:, i]
        ft = prep.friction_truth.get(axis)
        axes[axis] = axis_summary(
            axis, err=err, dt=h, t0=sim["start_time_s"], stop=sim["stop_time_s"], signals=sig,
            time=time_col, params=dataclasses.asdict(prep.params[axis]),
            friction_truth=sig.get(f"plant.{ft}") if ft else None,
            metrics_cfg=cfg["metrics"], events=fired)
        axes[axis]["mode"] = cfg["controller"][axis]["mode"]
        axes[axis]["gyro"] = prep.gyro_sources[i]
    wall = result.wall_s
    summary: dict[str, Any] = {
        "status": result.status,
        "error": str(result.error) if result.error is not None else None,
        "error_time_s": getattr(result.error, "time", None),
        "interrupted_by": result.interrupt,
        "config": cfg.get("source", {}).get("file"),
        "title": cfg.get("title"),
        "stop_time_s": sim["stop_time_s"],
        "simulated_s": result.simulated_s,
        "steps": result.steps,
        "rate_hz": rate,
        "seed": sim["seed"],
        "wall_s": wall,
        "real_time_factor": result.simulated_s / wall if wall > 0 else None,
        "timing": result.timing,
        "samples_recorded": int(data.shape[0]),
        "record_every": cfg["recording"]["every"],
        "axes": axes,
        "events": fired,
        "events_after_stop": prep.skipped_events,
        "plant": {},
    }
    plant = prep.plant
    try:
        summary["plant"] = dict(plant.summary()) if hasattr(plant, "summary") else {}
    except Exception as exc:  # noqa: BLE001 - a report hook must not lose the summary
        summary["plant"] = {"summary_error": str(exc)}
    try:
        rep = plant.report() if hasattr(plant, "report") else ""
    except Exception as exc:  # noqa: BLE001
        rep = f"(plant report failed: {exc})"
    summary["plant_report"] = rep or None
    return summary


def validate_only(cfg: dict) -> dict:
    """All checks of :func:`prepare` plus the controller construction; nothing runs."""
    prep = prepare(cfg, None)
    try:
        make_controller(prep)
        return {"axes": prep.axes, "inputs": prep.inputs, "outputs": prep.outputs,
                "steps": prep.n_steps, "events": len(prep.events),
                "plant": getattr(prep.plant, "report", lambda: "")()}
    finally:
        prep.close()


__all__ = ["prepare", "run", "validate_only", "default_run_dir", "PlantError"]
