"""Build the TurretPlant FMUs (FMI 2.0 and 3.0 co-simulation) from the C sources.

The C sources in ``fmu_plants/src`` are one model core (``turret_model.c``) plus one wrapper
per FMI version. Both modelDescription.xml files are generated from the variable list in
``src/turret_vars.h``, so the C code and the interface cannot drift apart. Every FMU carries
its sources (``sources/``, listed in ``<SourceFiles>`` for FMI 2 and in
``sources/buildDescription.xml`` for FMI 3) so that any importer can rebuild it, and a
binary compiled with FMPy's CMake project (:mod:`fmpy.build`, system C compiler, -O2).

Builds are cached under a hash of everything that goes into them (sources, templates, this
file, the FMPy version, the platform) in ``$TURRET_COSIM_CACHE`` or
``$XDG_CACHE_HOME/turret-cosim`` or ``~/.cache/turret-cosim``. Each build happens in a
private temporary directory and is moved into place with an atomic rename, and a file lock
keeps two processes from doing the same build twice, so concurrent first use is safe.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from string import Template
from xml.sax.saxutils import escape

__all__ = [
    "BuildError", "Variable", "variables", "source_hash", "model_description", "build_fmu",
    "cache_dir", "fmu_filename", "ensure_built", "export", "MODEL_IDENTIFIER", "SRC_DIR",
    "RESOURCES_DIR", "VERSIONS",
]

MODEL_IDENTIFIER = "TurretPlant"
SRC_DIR = Path(__file__).parent / "src"
RESOURCES_DIR = Path(__file__).parent / "resources"
VERSIONS = (2, 3)

CORE_SOURCES = ("turret_model.c",)
CORE_HEADERS = ("turret_model.h", "turret_vars.h")
WRAPPERS = {2: "fmi2_cs.c", 3: "fmi3_cs.c"}
FMI_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}
VR_REAL0 = 1
VR_INT0 = 1001


class BuildError(RuntimeError):
    """Raised when the FMU cannot be built; the message carries the compiler output."""


@dataclass(frozen=True)
class Variable:
    """One FMU variable as declared in ``src/turret_vars.h``."""

    name: str
    type: str  # "Real" or "Integer"
    value_reference: int
    causality: str
    variability: str
    start: float | int
    unit: str
    description: str
    min: float | int | None = None  # declared range (None: outputs declare none)
    max: float | int | None = None


# One X(...) of the expanded variable list; its strings may be adjacent literals, as the
# per-axis macro writes them ("friction_" "el" "_nm").
_STR = r'((?:"[^"]*"\s*)+)'
_X_ITEM = re.compile(
    rf'X\((\w+),\s*{_STR},\s*(\w+),\s*(\w+),\s*([^,]+),\s*([^,]+),\s*([^,]+),\s*{_STR},'
    rf'\s*{_STR}\)'
)
_INTS_MARK = "TURRET_INTS_FOLLOW"


def _bound(text: str, typ: str) -> float | int | None:
    text = text.strip()
    if text == "NOLIM":
        return None
    return float(text) if typ == "Real" else int(text)


def _literal(text: str) -> str:
    """The C string that adjacent literals ``"a" "b"`` make."""
    return "".join(re.findall(r'"([^"]*)"', text))


def _expanded_lists() -> tuple[str, str]:
    """TURRET_REALS(X) and TURRET_INTS(X) as the C preprocessor expands them."""
    probe = f'#include "turret_vars.h"\nTURRET_REALS(X)\n{_INTS_MARK}\nTURRET_INTS(X)\n'
    cmd = [os.environ.get("CC", "cc"), "-E", "-P", "-x", "c", "-I", str(SRC_DIR), "-"]
    try:
        proc = subprocess.run(cmd, input=probe, capture_output=True, text=True)
    except OSError as exc:
        raise BuildError(f"expanding turret_vars.h: cannot run {cmd[0]} ({exc})") from exc
    if proc.returncode != 0:
        raise BuildError(f"expanding turret_vars.h: {cmd[0]} -E failed (exit "
                         f"{proc.returncode}):\n{proc.stderr}")
    reals, ints = proc.stdout.split(_INTS_MARK)
    return reals, ints


def variables() -> list[Variable]:
    """The variable list shared by the C wrappers and the model descriptions.

    Read from ``src/turret_vars.h`` as the C preprocessor (``$CC``, else ``cc``) expands it,
    so the per-axis macro there yields exactly the variables the C code compiles.

    Returns
    -------
    list of Variable
        Reals first (value references 1..), then integers (1001..), in declaration order.
    """
    reals, ints = _expanded_lists()
    out: list[Variable] = []
    for block, typ, vr0 in ((reals, "Real", VR_REAL0), (ints, "Integer", VR_INT0)):
        for k, m in enumerate(_X_ITEM.finditer(block)):
            _, name, caus, var, start, lo, hi, unit, desc = m.groups()
            value: float | int = float(start) if typ == "Real" else int(start)
            out.append(Variable(_literal(name), typ, vr0 + k, caus, var, value, _literal(unit),
                                _literal(desc), _bound(lo, typ), _bound(hi, typ)))
    return out


def _range_attrs(v: Variable) -> str:
    """` min=".." max=".."` of a variable that declares a range, else ""."""
    attrs = ""
    if v.min is not None:
        attrs += f' min="{_fmt(v.min)}"'
    if v.max is not None:
        attrs += f' max="{_fmt(v.max)}"'
    return attrs


def _source_files(version: int) -> list[Path]:
    names = CORE_SOURCES + CORE_HEADERS + (WRAPPERS[version],) + FMI_HEADERS[version]
    return [SRC_DIR / n for n in names]


def source_hash() -> str:
    """Hash of everything a build depends on (hex sha256)."""
    import fmpy

    h = hashlib.sha256()
    files = sorted({p for v in VERSIONS for p in _source_files(v)})
    files += sorted(RESOURCES_DIR.glob("*.in")) + [Path(__file__)]
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    h.update(f"fmpy {fmpy.__version__} {sys.platform} {os.uname().machine}".encode())
    return h.hexdigest()


def _guid(digest: str) -> str:
    return "{" + str(uuid.UUID(digest[:32])) + "}"


def _fmt(x: float | int) -> str:
    return repr(x) if isinstance(x, float) else str(x)


def model_description(version: int, digest: str | None = None) -> str:
    """Text of modelDescription.xml for FMI ``version`` (2 or 3)."""
    from fmu_plants import __version__

    digest = digest or source_hash()
    vs = variables()
    units = sorted({v.unit for v in vs if v.unit and v.unit != "1"} | {"s"})
    unit_xml = "\n".join(f'    <Unit name="{escape(u)}"/>' for u in units)
    lines: list[str] = []
    outputs = [v for v in vs if v.causality == "output"]
    if version == 2:
        lines.append(
            '    <ScalarVariable name="time" valueReference="0" causality="independent" '
            'variability="continuous" description="Simulation time">\n'
            '      <Real unit="s"/>\n    </ScalarVariable>'
        )
        for v in vs:
            attrs = _range_attrs(v)
            if v.causality != "output":
                attrs += f' start="{_fmt(v.start)}"'
            if v.type == "Real" and v.unit and v.unit != "1":
                attrs = f' unit="{escape(v.unit)}"' + attrs
            lines.append(
                f'    <ScalarVariable name="{v.name}" valueReference="{v.value_reference}" '
                f'causality="{v.causality}" variability="{v.variability}" '
                f'description="{escape(v.description)}">\n'
                f"      <{v.type}{attrs}/>\n    </ScalarVariable>"
            )
        index = {v.name: k + 2 for k, v in enumerate(vs)}  # 1-based, time is 1
        out_xml = "\n".join(f'      <Unknown index="{index[v.name]}"/>' for v in outputs)
        srcs = [p.name for p in _source_files(2) if p.suffix == ".c"]
        src_xml = "\n".join(f'      <File name="{n}"/>' for n in srcs)
        template = (RESOURCES_DIR / "modelDescription2.xml.in").read_text()
        return Template(template).substitute(
            guid=_guid(digest), package_version=__version__, source_files=src_xml,
            units=unit_xml, variables="\n".join(lines), outputs=out_xml,
        )
    lines.append(
        '    <Float64 name="time" valueReference="0" causality="independent" '
        'variability="continuous" unit="s" description="Simulation time"/>'
    )
    for v in vs:
        tag = "Float64" if v.type == "Real" else "Int32"
        attrs = ""
        if v.type == "Real" and v.unit and v.unit != "1":
            attrs += f' unit="{escape(v.unit)}"'
        attrs += _range_attrs(v)
        if v.causality != "output":
            attrs += f' start="{_fmt(v.start)}"'
        lines.append(
            f'    <{tag} name="{v.name}" valueReference="{v.value_reference}" '
            f'causality="{v.causality}" variability="{v.variability}"{attrs} '
            f'description="{escape(v.description)}"/>'
        )
    out_xml = "\n".join(f'    <Output valueReference="{v.value_reference}"/>' for v in outputs)
    iu_xml = "\n".join(
        f'    <InitialUnknown valueReference="{v.value_reference}"/>' for v in outputs
    )
    template = (RESOURCES_DIR / "modelDescription3.xml.in").read_text()
    return Template(template).substitute(
        guid=_guid(digest), package_version=__version__, units=unit_xml,
        variables="\n".join(lines), outputs=out_xml, initial_unknowns=iu_xml,
    )


def _build_description() -> str:
    srcs = [p.name for p in _source_files(3) if p.suffix == ".c"]
    src_xml = "\n".join(f'      <SourceFile name="{n}"/>' for n in srcs)
    template = (RESOURCES_DIR / "buildDescription.xml.in").read_text()
    return Template(template).substitute(source_files=src_xml)


def _stage(version: int, unzipdir: Path, digest: str) -> None:
    """Write modelDescription.xml and sources/ of a source FMU into ``unzipdir``."""
    sources = unzipdir / "sources"
    sources.mkdir(parents=True)
    for p in _source_files(version):
        shutil.copyfile(p, sources / p.name)
    (sources / "turret_guid.h").write_text(
        "/* generated by fmu_plants.build: identifies this build of the sources */\n"
        "#ifndef TURRET_GUID_H\n#define TURRET_GUID_H\n"
        f'#define TURRET_GUID "{_guid(digest)}"\n#endif\n'
    )
    if version == 3:
        (sources / "buildDescription.xml").write_text(_build_description())
    (unzipdir / "modelDescription.xml").write_text(model_description(version, digest))


def _compile(unzipdir: Path, build_dir: Path) -> None:
    """Compile the platform binary with FMPy's CMake project into ``unzipdir/binaries``."""
    import fmpy
    from fmpy.build import create_cmake_settings

    build_dir.mkdir(parents=True, exist_ok=True)
    create_cmake_settings(
        unzipdir, build_dir, configuration="Release",
        cmake_options={
            "CMAKE_C_FLAGS_RELEASE:STRING": "-O2 -DNDEBUG",
            # FMPy's CMake project links no libraries; the model needs the C math library
            # (hosts without libm loaded could not dlopen the binary otherwise)
            "CMAKE_C_STANDARD_LIBRARIES:STRING": "" if os.name == "nt" else "-lm",
        },
    )
    source_dir = Path(fmpy.__file__).parent / "c-code"
    for cmd in (
        ["cmake", "-S", str(source_dir), "-B", str(build_dir)],
        ["cmake", "--build", str(build_dir), "--target", "install", "--config", "Release"],
    ):
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(
                f"building {MODEL_IDENTIFIER}: {' '.join(cmd[:2])} failed "
                f"(exit {proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
            )


