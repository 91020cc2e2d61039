"""Shared fixtures of the estimation tests (owned by the friction helper)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gripwatch.model.params import load_vehicle

# the team's shared data beside the repository (as in tests/conftest.py)
REFERENCE_LOGS = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "reference-logs"


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle()


@pytest.fixture(scope="session")
def model_params(vehicle):
    from gripwatch.estimation.process_model import pack_params

    return pack_params(vehicle)


@pytest.fixture()
def rng():
    return np.random.default_rng(12345)


def _reference_log(name: str) -> tuple[Path, Path]:
    folder = REFERENCE_LOGS / name
    if not (folder / "log.csv").is_file():
        pytest.skip(f"reference log {name} not available")
    return folder / "log.csv", folder / "vehicle.toml"


@pytest.fixture()
def reference_log():
    """name -> (log.csv, vehicle.toml) of a reference log; skips when it is absent."""
    return _reference_log
