"""docs/results.md and its figures from the tables of :func:`cosim.results.collect`: markdown
tables (mean ± spread per cell, the thesis' value beside ours with a verdict) and PNG maps next
to the page. Nothing here runs a simulation; a part that was not run is said so.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, NamedTuple

from cosim.results import best_by, group_stats, part_source

__all__ = ["Study", "STUDIES", "fmt", "cell_text", "md_table", "render", "write_page"]

TABLE6_NOTE = ("Thesis optimum: 15 inputs, 3 hidden (6.7 % steady-state error). Ours: {ours}. "
               "Levels are the rms of the estimate and of the true friction per 5 s window; rise: "
               "from the compensator's start to 90 % of the true level; settling: to within 10 % "
               "of the final level; max error: after the rise.")


def fmt(x: Any, unit: str = "mrad") -> str:
    """A figure as the page prints it ("—" for none)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if unit == "%":
        return f"{x * 100:+.0f} %"
    if unit in ("s", "pct"):
        return f"{x:.1f}"
    return f"{x:.4f}" if abs(x) < 0.01 else f"{x:.3f}"


def cell_text(s: dict | None) -> str:
    """``mean ± sd`` of a cell, with the failed runs counted."""
    if not s or s["n"] == 0:
        return "failed" if s else "—"
    text = fmt(s["mean"]) if s["n"] == 1 else f"{fmt(s['mean'])} ± {fmt(s['sd'])}"
    return text + (f" ({s['n_bad']} failed)" if s["n_bad"] else "")


def md_table(header: list[str], rows: list[list[str]]) -> str:
    """A markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _label(value: Any) -> str:
    return f"{value:g}" if isinstance(value, int | float) else str(value)


def _dim_name(dim: str) -> str:
    """A column name for a dimension: a swept key by its last part, with the unit it has."""
    last = dim.rsplit(".", 1)[-1]
    return f"{last[:-3]} [N·m]" if last.endswith("_nm") else last


def _matrix_section(axis: str, table: dict | None, pid: dict | None, fig_dir: Path,
                    figures: list[str]) -> list[str]:
    out = [f"### {axis.capitalize()} axis", ""]
    if table is None:
        return out + [f"Not run (`cosim results --run --only matrix_{axis}`).", ""]
    ctrls = table["controllers"]
    header = [*(_dim_name(d) for d in table["dims"]), *ctrls, "best", "best vs thesis",
              "best vs PID", "compensator (thesis vs tuner)"]
    rows, n, met30, met_pid, harm = [], 0, 0, 0, 0
    for r in table["rows"]:
        cells = [cell_text(r["stats"].get(c)) for c in ctrls]
        if r["best"] in ctrls:
            i = ctrls.index(r["best"])
            cells[i] = f"**{cells[i]}**"
        rows.append([*(_label(v) for v in r["cell"].values()), *cells, r["best"] or "—",
                     fmt(r["vs_thesis"], "%"), fmt(r["vs_pid"], "%"),
                     fmt(r["compensator_effect"], "%")])
        n += 1
        met30 += r["vs_thesis"] <= -0.3
        met_pid += r["vs_pid"] < 0
        harm += r["compensator_effect"] > 0.02
    out += [md_table(header, rows), ""]
    out += [f"Best configuration at least 30 % better than the thesis row: {met30} of {n} cells; "
            f"better than the best fixed PID: {met_pid} of {n}; the thesis compensator worse "
            f"than the tuner alone by more than 2 % (last quarter): {harm} of {n}.", ""]
    if pid is not None:
        keys = [k for k in pid["grid"] if ".pid." in k]
        best = best_by(pid, "scenario", keys)
        out += [f"Best fixed PID per scenario (`examples/sweep_pid_{axis}.toml`, Coulomb "
                "friction at 10 %), the gains of the pid row:", ""]
        out += [md_table(["scenario", *(k.rsplit(".", 1)[-1] for k in keys), "accuracy"],
                         [[s, *(f"{b[k]:g}" for k in keys), fmt(b["mean"])]
                          for s, b in best.items()]), ""]
    path = _heatmap_cells(axis, table, fig_dir)
    if path:
        figures.append(path.name)
        out += [f"![{axis} matrix](results/{path.name})", ""]
    return out


def _checks_section(axis: str, checks: list[dict] | None) -> list[str]:
    """The compensator's do-no-harm and 60 s convergence per cell (the worst seed)."""
    if not checks:
        return []
    if not any(math.isfinite(c["worst"]) for c in checks):
        return [f"Compensator checks, {axis}: no complete 30 s windows after the compensator's "
                "start in these runs (too short).", ""]
    out = [f"Compensator checks, {axis} (worst seed; `[metrics.sliding]`: 30 s windows slid "
           "by 5 s): *worst window* — the largest ratio of the row with the compensator to the "
           "same row without it, less 1, in any window after the compensator starts (do-no-harm: "
           "at most +2 %); *by 60 s, loop* — the row frozen whole 60 s after that start (part "
           f"`frozen_{axis}`) against the row adapting on, over the windows in the last 60 s, "
           "less 1 (converged: within +10 %; both runs see the same course); *compensation* — "
           f"the same with only the compensation frozen (part `frozen_friction_{axis}`).", ""]
    pairs = list(dict.fromkeys((c["with"], c["without"]) for c in checks))
    dims = list(checks[0]["cell"])
    by = {(tuple(c["cell"].values()), c["with"]): c for c in checks}
    rows = []
    for cell in dict.fromkeys(tuple(c["cell"].values()) for c in checks):
        row = [_label(v) for v in cell]
        for w, _ in pairs:
            c = by.get((cell, w))
            row += [fmt(c[k], "%") if c else "—" for k in ("worst", "early", "early_effect")]
        rows.append(row)
    header = [*(_dim_name(d) for d in dims), *(h for w, wo in pairs for h in (
        f"{w} vs {wo}: worst window", "by 60 s, loop", "compensation"))]
    out += [md_table(header, rows), ""]
    for w, wo in pairs:
        cs = [c for c in checks if c["with"] == w]
        n = {k: sum(c[k] is False for c in cs) for k in ("no_harm", "converged", "effect")}
        out.append(f"- {w} against {wo}: do-no-harm missed in {n['no_harm']} of {len(cs)} "
                   f"cells; 60 s convergence missed in {n['converged']} (the loop) and "
                   f"{n['effect']} (the compensation) of {len(cs)}.")
    return out + [""]


