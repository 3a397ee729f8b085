"""Figures of the linear analysis: Bode, Nyquist, pole-zero map, margins vs time, step, 6.2/6.3.

Every function writes one PNG and returns its path. Matplotlib's Agg backend is used, so no
display is needed.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cosim.analysis.linear import LoopAnalysis, freqresp, omega_grid  # noqa: E402

__all__ = ["bode", "fit", "nyquist", "pzmap", "step", "margins_vs_time", "sensitivity"]


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def bode(path, dt: float, curves: list[tuple[str, np.ndarray, np.ndarray, dict]],
         title: str = "", mark_w: float | None = None) -> Path:
    """Bode plot of several responses: ``(label, omega rad/s, complex response, style)``."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for label, w, g, style in curves:
        f = np.asarray(w) / (2 * math.pi)
        ax1.semilogx(f, 20 * np.log10(np.abs(g)), label=label, **style)
        ph = np.degrees(np.unwrap(np.angle(g)))
        ax2.semilogx(f, ph, label=label, **style)
    if mark_w is not None and math.isfinite(mark_w):
        for ax in (ax1, ax2):
            ax.axvline(mark_w / 2 / math.pi, color="grey", ls=":", lw=1)
    lo, hi = ax2.get_ylim()
    ax2.set_ylim(max(lo, -720.0), hi)  # a spurious high-frequency phase roll-off, clipped
    ax1.set_ylabel("|G| (dB, rad/s per unit command)")
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("frequency (Hz)")
    ax1.set_xlim(right=0.5 / dt)
    ax1.grid(True, which="both", alpha=0.3)
    ax2.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=8)
    ax1.set_title(title)
    return _save(fig, path)


def fit(path, omega: np.ndarray, errors: dict[str, tuple[np.ndarray, np.ndarray]],
        band: tuple[float, float] | None = None, title: str = "") -> Path:
    """Relative |G| error and phase error against the measured response, per model."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    f = np.asarray(omega) / (2 * math.pi)
    for label, (rel, ph) in errors.items():
        ax1.semilogx(f, 100 * np.asarray(rel), "o-", ms=3, label=label)
        ax2.semilogx(f, ph, "o-", ms=3, label=label)
    if band is not None:
        for ax in (ax1, ax2):
            ax.axvspan(band[0] / 2 / math.pi, band[1] / 2 / math.pi, color="C2", alpha=0.1,
                       label="crossover band" if ax is ax1 else None)
    ax1.set_ylabel("|G| / |G measured| - 1 (%)")
    ax2.set_ylabel("phase error (deg)")
    ax2.set_xlabel("frequency (Hz)")
    for ax in (ax1, ax2):
        ax.axhline(0, color="k", lw=0.8)
        ax.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=8)
    ax1.set_title(title)
    return _save(fig, path)


def nyquist(path, la: LoopAnalysis, title: str = "") -> Path:
    """Nyquist plot of L = C G (positive frequencies and mirror) with the margins marked."""
    w = omega_grid(la.dt, 4000)
    L = freqresp(la.L, w)
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    ax.plot(L.real, L.imag, "C0", lw=1.2, label="L(e^{jwT}), w > 0")
    ax.plot(L.real, -L.imag, "C0", lw=0.8, ls="--", alpha=0.6, label="w < 0")
    th = np.linspace(0, 2 * math.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="grey", lw=0.8, ls=":", label="unit circle")
    m = la.margins
    ax.plot(-1, 0, "r+", ms=14, mew=2)
    if math.isfinite(m.ms):
        r = 1 / m.ms
        ax.plot(-1 + r * np.cos(th), r * np.sin(th), "r", lw=0.8, alpha=0.7,
                label=f"1/Ms = {r:.3g}")
    if math.isfinite(m.w_gc):
        Lg = complex(freqresp(la.L, np.array([m.w_gc]))[0])
        ax.plot([0, Lg.real], [0, Lg.imag], "g-", lw=1)
        ax.plot(Lg.real, Lg.imag, "go", label=f"PM {m.pm_deg:.1f} deg @ {m.w_gc:.3g} rad/s")
    if math.isfinite(m.w_pc) and math.isfinite(m.gm) and m.gm > 0:
        ax.plot(-1 / m.gm, 0, "mo", label=f"GM {m.gm_db:.1f} dB @ {m.w_pc:.3g} rad/s")
    lim = 2.5
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("Re L")
    ax.set_ylabel("Im L")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title or "Nyquist (zoom on -1)")
    return _save(fig, path)


def pzmap(path, la: LoopAnalysis, title: str = "") -> Path:
    """Poles and zeros of the identified plant and the closed-loop poles, with the unit circle."""
    fig, (ax, axz) = plt.subplots(1, 2, figsize=(11, 5.2))
    for a in (ax, axz):
        th = np.linspace(0, 2 * math.pi, 400)
        a.plot(np.cos(th), np.sin(th), "k", lw=0.8)
        a.plot(la.plant_poles.real, la.plant_poles.imag, "bx", ms=8, label="plant poles")
        a.plot(la.plant_zeros.real, la.plant_zeros.imag, "bo", mfc="none", label="plant zeros")
        a.plot(la.cl_poles.real, la.cl_poles.imag, "r^", ms=6, mfc="none",
               label="closed-loop poles")
        a.grid(True, alpha=0.3)
        a.set_aspect("equal")
    ax.set_xlim(-1.6, 1.6)
    ax.set_ylim(-1.6, 1.6)
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(title or "pole-zero map (z-plane)")
    # zoom near z = 1 where the slow dynamics live: every pole within 0.2 of z = 1 in view
    pts = np.concatenate([la.plant_poles, la.cl_poles, la.plant_zeros])
    near = pts[np.abs(pts - 1.0) < 0.2]
    span = 1.3 * float(np.max(np.abs(near - 1.0))) if near.size else 0.01
    span = max(span, 1e-3)
    axz.set_xlim(1 - span, 1 + 0.5 * span)
    axz.set_ylim(-span, span)
    axz.set_aspect("auto")
    axz.set_title("zoom near z = 1")
    return _save(fig, path)


def step(path, t: np.ndarray, yg: np.ndarray, yt: np.ndarray, title: str = "") -> Path:
    """Step responses of the identified plant G and of the closed loop T."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    ax1.plot(t, yg, "C0")
    ax1.set_ylabel("G step (rad/s)")
    ax2.plot(t, yt, "C1")
    ax2.axhline(1, color="k", lw=0.6, ls=":")
    ax2.set_ylabel("closed loop T step")
    ax2.set_xlabel("time (s)")
    for a in (ax1, ax2):
        a.grid(True, alpha=0.3)
    ax1.set_title(title)
    return _save(fig, path)


