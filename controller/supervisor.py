"""Gain-safety supervisor: keeps the tuner's PID gains inside a stable, well-damped region.

Goes beyond the thesis. The thesis warns that gains inside the tuner's limits can destabilise
the loop (5.1.1) and that high learning rates make learning unstable (section 3.2.2, Figures
3.12 and 3.13). :class:`GainSupervisor` checks the tuner's gains ``(Kp, Ki, Kd)`` against the
identifier's current ARX model (eq. 3.27) at a low rate and returns a factor ``s`` in
``(0, 1]`` that the controller applies to all three gains (``gain_scale``), so that the
discrete closed loop of the incremental PID (eq. 3.1) and the identified plant is stable
(every closed-loop root inside ``1 - STABILITY_EPS``: an exact Schur-Cohn test with a small
safety margin) and has at least the configured gain and phase margins and at most the
configured sensitivity peak, on a fixed logarithmic frequency grid up to Nyquist. The loop
model, the margins and the compiled kernels are in :mod:`controller.stability`.

A check evaluates the loop's frequency response once; every candidate ``s`` then costs a
Schur-Cohn recursion and a crossover search. Gains that pass cost one evaluation; otherwise
the check walks the ladder of factors (:attr:`~GainSupervisor.ladder`) down to the first
passing one and refines it in two rounds of eight candidates. :meth:`~GainSupervisor.start`
begins a check and each :meth:`~GainSupervisor.work` does one bounded slice of it (the model
test, the loop polynomials, the frequency response, or at most ``factors_per_slice``
candidates), returning ``None`` until the factor is known; :meth:`~GainSupervisor.check` is
the synchronous form. The tests hold the compiled path to the numpy implementation it
replaced and to python-control.

Conventions and deviations:

* ``y_scale`` is the identifier's output normalisation (``ident_y_scale``) and the loop has
  one sample of transport delay (:data:`LOOP_DELAY`): the identifier predicts ``y(k)`` from
  the commands written at ``k-1 .. k-1-r``. The gains act on the rate error in rad/s times
  ``pid_gain_unit``.
* Policy: stability is a hard requirement, margins a soft one. The largest factor meeting
  all requirements is returned. When none does, a stable loop at the tuner's gains is left
  alone (scaling down does not always add margin: with an integrating plant a PI loop loses
  phase margin as its gains fall); an unstable one gets the stable factor with the smallest
  sensitivity peak; when no factor down to ``min_scale`` stabilises the model's loop (scaling
  cannot help, e.g. an integral-dominated loop whose phase lag does not fall with the gain),
  the gains are held at the last accepted high-frequency gain (see below; 1 before any
  decision) and ``feasible`` is False -- cutting the gains to nothing would leave the axis
  uncontrolled without making the model's loop stable.
* Without a ready model (``ready`` False) or with all gains zero there is nothing to check and
  the factor is 1. An identified model that is itself unusable -- an open-loop pole outside
  ``1 + model_pole_tol`` or a DC gain of the wrong sign (``sign_dydu``), which the LMS
  identifier does produce on closed-loop data with little excitation, and on the data of a loop
  that is going unstable -- is not analysed: the gains are then capped so that the PID's
  high-frequency gain ``2 Kp + Ki + 4 Kd`` (``2 |C(-1)|``) does not exceed the last value
  accepted on a usable model (no cap before the first such decision), and ``model_valid`` is
  False.
"""

from __future__ import annotations

import math

import numpy as np

from .params import AxisParams
from .stability import (
    bisection_candidates_nb,
    eval_scales_nb,
    factor_figures,
    frequency_response_nb,
    loop_polynomials,
    model_poles_ok_nb,
    warm_up,
)

__all__ = ["LOOP_DELAY", "STABILITY_EPS", "GainSupervisor"]

#: samples of transport delay in the loop model: the identifier pairs ``a_0`` with the command
#: written one step before its output (:mod:`controller.identifier`), a fixed structure
LOOP_DELAY = 1
#: safety margin of the stability test: the closed-loop roots must lie within ``1 - this``
STABILITY_EPS = 1e-6

