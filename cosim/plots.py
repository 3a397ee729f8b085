"""The thesis' figure set for one run (matplotlib, PNG, headless).

Per axis (file names ``<axis>_<figure>.png`` in ``plots/``):

- ``gyro``: feedback gyro rate and command over the run, with close-ups of the first and the
  last five seconds (thesis Figures 5.7-5.9, 5.11-5.13);
- ``stab_error``: integrated stabilization error (pointing error, mrad) with the eq. 3.26
  accuracy of the run and of its windows (Figures 5.16, 5.18, 6.5-6.8);
- ``disturbance``: the hull rate about the axis (Figures 3.9, 5.34, 6.4);
- ``gains``: Kp, Ki, Kd of the neural PID tuner (Figures 5.10, 5.14, 5.15, 5.17);
- ``friction``: friction estimate of the compensator vs the plant's true friction, both in
  command units (Figures 3.24, 5.21, 6.9, 6.10);
- ``friction_curve``: with ``friction_estimator = "rls"``, the fitted curve in steady
  sliding against the relative rate at a quarter, half and the end of the run, over the
  plant's friction against the relative rate in the last quarter (docs/controller.md,
  reading 18);
- ``identifier``: identification error of the LMS identifier (Figures 5.19, 5.20);
- ``pid_outputs``: PID output of the real loop and of the emulated linear loop (Figures 5.29,
  5.30).

Figures whose signals were not recorded are skipped.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_run", "MAX_POINTS"]

MAX_POINTS = 10000  # long series are decimated for drawing (envelope kept by min/max pairs)


def _mpl():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _thin(t: np.ndarray, *ys: np.ndarray):
    """Min/max-envelope decimation to about MAX_POINTS points."""
    n = t.size
    if n <= MAX_POINTS:
        return (t, *ys)
    b = int(np.ceil(n / (MAX_POINTS / 2)))
    m = n // b
    tt = np.repeat(t[: m * b].reshape(m, b)[:, 0], 2)
    out = [tt]
    for y in ys:
        r = y[: m * b].reshape(m, b)
        mm = np.empty(2 * m)
        mm[0::2] = r.min(axis=1)
        mm[1::2] = r.max(axis=1)
        out.append(mm)
    return tuple(out)


def _save(fig, path: Path, title: str | None = None) -> Path:
    """Save ``fig`` as PNG through a temporary name (a kill leaves the whole PNG or none)."""
    import matplotlib.pyplot as plt

    from cosim.recording import atomic_open

    try:
        if title:
            fig.suptitle(title, fontsize=9)
        fig.tight_layout()
        with atomic_open(path, "wb") as f:
            # the temporary name has no .png suffix: say the format
            fig.savefig(f, format="png", dpi=110)
    finally:
        plt.close(fig)
    return path


def _finish(ax, ylabel: str, title: str | None = None) -> None:
    """Dress a time plot the way every figure of the set is: title, axis labels, grid,
    legend."""
    if title is not None:
        ax.set_title(title)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)


def _mark_events(ax, run) -> None:
    """A dotted red line at every plant event of the run."""
    for e in run.summary.get("events", []):
        if e.get("kind") == "plant" and e.get("time_s") is not None:
            ax.axvline(e["time_s"], color="r", ls=":", lw=0.8)


def plot_run(run_dir, out_dir: Path | None = None) -> list[Path]:
    """Draw the figure set of a run directory.

    Parameters
    ----------
    run_dir : str or Path
        A run directory (complete, interrupted or killed).
    out_dir : Path, optional
        Where to write the PNGs (default ``run_dir/plots``; created only when there is
        something to draw).

    Returns
    -------
    list of Path
        The PNGs written (empty when fewer than two samples were recorded).
    """
    from cosim.recording import PLOTS_DIR, load_run

    run = load_run(run_dir, mmap=True)
    out_dir = Path(out_dir) if out_dir is not None else run.path / PLOTS_DIR
    s = run.signals
    t = run.time
    if t.size < 2:
        return []
    out_dir.mkdir(parents=True, exist_ok=True)
    plt = _mpl()
    axes = run.axes or sorted({n.split(".")[0] for n in s if n.endswith(".command")})
    mapping = run.config.get("plant", {}).get("mapping", {})
    summ_axes = run.summary.get("axes", {})
    title = run.config.get("title") or run.config.get("source", {}).get("file", run.path.name)
    paths: list[Path] = []
    for axis in axes:
        m = mapping.get(axis, {})
        gname = m.get("gyro") if isinstance(m.get("gyro"), str) else None
        gyro = s.get(f"plant.{gname}") if gname else None
        cmd = s.get(f"{axis}.command")
        sa = summ_axes.get(axis, {})
        lab = axis

        if gyro is not None:
            fig, ax = plt.subplots(3, 1, figsize=(9, 8))
            tt, gg = _thin(t, gyro)
            ax[0].plot(tt, gg, lw=0.5, label=f"feedback gyro ({gname})")
            if cmd is not None and np.any(cmd != 0):
                tc, cc = _thin(t, cmd)
                ax[0].plot(tc, cc, lw=0.8, label="command")
            ax[0].set_title(f"{lab}: feedback gyro rate")
            for a_, (lo, hi) in zip(ax[1:], [(t[0], t[0] + 5), (t[-1] - 5, t[-1])],
                                    strict=True):
                sel = (t >= lo) & (t <= hi)
                a_.plot(t[sel], gyro[sel], lw=0.7, label="feedback gyro")
                if cmd is not None and np.any(cmd != 0):
                    a_.plot(t[sel], cmd[sel], lw=0.7, label="command")
                a_.set_title(f"{lo:.0f}-{hi:.0f} s")
            for a_ in ax:
                _finish(a_, "rate [rad/s]")
            paths.append(_save(fig, out_dir / f"{axis}_gyro.png", title))

            if cmd is not None:
                err = cmd - gyro
                pointing = np.cumsum(err) * run.sample_dt * 1e3
                pointing -= pointing.mean()
                fig, ax = plt.subplots(figsize=(9, 4))
                tt, pp = _thin(t, pointing)
                acc = sa.get("accuracy_mrad")
                ax.plot(tt, pp, lw=0.5, label="integrated rate error")
                txt = [f"whole run {acc:.4f} mrad"] if acc is not None else []
                for wn, w in sa.get("windows", {}).items():
                    if wn != "whole" and w.get("accuracy_mrad") is not None:
                        txt.append(f"{wn} {w['accuracy_mrad']:.4f} mrad")
                fs = sa.get("friction_start_s")
                if fs is not None:
                    ax.axvline(fs, color="k", ls="--", lw=0.8,
                               label="friction compensator on")
                _mark_events(ax, run)
                ax.set_title(f"{lab}: stabilization error (eq. 3.26)\n" + "; ".join(txt),
                             fontsize=9)
                _finish(ax, "pointing error [mrad]")
                paths.append(_save(fig, out_dir / f"{axis}_stab_error.png", title))

        hname = m.get("hull_rate") if isinstance(m.get("hull_rate"), str) else None
        hull = s.get(f"plant.{hname}") if hname else None
        if hull is not None and np.any(hull != 0):
            fig, ax = plt.subplots(figsize=(9, 3.5))
            tt, hh = _thin(t, hull)
            ax.plot(tt, hh, lw=0.5, color="tab:gray", label=f"hull rate ({hname})")
            _mark_events(ax, run)
            _finish(ax, "rate [rad/s]", f"{lab}: disturbance (hull rate about the axis)")
            paths.append(_save(fig, out_dir / f"{axis}_disturbance.png", title))

        if all(f"{axis}.{g}" in s for g in ("kp", "ki", "kd")):
            fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
            for a_, g, name in zip(ax, ("kp", "ki", "kd"), ("K_p", "K_i", "K_d"), strict=True):
                tt, gg = _thin(t, s[f"{axis}.{g}"])
                a_.plot(tt, gg, lw=0.8, label=f"${name}$")
                a_.set_ylabel(f"${name}$ [1/(rad/s)]")
                a_.grid(True, alpha=0.3)
                a_.legend(loc="lower right", fontsize=8)
            ax[0].set_title(f"{lab}: PID gains from the neural tuner")
            ax[-1].set_xlabel("time [s]")
            paths.append(_save(fig, out_dir / f"{axis}_gains.png", title))

        fe = s.get(f"{axis}.friction_estimate")
        if fe is not None and np.any(fe != 0):
            fig, axs = plt.subplots(2, 1, figsize=(9, 6.5))
            ft = m.get("friction_torque")
            tmax = run.config.get("controller", {}).get(axis, {}).get("torque_max_nm")
            truth = s[f"plant.{ft}"] / float(tmax) if ft and f"plant.{ft}" in s and tmax \
                else None
            last = t >= t[-1] - 10.0
            for ax, sel, span in ((axs[0], slice(None), "whole run"), (axs[1], last,
                                                                      "last 10 s")):
                tt, ff = _thin(t[sel], fe[sel])
                ax.plot(tt, ff, lw=0.5, color="tab:red",
                        label="estimated friction (compensator)")
                if truth is not None:
                    tt2, tr = _thin(t[sel], truth[sel])
                    ax.plot(tt2, tr, lw=0.5, color="tab:blue", alpha=0.7,
                            label=f"true friction ({ft} / torque_max)")
                _finish(ax, "friction [command units, -]",
                        f"{lab}: Coulomb friction, estimate vs truth ({span})")
            paths.append(_save(fig, out_dir / f"{axis}_friction.png", title))

        curve = _friction_curve(plt, run, axis, m, lab, title, out_dir)
        if curve is not None:
            paths.append(curve)

        ie = s.get(f"{axis}.ident_error")
        if ie is not None and np.any(ie != 0):
            fig, ax = plt.subplots(figsize=(9, 4))
            tt, ee = _thin(t, ie * 180 / np.pi)
            ax.plot(tt, ee, lw=0.5, label="identification error")
            rd = s.get(f"{axis}.ident_ready")
            if rd is not None and np.any(rd > 0.5):
                ax.axvline(t[np.argmax(rd > 0.5)], color="k", ls="--", lw=0.8,
                           label="identifier ready (emulator starts)")
            _finish(ax, "error [deg/s]", f"{lab}: neural linear system identifier error")
            paths.append(_save(fig, out_dir / f"{axis}_identifier.png", title))

        up, ue = s.get(f"{axis}.u_pid"), s.get(f"{axis}.u_emulator")
        if up is not None and ue is not None and np.any(ue != 0):
            fig, axs = plt.subplots(2, 1, figsize=(9, 6.5))
            last = t >= t[-1] - 20.0
            for ax, sel, span in ((axs[0], slice(None), "whole run"), (axs[1], last,
                                                                      "last 20 s")):
                tt, a1, a2 = _thin(t[sel], up[sel], ue[sel])
                ax.plot(tt, a1, lw=0.5, label="PID output, real system")
                ax.plot(tt, a2, lw=0.5, label="PID output, emulated linear system")
                _finish(ax, "command u [-]",
                        f"{lab}: PID outputs of the real and the emulated loop ({span})")
            paths.append(_save(fig, out_dir / f"{axis}_pid_outputs.png", title))
    return paths


def _friction_curve(plt, run, axis, m, lab, title, out_dir) -> Path | None:
    """The ``friction_curve`` figure, or None without the curve's weights."""
    from controller import AxisParams
    from controller.friction_curve import steady_curve
    from controller.layout import FRICTION_BASIS

    s, t = run.signals, run.time
    names = [f"{axis}.friction_w{j}" for j in range(FRICTION_BASIS)]
    if not all(n in s for n in names):
        return None
    cfg = run.config.get("controller", {}).get(axis, {})
    fr = cfg.get("friction", {})
    p = AxisParams(friction_estimator="rls", **{
        f"friction_{k}": fr[k] for k in ("speed_scale", "rls_step_speed", "rls_presliding_rad")
        if k in fr})
    rel = s.get(f"plant.{m.get('rel_rate')}") if isinstance(m.get("rel_rate"), str) else None
    vmax = (float(np.max(np.abs(rel))) if rel is not None and rel.size
            else 4 * p.friction_speed_scale)
    v = np.linspace(-vmax, vmax, 401)
    v = v[v != 0.0]
    fig, ax = plt.subplots(figsize=(9, 5))
    ft, tmax = m.get("friction_torque"), cfg.get("torque_max_nm")
    if rel is not None and ft and f"plant.{ft}" in s and tmax:
        last = np.flatnonzero(t >= t[0] + 0.75 * (t[-1] - t[0]))
        last = last[:: max(1, last.size // 5000)]
        ax.plot(rel[last] * 180 / np.pi, s[f"plant.{ft}"][last] / float(tmax), ".", ms=1.5,
                color="tab:blue", alpha=0.4, label="plant's friction, last quarter")
    for frac, style in ((0.25, ":"), (0.5, "--"), (1.0, "-")):
        k = min(int(round(frac * (t.size - 1))), t.size - 1)
        w = np.array([s[n][k] for n in names])
        ax.plot(v * 180 / np.pi, steady_curve(p, w, v), style, color="tab:red", lw=1.2,
                label=f"fitted curve at {t[k]:.0f} s")
    _finish(ax, "friction [command units, -]",
            f"{lab}: friction curve fitted by RLS, steady sliding")
    ax.set_xlabel("relative rate [deg/s]")
    return _save(fig, out_dir / f"{axis}_friction_curve.png", title)
