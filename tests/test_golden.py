"""Golden runs: every simulated example, fixed seed, gives the recorded time series bit for bit.

The references in ``tests/golden/`` were recorded from the examples as they are; a change that
moves any recorded sample of any example (a refactor, a new plant feature that should be off by
default) fails here. Bench examples are not covered: their virtual board paces in real time.

Record anew (only when a change of figures is intended and documented)::

    python tests/test_golden.py --record
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = Path(__file__).resolve().parent / "golden"
#: (example, stop time s, keep every n-th recorded row); the long run reaches the friction
#: compensator's training, the short ones cover every example's start-up
CASES = [(p.stem, 3.0, 1) for p in sorted((ROOT / "examples").glob("*.toml"))
         if not p.stem.startswith(("bench_", "sweep_"))] + [("two_axis_friction", 200.0, 200)]


def _case_id(case) -> str:
    return f"{case[0]}-{case[1]:g}s"


def run_case(case, out: Path) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """Run one golden case through the command line; recorded columns and accuracies."""
    from cosim.cli import main
    from cosim.recording import load_run

    name, stop, keep = case
    run_dir = out / _case_id(case)
    code = main(["run", str(ROOT / "examples" / f"{name}.toml"), "--stop-time", str(stop),
                 "--out", str(run_dir), "--no-plots", "--quiet",
                 "--set", "recording.csv=false", "--set", "recording.mat=false"])
    assert code == 0
    run = load_run(run_dir)
    cols = {k: np.asarray(v)[::keep].copy() for k, v in run.signals.items()}
    acc = {}
    for axis, s in run.summary["axes"].items():
        acc[f"{axis}.accuracy"] = float(s["accuracy_mrad"])
        for win, w in s["windows"].items():
            a = w.get("accuracy_mrad")
            acc[f"{axis}.{win}"] = float("nan") if a is None else float(a)
    return cols, acc


@pytest.mark.parametrize("case", CASES, ids=_case_id)
def test_golden(case, tmp_path):
    ref_file = GOLDEN / f"{_case_id(case)}.npz"
    if not ref_file.exists():
        pytest.fail(f"no reference {ref_file.name}: record with python tests/test_golden.py "
                    "--record")
    ref = np.load(ref_file)
    cols, acc = run_case(case, tmp_path)
    for key in ref.files:
        kind, _, name = key.partition(":")
        if kind == "acc":
            assert np.array_equal(acc[name], float(ref[key]), equal_nan=True), name
            continue
        assert name in cols, f"column {name} no longer recorded"
        got, want = cols[name], ref[key]
        assert got.shape == want.shape, f"{name}: {got.shape} rows, reference {want.shape}"
        if not np.array_equal(got, want, equal_nan=True):
            i = int(np.flatnonzero(~((got == want) | (np.isnan(got) & np.isnan(want))))[0])
            pytest.fail(f"{name} differs first at row {i}: {got[i]!r} vs reference {want[i]!r}")


def record() -> None:
    import tempfile

    GOLDEN.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for case in CASES:
            cols, acc = run_case(case, Path(tmp))
            data = {f"col:{k}": v for k, v in cols.items()}
            data.update({f"acc:{k}": np.float64(v) for k, v in acc.items()})
            np.savez_compressed(GOLDEN / f"{_case_id(case)}.npz", **data)
            print(f"{_case_id(case)}: {len(cols)} columns, {len(next(iter(cols.values())))} rows")


if __name__ == "__main__":
    if "--record" in sys.argv:
        record()