def _shade(ax, ivals, color, label):
    first = True
    for t0, t1 in ivals:
        ax.axvspan(t0, max(t1, t0 + 1e-9), color=color, alpha=0.25, lw=0,
                   label=label if first else None)
        first = False


def margins_vs_time(path, tr: dict, title: str = "") -> Path:
    """Margins along the run with unstable (red) and low-margin (orange) intervals shaded."""
    t = tr["time"]
    half = 0.5 * float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    fig, axs = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    bad = np.asarray(tr["stable"]) < 0.5  # margins of an unstable loop mean nothing
    gm = np.where(np.isfinite(tr["gm_up_db"]) & ~bad, tr["gm_up_db"], np.nan)
    pm = np.where(~bad, tr["pm_min_deg"], np.nan)
    ms = np.where(~bad, tr["ms"], np.nan)
    axs[0].plot(t, gm, "C0.-", ms=3, label="upward GM")
    axs[0].axhline(tr["gm_req_db"], color="C0", ls=":", lw=1, label="required")
    axs[0].set_ylabel("gain margin (dB)")
    axs[1].plot(t, pm, "C1.-", ms=3, label="PM (min over crossovers)")
    axs[1].axhline(tr["pm_req_deg"], color="C1", ls=":", lw=1, label="required")
    axs[1].set_ylabel("phase margin (deg)")
    axs[2].plot(t, ms, "C2.-", ms=3, label="Ms (stable loops)")
    axs[2].plot(t, tr["spectral_radius"], "C3.-", ms=3, label="closed-loop spectral radius")
    axs[2].axhline(1, color="k", lw=0.6)
    axs[2].set_yscale("log")
    axs[2].set_ylabel("Ms, |p|max")
    axs[3].plot(t, tr["kp"] * tr["gain_scale"], label="Kp x scale")
    axs[3].plot(t, 10 * tr["ki"] * tr["gain_scale"], label="10 Ki x scale")
    axs[3].plot(t, 10 * tr["kd"] * tr["gain_scale"], label="10 Kd x scale")
    if np.any(tr["gain_scale"] < 1):
        axs[3].plot(t, tr["gain_scale"], "k--", lw=0.8, label="gain_scale")
    axs[3].set_ylabel("gains")
    axs[3].set_xlabel("time (s)")
    def pad(iv):
        return [[a - half, b + half] for a, b in iv]

    for ax in axs:
        _shade(ax, pad(tr["unstable"]), "red", "unstable")
        _shade(ax, pad(tr["low_margin"]), "orange", "low margin")
        _shade(ax, pad(_false_runs(t, tr["ready"])), "grey", "model not ready")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axs[0].set_title(title)
    return _save(fig, path)


def _false_runs(t, ready):
    m = ~np.asarray(ready, dtype=bool)
    if not m.any():
        return []
    d = np.diff(np.r_[0, m.astype(int), 0])
    s, e = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0] - 1
    return [(float(t[i]), float(t[j])) for i, j in zip(s, e, strict=True)]


def sensitivity(path, series, title: str = "", max_points: int = 20000) -> Path:
    """Figure 6.2/6.3: identifier output with the 6.7 and 6.8 error bounds over time."""
    t = series.time
    step_ = max(1, len(t) // max_points)
    sl = slice(None, None, step_)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    ax1.plot(t[sl], series.output[sl], "C0", lw=0.7, label="identifier output o(k)")
    ax1.plot(t[sl], series.max_error[sl], "C3", lw=0.9, label="max error (6.7)")
    ax1.plot(t[sl], -series.max_error[sl], "C3", lw=0.9)
    ax1.plot(t[sl], series.std[sl], "C2", lw=0.9, label="std (6.8)")
    ax1.plot(t[sl], -series.std[sl], "C2", lw=0.9)
    ax1.set_ylabel("rad/s")
    ax1.legend(fontsize=8, loc="upper right")
    ax1.grid(True, alpha=0.3)
    o = np.abs(series.output[sl])
    with np.errstate(divide="ignore", invalid="ignore"):
        ax2.semilogy(t[sl], 100 * series.max_error[sl] / o, "C3", lw=0.5,
                     label="6.7 / |o| (%)")
        ax2.semilogy(t[sl], 100 * series.std[sl] / o, "C2", lw=0.5, label="6.8 / |o| (%)")
    ax2.axhline(1.0, color="k", ls=":", lw=1, label="1 % (thesis)")
    ax2.set_ylabel("error / |output| (%)")
    ax2.set_xlabel("time (s)")
    ax2.legend(fontsize=8, loc="upper right")
    ax2.grid(True, which="both", alpha=0.3)
    ax1.set_title(title)
    return _save(fig, path)
