"""Hardware-in-the-loop bench: analog I/O boards, the virtual board, real-time loop, safety.

A board is a plant (:mod:`cosim.plant`): ``cosim run`` drives it like an FMU when the scenario
has a ``[hil]`` table. Modules:

- :mod:`hil.config` validates the ``[hil]`` table (channels, scaling, safety, real time);
- :mod:`hil.plant` holds the entry points (one factory per board), :mod:`hil.board_plant`
  the board plant they build (scaling, safety, pacing, timing), :mod:`hil.board_kernels` its
  compiled per-period numerics;
- :mod:`hil.boards` holds the backends: ``virtual`` (the plant FMU in a server process,
  :mod:`hil.virtual_server`), ``nidaqmx``, ``comedi``, ``labjack``; :mod:`hil.loopback` is a
  software board for tests;
- :mod:`hil.rt` paces the loop (absolute deadlines, sleep-then-spin, SCHED_FIFO, mlockall,
  affinity, gc), :mod:`hil.timing` reports it, :mod:`hil.safety` protects the turret;
- ``python -m hil reset BOARD_ID`` clears a latched fault.

See docs/bench.md.
"""

__all__: list[str] = []
