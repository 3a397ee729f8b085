"""The ``[hil]`` plant factories: the ``turret_cosim.plants`` entry points of the boards.

``pyproject.toml`` registers ``virtual``, ``nidaqmx``, ``comedi`` and ``labjack`` here; the
scenario's ``hil.board`` picks one. Each validates the whole ``[hil]`` table
(:func:`hil.config.parse_bench_config`) before its backend exists, so a config error never
leaves a board open or an output written, and returns a :class:`hil.board_plant.BoardPlant`.
The vendor backends are imported only by their own factory: a missing vendor library is an
error of that board alone.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from hil.board_plant import BoardPlant
from hil.boards.base import Board
from hil.config import BenchConfig, parse_bench_config

__all__ = ["virtual", "nidaqmx", "comedi", "labjack"]


def _board_plant(kind: str, section: dict, path: str, rate_hz: float, out_dir: Path | None,
                 make_board: Callable[[BenchConfig], Board]) -> BoardPlant:
    cfg = parse_bench_config(section, path=path, rate_hz=rate_hz, board=kind)
    return BoardPlant(cfg, make_board(cfg), out_dir=out_dir)


def _vendor_board(cls: type[Board]) -> Callable[[BenchConfig], Board]:
    return lambda cfg: cls(cfg.device, cfg.backend, path=cfg.path, rate_hz=cfg.rate_hz)


def virtual(section: dict, *, path: str = "hil", rate_hz: float = 1000.0, seed: int = 0,
            out_dir: Path | None = None) -> BoardPlant:
    """Entry point ``virtual``: the plant FMU behind simulated converters in its own process."""
    from hil.boards.virtual import VirtualBoard

    return _board_plant("virtual", section, path, rate_hz, out_dir,
                        lambda cfg: VirtualBoard(cfg, seed=seed, out_dir=out_dir))


def nidaqmx(section: dict, *, path: str = "hil", rate_hz: float = 1000.0, seed: int = 0,
            out_dir: Path | None = None) -> BoardPlant:
    """Entry point ``nidaqmx``: NI-DAQmx, hardware-timed single point."""
    from hil.boards.ni import NidaqmxBoard

    return _board_plant("nidaqmx", section, path, rate_hz, out_dir, _vendor_board(NidaqmxBoard))


def comedi(section: dict, *, path: str = "hil", rate_hz: float = 1000.0, seed: int = 0,
           out_dir: Path | None = None) -> BoardPlant:
    """Entry point ``comedi``: Linux Comedi boards (PC/104 and others)."""
    from hil.boards.comedi import ComediBoard

    return _board_plant("comedi", section, path, rate_hz, out_dir, _vendor_board(ComediBoard))


def labjack(section: dict, *, path: str = "hil", rate_hz: float = 1000.0, seed: int = 0,
            out_dir: Path | None = None) -> BoardPlant:
    """Entry point ``labjack``: LabJack T-series through LJM (command-response)."""
    from hil.boards.labjack import LabJackBoard

    return _board_plant("labjack", section, path, rate_hz, out_dir, _vendor_board(LabJackBoard))
