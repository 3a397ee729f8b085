"""Validation of the ``[hil]`` table of a scenario config.

The cosim config passes the ``[hil]`` table to the board factory unvalidated; everything
is checked here, before a board is opened, so that a wrong channel, scale or rate is
reported with its key path (``hil.channels.feedback_tr.scale``) and nothing has been
written to any output.

Layout (see docs/bench.md for the full reference)::

    [hil]
    board = "virtual"            # virtual | nidaqmx | comedi | labjack
    device = "Dev1"              # backend specific (NI device, /dev/comedi0, LJM identifier)
    overrun_policy = "count"     # count | warn | stop
    overrun_stop_after = 5       # consecutive overruns that stop the run (policy "stop")

    [hil.realtime]               # all optional; each degrades with a warning if not permitted
    sched_fifo_priority = 0      # 1..99 = SCHED_FIFO with that priority, 0 = normal scheduling
    mlockall = false
    cpu_affinity = []            # e.g. [1]
    spin_us = 250                # sleep until deadline - spin_us, then busy-wait
    gc = "freeze"                # freeze | keep

    [hil.safety]
    fault_check = true           # the thesis' FAULT CHECK (5.2)
    fault_threshold = 0.9        # |u| above this ...
    fault_time_s = 2.0           # ... for longer than this -> fault -> safe state

    [hil.channels.feedback_tr]   # one table per channel, the key is the channel's name
    direction = "in"             # in | out | difference
    physical = "ai0"             # the board's channel
    signal = "gyro_tr"           # plant variable it stands for (default: the channel name)
    scale = 0.1745               # in: units per volt; out: volts per unit
    offset = 0.0                 # in: units at 0 V; out: volts at 0 units
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from cosim import validation
from cosim.errors import ConfigError

__all__ = [
    "BOARDS", "OVERRUN_POLICIES", "GC_MODES", "DIRECTIONS", "DEFAULT_DEVICES",
    "RealtimeConfig", "SafetyConfig", "ChannelConfig", "BenchConfig", "parse_bench_config",
]

BOARDS = ("virtual", "nidaqmx", "comedi", "labjack")
OVERRUN_POLICIES = ("count", "warn", "stop")
GC_MODES = ("freeze", "keep")
DIRECTIONS = ("in", "out", "difference")


# The bench's tables are checked with the scenario config's own helpers (cosim.validation), so
# key paths, did-you-mean hints and messages read the same in every section of a config.


def _pair(table: dict, key: str, path: str, default: tuple[float, float] | None):
    """``[min, max]``: two finite numbers, min below max."""
    p = validation.join_path(path, key)
    if key not in table:
        return default
    value = table[key]
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        raise ConfigError(p, f"expected [min, max], found {value!r}")
    lo, hi = float(value[0]), float(value[1])
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
        raise ConfigError(p, f"expected finite min < max, found {value!r}")
    return lo, hi


# ----------------------------------------------------------------------------- schema


@dataclass(frozen=True)
class RealtimeConfig:
    """Real-time options of the loop (each degrades with a warning when not permitted)."""

    sched_fifo_priority: int = 0
    mlockall: bool = False
    cpu_affinity: tuple[int, ...] = ()
    spin_us: float = 250.0
    gc: str = "freeze"


@dataclass(frozen=True)
class SafetyConfig:
    """The bench's safety functions (thesis 5.2, FAULT CHECK)."""

    fault_check: bool = True
    fault_threshold: float = 0.9
    fault_time_s: float = 2.0


@dataclass(frozen=True)
class ChannelConfig:
    """One analog channel, in engineering units on the plant side and volts on the board side.

    Inputs: ``value = scale * volts + offset``. Outputs: ``volts = scale * value + offset``.
    """

    name: str
    direction: str  # "in" | "out" | "difference"
    signal: str
    physical: str = ""
    scale: float = 1.0
    offset: float = 0.0
    volt_range: tuple[float, float] = (-10.0, 10.0)
    # inputs: plausible engineering range (sanity), outputs: clamp limits
    limits: tuple[float, float] | None = None
    stuck_time_s: float = 0.5
    # outputs
    slew_per_s: float = math.inf
    safe_value: float = 0.0
    # difference channels
    of: tuple[str, str] = ("", "")

    def to_engineering(self, volts: float) -> float:
        return self.scale * volts + self.offset

    def to_volts(self, value: float) -> float:
        return self.scale * value + self.offset

    def plausible_range(self) -> tuple[float, float]:
        """An input's sensor-sanity range: ``range`` when given, else what the converter reads
        short of saturation (a saturated converter is not a measurement)."""
        if self.limits is not None:
            return self.limits
        v_lo, v_hi = self.volt_range
        margin = 1e-4 * (v_hi - v_lo)
        lo, hi = sorted((self.to_engineering(v_lo + margin), self.to_engineering(v_hi - margin)))
        return lo, hi

    @property
    def path(self) -> str:
        return f"hil.channels.{self.name}"


