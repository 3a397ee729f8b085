"""The monitors a run has besides the live page: the model-based loop designer of the axes
that ask for one (cosim/loop_designer.py) and the freeze timer (cosim/freeze_timer.py), grouped
into the master's one monitor slot."""

from __future__ import annotations

from cosim.errors import ConfigError
from cosim.scenario_spec import Scenario

__all__ = ["with_monitors"]


def with_monitors(sc: Scenario, params: dict, monitor=None):
    """``monitor`` (the live page, or None) plus the loop designer and the freeze timer
    (``[controller] freeze_after_friction_s``) where the scenario asks for them; ``params`` are
    the axes' :class:`controller.AxisParams`. None when there is none."""
    from cosim.loop_designer import MonitorGroup

    extra = [_designer(sc, params)]
    if sc.freeze_after_friction_s is not None:
        from cosim.freeze_timer import FreezeTimer

        extra.append(FreezeTimer(sc.freeze_after_friction_s, scope=sc.freeze_scope))
    members = [m for m in (monitor, *extra) if m is not None]
    return None if not members else members[0] if len(members) == 1 else MonitorGroup(*members)


def _designer(sc: Scenario, params: dict):
    """The model-based loop designer of the axes that ask for one (None for none)."""
    axes = {a.name: a.design for a in sc.axes if a.design is not None}
    if not axes:
        return None
    from cosim.loop_designer import DesignSettings, LoopDesigner

    for name in axes:
        if not params[name].ident_enabled:
            raise ConfigError(f"controller.{name}.design.enabled", "the loop design needs the "
                              "identifier's model: expected ident.enabled = true")
    settings = {a: DesignSettings(**{k: tuple(v) if k == "kinds" else v for k, v in d.items()})
                for a, d in axes.items()}
    return LoopDesigner(settings, latency_s=sc.design_latency_s)