def _heatmap(ax, z, xs, ys, label: str) -> None:
    import numpy as np

    im = ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap="viridis_r")
    ax.figure.colorbar(im, ax=ax, label=label)
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            if math.isfinite(z[i, j]):
                ax.text(j, i, f"{z[i, j]:.3g}", ha="center", va="center", fontsize=6,
                        color="black" if im.norm(z[i, j]) < 0.6 else "white")
            else:
                ax.text(j, i, "U", ha="center", va="center", fontsize=7, color="red")
    ax.set_xticks(range(len(xs)), [str(x) for x in xs], rotation=45, fontsize=7)
    ax.set_yticks(range(len(ys)), [str(y) for y in ys], fontsize=7)


def _figure(path: Path, draw, n: int = 1, title: str = "", height: float = 5.0) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, n, figsize=(6.5 * n, height), squeeze=False)
    draw(list(axes[0]))
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _heatmap_cells(axis: str, table: dict, fig_dir: Path) -> Path | None:
    import numpy as np

    if not table["rows"]:
        return None
    ctrls = table["controllers"]
    z = np.array([[(r["stats"].get(c) or {}).get("mean", math.nan) for c in ctrls]
                  for r in table["rows"]], dtype=float)
    ys = [" ".join(_label(v) for v in r["cell"].values()) for r in table["rows"]]

    def draw(axes):
        _heatmap(axes[0], z, ctrls, ys, "accuracy, last quarter [mrad]")

    return _figure(fig_dir / f"matrix_{axis}.png", draw, title=f"Scenario matrix, {axis}",
                   height=max(5.0, 0.25 * len(ys)))


def _grid_map(result: dict, keys: list[str], where: dict | None = None) -> tuple:
    """Mean per (keys[0], keys[1]) over the rows matching ``where``: z[y, x], xs, ys."""
    import numpy as np

    rows = [r for r in result["rows"] if all(r.get(k) == v for k, v in (where or {}).items())]
    cells = group_stats(rows, keys)
    xs, ys = result["dimensions"][keys[0]], result["dimensions"][keys[1]]
    z = np.full((len(ys), len(xs)), np.nan)
    for (x, y), s in cells.items():
        if s["n_bad"] == 0:
            z[ys.index(y), xs.index(x)] = s["mean"]
    return z, xs, ys


