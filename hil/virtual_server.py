"""The virtual board's server process: the plant FMU in real time behind simulated converters.

Started by :class:`hil.boards.virtual.VirtualBoard` as ``python -m hil.virtual_server``; reads
one JSON line (its spec) on stdin, attaches the shared-memory block, loads the FMU and answers
``{"ready": true}`` on stdout. Then, every period on its own absolute-deadline clock:

1. take the latest DAC codes if the command counter moved (else count towards the watchdog);
2. amplifier: disabled (0 V) until enabled, and again when the watchdog trips;
3. transport delay line (whole periods) between DAC and amplifier;
4. FMU ``doStep``; sensors: bounded gyro noise (thesis 6.1), converter noise, ADC codes;
5. publish codes and status into the slot of the frame, then its counter (two slots: a reader
   never waits for a stalled writer).

Control messages on stdin (JSON lines): ``enable``, ``disable``, ``set`` (an FMU input or
parameter), ``exit``. End of stdin means the controller process is gone: the amplifier keeps
what it had until its watchdog zeroes the torque, as a real one would; the server then exits
after ``orphan_exit_s``. Events (enable, disable, watchdog trip, exit with the applied volts
and motor torque) go to a JSON-lines file when the spec names one.
"""

from __future__ import annotations

import gc
import json
import math
import os
import queue
import sys
import threading
import time
from pathlib import Path

import numpy as np

from cosim.isolation_transport import SharedBlock
from hil.boards.base import dequantize, quantize
from hil.boards.virtual import (
    H_CMD_SEQ,
    H_ENABLED,
    H_K,
    H_LAST_CMD_K,
    H_MAGIC,
    H_OVERRUNS,
    H_STATE_SEQ,
    H_TIME,
    H_TRIPPED,
    MAGIC,
    layout,
    wd_periods,
)
from hil.rt import sleep_until_ns

__all__ = ["FmuModel", "main", "serve"]

ORPHAN_EXIT_S = 2.0
MAX_CATCH_UP = 20


class FmuModel:
    """The plant FMU through the FMU layer (:class:`cosim.fmu_plant.FmuPlant`, FMI 2 or 3).

    ``ao_vars`` are the FMU inputs the amplifier drives, ``ai_vars`` the outputs the sensors
    read; ``parameters`` and ``inputs`` (the other FMU inputs) are set before initialization.
    The FMU's own ``seed`` parameter keeps ``fmu_seed`` (its declared start): the board's
    noise has its own generator.
    """

    def __init__(self, path: str, parameters: dict, inputs: dict, ao_vars: list[str],
                 ai_vars: list[str], rate_hz: float, fmu_seed: int = 0):
        from cosim.errors import ConfigError
        from cosim.plant import load_plant

        self.torque_vars = [n for n in ("motor_torque_el", "motor_torque_tr")]
        section = {"fmu": path, "instance_name": "virtual_board",
                   "parameters": {**parameters, **inputs}}
        try:
            self.plant = load_plant("fmu", section, path="hil.virtual", rate_hz=rate_hz,
                                    seed=fmu_seed, out_dir=None)
        except ConfigError as exc:  # one table for the FMU layer: name the one the user wrote
            name = exc.path.removeprefix("hil.virtual.parameters.")
            if name in inputs and name not in parameters:
                raise type(exc)(f"hil.virtual.inputs.{name}", exc.message) from None
            raise
        try:
            have = set(self.plant.output_names)
            self.torque_vars = [n for n in self.torque_vars if n in have]
            self.n_ai = len(ai_vars)
            self.plant.configure(list(ao_vars), list(ai_vars) + self.torque_vars)
            self.u = np.zeros(len(ao_vars))
            self.y = np.zeros(self.n_ai + len(self.torque_vars))
            self.plant.activate(0.0)
            self.plant.read(self.y)
        except BaseException:
            self.plant.close()
            raise
        self.fmi_version = f"{self.plant.fmi_version}.0"

    def set(self, name: str, value: float) -> None:
        """An FMU input or tunable parameter, now (the outputs are read again)."""
        self.plant.set_value(name, value)
        self.plant.read(self.y)

    def step(self, t: float, h: float) -> np.ndarray:
        """Apply :attr:`u`, advance by ``h``; the sensor outputs (a view of :attr:`y`)."""
        self.plant.write(self.u)
        self.plant.advance(t, h)
        self.plant.read(self.y)
        return self.y[:self.n_ai]

    def torques(self) -> list[float]:
        return [float(x) for x in self.y[self.n_ai:]]

    def close(self) -> None:
        self.plant.deactivate()
        self.plant.close()


