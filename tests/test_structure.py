"""The structure docs/architecture.md describes, enforced: import directions, public names,
module sizes, one equation-tag format."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("controller", "cosim", "hil", "fmu_plants")
#: a module over this many lines says why at its top
MAX_LINES = 420
LONG_REASON = "Why this module is long:"


def _modules(*packages: str) -> list[Path]:
    """The Python files of ``packages`` (default: every one of PACKAGES)."""
    return sorted(p for package in packages or PACKAGES for p in (ROOT / package).rglob("*.py"))


def _imports(path: Path) -> list[tuple[str, list[str], int]]:
    """(module, imported names, line) of every import in ``path``; relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                mod = ".".join([*base, mod] if mod else base)
            out.append((mod, [a.name for a in node.names], node.lineno))
    return out


FORBIDDEN = {
    "controller": ("cosim", "hil", "fmpy", "fmu_plants"),
    "cosim": ("hil",),
    "fmu_plants": ("controller", "cosim", "hil"),
}


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_import_direction(package):
    bad = [f"{path.relative_to(ROOT)}:{line} imports {mod}"
           for path in _modules(package) for mod, _, line in _imports(path)
           if mod.split(".")[0] in FORBIDDEN[package]]
    assert not bad, "\n".join(bad)


def test_no_private_names_imported_across_modules():
    bad = [f"{path.relative_to(ROOT)}:{line} imports {mod}.{n}"
           for path in _modules() for mod, names, line in _imports(path)
           if mod.split(".")[0] in PACKAGES
           for n in names if n.startswith("_") and not n.startswith("__")]
    assert not bad, "\n".join(bad)


def test_every_module_declares_its_public_names():
    missing = []
    for path in _modules():
        if path.name in ("__init__.py", "__main__.py"):
            continue
        text = path.read_text(encoding="utf-8")
        if not re.search(r"^__all__\s*=", text, re.M):
            missing.append(str(path.relative_to(ROOT)))
    assert not missing, "no __all__ in: " + ", ".join(missing)


def test_long_modules_say_why():
    long = []
    for path in _modules():
        text = path.read_text(encoding="utf-8")
        n = text.count("\n")
        doc = ast.get_docstring(ast.parse(text)) or ""
        if n > MAX_LINES and LONG_REASON not in doc:
            long.append(f"{path.relative_to(ROOT)} ({n} lines)")
    assert not long, f"over {MAX_LINES} lines without '{LONG_REASON}' in the docstring: " \
        + ", ".join(long)


#: thesis equations are tagged ``eq. 3.31`` (one per equation, so a grep finds each)
BAD_TAGS = [
    (re.compile(r"\beqs?\s+\d+\.\d+"), "'eq 3.x' without the period"),
    (re.compile(r"\beqs?\.?\s*\d+\.\d+\s*[-–]\s*\d+\.\d+"), "an equation range"),
]


def test_one_equation_tag_format():
    bad = []
    for path in _modules():
        for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for rx, what in BAD_TAGS:
                if rx.search(line):
                    bad.append(f"{path.relative_to(ROOT)}:{i}: {what}: {line.strip()}")
    assert not bad, "\n".join(bad[:40])


#: files outside the repository that docs must not cite (spelled apart so this file does not)
OUTSIDE = ("DESIGN" + ".md", "../" + "shared")


def test_docs_cite_only_the_project():
    bad = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = path.read_text(encoding="utf-8")
        if any(name in text for name in OUTSIDE):
            bad.append(path.name)
    assert not bad, f"cite docs/architecture.md instead of outside files: {bad}"
