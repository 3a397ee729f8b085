"""Fuzzing the command line: no input a user can give crashes ``cosim``.

Hypothesis mutates the shipped example configs (``examples/*.toml``) and the command line:
keys dropped or added, values of another type, NaN / inf / huge / negative numbers, random
strings, tables where values belong and values where tables belong, random bytes or broken
text as the file, ``--set`` items, ``--stop-time`` values, unknown flags. Each case runs
``cosim validate`` and, when it validates, ``cosim validate`` and ``cosim run --stop-time 0.01``
with the same ``--set`` items. Asserted for every call:

- the exit code is 0, 2 or 3, or 4 for a safety fault in a bench run (1 is an internal
  error, a signal a crash);
- no traceback on stderr;
- nothing is written anywhere but the run directory (the case's own directory tree, the
  examples and the working directory are compared before and after) and no temporary
  directory is left behind (the case gets its own ``TMPDIR``, which must end empty);
- ``cosim run`` leaves no temporary file in the run directory, creates no run directory when
  it reports a config error, and reports one exactly when ``cosim validate`` does.

The calls go through :func:`cosim.cli.main` in a forked copy of the test process (fast, and a
crash, a hang or a runaway allocation ends only the copy, under an address-space ceiling);
a few cases run ``python -m cosim.cli`` in a real subprocess instead.

Profiles: the default test runs 100 cases with a fixed seed (``derandomize``); the
``slow``-marked one runs 400, and a ``slow``-marked exhaustive test puts each nasty number
into every numeric key of the examples (where random cases are thin).
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from cosim.recording import SUMMARY_FILE, temporary_files
from cosim.tomlio import toml_key, toml_value

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES_DIR = ROOT / "examples"
EXAMPLES = {p.name: p.read_text(encoding="utf-8") for p in sorted(EXAMPLES_DIR.glob("*.toml"))}
PARSED = {name: tomllib.loads(text) for name, text in EXAMPLES.items()}
#: each bench example starts a virtual board process (about a second per call): drawn a third
#: as often as a simulated one
POOL = sorted(n for n in EXAMPLES if not n.startswith("bench_")) * 3 + sorted(
    n for n in EXAMPLES if n.startswith("bench_"))
ALLOWED = {0, 2, 3}
#: ``cosim run`` on a bench config may also end in a safety fault (exit 4, documented)
ALLOWED_RUN = ALLOWED | {4}
#: a call that has not answered after this long is stopped and reported (a bench validate,
#: the slowest call, takes about a second)
HANG_S = 120
#: address space a case may add to the test process's before allocations fail
MEMORY_HEADROOM = 3 << 30
#: replaced by the case's own directory when the config is written ("elsewhere" paths)
ROOT_TOKEN = "@ROOT@"

COMMON = settings(derandomize=True, database=None, deadline=None, print_blob=False,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                         HealthCheck.filter_too_much,
                                         HealthCheck.large_base_example])
settings.register_profile("cosim-ci", COMMON, max_examples=100)
settings.register_profile("cosim-slow", COMMON, max_examples=400)
settings.register_profile("cosim-subprocess", COMMON, max_examples=8)


# --------------------------------------------------------------------------------------------
# TOML out through the project's own writer (inline tables, so one line per top key)

def dumps(doc: dict) -> str:
    return "".join(f"{toml_key(k)} = {toml_value(v)}\n" for k, v in doc.items())


# --------------------------------------------------------------------------------------------
# values

NASTY_FLOATS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 0.0, -1.0, 1e-9,
                0.5]
# integers either small or far beyond any allocation (2**40 rows of anything fails at once;
# sizes in between could really be allocated)
NASTY_INTS = [0, -1, 1, -(2**31) - 1, 2**40, 2**63 - 1, -(2**63), 10**30, -(10**30)]
NASTY_STRINGS = ["", " ", "builtin", "nan", "inf", "elevation", "traverse", "*", "gyro_el",
                 "u_el", "sinus", "virtual", "stab", "a\x00b", "~", ".", "..", "/", "/dev/null",
                 f"{ROOT_TOKEN}/elsewhere", f"{ROOT_TOKEN}/elsewhere/x.fmu", "../elsewhere",
                 "elsewhere/x.fmu", f"{ROOT_TOKEN}/examples/elevation_apg_tuner.toml"]
TEXT = st.text(st.characters(exclude_categories=("Cs",)), max_size=12)


def _all_keys(v: Any) -> set[str]:
    if isinstance(v, dict):
        return set(v) | {k for x in v.values() for k in _all_keys(x)}
    if isinstance(v, list):
        return {k for x in v for k in _all_keys(x)}
    return set()


KEYS = sorted({k for doc in PARSED.values() for k in _all_keys(doc)})
key_names = st.one_of(st.sampled_from(KEYS), TEXT)
numbers = st.one_of(st.sampled_from(NASTY_FLOATS + NASTY_INTS), st.integers(-1000, 1000),
                    st.floats(-1e3, 1e3, allow_nan=False))
#: for a number a user typed: the nasty ones half of the time
bad_numbers = st.one_of(st.sampled_from(NASTY_FLOATS + NASTY_INTS), numbers)
strings = st.one_of(st.sampled_from(NASTY_STRINGS), TEXT)
scalars = st.one_of(numbers, strings, st.booleans())
tables = st.dictionaries(key_names, scalars, max_size=3)
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=3)
                      | st.dictionaries(key_names, inner, max_size=3), max_leaves=6)


# --------------------------------------------------------------------------------------------
# mutations of a parsed example


def paths_of(v: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path below ``v`` (dict keys and list indices)."""
    out = []
    items = v.items() if isinstance(v, dict) else enumerate(v) if isinstance(v, list) else ()
    for k, x in items:
        out.append((*prefix, k))
        out.extend(paths_of(x, (*prefix, k)))
    return out


