"""The scenario as typed objects: parsed once by :mod:`cosim.config`, read by everything after.

Each object carries the key path it came from (``path``), so a check made later (by the plant,
the scenario builder, the live page) names the key the user wrote. :meth:`Scenario.resolved`
gives the scenario back as a TOML-ready dict with every default filled in (the run directory's
``config.resolved.toml``, which :func:`cosim.config.load` reads again to repeat a run).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "Simulation", "MappedSignal", "AxisMapping", "PlantSpec", "AxisSpec", "CommandSpec",
    "EventSpec", "RecordingSpec", "MetricsWindow", "MetricsSpec", "Source", "Scenario",
]


@dataclass(frozen=True)
class Simulation:
    """``[simulation]``: time base and seed."""

    stop_time_s: float
    rate_hz: float = 1000.0
    seed: int = 0
    out_dir: str | None = None
    start_time_s: float = 0.0
    path: str = "simulation"

    @property
    def h(self) -> float:
        """Controller period (s)."""
        return 1.0 / self.rate_hz

    @property
    def n_steps(self) -> int:
        """Periods in the run."""
        return int(round(self.stop_time_s * self.rate_hz))

    def step_of(self, time_s: float) -> int:
        """Index of the period that starts at ``time_s``."""
        return int(round((time_s - self.start_time_s) * self.rate_hz))


@dataclass(frozen=True)
class MappedSignal:
    """One ``[plant.mapping.<axis>]`` entry: a plant variable (or a constant) and its scaling.

    The controller sees ``gain * plant_value + offset`` (for the actuator input ``u`` the plant
    gets ``gain * u + offset``).
    """

    role: str  # u, feedback, gyro, rel_rate, accel, hull_rate, friction_torque
    path: str
    name: str | None = None  # plant variable
    constant: float | None = None  # when no variable is mapped
    gain: float = 1.0
    offset: float = 0.0
    explicit: bool = False  # written in the config (else a default)

    @property
    def source(self) -> str | float:
        """The variable name, or the constant."""
        return self.name if self.name is not None else float(self.constant or 0.0)

    def resolved(self) -> Any:
        if self.name is None:
            return float(self.constant or 0.0)
        if self.gain == 1.0 and self.offset == 0.0:
            return self.name
        return {"name": self.name, "gain": self.gain, "offset": self.offset}


@dataclass(frozen=True)
class AxisMapping:
    """The plant signals of one axis."""

    axis: str
    u: MappedSignal
    feedback: MappedSignal
    gyro: MappedSignal
    rel_rate: MappedSignal
    accel: MappedSignal
    hull_rate: MappedSignal
    friction_torque: MappedSignal | None = None  # truth for the summary, optional

    #: controller measurement inputs after ``command``, in ``controller.INPUT_NAMES`` order
    MEASURED = ("feedback", "rel_rate", "accel", "hull_rate")

    def measured(self) -> list[MappedSignal]:
        return [getattr(self, k) for k in self.MEASURED]

    def entries(self) -> list[MappedSignal]:
        out = [self.u, *self.measured(), self.gyro]
        return out + ([self.friction_torque] if self.friction_torque is not None else [])


@dataclass(frozen=True)
class PlantSpec:
    """``[plant]`` (or ``[hil]`` for a bench): what the plant factory gets, and the mapping."""

    kind: str
    section: dict  # the plant's own table, validated by its factory
    path: str  # "plant" or "hil"
    mapping: dict[str, AxisMapping] = field(default_factory=dict)

    @property
    def parameters(self) -> dict:
        return dict(self.section.get("parameters", {}) or {})


@dataclass(frozen=True)
class AxisSpec:
    """``[controller.<axis>]``: mode and the controller parameters the config sets."""

    name: str
    mode: str = "stab"
    enabled: bool = True
    overrides: dict = field(default_factory=dict)  # AxisParams field -> value, as set
    path: str = ""
    #: ``[controller.<axis>.design]``: model-based loop design (cosim.loop_designer), or None
    design: dict | None = None


@dataclass(frozen=True)
class CommandSpec:
    """``[command.<axis>]``: the command generator of thesis 5.2."""

    axis: str
    shape: str = "zero"
    amplitude_dps: float = 0.0
    offset_dps: float = 0.0
    frequency_hz: float = 0.1
    phase_deg: float = 0.0
    duty: float = 0.5
    start_s: float = 0.0
    stop_s: float | None = None
    rate_limit_dps2: float = 240.0
    path: str = ""

    def resolved(self) -> dict:
        keys = ("shape", "amplitude_dps", "offset_dps", "frequency_hz", "phase_deg", "duty",
                "start_s", "stop_s", "rate_limit_dps2")
        return {k: getattr(self, k) for k in keys}


@dataclass(frozen=True)
class EventSpec:
    """One ``[[events]]`` entry.

    ``kind`` is ``plant`` (an input or tunable parameter), ``controller`` (``<axis>.<option>``)
    or ``command`` (the rate command of an axis, deg/s, through the rate limiter).
    """

    time_s: float
    kind: str
    target: str
    value: Any
    path: str = ""
    name: str | None = None
    ramp_s: float = 0.0
    axis: str | None = None
    option: str | None = None

    def resolved(self) -> dict:
        d: dict[str, Any] = {"time_s": self.time_s, self.kind: self.target, "value": self.value}
        if self.ramp_s:
            d["ramp_s"] = self.ramp_s
        if self.name is not None:
            d["name"] = self.name
        return d


@dataclass(frozen=True)
class RecordingSpec:
    """``[recording]``."""

    every: int = 1
    flush_interval_s: float = 1.0
    csv: bool = True
    mat: bool = True
    plots: bool = True
    signals: tuple[str, ...] = ("*",)
    path: str = "recording"


@dataclass(frozen=True)
class MetricsWindow:
    """One extra accuracy window of ``[[metrics.windows]]``, in simulated seconds."""

    name: str  # its key in the summary's windows
    start_s: float
    stop_s: float  # > start_s


@dataclass(frozen=True)
class MetricsSpec:
    """``[metrics]``: accuracy windows."""

    windows: tuple[MetricsWindow, ...] = ()
    last_fraction: float = 0.25
    settle_s: float = 0.0
    #: ``[metrics.sliding]``: (length_s, step_s) of windows slid over the whole run, or None
    sliding: tuple[float, float] | None = None

    def resolved(self) -> dict:
        out = {"windows": [vars(w) for w in self.windows], "last_fraction": self.last_fraction,
               "settle_s": self.settle_s}
        if self.sliding is not None:
            out["sliding"] = {"length_s": self.sliding[0], "step_s": self.sliding[1]}
        return out


@dataclass(frozen=True)
class Source:
    """Where the scenario came from."""

    file: str | None = None
    stem: str = "run"
    overrides: tuple[str, ...] = ()
    base_dir: Path | None = None


@dataclass(frozen=True)
class Scenario:
    """A validated scenario."""

    simulation: Simulation
    plant: PlantSpec
    axes: tuple[AxisSpec, ...]  # the enabled axes, in controller order
    commands: dict[str, CommandSpec]
    events: tuple[EventSpec, ...]  # sorted by time (stable)
    recording: RecordingSpec = RecordingSpec()
    metrics: MetricsSpec = MetricsSpec()
    title: str | None = None
    description: str | None = None
    bench: dict | None = None  # the [hil] table when the plant is a board
    disabled_axes: tuple[AxisSpec, ...] = ()
    source: Source = Source()
    #: ``[controller] design_latency_s``: hand designs over exactly this long after they start
    design_latency_s: float | None = None
    #: ``[controller] freeze_after_friction_s``: freeze each axis whole this long after its
    #: friction compensator starts (cosim.freeze_timer)
    freeze_after_friction_s: float | None = None
    #: ``[controller] freeze_scope``: "axis" (everything it learns) or "friction" (only the
    #: compensation: the freeze_friction event)
    freeze_scope: str = "axis"

    @property
    def axis_names(self) -> list[str]:
        return [a.name for a in self.axes]

    def axis(self, name: str) -> AxisSpec:
        return next(a for a in self.axes if a.name == name)

    def resolved(self) -> dict:
        """The scenario as a dict of TOML tables, every default filled in (controller parameters
        are filled in by the scenario builder, which knows the plant's values)."""
        out: dict[str, Any] = {}
        if self.title is not None:
            out["title"] = self.title
        if self.description is not None:
            out["description"] = self.description
        sim = self.simulation
        out["simulation"] = {"stop_time_s": sim.stop_time_s, "rate_hz": sim.rate_hz,
                             "seed": sim.seed, "out_dir": sim.out_dir,
                             "start_time_s": sim.start_time_s}
        plant = {k: v for k, v in self.plant.section.items() if k != "mapping"}
        if self.bench is None:
            plant.setdefault("kind", self.plant.kind)
        plant["mapping"] = {
            axis: {e.role: e.resolved() for e in m.entries()}
            for axis, m in self.plant.mapping.items()
        }
        out["plant"] = plant
        if self.bench is not None:
            out["hil"] = dict(self.bench)
        ctrl: dict[str, Any] = {}
        for a in (*self.axes, *self.disabled_axes):
            ctrl[a.name] = {"enabled": a.enabled, "mode": a.mode}
            if a.design is not None:
                ctrl[a.name]["design"] = {"enabled": True, **a.design}
        for key in ("design_latency_s", "freeze_after_friction_s"):
            if getattr(self, key) is not None:
                ctrl[key] = getattr(self, key)
        if self.freeze_after_friction_s is not None:
            ctrl["freeze_scope"] = self.freeze_scope
        out["controller"] = ctrl
        out["command"] = {axis: c.resolved() for axis, c in self.commands.items()}
        out["events"] = [e.resolved() for e in self.events]
        r = self.recording
        out["recording"] = {"every": r.every, "flush_interval_s": r.flush_interval_s,
                            "csv": r.csv, "mat": r.mat, "plots": r.plots,
                            "signals": list(r.signals)}
        out["metrics"] = self.metrics.resolved()
        out["axes"] = self.axis_names  # read back by cosim.recording.load_run
        return out
