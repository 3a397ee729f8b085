"""Cost of one 1 ms communication step of the bare TurretPlant FMU.

Three ways in, from the floor up:

* a C loop (compiled here with the system C compiler) that dlopens the FMU's binary and
  calls fmi2DoStep: the cost inside the FMU, ``fmu_step_us`` (CPU time of the process, so
  that other load on a shared machine does not inflate it; the wall time is printed too);
* a raw ctypes loop calling fmi2DoStep directly: adds the ctypes call overhead;
* FMPy's low-level API (``FMU2Slave.doStep`` plus one ``setReal`` and one ``getReal`` per
  step, as a master does): adds FMPy's Python wrappers;
* the fmu plant's protocol path (:class:`cosim.fmu_plant.FmuPlant` ``write`` / ``advance`` /
  ``read``, one period): for this co-simulation FMU, and next to it for a model-exchange FMU
  (the bouncing mass of ``tests/fmus/bounce2``, two states, one event indicator) integrated by
  CVode over each 1 ms period;
* the same co-simulation period with the FMU in a child process (``[plant] isolate = true``,
  :mod:`cosim.isolation`): one shared-memory round trip per period on top;
* a system of two FMUs with one connection (:class:`cosim.system.plant.FmuSystem`: the gain FMU
  of ``tests/fmus/sysgain2`` feeding this FMU's ``u_el``), the same period: ``system_step_us``
  next to ``plant_cs_period_us``.

Run: ``python benchmarks/plant_step.py [--steps N] [--terrain 0|1|2|3]``. Ends with
``RESULT <name>=<value> <unit>`` lines.
"""

from __future__ import annotations

import argparse
import ctypes
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from cosim.fmi.runner import PlantRunner
from fmu_plants.build import SRC_DIR, ensure_built

C_LOOP = r"""
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c,
                   fmi2String m, ...) { (void)e; (void)n; (void)s; (void)c; (void)m; }

static double now(clockid_t id) {
    struct timespec t;
    clock_gettime(id, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv) {
    if (argc < 8) return 2;
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 1; }
#define LOAD(name) fmi2##name##TYPE *name = (fmi2##name##TYPE *)dlsym(lib, "fmi2" #name)
    LOAD(Instantiate); LOAD(SetupExperiment); LOAD(EnterInitializationMode);
    LOAD(ExitInitializationMode); LOAD(DoStep); LOAD(SetReal); LOAD(GetReal);
    LOAD(SetInteger); LOAD(FreeInstance);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = Instantiate("bench", fmi2CoSimulation, argv[2], "", &cb, 0, 0);
    if (!c) return 1;
    long n = atol(argv[3]);
    fmi2ValueReference vr_terrain = (fmi2ValueReference)atoi(argv[4]);
    fmi2Integer terrain = atoi(argv[5]);
    fmi2ValueReference vr_u = (fmi2ValueReference)atoi(argv[6]);
    fmi2ValueReference vr_y = (fmi2ValueReference)atoi(argv[7]);
    SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
    EnterInitializationMode(c);
    SetInteger(c, &vr_terrain, 1, &terrain);
    if (ExitInitializationMode(c) != fmi2OK) return 1;
    double t = 0.0, y = 0.0, u = 0.0, sink = 0.0;
    double t0 = now(CLOCK_MONOTONIC), c0 = now(CLOCK_PROCESS_CPUTIME_ID);
    for (long k = 0; k < n; k++, t += 1e-3) DoStep(c, t, 1e-3, fmi2True);
    double t1 = now(CLOCK_MONOTONIC), c1 = now(CLOCK_PROCESS_CPUTIME_ID);
    for (long k = 0; k < n; k++, t += 1e-3) {
        u = 0.1 * (y > 0 ? -1.0 : 1.0);
        SetReal(c, &vr_u, 1, &u);
        DoStep(c, t, 1e-3, fmi2True);
        GetReal(c, &vr_y, 1, &y);
        sink += y;
    }
    double t2 = now(CLOCK_MONOTONIC);
    printf("%.6f %.6f %.6f %g\n", 1e6 * (t1 - t0) / n, 1e6 * (t2 - t1) / n,
           1e6 * (c1 - c0) / n, sink);
    FreeInstance(c);
    return 0;
}
"""


