"""Command-line options of the live page, shared by ``cosim run`` and ``cosim scope``."""

from __future__ import annotations

import argparse
import ipaddress
import re
import sys

from cosim.errors import ConfigError

__all__ = ["add_live_arguments", "add_bind_arguments", "parse_hostport", "check_bind",
           "monitor_from_args", "DEFAULT_BIND"]

DEFAULT_BIND = "127.0.0.1:0"
_HOSTPORT = re.compile(r"^(?:(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]*):)?(?P<port>\d{1,5})$")


def parse_hostport(text: str, flag: str = "--live") -> tuple[str, int]:
    """``HOST:PORT``, ``:PORT``, ``PORT`` or ``HOST`` -> (host, port); host 127.0.0.1 and port
    0 (a free one) by default."""
    m = _HOSTPORT.match(text)
    if m is None and re.fullmatch(r"\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9-]+(\.[A-Za-z0-9-]+)*", text) \
            and not text.endswith((".toml", ".json")):
        return text, 0
    if m is None or int(m["port"]) > 65535:
        raise ConfigError(flag, f"expected HOST:PORT (e.g. 127.0.0.1:8765 or :0 for a free "
                          f"port), found {text!r}; put {flag} after the config file or write "
                          f"{flag}=HOST:PORT")
    return (m["host"] or "127.0.0.1"), int(m["port"])


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_bind(host: str, public: bool, flag: str = "--live", stream=None) -> None:
    """A non-loopback address needs ``--live-public``; with it, a warning is printed."""
    if is_loopback(host):
        return
    if not public:
        raise ConfigError(flag, f"{host!r} is not a loopback address: the page (and its "
                          "parameter writes) would be reachable from other machines; pass "
                          "--live-public to allow it")
    print(f"warning: the live page listens on {host}, reachable from other machines; anyone "
          "with the URL's token can change the running controller", file=stream or sys.stderr,
          flush=True)


def add_bind_arguments(parser: argparse.ArgumentParser, flag: str = "--live",
                       help_: str = "serve the live page at HOST:PORT") -> None:
    """``flag [HOST:PORT]`` (default 127.0.0.1 and a free port) and ``--live-public``."""
    parser.add_argument(flag, nargs="?", const=DEFAULT_BIND, default=None, metavar="HOST:PORT",
                        help=f"{help_} (default 127.0.0.1 with a free port; the URL with its "
                        "access token is printed)")
    parser.add_argument("--live-public", action="store_true",
                        help="allow a non-loopback HOST (prints a warning; the token still "
                        "guards every request)")


def add_live_arguments(parser: argparse.ArgumentParser) -> None:
    """``--live [HOST:PORT]``, ``--live-public`` and ``--wait-start`` for ``cosim run``."""
    add_bind_arguments(parser, "--live", "watch and steer the run on a live page")
    parser.add_argument("--wait-start", action="store_true",
                        help="with --live: hold the loop (outputs safe) until the page's start "
                        "button")


def monitor_from_args(args: argparse.Namespace, scenario, stream=None):
    """The live monitor ``cosim run`` passes to :func:`cosim.scenario.run`, or None.

    Prints the page's URL with its token. The caller closes it (``monitor.close()``) after
    the run, also on errors.
    """
    live = getattr(args, "live", None)
    if live is None:
        if getattr(args, "wait_start", False):
            raise ConfigError("--wait-start", "expected --live as well (the start button is "
                              "on the live page)")
        return None
    host, port = parse_hostport(live)
    check_bind(host, bool(getattr(args, "live_public", False)), stream=stream)
    from cosim.live.monitor import LiveMonitor

    return LiveMonitor(scenario, host=host, port=port,
                       public=bool(getattr(args, "live_public", False)),
                       wait_start=bool(getattr(args, "wait_start", False)), stream=stream)
