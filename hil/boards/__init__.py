"""Analog I/O backends: NI-DAQmx, Comedi, LabJack LJM and the virtual board.

:mod:`hil.boards.base` is the interface they implement (with the option reader they share);
each backend is imported by its own factory (:mod:`hil.plant`) only.
"""

__all__: list[str] = []
