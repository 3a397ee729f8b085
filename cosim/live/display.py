"""What the page plots, from a run's resolved config and its column names.

Both kinds of source (a live run, a run directory) give raw columns named as in the run
directory (``time``, ``plant.<variable>``, ``<axis>.command``, ``<axis>.<signal>``) plus the
integrated error ``ierr.<axis>`` (rad) when they have it. :class:`DisplayModel` turns them into
the page's series (``<axis>:<what>``), each with its unit and plot group, and lists the
controller options the page may set with their types and starting values.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Series", "GROUPS", "DisplayModel", "tap", "run_axis_params"]

RAD2DEG = 180.0 / math.pi

#: plot groups: key, title, unit
GROUPS = (
    ("rate", "rate command and feedback gyro", "deg/s"),
    ("ierr", "integrated stabilization error", "mrad"),
    ("u", "actuator command", "-"),
    ("gains", "PID gains", "1/(rad/s)"),
    ("friction", "friction estimate vs truth", "command units"),
    ("ident", "identifier error", "-"),
)
#: groups shown when the page opens
DEFAULT_GROUPS = ("rate", "ierr", "u", "gains")


@dataclass(frozen=True)
class Series:
    """One plotted quantity of one axis."""

    key: str  # "<axis>:<what>"
    label: str
    unit: str
    group: str
    axis: str
    column: str  # raw column it is computed from
    gain: float = 1.0
    offset: float = 0.0


def tap(entry: Any) -> tuple[str | None, float, float]:
    """A resolved ``[plant.mapping.<axis>]`` entry: (variable or None, gain, offset)."""
    if isinstance(entry, str):
        return entry, 1.0, 0.0
    if isinstance(entry, dict) and isinstance(entry.get("name"), str):
        return entry["name"], float(entry.get("gain", 1.0)), float(entry.get("offset", 0.0))
    return None, 1.0, 0.0


def run_axis_params(cfg: dict, axis: str, given: dict | None = None):
    """The controller parameters of ``axis`` as the run used them (``AxisParams``).

    ``given`` (field -> value, from the running controller) wins; else the resolved config is
    read with the config's own parser, and, should that refuse it (a config written by another
    version), field by field, keeping the defaults of what does not fit.
    """
    from cosim import axis_params
    from cosim.errors import ConfigError

    base = axis_params.base_axis_params(axis)
    names = {f.name for f in dataclasses.fields(base)}
    if given is None:
        table = (cfg.get("controller") or {}).get(axis) or {}
        try:
            return dataclasses.replace(base, **axis_params.parse_axis_params(
                table, axis, f"controller.{axis}"))
        except (ConfigError, ValueError, TypeError):
            given = {k: v for k, v in table.items() if k in names}
            for block, sub in table.items():
                if isinstance(sub, dict):
                    given.update({f"{block}_{k}": v for k, v in sub.items()
                                  if f"{block}_{k}" in names})
    p = base
    for k, v in given.items():
        if k in names:
            try:
                p = dataclasses.replace(p, **{k: tuple(v) if isinstance(v, list) else v})
            except (ValueError, TypeError):
                pass
    return p


class DisplayModel:
    """The series, groups and settable options of one run.

    Parameters
    ----------
    cfg : dict
        The run's resolved config (``config.resolved.toml``).
    names : list of str
        The raw columns the source provides.
    params : dict, optional
        Axis -> the running controller's parameters (field -> value).
    """

    def __init__(self, cfg: dict, names: list[str], params: dict | None = None):
        self.cfg = cfg
        self.names = list(names)
        have = set(names)
        self.axes = list(cfg.get("axes") or [a for a in ("elevation", "traverse")
                                              if f"{a}.command" in have])
        self.series: dict[str, Series] = {}
        mapping = (cfg.get("plant") or {}).get("mapping") or {}
        self.params = {a: run_axis_params(cfg, a, (params or {}).get(a)) for a in self.axes}
        for a in self.axes:
            m = mapping.get(a) or {}
            tmax = float(getattr(self.params[a], "torque_max_nm", 0.0) or 0.0)
            gyro, gg, go = tap(m.get("gyro"))
            truth, tg, to = tap(m.get("friction_torque"))
            self._add(a, "command", "rate command", "deg/s", "rate", f"{a}.command", RAD2DEG)
            if gyro is not None:
                self._add(a, "gyro", "feedback gyro", "deg/s", "rate", f"plant.{gyro}",
                          gg * RAD2DEG, go * RAD2DEG)
            self._add(a, "ierr", "integrated error", "mrad", "ierr", f"ierr.{a}", 1e3)
            self._add(a, "u", "actuator command", "-", "u", f"{a}.u")
            for g in ("kp", "ki", "kd"):
                self._add(a, g, g.upper()[0] + g[1:], "1/(rad/s)", "gains", f"{a}.{g}")
            self._add(a, "friction_estimate", "friction estimate", "-", "friction",
                      f"{a}.friction_estimate")
            if truth is not None and tmax > 0:
                self._add(a, "friction_truth", "true friction / torque_max", "-", "friction",
                          f"plant.{truth}", tg / tmax, to / tmax)
            self._add(a, "ident_error", "identifier error", "-", "ident", f"{a}.ident_error")
        self.raw = [n for n in names if n != "time" and not n.startswith("ierr.")]

    def _add(self, axis: str, what: str, label: str, unit: str, group: str, column: str,
             gain: float = 1.0, offset: float = 0.0) -> None:
        if column in self.names:
            key = f"{axis}:{what}"
            self.series[key] = Series(key, f"{axis} {label}", unit, group, axis, column,
                                      gain, offset)

    def valid(self, key: str) -> bool:
        """Whether ``key`` is a series or a raw column (``raw:<name>``)."""
        return key in self.series or (key.startswith("raw:") and key[4:] in self.raw)

    def column_of(self, key: str) -> tuple[str, float, float]:
        if key in self.series:
            s = self.series[key]
            return s.column, s.gain, s.offset
        return key[4:], 1.0, 0.0

    def compute(self, key: str, block: np.ndarray, index: dict[str, int]) -> np.ndarray:
        """The values of series ``key`` for the rows of ``block`` (columns as ``index``)."""
        col, g, o = self.column_of(key)
        x = block[:, index[col]]
        return x * g + o if (g != 1.0 or o != 0.0) else x

    def options(self) -> dict[str, list[dict]]:
        """Per axis the options the page may set: name, kind (switch or number), value."""
        from cosim.axis_params import controller_options

        out = {}
        for a in self.axes:
            p = self.params[a]
            rows = []
            for name in controller_options():
                v = getattr(p, name, None)
                if isinstance(v, bool):
                    rows.append({"name": name, "kind": "switch", "value": v})
                elif isinstance(v, int | float):
                    rows.append({"name": name, "kind": "number", "value": float(v)})
            out[a] = rows
        return out

    def meta(self) -> dict:
        """The page's description of this run's plots."""
        groups = []
        for key, title, unit in GROUPS:
            members = [s.key for s in self.series.values() if s.group == key]
            if members:
                groups.append({"key": key, "title": title, "unit": unit, "series": members,
                               "shown": key in DEFAULT_GROUPS})
        return {"axes": self.axes, "groups": groups,
                "series": {k: {"label": s.label, "unit": s.unit, "axis": s.axis}
                           for k, s in self.series.items()},
                "raw": self.raw, "options": self.options()}
