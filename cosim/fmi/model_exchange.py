"""Integrating a model-exchange instance between communication points, events included.

:class:`MeIntegrator` turns an FMI 2.0 / 3.0 model-exchange instance into something that
advances like a co-simulation step: ``advance(t, h)`` integrates the continuous states from
``t`` to ``t + h`` with the inputs held, and handles inside the period

* time events (``nextEventTime`` from the event iteration): integration stops there;
* state events (sign changes of the event indicators): located by CVode's root finding, or
  for the fixed-step solvers by regula falsi on the step; the event is handled just after the
  crossing, so the FMU sees the indicator changed;
* step events: ``completedIntegratorStep`` is called after every accepted internal step of
  the solver (when the FMU needs it: FMI 2.0 unless ``completedIntegratorStepNotNeeded``,
  FMI 3.0 when ``needsCompletedIntegratorStep``) and may ask for event mode there; CVode then
  runs one internal step per call.

Each event runs the event iteration (``enterEventMode``, ``newDiscreteStates`` /
``updateDiscreteStates`` until done, ``enterContinuousTimeMode``) and restarts the solver from
the (possibly re-initialised) states. A ``terminateSimulation`` request raises
:class:`cosim.fmi.instance.FmuCallError`.

Solvers: ``"cvode"`` (SUNDIALS CVode as shipped with FMPy: BDF with a dense Newton solver, for
stiff mechanical models; relative tolerance ``rel_tol``, absolute tolerance ``abs_tol`` times
each state's nominal value; it never steps past the communication point), ``"euler"`` and
``"rk4"`` (explicit fixed steps of ``max_step`` or less, a whole number per period).

Why this module is long: the CVode wrapper calls the integrator's FMU accessors directly, and
the event handling (time, state and step events) is one loop with the integration.
"""

from __future__ import annotations

import math
from ctypes import POINTER, byref, c_bool, c_double, c_int, c_void_p

import numpy as np

from cosim.fmi.instance import FmuCallError, FmuInstance

SOLVERS = ("cvode", "euler", "rk4")
_EPS = 1e-12
#: solver steps and events in one period beyond which advance gives up
_MAX_STEPS = 100000
#: CVode's itask for one internal step (cvode.h; FMPy defines only CV_NORMAL)
_CV_ONE_STEP = 2