def _study(title: str, result: dict | None, keys: list[str], thesis: dict, label: str,
           fig_dir: Path, figures: list[str], name: str, split: str | None = None,
           unit: str = "mrad", note: str = "") -> list[str]:
    """A two-key design study: its map(s), the thesis' optimum beside ours."""
    out = [f"### {title}", ""]
    if result is None:
        return out + ["Not run.", ""]
    if note:
        out += [note, ""]
    groups = (list(range(result["repeats"])) if split == "trial" else
              result["dimensions"][split] if split else [None])
    rows = []
    maps = []
    for g in groups:
        where = {split: g} if split else None
        sub = {**result, "rows": [r for r in result["rows"] if not split or r[split] == g]}
        best = best_by(sub, None, keys).get(None)
        th = thesis.get(g, thesis.get(None))
        at = [r for r in sub["rows"] if all(r[k] == th["at"][i] for i, k in enumerate(keys))]
        ours_at = group_stats(at, keys) if at else {}
        at_value = next(iter(ours_at.values()))["mean"] if ours_at else math.nan
        short = [k.rsplit(".", 1)[-1] for k in keys]
        rows.append([_group_label(split, g),
                     ", ".join(f"{s} {v}" for s, v in zip(short, th["at"], strict=True)),
                     fmt(th.get("value"), unit), fmt(at_value, unit),
                     ", ".join(f"{s} {best[k]}" for s, k in zip(short, keys, strict=True))
                     if best else "—", fmt(best["mean"], unit) if best else "—"])
        maps.append((g, *_grid_map(result, keys, where)))
    out += [md_table([split or "", "thesis optimum", "thesis value", "ours there",
                      "our best", "our best value"], rows), ""]

    def draw(axes):
        for ax, (g, z, xs, ys) in zip(axes, maps, strict=True):
            _heatmap(ax, z, xs, ys, label)
            ax.set_xlabel(keys[0])
            ax.set_ylabel(keys[1])
            ax.set_title(f"{split} {g}" if split else "", fontsize=9)

    path = _figure(fig_dir / f"{name}.png", draw, n=len(maps), title=title)
    figures.append(path.name)
    return out + [f"![{title}](results/{path.name})", ""]


def _group_label(split: str | None, g: Any) -> str:
    if split == "trial":  # trials 1 and 2 are the thesis' Figures 3.12 and 3.13
        return f"{g + 1}" + (f" (Figure 3.1{g + 2})" if g < 2 else "")
    return str(g) if split else "—"


def _claims_section(claims: list[dict] | None) -> list[str]:
    out = ["## The thesis' claims", ""]
    if claims is None:
        return out + ["Not run (`cosim results --run --only claims`).", ""]
    rows = [[c["claim"], fmt(c["thesis"], c["unit"]), fmt(c["ours"], c["unit"]), c["verdict"]]
            for c in claims]
    out += [md_table(["claim", "thesis", "ours", "verdict"], rows), ""]
    out += ["Accuracies are over the last quarter (eq. 3.26); a value is *reproduced* within "
            "20 % of the thesis' (50 % for times and the friction error), an effect *holds* "
            "with the thesis' sign and at least half its size, *partly* with the sign only. "
            "6.2.1 runs on the ISO 8608 class D terrain, whose hull motion grows with speed "
            "(docs/plant.md), as well as on the APG course, whose hull rate falls above "
            "20 km/h. Re-learning time (6.2.2): from the friction step until the estimate's "
            "level (rms per 5 s) stays within 10 % of its level at the end of the step.", ""]
    iso = {key: next((c for c in claims if "ISO" in c["claim"] and key in c["claim"]), None)
           for key in ("against frozen", "frozen gains'", "hull rate")}
    claim = iso["against frozen"]
    if claim and claim["verdict"] in ("partly", "does not hold"):
        g = {k: ab for k, ab in claim.get("gains", {}).items()
             if all(math.isfinite(x) for x in ab)}
        moved = ", ".join(f"{k.capitalize()} {fmt(a)} -> {fmt(b)}" for k, (a, b) in g.items())
        frozen, hull = (iso[k]["ours"] if iso[k] else math.nan
                        for k in ("frozen gains'", "hull rate"))
        why = (f"even with the gains frozen at 150 s the accuracy changes by only "
               f"{fmt(frozen, '%')} from 10 to 40 km/h while the hull rate changes by "
               f"{fmt(hull, '%')}: the loss the thesis' tuner recovered (+377 % frozen) does not "
               f"arise on this plant, so there is little for the tuner to win"
               if math.isfinite(frozen) and frozen < 0.5 else
               "the frozen gains do lose accuracy, but the gains the tuner moves to within "
               "Table 7's ranges do not win it back")
        out += [f"**6.2.1 does not hold on the ISO terrain either** ({claim['verdict']}: "
                f"adaptive against frozen at 40 km/h {fmt(claim['ours'], '%')}, thesis "
                f"{fmt(claim['thesis'], '%')}). From 150 s to the end the tuner moves its gains "
                f"({moved or '—'}), but {why}.", ""]
    return out


