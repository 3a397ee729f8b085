"""Hardware-in-the-loop bench: analog I/O boards, the virtual board, real-time loop, safety.

A board is a plant (:mod:`cosim.plant`): ``cosim run`` drives it like an FMU when the scenario
has a ``[hil]`` table. Modules:

- :mod:`hil.config` validates the ``[hil]`` table (channels, scaling, safety, real time);
- :mod:`hil.plant` is the board plant (scaling, safety, pacing, timing) and the entry points;
- :mod:`hil.boards` holds the backends: ``virtual`` (the plant FMU in a server process,
  :mod:`hil.virtual_server`), ``nidaqmx``, ``comedi``, ``labjack``;
- :mod:`hil.rt` paces the loop (absolute deadlines, sleep-then-spin, SCHED_FIFO, mlockall,
  affinity, gc), :mod:`hil.timing` reports it, :mod:`hil.safety` protects the turret;
- ``python -m hil reset BOARD_ID`` clears a latched fault.

See docs/bench.md.
"""