class Events:
    def __init__(self, path: str | None):
        self.f = open(path, "a", buffering=1) if path else None  # noqa: SIM115

    def log(self, event: str, **data) -> None:
        if self.f is not None:
            self.f.write(json.dumps({"event": event, "wall_time": time.time(), **data}) + "\n")

    def close(self) -> None:
        if self.f is not None:
            self.f.close()


def _stdin_reader(q: queue.SimpleQueue) -> None:
    for line in sys.stdin:
        line = line.strip()
        if line:
            try:
                q.put(json.loads(line))
            except ValueError:
                pass
    q.put({"cmd": "eof"})


def serve(spec: dict) -> int:
    from cosim.errors import ConfigError

    events = Events(spec.get("events_file"))
    ai, ao = spec["ai"], spec["ao"]
    lay = layout(len(ai), len(ao))
    shm = SharedBlock.attach(spec["shm"], lay["size"].stop)  # the client owns and unlinks it
    buf = shm.array
    if buf[H_MAGIC] != MAGIC:
        print(json.dumps({"error": "shared memory block has no virtual board header"}),
              flush=True)
        return 2
    try:
        model = FmuModel(spec["fmu"], spec.get("parameters", {}), spec.get("inputs", {}),
                         [s["var"] for s in ao], [s["var"] for s in ai],
                         float(spec["rate_hz"]), int(spec.get("fmu_seed", 0)))
    except ConfigError as exc:  # reported to the client under its key
        print(json.dumps({"error": f"cannot load the plant FMU: {exc.message}",
                          "path": exc.path}), flush=True)
        return 2
    except Exception as exc:  # noqa: BLE001 - reported to the client
        print(json.dumps({"error": f"cannot load the plant FMU: {exc}"}), flush=True)
        return 2

    rate = float(spec["rate_hz"])
    h = 1.0 / rate
    period_ns = int(round(1e9 / rate))
    spin_ns = int(spec.get("spin_us", 100.0) * 1e3)
    rng = np.random.default_rng(spec.get("seed", 0) + 7919)

    ai_scale = np.array([s["scale"] for s in ai])
    ai_off = np.array([s["offset"] for s in ai])
    ai_lo, ai_hi = np.array([s["lo"] for s in ai]), np.array([s["hi"] for s in ai])
    ao_scale = np.array([s["scale"] for s in ao])
    ao_off = np.array([s["offset"] for s in ao])
    ao_lo, ao_hi = np.array([s["lo"] for s in ao]), np.array([s["hi"] for s in ao])
    zero_volts = ao_off.copy()  # the amplifier input that means zero torque
    noisy = np.array([bool(s["noisy"]) for s in ai])
    adc_bits, dac_bits = int(spec["adc_bits"]), int(spec["dac_bits"])
    adc_lsb = (ai_hi - ai_lo) / (1 << adc_bits)
    adc_noise = float(spec["adc_noise_lsb"]) * adc_lsb
    sigma = math.radians(float(spec["gyro_noise_sigma_dps"]))
    bound = math.radians(float(spec["gyro_noise_max_dps"]))
    safe_volts = np.array(spec["safe_volts"], dtype=float)
    delay = int(round(float(spec["transport_delay_s"]) * rate))
    line = np.tile(safe_volts, (delay + 1, 1))  # ring buffer of DAC volts
    wd = wd_periods(float(spec["watchdog_timeout_s"]), rate)
    torques = model.torques
    u = model.u

    prio = int(spec.get("sched_fifo_priority", 0))
    if prio > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
            events.log("sched_fifo", priority=prio)
        except (OSError, AttributeError) as exc:
            events.log("sched_fifo_not_permitted", priority=prio, error=str(exc))
    gc.collect()
    gc.freeze()
    gc.disable()

    q: queue.SimpleQueue = queue.SimpleQueue()
    threading.Thread(target=_stdin_reader, args=(q,), daemon=True).start()

    enabled = tripped = armed = False
    last_seq = buf[H_CMD_SEQ]
    last_cmd_k = 0
    orphan_at = None
    k = 0
    t = 0.0
    overruns = 0
    applied = safe_volts.copy()
    logged_zero = False
    print(json.dumps({"ready": True, "delay_periods": delay, "watchdog_periods": wd,
                      "fmi_version": model.fmi_version}), flush=True)
    events.log("start", delay_periods=delay, watchdog_periods=wd)

    t0 = time.monotonic_ns()
    code = 0
    try:
        while True:
            # ---- control messages
            while True:
                try:
                    msg = q.get_nowait()
                except queue.Empty:
                    break
                cmd = msg.get("cmd")
                if cmd == "enable":
                    # the watchdog arms with the first command after the enable
                    enabled, tripped, armed = True, False, False
                    events.log("enable", k=k)
                elif cmd == "disable":
                    enabled = False
                    applied = zero_volts
                    events.log("disable", k=k, t=t)
                elif cmd == "set":
                    try:
                        model.set(msg["name"], msg["value"])
                        events.log("set", k=k, t=t, name=msg["name"], value=msg["value"])
                    except Exception as exc:  # noqa: BLE001
                        events.log("set_failed", name=msg.get("name"), error=str(exc))
                elif cmd == "exit":
                    events.log("exit_requested", k=k, t=t)
                    raise SystemExit(0)
                elif cmd == "eof" and orphan_at is None:
                    orphan_at = k
                    events.log("orphaned", k=k, t=t, enabled=enabled)
            if orphan_at is not None and (k - orphan_at) * h >= ORPHAN_EXIT_S:
                raise SystemExit(0)

            # ---- wait for the next period (catch up when late)
            deadline = t0 + (k + 1) * period_ns
            now = time.monotonic_ns()
            if now < deadline:
                if deadline - now > spin_ns:
                    sleep_until_ns(deadline - spin_ns)
                while time.monotonic_ns() < deadline:
                    pass
            elif now - deadline > MAX_CATCH_UP * period_ns:
                skip = (now - deadline) // period_ns
                t0 += skip * period_ns  # give up on real time for these periods
                overruns += 1
            elif now - deadline > period_ns:
                overruns += 1

            # ---- commands and amplifier watchdog
            seq = buf[H_CMD_SEQ]
            if seq != last_seq:
                last_seq = seq
                last_cmd_k = k
                armed = enabled
                dac = dequantize(buf[lay["ao"]], dac_bits, ao_lo, ao_hi)
            else:
                dac = None
            if armed and not tripped and k - last_cmd_k > wd:
                tripped = True
                events.log("watchdog", k=k, t=t, last_command_k=last_cmd_k,
                           periods_without_command=k - last_cmd_k, watchdog_periods=wd,
                           torque_before=torques())
            if dac is not None:
                line[k % (delay + 1)] = dac
            elif k == 0:
                line[0] = safe_volts
            else:  # hold the last DAC value
                line[k % (delay + 1)] = line[(k - 1) % (delay + 1)]
            volts = line[(k - delay) % (delay + 1)] if k >= delay else safe_volts
            if not enabled or tripped:
                applied = zero_volts  # amplifier disabled: no torque
            else:
                applied = volts
            np.subtract(applied, ao_off, out=u)
            u /= ao_scale

            # ---- plant and sensors
            y = model.step(t, h)
            t = (k + 1) * h
            if sigma > 0 and noisy.any():
                n = np.clip(rng.normal(0.0, sigma, y.size), -bound, bound)
                y = np.where(noisy, y + n, y)
            v = (y - ai_off) / ai_scale
            if adc_noise.any():
                v = v + rng.normal(0.0, 1.0, v.size) * adc_noise
            codes = quantize(v, adc_bits, ai_lo, ai_hi)

            # ---- publish (sequence lock)
            slot = lay["slots"][(k + 1) % 2]
            buf[slot["ai"]] = codes
            buf[slot["applied"]] = applied
            buf[H_K] = k + 1
            buf[H_TIME] = t
            buf[H_TRIPPED] = float(tripped)
            buf[H_ENABLED] = float(enabled)
            buf[H_OVERRUNS] = overruns
            buf[H_LAST_CMD_K] = last_cmd_k
            buf[H_STATE_SEQ] = k + 1  # frame k + 1 is complete
            k += 1
            if tripped and not logged_zero:
                logged_zero = True
                events.log("torque_after_watchdog", k=k, t=t, torque=torques(),
                           applied_volts=[float(x) for x in applied])
    except SystemExit as exc:
        code = int(exc.code or 0)
    except Exception as exc:  # noqa: BLE001
        events.log("error", error=repr(exc))
        code = 1
    finally:
        try:
            u[:] = 0.0
            model.step(t, h)
            tq = torques()
        except Exception:  # noqa: BLE001
            tq = []
        if not enabled or tripped:
            applied = zero_volts
        events.log("exit", k=k, t=t, applied_volts=[float(x) for x in zero_volts],
                   last_applied_volts=[float(x) for x in applied], amplifier_enabled=enabled,
                   torque=tq,
                   watchdog_tripped=tripped, overruns=overruns)
        events.close()
        model.close()
        del buf
        shm.close()
    return code


def main() -> int:
    line = sys.stdin.readline()
    if not line:
        return 2
    spec = json.loads(line)
    if spec.get("events_file"):
        Path(spec["events_file"]).parent.mkdir(parents=True, exist_ok=True)
    return serve(spec)


if __name__ == "__main__":
    sys.exit(main())
