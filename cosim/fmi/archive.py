"""Opening an FMU file: every check that needs no binary, then a safe extraction.

:meth:`FmuArchive.open` reads the archive without extracting anything and refuses, with a
one-line :class:`FmuFileError`: a file that is not a zip archive; an archive without
``modelDescription.xml``; malformed XML (with line and column); FMI 1.0 (and unknown versions);
entries with absolute paths or ``..`` components; FMI 3.0 clocks and scheduled execution (not
supported: the FMU is refused naming the feature). :meth:`FmuArchive.binary_problem` says when no
binary exists for this platform (naming the platforms the FMU has). :meth:`FmuArchive.extract`
unpacks into a fresh temporary directory that :meth:`FmuArchive.cleanup` removes again; nothing
is ever written outside it.
"""

from __future__ import annotations

import os
import shutil
import stat
import tempfile
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any

import fmpy


class FmuFileError(Exception):
    """The FMU file cannot be used; the message is one line and names the file."""


def platform_dir(fmi_version: int) -> str:
    """Name of this platform's ``binaries/`` folder (FMI 2.0 ``linux64``, 3.0 ``x86_64-linux``)."""
    return fmpy.platform if fmi_version == 2 else fmpy.platform_tuple


def _unsafe(name: str) -> str | None:
    """Why an archive entry name could write outside the extraction directory, or None."""
    n = name.replace("\\", "/")
    if n.startswith("/") or (len(n) > 1 and n[1] == ":"):
        return "an absolute path"
    if ".." in PurePosixPath(n).parts:
        return "a '..' component"
    return None


#: temporary extraction directories are ``<tmp>/cosim-fmu-<pid>-<random>``
EXTRACT_PREFIX = "cosim-fmu-"


def remove_stale_extractions(tmp_dir: str | Path | None = None) -> list[Path]:
    """Remove the extraction directories of processes that no longer run (a killed run cannot
    remove its own); returns what was removed. A live process' directories are never touched."""
    removed = []
    for d in Path(tmp_dir or tempfile.gettempdir()).glob(f"{EXTRACT_PREFIX}*-*"):
        pid = d.name[len(EXTRACT_PREFIX):].split("-", 1)[0]
        if not pid.isdigit() or not d.is_dir() or d.is_symlink():
            continue
        try:
            os.kill(int(pid), 0)
            continue  # alive (or another user's process of that number): keep
        except ProcessLookupError:
            pass
        except (PermissionError, OverflowError):
            continue
        shutil.rmtree(d, ignore_errors=True)
        removed.append(d)
    return removed