def _zip(unzipdir: Path, fmu: Path) -> None:
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted(unzipdir.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(unzipdir).as_posix())


def build_fmu(version: int, fmu: Path, digest: str | None = None) -> Path:
    """Build one FMU (sources + binary) and write it to ``fmu`` atomically.

    Parameters
    ----------
    version : int
        FMI major version, 2 or 3.
    fmu : Path
        Destination file; replaced with an atomic rename once complete.
    digest : str, optional
        Source hash to stamp into the GUID (default: computed).
    """
    if version not in VERSIONS:
        raise ValueError(f"fmi_version must be one of {VERSIONS}, got {version!r}")
    digest = digest or source_hash()
    fmu = Path(fmu)
    fmu.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".build-", dir=fmu.parent) as tmp:
        tmp_path = Path(tmp)
        unzipdir = tmp_path / "fmu"
        _stage(version, unzipdir, digest)
        _compile(unzipdir, tmp_path / "cmake")
        partial = tmp_path / fmu.name
        _zip(unzipdir, partial)
        os.replace(partial, fmu)
    return fmu


def cache_dir() -> Path:
    """Directory of cached builds (see the module docstring for the lookup order)."""
    env = os.environ.get("TURRET_COSIM_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "turret-cosim"


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as fh:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - non-POSIX: rely on the atomic rename
            yield
            return
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def fmu_filename(version: int) -> str:
    """File name of the exported FMU for FMI ``version``."""
    return f"{MODEL_IDENTIFIER}_fmi{version}.fmu"


def ensure_built(fmi_version: int = 2) -> Path:
    """Return the path of the built TurretPlant FMU, building it on first use.

    Parameters
    ----------
    fmi_version : int
        2 (FMI 2.0 co-simulation) or 3 (FMI 3.0 co-simulation).

    Returns
    -------
    Path
        The cached .fmu file for the current sources.
    """
    if fmi_version not in VERSIONS:
        raise ValueError(f"fmi_version must be one of {VERSIONS}, got {fmi_version!r}")
    digest = source_hash()
    target = cache_dir() / f"{MODEL_IDENTIFIER}-{digest[:16]}" / fmu_filename(fmi_version)
    if target.is_file():
        return target
    with _locked(target.parent / f".lock-fmi{fmi_version}"):
        if not target.is_file():  # another process may have finished it meanwhile
            build_fmu(fmi_version, target, digest)
    return target


def export(out_dir: str | os.PathLike, versions: Iterable[int] = VERSIONS) -> list[Path]:
    """Write ``TurretPlant_fmi2.fmu`` / ``TurretPlant_fmi3.fmu`` into ``out_dir``.

    Returns
    -------
    list of Path
        The written files, in the order of ``versions``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for v in versions:
        src = ensure_built(v)
        dst = out / fmu_filename(v)
        tmp = dst.with_name(f".{dst.name}.{os.getpid()}.tmp")
        shutil.copyfile(src, tmp)
        os.replace(tmp, dst)
        written.append(dst)
    return written
