"""Hand-built estimate logs for the detector tests (no estimator needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gripwatch.wheels import WHEEL_NAMES

# the team's shared data beside the repository (as in tests/conftest.py)
REFERENCE_LOGS = str(Path(__file__).resolve().parents[2].parent / "shared" / "data"
                     / "reference-logs")


def make_estimate(t, utilization=None, fz=None, mu=None, mu_std=None, ltr=None, vx=20.0):
    """An estimate-log frame with the given per-wheel signals ((n,) or (n, 4) arrays).

    Forces are made consistent: fx = utilization * mu * fz, fy = 0, so that
    mu_used = |F| / Fz and utilization = mu_used / mu hold exactly.
    """
    t = np.asarray(t, dtype=float)
    n = t.size

    def wheels(x, default):
        if x is None:
            x = default
        x = np.asarray(x, dtype=float)
        if x.ndim == 0:
            x = np.full(n, float(x))
        if x.ndim == 1:
            x = np.repeat(x[:, None], 4, axis=1)
        return x

    util = wheels(utilization, 0.2)
    fzs = wheels(fz, 4000.0)
    mus = wheels(mu, 0.9)
    stds = wheels(mu_std, 0.01)
    cols = {"t": t, "vx": np.full(n, vx), "vy": np.zeros(n)}
    for i, w in enumerate(WHEEL_NAMES):
        cols[f"fx_{w}"] = util[:, i] * mus[:, i] * fzs[:, i]
        cols[f"fy_{w}"] = np.zeros(n)
        cols[f"fz_{w}"] = fzs[:, i]
        cols[f"mu_{w}"] = mus[:, i]
        cols[f"mu_{w}_std"] = stds[:, i]
        cols[f"mu_used_{w}"] = util[:, i] * mus[:, i]
        cols[f"utilization_{w}"] = util[:, i]
    if ltr is None:
        right = fzs[:, 1] + fzs[:, 3]
        left = fzs[:, 0] + fzs[:, 2]
        ltr = (right - left) / (right + left)
    cols["ltr"] = np.broadcast_to(np.asarray(ltr, dtype=float), (n,)).copy()
    return pd.DataFrame(cols)


@pytest.fixture
def estimate_factory():
    return make_estimate


@pytest.fixture(scope="session")
def ramp_steer_log():
    """The independent reference log (shared/data/reference-logs, see its README)."""
    path = Path(REFERENCE_LOGS) / "ramp-steer-mu0.3" / "log.csv"
    if not path.is_file():
        pytest.skip(f"reference log {path} not available")
    return pd.read_csv(path)


@pytest.fixture(scope="session")
def reference_vehicle_path():
    """The reference logs' vehicle file (a BMW 320i mapped from CommonRoad)."""
    path = Path(REFERENCE_LOGS) / "ramp-steer-mu0.3" / "vehicle.toml"
    if not path.is_file():
        pytest.skip(f"reference vehicle file {path} not available")
    return path
