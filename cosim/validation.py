"""Checks for config tables: every error names the key path, what was expected and what was found.

The scenario schema (:mod:`cosim.config`), the bench tables (:mod:`hil.config`), the sweep files
(:mod:`cosim.sweep`), the plant factories and the live page's parameter writes all use these
helpers, so every message reads the same: ``simulation.stop_time_s: expected a number > 0,
found -1``, ``simulation.stop_tme_s: unknown key (did you mean 'stop_time_s'?)``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from difflib import get_close_matches
from typing import Any

from cosim.errors import ConfigError

__all__ = [
    "MISSING", "suggestions", "did_you_mean", "closest", "type_name", "join_path",
    "check_keys", "get_table", "get_table_array", "get_number", "get_bool", "get_str", "check_like",
]

#: default for "the key is required"
MISSING: Any = object()
#: similarity cutoff of every suggestion (difflib ratio)
CUTOFF = 0.5


def suggestions(name: str, candidates: Iterable[str], n: int = 1) -> list[str]:
    """The candidates closest to ``name``: by similarity, else by case-insensitive containment."""
    candidates = list(candidates)
    close = get_close_matches(name, candidates, n=n, cutoff=CUTOFF)
    if not close:
        low = name.lower()
        close = [c for c in candidates if low and (low in c.lower() or c.lower() in low)][:n]
    return close


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest candidate, or an empty string."""
    close = suggestions(name, candidates, 1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def closest(name: str, candidates: Sequence[str], n: int = 3) -> str:
    """`` (closest: 'a', 'b')`` for up to ``n`` close candidates, or an empty string."""
    close = suggestions(name, candidates, n)
    return f" (closest: {', '.join(repr(c) for c in close)})" if close else ""


def type_name(v: Any) -> str:
    """What a user wrote, for "found ..." (``integer 3``, ``string 'x'``, ``a table``)."""
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, int):
        return f"integer {v}"
    if isinstance(v, float):
        return f"number {v:g}"
    if isinstance(v, str):
        return f"string {v!r}"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an array"
    return type(v).__name__


def join_path(path: str, key: str | int) -> str:
    """``plant`` + ``fmu`` -> ``plant.fmu``; ``events`` + 2 -> ``events[2]``."""
    return f"{path}[{key}]" if isinstance(key, int) else (f"{path}.{key}" if path else key)


def check_keys(table: dict, allowed: Iterable[str], path: str) -> None:
    """Unknown keys are errors, with a did-you-mean and the keys that are allowed."""
    allowed = list(allowed)
    for key in table:
        if key not in allowed:
            raise ConfigError(
                join_path(path, key),
                f"unknown key{did_you_mean(key, allowed)}; expected one of: "
                + ", ".join(sorted(allowed)),
            )


def get_table(cfg: dict, key: str, path: str, required: bool = False) -> dict:
    """The sub-table ``key`` (``{}`` when absent and not required)."""
    if key not in cfg:
        if required:
            raise ConfigError(join_path(path, key), "missing table: expected a table")
        return {}
    v = cfg[key]
    if not isinstance(v, dict):
        raise ConfigError(join_path(path, key), f"expected a table, found {type_name(v)}")
    return v


def _given(t: dict, key: str, p: str, default: Any, kind: str) -> bool:
    """Whether ``t`` has ``key`` (key path ``p``); a missing key with no default is an error
    (``missing key: expected <kind>``)."""
    if key in t:
        return True
    if default is MISSING:
        raise ConfigError(p, f"missing key: expected {kind}")
    return False


def get_table_array(parent: dict, key: str, path: str) -> list[tuple[str, dict]]:
    """The array of tables ``[[key]]`` (empty when absent) as (key path, table) pairs."""
    p = join_path(path, key)
    v = parent.get(key, [])
    if not isinstance(v, list):
        raise ConfigError(p, f"expected an array of tables ([[{p}]]), found {type_name(v)}")
    out = []
    for i, t in enumerate(v):
        tp = join_path(p, i)
        if not isinstance(t, dict):
            raise ConfigError(tp, f"expected a table, found {type_name(t)}")
        out.append((tp, t))
    return out


def get_number(t: dict, key: str, path: str, default: Any = MISSING, *, minimum=None,
               exclusive_min: bool = False, maximum=None, integer: bool = False,
               nonzero: bool = False):
    """A finite number (or an integer) within the given bounds."""
    p = join_path(path, key)
    kind = "an integer" if integer else "a number"
    if not _given(t, key, p, default, kind):
        return default
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or (integer and
                                                                  not isinstance(v, int)):
        raise ConfigError(p, f"expected {kind}, found {type_name(v)}")
    if not integer:
        v = float(v)
        if not math.isfinite(v):
            raise ConfigError(p, f"expected a finite number, found {v}")
    if minimum is not None:
        if exclusive_min and not v > minimum:
            raise ConfigError(p, f"expected {kind} > {_num(minimum)}, found {_num(v)}")
        if not exclusive_min and not v >= minimum:
            raise ConfigError(p, f"expected {kind} >= {_num(minimum)}, found {_num(v)}")
    if maximum is not None and v > maximum:
        raise ConfigError(p, f"expected {kind} <= {_num(maximum)}, found {_num(v)}")
    if nonzero and v == 0:
        raise ConfigError(p, f"expected a non-zero {kind[2:].lstrip()}, found 0")
    return v


def _num(x: float) -> str:
    """A bound or a value in a message: integers exactly, other numbers compactly."""
    return str(x) if isinstance(x, int) and not isinstance(x, bool) else f"{x:g}"


def _get_typed(t: dict, key: str, path: str, default: Any, typ: type, kind: str,
               expected: str | None = None) -> Any:
    """``t[key]`` when it is a ``typ`` (``kind`` in a message, ``expected`` in the one for the
    wrong type), ``default`` when absent."""
    p = join_path(path, key)
    if not _given(t, key, p, default, kind):
        return default
    v = t[key]
    if not isinstance(v, typ):
        raise ConfigError(p, f"expected {expected or kind}, found {type_name(v)}")
    return v


def get_bool(t: dict, key: str, path: str, default: Any = MISSING) -> bool:
    """A boolean (true/false)."""
    return _get_typed(t, key, path, default, bool, "a boolean", "a boolean (true/false)")


def get_str(t: dict, key: str, path: str, default: Any = MISSING, choices=None) -> str:
    """A string, optionally one of ``choices``."""
    v = _get_typed(t, key, path, default, str, "a string")
    if choices is not None and key in t and v not in choices:
        raise ConfigError(
            join_path(path, key), f"expected one of {', '.join(repr(c) for c in choices)}, "
            f"found {v!r}{did_you_mean(v, choices)}"
        )
    return v


def check_like(value: Any, default: Any, path: str) -> Any:
    """``value`` checked against the type of ``default`` (a dataclass field's default).

    A float field takes any finite number, an integer field only integers, a switch only
    true/false, a string field a string, a tuple field an array.
    """
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(path, f"expected a boolean, found {type_name(value)}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(path, f"expected an integer, found {type_name(value)}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(path, f"expected a number, found {type_name(value)}")
        v = float(value)
        if not math.isfinite(v) and not (math.isinf(v) and v == default):
            # inf only where the field's own default is inf ("no limit")
            raise ConfigError(path, f"expected a finite number, found {value}")
        return v
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(path, f"expected a string, found {type_name(value)}")
        return value
    if isinstance(default, tuple | list):
        if not isinstance(value, list):
            raise ConfigError(path, f"expected an array, found {type_name(value)}")
        return tuple(value)
    return value
