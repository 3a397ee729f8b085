"""From a typed scenario to a finished run directory.

:func:`prepare` builds and checks everything before anything moves: the plant (FMU or board,
through :func:`cosim.plant.load_plant`), every mapped signal (``plant.configure`` reports missing
variables and wrong causalities/types with the closest names, under the key that asked for
them), the event targets, the controller parameters (defaults from the plant's start values:
``max_torque_*_nm``, ``gun_mass_kg``, ``gun_cog_m``, unless the config sets them), the commands
and the recording columns. :func:`run` then drives the :class:`cosim.master.Master` and writes
the summary, the exports and the plots, also after Ctrl-C/SIGTERM and after a plant error.
"""

from __future__ import annotations

import dataclasses
import math
import signal
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim import axis_params
from cosim.command import DEG, command_series
from cosim.errors import ConfigError, PlantConfigError, PlantError
from cosim.events import Event
from cosim.frame import Wiring
from cosim.interrupts import StopSignals
from cosim.master import Master, MasterResult
from cosim.monitors import with_monitors
from cosim.plant import Plant, load_plant
from cosim.recording import CONFIG_FILE, Recorder, clear_run, export_all, write_text_atomic
from cosim.run_dir import select_columns
from cosim.scenario_spec import MappedSignal, Scenario
from cosim.tomlio import dumps_toml
from cosim.units import conversion, describe

__all__ = ["Prepared", "RunOutcome", "prepare", "make_controller", "run", "validate_only",
           "block_report", "mapping_report", "in_controller_units", "probe_in_child"]


@dataclass
class Prepared:
    """Everything a run needs, checked; the plant is configured but not active."""

    scenario: Scenario
    plant: Plant
    wiring: Wiring
    params: dict[str, Any]  # axis -> AxisParams
    events: list[Event]
    commands: np.ndarray
    friction_truth: dict[str, MappedSignal | None]
    resolved: dict = field(default_factory=dict)
    skipped_events: list = field(default_factory=list)  # after the stop time
    from_plant: dict[str, dict] = field(default_factory=dict)  # axis -> field -> variable

    @property
    def axes(self) -> list[str]:
        return list(self.wiring.axes)

    @property
    def n_steps(self) -> int:
        return self.commands.shape[0]

    def close(self) -> None:
        try:
            self.plant.deactivate()
        finally:
            self.plant.close()


def make_plant(sc: Scenario, out_dir: Path | None) -> Plant:
    sim = sc.simulation
    return load_plant(sc.plant.kind, sc.plant.section, path=sc.plant.path, rate_hz=sim.rate_hz,
                      seed=sim.seed, out_dir=out_dir)


def prepare(sc: Scenario, out_dir: Path | None = None) -> Prepared:
    """Build plant, controller parameters, commands and events; check all before running.

    The plant is configured (FMU instantiated, parameters set) but not activated; on any error
    it is closed again before the error propagates.
    """
    try:
        plant = make_plant(sc, out_dir)
    except PlantError as exc:  # found before the first step: the user's plant or its table
        raise PlantConfigError(sc.plant.path, str(exc)) from None
    try:
        return _prepare(sc, plant)
    except BaseException as exc:
        try:
            plant.deactivate()
        finally:
            plant.close()
        if isinstance(exc, PlantError):
            raise PlantConfigError(sc.plant.path, str(exc)) from None
        raise


