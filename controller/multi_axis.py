"""Multi-axis controller: Python step wrapper, options, snapshot/restore, supervisor hook.

All numerics are compiled (:mod:`controller.step` and the block modules); one compiled call
steps every axis. The state of all axes is one float64 buffer laid out by
:mod:`controller.layout` (so :meth:`MultiAxisController.snapshot` is an array copy);
:attr:`MultiAxisController.state` gives named views into it for inspection.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Mapping

import numpy as np

from .estimators import rls_init
from .layout import (
    FIELD_NAMES,
    FRICTION_BASIS,
    G_SUPN,
    INPUT_NAMES,
    S_EU,
    S_FGU,
    S_IREADY,
    S_KD,
    S_KI,
    S_KP,
    S_UPID,
    field_offsets,
    param_row,
    signal_names_for,
)
from .params import AxisParams
from .step import step_all

__all__ = ["INPUT_NAMES", "OPTION_NAMES", "MultiAxisController", "TwoAxisController"]

#: options that :meth:`MultiAxisController.set_option` accepts mid-run
OPTION_NAMES = (
    "tuner_enabled", "tuner_train", "ident_enabled", "ident_train", "emulator_enabled",
    "friction_enabled", "friction_train", "ff_enabled", "ff_gain", "unbalance_enabled",
    "supervisor_enabled", "pid_kp", "pid_ki", "pid_kd", "tuner_eta", "tuner_alpha",
    "tuner_threshold", "ident_eta", "friction_eta", "friction_gain", "sign_dydu",
    "tuner_kp_min", "tuner_kp_max", "tuner_ki_min", "tuner_ki_max", "tuner_kd_min",
    "tuner_kd_max", "pid_filter_enabled", "pid_filter_b0", "pid_filter_b1", "pid_filter_b2",
    "pid_filter_a1", "pid_filter_a2", "friction_guard_hold",
)


class MultiAxisController:
    """The controller of Figure 3.1 for any number of axes, stepped by one compiled call.

    Parameters
    ----------
    axes : dict[str, AxisParams]
        Axis name -> parameters, in the order of the rows of ``meas`` in :meth:`step`.
    dt : float
        Control period in seconds.
    seed : int
        Seed of the initial network weights (uniform in the ranges of Tables 7 and 9).
    """

    def __init__(self, axes: Mapping[str, AxisParams], dt: float, seed: int = 0):
        if not axes:
            raise ValueError("MultiAxisController: at least one axis is required")
        if not dt > 0:
            raise ValueError(f"MultiAxisController: dt must be > 0, got {dt!r}")
        for name, p in axes.items():
            if not isinstance(p, AxisParams):
                raise TypeError(f"MultiAxisController: axis {name!r} needs AxisParams, "
                                f"got {type(p).__name__}")
        self.dt = float(dt)
        self.seed = int(seed)
        self.axis_names: tuple[str, ...] = tuple(axes)
        self.params: dict[str, AxisParams] = dict(axes)
        naxes = len(self.axis_names)

        offsets, pos = field_offsets([self.params[a] for a in self.axis_names])
        self._offsets = offsets
        self._buf = np.zeros(pos, dtype=np.float64)
        self._params = np.stack([param_row(self.params[a], self.dt) for a in self.axis_names])
        self.signal_names: dict[str, tuple[str, ...]] = {
            a: signal_names_for(self.params[a]) for a in self.axis_names}
        nsig = max(len(s) for s in self.signal_names.values())
        self._sig = np.zeros((naxes, nsig), dtype=np.float64)
        self.signals: list[np.ndarray] = [
            self._sig[i, :len(self.signal_names[a])] for i, a in enumerate(self.axis_names)]
        self.gain_scale = np.ones(naxes, dtype=np.float64)
        self._u = np.zeros(naxes, dtype=np.float64)
        self.state: dict[str, dict[str, np.ndarray]] = {
            a: {name: self._buf[offsets[i, f]:offsets[i, f + 1]]
                for f, name in enumerate(FIELD_NAMES)}
            for i, a in enumerate(self.axis_names)}
        self._init_state()
        self._initial = self._buf.copy()
        self._supervisors: list = [None] * naxes
        self._sup_count = np.zeros(naxes, dtype=np.int64)
        self._nstep = 0
        self._sup_any = False
        self._configure_supervisors()

    # ------------------------------------------------------------------------------------
    def _init_state(self) -> None:
        self._buf[:] = 0.0
        for i, a in enumerate(self.axis_names):
            p = self.params[a]
            st = self.state[a]
            rng = np.random.default_rng([self.seed, i])
            t = p.tuner_init_range
            for name in ("t_w1", "t_b1", "t_w2", "t_b2"):
                st[name][:] = rng.uniform(-t, t, st[name].size)
            fr = p.friction_init_range
            for name in ("f_w1", "f_b1", "f_w2", "f_b2"):
                st[name][:] = rng.uniform(-fr, fr, st[name].size)
            if p.ident_algorithm == "rls":
                rls_init(st["i_p"], p.ident_order, p.ident_rls_p0, p.ident_rls_p0_high)
            if p.friction_estimator == "rls":
                self.restart_friction_curve(a)
            sc = st["scalars"]
            sc[S_KP], sc[S_KI], sc[S_KD] = (p.tuner_kp_min, p.tuner_ki_min, p.tuner_kd_min) \
                if p.tuner_enabled else (p.pid_kp, p.pid_ki, p.pid_kd)

    def _configure_supervisors(self) -> None:
        naxes = len(self.axis_names)
        self._sup_period = np.ones(naxes, dtype=np.int64)
        self._sup_phase = np.zeros(naxes, dtype=np.int64)
        for i, a in enumerate(self.axis_names):
            p = self.params[a]
            self._sup_period[i] = max(1, int(round(1.0 / (p.supervisor_rate_hz * self.dt))))
            # axis i starts its checks i/naxes of a period later: the axes' slices do not
            # fall into the same steps
            self._sup_phase[i] = (i * int(self._sup_period[i])) // naxes
            if p.supervisor_enabled and self._supervisors[i] is None:
                from controller.supervisor import GainSupervisor

                self._supervisors[i] = GainSupervisor(p, self.dt)
        self._sup_any = any(self.params[a].supervisor_enabled for a in self.axis_names)

    def _axis_index(self, axis: str | int) -> int:
        if isinstance(axis, int):
            if not 0 <= axis < len(self.axis_names):
                raise IndexError(f"axis index {axis} out of range 0..{len(self.axis_names) - 1}")
            return axis
        try:
            return self.axis_names.index(axis)
        except ValueError:
            raise KeyError(f"unknown axis {axis!r}; axes are {self.axis_names}") from None

    # ------------------------------------------------------------------------------------
    def step(self, meas: np.ndarray) -> np.ndarray:
        """One control period for all axes.

        Parameters
        ----------
        meas : ndarray, shape (naxes, 5), float64
            Rows in axis order, columns :data:`INPUT_NAMES`.

        Returns
        -------
        ndarray, shape (naxes,)
            Actuator commands in [pid_u_min, pid_u_max] (never NaN). ``self.signals[i]``
            holds the step's internal signals of axis ``i``.
        """
        step_all(self._buf, self._offsets, self._params, meas, self.gain_scale, self._u,
                   self._sig)
        self._nstep += 1
        if self._sup_any:
            self._run_supervisors()
        return self._u.copy()

    def _run_supervisors(self) -> None:
        """The gain supervisor hook, amortised over the steps of a check period.

        At the first step of each period (axis ``i`` of ``n`` offset by ``i/n`` of a period,
        so that the axes' checks do not overlap) a check of the axis' current gains and model
        is started (one still running from the previous period is finished first); every step
        then runs one bounded slice (:meth:`GainSupervisor.work`) while the check is in
        progress, and the factor goes into ``gain_scale`` when it completes. A supervisor
        without ``start``/``work`` is called synchronously (``check``) at the period.
        """
        for i, a in enumerate(self.axis_names):
            sup = self._supervisors[i]
            if sup is None or not self.params[a].supervisor_enabled:
                continue
            amortised = hasattr(sup, "start")
            if (self._nstep - 1 - self._sup_phase[i]) % self._sup_period[i] == 0:
                if not amortised:
                    self._apply_scale(i, sup.check(*self._supervisor_inputs(i)))
                    continue
                if sup.in_progress:  # longer than a period: finish it before the next one
                    s = sup.work()
                    while s is None:
                        s = sup.work()
                    self._apply_scale(i, s)
                sup.start(*self._supervisor_inputs(i))
            if amortised and sup.in_progress:
                s = sup.work()
                if s is not None:
                    self._apply_scale(i, s)

    def _supervisor_inputs(self, i: int) -> tuple:
        a = self.axis_names[i]
        sc = self.state[a]["scalars"]
        r = self.params[a].ident_order
        w = self.state[a]["i_w"]
        return (float(sc[S_KP]), float(sc[S_KI]), float(sc[S_KD]),
                w[:r + 1].copy(), w[r + 1:2 * r + 1].copy(), bool(sc[S_IREADY] > 0.5))

    def _apply_scale(self, i: int, scale) -> None:
        scale = float(scale)
        if not np.isfinite(scale) or scale <= 0.0:
            scale = self.gain_scale[i]  # ignore an invalid answer, keep the last scale
        scale = min(scale, 1.0)
        if scale < 1.0:
            self._sup_count[i] += 1
        self.gain_scale[i] = scale
        self.signals[i][G_SUPN] = self._sup_count[i]

    def _cancel_supervisor_checks(self, only_disabled: bool = False) -> None:
        for i, a in enumerate(self.axis_names):
            sup = self._supervisors[i]
            if sup is not None and hasattr(sup, "cancel") and (
                    not only_disabled or not self.params[a].supervisor_enabled):
                sup.cancel()

    # ------------------------------------------------------------------------------------
    def set_option(self, axis: str | int, name: str, value) -> None:
        """Change an option of one axis mid-run (events); see :data:`OPTION_NAMES`."""
        i = self._axis_index(axis)
        a = self.axis_names[i]
        if name not in OPTION_NAMES:
            raise KeyError(f"set_option: unknown option {name!r} for axis {a!r}; "
                           f"options are {', '.join(OPTION_NAMES)}")
        p = dataclasses.replace(self.params[a], **{name: type(getattr(self.params[a], name))(
            value)})
        self.params[a] = p
        self._params[i] = param_row(p, self.dt)
        if name == "tuner_enabled" and not p.tuner_enabled:
            sc = self.state[a]["scalars"]
            sc[S_KP], sc[S_KI], sc[S_KD] = p.pid_kp, p.pid_ki, p.pid_kd
        if name.startswith("pid_filter_"):
            # bumpless: the section's states as if the PID's output had always been this, and
            # those of its copies in the emulator and the guard as if theirs had
            b0, b1, b2 = p.pid_filter_b0, p.pid_filter_b1, p.pid_filter_b2
            for f, s in (("p_f", S_UPID), ("e_pf", S_EU), ("g_pf", S_FGU)):
                x = float(self.state[a]["scalars"][s])
                y = x * (b0 + b1 + b2) / (1.0 + p.pid_filter_a1 + p.pid_filter_a2)
                if self.state[a][f].size:
                    self.state[a][f][:] = (y - b0 * x, b2 * x - p.pid_filter_a2 * y)
        if name == "supervisor_enabled":
            if not p.supervisor_enabled:
                self.gain_scale[i] = 1.0
            self._configure_supervisors()
            self._cancel_supervisor_checks(only_disabled=True)

    def restart_friction_curve(self, axis: str | int) -> None:
        """The 'rls' friction curve of one axis forgets how sure it is: its covariance back to
        ``friction_rls_p0 I``, its weights kept as the new fit's prior (docs/controller.md,
        reading 22). The network (``friction_estimator = "network"``) has nothing to restart."""
        i = self._axis_index(axis)
        a = self.axis_names[i]
        p = self.params[a]
        if p.friction_estimator != "rls":
            raise ValueError(f"restart_friction_curve: axis {a!r} has friction_estimator "
                             f"{p.friction_estimator!r}; only the 'rls' curve has a covariance")
        rp = self.state[a]["f_rp"]
        rp[:] = 0.0
        rp[:: FRICTION_BASIS + 1] = p.friction_rls_p0

    def reset(self) -> None:
        """Back to the state right after construction (same seed, same initial weights)."""
        self._buf[:] = self._initial
        self._sig[:] = 0.0
        self.gain_scale[:] = 1.0
        self._u[:] = 0.0
        self._sup_count[:] = 0
        self._nstep = 0
        self._cancel_supervisor_checks()

    def snapshot(self) -> dict:
        """Picklable copy of the whole state (weights, histories, momenta, options)."""
        return {
            "axis_names": self.axis_names,
            "buf": self._buf.copy(),
            "params": dict(self.params),
            "gain_scale": self.gain_scale.copy(),
            "sig": self._sig.copy(),
            "u": self._u.copy(),
            "nstep": self._nstep,
            "sup_count": self._sup_count.copy(),
            "supervisors": copy.deepcopy(self._supervisors),
        }

    def restore(self, snap: dict) -> None:
        """Restore a :meth:`snapshot` taken from a controller of the same structure.

        A gain-supervisor check that was in progress at the snapshot continues from where it
        was (the supervisors are part of the snapshot), so a restored run repeats the
        original one step for step.
        """
        if tuple(snap["axis_names"]) != self.axis_names or snap["buf"].shape != self._buf.shape:
            raise ValueError("restore: snapshot is of a controller with different axes/sizes")
        self._buf[:] = snap["buf"]
        for i, a in enumerate(self.axis_names):
            self.params[a] = snap["params"][a]
            self._params[i] = param_row(self.params[a], self.dt)
        self.gain_scale[:] = snap["gain_scale"]
        self._sig[:] = snap["sig"]
        self._u[:] = snap["u"]
        self._nstep = int(snap["nstep"])
        self._sup_count[:] = snap["sup_count"]
        self._supervisors = copy.deepcopy(snap["supervisors"])
        self._configure_supervisors()

    def signal(self, axis: str | int, name: str) -> float:
        """Current value of one signal (convenience; use ``signals`` in loops)."""
        i = self._axis_index(axis)
        return float(self.signals[i][self.signal_names[self.axis_names[i]].index(name)])


class TwoAxisController(MultiAxisController):
    """Elevation + traverse with the thesis defaults of Tables 7-9 (axes in that order)."""

    def __init__(self, dt: float = 1e-3, seed: int = 0, elevation: AxisParams | None = None,
                 traverse: AxisParams | None = None):
        super().__init__({"elevation": elevation or AxisParams.elevation(),
                          "traverse": traverse or AxisParams.traverse()}, dt=dt, seed=seed)
