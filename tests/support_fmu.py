"""Test FMUs built from C: the adapter's test plant and the FMUs of ``tests/fmus/``.

``build_fmu(name)`` compiles ``tests/fmus/<name>/model.c`` with the shared FMI frame of
``tests/fmus/common/`` (``frame2.c`` or ``frame3.c``, by the model description's FMI version)
against the FMI headers of ``fmu_plants/src``, and zips it with the directory's
``modelDescription.xml``; builds are cached under a hash of every input, so a test session
compiles each FMU once.

``build_test_fmu(dir)`` compiles a two-axis rate plant (first-order rigid bodies with Coulomb
friction, a sinusoidal hull rate) that has the built-in plant's signal names, plus a parameter
``fail_at_s`` that makes ``fmi2DoStep`` return ``fail_status`` (default ``fmi2Error``) from
that time on, and ``warn_at_s`` for ``fmi2Warning``. It is independent of the built-in plant
so that the adapter's status handling can be tested on its own. No tests live in this module.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

import fmpy

__all__ = ["FMUS_DIR", "build_fmu", "build_test_fmu", "fmu_cache_dir", "rezip"]

FMUS_DIR = Path(__file__).parent / "fmus"
FMI_HEADERS = Path(__file__).parent.parent / "fmu_plants" / "src"

# name, vr, causality, variability, start
VARIABLES = [
    ("u_el", 0, "input", "continuous", 0.0),
    ("u_tr", 1, "input", "continuous", 0.0),
    ("speed_kmh", 2, "input", "continuous", 10.0),
    ("friction_scale_el", 3, "input", "continuous", 1.0),
    ("friction_scale_tr", 4, "input", "continuous", 1.0),
    ("gyro_el", 5, "output", "continuous", None),
    ("gyro_tr", 6, "output", "continuous", None),
    ("rel_rate_el", 7, "output", "continuous", None),
    ("rel_rate_tr", 8, "output", "continuous", None),
    ("accel_el", 9, "output", "continuous", None),
    ("hull_rate_el", 10, "output", "continuous", None),
    ("hull_rate_tr", 11, "output", "continuous", None),
    ("friction_torque_el", 12, "output", "continuous", None),
    ("friction_torque_tr", 13, "output", "continuous", None),
    ("max_torque_el_nm", 14, "parameter", "fixed", 10000.0),
    ("max_torque_tr_nm", 15, "parameter", "fixed", 40000.0),
    ("gun_mass_kg", 16, "parameter", "fixed", 2200.0),
    ("gun_cog_m", 17, "parameter", "fixed", 0.12),
    ("fail_at_s", 18, "parameter", "tunable", -1.0),
    ("warn_at_s", 19, "parameter", "tunable", -1.0),
    ("hull_amp", 20, "parameter", "tunable", 0.02),
    ("fail_status", 21, "parameter", "tunable", 3.0),
]
NREAL = len(VARIABLES)

C_SOURCE = r"""
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include "fmi2Functions.h"
#define NREAL %(nreal)d
typedef struct { double r[NREAL]; double t; const fmi2CallbackFunctions *cb; int seed; } M;
static const double START[NREAL] = { %(starts)s };
static void outputs(M *m) {
    double *r = m->r;
    double hr = r[20] * sin(2.0 * 3.141592653589793 * 1.0 * m->t) * r[2] / 10.0;
    r[10] = hr; r[11] = 0.5 * hr;
    r[5] = r[7] + hr; r[6] = r[8] + 0.5 * hr;
    r[9] = 9.81;
}
fmi2Component fmi2Instantiate(fmi2String n, fmi2Type t, fmi2String g, fmi2String l,
    const fmi2CallbackFunctions *cb, fmi2Boolean v, fmi2Boolean lo) {
    M *m = calloc(1, sizeof(M)); memcpy(m->r, START, sizeof(START)); m->cb = cb; outputs(m);
    return m; }