def _wiring(sc: Scenario, plant: Plant) -> tuple[Wiring, dict[str, str], dict]:
    """The plant signals of every axis, the key path that asked for each, the friction truth."""
    outputs = list(plant.output_names)
    key_paths: dict[str, str] = {}
    mapped: list[str] = []
    friction: dict[str, MappedSignal | None] = {}
    for axis in sc.axis_names:
        m = sc.plant.mapping[axis]
        key_paths.setdefault(m.u.name, m.u.path)
        for e in (*m.measured(), m.gyro):
            if e.name is not None:
                mapped.append(e.name)
                key_paths.setdefault(e.name, e.path)
        ft = m.friction_torque
        if ft is None:  # the built-in plant's truth, when the plant has it
            default = "friction_torque_el" if axis == "elevation" else "friction_torque_tr"
            ft = MappedSignal("friction_torque", f"plant.mapping.{axis}.friction_torque",
                              name=default) if default in outputs else None
        elif ft.name is not None:
            mapped.append(ft.name)
            key_paths.setdefault(ft.name, ft.path)
        friction[axis] = ft if ft is not None and ft.name is not None else None
    inputs = [sc.plant.mapping[a].u for a in sc.axis_names]
    names = [u.name for u in inputs]
    if len(set(names)) != len(names):
        raise ConfigError("plant.mapping", f"two axes command the same plant input: {names}")
    for o in mapped:
        if o not in outputs:
            outputs.append(o)
    in_si = {}
    wiring = Wiring(
        axes=tuple(sc.axis_names), inputs=tuple(names), outputs=tuple(outputs),
        measured=tuple(tuple(in_controller_units(e, plant, in_si) for e in
                             sc.plant.mapping[a].measured()) for a in sc.axis_names),
        gyro=tuple(in_controller_units(sc.plant.mapping[a].gyro, plant, in_si)
                   for a in sc.axis_names),
        actuator=tuple(in_controller_units(u, plant, in_si) for u in inputs))
    friction = {a: in_controller_units(f, plant, in_si) if f is not None else None
                for a, f in friction.items()}
    return wiring, key_paths, friction


def in_controller_units(e: MappedSignal, plant: Plant, seen: dict | None = None
                        ) -> MappedSignal:
    """``e`` with the plant's declared unit folded into its gain and offset.

    Measurements: ``controller = gain * (factor * value + offset_si) + offset``. The actuator
    input: the mapping's gain and offset give the plant's value in SI units, which the declared
    unit turns into the plant's own: ``value = (gain * u + offset - offset_si) / factor``.
    """
    if e.name is None:
        return e
    try:
        unit = plant.unit(e.name)
        if e.role == "u":
            f, o = (unit.factor, unit.offset) if unit is not None else (1.0, 0.0)
            if (f, o) == (1.0, 0.0):
                return e
            return dataclasses.replace(e, gain=e.gain / f, offset=(e.offset - o) / f)
        f, o = conversion(e.role, unit)
    except ValueError as exc:
        raise PlantConfigError(e.path, f"{e.name!r}: {exc}") from None
    if (f, o) == (1.0, 0.0):
        return e
    return dataclasses.replace(e, gain=e.gain * f, offset=e.gain * o + e.offset)


def mapping_report(prep: Prepared) -> list[str]:
    """Per mapped signal: the plant variable, its unit, and the conversion the run applies."""
    lines = []
    w = prep.wiring
    for i, axis in enumerate(w.axes):
        taps = [w.actuator[i], *w.measured[i], w.gyro[i]]
        if prep.friction_truth.get(axis) is not None:
            taps.append(prep.friction_truth[axis])
        for t in taps:
            if t.name is None:
                lines.append(f"{axis}.{t.role:<16} constant {t.constant:g}")
                continue
            lines.append(f"{axis}." + describe(t.role, t.name, prep.plant.unit(t.name), t.gain,
                                               t.offset))
    return lines


def _events(sc: Scenario, plant: Plant, inputs: list[str]) -> tuple[list[Event], list[str]]:
    sim = sc.simulation
    events: list[Event] = []
    skipped: list[str] = []
    for e in sc.events:
        # after the stop time (also a time too large to count in periods): never fires
        if e.time_s - sim.start_time_s >= sim.stop_time_s or sim.step_of(e.time_s) >= sim.n_steps:
            skipped.append(e.name or e.target)
            continue
        step = sim.step_of(e.time_s)
        if e.kind == "plant":
            if e.target in inputs:
                raise ConfigError(f"{e.path}.plant", f"{e.target!r} is the controller's actuator "
                                  "input (set every period by the master); an event cannot set "
                                  "it")
            msg = plant.check_settable(e.target)
            if msg:
                raise PlantConfigError(f"{e.path}.plant", msg)
            msg = plant.check_value(e.target, e.value)
            if msg:
                raise PlantConfigError(f"{e.path}.value", msg)
        events.append(Event(step=step, time_s=e.time_s, kind=e.kind, target=e.target,
                            value=e.value, name=e.name, axis=e.axis, option=e.option,
                            ramp_steps=int(round(e.ramp_s * sim.rate_hz))))
    return events, skipped


