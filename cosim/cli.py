"""The ``cosim`` command: short verbs in FMPy's habit.

Each verb lives in its own module exposing ``add_arguments(parser)`` and ``main(args) -> int``;
modules are imported only when their verb runs, so ``cosim --help`` stays fast.

Exit codes: 0 success, 1 unexpected error, 2 config error, 3 plant error during the run,
4 safety fault (bench), 130 interrupted (Ctrl-C / SIGTERM; data and summary kept).
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import traceback

from cosim import __version__
from cosim.errors import CosimError
from cosim.interrupts import StopSignals

__all__ = ["EXIT_INTERRUPTED", "build_parser", "main"]

#: verb -> (module, one-line help)
VERBS: dict[str, tuple[str, str]] = {
    "run": ("cosim.commands.run", "run a scenario config (FMU plant or HIL board)"),
    "validate": ("cosim.commands.validate", "check a config and its plant without running"),
    "plot": ("cosim.commands.plot", "(re)draw the figures of a run directory"),
    "fmu": ("cosim.commands.fmu", "built-in plant FMUs: build / export"),
    "analyze": ("cosim.commands.analyze", "linear analysis of the identified models of a run"),
    "identify": ("cosim.commands.identify", "measure a plant's frequency response on the FMU"),
    "sweep": ("cosim.commands.sweep", "run a grid of scenario variants (local pool or Dask)"),
    "results": ("cosim.commands.results", "run the scenario matrix and the thesis' studies; "
                "write docs/results.md"),
    "scope": ("cosim.commands.scope", "the live page on a run directory (finished or running)"),
}

EXIT_INTERRUPTED = 130


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="FMU co-simulation of turret stabilization controllers.",
        epilog="Exit codes: 0 ok, 1 error, 2 config error, 3 plant error, 4 safety fault, "
        "130 interrupted.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="print the traceback of an internal error (exit code 1)")
    sub = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for verb, (module, help_) in VERBS.items():
        p = sub.add_parser(verb, help=help_, description=help_)
        p.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    parser = build_parser()
    # only the chosen verb's module is imported and given its arguments
    verb = next((a for a in argv if not a.startswith("-")), None)
    if verb in VERBS:
        subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        importlib.import_module(VERBS[verb][0]).add_arguments(subparsers.choices[verb])
    args = parser.parse_args(argv)
    module = importlib.import_module(args._module)

    def terminate(signum, _frame):  # SIGTERM outside a run's loop ends the verb like Ctrl-C
        raise KeyboardInterrupt(signal.Signals(signum).name)

    try:
        with StopSignals(terminate):
            return int(module.main(args) or 0)
    except CosimError as exc:
        print(f"cosim {args.verb}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"cosim {args.verb}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - a bug: one line, the traceback on request
        first = str(exc).splitlines()[0] if str(exc) else ""
        print(f"cosim {args.verb}: internal error: {type(exc).__name__}: {first}"
              + ("" if debug else " (run again with --debug for the traceback)"),
              file=sys.stderr)
        if debug:
            traceback.print_exc()
        return 1


if __name__ == "__main__":
    sys.exit(main())
