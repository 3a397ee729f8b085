"""``cosim scope RUN_DIR``: the live page on a run directory, finished or still being written.

The page is the one ``cosim run --live`` serves, read only: it plots the recorded time series
(following it while another process appends to it), the run's events and its Bode plot. Serves
until Ctrl-C.
"""

from __future__ import annotations

import argparse
import secrets
import sys
from pathlib import Path

__all__ = ["add_arguments", "main"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from cosim.live.args import DEFAULT_BIND, add_bind_arguments

    parser.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run directory")
    add_bind_arguments(parser, "--bind", "serve the page at HOST:PORT")
    parser.set_defaults(bind=DEFAULT_BIND)
    parser.add_argument("--open", action="store_true", help="open the page in the browser")
    parser.epilog = "Serves until Ctrl-C. Exit codes: 0 ok, 1 error, 2 bad arguments."


def main(args: argparse.Namespace) -> int:
    import logging

    from tornado.ioloop import IOLoop

    from cosim.errors import ConfigError
    from cosim.live.args import check_bind, parse_hostport
    from cosim.live.server import LiveServer
    from cosim.live.sources import RunDirSource

    host, port = parse_hostport(args.bind or "127.0.0.1:0", "--bind")
    check_bind(host, args.live_public, "--bind")
    try:
        source = RunDirSource(args.run_dir)
    except FileNotFoundError as exc:
        raise ConfigError("RUN_DIR", str(exc)) from None
    logging.getLogger("tornado.access").setLevel(logging.CRITICAL)
    token = secrets.token_urlsafe(24)
    server = LiveServer(source, token, host, port, public=args.live_public)
    shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
    url = f"http://{shown}:{server.port}/?token={token}"
    print(f"scope of {args.run_dir}: {url}  (Ctrl-C ends)", flush=True)
    if args.open:
        import webbrowser

        webbrowser.open(url)
    server.start()
    try:
        IOLoop.current().start()
    except KeyboardInterrupt:
        print("cosim scope: stopped", file=sys.stderr)
    finally:
        server.stop()
    return 0
