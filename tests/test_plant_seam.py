"""The plant seam: kinds are found by name through entry points."""

import pytest

from cosim.errors import ConfigError
from cosim.plant import load_plant, plant_kinds


def test_fmu_kind_is_registered():
    assert "fmu" in plant_kinds()


def test_unknown_kind_names_the_key_and_suggests():
    with pytest.raises(ConfigError) as exc:
        load_plant("fmv", {}, path="plant.kind", rate_hz=1000.0, seed=0, out_dir=None)
    assert exc.value.path == "plant.kind"
    assert "did you mean 'fmu'" in str(exc.value)