def get(doc: Any, path: tuple) -> Any:
    for k in path:
        doc = doc[k]
    return doc


def retyped(v: Any) -> Any:
    """The same value as a near-miss type (10 -> 10.0, true -> 1, 2.5 -> "2.5", ...)."""
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, int):
        return float(v)
    if isinstance(v, float):
        return int(v) if math.isfinite(v) else str(v)
    if isinstance(v, str):
        return [v]
    if isinstance(v, list):
        return v[0] if v else {}
    return list(v.values())


#: "number" (a number put in place of a number) three times as often: where most checks are
MUTATIONS = ("drop", "replace", "number", "number", "number", "string", "retype",
             "table for a value", "value for a table", "add")


@st.composite
def mutated(draw, doc: dict) -> tuple[dict, list[str]]:
    """``doc`` with one or two mutations; also returns what was done (for the report)."""
    doc = copy.deepcopy(doc)
    done = []
    for _ in range(draw(st.integers(1, 2))):
        kind = draw(st.sampled_from(MUTATIONS))
        paths = paths_of(doc)
        if kind in ("string", "retype"):  # the values a user types
            paths = [p for p in paths if not isinstance(get(doc, p), dict | list)]
        elif kind == "number":
            paths = [p for p in paths if isinstance(get(doc, p), int | float)
                     and not isinstance(get(doc, p), bool)]
        if kind == "add":
            parents = [()] + [p for p in paths if isinstance(get(doc, p), dict)]
            parent = draw(st.sampled_from(parents))
            key, value = draw(key_names), draw(values)
            get(doc, parent)[key] = value
            done.append(f"add {'.'.join(map(str, (*parent, key)))} = {toml_value(value)}")
            continue
        if kind == "table for a value":
            paths = [p for p in paths if not isinstance(get(doc, p), dict)]
        elif kind == "value for a table":
            paths = [p for p in paths if isinstance(get(doc, p), dict | list)]
        if not paths:
            continue
        path = draw(st.sampled_from(paths))
        parent, key = get(doc, path[:-1]), path[-1]
        name = ".".join(map(str, path))
        if kind == "drop":
            del parent[key]
            done.append(f"drop {name}")
            continue
        new = {"replace": values, "number": bad_numbers, "string": strings, "table for a value":
               tables, "value for a table": scalars}.get(kind)
        parent[key] = retyped(parent[key]) if new is None else draw(new)
        done.append(f"{kind}: {name} = {toml_value(parent[key])}")
    return doc, done


