"""The virtual board: the plant FMU in a separate process behind simulated converters.

The controller process never calls the plant: it spawns ``python -m hil.virtual_server`` and
talks to it through a shared-memory block (converter codes, sequence counters) plus a pipe for
control messages (enable, set parameter, exit). The server steps the plant FMU in real time at
the board rate and models what sits between a bench computer and a turret (thesis 4.2, 6.1):

- 16-bit ADCs (``adc_bits``) over each input's volt range, with ``adc_noise_lsb`` of converter
  noise, so no live input ever reads the same code for long;
- 12-bit DACs over ±10 V (``dac_bits``; step 20 / 2**12 V, so the largest rounding error is
  ``20 / 2**13 = 0.0025`` V as in thesis 6.1);
- gyro noise of the thesis' bench on the gyro signals: normal with σ 0.14 deg/s, bounded to
  ±0.95 deg/s (6.1);
- a transport delay (``transport_delay_s``, whole periods) between DAC and amplifier;
- an amplifier watchdog: if no new command arrives for ``watchdog_timeout_s`` the amplifier
  is disabled (torque zero) until the controller enables it again at its next activation.

Sensors and amplifier are wired as the channel table says: an input channel with
``signal = "gyro_tr"`` and ``scale = 0.1745`` (rad/s per volt) is a gyro on the FMU output
``gyro_tr`` producing ``(gyro_tr - offset) / scale`` volts; an output channel with
``signal = "u_tr"`` and ``scale = 10`` (volts per unit) drives the FMU input ``u_tr`` with
``(volts - offset) / scale``. ``[hil.virtual.wiring]`` can wire a physical channel to another
FMU variable.
"""

from __future__ import annotations

import json
import math
import os
import select
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from cosim.errors import ConfigError, PlantConfigError, PlantError, PlantFault
from cosim.isolation_transport import SharedBlock
from hil.board_kernels import dequantize_into, quantize_into
from hil.boards.base import Board, BoardOptions, quantize
from hil.config import BenchConfig

__all__ = ["AI_NAMES", "AO_NAMES", "DEFAULT_NOISY", "HEADER", "H_CMD_SEQ", "H_ENABLED", "H_K",
           "H_LAST_CMD_K", "H_MAGIC", "H_OVERRUNS", "H_STATE_SEQ", "H_TIME", "H_TRIPPED", "MAGIC",
           "N_AI", "N_AO", "REAL_TYPES", "VirtualBoard", "layout", "parse_virtual_options",
           "wd_periods"]

N_AI, N_AO = 16, 4
AI_NAMES = tuple(f"ai{i}" for i in range(N_AI))
AO_NAMES = tuple(f"ao{i}" for i in range(N_AO))

# shared-memory header (float64 slots)
H_MAGIC, H_CMD_SEQ, H_STATE_SEQ, H_K, H_TIME, H_TRIPPED, H_ENABLED, H_OVERRUNS, H_LAST_CMD_K = (
    range(9)
)
HEADER = 16
MAGIC = 20260501.0

DEFAULT_NOISY = ("gyro_el", "gyro_tr", "hull_rate_el", "hull_rate_tr")
#: FMU variable types a converter channel can carry (FMI 2.0 / 3.0)
REAL_TYPES = ("Real", "Float64")

_OPTION_KEYS = (
    "fmu", "fmi_version", "parameters", "inputs", "wiring", "transport_delay_s",
    "watchdog_timeout_s", "adc_bits", "dac_bits", "adc_noise_lsb", "gyro_noise_sigma_dps",
    "gyro_noise_max_dps", "noisy_signals", "spin_us", "startup_timeout_s", "sched_fifo_priority",
)


def layout(n_ai: int, n_ao: int) -> dict[str, Any]:
    """Slices of the shared block: commanded DAC codes, and two published frames.

    The server publishes frame ``n`` (ADC codes, applied volts) into slot ``n % 2`` and only
    then sets the counter ``H_STATE_SEQ`` to ``n``: a reader takes the slot of the last
    complete frame and never waits for a writer that the machine stalled mid-write.
    """
    a = HEADER
    frame = n_ai + n_ao
    slots = []
    for i in range(2):
        b = a + n_ao + i * frame
        slots.append({"ai": slice(b, b + n_ai), "applied": slice(b + n_ai, b + frame)})
    return {"ao": slice(a, a + n_ao), "slots": slots, "size": slice(0, a + n_ao + 2 * frame)}


