"""Linear models of one control loop with python-control: identified plant, PID, loop, margins.

The identifier (thesis 3.27) learns

``y(k) = (a0 + a1 z^-1 + ... + ar z^-r) / (1 + b1 z^-1 + ... + br z^-r) u(k)``

and the low-level controller is the incremental PID (eq. 3.1)

``u(k) = u(k-1) + Kp (e(k) - e(k-1)) + Ki e(k) + Kd (e(k) - 2 e(k-1) + e(k-2))``,

i.e. ``C(z) = [Kp (1 - z^-1) + Ki + Kd (1 - z^-1)^2] / (1 - z^-1)``.

Polynomial ordering: python-control takes polynomials in *positive* powers of z, highest first.
Numerator and denominator of 3.27 both have r + 1 coefficients, so multiplying both by
:math:`z^r` gives ``num = [a0, ..., ar]``, ``den = [1, b1, ..., br]`` unchanged. A pure delay of
``delay`` samples (the identifier's input may lag the command the loop writes, see
:func:`arx_tf`) appends ``delay`` zeros to the denominator.

Margins, sensitivity peak and bandwidth are evaluated at the controller period; frequencies are
in rad/s (python-control's convention for discrete systems) unless a name says ``_hz``.

Why this module is long: every analysis here works on the same two objects, the ARX model
and the PID of eq. 3.1 as python-control systems; split apart, each part would import the
other's conversions.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import control
import numpy as np

__all__ = [
    "STABILITY_TOL", "arx_tf", "pid_polynomials", "pid_tf", "closed_loop_poles", "omega_grid",
    "freqresp", "time_constants", "dc_gain", "Margins", "margins", "grid_margins", "LoopAnalysis",
    "analyze_loop", "step_responses", "json_float",
]

#: stability tolerance on the closed-loop spectral radius
STABILITY_TOL = 1e-9


def arx_tf(
    a, b, dt: float, *, delay: int = 0, gain: float = 1.0
) -> control.TransferFunction:
    """The identified plant of 3.27 as a discrete :class:`control.TransferFunction`.

    Parameters
    ----------
    a : array_like
        Numerator weights ``a0 .. ar`` (the identifier's ``w1 .. w_{r+1}``).
    b : array_like
        Denominator weights ``b1 .. br`` (``w_{r+2} .. w_{2r+1}``).
    dt : float
        Sample time, the controller period (s).
    delay : int, optional
        Extra samples of input delay between the command the loop writes and the ``u`` the
        identifier regresses on (``z^-delay``), by default 0. The project's identifier
        predicts ``y(k)`` from the commands written at ``k-1 .. k-1-r``, so the loop sees
        ``delay = 1`` (see :func:`identified_plant`).
    gain : float, optional
        Output scale: the identifier works on ``y / ident_y_scale``; ``gain = ident_y_scale``
        gives the plant in rad/s per unit command. By default 1.

    Returns
    -------
    control.TransferFunction
        ``gain (a0 z^r + ... + ar) / (z^r + b1 z^{r-1} + ... + br) * z^-delay``.
    """
    a = np.atleast_1d(np.asarray(a, dtype=float))
    b = np.atleast_1d(np.asarray(b, dtype=float))
    r = max(len(a) - 1, len(b))
    num = np.zeros(r + 1)
    num[: len(a)] = a * gain
    den = np.zeros(r + 1 + delay)
    den[0] = 1.0
    den[1 : 1 + len(b)] = b
    if not np.all(np.isfinite(num)) or not np.all(np.isfinite(den)):
        raise ValueError(f"arx_tf: non-finite ARX coefficients a={a.tolist()} b={b.tolist()}")
    if not np.any(num):
        num = np.array([0.0])
    return control.tf(num, den, dt)


def pid_polynomials(kp: float, ki: float, kd: float, scale: float = 1.0):
    """Numerator and denominator (positive powers of z) of the incremental PID (eq. 3.1).

    ``C(z) = ((Kp+Ki+Kd) z^2 - (Kp+2Kd) z + Kd) / (z^2 - z)``, each gain multiplied by
    ``scale``. With ``Ki = 0`` the numerator has a root at z = 1 that cancels the
    incremental form's integrator; the cancelled form ``((Kp+Kd) z - Kd) / z`` is returned so
    that a PD loop is not reported as marginally unstable.
    """
    kp, ki, kd = kp * scale, ki * scale, kd * scale
    if ki == 0.0:
        return np.array([kp + kd, -kd]), np.array([1.0, 0.0])
    return np.array([kp + ki + kd, -(kp + 2.0 * kd), kd]), np.array([1.0, -1.0, 0.0])


def pid_tf(kp: float, ki: float, kd: float, dt: float, *, scale: float = 1.0):
    """The incremental PID (eq. 3.1) from error to command as a discrete TransferFunction.

    Parameters
    ----------
    kp, ki, kd : float
        Gains of 3.1 in the units the controller applies them (command per unit error).
    dt : float
        Controller period (s).
    scale : float, optional
        Factor on all three gains (the gain supervisor's ``gain_scale`` and any error
        normalisation of the controller), by default 1.
    """
    num, den = pid_polynomials(kp, ki, kd, scale)
    return control.tf(num, den, dt)


def closed_loop_poles(C: control.TransferFunction, G: control.TransferFunction) -> np.ndarray:
    """Roots of the characteristic polynomial ``den_C den_G + num_C num_G`` (no cancellation)."""
    nc, dc = _nd(C)
    ng, dg = _nd(G)
    char = np.polyadd(np.polymul(dc, dg), np.polymul(nc, ng))
    char = np.trim_zeros(char, "f")
    if len(char) <= 1:
        return np.zeros(0, dtype=complex)
    return np.roots(char)


def _nd(sys: control.TransferFunction):
    num = np.atleast_1d(np.asarray(sys.num[0][0], dtype=float))
    den = np.atleast_1d(np.asarray(sys.den[0][0], dtype=float))
    return num, den


def omega_grid(dt: float, n: int = 2000, w_min: float | None = None) -> np.ndarray:
    """Logarithmic frequency grid (rad/s) from ``w_min`` (default 1e-4 of Nyquist) to Nyquist."""
    w_nyq = math.pi / dt
    w_min = w_nyq * 1e-5 if w_min is None else w_min
    return np.logspace(math.log10(w_min), math.log10(w_nyq), n)


def freqresp(sys: control.TransferFunction, omega: np.ndarray) -> np.ndarray:
    """Complex frequency response of a discrete TF at ``omega`` (rad/s)."""
    num, den = _nd(sys)
    z = np.exp(1j * np.asarray(omega) * sys.dt)
    return np.polyval(num, z) / np.polyval(den, z)


def time_constants(poles: np.ndarray, dt: float) -> list[dict[str, float]]:
    """Continuous equivalents ``s = ln(p) / dt`` of discrete poles, slowest first.

    Poles at the origin (pure delays) are skipped. Each entry has ``pole`` (as
    ``[re, im]``), ``tau_s`` (``-1/Re(s)``, ``inf`` for a pole on the unit circle, negative
    for an unstable pole), ``wn_rad_s`` and ``zeta``.
    """
    out = []
    for p in np.asarray(poles, dtype=complex):
        if abs(p) < 1e-12:
            continue
        s = np.log(p) / dt
        tau = math.inf if abs(s.real) < 1e-300 else -1.0 / s.real
        wn = abs(s)
        out.append(
            {
                "pole": [float(p.real), float(p.imag)],
                "tau_s": float(tau),
                "wn_rad_s": float(wn),
                "zeta": float(-s.real / wn) if wn > 0 else 1.0,
            }
        )
    out.sort(key=lambda d: -abs(d["tau_s"]) if math.isfinite(d["tau_s"]) else -math.inf)
    return out


def dc_gain(sys: control.TransferFunction) -> float:
    """``G(z=1)``; ``inf`` for a pole at z = 1."""
    num, den = _nd(sys)
    d = np.polyval(den, 1.0)
    n = np.polyval(num, 1.0)
    if abs(d) < 1e-14 * max(1.0, np.abs(den).sum()):
        return math.inf if n != 0 else math.nan
    return float(n / d)


@dataclass
class Margins:
    """Stability margins of a loop ``L`` (python-control's ``stability_margins`` + grid).

    ``gm`` is an absolute factor (``gm_db`` in dB), ``pm_deg`` in degrees, crossover
    frequencies in rad/s (``nan`` when there is no crossover); ``sm`` is the stability
    margin = min |1 + L| = 1/Ms; ``ms`` the sensitivity peak; ``bandwidth_rad_s`` the
    -3 dB bandwidth of the complementary sensitivity T = L/(1+L) relative to its DC value.
    """

    gm: float
    gm_db: float
    pm_deg: float
    sm: float
    w_pc: float
    w_gc: float
    w_sm: float
    ms: float
    w_ms: float
    bandwidth_rad_s: float
    gm_up_db: float = math.inf
    pm_min_deg: float = math.inf

    def as_dict(self) -> dict[str, float]:
        return {k: json_float(v) for k, v in asdict(self).items()}


def margins(L: control.TransferFunction, *, omega: np.ndarray | None = None) -> Margins:
    """Gain/phase/stability margins (``control.stability_margins``), Ms and bandwidth of ``L``.

    A phase crossover exactly at Nyquist, which ``stability_margins`` does not report, is taken
    from the grid (``gm``, ``w_pc``). ``gm_up_db`` and ``pm_min_deg`` are the grid's upward
    gain margin and smallest phase margin (:func:`grid_margins`).

    Ms is the peak of ``|1/(1+L)|`` on a dense grid up to Nyquist (plus Nyquist itself); the
    closed-loop bandwidth is the first frequency where ``|T|`` falls 3 dB below ``|T(1)|``
    (``inf`` when it never does below Nyquist).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            gm, pm, sm, wpc, wgc, wms = control.stability_margins(L)
        except Exception:  # noqa: BLE001 - fall back to the grid estimate below
            gm = pm = sm = wpc = wgc = wms = math.nan
    w = omega_grid(L.dt) if omega is None else omega
    w = np.append(w[w < math.pi / L.dt], math.pi / L.dt)  # Nyquist itself is on the grid
    Lw = freqresp(L, w)
    Sw = 1.0 / (1.0 + Lw)
    i = int(np.argmax(np.abs(Sw)))
    ms, wms_grid = float(abs(Sw[i])), float(w[i])
    Tw = np.abs(Lw / (1.0 + Lw))
    t0 = _t_dc(L)
    bw = math.inf
    if math.isfinite(t0) and t0 > 0:
        below = np.nonzero(Tw < t0 / math.sqrt(2.0))[0]
        if len(below):
            j = below[0]
            if j == 0:
                bw = float(w[0])
            else:
                # log-linear interpolation of the -3 dB crossing
                y0, y1 = math.log(Tw[j - 1]), math.log(Tw[j])
                yt = math.log(t0 / math.sqrt(2.0))
                x0, x1 = math.log(w[j - 1]), math.log(w[j])
                bw = float(math.exp(x0 + (yt - y0) * (x1 - x0) / (y1 - y0)))
    gm = float(gm) if gm is not None else math.nan
    gm_up, w_pc_grid, pm_min, _ = grid_margins(Lw, w)
    if not math.isfinite(gm) and math.isfinite(gm_up):
        # python-control misses a phase crossover exactly at Nyquist (L real there)
        gm, wpc = gm_up, w_pc_grid
    return Margins(
        gm=gm,
        gm_db=20 * math.log10(gm) if gm > 0 and math.isfinite(gm) else
        (math.inf if gm == math.inf else math.nan),
        pm_deg=float(pm),
        sm=float(sm) if math.isfinite(sm) else 1.0 / ms,
        w_pc=float(wpc), w_gc=float(wgc), w_sm=float(wms),
        ms=ms, w_ms=wms_grid, bandwidth_rad_s=bw,
        gm_up_db=20 * math.log10(gm_up) if math.isfinite(gm_up) else math.inf,
        pm_min_deg=math.degrees(pm_min) if math.isfinite(pm_min) else math.inf,
    )


def grid_margins(Lw: np.ndarray, omega: np.ndarray) -> tuple[float, float, float, float]:
    """Upward gain margin and smallest phase margin from a frequency response on a grid.

    The upward gain margin is ``min 1/|L|`` over the negative real-axis crossings with
    ``|L| < 1`` (how much the gains may grow); the phase margin of each gain crossover is the
    angle between ``L`` and -1, and the smallest is returned. python-control's
    ``stability_margins`` reports the crossing closest to instability in either direction,
    which for loops with integrators is often a *downward* margin (gm < 1); both are tabled.

    Returns ``(gm_up, w_pc, pm_min, w_gc)`` (rad, rad/s; ``inf``/``nan`` when absent).
    """
    mag = np.abs(Lw)
    ang = np.abs(np.angle(Lw))
    re, im = Lw.real, Lw.imag
    sc = np.nonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (re[:-1] + re[1:] < 0))[0]
    frac = np.abs(im[sc]) / (np.abs(im[sc]) + np.abs(im[sc + 1]) + 1e-300)
    pc = mag[sc] + frac * (mag[sc + 1] - mag[sc])
    wpc = omega[sc] + frac * (omega[sc + 1] - omega[sc])
    if re[-1] < 0 and abs(im[-1]) <= 1e-9 * max(mag[-1], 1e-300):
        pc = np.append(pc, mag[-1])
        wpc = np.append(wpc, omega[-1])
    up = np.nonzero(pc < 1.0)[0]
    gm, w_pc = math.inf, math.nan
    if up.size:
        j = up[np.argmax(pc[up])]
        gm, w_pc = float(1.0 / pc[j]), float(wpc[j])
    d = mag - 1.0
    gc = np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0]
    pm, w_gc = math.inf, math.nan
    if gc.size:
        f = np.abs(d[gc]) / (np.abs(d[gc]) + np.abs(d[gc + 1]) + 1e-300)
        pms = math.pi - (ang[gc] + f * (ang[gc + 1] - ang[gc]))
        j = int(np.argmin(pms))
        pm, w_gc = float(pms[j]), float(omega[gc[j]] + f[j] * (omega[gc[j] + 1] - omega[gc[j]]))
    return gm, w_pc, pm, w_gc


