"""Systems of FMUs: several FMU instances with connections behind the one plant seam.

:mod:`cosim.system.spec` reads ``[[plant.fmus]]`` / ``[[plant.connections]]`` (or an SSP file,
:mod:`cosim.system.ssp`) into a system description; :mod:`cosim.system.graph` checks the
connections (ends, types, sizes, units) and orders the instances (Gauss-Seidel along the
connections; an algebraic loop is an error naming its cycle); :class:`cosim.system.plant.FmuSystem`
is the plant, stepping its :mod:`cosim.system.instance` s in that order, compiled for
co-simulation systems by :mod:`cosim.system.fastpath`. docs/fmus.md says what is supported.
"""