# --------------------------------------------------------------------------------------------
# cases


@dataclass
class Case:
    """One fuzzed input: the config file's bytes, the CONFIG argument, the other arguments."""

    example: str
    content: bytes
    args: list[str]
    config_arg: str | None = None  # None: the written config file
    what: list[str] = field(default_factory=list)
    codes: list[str] = field(default_factory=list)  # "<verb> exit <code>" of each call made

    def __repr__(self) -> str:
        cfg = self.config_arg or f"examples/{self.example}"
        try:
            text = self.content.decode("utf-8")
        except UnicodeDecodeError:
            text = repr(self.content)
        return (f"Case({self.example}: {'; '.join(self.what) or 'unchanged'})\n"
                f"  command line: cosim validate {cfg} {' '.join(map(_quote, self.args))}\n"
                f"  --- config ---\n{text}\n  --------------")


def _quote(a: str) -> str:
    return a if re.fullmatch(r"[\w.,:/=+-]+", a) else repr(a)


@st.composite
def file_contents(draw, name: str) -> tuple[bytes, list[str]]:
    text = EXAMPLES[name]
    kind = draw(st.sampled_from(["doc"] * 8 + ["bytes", "truncated", "insert", "not utf-8"]))
    if kind == "doc":
        doc, done = draw(mutated(PARSED[name]))
        return dumps(doc).encode(), done
    if kind == "bytes":
        b = draw(st.binary(max_size=200))
        return b, [f"random bytes {b!r}"]
    at = draw(st.integers(0, len(text)))
    if kind == "truncated":
        return text[:at].encode(), [f"truncated at {at}"]
    if kind == "insert":
        junk = draw(TEXT)
        return (text[:at] + junk + text[at:]).encode(), [f"inserted {junk!r} at {at}"]
    raw = text.encode()
    return raw[:at] + b"\xff\xfe" + raw[at:], [f"bytes ff fe at {at}"]


def set_items(name: str) -> st.SearchStrategy[str]:
    """``--set`` arguments: known key paths (list items by index) or junk, any value."""
    known = [".".join(map(str, p)) for p in paths_of(PARSED[name])]
    keys = st.one_of(st.sampled_from(known), st.sampled_from(["", "a..b", "x[0]", "events.99",
                                                              "simulation"]), TEXT)
    raw = st.one_of(values.map(toml_value), TEXT,
                    st.sampled_from(["", "nan", "inf", "[1,", "{a=1", '"open', "1e400"]))
    return st.one_of(st.tuples(keys, raw).map(lambda kv: f"{kv[0]}={kv[1]}"), TEXT)


STOP_TIMES = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "0", "-1", "1e400", "abc", "", "1e-9", "0x10",
                     "1_000", "5e-324", "1e308", "-0"]),
    st.floats(-10, 10).map(repr))
FLAGS = st.sampled_from(["--bogus", "-x", "--stop-time", "--set", "--force", "--out", "-q",
                         "--no-plots", "extra.toml", "--", "-"])


@st.composite
def command_lines(draw, name: str) -> list[str]:
    args: list[str] = []
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["set", "set", "stop", "flag"]))
        if kind == "set":
            args += ["--set", draw(set_items(name))]
        elif kind == "stop":
            args += ["--stop-time", draw(STOP_TIMES)]
        else:
            args.append(draw(FLAGS))
    return args


@st.composite
def cases(draw) -> Case:
    name = draw(st.sampled_from(POOL))
    content, what = draw(file_contents(name)) if draw(st.integers(0, 9)) else (
        EXAMPLES[name].encode(), [])
    args = draw(command_lines(name))
    config_arg = draw(st.sampled_from([None] * 27 + [f"{ROOT_TOKEN}/missing.toml",
                                                     f"{ROOT_TOKEN}/examples", ""]))
    return Case(name, content, args, config_arg, what)


# --------------------------------------------------------------------------------------------
# running a case