def parse_virtual_options(opts: dict, cfg: BenchConfig) -> dict[str, Any]:
    """Validate ``[hil.virtual]`` (pure: no FMU access)."""
    p = f"{cfg.path}.virtual"
    opt = BoardOptions(opts, _OPTION_KEYS, p)
    period = 1.0 / cfg.rate_hz
    out: dict[str, Any] = {
        "fmu": opt.string("fmu", "builtin"),
        "fmi_version": opt.integer("fmi_version", 2, minimum=2, maximum=3),
        "transport_delay_s": opt.number("transport_delay_s", period, minimum=0.0, maximum=1.0),
        "watchdog_timeout_s": opt.number("watchdog_timeout_s", 0.2, minimum=period,
                                         maximum=60.0),
        "adc_bits": opt.integer("adc_bits", 16, minimum=8, maximum=24),
        "dac_bits": opt.integer("dac_bits", 12, minimum=8, maximum=24),
        "adc_noise_lsb": opt.number("adc_noise_lsb", 0.5, minimum=0.0),
        "gyro_noise_sigma_dps": opt.number("gyro_noise_sigma_dps", 0.14, minimum=0.0),
        "gyro_noise_max_dps": opt.number("gyro_noise_max_dps", 0.95, minimum=0.0),
        "spin_us": opt.number("spin_us", min(100.0, 0.2e6 * period), minimum=0.0,
                              maximum=period * 1e6),
        "startup_timeout_s": opt.number("startup_timeout_s", 120.0, minimum=1.0),
        "sched_fifo_priority": opt.integer("sched_fifo_priority", 0, minimum=0, maximum=99),
    }
    for key in ("parameters", "inputs", "wiring"):
        t = opts.get(key, {})
        if not isinstance(t, dict):
            raise ConfigError(f"{p}.{key}", f"expected a table, got {type(t).__name__}")
        for k, v in t.items():
            if key == "wiring":
                if k not in AI_NAMES + AO_NAMES:
                    raise ConfigError(f"{p}.wiring.{k}", "no such channel on the virtual board; "
                                      f"it has ai0..ai{N_AI - 1}, ao0..ao{N_AO - 1}")
                if not isinstance(v, str):
                    raise ConfigError(f"{p}.wiring.{k}", f"expected an FMU variable, got {v!r}")
            elif isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(f"{p}.{key}.{k}", f"expected a finite number, got {v!r}")
        out[key] = dict(t)
    noisy = opts.get("noisy_signals", list(DEFAULT_NOISY))
    if not isinstance(noisy, list) or not all(isinstance(x, str) for x in noisy):
        raise ConfigError(f"{p}.noisy_signals", f"expected a list of FMU outputs, got {noisy!r}")
    out["noisy_signals"] = list(noisy)
    if out["fmu"] != "builtin" and not Path(out["fmu"]).is_file():
        raise ConfigError(f"{p}.fmu", f"no FMU file {out['fmu']!r}")
    return out


def _fmu_path(opts: dict) -> str:
    if opts["fmu"] != "builtin":
        return str(Path(opts["fmu"]).resolve())
    try:
        from fmu_plants.build import ensure_built
    except ImportError as exc:
        raise PlantError(f"the built-in plant FMU is not available ({exc})") from exc
    return str(ensure_built(opts["fmi_version"]))