# stages of a check in progress
_IDLE, _MODEL, _POLYS, _FREQ, _LADDER, _BISECT, _DONE = range(7)


class GainSupervisor:
    """Scale back PID gains that would leave the identified closed loop unstable or fragile.

    Parameters
    ----------
    params : controller.AxisParams
        The axis' parameters: the requirements ``supervisor_gain_margin_db``,
        ``supervisor_phase_margin_deg`` and ``supervisor_max_ms``, the bottom of the ladder
        of factors ``supervisor_min_scale``, the model test's ``supervisor_model_pole_tol``
        and ``sign_dydu``, and the loop's scaling ``pid_gain_unit`` and ``ident_y_scale``.
    dt : float
        Controller period (s).
    n_freq : int, optional
        Points of the frequency grid (log-spaced from ``1e-4`` rad/sample to Nyquist).
    factors_per_slice : int, optional
        Candidate factors evaluated by one :meth:`work` slice (default 4).
    """

    def __init__(self, params: AxisParams, dt: float, *, n_freq: int = 240,
                 factors_per_slice: int = 4):
        self.dt = float(dt)
        self.gm_min_db = float(params.supervisor_gain_margin_db)
        self.pm_min_deg = float(params.supervisor_phase_margin_deg)
        self.min_scale = float(params.supervisor_min_scale)
        self.max_ms = float(params.supervisor_max_ms)
        self.delay = LOOP_DELAY
        # the loop gain of the PID: gains act on the rate error in rad/s times pid_gain_unit,
        # the model's output is normalised by ident_y_scale
        self.error_scale = float(params.pid_gain_unit) * float(params.ident_y_scale)
        self.stability_eps = STABILITY_EPS
        self.model_pole_tol = float(params.supervisor_model_pole_tol)
        self.sign = 1.0 if float(params.sign_dydu) >= 0 else -1.0
        if int(factors_per_slice) < 1:
            raise ValueError(f"GainSupervisor: factors_per_slice must be >= 1, "
                             f"got {factors_per_slice!r}")
        self.factors_per_slice = int(factors_per_slice)
        self._hf_accepted: float | None = None
        self._last_key: tuple | None = None
        self._last_result = 1.0
        #: False when the last check found the identified model unusable (see model_ok)
        self.model_valid = True
        self.gm_min = 10.0 ** (self.gm_min_db / 20.0)
        self.pm_min = math.radians(self.pm_min_deg)
        th = np.logspace(-4, math.log10(math.pi), n_freq)
        th[-1] = math.pi
        self.theta = th
        self._nmax = 0
        self._e_re = np.zeros((n_freq, 0))
        self._e_im = np.zeros((n_freq, 0))
        ladder = [1.0]
        while ladder[-1] * 0.5 > self.min_scale:
            ladder.append(ladder[-1] * 0.5)
        ladder.append(self.min_scale)
        self.ladder = np.array(ladder)
        # scratch of the compiled path (sized for the loop polynomial on first use)
        self._l_re = np.zeros(n_freq)
        self._l_im = np.zeros(n_freq)
        self._mag1 = np.zeros(n_freq)
        self._pc_mag = np.zeros(n_freq + 1)
        self._npc = 0
        self._work = np.zeros((2, 0))
        self._rpow_stab = np.ones(0)
        self._rpow_model = np.ones(0)
        self._lad_out = np.zeros((len(ladder), 5))
        self._bis_out = np.zeros((8, 5))
        self._cand = np.zeros(8)
        self._lo_row = np.zeros(5)
        self._stage = _IDLE
        #: number of checks that returned a factor below 1
        self.interventions = 0
        #: False when no factor down to min_scale met the requirements at the last check
        self.feasible = True
        #: figures of the last check (scale, stable, gm_db, pm_deg, ms at the returned scale)
        self.last: dict[str, float] = {}
        #: work() slices of the last completed check (start() not counted)
        self.last_slices = 0
        warm_up()

    # ------------------------------------------------------------------ internals
    def _vander(self, n: int) -> None:
        """``exp(-j theta_i k)`` for ``k = 0 .. n`` (real and imaginary parts), grown as needed."""
        if n > self._nmax:
            e = np.exp(-1j * np.outer(self.theta, np.arange(n + 1)))
            self._e_re = np.ascontiguousarray(e.real)
            self._e_im = np.ascontiguousarray(e.imag)
            self._nmax = n

    def _scratch(self, n1: int) -> None:
        """Size the compiled path's scratch for polynomials of ``n1`` coefficients."""
        if self._work.shape[1] < n1:
            m = max(n1, 16)
            self._work = np.zeros((2, m))
            self._rpow_stab = (1.0 - self.stability_eps) ** -np.arange(m)
            self._rpow_model = (1.0 + self.model_pole_tol) ** -np.arange(m)

    def loop_polys(self, kp, ki, kd, arx_a, arx_b):
        """``(P0, P1, Lnum, Lden)``: char. polynomial ``P0 + s P1`` and the loop's polynomials
        in ``q``, at the tuner's gains (times ``error_scale``); see
        :func:`controller.stability.loop_polynomials`."""
        return loop_polynomials(kp, ki, kd, arx_a, arx_b, self.error_scale, self.delay)

    def _freq_response(self, lnum: np.ndarray, lden: np.ndarray) -> None:
        """Frequency response of the loop at ``s = 1`` into the scratch arrays."""
        n1 = max(len(lnum), len(lden))
        self._vander(n1 - 1)
        self._scratch(n1)
        self._npc = frequency_response_nb(lnum, lden, self._e_re, self._e_im, self._l_re,
                                          self._l_im, self._mag1, self._pc_mag)

    def _eval_nb(self, scales: np.ndarray, i0: int, count: int, stop_on: int,
                 out: np.ndarray) -> int:
        return eval_scales_nb(scales, i0, count, stop_on, self._p0, self._p1, self._rpow_stab,
                              self._l_re, self._l_im, self._mag1, self._pc_mag,
                              self._npc, self.gm_min, self.pm_min, self.max_ms, self._work, out)

    def evaluate(self, kp, ki, kd, arx_a, arx_b, scales) -> list[dict[str, float]]:
        """Stability and grid margins of the loop for each factor in ``scales``.

        Returns one dict per factor with ``scale``, ``stable``, ``gm_db``, ``pm_deg``, ``ms``
        and ``ok`` (all requirements met). Not to be called while a :meth:`start`-ed check is
        in progress (shared scratch).
        """
        if self._stage != _IDLE:
            raise RuntimeError("GainSupervisor.evaluate: a check is in progress; finish it "
                               "with work() or cancel() it first")
        scales = np.ascontiguousarray(np.atleast_1d(np.asarray(scales, dtype=float)))
        self._p0, self._p1, lnum, lden = self.loop_polys(kp, ki, kd, arx_a, arx_b)
        self._freq_response(lnum, lden)
        out = np.zeros((len(scales), 5))
        self._eval_nb(scales, 0, len(scales), 0, out)
        return [factor_figures(s, out[i]) for i, s in enumerate(scales.tolist())]

    # ------------------------------------------------------------------ API
    def model_ok(self, arx_a, arx_b) -> bool:
        """Is the identified model usable: finite, open-loop stable within ``1 + model_pole_tol``
        and with a DC gain of the axis' sign (``sign_dydu``)? A rate plant driven by a torque
        command has a positive, large DC gain; an identified model with the wrong sign or an
        unstable pole says more about the identifier than about the plant."""
        a = np.ascontiguousarray(arx_a, dtype=float)
        b = np.ascontiguousarray(arx_b, dtype=float)
        self._scratch(len(b) + 1)
        if not model_poles_ok_nb(a, b, self._rpow_model, self._work):
            return False
        bq = np.concatenate([[1.0], b])
        return bool(self.sign * a.sum() * bq.sum() > 0.0)

    @property
    def in_progress(self) -> bool:
        """A check has been started and :meth:`work` has not returned its factor yet."""
        return getattr(self, "_stage", _IDLE) != _IDLE

    def cancel(self) -> None:
        """Drop a check in progress (nothing of it is kept; the next :meth:`start` begins
        afresh)."""
        self._stage = _IDLE

    def start(self, kp, ki, kd, arx_a, arx_b, ready: bool) -> None:
        """Begin a check of ``(kp, ki, kd)``; :meth:`work` then computes it in slices.

        Arguments as for :meth:`check`; the weights are copied. A check still in progress is
        dropped.
        """
        a = np.array(arx_a, dtype=float)
        b = np.array(arx_b, dtype=float)
        kp, ki, kd, ready = float(kp), float(ki), float(kd), bool(ready)
        key = (kp, ki, kd, ready, a.tobytes(), b.tobytes())
        self._nslices = 0
        if key == self._last_key:  # frozen tuner and identifier: same answer, no work
            self._stage = _DONE
            self._s = self._last_result
            self._commit = None
            return
        self._key = key
        self._args = (kp, ki, kd, a, b, ready)
        self._stage = _MODEL

    def work(self) -> float | None:
        """One bounded slice of the check begun by :meth:`start`.

        Returns
        -------
        float or None
            None while the check is unfinished, then (once) the factor in ``(0, 1]`` --
            the value :meth:`check` returns for the same arguments and history.

        Slices: (1) the trivial cases and :meth:`model_ok`; (2) the loop polynomials; (3) the
        frequency response; (4...) at most ``k = factors_per_slice`` factors of the ladder,
        then of the two refinement rounds. An intervention takes at most
        ``3 + ceil(11 / k) + 2 ceil(8 / k)`` slices (10 with ``k = 4``).
        """
        st = self._stage
        if st == _IDLE:
            raise RuntimeError("GainSupervisor.work: no check in progress (call start first)")
        self._nslices += 1
        if st == _DONE:
            return self._complete()
        if st == _MODEL:
            return self._work_model()
        if st == _POLYS:
            kp, ki, kd, a, b, _ = self._args
            self._p0, self._p1, self._lnum, self._lden = self.loop_polys(kp, ki, kd, a, b)
            self._stage = _FREQ
            return None
        if st == _FREQ:
            self._freq_response(self._lnum, self._lden)
            self._li = 0
            self._stage = _LADDER
            return None
        if st == _LADDER:
            return self._work_ladder()
        return self._work_bisect()

    def check(self, kp, ki, kd, arx_a, arx_b, ready: bool) -> float:
        """Factor in ``(0, 1]`` to apply to ``(kp, ki, kd)`` (1 = no intervention).

        The synchronous form: :meth:`start`, then :meth:`work` until it returns the factor.

        Parameters
        ----------
        kp, ki, kd : float
            The tuner's gains (before any previous ``gain_scale``).
        arx_a : ndarray
            ARX numerator weights ``a0 .. ar`` (eq. 3.27).
        arx_b : ndarray
            ARX denominator weights ``b1 .. br``.
        ready : bool
            The identifier's model is usable (emulator readiness); without it the gains pass.
        """
        self.start(kp, ki, kd, arx_a, arx_b, ready)
        while True:
            s = self.work()
            if s is not None:
                return s

    # ------------------------------------------------------------------ the slices
    def _finish(self, s: float, last: dict, *, feasible: bool = True, valid: bool = True,
                accept_hf: float | None = None) -> float:
        self._s = float(s)
        self._commit = (last, feasible, valid, accept_hf)
        return self._complete()

    def _complete(self) -> float:
        s = self._s
        if self._commit is not None:
            last, feasible, valid, accept_hf = self._commit
            self.last, self.feasible, self.model_valid = last, feasible, valid
            if accept_hf is not None:
                self._hf_accepted = accept_hf
            self._last_key, self._last_result = self._key, s
        if s < 1.0:
            self.interventions += 1
        self.last_slices = self._nslices
        self._stage = _IDLE
        return s

    def _hf_hold(self, hf: float) -> float:
        s = 1.0
        if self._hf_accepted is not None and hf > self._hf_accepted:
            s = max(self.min_scale, self._hf_accepted / hf)
        return s

    def _work_model(self) -> float | None:
        kp, ki, kd, a, b, ready = self._args
        if not ready or (kp == 0.0 and ki == 0.0 and kd == 0.0):
            return self._finish(1.0, {"scale": 1.0, "checked": 0.0})
        if not (math.isfinite(kp) and math.isfinite(ki) and math.isfinite(kd)):
            return self._finish(self.min_scale, {"scale": self.min_scale, "checked": 1.0},
                                feasible=False)
        self._hf = 2.0 * abs(kp) + abs(ki) + 4.0 * abs(kd)  # |C(z = -1)| x 2: the HF gain
        if not self.model_ok(a, b):
            s = self._hf_hold(self._hf)
            return self._finish(s, {"scale": s, "checked": 0.0, "model_ok": 0.0},
                                feasible=False, valid=False)
        self._stage = _POLYS
        return None

    def _work_ladder(self) -> float | None:
        lad, out, i0 = self.ladder, self._lad_out, self._li
        n = self._eval_nb(lad, i0, min(self.factors_per_slice, len(lad) - i0), 1, out)
        self._li = i0 + n
        idx = self._li - 1
        if out[idx, 4]:  # first factor meeting every requirement
            if idx == 0:
                return self._finish(1.0, {**factor_figures(1.0, out[0]), "checked": 1.0},
                                    accept_hf=self._hf)
            self._lo = float(lad[idx])
            self._lo_row[:] = out[idx]
            self._hi = float(lad[idx - 1])
            self._round = 0
            bisection_candidates_nb(self._lo, self._hi, self._cand)
            self._ci = 0
            self._stage = _BISECT
            return None
        if self._li < len(lad):
            return None
        # no factor meets the margins: never trade a stable loop for a worse one
        first = factor_figures(lad[0], out[0])
        if first["stable"]:
            return self._finish(1.0, {**first, "checked": 1.0}, accept_hf=self._hf)
        ladder = [factor_figures(s, out[i]) for i, s in enumerate(lad.tolist()) if i > 0]
        stable = [r for r in ladder if r["stable"]]
        if not stable:
            # no factor stabilises the model's loop: scaling cannot help, and cutting the
            # gains to nothing leaves the axis uncontrolled; hold the accepted HF gain instead
            s = self._hf_hold(self._hf)
            return self._finish(s, {**ladder[-1], "checked": 1.0, "scale": s}, feasible=False)
        best = min(stable, key=lambda r: r["ms"])
        return self._finish(best["scale"], {**best, "checked": 1.0},
                            accept_hf=best["scale"] * self._hf)

    def _work_bisect(self) -> float | None:
        cand, out, i0 = self._cand, self._bis_out, self._ci
        n = self._eval_nb(cand, i0, min(self.factors_per_slice, len(cand) - i0), 2, out)
        j = i0 + n - 1  # the candidates before j passed
        if j > i0 or out[j, 4]:
            last_ok = j if out[j, 4] else j - 1
            self._lo = float(cand[last_ok])
            self._lo_row[:] = out[last_ok]
        failed = not out[j, 4]
        if failed:
            self._hi = float(cand[j])
        self._ci = i0 + n
        if failed or self._ci == len(cand):
            self._round += 1
            if self._round == 2:  # two rounds of 8 candidates: 1/81 of the bracket
                lo = self._lo
                return self._finish(lo, {**factor_figures(lo, self._lo_row), "checked": 1.0},
                                    accept_hf=lo * self._hf)
            bisection_candidates_nb(self._lo, self._hi, self._cand)
            self._ci = 0
        return None