def snapshot(root: Path, skip: tuple[Path, ...] = ()) -> dict[str, tuple]:
    """Every entry under ``root`` (files with size and mtime), minus the ``skip`` subtrees."""
    out: dict[str, tuple] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        d = Path(dirpath)
        dirnames[:] = [n for n in dirnames if d / n not in skip]
        for n in dirnames:
            out[str((d / n).relative_to(root))] = ("dir",)
        for n in filenames:
            s = (d / n).lstat()
            out[str((d / n).relative_to(root))] = (s.st_size, s.st_mtime_ns)
    return out


def diff(before: dict, after: dict) -> list[str]:
    return sorted({f"+{k}" for k in after.keys() - before.keys()}
                  | {f"-{k}" for k in before.keys() - after.keys()}
                  | {f"~{k}" for k in before.keys() & after.keys() if before[k] != after[k]})


class Workspace:
    """A case's own directory tree: examples copy, working directory, TMPDIR, output."""

    def __init__(self, case: Case):
        self.root = Path(tempfile.mkdtemp(prefix="cosim-fuzz-"))
        self.examples = self.root / "examples"
        shutil.copytree(EXAMPLES_DIR, self.examples)
        self.cwd = self.root / "cwd"
        self.tmp = self.root / "tmp"
        self.out = self.root / "out"
        for d in (self.cwd, self.tmp, self.out):
            d.mkdir()
        self.run_dir = self.out / "run"
        token = str(self.root).encode()
        (self.examples / case.example).write_bytes(case.content.replace(ROOT_TOKEN.encode(),
                                                                        token))
        self.config = (str(self.examples / case.example) if case.config_arg is None
                       else case.config_arg.replace(ROOT_TOKEN, str(self.root)))
        self.args = [a.replace(ROOT_TOKEN, str(self.root)) for a in case.args]

    def snapshots(self) -> tuple[dict, dict]:
        return snapshot(self.root, (self.tmp, self.run_dir)), snapshot(EXAMPLES_DIR)

    def close(self) -> None:
        shutil.rmtree(self.root, ignore_errors=True)


def enter(ws: Workspace) -> None:
    """Working directory, TMPDIR and an address-space ceiling for the case (forked child)."""
    os.chdir(ws.cwd)
    tempfile.tempdir = str(ws.tmp)
    os.environ["TMPDIR"] = str(ws.tmp)  # child processes too (the virtual board's server)
    try:
        import resource

        with open("/proc/self/status") as f:
            size = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize"))
    except (ImportError, OSError, StopIteration):
        return
    # a runaway allocation fails (MemoryError, or the hang guard) instead of the OOM killer
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = size + MEMORY_HEADROOM
    resource.setrlimit(resource.RLIMIT_AS, (limit if hard == resource.RLIM_INFINITY
                                            else min(limit, hard), hard))


def cli(argv: list[str]) -> tuple[int, str]:
    """``cosim.cli.main(argv)`` in this process: exit code and stdout + stderr."""
    from cosim.cli import main

    buf = io.StringIO()
    try:
        with contextlib.redirect_stderr(buf), contextlib.redirect_stdout(buf):
            code = main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return int(code), buf.getvalue()


def subprocess_cli(argv: list[str]) -> tuple[int, str]:
    """``python -m cosim.cli argv`` in a child process (cwd and TMPDIR of the case)."""
    p = subprocess.run([sys.executable, "-m", "cosim.cli", *argv], capture_output=True,
                       errors="replace")
    return p.returncode, p.stdout + p.stderr


def show(argv: list[str]) -> str:
    return "cosim " + " ".join(map(_quote, argv))


def check_call(ws: Workspace, argv: list[str], code: int, output: str, before: tuple,
               call: Callable) -> list[str]:
    """The promises for one call; the broken ones."""
    problems = []
    if code not in (ALLOWED_RUN if argv[0] == "run" else ALLOWED):
        # an internal error: the traceback, for the report
        detail = call([*argv, "--debug"])[1] if code == 1 else ""
        problems.append(f"{show(argv)}: exit {code}\n{output}{detail}")
    elif "Traceback" in output:
        problems.append(f"{show(argv)}: traceback on stderr\n{output}")
    now = ws.snapshots()
    changed = diff(before[0], now[0]) + [f"examples: {d}" for d in diff(before[1], now[1])]
    if changed:
        problems.append(f"{show(argv)}: wrote outside the run directory: {changed[:10]}")
    left = sorted(p.name for p in ws.tmp.iterdir())
    if left:
        problems.append(f"{show(argv)}: left in TMPDIR: {left}")
    return problems


