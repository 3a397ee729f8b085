"""Messages from the page, checked before anything reaches the loop.

A message is a JSON object with a ``type``. Writes (``set``, ``command``, ``start``, ``stop``)
carry the run's token as well as arriving on an authenticated connection. A controller option
is checked by :func:`cosim.config.check_controller_option` (the check of the config's
``[[events]]``) and then by the controller's own parameter checks (``AxisParams``), so a value
the controller would refuse is answered here and never applied; a rate command by
:func:`cosim.config.check_command_value`.
"""

from __future__ import annotations

import dataclasses
import hmac
import json
import math
from dataclasses import dataclass
from typing import Any

from cosim import axis_params
from cosim.errors import ConfigError
from cosim.validation import did_you_mean, type_name

__all__ = ["Request", "RequestError", "parse_message", "check_change", "token_matches",
           "WRITE_TYPES", "MAX_MESSAGE_BYTES"]

WRITE_TYPES = ("set", "command", "start", "stop")
READ_TYPES = ("subscribe", "ping")
MAX_MESSAGE_BYTES = 16384
MAX_SUBSCRIBED = 64


class RequestError(ValueError):
    """A message the server answers with an error (``path`` names the offending key)."""

    def __init__(self, message: str, path: str = ""):
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}" if path else message)


@dataclass
class Request:
    """A checked message: ``type`` and, for writes, the change to hand to the loop."""

    type: str
    change: dict | None = None  # {"kind": ..., "axis": ..., "option": ..., "value": ...}
    columns: list[str] | None = None
    window_s: float | None = None
    id: Any = None


def token_matches(given: Any, token: str) -> bool:
    """Constant-time comparison of a presented token with the run's."""
    if not isinstance(given, str) or not given:
        return False
    return hmac.compare_digest(given.encode(), token.encode())


def _float_const(name: str) -> float:
    raise RequestError(f"expected a finite number, found {name}")


def parse_message(text: str | bytes, token: str) -> dict:
    """JSON text -> an object with a known ``type``; writes must carry the token."""
    if isinstance(text, bytes):
        if len(text) > MAX_MESSAGE_BYTES:
            raise RequestError(f"message larger than {MAX_MESSAGE_BYTES} bytes")
        try:
            text = text.decode()
        except UnicodeDecodeError:
            raise RequestError("expected UTF-8 JSON text") from None
    if len(text) > MAX_MESSAGE_BYTES:
        raise RequestError(f"message larger than {MAX_MESSAGE_BYTES} bytes")
    try:
        msg = json.loads(text, parse_constant=_float_const)
    except RequestError:
        raise
    except ValueError as exc:
        raise RequestError(f"expected a JSON object, found invalid JSON ({exc.msg})") from None
    if not isinstance(msg, dict):
        raise RequestError(f"expected a JSON object, found {type_name(msg)}")
    kind = msg.get("type")
    known = WRITE_TYPES + READ_TYPES
    if not isinstance(kind, str) or kind not in known:
        raise RequestError(f"expected one of {', '.join(known)}; found {kind!r}"
                           f"{did_you_mean(str(kind), known)}", "type")
    if kind in WRITE_TYPES and not token_matches(msg.get("token"), token):
        raise RequestError("a write needs the run's token", "token")
    return msg


def check_change(msg: dict, axes: list[str], params: dict) -> Request:
    """A parsed message -> a :class:`Request`; a change is fully checked.

    Parameters
    ----------
    msg : dict
        From :func:`parse_message`.
    axes : list of str
        The run's axes.
    params : dict
        Axis -> the controller's ``AxisParams`` now (the controller's own checks run on a
        copy with the new value).
    """
    kind = msg["type"]
    rid = msg.get("id")
    if kind in ("start", "stop", "ping"):
        return Request(kind, id=rid)
    if kind == "subscribe":
        cols = msg.get("columns", [])
        if not isinstance(cols, list) or not all(isinstance(c, str) for c in cols):
            raise RequestError(f"expected an array of series names, found "
                               f"{type_name(cols)}", "columns")
        if len(cols) > MAX_SUBSCRIBED:
            raise RequestError(f"expected at most {MAX_SUBSCRIBED} series, found {len(cols)}",
                               "columns")
        w = msg.get("window_s", 10.0)
        if isinstance(w, bool) or not isinstance(w, int | float) or not (
                math.isfinite(w) and w > 0):
            raise RequestError(f"expected a number of seconds > 0, found {w!r}", "window_s")
        return Request(kind, columns=cols, window_s=float(w), id=rid)
    if kind == "command":
        axis = _axis(msg.get("axis"), axes, "axis")
        if "value" not in msg:
            raise RequestError("missing key: expected the rate command in deg/s", "value")
        try:
            from cosim.config import check_command_value

            v = check_command_value(msg["value"], f"live.command.{axis}.value")
        except ConfigError as exc:
            raise RequestError(exc.message, exc.path) from None
        return Request(kind, change={"kind": "command", "axis": axis, "value": v}, id=rid)
    target = msg.get("target")
    if not isinstance(target, str) or "." not in target:
        raise RequestError(f"expected '<axis>.<option>', found {target!r}", "target")
    axis, _, option = target.partition(".")
    axis = _axis(axis, axes, "target")
    if "value" not in msg:
        raise RequestError("missing key: expected the option's value", "value")
    path = f"live.{axis}.{option}"
    try:
        value = axis_params.check_controller_option(axis, option, msg["value"], path)
        if option in {f.name for f in dataclasses.fields(params[axis])}:
            dataclasses.replace(params[axis], **{option: value})
        elif option == axis_params.FRICTION_RESTART and (
                why := axis_params.restart_refusal(params[axis].friction_estimator)):
            raise RequestError(why, path)
    except ConfigError as exc:
        raise RequestError(exc.message, exc.path) from None
    except (ValueError, TypeError) as exc:
        raise RequestError(f"refused by the controller: {exc}", path) from None
    change = {"kind": "controller", "axis": axis, "option": option, "value": value}
    return Request(kind, change=change, id=rid)


def _axis(axis: Any, axes: list[str], path: str) -> str:
    if not isinstance(axis, str) or axis not in axes:
        raise RequestError(f"expected an axis, one of {', '.join(axes)}; found {axis!r}"
                           f"{did_you_mean(str(axis), axes)}", path)
    return axis
