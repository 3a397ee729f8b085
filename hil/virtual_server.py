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

ORPHAN_EXIT_S = 2.0
MAX_CATCH_UP = 20


class FmuModel:
    """The plant FMU stepped with FMPy (FMI 2 or 3 co-simulation)."""

    def __init__(self, path: str, parameters: dict, inputs: dict):
        from fmpy import extract, read_model_description

        self.md = md = read_model_description(path)
        self.unzip = extract(path)
        self.vars = {v.name: v for v in md.modelVariables}
        ident = md.coSimulation.modelIdentifier
        if md.fmiVersion.startswith("3"):
            from fmpy.fmi3 import FMU3Slave

            self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=self.unzip, modelIdentifier=ident,
                                 instanceName="virtual_board")
            self.fmu.instantiate()
            self.fmi3 = True
        else:
            from fmpy.fmi2 import FMU2Slave

            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.unzip, modelIdentifier=ident,
                                 instanceName="virtual_board")
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=0.0)
            self.fmi3 = False
        self.fmu.enterInitializationMode()
        for name, value in {**parameters, **inputs}.items():
            self.set(name, value)
        self.fmu.exitInitializationMode()

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference

    def set(self, name: str, value: float) -> None:
        v = self.vars[name]
        if v.type in ("Real", "Float64"):
            if self.fmi3:
                self.fmu.setFloat64([v.valueReference], [float(value)])
            else:
                self.fmu.setReal([v.valueReference], [float(value)])
        elif v.type == "Boolean":
            self.fmu.setBoolean([v.valueReference], [bool(value)])
        elif self.fmi3:
            self.fmu.setInt32([v.valueReference], [int(value)])
        else:
            self.fmu.setInteger([v.valueReference], [int(value)])

    def set_reals(self, vrs, values) -> None:
        if self.fmi3:
            self.fmu.setFloat64(vrs, values)
        else:
            self.fmu.setReal(vrs, values)

    def get_reals(self, vrs) -> list[float]:
        return self.fmu.getFloat64(vrs) if self.fmi3 else self.fmu.getReal(vrs)

    def step(self, t: float, h: float) -> None:
        if self.fmi3:
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        else:
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self) -> None:
        try:
            self.fmu.terminate()
            self.fmu.freeInstance()
        except Exception:  # noqa: BLE001 - best effort at exit
            pass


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
    from multiprocessing import resource_tracker, shared_memory

    events = Events(spec.get("events_file"))
    ai, ao = spec["ai"], spec["ao"]
    lay = layout(len(ai), len(ao))
    shm = shared_memory.SharedMemory(name=spec["shm"])
    try:  # the controller process owns (and unlinks) the block
        resource_tracker.unregister(shm._name, "shared_memory")  # noqa: SLF001
    except Exception:  # noqa: BLE001
        pass
    buf = np.ndarray((lay["size"].stop,), dtype=np.float64, buffer=shm.buf)
    if buf[H_MAGIC] != MAGIC:
        print(json.dumps({"error": "shared memory block has no virtual board header"}),
              flush=True)
        return 2
    try:
        model = FmuModel(spec["fmu"], spec.get("parameters", {}), spec.get("inputs", {}))
    except Exception as exc:  # noqa: BLE001 - reported to the client
        print(json.dumps({"error": f"cannot load the plant FMU: {exc}"}), flush=True)
        return 2

    rate = float(spec["rate_hz"])
    h = 1.0 / rate
    period_ns = int(round(1e9 / rate))
    spin_ns = int(spec.get("spin_us", 100.0) * 1e3)
    rng = np.random.default_rng(spec.get("seed", 0) + 7919)

    ai_vr = [model.vr(s["var"]) for s in ai]
    ao_vr = [model.vr(s["var"]) for s in ao]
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
    torque_vr = [model.vr(n) for n in ("motor_torque_el", "motor_torque_tr") if n in model.vars]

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
                      "fmi_version": model.md.fmiVersion}), flush=True)
    events.log("start", delay_periods=delay, watchdog_periods=wd)

    def torques() -> list[float]:
        return [float(x) for x in model.get_reals(torque_vr)] if torque_vr else []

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
            model.set_reals(ao_vr, list((applied - ao_off) / ao_scale))

            # ---- plant and sensors
            model.step(t, h)
            t = (k + 1) * h
            y = np.array(model.get_reals(ai_vr))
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
            model.set_reals(ao_vr, [0.0] * len(ao_vr))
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