class FmuArchive:
    """An opened (and checked) FMU file; extract it with :meth:`extract`.

    Attributes
    ----------
    path : Path
    model_description : fmpy.model_description.ModelDescription
    fmi_version : int
        2 or 3.
    unzip_dir : Path or None
        Set by :meth:`extract`, removed by :meth:`cleanup`.
    """

    def __init__(self, path: Path, model_description: Any, names: list[str]):
        self.path = path
        self.model_description = model_description
        self.fmi_version = int(str(model_description.fmiVersion).split(".")[0])
        self._names = names
        self.unzip_dir: Path | None = None

    @classmethod
    def open(cls, path: str | os.PathLike) -> FmuArchive:
        """Read and check ``path`` (nothing is extracted). Raises :class:`FmuFileError`."""
        from fmpy import read_model_description
        from lxml import etree

        p = Path(path)
        label = p.name
        if not p.is_file():
            raise FmuFileError(f"{label}: no such file")
        if not zipfile.is_zipfile(p):
            raise FmuFileError(f"{label} is not an FMU: not a zip archive")
        try:
            with zipfile.ZipFile(p) as zf:
                infos = zf.infolist()
                for info in infos:
                    why = _unsafe(info.filename)
                    if why:
                        raise FmuFileError(f"{label}: archive entry {info.filename!r} has {why}; "
                                           "refusing to extract it")
                names = [i.filename for i in infos]
                if "modelDescription.xml" not in names:
                    raise FmuFileError(f"{label} is not an FMU: it has no modelDescription.xml "
                                       "at the top level of the archive")
                xml = zf.read("modelDescription.xml")
        except (zipfile.BadZipFile, OSError) as exc:
            raise FmuFileError(f"{label}: cannot read the archive: {exc}") from None
        try:
            root = etree.fromstring(xml)
        except etree.XMLSyntaxError as exc:
            raise FmuFileError(f"{label}: modelDescription.xml is not well-formed XML: "
                               f"{exc}") from None
        version = str(root.get("fmiVersion") or "")
        if version.startswith("1."):
            raise FmuFileError(f"{label}: FMI 1.0 is not supported; export FMI 2.0 or 3.0")
        if version != "2.0" and not version.startswith("3."):
            raise FmuFileError(f"{label}: unsupported FMI version {version or '(none)'!r}; "
                               "expected 2.0 or 3.0")
        try:
            md = read_model_description(str(p), validate=False)
        except Exception as exc:  # noqa: BLE001 - FMPy raises plain exceptions for bad content
            msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise FmuFileError(f"{label}: cannot read modelDescription.xml: {msg}") from None
        if md.coSimulation is None and md.modelExchange is None:
            if getattr(md, "scheduledExecution", None) is not None:
                raise FmuFileError(f"{label}: FMI 3.0 scheduled execution is not supported "
                                   "(the FMU has no co-simulation or model-exchange interface); "
                                   "export it for co-simulation or model exchange")
            raise FmuFileError(f"{label} has neither a co-simulation nor a model-exchange "
                               "interface")
        clocks = [v.name for v in md.modelVariables if v.type == "Clock"]
        if clocks:
            clocked = [v.name for v in md.modelVariables if getattr(v, "clocks", None)]
            raise FmuFileError(
                f"{label}: FMI 3.0 clocks are not supported: it declares the clock"
                f"{'s' if len(clocks) > 1 else ''} {', '.join(map(repr, clocks))}"
                + (f" (clocked: {', '.join(map(repr, clocked))})" if clocked else "")
                + "; export the FMU without clocks")
        return cls(p, md, names)

    # -- interfaces and binaries ---------------------------------------------------------------

    def interfaces(self) -> list[str]:
        """Interfaces the FMU declares: ``"cs"`` and/or ``"me"``."""
        md = self.model_description
        return [k for k, i in (("cs", md.coSimulation), ("me", md.modelExchange)) if i]

    def model_identifier(self, interface: str) -> str:
        md = self.model_description
        return (md.coSimulation if interface == "cs" else md.modelExchange).modelIdentifier

    def platforms(self) -> list[str]:
        """Platform folders under ``binaries/`` that hold at least one file."""
        out = set()
        for n in self._names:
            parts = n.split("/")
            if len(parts) >= 3 and parts[0] == "binaries" and parts[2]:
                out.add(parts[1])
        return sorted(out)

    def library_name(self, interface: str) -> str:
        """Archive path of this platform's binary for ``interface``."""
        return (f"binaries/{platform_dir(self.fmi_version)}/"
                f"{self.model_identifier(interface)}{fmpy.sharedLibraryExtension}")

    def binary_problem(self, interface: str) -> str | None:
        """Why the FMU cannot run here (no binary for this platform), or None."""
        lib = self.library_name(interface)
        if lib in self._names:
            return None
        have = self.platforms()
        here = platform_dir(self.fmi_version)
        if not have:
            return (f"{self.path.name} has no binaries (a source-only FMU); compile it for "
                    f"{here} first")
        if here in have:
            return f"{self.path.name} has no {lib} (binaries/{here} holds other files)"
        return (f"{self.path.name} has no binary for this platform ({here}); it has binaries "
                f"for {', '.join(have)}")

    # -- extraction ----------------------------------------------------------------------------

    def extract(self) -> Path:
        """Unpack into a new temporary directory (entries were checked in :meth:`open`)."""
        if self.unzip_dir is not None:
            return self.unzip_dir
        remove_stale_extractions()
        tmp = Path(tempfile.mkdtemp(prefix=f"{EXTRACT_PREFIX}{os.getpid()}-"))  # whose it is
        root = tmp.resolve()
        try:
            with zipfile.ZipFile(self.path) as zf:
                for info in zf.infolist():
                    if _unsafe(info.filename):  # checked in open(); the file may have changed
                        raise FmuFileError(f"{self.path.name}: archive entry "
                                           f"{info.filename!r} is unsafe")
                    if stat.S_ISLNK(info.external_attr >> 16):
                        continue  # never follow links out of the directory
                    dest = (root / info.filename).resolve()
                    if root not in dest.parents and dest != root:
                        raise FmuFileError(f"{self.path.name}: archive entry "
                                           f"{info.filename!r} leaves the extraction directory")
                    zf.extract(info, root)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        self.unzip_dir = tmp
        return tmp

    def cleanup(self) -> None:
        """Remove the extracted files. Safe to call more than once."""
        d, self.unzip_dir = self.unzip_dir, None
        if d is not None:
            shutil.rmtree(d, ignore_errors=True)

    def __enter__(self) -> FmuArchive:
        return self

    def __exit__(self, *exc: object) -> None:
        self.cleanup()


__all__ = ["FmuArchive", "FmuFileError", "platform_dir", "EXTRACT_PREFIX",
           "remove_stale_extractions"]
