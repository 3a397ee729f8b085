"""The live page's server process (``python -m cosim.live.serve``), started by the monitor.

It talks to its parent in JSON lines: the first line on standard input says where to listen
(the reply gives the port), a later ``attach`` line names the shared ring of the run (reply
``attached``); the end of standard input (the parent closed it, or died) ends the process.
Running apart from the loop's process, its work never takes the loop's interpreter lock.
"""

from __future__ import annotations

import json
import logging
import signal
import sys
import threading

__all__ = ["main"]


def _say(msg: dict) -> None:
    sys.stdout.write(json.dumps(msg) + "\n")
    sys.stdout.flush()


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when the page goes
    logging.getLogger("tornado.access").setLevel(logging.CRITICAL)  # no line per request
    line = sys.stdin.readline()
    if not line:
        return 0
    try:
        init = json.loads(line)
        from tornado.ioloop import IOLoop

        from cosim.live.server import LiveServer
        from cosim.live.sources import LiveSource

        source = LiveSource(init.get("title", ""), bench=bool(init.get("bench")),
                            wait_start=bool(init.get("wait_start")))
        server = LiveServer(source, init["token"], init.get("host", "127.0.0.1"),
                            int(init.get("port", 0)), public=bool(init.get("public")))
        import cosim.config  # noqa: F401 - the checks of the first change must not wait
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
        _say({"error": f"{type(exc).__name__}: {exc}"})
        return 1
    loop = IOLoop.current()
    server.start()
    _say({"port": server.port})

    def attach(info: dict) -> None:
        try:
            source.attach(info)
        except Exception as exc:  # noqa: BLE001
            _say({"error": f"attach failed: {type(exc).__name__}: {exc}"})
            return
        _say({"attached": True})

    def read_parent() -> None:
        for ln in sys.stdin:
            try:
                msg = json.loads(ln)
            except ValueError:
                continue
            if "attach" in msg:
                loop.add_callback(attach, msg)
        loop.add_callback(loop.stop)

    threading.Thread(target=read_parent, name="parent", daemon=True).start()
    try:
        loop.start()
    finally:
        server.stop()
        source.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