class VirtualBoard(Board):
    """Client side of the virtual board (lives in the controller process)."""

    kind = "virtual"

    def __init__(self, cfg: BenchConfig, *, seed: int = 0, out_dir: Path | None = None):
        super().__init__(cfg.device, cfg.backend, path=cfg.path)
        self.cfg = cfg
        self.opts = parse_virtual_options(cfg.backend, cfg)
        self.seed = int(seed)
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.proc: subprocess.Popen | None = None
        self.shm = None
        self.buf: np.ndarray | None = None
        self._lay: dict[str, slice] = {}
        self._ai_lo = self._ai_hi = self._ao_lo = self._ao_hi = np.zeros(0)
        self._fmu_vars: dict[str, dict] = {}
        self._cmd_seq = 0.0
        self.events_file: Path | None = None
        self.server_info: dict = {}

    # ---------------------------------------------------------------- configure
    def _model_variables(self, fmu: str) -> dict[str, dict]:
        from cosim.fmi import FmuArchive, FmuFileError

        try:
            md = FmuArchive.open(fmu).model_description
        except FmuFileError as exc:
            raise ConfigError(f"{self.path}.virtual.fmu", str(exc)) from None
        return {v.name: {"causality": v.causality, "type": v.type, "start": v.start}
                for v in md.modelVariables}

    def configure(self, inputs, outputs, rate_hz, safe_volts) -> None:
        super().configure(inputs, outputs, rate_hz, safe_volts)
        for channels, names in ((self.inputs, AI_NAMES), (self.outputs, AO_NAMES)):
            for ch in channels:
                if ch.physical not in names:
                    raise self.unknown_channel(ch, names)
        fmu = _fmu_path(self.opts)
        self._fmu_vars = variables = self._model_variables(fmu)
        p = f"{self.path}.virtual"
        wiring = self.opts["wiring"]
        by_name = {c.name: c for c in self.cfg.channels}

        def check_var(name: str, want: tuple[str, ...], where: str) -> None:
            v = variables.get(name)
            if v is None or v["causality"] not in want or v["type"] not in REAL_TYPES:
                from cosim.validation import did_you_mean

                cands = [n for n, x in variables.items() if x["causality"] in want
                         and x["type"] in REAL_TYPES]
                hint = did_you_mean(name, cands)
                raise PlantConfigError(
                    where, f"the plant FMU has no Real {'/'.join(want)} {name!r}{hint}"
                )

        ai_spec, ao_spec = [], []  # a sensor reads an FMU output, an amplifier drives an input
        for channels, role, spec in ((self.inputs, "output", ai_spec),
                                     (self.outputs, "input", ao_spec)):
            for ch in channels:
                c = by_name[ch.name]
                var = wiring.get(ch.physical, c.signal)
                check_var(var, (role,), f"{p}.wiring.{ch.physical}" if ch.physical in wiring
                          else f"{c.path}.signal")
                spec.append({"var": var, "scale": c.scale, "offset": c.offset,
                             "lo": c.volt_range[0], "hi": c.volt_range[1]})
                if role == "output":
                    spec[-1]["noisy"] = var in self.opts["noisy_signals"]
        for key in ("parameters", "inputs"):
            for name in self.opts[key]:
                v = variables.get(name)
                want = ("parameter",) if key == "parameters" else ("input",)
                if v is None or v["causality"] not in want:
                    raise PlantConfigError(f"{p}.{key}.{name}",
                                           f"the plant FMU has no {want[0]} {name!r}")
        self._ai_lo, self._ai_hi = (np.array([s[k] for s in ai_spec]) for k in ("lo", "hi"))
        self._ao_lo, self._ao_hi = (np.array([s[k] for s in ao_spec]) for k in ("lo", "hi"))
        self._ai_step = (self._ai_hi - self._ai_lo) / (1 << self.opts["adc_bits"])
        self._ao_nmax = float((1 << self.opts["dac_bits"]) - 1)
        self._ao_inv = (1 << self.opts["dac_bits"]) / (self._ao_hi - self._ao_lo)
        self._ai_codes = np.zeros(len(ai_spec))
        self._ao_codes = np.zeros(len(ao_spec))
        self._start_server(fmu, rate_hz, ai_spec, ao_spec)

    def _start_server(self, fmu, rate_hz, ai_spec, ao_spec) -> None:
        self._lay = lay = layout(len(ai_spec), len(ao_spec))
        self._ai_slots = [(sl["ai"].start, sl["ai"].stop) for sl in lay["slots"]]
        self._ao_slice = (lay["ao"].start, lay["ao"].stop)
        self._n_writes = 0
        self.shm = SharedBlock.create(lay["size"].stop)
        self.buf = self.shm.array
        self.buf[lay["ao"]] = quantize(self.safe_volts, self.opts["dac_bits"], self._ao_lo,
                                       self._ao_hi)
        self.buf[H_MAGIC] = MAGIC
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            self.events_file = self.out_dir / "virtual_board_events.jsonl"
        seed = self._fmu_vars.get("seed", {})  # the FMU's own seed keeps its start value
        spec = {
            "shm": str(self.shm.path),
            "fmu": fmu,
            "fmu_seed": int(float(seed["start"] or 0)) if seed.get("causality") == "parameter"
            else 0,
            "rate_hz": rate_hz,
            "seed": self.seed,
            "ai": ai_spec,
            "ao": ao_spec,
            "safe_volts": [float(v) for v in self.safe_volts],
            "events_file": str(self.events_file) if self.events_file else None,
            **{k: v for k, v in self.opts.items() if k not in ("fmu", "wiring")},
        }
        env = dict(os.environ)
        # the server must find this package even when run from elsewhere
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hil.virtual_server"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=None, env=env, text=True,
            bufsize=1,
        )
        self._send(spec)
        try:
            self._wait_ready(self.opts["startup_timeout_s"])
        except BaseException:
            self.close()
            raise

    def _wait_ready(self, limit: float) -> None:
        """Until the server is ready and has published its first frame of converter codes."""
        deadline = time.monotonic() + limit
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise PlantError(f"virtual board server did not start within {limit:g} s")
            line = None
            if select.select([self.proc.stdout], [], [], min(left, 0.5))[0]:
                line = self.proc.stdout.readline()
                msg = json.loads(line) if line else {}
                if msg.get("error"):
                    raise PlantConfigError(msg.get("path", f"{self.path}.virtual"),
                                           msg["error"])
                if msg.get("ready"):
                    self.server_info = msg
                    self.shm.unlink()  # mapped by the server: nothing to leak from now on
                    break
            if line == "" or self.proc.poll() is not None:
                raise PlantError(f"virtual board server exited during start-up (exit code "
                                 f"{self.proc.wait(timeout=5)})")
        while self.buf[H_STATE_SEQ] < 1:
            if time.monotonic() > deadline or self.proc.poll() is not None:
                raise PlantError("virtual board server published no data")
            time.sleep(0.001)

    def _send(self, msg: dict) -> None:
        if self.proc is None or self.proc.stdin is None or self.proc.stdin.closed:
            return
        try:
            self.proc.stdin.write(json.dumps(msg) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError, ValueError):
            pass

    # ---------------------------------------------------------------- run
    def start(self) -> None:
        self._send({"cmd": "enable"})

    def stop(self) -> None:
        self._send({"cmd": "disable"})

    def read(self, volts: np.ndarray) -> None:
        buf, codes = self.buf, self._ai_codes
        for _ in range(1000):
            n = buf[H_STATE_SEQ]
            a, b = self._ai_slots[int(n) % 2]
            codes[:] = buf[a:b]
            if buf[H_STATE_SEQ] - n < 2:  # the slot was not rewritten meanwhile
                break
        else:
            raise PlantError("virtual board: shared memory never consistent (server racing?)")
        dequantize_into(codes, self._ai_lo, self._ai_step, volts)
        if buf[H_TRIPPED]:
            raise PlantFault(
                f"virtual board: the amplifier watchdog tripped (no command for "
                f"{self.opts['watchdog_timeout_s'] * 1e3:g} ms); torque is zero")

    def write(self, volts: np.ndarray) -> None:
        if self.buf is None:
            return
        quantize_into(volts, self._ao_lo, self._ao_inv, self._ao_nmax, self._ao_codes)
        a, b = self._ao_slice
        self.buf[a:b] = self._ao_codes
        self._cmd_seq += 1.0
        self.buf[H_CMD_SEQ] = self._cmd_seq
        self._n_writes += 1
        if self._n_writes % 64 == 0 and self.proc is not None and self.proc.poll() is not None:
            raise PlantError(f"virtual board server died (exit code {self.proc.returncode})")

    def write_safe(self) -> None:
        try:
            if self.buf is not None and self.outputs:
                self.write(self.safe_volts)
        except PlantError:
            pass

    def applied_volts(self) -> np.ndarray | None:
        if self.buf is None:
            return None
        return self.buf[self._lay["slots"][int(self.buf[H_STATE_SEQ]) % 2]["applied"]].copy()

    def status(self) -> dict:
        b = self.buf
        if b is None:
            return {}
        return {"server_periods": int(b[H_K]), "server_time_s": float(b[H_TIME]),
                "watchdog_tripped": bool(b[H_TRIPPED]), "enabled": bool(b[H_ENABLED]),
                "server_overruns": int(b[H_OVERRUNS])}

    def check_settable(self, name: str) -> str | None:
        v = self._fmu_vars.get(name)
        if v is None:
            from cosim.validation import did_you_mean

            hint = did_you_mean(name, list(self._fmu_vars))
            return f"the virtual board's plant FMU has no variable {name!r}{hint}"
        if v["causality"] != "input":
            return (f"{name!r} is a {v['causality']} of the plant FMU; events on the virtual "
                    f"board can set its inputs only (parameters go in hil.virtual.parameters)")
        return None

    def start_value(self, name: str) -> float | None:
        if name in self.opts["parameters"]:
            return float(self.opts["parameters"][name])
        v = self._fmu_vars.get(name)
        try:
            return float(v["start"]) if v is not None and v["start"] is not None else None
        except (TypeError, ValueError):
            return None

    def set_value(self, name: str, value: float) -> bool:
        v = self._fmu_vars.get(name)
        if v is None or v["causality"] != "input":
            return False
        self._send({"cmd": "set", "name": name, "value": float(value)})
        return True

    def summary(self) -> dict:
        keys = ("transport_delay_s", "watchdog_timeout_s", "adc_bits", "dac_bits",
                "gyro_noise_sigma_dps", "gyro_noise_max_dps")
        return {"virtual_board": {**self.status(), **{k: self.opts[k] for k in keys}}}

    def close(self) -> None:
        proc = self.proc
        if proc is not None:
            if proc.poll() is None:
                self._send({"cmd": "exit"})
            self.proc = None
            try:
                proc.stdin.close()
            except OSError:
                pass
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
            finally:
                proc.stdout.close()
        if self.shm is not None:
            self.buf = None
            self.shm.unlink()
            self.shm.close()
            self.shm = None


def wd_periods(timeout_s: float, rate_hz: float) -> int:
    """Watchdog timeout in server periods."""
    return max(1, int(math.ceil(timeout_s * rate_hz - 1e-9)))
