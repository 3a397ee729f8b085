"""Model-based design of the incremental PID (eq. 3.1) on a discrete plant model.

:func:`design_pid` chooses ``Kp, Ki, Kd`` of the controller's own PID (:func:`pid_tf`, the
loop the analysis and the gain supervisor use) for a discrete plant model -- the identified
ARX model of eq. 3.27 (:func:`cosim.analysis.linear.arx_tf`) or any SISO LTI -- so that the
hull's motion is rejected as well as possible while the loop keeps its margins on the model
*and* on its uncertainty.

Objective: the mean of ``log|S|`` over the hull-motion band (0.5-5 Hz by default, log-spaced),
on the nominal model. The hull's motion reaches the gun as a torque at the plant input (friction
and unbalance through the relative rate) and as the gyro's inertial reference; its effect on
the rate is ``G S d`` or ``S d``, and ``log|G S| = log|G| + log|S|`` with ``G`` fixed, so both
readings have the same optimum. Maximising ``Ki`` alone would only shape the lowest
frequencies; the band also covers 5 Hz, where ``Kp`` matters as much.

Constraints (all must hold on every corner of the uncertainty set, nominal included): closed
loop stable (roots of the characteristic polynomial), upward gain margin >= ``gm_min_db``, phase
margin (smallest over all gain crossovers) >= ``pm_min_deg``, ``Ms <= ms_max``, and the
controller's gain at Nyquist ``|C(-1) F(-1)| <= max_hf_gain`` (the measurement-noise limit:
white gyro noise reaches the command through ``C S``, and ``S`` is about 1 there), and the
integral action's floor: the PI's corner ``Ki / (Kp dt)`` at or above ``ki_corner_min_hz``, or a
tenth of the loop's bandwidth (its lowest gain crossover, nominal model) where that is lower, so
that a slow plant keeps its phase margin (a corner at a tenth of the crossover costs about
6 deg); the search runs with the floor only when the design without it misses it. The objective
sees the rate loop over the hull band only, where ``Ki`` buys little; but the pointing error is
the rate error's integral, and a redesign on a compensated plant that took ``Ki`` to its bound
let a torque offset drift the gun by mrad (docs/analysis.md). With ``tuner_box`` they must also
hold on every corner of the box ``gains x [1 -+ tuner_box]`` the tuner may then adapt in; the
box returned is the largest such around the gains.

Filters (:mod:`cosim.loop_filter`): a notch at the model's least damped resonance and/or a lead
at the crossover, in series with the PID; the PID is designed anew on ``F G`` for each
candidate, and a filter is kept only when it beats the design without one by
``filter_min_gain_db`` (as "PID" over "PI").

Uncertainty (:class:`Uncertainty`): the model's gain times ``1 - gain`` .. ``1 + gain`` and up
to ``delay`` extra samples of transport delay; the corners (3 gains x 0..delay extra samples)
are checked. Default: +-30 % gain (the identified elevation DC gain was 37 against the documented
50 rad/s per unit command, docs/analysis.md) and one sample.

Search: a deterministic coarse grid in log space over ``(Kp, Ki)`` (and ``Kd`` for ``"PID"``)
with the margins from the grid's frequency response, then a Nelder-Mead refinement
(scipy.optimize) of the best candidate with the constraints as penalties, restarted until it
stops improving; a fresh design also refines the PID from the PI's optimum. A redesign
(``start``) refines once from the earlier gains, so that a design is its own redesign's fixed
point and the hand-overs move only as the model does; the result is checked
with python-control (``control.stability_margins`` through
:func:`cosim.analysis.linear.margins`) on every corner. ``"PID"`` is kept only when it beats
``"PI"`` by ``kd_min_gain_db`` in the objective (Kd amplifies gyro noise).

Why this module is long: the problem (its precomputed responses and constraints), the search
over it and the independent check with python-control are one algorithm, and the check has to
see exactly the loops the search scored (filter, box corners, uncertainty corners).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field

import control
import numpy as np
from scipy.optimize import minimize

from cosim.analysis.linear import closed_loop_poles, grid_margins, margins, pid_polynomials, pid_tf
from cosim.loop_filter import IDENTITY, PidFilter, lead, notch, resonances

__all__ = ["Uncertainty", "LoopFigures", "Design", "design_pid", "loop_figures",
           "predicted_ratio"]

#: back-off of the search's constraints, so that python-control's check on a denser grid passes
_SEARCH_TOL = {"gm_db": 0.1, "pm_deg": 0.5, "ms": 0.02}


@dataclass(frozen=True)
class Uncertainty:
    """Model uncertainty the constraints must hold for.

    Parameters
    ----------
    gain : float
        Relative gain error: the model's gain in ``[1 - gain, 1 + gain]`` (0.3 = +-30 %).
    delay : int
        Extra samples of transport delay the plant may have beyond the model (0..delay).
    """

    gain: float = 0.3
    delay: int = 1

    def corners(self) -> list[tuple[float, int]]:
        """``(gain factor, extra delay)`` of every checked corner, nominal first."""
        gains = [1.0] + ([1.0 - self.gain, 1.0 + self.gain] if self.gain > 0 else [])
        return [(g, d) for d in range(self.delay + 1) for g in gains]


@dataclass
class LoopFigures:
    """Margins of one loop (python-control): stable, upward GM (dB), smallest PM (deg), Ms.

    ``hf_gain`` is the controller's gain at Nyquist ``|C(-1) F(-1)|`` (what white gyro noise
    sees where ``S`` is about 1), ``w_gc`` python-control's gain crossover (rad/s), ``gains``
    the PID gains of a corner of the tuner's box (None: the designed gains), ``model`` which
    model (0: the design's own, ``i``: the ``i``-th of its ``also``).
    """

    stable: bool
    spectral_radius: float
    gm_db: float
    pm_deg: float
    ms: float
    gain: float = 1.0
    extra_delay: int = 0
    hf_gain: float = math.nan
    w_gc: float = math.nan
    gains: tuple[float, float, float] | None = None
    model: int = 0

    def meets(self, gm_min_db: float, pm_min_deg: float, ms_max: float) -> bool:
        return bool(self.stable and self.gm_db >= gm_min_db and self.pm_deg >= pm_min_deg
                    and self.ms <= ms_max)


@dataclass
class Design:
    """The result of :func:`design_pid`.

    ``kp, ki, kd`` are the gains as the PID applies them (times ``gain_scale *
    pid_gain_unit``); ``filter`` the section on the PID output (:class:`PidFilter`, identity
    unless a notch or lead paid); ``met`` says whether every corner meets the constraints
    (when False the gains are the design closest to feasibility, ``reason`` says why);
    ``nominal`` and ``worst`` are python-control's figures on the model and the worst corner
    (smallest margin to the constraints); ``objective_db`` the mean of ``20 log10|S|`` over the
    band; ``box`` the relative half-width of the tuner's box around the gains (0 when not
    asked for), ``hf_gain`` the controller's gain at Nyquist.
    """

    kind: str
    kp: float
    ki: float
    kd: float
    met: bool
    objective_db: float
    nominal: LoopFigures
    worst: LoopFigures
    corners: list[LoopFigures] = field(repr=False)
    spec: dict = field(default_factory=dict)
    reason: str = ""
    evaluations: int = 0
    filter: PidFilter = IDENTITY
    box: float = 0.0
    hf_gain: float = math.nan
    pid_objective_db: float = math.nan

    @property
    def gains(self) -> tuple[float, float, float]:
        return self.kp, self.ki, self.kd

    def box_ranges(self) -> dict[str, tuple[float, float]]:
        """``{"kp": (lo, hi), ...}``: the gains times ``1 -+ box`` (Kd of a PI stays 0)."""
        return {n: (g * (1.0 - self.box), g * (1.0 + self.box))
                for n, g in zip(("kp", "ki", "kd"), self.gains, strict=True)}

    def as_dict(self) -> dict:
        d = asdict(self)
        d.pop("corners")
        return d


def _tf_nd(G) -> tuple[np.ndarray, np.ndarray, float]:
    G = control.tf(G) if not isinstance(G, control.TransferFunction) else G
    if G.ninputs != 1 or G.noutputs != 1 or not G.dt or G.dt is True:
        raise ValueError("design_pid: needs a SISO discrete-time model with a sample time")
    num = np.atleast_1d(np.asarray(G.num[0][0], dtype=float))
    den = np.atleast_1d(np.asarray(G.den[0][0], dtype=float))
    return num, den, float(G.dt)


def _hf_gain(gains, filt: PidFilter) -> float:
    """``|C(-1) F(-1)|``: the PID of eq. 3.1 at Nyquist is ``Kp + Ki/2 + 2 Kd``."""
    kp, ki, kd = gains
    return abs(kp + 0.5 * ki + 2.0 * kd) * filt.nyquist_gain()


def _box_corners(gains, box: float) -> list[tuple[float, float, float]]:
    """The gains and, with ``box > 0``, every corner of ``gains x [1 - box, 1 + box]``."""
    if box <= 0.0:
        return [tuple(gains)]
    f = (1.0 - box, 1.0 + box)
    kd = tuple(gains[2] * x for x in f) if gains[2] != 0.0 else (0.0,)
    return [tuple(gains)] + [(gains[0] * a, gains[1] * b, c) for a in f for b in f for c in kd]


class _Problem:
    """Frequency responses of every corner, computed once; candidate gains evaluated on them.

    The search keeps ``Ki > 0`` (its lower bound), so the PID is the incremental form
    ``C = Kp + Ki / (1 - z^-1) + Kd (1 - z^-1)`` and the characteristic polynomial is linear in
    the gains: ``P0 + Kp Pp + Ki Pi + Kd Pd``, precomputed per corner. A filter ``F`` on the PID
    output is in series with the plant: the problem is the same on ``F G``.
    """

    def __init__(self, model, dt, unc, band_hz, n_omega, spec, filt=IDENTITY, box=0.0,
                 also=()):
        self.dt, self.spec, self.filt, self.box = dt, spec, filt, box
        self.ki_corner_w = 2.0 * math.pi * spec.get("ki_corner_min_hz", 0.0)
        w_nyq = math.pi / dt
        w = np.logspace(math.log10(w_nyq * 1e-5), math.log10(w_nyq), n_omega)
        self.w = np.append(w[:-1], w_nyq)  # Nyquist exactly (L real there)
        wb = 2 * math.pi * np.logspace(math.log10(band_hz[0]), math.log10(band_hz[1]), 24)
        zi, zbi = np.exp(-1j * self.w * dt), np.exp(-1j * wb * dt)
        # C's basis on both grids: Kp, Ki, Kd terms
        self.cw = np.stack([np.ones_like(zi), 1.0 / (1.0 - zi), 1.0 - zi])
        self.corners = []  # (G(w) of the corner, characteristic polynomial basis)
        dc = np.array([1.0, -1.0, 0.0])
        basis = (np.array([1.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0]),
                 np.array([1.0, -2.0, 1.0]))
        # the objective on the model; the constraints on every corner of it and of ``also``
        for i, m in enumerate((model, *also)):
            num, den, mdt = _tf_nd(m)
            if abs(mdt - dt) > 1e-12 * dt:
                raise ValueError(f"design_pid: model sample time {mdt} differs from dt {dt}")
            if filt.kind != "none":
                num, den = np.polymul(num, filt.b), np.polymul(den, filt.a)
            G = control.tf(num, den, dt)
            g_w = np.asarray(control.frequency_response(G, self.w).complex).ravel()
            if i == 0:
                g_b = np.asarray(control.frequency_response(G, wb).complex).ravel()
                self.cb = np.stack([np.ones_like(zbi), 1.0 / (1.0 - zbi), 1.0 - zbi]) * g_b
            for g, d in unc.corners():
                dd = np.append(den, np.zeros(d))
                polys = [np.polymul(dc, dd)] + [np.polymul(bb, num * g) for bb in basis]
                n = max(len(q) for q in polys)
                P = np.stack([np.pad(q, (n - len(q), 0)) for q in polys])
                self.corners.append((g * g_w * zi ** d, P))
        self.n = 0

    def objective(self, gains) -> float:
        s = 1.0 / (1.0 + np.asarray(gains) @ self.cb)
        return float(np.mean(20.0 * np.log10(np.abs(s) + 1e-300)))

    def violation(self, gains) -> float:
        """0 when the gains (and every corner of the tuner's box around them) meet the
        backed-off constraints on every corner of the uncertainty set, else a positive
        measure."""
        return self.integral_deficit(gains) + sum(self._violation(g)
                                                  for g in _box_corners(gains, self.box))

    def integral_deficit(self, gains) -> float:
        """``log10`` of how far the PI's corner ``Ki / (Kp dt)`` is below its floor (the
        smaller of ``ki_corner_min_hz`` and a tenth of the nominal loop's lowest gain
        crossover); 0 when met."""
        kp, ki = gains[0], gains[1]
        if not self.ki_corner_w > 0.0 or kp <= 0.0:
            return 0.0
        mag = np.abs((np.asarray(gains, float) @ self.cw) * self.corners[0][0])
        below = np.nonzero(mag < 1.0)[0]
        w_floor = min(self.ki_corner_w, 0.1 * self.w[below[0]]) if below.size \
            else self.ki_corner_w
        return max(0.0, math.log10(w_floor * kp * self.dt / max(ki, 1e-300)))

    def _violation(self, gains) -> float:
        self.n += 1
        sp = self.spec
        gm_min = sp["gm_min_db"] + _SEARCH_TOL["gm_db"]
        pm_min = sp["pm_min_deg"] + _SEARCH_TOL["pm_deg"]
        ms_max = sp["ms_max"] - _SEARCH_TOL["ms"]
        k = np.asarray(gains, dtype=float)
        v = max(0.0, _hf_gain(k, self.filt) / sp["max_hf_gain"] - 1.0)
        c_w = k @ self.cw
        kk = np.concatenate(([1.0], k))
        for g_w, P in self.corners:
            char = np.trim_zeros(kk @ P, "f")
            rho = float(np.max(np.abs(np.roots(char)))) if len(char) > 1 else 0.0
            if rho >= 1.0 - 1e-9:
                v += 10.0 + 100.0 * (rho - 1.0 + 1e-9)
                continue
            lw = c_w * g_w
            ms = float(np.max(np.abs(1.0 / (1.0 + lw))))
            gm, _, pm, _ = grid_margins(lw, self.w)
            gm_db = 20 * math.log10(gm) if math.isfinite(gm) else math.inf
            pm_deg = math.degrees(pm) if math.isfinite(pm) else math.inf
            v += max(0.0, gm_min - gm_db) / 6.0 + max(0.0, pm_min - pm_deg) / 45.0 \
                + max(0.0, ms - ms_max) / 2.0
        return v


def loop_figures(G, gains, dt, *, gain: float = 1.0, extra_delay: int = 0,
                 filt: PidFilter = IDENTITY) -> LoopFigures:
    """python-control's figures of the PID loop (with ``filt`` on the PID output) on ``G``
    (times ``gain``, ``extra_delay``)."""
    num, den, _ = _tf_nd(G)
    Gc = control.tf(num * gain, np.append(den, np.zeros(extra_delay)), dt)
    nc, dc = pid_polynomials(*gains)
    C = control.tf(nc, dc, dt)
    if filt.kind != "none":
        C = C * filt.tf(dt)
    cl = closed_loop_poles(C, Gc)
    rho = float(np.max(np.abs(cl))) if len(cl) else 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = margins(C * Gc)
        hf = float(np.abs(control.frequency_response(C, [math.pi / dt]).complex).ravel()[0])
    return LoopFigures(stable=rho < 1.0 - 1e-9, spectral_radius=rho, gm_db=m.gm_up_db,
                       pm_deg=m.pm_min_deg, ms=m.ms, gain=gain, extra_delay=extra_delay,
                       hf_gain=hf, w_gc=m.w_gc)


def predicted_ratio(G, cur, new, rate_error, ts: float, *, filt_cur: PidFilter = IDENTITY,
                    filt_new: PidFilter = IDENTITY) -> float:
    """The accuracy (eq. 3.26) with the PID gains ``new`` over that with ``cur``, predicted on
    the loop's own error: ``rate_error`` recorded under ``cur`` (rad/s, one sample every
    ``ts``; ``ts`` a multiple of the model's sample time) is the hull motion as the loop in
    force let it through, so with ``new`` it becomes ``S_new / S_cur`` times it (the
    sensitivities on ``G``, with the filters on the PID output). Returns the root of the
    pointing error's power weighted by ``|S_new / S_cur|^2`` over its power (its mean
    removed, as eq. 3.26 does); below 1: predicted better. The design's objective weighs the
    hull band alone; this weighs where the loop's error actually is (on a compensated plant a
    redesign that halved ``Ki`` was better on the band and let the gun drift)."""
    num, den, dt = _tf_nd(G)
    G = control.tf(num, den, dt)
    e = np.asarray(rate_error, dtype=float).ravel()
    if e.size < 4 or not np.all(np.isfinite(e)):
        return math.nan
    p = np.cumsum(e) * ts
    X = np.fft.rfft(p - p.mean())[1:]
    w = 2.0 * math.pi * np.fft.rfftfreq(p.size, ts)[1:]

    def sens(k, filt):
        L = pid_tf(*k, dt) * filt.tf(dt) * G
        return 1.0 / (1.0 + np.asarray(control.frequency_response(L, w).complex).ravel())

    power = np.abs(X) ** 2
    if not np.sum(power) > 0.0:
        return math.nan
    r = sens(new, filt_new) / sens(cur, filt_cur)
    return float(math.sqrt(np.sum(np.abs(r) ** 2 * power) / np.sum(power)))


def _search(prob: _Problem, kind: str, bounds: dict, n_grid: int, start=None, restarts=None):
    """Coarse grid (feasible best, else least violation), then penalised Nelder-Mead.

    With ``start`` (gains of an earlier design) the grid is skipped unless the refinement from
    there ends infeasible. Nelder-Mead is restarted from its end, with half the step, until it
    stops improving, ``restarts`` runs at most (default: 6 fresh, 1 from ``start``, where the
    next redesign goes on from the result).
    """
    names = ("kp", "ki") if kind == "PI" else ("kp", "ki", "kd")
    lo = np.array([math.log10(bounds[n][0]) for n in names])
    hi = np.array([math.log10(bounds[n][1]) for n in names])

    def gains(x):
        x = np.clip(x, lo, hi)
        g = [10.0 ** v for v in x]
        return (g[0], g[1], g[2] if kind == "PID" else 0.0)

    axes = [np.linspace(lo[i], hi[i], n_grid if i < 2 else max(3, n_grid // 2))
            for i in range(len(names))]

    def cost(x):
        g = gains(x)
        out = float(np.sum(np.maximum(x - hi, 0) + np.maximum(lo - x, 0))) * 100.0
        return prob.objective(g) + 1e3 * prob.violation(g) + out

    def refine(x0):
        # one run stops at its evaluation budget on the penalised cost, short of the optimum:
        # each redesign then went on from there, and the loop's gains crept for minutes
        step = (hi[0] - lo[0]) / max(1, n_grid - 1)
        f0 = cost(x0)
        for _ in range(restarts or (6 if start is None else 1)):
            simplex = np.vstack([x0] + [x0 + step * 0.5 * np.eye(len(names))[i]
                                        for i in range(len(names))])
            res = minimize(cost, x0, method="Nelder-Mead",
                           options={"initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-3,
                                    "maxfev": 300})
            if not res.fun < f0 - 1e-3:
                break
            x0, f0 = res.x, res.fun
            step *= 0.5
        return x0

    if start is not None and (kind == "PID" or start[2] == 0.0):
        x0 = np.clip(np.log10(np.maximum(np.asarray(start[:len(names)], float), 1e-300)),
                     lo, hi)
        g = gains(refine(x0))
        if prob.violation(g) == 0.0:
            return g
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(names))
    best_f, best_v, x0 = math.inf, math.inf, pts[0]
    for x in pts:
        g = gains(x)
        f = prob.objective(g)
        if best_v == 0.0 and f >= best_f:
            continue  # cannot improve on a feasible point: skip the costly check
        v = prob.violation(g)
        if (v == 0.0 and (best_v > 0.0 or f < best_f)) or (best_v > 0.0 and v < best_v):
            best_f, best_v, x0 = f, v, x
    return gains(refine(x0))


def _better(a, b, margin_db: float) -> bool:
    """Candidate ``a = (gains, violation, objective)`` beats ``b`` by ``margin_db``, or is
    feasible where ``b`` is not, or is closer to feasibility when neither is."""
    (_, va, fa), (_, vb, fb) = a, b
    return (va == 0 and (vb > 0 or fa < fb - margin_db)) or (vb > 0 and va < vb)


def _best_structure(prob: _Problem, kinds, bounds, n_grid, start, kd_min_gain_db):
    """``(kind, gains, violation, objective)``: "PID" only when it beats "PI" by the margin."""
    cands = {}
    for kind in kinds:
        g = _search(prob, kind, bounds, n_grid, start)
        cands[kind] = c = (g, prob.violation(g), prob.objective(g))
        if kind == "PID" and "PI" in cands and start is None:
            # a fresh design also starts the PID from the PI's optimum (smallest Kd): the grid's
            # three Kd values missed a PID 5 dB better that the redesigns found from the PI
            g2 = _search(prob, kind, bounds, n_grid, cands["PI"][0], restarts=6)
            c2 = (g2, prob.violation(g2), prob.objective(g2))
            if _better(c2, c, 0.0):
                cands[kind] = c2
    kind = kinds[0]
    if "PI" in cands and "PID" in cands:
        kind = "PID" if _better(cands["PID"], cands["PI"], kd_min_gain_db) else "PI"
    return (kind, *cands[kind])


def _filter_candidates(model, dt, filters, band_hz, w_gc) -> list[PidFilter]:
    """Notches at the model's least damped resonance (two widths), leads at and above the
    crossover of the design without a filter (ratio 3)."""
    out = []
    if "notch" in filters:
        res = resonances(control.tf(*_tf_nd(model)[:2], dt), band_hz[1])
        if res:
            f, zeta = res[0]
            out += [notch(f, zeta, zp, dt) for zp in (max(0.3, 2 * zeta), 0.7) if zp > zeta]
    if "lead" in filters and math.isfinite(w_gc) and w_gc > 0:
        for fc in (w_gc / (2 * math.pi), w_gc / math.pi):
            if fc * math.sqrt(3.0) < 0.45 / dt:
                out.append(lead(fc, 3.0, dt))
    return out


def design_pid(model, dt: float, *, gm_min_db: float = 6.0, pm_min_deg: float = 45.0,
               ms_max: float = 2.0, uncertainty: Uncertainty | None = None,
               kinds: tuple[str, ...] = ("PI", "PID"), band_hz: tuple[float, float] = (0.5, 5.0),
               bounds: dict | None = None, n_grid: int = 13, n_omega: int = 400,
               kd_min_gain_db: float = 0.5, start=None, max_hf_gain: float = math.inf,
               filters: tuple[str, ...] = (), filter_min_gain_db: float = 0.5,
               tuner_box: float = 0.0, ki_corner_min_hz: float = 0.0, also=()) -> Design:
    """Design the incremental PID (eq. 3.1) for ``model`` with robust margins.

    Parameters
    ----------
    model : control.TransferFunction or LTI
        Discrete plant (rad/s per unit of the command the PID writes), sample time ``dt``;
        e.g. ``arx_tf(a, b, dt, delay=1, gain=ident_y_scale)``.
    dt : float
        Controller period (s).
    gm_min_db, pm_min_deg, ms_max : float
        Upward gain margin, phase margin (smallest over crossovers) and sensitivity peak the
        loop must meet on every corner of ``uncertainty``.
    uncertainty : Uncertainty, optional
        Gain and extra-delay uncertainty; default ``Uncertainty()`` (+-30 %, one sample).
    kinds : tuple of str
        Structures to try, ``"PI"`` (Kd = 0) and/or ``"PID"``.
    band_hz : (float, float)
        Band of the hull's motion over which the mean ``log|S|`` is minimised.
    bounds : dict, optional
        ``{"kp": (lo, hi), "ki": ..., "kd": ...}`` of the search (effective gains); default
        ``kp`` 1e-2..1e3, ``ki`` 1e-4..1e2, ``kd`` 1e-2..1e2.
    n_grid, n_omega : int
        Points per axis of the coarse grid (Kd gets half) and of the frequency grid.
    kd_min_gain_db : float
        ``"PID"`` is chosen only when its objective is this much better than ``"PI"``'s.
    start : (float, float, float) or Design, optional
        Gains of an earlier design: refine from there, and search the grid only when that
        ends infeasible (the redesign during a run). A :class:`Design` starts only the
        candidate with its filter kind; the others search their grid.
    max_hf_gain : float
        Bound on the controller's gain at Nyquist ``|C(-1) F(-1)|`` (command per rad/s of
        error): the measurement noise limit (inf: none).
    filters : tuple of str
        Filters on the PID output to try, ``"notch"`` (at the model's least damped resonance)
        and/or ``"lead"``; one is kept only when its design beats the one without by
        ``filter_min_gain_db`` in the objective.
    tuner_box : float
        With ``> 0``: every corner of the box ``gains x [1 - tuner_box, 1 + tuner_box]`` must
        meet the constraints too (the tuner adapts inside it); the result's ``box`` is then the
        largest such half-width around the designed gains (at most 0.95).
    ki_corner_min_hz : float
        Floor on the integral action: the PI's corner ``Ki / (Kp dt)`` at or above this
        frequency, or a tenth of the nominal loop's bandwidth where that is lower (0: none; the
        designer's default is 2 Hz).
    also : sequence of control.TransferFunction
        More models (same ``dt``) on whose every corner the constraints must hold as well; the
        objective stays on ``model`` (the designer's earlier hand-overs' models, ``hold_models``).

    Returns
    -------
    Design
        Gains, filter, python-control's figures on the nominal and worst corner, ``met``.
    """
    unc = uncertainty if uncertainty is not None else Uncertainty()
    if not (gm_min_db >= 0 and pm_min_deg >= 0 and ms_max >= 1 and max_hf_gain > 0):
        raise ValueError("design_pid: needs gm_min_db >= 0, pm_min_deg >= 0, ms_max >= 1, "
                         "max_hf_gain > 0")
    if not kinds or any(k not in ("PI", "PID") for k in kinds):
        raise ValueError(f"design_pid: kinds must be 'PI' and/or 'PID', got {kinds!r}")
    if any(f not in ("notch", "lead") for f in filters):
        raise ValueError(f"design_pid: filters must be 'notch' and/or 'lead', got {filters!r}")
    if not 0.0 <= tuner_box < 1.0:
        raise ValueError(f"design_pid: tuner_box must be in [0, 1), got {tuner_box!r}")
    if not 0.0 <= ki_corner_min_hz < 0.5 / dt:
        raise ValueError("design_pid: ki_corner_min_hz must be in [0, Nyquist), got "
                         f"{ki_corner_min_hz!r}")
    b = {"kp": (1e-2, 1e3), "ki": (1e-4, 1e2), "kd": (1e-2, 1e2)}
    b.update(bounds or {})
    spec = {"gm_min_db": float(gm_min_db), "pm_min_deg": float(pm_min_deg),
            "ms_max": float(ms_max), "gain_uncertainty": unc.gain, "extra_delay": unc.delay,
            "band_hz": list(band_hz), "max_hf_gain": float(max_hf_gain),
            "tuner_box": float(tuner_box), "ki_corner_min_hz": float(ki_corner_min_hz)}

    def solve(filt):
        prob = _Problem(model, dt, unc, band_hz, n_omega, spec, filt, tuner_box, also)
        s0 = start
        if isinstance(start, Design):  # its gains fit only a loop with the same filter kind
            s0 = start.gains if start.filter.kind == filt.kind else None
        # the floor only where the design without it misses it: its penalty, even where it
        # does not bind at the end, moves the search's path (a PID that met the floor was lost)
        floor_w, prob.ki_corner_w = prob.ki_corner_w, 0.0
        choice = _best_structure(prob, kinds, b, n_grid, s0, kd_min_gain_db)
        prob.ki_corner_w = floor_w
        if prob.integral_deficit(choice[1]) > 0.0:
            choice = _best_structure(prob, kinds, b, n_grid, s0, kd_min_gain_db)
        return prob, choice

    prob, choice = solve(IDENTITY)
    base, probs = choice, [prob]
    if filters:  # a filter must beat the design without one by the margin, and the others
        for filt in _filter_candidates(model, dt, filters, band_hz,
                                       loop_figures(model, base[1], dt).w_gc):
            p2, c2 = solve(filt)
            probs.append(p2)
            if _better(c2[1:], base[1:], filter_min_gain_db) and (
                    choice is base or _better(c2[1:], choice[1:], 0.0)):
                prob, choice = p2, c2
    kind, g, _, f = choice
    filt = prob.filt
    box = 0.0
    if tuner_box > 0 and prob.violation(g) == 0.0:
        lo, hi = tuner_box, 0.95  # the largest box: bisection on its half-width
        prob.box = hi
        if prob.violation(g) == 0.0:
            lo = hi
        for _ in range(12 if lo < hi else 0):
            prob.box = 0.5 * (lo + hi)
            lo, hi = (prob.box, hi) if prob.violation(g) == 0.0 else (lo, prob.box)
        box = lo
    figs = []
    for j, m in enumerate((model, *also)):
        for i, gc in enumerate(_box_corners(g, box)):
            for cg, cd in unc.corners():
                figs.append(loop_figures(m, gc, dt, gain=cg, extra_delay=cd, filt=filt))
                figs[-1].gains = tuple(gc) if i else None
                figs[-1].model = j

    def slack(x: LoopFigures) -> float:
        if not x.stable:
            return -math.inf
        return min(x.gm_db - gm_min_db, (x.pm_deg - pm_min_deg) / 7.5,
                   (ms_max - x.ms) * 6.0, 20 * math.log10(max_hf_gain / x.hf_gain))

    worst = min(figs, key=slack)
    hf = figs[0].hf_gain
    deficit = prob.integral_deficit(g)
    met = deficit == 0.0 and all(x.meets(gm_min_db, pm_min_deg, ms_max)
                                 and x.hf_gain <= max_hf_gain * (1 + 1e-9) for x in figs)
    reason = ""
    if deficit > 0.0:
        reason = (f"the integral's corner is {10 ** deficit:.3g}x below its floor "
                  f"({ki_corner_min_hz:g} Hz)")
    elif not met:
        reason = (f"no gains meet the constraints on every corner; closest: "
                  f"{f'earlier model {worst.model}, ' if worst.model else ''}gain "
                  f"x{worst.gain:g}, +{worst.extra_delay} sample(s)"
                  f"{'' if worst.gains is None else ', box corner'}: stable={worst.stable}, "
                  f"GM {worst.gm_db:.2f} dB, PM {worst.pm_deg:.1f} deg, Ms {worst.ms:.2f}, "
                  f"gain at Nyquist {worst.hf_gain:.3g}")
    return Design(kind=kind, kp=float(g[0]), ki=float(g[1]), kd=float(g[2]), met=met,
                  objective_db=f, nominal=figs[0], worst=worst, corners=figs, spec=spec,
                  reason=reason, evaluations=sum(p.n for p in probs),
                  filter=filt, box=box, hf_gain=hf, pid_objective_db=base[3])