SHORT_NOTE = ("**Shortened runs**: the parts marked *shortened* ran with another stop time or "
              "fewer seeds than their files ask for (`--stop-time`, `--repeats`, `--quick`); at a"
              " few seconds they show the start-up only. `cosim results --run` without those "
              "options makes the page in full.")
MATRIX_NOTE = ("Accuracy over the last quarter (mrad, eq. 3.26), mean ± sample sd over the seeds; "
               "the best of each cell in bold. Rows (examples/sweep_matrix_<axis>.toml): *pid* the "
               "best fixed PID in Table 7's ranges, *tuner* 5.1.1, *thesis* 5.1.2 (tuner + "
               "identifier + emulator + the thesis' compensator), *thesis_guard* it with the "
               "guarded compensator, *design* the model-based design, *design_comp* it with the "
               "guarded friction curve fitted by RLS (docs/controller.md, readings 17, 18, 22), "
               "*dob* the fixed PID with the disturbance observer. *best vs thesis* / *best vs "
               "PID*: the best row's change against those two.")


def _header(idx: dict) -> list[str]:
    """What ran: each part's runs, stop time, seeds, wall time and executor."""
    rows = []
    for k, p in idx.items():
        stop = f"{p['stop_time_s']:g}" + (" (shortened)" if p.get("shortened") else "")
        rows.append([k, f"`{part_source(k)}`", f"{p['finished']}/{p['runs']}", stop, _seeds(p),
                     f"{p['wall_s'] / 60:.1f} min", p["executor"]])
    total = sum(p["wall_s"] for p in idx.values())
    stops = ", ".join(f"{s:g} s" for s in sorted({p["stop_time_s"] for p in idx.values()}))
    seeds = ", ".join(_seed_text(*s) for s in
                      sorted({(p["base_seed"], p["repeats"]) for p in idx.values()}))
    out = ["# Results", "",
           "Written by `cosim results` from the runs of `cosim results --run` (every part below "
           "is an ordinary sweep of the files in `examples/`; docs/sweep.md).", "",
           md_table(["part", "source", "runs", "stop time [s]", "seeds", "wall time", "executor"],
                    rows), "",
           f"In all {sum(p['finished'] for p in idx.values())} runs, {total / 60:.1f} min of "
           f"wall time; stop times {stops or '—'}; seeds {seeds or '—'}.", ""]
    short = any(p.get("shortened") or p.get("fewer_seeds") for p in idx.values())
    return out + ([SHORT_NOTE, ""] if short else [])


def render(data: dict, fig_dir: Path) -> str:
    """The whole page (markdown), its figures drawn into ``fig_dir``."""
    figures: list[str] = []
    lines = [*_header(data["index"].get("parts", {})), "## Scenario matrix", "", MATRIX_NOTE, ""]
    for axis in ("elevation", "traverse"):
        lines += _matrix_section(axis, data.get(f"table_{axis}"), data.get(f"pid_{axis}"),
                                 fig_dir, figures)
        lines += _checks_section(axis, data.get(f"checks_{axis}"))
    lines += _claims_section(data.get("claims"))
    lines += ["## Design studies of chapter 3", ""]
    for part, st in STUDIES.items():
        lines += _study(st.title, data.get(part), list(st.keys), st.thesis, st.label, fig_dir,
                        figures, st.figure, split=st.split, unit=st.unit, note=st.note)
    lines += _table6(data.get("friction_neurons_figures"))
    return "\n".join(lines).rstrip() + "\n"


class Study(NamedTuple):
    """A two-key design study: swept keys, the thesis' optimum (``at`` and ``value`` per group
    of the ``split`` column), map label, figure name, unit of its figure, note."""

    title: str
    keys: tuple[str, str]
    thesis: dict
    label: str
    figure: str
    split: str | None
    unit: str
    note: str


