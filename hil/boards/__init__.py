"""Analog I/O backends: NI-DAQmx, Comedi, LabJack LJM and the virtual board."""
