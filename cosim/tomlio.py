"""TOML in and out: reading config files, ``--set`` overrides, and a small writer.

``tomllib`` only reads; the resolved config of a run and the sweep variants are written by
:func:`dumps_toml`, whose values read back to what was written.
"""

from __future__ import annotations

import copy
import functools
import math
import re
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from cosim.errors import ConfigError
from cosim.validation import join_path, type_name

__all__ = ["load_toml", "parse_override", "apply_overrides", "toml_str", "toml_key", "toml_value",
           "dumps_toml"]


def load_toml(path: str | Path) -> dict:
    """Parse a TOML file; syntax errors become ConfigError with the line and column."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("", f"config file {str(path)!r} not found") from None
    except IsADirectoryError:
        raise ConfigError("", f"config file {str(path)!r} is a directory") from None
    except UnicodeDecodeError as exc:
        raise ConfigError("", f"{path.name}: expected UTF-8 text (a TOML file), found byte "
                          f"0x{exc.object[exc.start]:02x} at offset {exc.start}") from None
    except OSError as exc:
        raise ConfigError("", f"cannot read config file {str(path)!r}: {exc.strerror}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("", f"{path.name}: invalid TOML: {exc}") from None


def parse_override(item: str) -> tuple[list[str | int], Any]:
    """``"a.b.c=value"`` -> (["a", "b", "c"], value); the value is read as TOML, else string."""
    parts, value = _parse_override(item)
    # parsed once per distinct item (a sweep applies the same few to each of its points);
    # a table or array is handed out as a copy, as the caller may change it
    return list(parts), copy.deepcopy(value) if isinstance(value, list | dict) else value


@functools.lru_cache(maxsize=4096)
def _parse_override(item: str) -> tuple[tuple[str | int, ...], Any]:
    if "=" not in item:
        raise ConfigError("--set", f"expected key.path=value, found {item!r}")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key or not re.fullmatch(r"[A-Za-z0-9_\-.\[\]]+", key):
        raise ConfigError("--set", f"expected a dotted key path before '=', found {key!r}")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    parts: list[str | int] = []
    for part in re.split(r"\.|\[|\]", key):
        if part == "":
            continue
        parts.append(int(part) if part.isdigit() else part)
    return tuple(parts), value


def apply_overrides(cfg: dict, overrides: Iterable[str]) -> dict:
    """Apply ``--set key.path=value`` items (list items by index: ``events.0.value=3``)."""
    cfg = copy.deepcopy(cfg)
    for item in overrides or ():
        parts, value = parse_override(item)
        node: Any = cfg
        path = ""
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            here = join_path(path, part)
            if isinstance(node, list):
                if not isinstance(part, int):
                    raise ConfigError(f"--set {here}", f"{path} is an array: expected an index "
                                      f"0..{len(node) - 1}, found {part!r}")
                if part >= len(node):
                    raise ConfigError(f"--set {here}", f"{path} has {len(node)} item(s) "
                                      f"(indices 0..{len(node) - 1}), found index {part}"
                                      if node else f"{path} is an empty array")
            elif isinstance(part, int):
                raise ConfigError(f"--set {here}", f"{path or 'the config'} is not an array but "
                                  f"{type_name(node)}")
            elif not isinstance(node, dict):
                raise ConfigError(f"--set {path}", f"expected a table, found {type_name(node)}")
            if last:
                node[part] = value
            else:
                if isinstance(node, dict):
                    node = node.setdefault(part, [] if isinstance(parts[i + 1], int) else {})
                    if isinstance(node, list) and not node and isinstance(parts[i + 1], int):
                        raise ConfigError(f"--set {join_path(here, parts[i + 1])}",
                                          f"the config has no {here} (its [[{here}]] tables "
                                          "are added in the file)")
                else:
                    node = node[part]
            path = here
    return cfg


def toml_str(s: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    out = []
    for ch in s:
        o = ord(ch)
        if ch in '"\\' or (o < 0x20 and ch != "\t") or o == 0x7F:
            out.append(f"\\u{o:04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_key(k: str) -> str:
    """A key, bare where TOML allows it, else quoted."""
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else toml_str(k)


def toml_value(v: Any) -> str:
    """One value in TOML syntax (also the form `--set` takes)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return toml_str(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()
                               if x is not None) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps_toml(data: dict) -> str:
    """Serialize nested dicts/lists/scalars to TOML (None values are omitted)."""
    lines: list[str] = []

    def table(d: dict, prefix: str) -> None:
        scalars = [(k, v) for k, v in d.items() if v is not None and not isinstance(v, dict)
                   and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))]
        subs = [(k, v) for k, v in d.items() if isinstance(v, dict)]
        arrays = [(k, v) for k, v in d.items() if isinstance(v, list) and v
                  and all(isinstance(x, dict) for x in v)]
        if prefix and (scalars or not (subs or arrays)):
            lines.append(f"\n[{prefix}]")
        for k, v in scalars:
            lines.append(f"{toml_key(k)} = {toml_value(v)}")
        for k, v in subs:
            table(v, f"{prefix}.{toml_key(k)}" if prefix else toml_key(k))
        for k, v in arrays:
            name = f"{prefix}.{toml_key(k)}" if prefix else toml_key(k)
            for item in v:
                lines.append(f"\n[[{name}]]")
                for ik, iv in item.items():
                    if iv is not None:
                        lines.append(f"{toml_key(ik)} = {toml_value(iv)}")

    table(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"
