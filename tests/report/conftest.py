"""A small sensor log with truth and a fake estimate of it (no estimator needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gripwatch.detection.margins import truth_columns
from gripwatch.wheels import WHEEL_NAMES

# the team's shared data beside the repository (as in tests/conftest.py)
BRAKE_LOG = (Path(__file__).resolve().parents[2].parent / "shared" / "data" / "reference-logs"
             / "brake-mu0.8" / "log.csv")


def fake_estimate(log: pd.DataFrame, with_std: bool = True, seed: int = 0) -> pd.DataFrame:
    """The log's truth under estimate-log names, with noise and (optionally) std columns."""
    rng = np.random.default_rng(seed)
    cols = truth_columns(log)
    n = len(cols["t"])
    est = {"t": cols["t"]}
    sigmas = {"vx": 0.05, "vy": 0.05, "roll": 0.002, "pitch": 0.002}
    for w in WHEEL_NAMES:
        sigmas.update({f"omega_{w}": 0.1, f"radius_{w}": 0.001, f"fx_{w}": 80.0,
                       f"fy_{w}": 120.0, f"fz_{w}": 100.0})
    for name, s in sigmas.items():
        est[name] = cols[name] + rng.normal(0.0, s, n)
        if with_std:
            est[f"{name}_std"] = np.full(n, s)
    for w in WHEEL_NAMES:
        est[f"mu_{w}"] = cols[f"mu_{w}"] + 0.02
        if with_std:
            est[f"mu_{w}_std"] = np.full(n, 0.05)
        est[f"mu_used_{w}"] = np.hypot(est[f"fx_{w}"], est[f"fy_{w}"]) / est[f"fz_{w}"]
        est[f"utilization_{w}"] = est[f"mu_used_{w}"] / est[f"mu_{w}"]
    est["sideslip"] = np.arctan2(est["vy"], est["vx"])
    fz = np.stack([est[f"fz_{w}"] for w in WHEEL_NAMES], axis=1)
    est["ltr"] = (fz[:, 1] + fz[:, 3] - fz[:, 0] - fz[:, 2]) / fz.sum(axis=1)
    return pd.DataFrame(est)


@pytest.fixture(scope="session")
def brake_log():
    """Independent reference log (shared/data/reference-logs/README.md): 0.6 g braking."""
    if not BRAKE_LOG.is_file():
        pytest.skip(f"reference log {BRAKE_LOG} not available")
    return pd.read_csv(BRAKE_LOG)


@pytest.fixture(scope="session")
def brake_estimate(brake_log):
    return fake_estimate(brake_log)


@pytest.fixture(scope="session")
def brake_estimate_no_std(brake_log):
    return fake_estimate(brake_log, with_std=False)