class MeIntegrator:
    """Integrate ``inst`` (interface ``"me"``) with event handling.

    Parameters
    ----------
    inst : FmuInstance
        Initialised (``exit_initialization_mode`` done) but not yet in continuous-time mode.
    solver : {"cvode", "euler", "rk4"}
    rel_tol, abs_tol : float
        CVode tolerances (``abs_tol`` is scaled by each state's nominal value).
    max_step : float
        Largest internal step, s (0: CVode chooses; fixed-step solvers need it > 0).
    """

    def __init__(self, inst: FmuInstance, *, solver: str = "cvode", rel_tol: float = 1e-6,
                 abs_tol: float = 1e-8, max_step: float = 0.0):
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        self.inst, self.solver = inst, solver
        self.rel_tol, self.abs_tol, self.max_step = rel_tol, abs_tol, max_step
        v = inst.fmi_version
        f = inst.functions
        p = "fmi2" if v == 2 else "fmi3"
        self._set_time = f[p + "SetTime"]
        self._set_x = f[p + "SetContinuousStates"]
        self._get_x = f[p + "GetContinuousStates"]
        self._get_dx = f["fmi2GetDerivatives" if v == 2 else "fmi3GetContinuousStateDerivatives"]
        self._get_z = f[p + "GetEventIndicators"]
        self._get_nom = f[p + "GetNominalsOfContinuousStates"]
        self._completed = f[p + "CompletedIntegratorStep"]
        md = inst.archive.model_description
        if v == 3:
            self.nx = _count(inst, "fmi3GetNumberOfContinuousStates")
            self.nz = _count(inst, "fmi3GetNumberOfEventIndicators")
        else:
            self.nx, self.nz = md.numberOfContinuousStates, md.numberOfEventIndicators
        me = md.modelExchange
        self.needs_completed = bool(getattr(me, "needsCompletedIntegratorStep", True))
        self.x = np.zeros(max(1, self.nx))
        self.dx = np.zeros_like(self.x)
        self.z = np.zeros(max(1, self.nz))
        self._bool = c_int if v == 2 else c_bool
        self._enter, self._term = self._bool(), self._bool()
        self._true = 1 if v == 2 else True  # noSetFMUStatePriorToCurrentPoint
        self.time = 0.0
        self.next_event: float | None = None
        #: (time, kind) of every event handled: "time", "state", "step", "set"
        self.events: list[tuple[float, str]] = []
        self.rhs_calls = 0
        self._status = 0
        self._cv: _CVode | None = None

    # -- raw FMU calls ---------------------------------------------------------------------

    def _ck(self, what: str, st: int, t: float) -> None:
        if st > 1:
            self.inst.check(what, st, t)

    def _load(self, t: float, x: np.ndarray) -> None:
        c = self.inst.component
        self._ck("setTime", self._set_time(c, t), t)
        if self.nx:
            self._ck("setContinuousStates", self._set_x(c, _ptr(x), self.nx), t)

    def _derivs(self, t: float, x: np.ndarray, out: np.ndarray) -> None:
        self._load(t, x)
        self.rhs_calls += 1
        if self.nx:
            self._ck("getDerivatives", self._get_dx(self.inst.component, _ptr(out), self.nx), t)

    def _indicators(self, out: np.ndarray) -> None:
        if self.nz:
            self._ck("getEventIndicators", self._get_z(self.inst.component, _ptr(out), self.nz),
                     self.time)

    def _read_states(self) -> None:
        if self.nx:
            self._ck("getContinuousStates",
                     self._get_x(self.inst.component, _ptr(self.x), self.nx), self.time)

    # -- events ----------------------------------------------------------------------------

    def _iterate(self, t: float) -> None:
        """Event iteration at ``t`` (the FMU is in event mode) and back to continuous time."""
        inst, fmu = self.inst, self.inst.fmu
        update = fmu.newDiscreteStates if inst.fmi_version == 2 else fmu.updateDiscreteStates
        for _ in range(1000):
            need, term, _nom, _vals, defined, t_next = inst.call("newDiscreteStates", update, t=t)
            if term:
                raise FmuCallError("newDiscreteStates", 0, inst.log.tail(), t,
                                   text="the FMU requested termination (terminateSimulation)")
            if not need:
                break
        else:
            raise FmuCallError("newDiscreteStates", 3, inst.log.tail(), t,
                               text="the event iteration did not converge in 1000 rounds")
        self.next_event = t_next if defined else None
        inst.call("enterContinuousTimeMode", fmu.enterContinuousTimeMode, t=t)

    def start(self, t0: float) -> None:
        """Initial event iteration after ``exitInitializationMode``; set up the solver."""
        self.time = t0
        self._iterate(t0)
        self._read_states()
        self._indicators(self.z)
        if self.solver == "cvode":
            nominal = np.ones_like(self.x)
            if self.nx:
                self._ck("getNominals", self._get_nom(self.inst.component, _ptr(nominal),
                                                      self.nx), t0)
            self._cv = _CVode(self, nominal)

    def event(self, t: float, kind: str) -> None:
        """Handle an event at ``t`` (also used after parameters were set in event mode)."""
        fmu = self.inst.fmu
        if kind != "set":
            self.inst.call("enterEventMode", fmu.enterEventMode, t=t)
        self._iterate(t)
        self.events.append((t, kind))
        self._read_states()
        self._indicators(self.z)
        if self._cv is not None:
            self._cv.reinit(t)

    def enter_event_mode(self) -> None:
        """For changing discrete inputs or tunable parameters: finish with ``event(t, 'set')``."""
        self.inst.call("enterEventMode", self.inst.fmu.enterEventMode, t=self.time)

    # -- integration -----------------------------------------------------------------------

    def advance(self, t: float, h: float) -> None:
        """Integrate from ``t`` (the current time) to ``t + h``, handling every event."""
        t_end = t + h
        tol = _EPS * max(1.0, abs(t_end))
        for _ in range(_MAX_STEPS + 1):
            if self.time >= t_end - tol:
                break
            target = t_end
            time_event = False
            if self.next_event is not None and self.next_event < t_end - tol:
                target, time_event = max(self.next_event, self.time), True
            if self.solver == "cvode":
                reached, state_event = self._cv.step(target, self.needs_completed)
                self._load(reached, self.x)
                step_event = self._step_done(reached)
            else:
                reached, state_event, step_event = self._fixed(target)
                self._load(reached, self.x)
            self.time = reached
            hit_time = time_event and abs(reached - target) <= tol
            if state_event or hit_time or step_event:
                self.event(reached, "state" if state_event else
                           ("time" if hit_time else "step"))
        else:
            raise FmuCallError("advance", 3, self.inst.log.tail(), self.time,
                               text=f"more than {_MAX_STEPS} solver steps and events between "
                               f"t = {t:.9g} s and t = {t_end:.9g} s")
        self.time = t_end

    def _step_done(self, t: float) -> bool:
        """``completedIntegratorStep`` after an accepted step that ended at ``t`` (time and
        states loaded); True when the FMU asks for event mode (a step event)."""
        if not self.needs_completed:
            return False
        self._ck("completedIntegratorStep", self._completed(
            self.inst.component, self._true, byref(self._enter), byref(self._term)), t)
        if self._term.value:
            raise FmuCallError("completedIntegratorStep", 0, self.inst.log.tail(), t,
                               text="the FMU requested termination (terminateSimulation)")
        return bool(self._enter.value)

    def _fixed(self, target: float) -> tuple[float, bool, bool]:
        """Fixed steps up to ``target``; stop just after the first indicator sign change, or
        after the step at whose end the FMU asks for a step event. Returns the time reached,
        whether a state event and whether a step event ended the steps."""
        span = target - self.time
        n = max(1, math.ceil(span / self.max_step - 1e-9))
        dt = span / n
        z0 = self.z.copy()
        z1 = np.zeros_like(self.z)
        start = self.time
        for k in range(n):
            t0 = start + k * dt
            t1 = target if k == n - 1 else t0 + dt
            x0 = self.x.copy()
            self.x[:] = self._step(t0, x0, dt)
            self._load(t1, self.x)
            self._indicators(z1)
            crossed = self._crossing(z0, z1)
            if crossed is not None:
                t_hit = self._locate(t0, x0, dt, z0, crossed)
                return t_hit, True, self._step_done(t_hit)
            z0[:] = z1
            if self._step_done(t1):
                self.z[:] = z1
                return t1, False, True
        self.z[:] = z1
        return target, False, False

    @staticmethod
    def _crossing(z0: np.ndarray, z1: np.ndarray) -> int | None:
        hit = np.nonzero((z0 > 0) & (z1 <= 0) | (z0 < 0) & (z1 >= 0))[0]
        return int(hit[0]) if hit.size else None

    def _locate(self, t0: float, x0: np.ndarray, dt: float, z0: np.ndarray, i: int) -> float:
        """Regula falsi on the step size for the earliest crossing; ends just after it."""
        lo, hi = 0.0, dt
        za, zb = z0[i], None
        z = np.zeros_like(self.z)
        self._load(t0 + dt, self.x)
        self._indicators(z)
        zb = z[i]
        x_hi = self.x.copy()
        for _ in range(60):
            if hi - lo <= 1e-12 * max(1.0, abs(t0)) + 1e-15:
                break
            s = lo + (hi - lo) * za / (za - zb) if za != zb else 0.5 * (lo + hi)
            s = min(max(s, lo + 0.01 * (hi - lo)), hi - 0.01 * (hi - lo))
            xs = self._step(t0, x0, s)
            self._load(t0 + s, xs)
            self._indicators(z)
            if self._crossing(z0, z) is not None:
                hi, zb, x_hi = s, z[i], xs
            else:
                lo, za = s, z[i]
        self.x[:] = x_hi
        self._load(t0 + hi, self.x)
        self._indicators(self.z)
        return t0 + hi

    def _step(self, t: float, x: np.ndarray, dt: float) -> np.ndarray:
        d = self.dx
        if self.solver == "euler":
            self._derivs(t, x, d)
            return x + dt * d
        k1 = np.empty_like(x)
        k2, k3, k4 = np.empty_like(x), np.empty_like(x), np.empty_like(x)
        self._derivs(t, x, k1)
        self._derivs(t + dt / 2, x + dt / 2 * k1, k2)
        self._derivs(t + dt / 2, x + dt / 2 * k2, k3)
        self._derivs(t + dt, x + dt * k3, k4)
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def close(self) -> None:
        if self._cv is not None:
            self._cv.free()
            self._cv = None


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(POINTER(c_double))


