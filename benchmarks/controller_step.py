"""Cost of one two-axis controller step (all blocks on, training on), and per block.

Prints median and p99 in microseconds of ``TwoAxisController.step`` (the Python wrapper
included), of the bare compiled kernel, and the marginal cost of each block (added one after
the other to a PID-only controller). The identifier is made ready from the first step so that
the emulator and the friction network's training run too; the relative rate alternates
around the activation speed so that both the identifier and the friction network train.

Run: ``python benchmarks/controller_step.py [--steps N]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controller import AxisParams, TwoAxisController
from controller import kernels as K


def _measurements(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    m = np.zeros((n, 2, 5))
    m[:, :, 0] = 0.01 * rng.standard_normal((n, 2))
    m[:, :, 1] = 0.02 * rng.standard_normal((n, 2))
    # alternate fast / slow relative rate every 5 steps: both speed regions are exercised
    slow = (np.arange(n) // 5) % 2 == 0
    m[:, :, 2] = np.where(slow[:, None], 0.005, 0.05) * np.sign(rng.standard_normal((n, 2)))
    m[:, :, 3] = 9.81 + rng.standard_normal((n, 2))
    m[:, :, 4] = 0.02 * rng.standard_normal((n, 2))
    return m


def _time_steps(ctrl: TwoAxisController, meas: np.ndarray, warm: int = 2000) -> np.ndarray:
    for k in range(warm):
        ctrl.step(meas[k % len(meas)])
    out = np.empty(len(meas))
    clock = time.perf_counter_ns
    for k in range(len(meas)):
        m = meas[k]
        t0 = clock()
        ctrl.step(m)
        out[k] = clock() - t0
    return out / 1e3


def _time_kernel(ctrl: TwoAxisController, meas: np.ndarray) -> np.ndarray:
    buf, off, par, gs, u, sig = (ctrl._buf, ctrl._offsets, ctrl._params, ctrl.gain_scale,
                                 ctrl._u, ctrl._sig)
    out = np.empty(len(meas))
    clock = time.perf_counter_ns
    for k in range(len(meas)):
        m = meas[k]
        t0 = clock()
        K.step_all(buf, off, par, m, gs, u, sig)
        out[k] = clock() - t0
    return out / 1e3


def _axes(**flags) -> tuple[AxisParams, AxisParams]:
    common = dict(ident_ready_min_train_s=0.0, ident_ready_threshold=1e9)
    common.update(flags)
    return AxisParams.elevation(**common), AxisParams.traverse(**common)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=50000)
    args = ap.parse_args()
    meas = _measurements(args.steps)

    t_compile = time.perf_counter()
    TwoAxisController().step(meas[0])  # loads (or compiles once) the cached kernels
    t_compile = time.perf_counter() - t_compile

    el, tr = _axes(ff_enabled=True)
    full = TwoAxisController(elevation=el, traverse=tr)
    t_full = _time_steps(full, meas)
    t_kern = _time_kernel(TwoAxisController(elevation=el, traverse=tr), meas)
    sig = full.signals[0]
    assert sig[K.G_IREADY] == 1.0, "benchmark setup: identifier should be ready"

    # marginal cost per block, adding blocks one after the other to a PID-only controller
    off = dict(unbalance_enabled=False, tuner_enabled=False, ident_enabled=False,
               emulator_enabled=False, friction_enabled=False, ff_enabled=False)
    steps = [("pid", {}), ("unbalance", dict(unbalance_enabled=True)),
             ("ff", dict(ff_enabled=True)), ("tuner", dict(tuner_enabled=True)),
             ("ident", dict(ident_enabled=True)), ("emulator", dict(emulator_enabled=True)),
             ("friction", dict(friction_enabled=True))]
    flags = dict(off)
    prev = 0.0
    per_block = []
    n_block = min(args.steps, 20000)
    for name, change in steps:
        flags.update(change)
        e, t = _axes(**flags)
        med = float(np.median(_time_steps(TwoAxisController(elevation=e, traverse=t),
                                          meas[:n_block])))
        per_block.append((name, med - prev if name != "pid" else med, med))
        prev = med

    print(f"kernel load/compile (cached after the first run): {t_compile:.2f} s")
    print(f"two-axis step, all blocks on, training on, {args.steps} steps:")
    print(f"  step() incl. Python wrapper: median {np.median(t_full):.2f} us, "
          f"p99 {np.percentile(t_full, 99):.2f} us, max {t_full.max():.1f} us")
    print(f"  bare compiled kernel:        median {np.median(t_kern):.2f} us, "
          f"p99 {np.percentile(t_kern, 99):.2f} us")
    print("marginal cost per block (two axes; cumulative median in brackets):")
    for name, d, cum in per_block:
        print(f"  {name:10s} {d:6.2f} us  ({cum:.2f} us)")
    print(f"RESULT two_axis_step_us_median={np.median(t_full):.2f} us")
    print(f"RESULT two_axis_step_us_p99={np.percentile(t_full, 99):.2f} us")
    print(f"RESULT two_axis_kernel_us_median={np.median(t_kern):.2f} us")
    for name, d, _cum in per_block:
        print(f"RESULT block_{name}_us_median={d:.2f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
