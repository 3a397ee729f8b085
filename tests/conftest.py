"""Shared fixtures: the built-in plant FMUs, built once per session (cached across sessions),
and a fault-latch directory of the test session's own."""

from __future__ import annotations

import os
import tempfile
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


@pytest.fixture(autouse=True)
def _own_fault_latches(tmp_path_factory, monkeypatch):
    """Bench fault latches of each test in a directory of its own: a test whose board trips
    (on purpose, or a fuzzed config) latches nothing for the others, nor for the user's
    bench (``hil.safety.state_dir``). Tests that set their own keep it."""
    if "TURRET_COSIM_STATE" not in os.environ:
        monkeypatch.setenv("TURRET_COSIM_STATE", str(tmp_path_factory.mktemp("hil-state")))


@pytest.fixture
def no_leftovers():
    """The test leaves no extracted FMU of this process in the temporary directory (a module
    asks for it in every test with ``pytestmark = pytest.mark.usefixtures("no_leftovers")``)."""
    tmp = Path(tempfile.gettempdir())
    mine = f"cosim-fmu-{os.getpid()}-*"
    before = set(tmp.glob(mine))
    yield
    assert set(tmp.glob(mine)) - before == set()
