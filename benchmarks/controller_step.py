"""Cost of one two-axis controller step (all blocks on, training on), and per block.

Prints median and p99 in microseconds of ``TwoAxisController.step`` (the Python wrapper
included), of the bare compiled kernel, and the marginal cost of each block (added one after
the other to a PID-only controller). The identifier is made ready from the first step so that
the emulator and the friction network's training run too; the relative rate alternates
around the activation speed so that both the identifier and the friction network train.

Gain supervisor: the cost of one check (compiled path against the numpy reference of
``tests/test_controller_supervisor_reference.py``, the implementation the compiled one
replaced) for passing and intervening gain sets, the cost of one ``work()`` slice, and the
two-axis step with the supervisor on at 50 Hz on both axes, the tuner training in a Kp band
past the stability limit of a preset identified model (so that checks intervene), amortised
against a synchronous check on the reference path in the step that starts it.

Run from a checkout: ``python benchmarks/controller_step.py [--steps N] [--no-supervisor]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from controller import AxisParams, TwoAxisController
from controller.identifier import random_arx_model
from controller.layout import G_IREADY
from controller.step import step_all
from controller.supervisor import GainSupervisor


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
        step_all(buf, off, par, m, gs, u, sig)
        out[k] = clock() - t0
    return out / 1e3


def _axes(**flags) -> tuple[AxisParams, AxisParams]:
    common = dict(ident_ready_min_train_s=0.0, ident_ready_threshold=1e9)
    common.update(flags)
    return AxisParams.elevation(**common), AxisParams.traverse(**common)


# ------------------------------------------------------------------------- gain supervisor
SUP_RATE_HZ = 50.0


def _reference_supervisor():
    """The numpy reference supervisor class, which lives with the tests that check against it."""
    tests = str(Path(__file__).resolve().parents[1] / "tests")
    if tests not in sys.path:
        sys.path.insert(0, tests)
    from test_controller_supervisor_reference import ReferenceSupervisor

    return ReferenceSupervisor


def _time_checks(n: int = 200):
    """Per-check cost (compiled and reference) and per-slice cost on random loops."""
    rng = np.random.default_rng(7)
    p = AxisParams.elevation()
    ref = _reference_supervisor()(p, 1e-3)
    new, sl = GainSupervisor(p, 1e-3), GainSupervisor(p, 1e-3)  # the same sequence each
    clock = time.perf_counter_ns
    t = {"pass_new": [], "pass_ref": [], "int_new": [], "int_ref": [], "slice": [],
         "slices": []}
    for _ in range(n):
        a, b = random_arx_model(rng, p.ident_order, p.ident_y_scale)
        gains = (rng.uniform(0, 3000), rng.uniform(0, 2), rng.uniform(0, 20))
        t0 = clock()
        s_ref = ref.check(*gains, a, b, True)
        t1 = clock()
        t2 = clock()
        s_new = new.check(*gains, a, b, True)
        t3 = clock()
        assert s_new == s_ref, "compiled and reference checks disagree"
        kind = "int" if s_new < 1 else "pass"
        t[kind + "_ref"].append((t1 - t0) / 1e3)
        t[kind + "_new"].append((t3 - t2) / 1e3)
        sl.start(*gains, a, b, True)
        k = 0
        while True:
            t0 = clock()
            r = sl.work()
            t["slice"].append((clock() - t0) / 1e3)
            k += 1
            if r is not None:
                break
        t["slices"].append(k)
    # the pieces, on the last loop: frequency response and one factor's evaluation
    kp, ki, kd = gains
    p0, p1, lnum, lden = sl.loop_polys(kp, ki, kd, a, b)
    sl._p0, sl._p1 = p0, p1
    out = np.zeros((len(sl.ladder), 5))
    prep = ref.prepare(kp, ki, kd, a, b)
    # the compiled pieces through the check's own (internal) steps
    for key, fn in (
        ("prep_new", lambda: sl._freq_response(lnum, lden)),
        ("prep_ref", lambda: ref.prepare(kp, ki, kd, a, b)),
        ("factor_new", lambda: sl._eval_nb(sl.ladder, 0, len(sl.ladder), 0, out)),
        ("factor_ref", lambda: ref.evaluate_prepared(prep, sl.ladder)),
        ("model_new", lambda: sl.model_ok(a, b)),
        ("model_ref", lambda: ref.model_ok(a, b)),
    ):
        sl._freq_response(lnum, lden)
        ts = []
        for _ in range(300):
            t0 = clock()
            fn()
            ts.append((clock() - t0) / 1e3)
        t[key] = [x / len(sl.ladder) for x in ts] if key.startswith("factor") else ts
    return {key: np.array(v) for key, v in t.items()}


class _SynchronousReference:
    """A supervisor without start/work: the hook calls its whole check, on the numpy
    reference path, in the step that starts it."""

    def __init__(self, params: AxisParams, dt: float):
        self.check = _reference_supervisor()(params, dt).check


def _supervised(amortised: bool) -> TwoAxisController:
    axes = []
    rng = np.random.default_rng(3)
    for make in (AxisParams.elevation, AxisParams.traverse):
        axes.append(make(supervisor_enabled=True, supervisor_rate_hz=SUP_RATE_HZ,
                         tuner_kp_min=1000.0, tuner_kp_max=2000.0, ident_train=False,
                         ident_ready_min_train_s=0.0, ident_ready_threshold=1e9,
                         ff_enabled=True))
    ctrl = TwoAxisController(elevation=axes[0], traverse=axes[1])
    for i, name in enumerate(ctrl.axis_names):
        p = ctrl.params[name]
        a, b = random_arx_model(rng, p.ident_order, p.ident_y_scale)
        w = ctrl.state[name]["i_w"]
        w[: p.ident_order + 1] = a
        w[p.ident_order + 1: 2 * p.ident_order + 1] = b
        if not amortised:
            ctrl._supervisors[i] = _SynchronousReference(p, ctrl.dt)
    return ctrl


def _pct(x: np.ndarray) -> str:
    return (f"median {np.median(x):.2f} us, p99 {np.percentile(x, 99):.2f} us, "
            f"max {x.max():.1f} us")


def bench_supervisor(meas: np.ndarray) -> dict[str, float]:
    chk = _time_checks()
    runs = {}
    for amortised in (True, False):
        ctrl = _supervised(amortised)
        t = _time_steps(ctrl, meas)
        runs[amortised] = (t, ctrl._sup_count.copy())
    t_new, n_new = runs[True]
    t_ref, n_ref = runs[False]
    checks = len(meas) // int(round(1.0 / (SUP_RATE_HZ * 1e-3)))
    print(f"gain supervisor, order-{AxisParams.elevation().ident_order} models, "
          f"{len(chk['slices'])} random loops:")
    for kind, label in (("pass", "gains pass"), ("int", "intervention")):
        new, ref = chk[kind + "_new"], chk[kind + "_ref"]
        if len(new):
            print(f"  check(), {label:12s} ({len(new):3d}): compiled median {np.median(new):.1f}"
                  f" us (max {new.max():.1f}), numpy reference median {np.median(ref):.1f} us "
                  f"(max {ref.max():.1f})")
    for key, label in (("model", "model test"), ("prep", "frequency response"),
                       ("factor", "one factor (of 11 in one call)")):
        print(f"  {label:31s}: compiled median {np.median(chk[key + '_new']):.1f} us, "
              f"numpy reference median {np.median(chk[key + '_ref']):.1f} us")
    print(f"  work() slice: {_pct(chk['slice'])}; slices per check: median "
          f"{np.median(chk['slices']):.0f}, max {chk['slices'].max()}")
    print(f"two-axis step, supervisor on both axes at {SUP_RATE_HZ:.0f} Hz, tuner Kp band "
          f"past the stability limit, {len(meas)} steps (~{checks} checks per axis):")
    print(f"  amortised, compiled:             {_pct(t_new)}; interventions {n_new.tolist()}")
    print(f"  synchronous, numpy reference:    {_pct(t_ref)}; interventions {n_ref.tolist()}")
    return {
        "supervisor_check_us_median_intervention": float(np.median(chk["int_new"])),
        "supervisor_check_ref_us_median_intervention": float(np.median(chk["int_ref"])),
        "supervisor_factor_us_median": float(np.median(chk["factor_new"])),
        "supervisor_factor_ref_us_median": float(np.median(chk["factor_ref"])),
        "supervisor_slice_us_p99": float(np.percentile(chk["slice"], 99)),
        "supervisor_slice_us_max": float(chk["slice"].max()),
        "supervisor_step_us_median": float(np.median(t_new)),
        "supervisor_step_us_p99": float(np.percentile(t_new, 99)),
        "supervisor_step_us_max": float(t_new.max()),
        "supervisor_sync_ref_step_us_p99": float(np.percentile(t_ref, 99)),
        "supervisor_sync_ref_step_us_max": float(t_ref.max()),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=50000)
    ap.add_argument("--no-supervisor", action="store_true",
                    help="skip the gain supervisor figures")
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
    assert sig[G_IREADY] == 1.0, "benchmark setup: identifier should be ready"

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
    if not args.no_supervisor:
        for name, v in bench_supervisor(meas).items():
            print(f"RESULT {name}={v:.2f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
