"""Redesign of the PID from the identified model during a run, as a master monitor.

:class:`LoopDesigner` implements :class:`cosim.master.Monitor`: every ``period_s`` of simulated
time it takes a copy of each designed axis' controller signals at a period boundary; when the
identifier is ready (``ident_ready``) it builds the ARX model from the recorded ``arx_a*`` /
``arx_b*`` signals (:func:`cosim.analysis.linear.arx_tf`, one sample of delay, output scale
``ident_y_scale``) and runs :func:`cosim.loop_design.design_pid` in a worker thread. The loop
never waits: the result is handed back at the first boundary after the worker has finished, as
controller events (``origin = "design"``) -- only when the design meets its constraints and
differs from the values in force by more than ``min_change``. With ``tuner_ranges = "thesis"``
they are ``pid_kp``, ``pid_ki``, ``pid_kd`` and ``tuner_enabled = False``; with ``"design"``
the tuner's ranges ``tuner_<g>_min/max`` (the design's box around its gains, in an order that
keeps each minimum below its maximum) and ``tuner_enabled = True``, and the tuner adapts inside
them. With ``filters`` the section on the PID output follows (``pid_filter_enabled = False``,
the five coefficients, then ``pid_filter_enabled``). With ``supervisor_enabled`` the
controller's gain supervisor still scales the handed-over gains. With ``friction_on_handover``
the first hand-over ends with ``friction_enabled = True``; with ``friction_restart_on_handover``
it carries a ``friction_restart`` (the 'rls' curve's covariance back to its start). With
``judge_s`` a redesign is handed over only when it is predicted better on the rate error the
loop in force had over the last ``judge_s`` (sampled at each check,
:func:`cosim.loop_design.predicted_ratio`). With ``hold_models`` a redesign meets its
constraints on the models of the last ``hold_models`` hand-overs as well.

:class:`MonitorGroup` forwards the protocol to several monitors (the live page and the
designer), each at its own ``every``.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cosim.analysis.linear import arx_tf, dc_gain
from cosim.axis_params import FRICTION_RESTART
from cosim.events import Event
from cosim.loop_design import Design, Uncertainty, design_pid, predicted_ratio
from cosim.loop_filter import IDENTITY

__all__ = ["TUNER_RANGES", "DesignSettings", "LoopDesigner", "MonitorGroup", "model_problem"]

#: ``tuner_ranges`` choices: switch the tuner off and hand over the gains ("thesis" keeps the
#: tuner's own ranges for when it is switched back on), or keep it on inside the design's box
TUNER_RANGES = ("thesis", "design")
_GAINS = ("kp", "ki", "kd")
_FILTER_COEFFS = ("pid_filter_b0", "pid_filter_b1", "pid_filter_b2", "pid_filter_a1",
                  "pid_filter_a2")


@dataclass(frozen=True)
class DesignSettings:
    """One axis' design settings (the scenario's ``[controller.<axis>.design]`` table)."""

    rate_hz: float = 0.5  # how often to redesign
    # the constraints, met on every corner of the uncertainty
    gm_min_db: float = 6.0
    pm_min_deg: float = 45.0
    ms_max: float = 2.0
    gain_uncertainty: float = 0.3  # the model's gain times (1 +- this)
    extra_delay: int = 1  # and up to this many more samples of delay
    kinds: tuple[str, ...] = ("PI", "PID")  # PID only where it is 0.5 dB better
    min_change: float = 0.1  # hand over only when a gain changes by more than this fraction
    # skip a model with a pole outside radius 1 + this; 2e-3, not the supervisor's 1e-3: the
    # traverse's LuGre 25 % model sits at 1.0010-1.0011 (an integrator within the estimate's
    # noise), and every design is checked for closed-loop stability on each corner anyway
    model_pole_tol: float = 2e-3
    n_grid: int = 9  # search grid points per gain
    n_omega: int = 300  # frequency points
    tuner_ranges: str = "thesis"  # "design": the tuner adapts inside a box around the design
    tuner_box: float = 0.25  # the design holds on every corner of gains x (1 +- this)
    max_hf_gain: float = math.inf  # bound on the controller's gain at Nyquist (gyro noise)
    # the PI's corner Ki / (Kp dt) at least this (or a tenth of the bandwidth): without a floor
    # a redesign on a compensated plant took Ki to its bound and the gun drifted
    ki_corner_min_hz: float = 2.0
    filters: tuple[str, ...] = ()  # "notch", "lead": a filter on the PID output, where it pays
    filter_min_gain_db: float = 0.5  # kept only when the objective improves by this much
    # switch the friction compensator on with the first hand-over: it then starts on the loop
    # it will work with, not on the soft one before (docs/controller.md, reading 17)
    friction_on_handover: bool = False
    # the 'rls' friction curve restarts its covariance at the first hand-over: it then fits
    # the design's loop, not what it learned in the soft one (docs/controller.md, reading 22)
    friction_restart_on_handover: bool = False
    # judge a redesign on the loop's rate error over this long before handing it over (0: off):
    # only a design predicted better there is (cosim.loop_design.predicted_ratio)
    judge_s: float = 0.0
    # a redesign must also meet its constraints on the models of the last this many
    # hand-overs (0: off): on a plant that sticks and slides, the model drifts with the share
    # of sticking, and the loop keeps its margins on the models it was handed over on
    # (docs/controller.md, reading 23)
    hold_models: int = 0

    def __post_init__(self):
        for name in ("kinds", "filters"):  # a config's arrays arrive as lists
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if self.tuner_ranges not in TUNER_RANGES:
            raise ValueError(f"DesignSettings: tuner_ranges must be one of {TUNER_RANGES}, "
                             f"got {self.tuner_ranges!r}")


class LoopDesigner:
    """Monitor that redesigns the PID of some axes from their identified models.

    Parameters
    ----------
    axes : dict[str, DesignSettings]
        Axis name -> settings; axes of the run not named here are left alone.
    check_s : float
        Simulated time between two looks for a finished design (the monitor's ``every``).
    latency_s : float, optional
        None (default): a design is handed over at the first check after it finished, which
        depends on the wall clock (a simulation far faster than real time sees a lag of many
        simulated seconds). A number: exactly at the first check ``latency_s`` after the
        design started, waiting there for the worker if it is still running -- reproducible
        runs offline; it blocks, so not for real-time plants.
    """

    def __init__(self, axes: dict[str, DesignSettings], *, check_s: float = 0.05,
                 latency_s: float | None = None):
        if not axes:
            raise ValueError("LoopDesigner: no axis to design")
        for a, s in axes.items():
            if not s.rate_hz > 0:
                raise ValueError(f"LoopDesigner: {a}: rate_hz must be > 0, got {s.rate_hz!r}")
        self.settings = dict(axes)
        self.check_s = float(check_s)
        self.latency_s = latency_s
        self.every = 1
        self.designs: list[tuple[float, str, Design]] = []  # (time started, axis, design)
        self.skipped: list[tuple[float, str, str]] = []  # (time, axis, why)
        self.handed: list[Event] = []
        self._thread: threading.Thread | None = None
        self._result: tuple | None = None
        self._lock = threading.Lock()

    # -- Monitor protocol -----------------------------------------------------------------

    def start(self, master) -> None:
        """Signal indices and parameters of the designed axes; the period in master steps."""
        self.every = max(1, int(round(self.check_s * master.rate_hz)))
        self.dt = master.h
        self._axes = []
        for a, s in self.settings.items():
            if a not in master.axes:
                raise ValueError(f"LoopDesigner: unknown axis {a!r}; axes are {master.axes}")
            ai = master.axes.index(a)
            names = master.signal_names[ai]
            p = master.controller.params[a]
            r = p.ident_order
            ia = [names.index(f"arx_a{i}") for i in range(r + 1)]
            ib = [names.index(f"arx_b{i}") for i in range(1, r + 1)]
            self._axes.append({
                "axis": a, "ai": ai, "s": s, "ia": ia, "ib": ib,
                "ready": names.index("ident_ready"),
                "err": names.index("error") if s.judge_s > 0 else None,
                # the rate error at each check, over the last judge_s (only when judging)
                "hist": deque(maxlen=max(1, int(round(s.judge_s / (self.every * self.dt)))))
                if s.judge_s > 0 else None,
                "filter": IDENTITY, "friction_on": False,
                "gains": [names.index(g) for g in ("kp", "ki", "kd")],
                "y_scale": p.ident_y_scale, "unit": p.pid_gain_unit,
                "ranges": {g: (getattr(p, f"tuner_{g}_min"), getattr(p, f"tuner_{g}_max"))
                           for g in _GAINS},
                "period": max(1, int(round(1.0 / (s.rate_hz * master.h)))), "next": 0,
                "current": None, "last": None, "held": deque(maxlen=s.hold_models)})
        self._queue: list[dict] = []
        self._frozen = master.applier.frozen  # axes frozen by a ``freeze`` event

    def exchange(self, k: int, t: float, frame: np.ndarray, signals: np.ndarray) -> Sequence:
        """Hand over a finished design; start the next due one (copies only, never waits)."""
        out: list[Event] = []
        if self.latency_s is not None and self._thread is not None:
            if t < self._started + self.latency_s:
                return out
            self._thread.join()
        with self._lock:
            res, self._result = self._result, None
        if res is not None:
            out = self._handover(k, t, *res)
        for ax in self._axes:
            if ax["err"] is not None:
                ax["hist"].append(float(signals[ax["ai"]][ax["err"]]))
            if k >= ax["next"] and ax["axis"] not in self._frozen:
                ax["next"] = k + ax["period"]
                row = signals[ax["ai"]]
                if row[ax["ready"]] > 0.5:  # the newest model replaces a waiting one
                    self._queue = [q for q in self._queue if q["ax"] is not ax]
                    self._queue.append({"ax": ax, "t": t, "a": row[ax["ia"]].copy(),
                                        "b": row[ax["ib"]].copy(), "also": tuple(ax["held"]),
                                        "gains": row[ax["gains"]] * ax["unit"],
                                        "err": np.array(ax["hist"] or ())})
        if self._queue and (self._thread is None or not self._thread.is_alive()):
            job = self._queue.pop(0)
            self._thread = threading.Thread(target=self._work, args=(job,), daemon=True,
                                            name=f"loop-design-{job['ax']['axis']}")
            self._started = t
            self._thread.start()
        return out

    def finish(self, result) -> None:
        """Let a running design end (it is not handed over: the run is over)."""
        if self._thread is not None:
            self._thread.join(timeout=30.0)

    def close(self) -> None:
        self.finish(None)

    # -- work -----------------------------------------------------------------------------

    def _work(self, job: dict) -> None:
        ax, s = job["ax"], job["ax"]["s"]
        try:
            G = arx_tf(job["a"], job["b"], self.dt, delay=1, gain=ax["y_scale"])
            why = model_problem(G, s.model_pole_tol)
            d = None
            if why is None:
                last = ax["last"]
                d = design_pid(G, self.dt, gm_min_db=s.gm_min_db, pm_min_deg=s.pm_min_deg,
                               ms_max=s.ms_max, kinds=s.kinds, n_grid=s.n_grid,
                               n_omega=s.n_omega,
                               uncertainty=Uncertainty(s.gain_uncertainty, s.extra_delay),
                               start=last,
                               max_hf_gain=s.max_hf_gain, filters=s.filters,
                               filter_min_gain_db=s.filter_min_gain_db,
                               tuner_box=s.tuner_box if s.tuner_ranges == "design" else 0.0,
                               ki_corner_min_hz=s.ki_corner_min_hz, also=job["also"])
                job["G"] = G
            if d is not None and d.met and s.judge_s > 0 and ax["current"] is not None:
                # a redesign (not the first design) on the error of the loop in force
                job["ratio"] = r = predicted_ratio(
                    G, job["gains"], d.gains, job["err"], self.every * self.dt,
                    filt_cur=ax["filter"], filt_new=d.filter)
                if not r < 1.0:  # NaN (too little error recorded) hands nothing over either
                    d, why = None, f"not better on the loop's error (predicted x{r:.3g})"
        except Exception as exc:  # noqa: BLE001 - a failed design is skipped, the run goes on
            d, why = None, f"design failed: {exc}"
        with self._lock:
            self._result = (job, d, why)

    def _handover(self, k: int, t: float, job: dict, d: Design | None, why) -> list[Event]:
        ax = job["ax"]
        a = ax["axis"]
        if d is not None:
            self.designs.append((job["t"], a, d))
            if d.met:
                ax["last"] = d
            if not d.met:
                why = d.reason
        if why is None and a in self._frozen:
            why = "the axis is frozen"
        if why is not None:
            self.skipped.append((t, a, why))
            return []
        unit, s = ax["unit"], ax["s"]
        ranges = {g: (lo / unit, hi / unit) for g, (lo, hi) in d.box_ranges().items()}
        new = (tuple(v for g in _GAINS for v in ranges[g]) if s.tuner_ranges == "design"
               else (d.kp / unit, d.ki / unit, d.kd / unit))
        if s.filters:
            new += (float(d.filter.kind != "none"), *d.filter.b, *d.filter.a[1:])
        cur = ax["current"]
        tol = s.min_change
        if cur is not None and all(abs(n - c) <= tol * max(abs(c), 1e-12)
                                   for n, c in zip(new, cur, strict=True)):
            self.skipped.append((t, a, "no meaningful change"))
            return []
        ax["current"] = new
        ax["held"].append(job["G"])  # keeps the last hold_models (none when 0)
        ax["filter"] = d.filter if s.filters else IDENTITY
        opts: list[tuple[str, float | bool]] = []
        if s.tuner_ranges == "design":
            for g in _GAINS:  # in an order that keeps min <= max after each event
                (lo, hi), old_hi = ranges[g], ax["ranges"][g][1]
                pair = [(f"tuner_{g}_min", lo), (f"tuner_{g}_max", hi)]
                opts += pair if lo <= old_hi else pair[::-1]
                ax["ranges"][g] = (lo, hi)
            opts.append(("tuner_enabled", True))
        else:
            opts += [(f"pid_{g}", v) for g, v in zip(_GAINS, new[:3], strict=True)]
            opts.append(("tuner_enabled", False))
        if s.filters:  # off while the coefficients change: each event alone is checked
            fp = d.filter.params()
            opts += [("pid_filter_enabled", False)] + [(c, fp[c]) for c in _FILTER_COEFFS]
            opts.append(("pid_filter_enabled", fp["pid_filter_enabled"]))
        if s.friction_restart_on_handover and cur is None:  # the first hand-over
            opts.append((FRICTION_RESTART, True))
        if s.friction_on_handover and not ax["friction_on"]:
            ax["friction_on"] = True
            opts.append(("friction_enabled", True))
        evs = [Event(step=k, time_s=t, kind="controller", target=f"{a}.{o}",
                     value=v if isinstance(v, bool) else float(v), name="design", axis=a,
                     option=o, origin="design") for o, v in opts]
        self.handed.extend(evs)
        return evs


def model_problem(G, pole_tol: float) -> str | None:
    """Why an identified model is not used (as the gain supervisor's model test), or None."""
    p = G.poles()
    if len(p) and float(np.max(np.abs(p))) > 1.0 + pole_tol:
        return f"identified model has a pole at radius {float(np.max(np.abs(p))):.4f}"
    num, den = (float(np.polyval(np.ravel(c[0][0]), 1.0)) for c in (G.num, G.den))
    if abs(den) <= pole_tol * float(np.sum(np.abs(np.ravel(G.den[0][0])))):
        # a rate axis with little damping is an integrator to within the estimate's noise:
        # A(1) of either sign, and only the input gain B(1) has a meaningful sign
        if num > 0:
            return None
        return f"identified integrating model has an input gain of {num:.3g} (wrong sign)"
    g0 = dc_gain(G)
    if not (g0 > 0 or g0 == math.inf):
        return f"identified model has a DC gain of {g0:.3g} (wrong sign or none)"
    return None


class MonitorGroup:
    """Several monitors behind the one :class:`cosim.master.Monitor` slot of the master.

    ``every`` is the smallest of the members'; each member is called only when its own
    ``every`` has passed. A ``"stop"`` from any member is passed on.
    """

    def __init__(self, *monitors):
        self.monitors = [m for m in monitors if m is not None]
        if not self.monitors:
            raise ValueError("MonitorGroup: no monitor")
        self._next = [0] * len(self.monitors)

    @property
    def every(self) -> int:
        return max(1, min(int(m.every) for m in self.monitors))

    def start(self, master) -> None:
        for m in self.monitors:
            m.start(master)
        self._next = [0] * len(self.monitors)

    def exchange(self, k: int, t: float, frame: np.ndarray, signals: np.ndarray) -> Sequence:
        out: list = []
        for i, m in enumerate(self.monitors):
            if k >= self._next[i]:
                self._next[i] = k + max(1, int(m.every))
                out.extend(m.exchange(k, t, frame, signals))
        return out

    def finish(self, result) -> None:
        for m in self.monitors:
            m.finish(result)

    def close(self) -> None:
        for m in self.monitors:
            if hasattr(m, "close"):
                m.close()