def _count(inst: FmuInstance, name: str) -> int:
    from ctypes import c_size_t

    n = c_size_t()
    inst.check(name, inst.functions[name](inst.component, byref(n)))
    return int(n.value)


class _CVode:
    """CVode (BDF, dense Newton) on the FMU's states with root finding on its indicators."""

    def __init__(self, me: MeIntegrator, nominal: np.ndarray):
        from fmpy.sundials import (
            CV_BDF,
            NV_DATA_S,
            SUN_COMM_NULL,
            CVodeCreate,
            CVodeInit,
            CVodeRootInit,
            CVodeSetLinearSolver,
            CVodeSetMaxNumSteps,
            CVodeSetMaxStep,
            CVodeSetNoInactiveRootWarn,
            CVodeSVtolerances,
            CVRhsFn,
            CVRootFn,
            N_VNew_Serial,
            SUNContext,
            SUNContext_Create,
            SUNDenseMatrix,
            SUNLinSol_Dense,
        )
        from fmpy.sundials.libraries import sundials_cvode

        self.me = me
        n = len(me.x)
        self.ctx = SUNContext()
        _ok(SUNContext_Create(SUN_COMM_NULL, byref(self.ctx)), "SUNContext_Create")
        self.y = N_VNew_Serial(n, self.ctx)
        self.atol = N_VNew_Serial(n, self.ctx)
        self.ydata = np.ctypeslib.as_array(NV_DATA_S(self.y), (n,))
        np.ctypeslib.as_array(NV_DATA_S(self.atol), (n,))[:] = me.abs_tol * np.abs(nominal) \
            if me.nx else 1.0
        self.ydata[:] = me.x if me.nx else 0.0
        self._nv = NV_DATA_S
        self.mem = c_void_p(CVodeCreate(CV_BDF, self.ctx))
        self.f_ = CVRhsFn(self._f)
        self.g_ = CVRootFn(self._g)
        _ok(CVodeInit(self.mem, self.f_, me.time, self.y), "CVodeInit")
        _ok(CVodeSVtolerances(self.mem, me.rel_tol, self.atol), "CVodeSVtolerances")
        _ok(CVodeRootInit(self.mem, me.nz, self.g_), "CVodeRootInit")
        self.A = SUNDenseMatrix(n, n, self.ctx)
        self.LS = SUNLinSol_Dense(self.y, self.A, self.ctx)
        _ok(CVodeSetLinearSolver(self.mem, self.LS, self.A), "CVodeSetLinearSolver")
        if me.max_step > 0:
            _ok(CVodeSetMaxStep(self.mem, me.max_step), "CVodeSetMaxStep")
        _ok(CVodeSetMaxNumSteps(self.mem, 100000), "CVodeSetMaxNumSteps")
        _ok(CVodeSetNoInactiveRootWarn(self.mem), "CVodeSetNoInactiveRootWarn")
        self._stop = sundials_cvode.CVodeSetStopTime
        self._stop.argtypes, self._stop.restype = [c_void_p, c_double], c_int
        from fmpy.sundials import CV_NORMAL, CV_ROOT_RETURN, CVode, CVodeGetRootInfo, CVodeReInit

        self._cvode, self._normal, self._root = CVode, CV_NORMAL, CV_ROOT_RETURN
        self._one_step = _CV_ONE_STEP
        self._rootinfo, self._reinit = CVodeGetRootInfo, CVodeReInit
        self.tret = c_double()
        self.roots = (c_int * max(1, me.nz))()
        self.error: BaseException | None = None

    def _f(self, t, y, ydot, _user) -> int:  # noqa: ANN001 - ctypes callback
        me = self.me
        try:
            if me.nx:
                n = me.nx
                x = np.ctypeslib.as_array(self._nv(y), (n,))
                out = np.ctypeslib.as_array(self._nv(ydot), (n,))
                me._load(t, x)
                me.rhs_calls += 1
                st = me._get_dx(me.inst.component, _ptr(out), n)
                if st == 2:
                    return 1  # Discard: CVode retries with a smaller step
                me._ck("getDerivatives", st, t)
            else:
                np.ctypeslib.as_array(self._nv(ydot), (1,))[:] = 0.0
        except BaseException as exc:  # noqa: BLE001 - never raise through C
            self.error = exc
            return -1
        return 0

    def _g(self, t, y, gout, _user) -> int:  # noqa: ANN001 - ctypes callback
        me = self.me
        try:
            x = np.ctypeslib.as_array(self._nv(y), (len(me.x),))
            me._load(t, x)
            st = me._get_z(me.inst.component, gout, me.nz)
            me._ck("getEventIndicators", st, t)
        except BaseException as exc:  # noqa: BLE001
            self.error = exc
            return -1
        return 0

    def step(self, target: float, one_step: bool = False) -> tuple[float, bool]:
        """Integrate towards ``target`` (never past it): all the way, or one internal step
        (``one_step``, for ``completedIntegratorStep`` after each). Returns the time reached
        and whether a root (state event) ended the call."""
        me = self.me
        self._stop(self.mem, target)
        flag = self._cvode(self.mem, target, self.y, byref(self.tret),
                           self._one_step if one_step else self._normal)
        if self.error is not None:
            err, self.error = self.error, None
            raise err
        if flag < 0:
            raise FmuCallError("CVode", 3, me.inst.log.tail(), me.time,
                               text=f"CVode failed (flag {flag}) integrating the FMU from "
                               f"t = {me.time:.9g} s")
        if me.nx:
            me.x[:] = self.ydata
        return self.tret.value, flag == self._root

    def reinit(self, t: float) -> None:
        self.ydata[:] = self.me.x if self.me.nx else 0.0
        _ok(self._reinit(self.mem, t, self.y), "CVodeReInit")

    def free(self) -> None:
        from fmpy.sundials import CVodeFree

        if self.mem:
            CVodeFree(byref(self.mem))
            self.mem = c_void_p()


def _ok(flag: int, what: str) -> None:
    if flag != 0:
        raise RuntimeError(f"{what} failed (flag {flag})")


def fixed_step(h: float, max_step: float) -> float:
    """The fixed-step solvers' step for period ``h``: ``max_step`` or h/10, a divisor of h."""
    step = max_step if max_step > 0 else h / 10
    return h / max(1, math.ceil(h / step - 1e-9))


def start_integrator(inst: FmuInstance, t0: float, period: float, *, solver: str,
                     rel_tol: float, abs_tol: float, max_step_s: float) -> MeIntegrator:
    """An integrator of ``inst`` started at ``t0`` for communication periods of ``period``:
    CVode with at most ``max_step_s`` (0: its own choice), a fixed-step solver at
    :func:`fixed_step`."""
    step = max_step_s if solver == "cvode" else fixed_step(period, max_step_s)
    me = MeIntegrator(inst, solver=solver, rel_tol=rel_tol, abs_tol=abs_tol, max_step=step)
    try:
        me.start(t0)
    except BaseException:
        me.close()
        raise
    return me


__all__ = ["SOLVERS", "MeIntegrator", "fixed_step", "start_integrator"]