@dataclass(frozen=True)
class BenchConfig:
    """The validated ``[hil]`` table."""

    board: str
    device: str
    rate_hz: float
    channels: tuple[ChannelConfig, ...]
    overrun_policy: str = "count"
    overrun_stop_after: int = 5
    realtime: RealtimeConfig = field(default_factory=RealtimeConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    #: backend-specific table (``[hil.virtual]``, ``[hil.nidaqmx]``, ...), validated by the backend
    backend: dict[str, Any] = field(default_factory=dict)
    path: str = "hil"

    @property
    def inputs(self) -> tuple[ChannelConfig, ...]:
        """Analog inputs of the board (plant outputs)."""
        return tuple(c for c in self.channels if c.direction == "in")

    @property
    def outputs(self) -> tuple[ChannelConfig, ...]:
        """Analog outputs of the board (plant inputs)."""
        return tuple(c for c in self.channels if c.direction == "out")

    @property
    def differences(self) -> tuple[ChannelConfig, ...]:
        return tuple(c for c in self.channels if c.direction == "difference")

    def board_id(self) -> str:
        """A name for this board used by the fault latch."""
        dev = "".join(ch if ch.isalnum() else "_" for ch in self.device).strip("_") or "default"
        return f"{self.board}-{dev}"


_TOP_KEYS = (
    "board",
    "device",
    "overrun_policy",
    "overrun_stop_after",
    "realtime",
    "safety",
    "channels",
    *BOARDS,
)
_RT_KEYS = ("sched_fifo_priority", "mlockall", "cpu_affinity", "spin_us", "gc")
_SAFETY_KEYS = ("fault_check", "fault_threshold", "fault_time_s")
_IN_KEYS = (
    "direction", "physical", "signal", "scale", "offset", "volt_range", "range", "stuck_time_s",
)
_OUT_KEYS = (
    "direction", "physical", "signal", "scale", "offset", "volt_range", "min", "max",
    "slew_per_s", "safe",
)
_DIFF_KEYS = ("direction", "signal", "of")

DEFAULT_DEVICES = {"virtual": "local", "nidaqmx": "Dev1", "comedi": "/dev/comedi0",
                   "labjack": "ANY"}


def _channel(name: str, channels: dict, path: str) -> ChannelConfig:
    table = validation.get_table(channels, name, path, required=True)
    p = validation.join_path(path, name)
    direction = validation.get_str(table, "direction", p, choices=DIRECTIONS)
    signal = validation.get_str(table, "signal", p, name)
    if direction == "difference":
        validation.check_keys(table, _DIFF_KEYS, p)
        of = table.get("of")
        if (
            not isinstance(of, list)
            or len(of) != 2
            or not all(isinstance(x, str) for x in of)
        ):
            raise ConfigError(f"{p}.of", f"expected two channel names [a, b] (a - b), found "
                                         f"{of!r}")
        return ChannelConfig(name=name, direction=direction, signal=signal, of=(of[0], of[1]))
    validation.check_keys(table, _IN_KEYS if direction == "in" else _OUT_KEYS, p)
    physical = validation.get_str(table, "physical", p)
    if not physical:
        raise ConfigError(f"{p}.physical", "expected the board's channel (e.g. 'ai0'), found ''")
    scale = validation.get_number(table, "scale", p, nonzero=True)
    offset = validation.get_number(table, "offset", p, 0.0)
    volt_range = _pair(table, "volt_range", p, (-10.0, 10.0))
    if direction == "in":
        limits = _pair(table, "range", p, None)
        stuck = validation.get_number(table, "stuck_time_s", p, 0.5, minimum=0.0)
        return ChannelConfig(
            name=name, direction=direction, signal=signal, physical=physical, scale=scale,
            offset=offset, volt_range=volt_range, limits=limits, stuck_time_s=stuck,
        )
    # output: engineering limits default to what the volt range allows
    v_lo, v_hi = volt_range
    e1, e2 = (v_lo - offset) / scale, (v_hi - offset) / scale
    lo = validation.get_number(table, "min", p, min(e1, e2))
    hi = validation.get_number(table, "max", p, max(e1, e2))
    if lo >= hi:
        raise ConfigError(f"{p}.min", f"expected a value below max ({hi:g}), found {lo:g}")
    for key, val in (("min", lo), ("max", hi)):
        volts = scale * val + offset
        if not v_lo - 1e-9 <= volts <= v_hi + 1e-9:
            raise ConfigError(
                f"{p}.{key}",
                f"expected a value inside volt_range [{v_lo:g}, {v_hi:g}] V (scale {scale:g} "
                f"V per unit, offset {offset:g} V), found {val:g}, which maps to {volts:g} V",
            )
    slew = validation.get_number(table, "slew_per_s", p, math.inf, minimum=0.0, exclusive_min=True)
    safe = validation.get_number(table, "safe", p, 0.0)
    if not lo <= safe <= hi:
        raise ConfigError(f"{p}.safe", f"expected a value inside [min, max] = [{lo:g}, {hi:g}], "
                                       f"found {safe:g}")
    return ChannelConfig(
        name=name, direction=direction, signal=signal, physical=physical, scale=scale,
        offset=offset, volt_range=volt_range, limits=(lo, hi), slew_per_s=slew, safe_value=safe,
    )


def parse_bench_config(section: dict, *, path: str = "hil", rate_hz: float = 1000.0,
                       board: str | None = None) -> BenchConfig:
    """Validate a ``[hil]`` table; raise :class:`ConfigError` naming the key path.

    Parameters
    ----------
    section : dict
        The raw ``[hil]`` table.
    path : str
        Key path of the table in the config (for error messages).
    rate_hz : float
        The loop rate (``simulation.rate_hz``).
    board : str, optional
        The board the factory expects; ``hil.board`` must agree when given.
    """
    if not isinstance(section, dict):
        raise ConfigError(path, f"expected a table, found {validation.type_name(section)}")
    validation.check_keys(section, _TOP_KEYS, path)
    name = validation.get_str(section, "board", path,
                              validation.MISSING if board is None else board, BOARDS)
    if board is not None and name != board:
        raise ConfigError(f"{path}.board", f"{name!r} given to the {board!r} board factory")
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, int | float) or not (
        math.isfinite(rate_hz) and rate_hz > 0
    ):
        raise ConfigError("simulation.rate_hz", f"expected a rate > 0, found {rate_hz!r}")
    device = validation.get_str(section, "device", path, DEFAULT_DEVICES[name])
    policy = validation.get_str(section, "overrun_policy", path, "count", OVERRUN_POLICIES)
    stop_after = validation.get_number(section, "overrun_stop_after", path, 5, minimum=1,
                                       maximum=10**9, integer=True)

    rt = validation.get_table(section, "realtime", path)
    rp = f"{path}.realtime"
    validation.check_keys(rt, _RT_KEYS, rp)
    aff = rt.get("cpu_affinity", [])
    if not isinstance(aff, list) or not all(
        isinstance(c, int) and not isinstance(c, bool) and c >= 0 for c in aff
    ):
        raise ConfigError(f"{rp}.cpu_affinity", f"expected a list of CPU numbers, found "
                                                f"{aff!r}")
    period_us = 1e6 / rate_hz
    realtime = RealtimeConfig(
        sched_fifo_priority=validation.get_number(rt, "sched_fifo_priority", rp, 0, minimum=0,
                                                  maximum=99, integer=True),
        mlockall=validation.get_bool(rt, "mlockall", rp, False),
        cpu_affinity=tuple(aff),
        spin_us=validation.get_number(rt, "spin_us", rp, min(250.0, 0.5 * period_us),
                                      minimum=0.0, maximum=period_us),
        gc=validation.get_str(rt, "gc", rp, "freeze", GC_MODES),
    )

    sf = validation.get_table(section, "safety", path)
    sp = f"{path}.safety"
    validation.check_keys(sf, _SAFETY_KEYS, sp)
    safety = SafetyConfig(
        fault_check=validation.get_bool(sf, "fault_check", sp, True),
        fault_threshold=validation.get_number(sf, "fault_threshold", sp, 0.9, minimum=0.0,
                                              exclusive_min=True),
        fault_time_s=validation.get_number(sf, "fault_time_s", sp, 2.0, minimum=0.0,
                                           exclusive_min=True, maximum=3600.0),
    )

    ch = section.get("channels")
    if not isinstance(ch, dict) or not ch:
        raise ConfigError(f"{path}.channels", "expected at least one [hil.channels.<name>] table")
    channels = tuple(_channel(k, ch, f"{path}.channels") for k in ch)
    seen_signal: dict[str, str] = {}
    seen_phys: dict[tuple[str, str], str] = {}
    for c in channels:
        p = f"{path}.channels.{c.name}"
        other = seen_signal.get(c.signal)
        if other is not None:
            raise ConfigError(f"{p}.signal", f"signal {c.signal!r} is also given by channel "
                                             f"{other!r}")
        seen_signal[c.signal] = c.name
        if c.direction in ("in", "out"):
            key = (c.direction, c.physical)
            if key in seen_phys:
                raise ConfigError(f"{p}.physical", f"{c.physical!r} is also used by channel "
                                                   f"{seen_phys[key]!r}")
            seen_phys[key] = c.name
    inputs = {c.name for c in channels if c.direction == "in"}
    for c in channels:
        if c.direction == "difference":
            for n in c.of:
                if n not in inputs:
                    hint = validation.did_you_mean(n, sorted(inputs))
                    raise ConfigError(f"{path}.channels.{c.name}.of",
                                      f"{n!r} is not an input channel{hint}")
    if not any(c.direction == "out" for c in channels):
        raise ConfigError(f"{path}.channels", "no output channel (direction = \"out\")")

    backend = validation.get_table(section, name, path)
    for other in BOARDS:
        if other != name and other in section:
            raise ConfigError(f"{path}.{other}", f"table for board {other!r}, but hil.board is "
                                                 f"{name!r}")
    return BenchConfig(
        board=name, device=device, rate_hz=float(rate_hz), channels=channels,
        overrun_policy=policy, overrun_stop_after=stop_after, realtime=realtime, safety=safety,
        backend=dict(backend), path=path,
    )