void fmi2FreeInstance(fmi2Component c) { free(c); }
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean l, size_t n, const fmi2String x[])
    { return fmi2OK; }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real t0,
    fmi2Boolean d, fmi2Real e) { ((M *)c)->t = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { outputs((M *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { memcpy(((M *)c)->r, START, sizeof(START));
    return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    M *m = c; for (size_t i = 0; i < n; i++) { if (vr[i] >= NREAL) return fmi2Error;
    v[i] = m->r[vr[i]]; } return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Real v[]) { M *m = c; for (size_t i = 0; i < n; i++) {
    if (vr[i] >= NREAL) return fmi2Error; m->r[vr[i]] = v[i]; } return fmi2OK; }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    fmi2Integer v[]) { for (size_t i = 0; i < n; i++) v[i] = ((M *)c)->seed; return fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer v[]) { if (n) ((M *)c)->seed = v[0]; return fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    fmi2Boolean v[]) { return fmi2Error; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Boolean v[]) { return fmi2Error; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    fmi2String v[]) { return fmi2Error; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2String v[]) { return fmi2Error; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
    { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
    { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
    fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference a[],
    size_t na, const fmi2ValueReference b[], size_t nb, const fmi2Real d[], fmi2Real e[])
    { return fmi2Error; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
    size_t n, const fmi2Integer o[], const fmi2Real v[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
    size_t n, const fmi2Integer o[], fmi2Real v[]) { return fmi2Error; }
static double axis(double w, double u, double tmax, double fr, double j, double h) {
    double t = tmax * (u > 1 ? 1 : (u < -1 ? -1 : u));
    if (fabs(w) < 1e-6 && fabs(t) <= fr) return 0.0;
    double a = (t - (w > 0 ? fr : (w < 0 ? -fr : (t > 0 ? fr : -fr)))) / j;
    double wn = w + a * h;
    if (w != 0 && wn * w < 0) return 0.0;
    return wn; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean x) {
    M *m = c; double *r = m->r;
    if (r[18] >= 0 && t >= r[18] - 1e-9) {
        if (m->cb && m->cb->logger) m->cb->logger(m->cb->componentEnvironment, "plant",
            (fmi2Status)r[21], "logError", "solver diverged (fail_at_s reached)");
        return (fmi2Status)r[21]; }
    double fe = 0.1 * r[14] * r[3], ft = 0.1 * r[15] * r[4];
    r[7] = axis(r[7], r[0], r[14], fe, 3400.0, h);
    r[8] = axis(r[8], r[1], r[15], ft, 25000.0, h);
    r[12] = r[7] > 0 ? -fe : (r[7] < 0 ? fe : 0.0);
    r[13] = r[8] > 0 ? -ft : (r[8] < 0 ? ft : 0.0);
    m->t = t + h; outputs(m);
    if (r[19] >= 0 && t >= r[19] - 1e-9) return fmi2Warning;
    return fmi2OK; }
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
    { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
    { *v = ((M *)c)->t; return fmi2OK; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
    { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
    { *v = 0; return fmi2OK; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
    { return fmi2Error; }
"""


def _model_description() -> str:
    rows = []
    for name, vr, caus, var, start in VARIABLES:
        init = ""
        if caus == "output":
            init = ' initial="calculated"'
        s = f' start="{start}"' if start is not None else ""
        rows.append(
            f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="{caus}" '
            f'variability="{var}"{init}><Real{s}/></ScalarVariable>'
        )
    rows.append(
        f'    <ScalarVariable name="seed" valueReference="{NREAL}" causality="parameter" '
        'variability="fixed"><Integer start="0"/></ScalarVariable>'
    )
    outputs = [i + 1 for i, v in enumerate(VARIABLES) if v[2] == "output"]
    unknowns = "\n".join(f'      <Unknown index="{i}"/>' for i in outputs)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="TestPlant" guid="{{cosim-test-plant}}"
  generationTool="turret-cosim tests" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="TestPlant" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
{chr(10).join(rows)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""


def build_test_fmu(out_dir: Path) -> Path:
    """Compile the test FMU into ``out_dir/TestPlant.fmu`` and return its path."""
    out_dir = Path(out_dir)
    fmu = out_dir / "TestPlant.fmu"
    if fmu.exists():
        return fmu
    work = out_dir / "testplant_build"
    work.mkdir(parents=True, exist_ok=True)
    starts = ", ".join(str(v[4] if v[4] is not None else 0.0) for v in VARIABLES)
    (work / "model.c").write_text(C_SOURCE % {"nreal": NREAL, "starts": starts})
    include = Path(fmpy.__file__).parent / "c-code"
    lib = work / "TestPlant.so"
    cc = os.environ.get("CC", "cc")
    subprocess.run(
        [cc, "-O2", "-shared", "-fPIC", f"-I{include}", str(work / "model.c"), "-o", str(lib),
         "-lm"],
        check=True,
    )
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", _model_description())
        z.write(lib, "binaries/linux64/TestPlant.so")
    shutil.rmtree(work, ignore_errors=True)
    return fmu


def fmu_cache_dir() -> Path:
    """Where built test FMUs are kept (``$TURRET_COSIM_CACHE/test-fmus`` or the temp dir)."""
    base = os.environ.get("TURRET_COSIM_CACHE")
    root = Path(base) if base else Path(tempfile.gettempdir()) / "turret-cosim"
    return root / "test-fmus"


def _header(xml: str) -> tuple[int, str]:
    version = re.search(r'fmiVersion="(\d)', xml)
    ident = re.search(r'modelIdentifier="([^"]+)"', xml)
    if not version or not ident:
        raise ValueError("modelDescription.xml without fmiVersion or modelIdentifier")
    return int(version.group(1)), ident.group(1)


def build_fmu(name: str, cache: Path | None = None) -> Path:
    """Build ``tests/fmus/<name>`` into the cache (once per source hash); return the .fmu."""
    src = FMUS_DIR / name
    xml = (src / "modelDescription.xml").read_text()
    version, ident = _header(xml)
    common = FMUS_DIR / "common"
    inputs = [src / "modelDescription.xml", src / "model.c", common / f"frame{version}.c",
              *sorted(common.glob("*.h")), *sorted(FMI_HEADERS.glob(f"fmi{version}*.h"))]
    h = hashlib.sha256()
    for p in inputs:
        h.update(p.name.encode() + p.read_bytes())
    h.update(f"{fmpy.platform} {os.environ.get('CC', 'cc')}".encode())
    out_dir = Path(cache) if cache else fmu_cache_dir()
    fmu = out_dir / f"{name}-{h.hexdigest()[:16]}.fmu"
    if fmu.exists():
        return fmu
    out_dir.mkdir(parents=True, exist_ok=True)
    platform = fmpy.platform if version == 2 else fmpy.platform_tuple
    with tempfile.TemporaryDirectory(dir=out_dir, prefix=".build-") as tmp:
        lib = Path(tmp) / f"{ident}{fmpy.sharedLibraryExtension}"
        cmd = [os.environ.get("CC", "cc"), "-O1", "-shared", "-fPIC", "-std=c99",
               f"-I{FMI_HEADERS}", f"-I{common}", str(common / f"frame{version}.c"),
               str(src / "model.c"), "-o", str(lib), "-lm"]
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        partial = Path(tmp) / fmu.name
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml)
            z.write(lib, f"binaries/{platform}/{lib.name}")
        os.replace(partial, fmu)
    return fmu


def rezip(fmu: Path, out: Path, *, replace: dict[str, bytes | None] | None = None,
          add: dict[str, bytes] | None = None) -> Path:
    """Copy the archive ``fmu`` to ``out`` with entries replaced (None drops one) or added."""
    replace = replace or {}
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            if info.filename in replace:
                if replace[info.filename] is not None:
                    dst.writestr(info.filename, replace[info.filename])
            else:
                dst.writestr(info, src.read(info))
        for name, data in (add or {}).items():
            dst.writestr(zipfile.ZipInfo(name), data)
    return out
