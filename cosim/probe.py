"""A plant built and configured in a child process before anything else uses it
(:func:`probe_plant`), so that a binary that crashes on load is a config error naming the FMU,
never a crash of the caller (docs/fmus.md).

A probe that passed is remembered for the process: the same plant settings and unchanged files
(size and modification time) start no second child. A child costs about half a second, and a
sweep validates every point.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence

from cosim.errors import ConfigError, PlantConfigError, PlantError
from cosim.isolation import IsolatedPlant, split_section

__all__ = ["probe_plant"]

#: the keys of the probes that passed in this process
_PROBED_OK: set[str] = set()


def probe_plant(kind: str, section: dict, *, path: str = "plant", rate_hz: float = 1000.0,
                seed: int = 0, inputs: Sequence[str] = (), outputs: Sequence[str] = (),
                key_paths: Mapping[str, str] | None = None,
                timeout_s: float = 60.0) -> ConfigError | None:
    """Build and configure the plant in a child process; the error it gave, or None.

    A binary that crashes on load is a :class:`PlantConfigError` under ``<path>.fmu`` (the
    ``fmu`` kind) naming the signal; config errors come back as the plant raised them.
    """
    _, _, rest = split_section(section, path)
    label, key = ("FMU", f"{path}.fmu") if kind == "fmu" else (None, path)
    seen = _probe_key(kind, section, path, rate_hz, seed, inputs, outputs, key_paths)
    if seen in _PROBED_OK:
        return None
    plant = None
    try:
        plant = IsolatedPlant(kind, rest, path=path, rate_hz=rate_hz, seed=seed,
                              startup_timeout_s=timeout_s, label=label, config_key=key)
        plant.configure(list(inputs), list(outputs), key_paths)
    except ConfigError as exc:
        return exc
    except PlantError as exc:
        return PlantConfigError(key, str(exc))
    finally:
        if plant is not None:
            plant.close()
    _PROBED_OK.add(seen)
    return None


def _probe_key(kind, section, *args) -> str:
    """The probe's identity, with the size and time of every file the section names (a missing
    file fails the probe, so it is never remembered)."""
    files: dict[str, tuple[int, int]] = {}

    def walk(v):
        if isinstance(v, dict | list):
            for x in v.values() if isinstance(v, dict) else v:
                walk(x)
        elif isinstance(v, str) and os.path.isfile(v):
            st = os.stat(v)
            files[v] = (st.st_mtime_ns, st.st_size)

    walk(section)
    return json.dumps([kind, section, files, *args], sort_keys=True, default=repr)
