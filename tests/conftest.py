"""Shared fixtures: the built-in plant FMUs, built once per session (cached across sessions)."""

from __future__ import annotations

from pathlib import Path

import pytest

from fmu_plants.build import ensure_built


@pytest.fixture(scope="session")
def turret_fmu2() -> Path:
    """Path of the TurretPlant FMI 2.0 co-simulation FMU."""
    return ensure_built(2)


@pytest.fixture(scope="session")
def turret_fmu3() -> Path:
    """Path of the TurretPlant FMI 3.0 co-simulation FMU."""
    return ensure_built(3)