def _params(sc: Scenario, plant: Plant) -> tuple[dict[str, Any], dict[str, dict]]:
    """Controller parameters per axis: thesis defaults <- plant start values <- config."""
    params, from_plant = {}, {}
    for ax in sc.axes:
        ov: dict[str, Any] = {}
        used: dict[str, str] = {}
        for field_name, var in axis_params.PLANT_DEFAULTS[ax.name].items():
            if field_name in ax.overrides:
                continue
            v = plant.start_value(var)
            if v is not None and math.isfinite(v):
                ov[field_name] = float(v)
                used[field_name] = var
        ov.update(ax.overrides)
        params[ax.name] = axis_params.axis_params(ax.name, ov, ax.path)
        if used:
            from_plant[ax.name] = used
    return params, from_plant


def _prepare(sc: Scenario, plant: Plant) -> Prepared:
    wiring, key_paths, friction = _wiring(sc, plant)
    plant.configure(list(wiring.inputs), list(wiring.outputs), key_paths)
    sim = sc.simulation
    events, skipped = _events(sc, plant, list(wiring.inputs))
    params, from_plant = _params(sc, plant)
    commands = np.zeros((sim.n_steps, len(sc.axes)))
    for i, axis in enumerate(sc.axis_names):
        commands[:, i] = command_series(sc.commands[axis], sim.n_steps, sim.h, sim.start_time_s)
    prep = Prepared(scenario=sc, plant=plant, wiring=wiring, params=params, events=events,
                    commands=commands, friction_truth=friction, skipped_events=skipped,
                    from_plant=from_plant)
    prep.resolved = _resolved(prep)
    return prep


def _resolved(prep: Prepared) -> dict:
    """The resolved config: the scenario with every controller parameter as used."""
    sc = prep.scenario
    out = sc.resolved()
    for axis in sc.axis_names:
        entry = out["controller"][axis]
        entry.update(axis_params.nest_axis_params(dataclasses.asdict(prep.params[axis])))
        if prep.from_plant.get(axis):
            entry["from_plant"] = prep.from_plant[axis]
    for axis, ft in prep.friction_truth.items():
        if ft is not None:
            out["plant"]["mapping"][axis]["friction_torque"] = ft.resolved()
    return out


def block_report(prep: Prepared) -> list[str]:
    """Per axis, which controller blocks are on, and which of those came from defaults."""
    lines = []
    for ax in prep.scenario.axes:
        p = prep.params[ax.name]
        parts = []
        for block in ("tuner", "ident", "emulator", "friction", "ff", "supervisor",
                      "unbalance"):
            on = getattr(p, f"{block}_enabled")
            how = "set" if f"{block}_enabled" in ax.overrides else "default"
            parts.append(f"{block} {'on' if on else 'off'} ({how})")
        lines.append(f"{ax.name}: {', '.join(parts)}")
    return lines


def make_controller(prep: Prepared):
    import controller

    sim = prep.scenario.simulation
    return controller.MultiAxisController({a: prep.params[a] for a in prep.axes},
                                          dt=sim.h, seed=sim.seed)


def make_master(prep: Prepared, ctrl, monitor=None) -> Master:
    sc = prep.scenario
    sim = sc.simulation
    monitor = with_monitors(prep.scenario, prep.params, monitor)
    return Master(prep.plant, ctrl, prep.wiring, prep.commands, rate_hz=sim.rate_hz,
                  start_time=sim.start_time_s, events=prep.events,
                  record_every=sc.recording.every, monitor=monitor,
                  rate_limits=[sc.commands[a].rate_limit_dps2 * DEG for a in prep.axes])


@dataclass
class RunOutcome:
    run_dir: Path
    summary: dict
    result: MasterResult
    exit_code: int


