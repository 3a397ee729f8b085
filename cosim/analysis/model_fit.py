"""How close the identified model is to the plant where it matters: at the loop's crossover.

The identified ARX model (eq. 3.27, as :func:`cosim.analysis.linear.arx_tf` with ``delay = 1``
and ``gain = ident_y_scale``) is compared with a reference plant, either the documented
linearization (a discrete :class:`control.TransferFunction`, e.g. from
:func:`cosim.freqresp.documented_from_plant`) or the response measured on the FMU (a
:class:`control.FrequencyResponseData`, ``cosim identify``), at the gain crossover of the loop
that the controller's applied gains close around the *reference* plant. Between measured lines
the reference is interpolated in ``log |G|`` and unwrapped phase over ``log omega``.

The convergence criterion is the complex relative error ``|G_model / G_ref - 1| <= tol`` at
the crossover, which bounds both the gain error (``<= tol``) and the phase error
(``<= asin(tol)``, 5.7 deg for 10 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from cosim.analysis.linear import arx_tf, freqresp, omega_grid, pid_tf

__all__ = ["CrossoverFit", "crossover_fit", "fit_along", "reference_response"]


@dataclass(frozen=True)
class CrossoverFit:
    """The identified model against the reference at the loop's gain crossover."""

    omega_c: float  # rad/s, gain crossover of C * G_ref
    gain_err: float  # |G_model| / |G_ref| - 1
    phase_err_deg: float  # angle(G_model / G_ref)
    rel_err: float  # |G_model / G_ref - 1|

    def within(self, tol: float = 0.10) -> bool:
        """Whether the complex relative error is at most ``tol``."""
        return bool(self.rel_err <= tol)


def reference_response(reference, omega: np.ndarray) -> np.ndarray:
    """Complex response of a discrete TF, or of an FRD interpolated, at ``omega`` (rad/s)."""
    omega = np.asarray(omega, dtype=float)
    if isinstance(reference, control.FrequencyResponseData):
        w = np.asarray(reference.omega, dtype=float)
        g = np.asarray(reference.frdata[0, 0, :])
        lw = np.log(w)
        mag = np.exp(np.interp(np.log(omega), lw, np.log(np.abs(g))))
        ph = np.interp(np.log(omega), lw, np.unwrap(np.angle(g)))
        return mag * np.exp(1j * ph)
    return freqresp(reference, omega)


def _omega(reference, dt: float) -> np.ndarray:
    if isinstance(reference, control.FrequencyResponseData):
        return np.asarray(reference.omega, dtype=float)
    return omega_grid(dt, 4000, w_min=1e-2)


def crossover_fit(a, b, kp: float, ki: float, kd: float, dt: float, reference, *,
                  scale: float = 1.0, y_scale: float = 0.05, delay: int = 1) -> CrossoverFit:
    """Gain and phase error of the ARX model ``(a, b)`` at the loop's crossover.

    Parameters
    ----------
    a, b : array_like
        The identifier's weights ``a_0 .. a_r`` and ``b_1 .. b_r`` (normalised units).
    kp, ki, kd : float
        The PID gains of eq. 3.1 as recorded; the loop applies them times ``scale``
        (``gain_scale * pid_gain_unit``).
    dt : float
        Controller period, s.
    reference : control.TransferFunction or control.FrequencyResponseData
        The plant in rad/s per unit command (discrete, period ``dt``), or its measured
        response.
    y_scale : float
        ``ident_y_scale``, rad/s.
    delay : int
        Samples between the command written and the identifier's newest input (1).

    Returns
    -------
    CrossoverFit
        ``omega_c`` is NaN (and the errors too) when ``|C G_ref|`` does not cross 1 on the
        grid.
    """
    omega = _omega(reference, dt)
    g_ref = reference_response(reference, omega)
    lw = np.abs(freqresp(pid_tf(kp, ki, kd, dt, scale=scale), omega) * g_ref)
    down = np.flatnonzero((lw[:-1] >= 1.0) & (lw[1:] < 1.0))
    if len(down) == 0:
        nan = math.nan
        return CrossoverFit(nan, nan, nan, nan)
    i = int(down[0])  # first crossing, log-linear between the two grid points
    f = math.log(lw[i]) / (math.log(lw[i]) - math.log(lw[i + 1]))
    wc = float(math.exp(math.log(omega[i]) + f * (math.log(omega[i + 1]) - math.log(omega[i]))))
    gm = freqresp(arx_tf(a, b, dt, delay=delay, gain=y_scale), np.array([wc]))[0]
    gr = reference_response(reference, np.array([wc]))[0]
    ratio = gm / gr
    return CrossoverFit(wc, float(abs(ratio) - 1.0), float(np.degrees(np.angle(ratio))),
                        float(abs(ratio - 1.0)))


def fit_along(ad, reference, *, every_s: float = 1.0, tol: float = 0.10) -> dict:
    """:func:`crossover_fit` every ``every_s`` along a recorded run, and the time to converge.

    ``ad`` is a :class:`cosim.analysis.run.AxisData`. Returns ``time``, ``rel_err``,
    ``gain_err``, ``phase_err_deg``, ``omega_c`` (arrays) and ``t_converged``: the first grid
    time from which the error stays within ``tol`` to the end of the run (NaN if it does not
    end within it).
    """
    t = np.asarray(ad.time, dtype=float)
    grid = np.arange(t[0] + every_s, t[-1] + 0.5 * every_s, every_s) if len(t) else t
    idx = np.unique(np.minimum(np.searchsorted(t, grid - 1e-9), len(t) - 1))
    fits = [crossover_fit(ad.a[i], ad.b[i], ad.kp[i], ad.ki[i], ad.kd[i], ad.dt, reference,
                          scale=float(ad.gain_scale[i]) * ad.gain_unit, y_scale=ad.y_scale)
            for i in idx]
    rel = np.array([f.rel_err for f in fits])
    ok = rel <= tol  # NaN counts as not within
    bad = np.flatnonzero(~ok)
    if len(bad) == 0:
        t_conv = float(ad.time[idx[0]]) if len(idx) else math.nan
    elif bad[-1] + 1 < len(idx):
        t_conv = float(ad.time[idx[bad[-1] + 1]])
    else:
        t_conv = math.nan
    return {
        "time": ad.time[idx],
        "rel_err": rel,
        "gain_err": np.array([f.gain_err for f in fits]),
        "phase_err_deg": np.array([f.phase_err_deg for f in fits]),
        "omega_c": np.array([f.omega_c for f in fits]),
        "t_converged": t_conv,
    }
