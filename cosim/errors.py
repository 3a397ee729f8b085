"""Errors shared by the config, the plants and the master."""

from __future__ import annotations

__all__ = ["CosimError", "ConfigError", "PlantConfigError", "PlantError", "PlantFault"]


class CosimError(Exception):
    """Base of every error the tool reports to the user (no traceback needed)."""

    exit_code = 1


class ConfigError(CosimError):
    """A scenario config is malformed; ``path`` is the dotted key path that is wrong."""

    exit_code = 2

    def __init__(self, path: str, message: str):
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}" if path else message)

    def __reduce__(self):  # picklable: a worker process or a Dask task may raise it
        return type(self), (self.path, self.message)


class PlantConfigError(ConfigError):
    """A mapped signal the plant does not have, or has with the wrong causality or type."""


class PlantError(CosimError):
    """The plant failed while running (FMU status error, board I/O error, non-finite output)."""

    exit_code = 3

    def __init__(self, message: str, time: float | None = None):
        self.time = time
        self.message = message
        super().__init__(message if time is None else f"t = {time:.6g} s: {message}")

    def __reduce__(self):
        return type(self), (self.message, self.time)


class PlantFault(PlantError):
    """A safety function put the plant into its safe state (fault check, watchdog, sanity)."""

    exit_code = 4