def is_sweep(ws: Workspace) -> bool:
    try:
        doc = tomllib.loads(Path(ws.config).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return "base" in doc and "grid" in doc


def run_calls(ws: Workspace, call: Callable, note: Callable[[dict], None]) -> list[str]:
    """Validate the case; if valid, validate and run it for 0.01 s. The broken promises."""

    def checked(argv: list[str]) -> tuple[int, str, list[str]]:
        note({"call": show(argv)})
        before = ws.snapshots()
        code, output = call(argv)
        note({"code": f"{argv[0]} exit {code}"})
        return code, output, check_call(ws, argv, code, output, before, call)

    code, _, problems = checked(["validate", ws.config, *ws.args])
    if code != 0 or problems or is_sweep(ws):
        return problems  # a sweep file validates, but runs with cosim sweep only
    sets = [x for i, a in enumerate(ws.args[:-1]) if a == "--set"
            for x in ("--set", ws.args[i + 1])]
    vcode, _, found = checked(["validate", ws.config, *sets, "--stop-time", "0.01"])
    problems += found
    rargv = ["run", ws.config, *sets, "--stop-time", "0.01", "--out", str(ws.run_dir),
             "--no-plots", "-q"]
    rcode, output, found = checked(rargv)
    problems += found
    if ws.run_dir.exists() and temporary_files(ws.run_dir):
        problems.append(f"{show(rargv)}: temporary files left: {temporary_files(ws.run_dir)}")
    if rcode == 2 and ws.run_dir.exists():
        problems.append(f"{show(rargv)}: config error after creating the run directory\n"
                        f"{output}")
    if (rcode == 2) != (vcode == 2):
        problems.append(f"{show(rargv)}: exit {rcode}, but validate with the same arguments "
                        f"exit {vcode}\n{output}")
    if rcode == 0 and '"status": "completed"' not in (ws.run_dir / SUMMARY_FILE).read_text():
        problems.append(f"{show(rargv)}: exit 0 without a completed summary")
    return problems


def run_case(case: Case, call: Callable = cli) -> list[str]:
    """The case's calls in a forked copy of this process; the broken promises.

    The fork keeps the calls in-process (no interpreter start-up, compiled code shared) while
    a crash (a signal), a hang or a runaway allocation ends only the copy: the last call
    started is reported with what happened to it.
    """
    ws = Workspace(case)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: run, report on the pipe, leave without any clean-up of pytest
        os.close(r)
        out = os.fdopen(w, "w")
        try:
            enter(ws)
            result = run_calls(ws, call, lambda d: print(json.dumps(d), file=out, flush=True))
        except BaseException:  # noqa: BLE001 - the harness itself failed
            result = [f"test harness error:\n{traceback.format_exc()}"]
        print(json.dumps({"problems": result}), file=out, flush=True)
        out.close()
        os._exit(0)
    os.close(w)
    try:
        return _collect(pid, os.fdopen(r), case)
    finally:
        ws.close()


def _collect(pid: int, pipe, case: Case) -> list[str]:
    """Read the child's reports until it exits, dies, or a call gives no answer in time."""
    last, problems = "(before the first call)", None
    buf = ""
    deadline = time.monotonic() + HANG_S
    while True:
        ready, _, _ = select.select([pipe], [], [], max(0.0, deadline - time.monotonic()))
        if not ready:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return [f"{last}: no answer after {HANG_S} s (stopped)"]
        chunk = pipe.readline()
        if not chunk:
            break
        buf = json.loads(chunk)
        if "call" in buf:
            last, deadline = buf["call"], time.monotonic() + HANG_S
        elif "code" in buf:
            case.codes.append(buf["code"])
        else:
            problems = buf["problems"]
    pipe.close()
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        return [f"{last}: the process died of {signal.Signals(os.WTERMSIG(status)).name}"]
    return problems if problems is not None else [f"{last}: no report from the child"]


def _check(case: Case, call: Callable = cli) -> None:
    problems = run_case(case, call)
    for what in case.codes:  # --hypothesis-show-statistics: how many cases got how far
        event(what)
    assert not problems, "\n\n".join(problems)


# --------------------------------------------------------------------------------------------
# the tests


@pytest.fixture(scope="module")
def warm(turret_fmu2, turret_fmu3, tmp_path_factory):
    """One validate of each simulated example and one short run in this process first: what
    they compile and cache (the plants they probe included) is then shared by every forked
    case (a simulated case takes a tenth of the time)."""
    for name in sorted(PARSED):
        if not name.startswith("bench_"):
            cli(["validate", str(EXAMPLES_DIR / name)])
    example = str(EXAMPLES_DIR / "two_axis_friction.toml")
    assert cli(["validate", example])[0] == 0
    out = tmp_path_factory.mktemp("warm") / "run"
    assert cli(["run", example, "--stop-time", "0.01", "--out", str(out), "-q",
                "--no-plots"])[0] == 0


@settings(settings.get_profile("cosim-ci"))
@given(case=cases())
def test_fuzz_validate_and_run(case, warm):
    _check(case)


@pytest.mark.slow
@settings(settings.get_profile("cosim-slow"))
@given(case=cases())
def test_fuzz_validate_and_run_long(case, warm):
    _check(case)


@settings(settings.get_profile("cosim-subprocess"))
@given(case=cases())
def test_fuzz_in_a_subprocess(case, warm):
    """A few cases in a real process: a crash of the interpreter shows as a negative exit."""
    case.args = [a.replace("\x00", "") for a in case.args]  # argv cannot hold NUL
    if case.config_arg is not None:
        case.config_arg = case.config_arg.replace("\x00", "")
    _check(case, subprocess_cli)


def test_the_writer_reads_back():
    """The test's own TOML writer: every example written and read again is unchanged."""
    for name, doc in PARSED.items():
        assert tomllib.loads(dumps(doc)) == doc, name
    odd = {"a b": [math.inf, -0.0, 5e-324, 10**30], "": {"\x00\"\\\x7f": "\x01\t"}}
    back = tomllib.loads(dumps(odd))
    assert back[""] == odd[""] and back["a b"][1:] == odd["a b"][1:]


def _number_keys() -> list[tuple[str, str, tuple]]:
    """Each numeric key of the examples once (list items and a sweep's variant names as
    ``*``: every variant applies its keys the same way): pattern, example, path.

    A simulated example is preferred to a bench one (a bench call takes about a second).
    """
    keys: dict[str, tuple[str, tuple]] = {}
    for name in sorted(PARSED, key=lambda n: (n.startswith("bench_"), n)):
        for path in paths_of(PARSED[name]):
            v = get(PARSED[name], path)
            if isinstance(v, int | float) and not isinstance(v, bool):
                pattern = ".".join("*" if isinstance(k, int) or (path[0] == "variants" and i == 2)
                                   else k for i, k in enumerate(path))
                keys.setdefault(pattern, (name, path))
    return [(pattern, name, path) for pattern, (name, path) in keys.items()]


#: the numbers a user must get a config error (or a plant error) for, never a crash
NASTY_FOR_EVERY_KEY = [math.nan, math.inf, -1.0, 1e308, 2**40]


@pytest.mark.slow
@pytest.mark.parametrize(("pattern", "example", "path"), _number_keys(),
                         ids=[k[0] for k in _number_keys()])
def test_every_number_key_with_each_nasty_number(pattern, example, path, warm):
    """Exhaustive where the random cases are thin: every numeric key, each nasty number."""
    values = ([math.nan, -1.0, 1e308] if example.startswith("bench_")  # a third of the calls
              else NASTY_FOR_EVERY_KEY)
    problems = []
    for value in values:
        doc = copy.deepcopy(PARSED[example])
        get(doc, path[:-1])[path[-1]] = value
        case = Case(example, dumps(doc).encode(), [], None,
                    [f"{'.'.join(map(str, path))} = {toml_value(value)}"])
        problems += [f"{case.what[0]}: {p}" for p in run_case(case)]
    assert not problems, "\n\n".join(problems)