def c_loop(
    runner: PlantRunner, steps: int, terrain: int, trials: int
) -> tuple[float, float, float, float]:
    """µs per step from a C loop: median wall time of doStep alone, of setReal + doStep +
    getReal, median CPU time of doStep alone, and the fastest trial's wall time."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise RuntimeError("no C compiler found")
    lib = next(Path(runner.slave.unzipDirectory, "binaries").rglob("*.so"))
    with tempfile.TemporaryDirectory() as tmp:
        src, exe = Path(tmp, "loop.c"), Path(tmp, "loop")
        src.write_text(C_LOOP)
        subprocess.run([cc, "-O2", "-I", str(SRC_DIR), str(src), "-o", str(exe), "-ldl"],
                       check=True, capture_output=True)
        args = [str(exe), str(lib), runner.md.guid, str(steps), str(runner.vr("terrain")),
                str(terrain), str(runner.vr("u_el")), str(runner.vr("gyro_el"))]
        bare, io, cpu = [], [], []
        for _ in range(trials):
            out = subprocess.run(args, check=True, capture_output=True, text=True).stdout.split()
            bare.append(float(out[0]))
            io.append(float(out[1]))
            cpu.append(float(out[2]))
    return statistics.median(bare), statistics.median(io), statistics.median(cpu), min(bare)


def ctypes_loop(runner: PlantRunner, steps: int, trials: int) -> tuple[float, float]:
    """Median µs per raw ctypes fmi2DoStep call, and of an empty ctypes call."""
    do_step = runner.slave.dll.fmi2DoStep
    do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    do_step.restype = ctypes.c_int
    empty = runner.slave.dll.fmi2GetVersion
    empty.restype = ctypes.c_char_p
    comp = runner.slave.component
    per_step, per_call = [], []
    for _ in range(trials):
        t = runner.time
        t0 = time.perf_counter()
        for k in range(steps):
            do_step(comp, t + k * 1e-3, 1e-3, 1)
        per_step.append((time.perf_counter() - t0) / steps * 1e6)
        runner.time = t + steps * 1e-3
        t0 = time.perf_counter()
        for _ in range(steps):
            empty()
        per_call.append((time.perf_counter() - t0) / steps * 1e6)
    return statistics.median(per_step), statistics.median(per_call)


def fmpy_loop(runner: PlantRunner, steps: int, trials: int) -> tuple[float, float]:
    """Median µs per FMU2Slave.doStep, and per setReal + doStep + getReal round."""
    slave = runner.slave
    vr_u, vr_y = [runner.vr("u_el")], [runner.vr(n) for n in ("gyro_el", "rel_rate_el",
                                                             "accel_el", "hull_rate_el")]
    bare, io = [], []
    for _ in range(trials):
        t = runner.time
        t0 = time.perf_counter()
        for k in range(steps):
            slave.doStep(t + k * 1e-3, 1e-3)
        bare.append((time.perf_counter() - t0) / steps * 1e6)
        t += steps * 1e-3
        t0 = time.perf_counter()
        for k in range(steps):
            slave.setReal(vr_u, [0.0])
            slave.doStep(t + k * 1e-3, 1e-3)
            slave.getReal(vr_y)
        io.append((time.perf_counter() - t0) / steps * 1e6)
        runner.time = t + steps * 1e-3
    return statistics.median(bare), statistics.median(io)


def _protocol_periods(make, inputs: list[str], outputs: list[str], steps: int, trials: int):
    """Median µs per period of write + advance + read on a plant ``make()`` builds afresh each
    trial (configured, activated at 0, closed after), and the last plant."""
    import numpy as np

    per = []
    for _ in range(trials):
        plant = make()
        try:
            plant.configure(inputs, outputs)
            plant.activate(0.0)
            u, y = np.zeros(len(inputs)), np.zeros(len(outputs))
            t0 = time.perf_counter()
            for k in range(steps):
                plant.write(u)
                plant.advance(k * 1e-3, 1e-3)
                plant.read(y)
            per.append((time.perf_counter() - t0) / steps * 1e6)
        finally:
            plant.close()
    return statistics.median(per), plant


def plant_period(section: dict, inputs: list[str], outputs: list[str], steps: int,
                 trials: int) -> float:
    """Median µs per period of FmuPlant.write + advance + read (the master's protocol path)."""
    from cosim.fmu_plant import FmuPlant

    return _protocol_periods(lambda: FmuPlant(section), inputs, outputs, steps, trials)[0]


def isolated_period(section: dict, inputs: list[str], outputs: list[str], steps: int,
                    trials: int) -> tuple[float, float, float, dict]:
    """The fmu plant's period (write + advance + read) in this process and in a child process
    (:mod:`cosim.isolation`), trials interleaved so both see the same load: median µs per
    period in-process and isolated, the isolated periods' median (without the preemptions of
    a loaded machine), and how the last isolated trial's waits ended (spinning or asleep)."""
    import numpy as np

    from cosim.fmu_plant import FmuPlant
    from cosim.isolation import IsolatedPlant

    per: dict[bool, list[float]] = {False: [], True: []}
    p50, waits = [], {}
    for _ in range(trials):
        for isolated in (False, True):
            plant = IsolatedPlant("fmu", section, label="FMU") if isolated else \
                FmuPlant(section)
            try:
                plant.configure(inputs, outputs)
                plant.activate(0.0)
                u, y, d = np.zeros(len(inputs)), np.zeros(len(outputs)), np.zeros(steps)
                clock = time.perf_counter
                t0 = clock()
                for k in range(steps):
                    a = clock()
                    plant.write(u)
                    plant.advance(k * 1e-3, 1e-3)
                    plant.read(y)
                    d[k] = clock() - a
                per[isolated].append((clock() - t0) / steps * 1e6)
            finally:
                plant.close()
            if isolated:
                p50.append(float(np.median(d)) * 1e6)
                waits = plant.summary()["isolation"].get("waits", {})
    return (statistics.median(per[False]), statistics.median(per[True]), statistics.median(p50),
            waits)


def me_fmu() -> Path:
    """The bouncing-mass model-exchange test FMU (built from tests/fmus on first use)."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from support_fmu import build_fmu

    return build_fmu("bounce2")


def gain_fmu() -> Path:
    """The gain test FMU of the system figure (built from tests/fmus on first use)."""
    me_fmu()  # puts tests/ on the path
    from support_fmu import build_fmu

    return build_fmu("sysgain2")


def system_period(section: dict, inputs: list[str], outputs: list[str], steps: int,
                  trials: int) -> tuple[float, bool]:
    """Median µs per period of FmuSystem.write + advance + read, and whether it was compiled."""
    from cosim.system.plant import FmuSystem

    per, plant = _protocol_periods(lambda: FmuSystem.from_section(section), inputs, outputs,
                                   steps, trials)
    return per, plant.compiled


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="steps per trial")
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--terrain", type=int, default=1, help="0 flat, 1 apg, 2 sinus, 3 iso")
    args = parser.parse_args()
    fmu = ensure_built(2)
    print(f"FMU: {fmu.name} ({fmu.parent.name}), terrain {args.terrain}, "
          f"{args.steps} steps x {args.trials} trials, 1 ms communication step")
    with PlantRunner(2, {"terrain": args.terrain, "path": 1}) as runner:
        substep = runner.get(["substep_s"])[0]
        try:
            c_bare, c_io, c_cpu, c_min = c_loop(runner, args.steps, args.terrain, args.trials)
        except (RuntimeError, subprocess.CalledProcessError) as exc:
            print(f"C loop unavailable ({exc}); falling back to ctypes minus call overhead")
            c_bare = c_io = c_cpu = c_min = None
        ct_step, ct_call = ctypes_loop(runner, args.steps, args.trials)
        fp_bare, fp_io = fmpy_loop(runner, args.steps, args.trials)
    cs_plant = plant_period({"fmu": str(fmu), "parameters": {"terrain": args.terrain, "path": 1}},
                            ["u_el"], ["gyro_el", "rel_rate_el", "accel_el", "hull_rate_el"],
                            args.steps, args.trials)
    iso_in, iso_out, iso_p50, waits = isolated_period(
        {"fmu": str(fmu), "parameters": {"terrain": args.terrain, "path": 1}}, ["u_el"],
        ["gyro_el", "rel_rate_el", "accel_el", "hull_rate_el"], args.steps, args.trials)
    me_steps = max(1, args.steps // 10)
    me_cvode = plant_period({"fmu": str(me_fmu()), "solver": "cvode"}, ["f"], ["h", "v"],
                            me_steps, args.trials)
    # a system: a gain FMU (tests/fmus/sysgain2) feeding this FMU's u_el, one connection
    system = {"fmus": [{"name": "drive", "fmu": str(gain_fmu())},
                       {"name": "plant", "fmu": str(fmu),
                        "parameters": {"terrain": args.terrain, "path": 1}}],
              "connections": [{"from": "drive.y", "to": "plant.u_el", "convert_units": False}]}
    sys_step, sys_compiled = system_period(
        system, ["drive.u"], ["plant." + n for n in ("gyro_el", "rel_rate_el", "accel_el",
                                                     "hull_rate_el")], args.steps, args.trials)
    # the cost inside the FMU: CPU time of the C loop (robust to other load on the machine)
    inside = c_cpu if c_cpu is not None else ct_step - ct_call
    print(f"internal sub-step: {substep * 1e3:g} ms ({int(round(1e-3 / substep))} per step)")
    if c_bare is not None:
        print(f"C loop, fmi2DoStep (CPU time):             {c_cpu:8.3f} us/step")
        print(f"C loop, fmi2DoStep (wall, median / best):  {c_bare:8.3f} / {c_min:.3f} us/step")
        print(f"C loop, setReal + fmi2DoStep + getReal:    {c_io:8.3f} us/step")
    print(f"ctypes, fmi2DoStep:                        {ct_step:8.3f} us/step "
          f"(empty ctypes call {ct_call:.3f} us)")
    print(f"FMPy FMU2Slave.doStep:                     {fp_bare:8.3f} us/step")
    print(f"FMPy setReal + doStep + getReal(4):        {fp_io:8.3f} us/step")
    print(f"FmuPlant period, this CS FMU:              {cs_plant:8.3f} us/step")
    print(f"FmuPlant period, same, isolated process:   {iso_out:8.3f} us/step "
          f"(median period {iso_p50:.3f}; in-process {iso_in:.3f} in the same trials)")
    print(f"  isolated waits ended spinning / asleep: parent {waits.get('parent')}, "
          f"child {waits.get('child')}")
    print(f"FmuPlant period, ME FMU with CVode:        {me_cvode:8.3f} us/step "
          f"({me_steps} periods)")
    print(f"FmuSystem period, gain FMU -> this FMU:    {sys_step:8.3f} us/step "
          f"({'compiled' if sys_compiled else 'plans'})")
    print(f"real-time factor inside the FMU: {1000.0 / inside:.0f}x")
    print(f"RESULT fmu_step_us={inside:.3f} us")
    if c_bare is not None:
        print(f"RESULT fmu_step_wall_us={c_bare:.3f} us")
    print(f"RESULT ctypes_dostep_us={ct_step:.3f} us")
    print(f"RESULT fmpy_dostep_us={fp_bare:.3f} us")
    print(f"RESULT fmpy_io_step_us={fp_io:.3f} us")
    print(f"RESULT fmu_realtime_factor={1000.0 / inside:.0f} x")
    print(f"RESULT plant_cs_period_us={cs_plant:.3f} us")
    print(f"RESULT plant_me_cvode_period_us={me_cvode:.3f} us")
    print(f"RESULT system_step_us={sys_step:.3f} us")
    print(f"RESULT isolated_step_us={iso_out:.3f} us")
    print(f"RESULT isolated_step_p50_us={iso_p50:.3f} us")
    print(f"RESULT isolated_overhead_us={iso_out - iso_in:.3f} us")


if __name__ == "__main__":
    main()