def run(sc: Scenario, run_dir: Path, *, progress: bool = True, plots: bool | None = None,
        stream=None, controller_obj=None, fast_path: bool = True, monitor=None,
        replace: bool = False) -> RunOutcome:
    """Run a scenario into ``run_dir``; returns the summary and the exit code.

    ``replace`` removes a previous run's files from ``run_dir``, once every check has passed.

    Exit codes as in :mod:`cosim.cli`: 0 completed, 3 plant error (4 safety fault), 130
    interrupted. Config errors are raised before anything is written.
    """
    from cosim.progress import Progress
    from cosim.summary import run_summary

    stream = stream if stream is not None else sys.stderr
    run_dir = Path(run_dir)
    prep = prepare(sc, run_dir)  # every check before the run directory is created
    rec_spec, sim = sc.recording, sc.simulation
    try:
        ctrl = controller_obj if controller_obj is not None else make_controller(prep)
        master = make_master(prep, ctrl, monitor)
        master.use_fast_path = fast_path
        master.select(select_columns(master.column_names, rec_spec.signals))
        if replace:
            clear_run(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        write_text_atomic(run_dir / CONFIG_FILE, dumps_toml(prep.resolved))
        chunk = max(1, int(round(rec_spec.flush_interval_s * sim.rate_hz / rec_spec.every)))
        rec = Recorder(run_dir, master.recorded_names, chunk_rows=chunk,
                       sample_dt=rec_spec.every / sim.rate_hz,
                       meta={"rate_hz": sim.rate_hz, "record_every": rec_spec.every,
                             "axes": prep.axes, "start_time_s": sim.start_time_s})
        master.attach(rec, Progress(sim.start_time_s, sim.start_time_s + prep.n_steps * sim.h,
                                    stream=stream, enabled=progress, label=sc.source.stem))
    except BaseException:
        prep.close()
        raise
    result = master.run()  # always deactivates and closes the plant
    summary = run_summary(prep, master, result, run_dir)
    do_plots = (rec_spec.plots if plots is None else plots) and result.steps > 1

    def interrupted(signum, _frame):  # SIGTERM too ends the exports as Ctrl-C does
        summary["interrupted_by"] = summary.get("interrupted_by") or signal.Signals(signum).name
        raise KeyboardInterrupt

    with StopSignals(interrupted):
        summary = export_all(run_dir, summary, csv=rec_spec.csv, mat=rec_spec.mat,
                             plots=do_plots, stream=stream if progress else None)
    code = 0
    if summary["status"] == "interrupted":
        code = 130
    elif result.status == "failed":
        code = getattr(result.error, "exit_code", 3)
    elif summary["status"] == "failed":  # an export failed
        code = 1
    return RunOutcome(run_dir=run_dir, summary=summary, result=result, exit_code=code)


def probe_in_child(sc: Scenario) -> None:
    """Load and configure an FMU plant in a child process first, so that a binary that crashes
    on load is a config error naming the FMU, never a crash of this process."""
    if sc.plant.kind != "fmu":
        return  # boards open their devices; the virtual board's plant is a child already
    from cosim.probe import probe_plant

    outs, ins, paths = [], [], {}
    for m in sc.plant.mapping.values():
        ins.append(m.u.name)
        for e in (*m.measured(), m.gyro):
            if e.name is not None and e.name not in outs:
                outs.append(e.name)
                paths.setdefault(e.name, e.path)
        paths.setdefault(m.u.name, m.u.path)
    sim = sc.simulation
    err = probe_plant("fmu", sc.plant.section, path=sc.plant.path, rate_hz=sim.rate_hz,
                      seed=sim.seed, inputs=ins, outputs=outs, key_paths=paths)
    if err is not None:
        raise err


def validate_only(sc: Scenario) -> dict:
    """All checks of :func:`prepare` plus the controller and the recording columns; the plant
    is loaded in a child process first (:func:`probe_in_child`)."""
    probe_in_child(sc)
    prep = prepare(sc, None)
    try:
        master = make_master(prep, make_controller(prep))
        select_columns(master.column_names, sc.recording.signals)
        return {"axes": prep.axes, "inputs": list(prep.wiring.inputs),
                "outputs": list(prep.wiring.outputs), "steps": prep.n_steps,
                "events": len(prep.events), "plant": prep.plant.report(),
                "blocks": block_report(prep), "mapping": mapping_report(prep)}
    finally:
        prep.close()
