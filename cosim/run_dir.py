"""Where a run goes: the run directory's default name, the checks before it is created, and the
recorded columns.
"""

from __future__ import annotations

import datetime as _dt
import fnmatch
from collections.abc import Sequence
from pathlib import Path

from cosim.errors import ConfigError
from cosim.scenario_spec import Scenario

__all__ = ["check_run_dir", "default_run_dir", "select_columns"]


def check_run_dir(run_dir: Path, key: str) -> None:
    """The run directory can be created and written (checked before anything runs)."""
    import tempfile

    p = Path(run_dir)
    if p.exists() and not p.is_dir():
        raise ConfigError(key, f"expected a directory for the run, found a file: {str(p)!r}")
    probe = p
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(key, f"cannot create {str(p)!r}: {str(probe)!r} is a file")
    try:  # root passes os.access everywhere: try for real, leaving nothing behind
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        raise ConfigError(key, f"cannot create or write {str(p)!r}: writing into "
                          f"{str(probe)!r} failed ({exc.strerror})") from None


def default_run_dir(sc: Scenario, base: Path | None = None) -> Path:
    parent = Path(sc.simulation.out_dir or "runs")
    if base is not None and not parent.is_absolute():
        parent = base / parent
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    d = parent / f"{sc.source.stem}-{stamp}"
    i = 1
    while d.exists():
        d = parent / f"{sc.source.stem}-{stamp}-{i}"
        i += 1
    return d


def select_columns(names: list[str], patterns: Sequence[str], path: str = "recording.signals"
                   ) -> list[int]:
    """Indices of the columns to record: ``time`` plus names matching any glob pattern.

    A pattern that matches nothing is an error naming it, with the closest column names.
    """
    from cosim.validation import closest

    visible = [(i, n) for i, n in enumerate(names) if not n.startswith(("const.", "meas."))]
    for j, p in enumerate(patterns):
        if not any(fnmatch.fnmatchcase(n, p) for _, n in visible):
            raise ConfigError(f"{path}[{j}]", f"pattern {p!r} matches no signal"
                              f"{closest(p, [n for _, n in visible])}")
    return [i for i, n in visible
            if n == "time" or any(fnmatch.fnmatchcase(n, p) for p in patterns)]