_T, _I, _F = "controller.elevation.tuner.", "controller.elevation.ident.", \
    "controller.elevation.friction."
STUDIES = {
    "tuner_neurons": Study(
        "Tables 1-3 and Figure 3.11: tuner input x hidden neurons", (_T + "inputs", _T + "hidden"),
        {g: {"at": (10, 20), "value": v} for g, v in
         (("table1", 0.1697), ("table2", 0.1530), ("table3", 0.1631))},
        "accuracy [mrad]", "figure_3_11", "eta", "mrad", "Learning rate 0.01 (Table 1), 0.02 "
        "(Table 2), 0.005 (Table 3), momentum 0.5; U: above 0.3 mrad or failed."),
    "tuner_eta_alpha": Study(
        "Figures 3.12 and 3.13: tuner learning rate x momentum", (_T + "eta", _T + "alpha"),
        {None: {"at": (0.02, 0.4), "value": 0.15}}, "accuracy [mrad]", "figure_3_12_13",
        "trial", "mrad", "The thesis chose eta 0.025, alpha 0.4, between the grid's 0.02 and "
        "0.03 (about 0.15 mrad there); 'ours there' is at eta 0.02."),
    "ident_eta_alpha": Study(
        "Table 4: identifier learning rate x momentum", (_I + "eta", _I + "alpha"),
        {None: {"at": (0.03, 0.4), "value": 0.8}}, "final forgetting sum", "table_4", None,
        "sum", "Final forgetting sum of the identification errors after 100 s "
        "(`elevation.ident_sum`, mean over the last quarter: it jumps with each bump); U: the "
        "last quarter's mean above twice the second quarter's (learning diverges), as the "
        "thesis marks it. Our sum is of |error| in rad/s (docs/controller.md), the thesis' "
        "in its own units: compare the shape of the table, not the values."),
    "friction_eta_alpha": Study(
        "Table 5: friction compensator learning rate x momentum", (_F + "eta", _F + "alpha"),
        {None: {"at": (0.003, 0.4), "value": 14.0}}, "friction estimate error [%]", "table_5",
        None, "pct", "Error of the estimated friction level in % over the last quarter of 250 s "
        "(median over 5 s windows of |rms estimate / rms true friction - 1|, both / "
        "torque_max); U: not finite or failed."),
}


def _seeds(p: dict) -> str:
    more = f" (shortened: the file has {p['file_repeats']})" if p.get("fewer_seeds") else ""
    return _seed_text(p["base_seed"], p["repeats"]) + more


def _seed_text(seed: int, repeats: int) -> str:
    return str(seed) if repeats == 1 else f"{seed}-{seed + repeats - 1}"


def _table6(rows: list[dict] | None) -> list[str]:
    out = ["### Table 6: friction compensator input x hidden neurons", ""]
    if rows is None:
        return out + ["Not run.", ""]
    keys = [k for k in rows[0] if k.startswith("controller.")] if rows else []
    thesis = {(15, 3): ("10.7", "32", "52", "6.7"), (5, 5): ("8.0", "32", "58", "8.0")}
    table = []
    for r in rows:
        th = thesis.get(tuple(r[k] for k in keys), ("", "", "", ""))
        table.append([*(str(r[k]) for k in keys),
                      fmt(r.get("max_error"), "pct"), th[0], fmt(r.get("rise_s"), "s"), th[1],
                      fmt(r.get("settling_s"), "s"), th[2], fmt(r.get("steady_error"), "pct"),
                      th[3]])
    out += [md_table(["inputs", "hidden", "max error [%]", "thesis", "rise [s]", "thesis",
                      "settling [s]", "thesis", "steady-state error [%]", "thesis"], table), ""]
    ok = [r for r in rows if math.isfinite(r.get("steady_error", math.nan))]
    if ok:
        b = min(ok, key=lambda r: r["steady_error"])
        ours = f"{b[keys[0]]} inputs, {b[keys[1]]} hidden ({fmt(b['steady_error'], 'pct')} %)"
        out += [TABLE6_NOTE.format(ours=ours), ""]
    return out


def write_page(data: dict, page: Path) -> Path:
    """Write ``page`` and its figures into ``<page dir>/results/``."""
    page = Path(page)
    text = render(data, page.parent / "results")
    page.parent.mkdir(parents=True, exist_ok=True)
    page.write_text(text)
    return page