def _t_dc(L: control.TransferFunction) -> float:
    num, den = _nd(L)
    n1, d1 = np.polyval(num, 1.0), np.polyval(den, 1.0)
    if abs(n1 + d1) < 1e-300:
        return math.nan
    return float(abs(n1 / (n1 + d1)))


@dataclass
class LoopAnalysis:
    """Everything :func:`analyze_loop` computes for one gain set and one identified model."""

    dt: float
    kp: float
    ki: float
    kd: float
    scale: float
    G: control.TransferFunction = field(repr=False)
    C: control.TransferFunction = field(repr=False)
    L: control.TransferFunction = field(repr=False)
    T: control.TransferFunction = field(repr=False)
    S: control.TransferFunction = field(repr=False)
    plant_poles: np.ndarray
    plant_zeros: np.ndarray
    plant_dc_gain: float
    plant_time_constants: list[dict[str, float]]
    cl_poles: np.ndarray
    spectral_radius: float
    stable: bool
    margins: Margins

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (complex numbers as ``[re, im]``)."""
        return {
            "dt": self.dt,
            "gains": {"kp": self.kp, "ki": self.ki, "kd": self.kd, "scale": self.scale},
            "plant": {
                "poles": _cplx(self.plant_poles),
                "zeros": _cplx(self.plant_zeros),
                "dc_gain": json_float(self.plant_dc_gain),
                "time_constants": self.plant_time_constants[:5],
            },
            "closed_loop": {
                "poles": _cplx(self.cl_poles),
                "spectral_radius": json_float(self.spectral_radius),
                "stable": bool(self.stable),
            },
            "margins": self.margins.as_dict(),
        }


def analyze_loop(a, b, kp: float, ki: float, kd: float, dt: float, *, scale: float = 1.0,
                 delay: int = 1, y_scale: float = 1.0, omega: np.ndarray | None = None,
                 G: control.TransferFunction | None = None) -> LoopAnalysis:
    """Analyse the loop ``L = C G`` of the incremental PID (eq. 3.1) and the ARX model (eq. 3.27).

    Parameters
    ----------
    a, b : array_like
        ARX weights ``a0..ar`` and ``b1..br``.
    kp, ki, kd : float
        PID gains as recorded (the tuner's output).
    dt : float
        Controller period (s).
    scale : float, optional
        Factor on the gains (``gain_scale`` times any error normalisation), by default 1.
    delay : int, optional
        Input delay of the identified model in samples (see :func:`arx_tf`), by default 1
        (the identifier's convention).
    y_scale : float, optional
        The identifier's output normalisation ``ident_y_scale`` (rad/s), by default 1.
    omega : ndarray, optional
        Frequency grid for Ms/bandwidth (rad/s).
    G : control.TransferFunction, optional
        A plant model to use instead of the ARX weights (e.g. the documented linearization
        when the identifier is off); ``a``, ``b``, ``delay`` and ``y_scale`` are then unused.
    """
    if G is None:
        G = arx_tf(a, b, dt, delay=delay, gain=y_scale)
    C = pid_tf(kp, ki, kd, dt, scale=scale)
    L = C * G
    T = control.feedback(L, 1)
    S = control.feedback(control.tf([1.0], [1.0], dt), L)
    cl = closed_loop_poles(C, G)
    rho = float(np.max(np.abs(cl))) if len(cl) else 0.0
    gp = G.poles()
    return LoopAnalysis(
        dt=dt, kp=float(kp), ki=float(ki), kd=float(kd), scale=float(scale),
        G=G, C=C, L=L, T=T, S=S,
        plant_poles=gp, plant_zeros=G.zeros(), plant_dc_gain=dc_gain(G),
        plant_time_constants=time_constants(gp, dt),
        cl_poles=cl, spectral_radius=rho, stable=bool(rho < 1.0 - STABILITY_TOL),
        margins=margins(L, omega=omega),
    )


def step_responses(la: LoopAnalysis, duration_s: float = 0.5):
    """Step responses of the identified plant G and of the closed loop T (command -> rate).

    Returns ``(t, y_G, y_T)``.
    """
    n = max(2, int(round(duration_s / la.dt)) + 1)
    t = np.arange(n) * la.dt
    yg = control.step_response(la.G, timepts=t).outputs
    yt = control.step_response(la.T, timepts=t).outputs
    return t, np.asarray(yg, dtype=float).ravel(), np.asarray(yt, dtype=float).ravel()


def _cplx(x) -> list[list[float]]:
    return [[float(np.real(v)), float(np.imag(v))] for v in np.asarray(x, dtype=complex)]


def json_float(v):
    """Floats for JSON: inf/nan become the strings "inf", "-inf", "nan"."""
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    return v
