"""Frequency-response experiment on a plant: the honest check of the identifier (3.3.1).

A periodic multisine (Schroeder phases, lines on exact DFT bins of one period) is added to the
command of a plain incremental PI loop (3.1 with fixed gains) that holds the axis at a stated
operating point (a constant rate bias, so that the axis slides in one direction and Coulomb
friction is a constant torque -- the regime in which the thesis' identifier trains, above
1 deg/s). After the transient has settled, the plant's frequency response at each excited line
is the ratio of the averaged spectra of the measured output and of the command actually
written, ``G(e^{jw}) = mean_p Y_p(w) / mean_p U_p(w)`` over ``p`` periods: in closed loop the
excitation is the instrument, so the ratio is unbiased by the feedback.

Sampling convention (the same as the co-simulation master's): at period ``k`` the loop reads
``y(k)``, writes ``u(k)``, then the plant advances by ``h``. ``y(k)`` depends on
``u(k-1), u(k-2), ...``, so the measured ratio is the sampled plant including its one-sample
hold delay -- directly comparable with the ZOH discretisation of the documented model and with
the identified ARX model taken with ``delay = 1``.

Works with any object following the :class:`cosim.plant.Plant` protocol: the built-in FMU
(:func:`fmu_experiment`), a third-party FMU, or :class:`DiscreteLTIPlant` for tests.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from cosim.plant import PlantBase

__all__ = [
    "AXIS_SIGNALS", "Multisine", "multisine", "FrequencyExperiment", "frd_from_dict",
    "measure_frequency_response", "DiscreteLTIPlant", "documented_model", "documented_from_plant",
    "fit_figures", "fmu_experiment",
]

#: FMU variable names per axis: (command input, feedback output, relative rate, friction scale)
AXIS_SIGNALS = {
    "elevation": ("u_el", "gyro_el", "rel_rate_el", "friction_scale_el"),
    "traverse": ("u_tr", "gyro_tr", "rel_rate_tr", "friction_scale_tr"),
}


@dataclass
class Multisine:
    """One period of a multisine on exact DFT bins."""

    signal: np.ndarray  # one period, peak = amplitude
    bins: np.ndarray  # DFT bin index of each line
    dt: float

    @property
    def period_s(self) -> float:
        return len(self.signal) * self.dt

    @property
    def freqs_hz(self) -> np.ndarray:
        return self.bins / self.period_s

    @property
    def omega(self) -> np.ndarray:
        return 2 * math.pi * self.freqs_hz


def multisine(dt: float, period_s: float, f_min_hz: float, f_max_hz: float, *,
              n_lines: int = 40, amplitude: float = 0.1) -> Multisine:
    """Log-spaced lines between ``f_min_hz`` and ``f_max_hz`` with Schroeder phases.

    Lines are rounded to integer multiples of ``1 / period_s`` (duplicates dropped), so each
    is periodic in the record; the peak of the period is scaled to ``amplitude``.
    """
    n = int(round(period_s / dt))
    if n < 8:
        raise ValueError(f"multisine: period_s={period_s} is shorter than 8 samples of {dt}")
    f0 = 1.0 / (n * dt)
    kmin = max(1, int(math.ceil(f_min_hz / f0)))
    kmax = min(n // 2 - 1, int(math.floor(f_max_hz / f0)))
    if kmax < kmin:
        raise ValueError(f"multisine: no DFT line between {f_min_hz} and {f_max_hz} Hz "
                         f"for a {period_s} s period")
    bins = np.unique(np.round(np.geomspace(kmin, kmax, n_lines)).astype(int))
    m = len(bins)
    phases = -math.pi * np.arange(m) * (np.arange(m) + 1) / m  # Schroeder
    t = np.arange(n)
    sig = np.cos(2 * math.pi * np.outer(t, bins) / n + phases).sum(axis=1)
    sig *= amplitude / np.max(np.abs(sig))
    return Multisine(signal=sig, bins=bins, dt=dt)


@dataclass
class FrequencyExperiment:
    """Result of :func:`measure_frequency_response`."""

    frd: control.FrequencyResponseData
    omega: np.ndarray  # rad/s
    response: np.ndarray  # complex G at omega
    std: np.ndarray  # standard deviation of the per-period estimates (|.|)
    excitation: Multisine
    operating_point: dict[str, Any]
    time: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    aux: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def as_dict(self) -> dict[str, Any]:
        return {
            "freq_hz": (self.omega / (2 * math.pi)).tolist(),
            "omega_rad_s": self.omega.tolist(),
            "re": self.response.real.tolist(),
            "im": self.response.imag.tolist(),
            "mag": np.abs(self.response).tolist(),
            "phase_deg": np.degrees(np.angle(self.response)).tolist(),
            "std_mag": self.std.tolist(),
            "dt": self.excitation.dt,
            "operating_point": self.operating_point,
        }


def frd_from_dict(d: dict[str, Any]) -> control.FrequencyResponseData:
    """Inverse of :meth:`FrequencyExperiment.as_dict` (JSON written by ``cosim identify``)."""
    resp = np.asarray(d["re"]) + 1j * np.asarray(d["im"])
    return control.frd(resp, np.asarray(d["omega_rad_s"]), dt=d.get("dt"))


def measure_frequency_response(
    plant, *, dt: float, input_name: str, output_name: str, excitation: Multisine,
    periods: int = 4, settle_s: float = 1.0, bias_rate: float = 0.0, kp: float = 2.0,
    ki: float = 0.02, extra_inputs: dict[str, float] | None = None,
    aux_outputs: Sequence[str] = (), start_time: float = 0.0,
) -> FrequencyExperiment:
    """Run the multisine experiment on ``plant`` (Plant protocol) and return the FRD.

    Parameters
    ----------
    plant : cosim.plant.Plant
        Configured here with inputs ``[input_name, *extra_inputs]`` and outputs
        ``[output_name, *aux_outputs]``; activated, stepped, deactivated (not closed).
    dt : float
        Period (s) of the loop; also the sample time of the FRD.
    excitation : Multisine
        Added to the PI loop's command; its period must be a whole number of ``dt``.
    periods : int
        Periods averaged after the settling time.
    bias_rate : float
        Rate command of the holding loop (rad/s): the operating point.
    kp, ki : float
        Gains of the holding loop (3.1 with ``Kd = 0``), command per rad/s.
    extra_inputs : dict, optional
        Constant values for further plant inputs (e.g. ``speed_kmh``, friction scale).
    """
    extra_inputs = dict(extra_inputs or {})
    inputs = [input_name, *extra_inputs]
    outputs = [output_name, *aux_outputs]
    plant.configure(inputs, outputs)
    n_per = len(excitation.signal)
    n_settle = int(math.ceil(settle_s / dt / n_per)) * n_per
    n = n_settle + periods * n_per
    u = np.zeros(n)
    y = np.zeros(n)
    aux = np.zeros((n, len(aux_outputs)))
    out = np.zeros(len(outputs))
    vals = np.zeros(len(inputs))
    vals[1:] = list(extra_inputs.values())
    e1 = 0.0
    upi = 0.0
    t = start_time
    plant.activate(start_time)
    try:
        for k in range(n):
            plant.read(out)
            y[k] = out[0]
            aux[k] = out[1:]
            e = bias_rate - out[0]
            upi = min(1.0, max(-1.0, upi + kp * (e - e1) + ki * e))  # eq. 3.1, Kd = 0
            e1 = e
            u[k] = min(1.0, max(-1.0, upi + excitation.signal[k % n_per]))
            vals[0] = u[k]
            plant.write(vals)
            plant.advance(t, dt)
            t = start_time + (k + 1) * dt
    finally:
        plant.deactivate()
    seg_u = u[n_settle:].reshape(periods, n_per)
    seg_y = y[n_settle:].reshape(periods, n_per)
    U = np.fft.rfft(seg_u, axis=1)[:, excitation.bins]
    Y = np.fft.rfft(seg_y, axis=1)[:, excitation.bins]
    G = Y.mean(axis=0) / U.mean(axis=0)
    Gp = Y / U
    std = np.abs(Gp - G).std(axis=0) if periods > 1 else np.zeros(len(G))
    w = excitation.omega
    frd = control.frd(G, w, dt=dt)
    return FrequencyExperiment(
        frd=frd,
        omega=w,
        response=G,
        std=std,
        excitation=excitation,
        operating_point={
            "bias_rate_rad_s": bias_rate,
            "holding_loop": {"kp": kp, "ki": ki},
            "amplitude": float(np.max(np.abs(excitation.signal))),
            "period_s": excitation.period_s,
            "periods": periods,
            "settle_s": n_settle * dt,
            **{k: float(v) for k, v in extra_inputs.items()},
        },
        time=start_time + np.arange(n) * dt,
        u=u,
        y=y,
        aux={name: aux[:, i] for i, name in enumerate(aux_outputs)},
    )


class DiscreteLTIPlant(PlantBase):
    """A known discrete linear model behind the plant seam (for tests and examples).

    ``read`` gives ``y(k) = C x(k) + D u(k-1)``, ``advance`` applies the input written last:
    ``x(k+1) = A x(k) + B u(k)`` -- the sampling convention of an FMU stepped by the master.
    """

    def __init__(self, sys, input_name: str = "u", output_name: str = "y"):
        ss = control.ss(sys)
        self.A, self.B = np.asarray(ss.A), np.asarray(ss.B)[:, 0]
        self.C, self.D = np.asarray(ss.C)[0], float(np.asarray(ss.D)[0, 0])
        self.input_name, self.output_name = input_name, output_name
        self.x = np.zeros(self.A.shape[0])
        self.u = 0.0
        self._in_idx = 0

    def configure(self, inputs, outputs, key_paths=None):
        if self.input_name not in inputs or list(outputs) != [self.output_name]:
            raise ValueError(f"DiscreteLTIPlant: has input {self.input_name!r} and output "
                             f"{self.output_name!r}, asked for {inputs} / {outputs}")
        self._in_idx = list(inputs).index(self.input_name)

    def activate(self, start_time):
        self.x[:] = 0.0
        self.u = 0.0

    def read(self, out):
        out[0] = self.C @ self.x + self.D * self.u

    def write(self, values):
        self.u = float(values[self._in_idx])

    def advance(self, t, h):
        self.x = self.A @ self.x + self.B * self.u

    def set_value(self, name, value):
        raise KeyError(name)

    def deactivate(self):
        pass

    def close(self):
        pass


# ------------------------------------------------------------------ documented linearization
def documented_model(j_kgm2: float, torque_max_nm: float, viscous_nms: float, dt: float):
    """Rigid axis with viscous friction: ``G(s) = Tmax / (J s + c)``, rad/s per unit command.

    Returns ``(G_continuous, G_zoh)``; the ZOH discretisation at ``dt`` is the sampled plant
    in the loop's convention (see the module docstring).
    """
    gc = control.tf([torque_max_nm], [j_kgm2, viscous_nms])
    return gc, control.sample_system(gc, dt, method="zoh")


#: candidate FMU parameter names for the documented model, per axis suffix
_PARAM_CANDIDATES = {
    "J": ("inertia_{ax}_kgm2", "J_{ax}", "inertia_{ax}", "j_{ax}_kgm2"),
    "Tmax": ("max_torque_{ax}_nm", "torque_max_{ax}_nm"),
    "c": ("viscous_{ax}_nms", "viscous_friction_{ax}_nms", "viscous_{ax}_nm_s",
          "viscous_{ax}", "damping_{ax}_nms"),
}


def documented_from_plant(plant, axis: str, dt: float, overrides: dict | None = None):
    """Documented linearization from the FMU's start values (names searched, see below).

    ``plant`` needs ``start_value(name)`` (:class:`cosim.fmu_plant.FmuPlant`). Parameter
    names tried per quantity are in ``_PARAM_CANDIDATES`` (suffix ``el``/``tr``); values in
    ``overrides`` (keys ``J``, ``Tmax``, ``c``) win. Returns ``(values, G_c, G_zoh)``.
    """
    ax = {"elevation": "el", "traverse": "tr"}.get(axis, axis)
    vals: dict[str, float] = {}
    names = set()
    if hasattr(plant, "variables"):
        names = set(getattr(plant.variables, "by_name", {}))
    for key, cands in _PARAM_CANDIDATES.items():
        for c in cands:
            name = c.format(ax=ax)
            v = None
            if not names or name in names:
                try:
                    v = plant.start_value(name)
                except Exception:  # noqa: BLE001 - name absent in this FMU
                    v = None
            if v is not None:
                vals[key] = float(v)
                vals[key + "_name"] = name
                break
    vals.update(overrides or {})
    missing = [k for k in ("J", "Tmax", "c") if k not in vals]
    if missing:
        raise KeyError(f"documented model of axis {axis!r}: no FMU parameter for {missing} "
                       f"(tried {[_PARAM_CANDIDATES[m] for m in missing]})")
    gc, gd = documented_model(vals["J"], vals["Tmax"], vals["c"], dt)
    return vals, gc, gd


def fit_figures(omega: np.ndarray, measured: np.ndarray, model: np.ndarray,
                band: tuple[float, float] | None = None) -> dict[str, float]:
    """Relative error of |G| and phase error (deg) of ``model`` against ``measured``.

    Over all lines and, if ``band`` (rad/s) is given, over the lines inside it (e.g. a
    decade around the loop's crossover).
    """
    rel = np.abs(model) / np.abs(measured) - 1.0
    ph = np.degrees(np.angle(model / measured))

    def stats(m):
        if not np.any(m):
            return {}
        return {
            "mag_rel_err_median": float(np.median(np.abs(rel[m]))),
            "mag_rel_err_max": float(np.max(np.abs(rel[m]))),
            "phase_err_median_deg": float(np.median(np.abs(ph[m]))),
            "phase_err_max_deg": float(np.max(np.abs(ph[m]))),
            "lines": int(np.sum(m)),
        }

    out = {"all": stats(np.ones(len(omega), bool))}
    if band is not None:
        out["band"] = stats((omega >= band[0]) & (omega <= band[1]))
        out["band_rad_s"] = [float(band[0]), float(band[1])]
    out["rel_mag_err"] = rel.tolist()
    out["phase_err_deg"] = ph.tolist()
    return out


def fmu_experiment(
    axis: str = "elevation",
    *,
    fmu: str = "builtin",
    parameters: dict[str, Any] | None = None,
    dt: float = 1e-3,
    f_min_hz: float = 0.5,
    f_max_hz: float = 200.0,
    period_s: float = 2.0,
    periods: int = 3,
    amplitude: float = 0.1,
    bias_rate: float = 0.05,
    kp: float = 2.0,
    ki: float = 0.02,
    speed_kmh: float = 0.0,
    friction_scale: float | None = None,
    n_lines: int = 40,
):
    """The experiment on an FMU at a stated operating point (default: the built-in plant).

    Operating point: flat terrain (``terrain = 0``) at ``speed_kmh`` (default 0: hull at
    rest), gyro noise off, the axis held at ``bias_rate`` (rad/s) by the PI loop, friction as
    modelled unless ``friction_scale`` is given. Returns ``(experiment, plant)``; the plant is
    closed by the caller.
    """
    from fmpy import read_model_description

    from cosim.fmu_plant import resolve_fmu_path
    from cosim.plant import load_plant

    if axis not in AXIS_SIGNALS:
        raise ValueError(f"identify: unknown axis {axis!r} (expected one of "
                         f"{', '.join(AXIS_SIGNALS)})")
    u_name, y_name, rel_name, fs_name = AXIS_SIGNALS[axis]
    known = {v.name for v in read_model_description(
        str(resolve_fmu_path(fmu)), validate=False).modelVariables}
    # operating-point defaults, where the FMU has such parameters (third-party FMUs may not)
    params = {k: v for k, v in {"terrain": 0, "gyro_noise_sigma_dps": 0.0}.items() if k in known}
    params.update(parameters or {})
    plant = load_plant("fmu", {"fmu": fmu, "parameters": params}, path="plant",
                       rate_hz=1.0 / dt, seed=0, out_dir=None)
    extra = {"speed_kmh": speed_kmh} if "speed_kmh" in known else {}
    if friction_scale is not None:
        extra[fs_name] = friction_scale
    ex = multisine(dt, period_s, f_min_hz, f_max_hz, n_lines=n_lines, amplitude=amplitude)
    res = measure_frequency_response(
        plant, dt=dt, input_name=u_name, output_name=y_name, excitation=ex, periods=periods,
        bias_rate=bias_rate, kp=kp, ki=ki, extra_inputs=extra, aux_outputs=(rel_name,),
    )
    res.operating_point.update({"axis": axis, "fmu": fmu, "terrain": 0, "parameters": params})
    rel = res.aux[rel_name][-periods * len(ex.signal):]
    res.operating_point["rel_rate_min_rad_s"] = float(np.min(rel))
    res.operating_point["rel_rate_max_rad_s"] = float(np.max(rel))
    return res, plant
