"""turret-cosim: co-simulation master, scenarios, recording, reports and CLI."""

__version__ = "0.1.0"
