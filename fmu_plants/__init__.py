"""Plant models in C and the build that turns them into FMUs (FMI 2.0 / 3.0 co-simulation).

``fmu_plants.build.ensure_built(fmi_version)`` returns the cached TurretPlant FMU (built on
first use), ``fmu_plants.build.export(out_dir)`` writes both FMI versions, and
``python -m fmu_plants build --out DIR`` does the same from the command line.
"""

__version__ = "0.1.0"
