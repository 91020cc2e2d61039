"""How often each reported 2-sigma band covers the truth: ``python validation/coverage.py``.

The audit of the reported bands that docs/validation.md describes (its test-suite
paragraph): the 28 runs of seven maneuvers on mu 0.3, 0.5, 0.8 and 1.0 (the truth car of the
accuracy tables, seed 1) and the two reference logs, each quantity with a one-sigma column
against its truth while the car moves (vx >= 3 m/s; the peak friction where it is
identified). Prints, per quantity, the runs whose band covers the truth less than 0.9 of the
time, and the median normalised RMS error (1 for an honest sigma, below 1 for a cautious
one).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from gripwatch.estimation import estimate
from gripwatch.model.params import load_vehicle
from gripwatch.simulation import perturbed_vehicle, simulate
from gripwatch.wheels import WHEEL_NAMES

REFERENCE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "reference-logs"
MANEUVERS = ("ramp-steer", "step-steer", "sine-dwell", "lane-change", "brake", "brake-turn",
             "j-turn")


def _truths(log: pd.DataFrame) -> dict[str, np.ndarray]:
    out = {q: log[f"true_{q}"].to_numpy() for q in ("vx", "vy", "roll", "pitch", "yaw_rate")
           if f"true_{q}" in log}
    for group in ("omega", "radius", "fx", "fy", "fz", "mu"):
        for w in WHEEL_NAMES:
            if f"true_{group}_{w}" in log:
                out[f"{group}_{w}"] = log[f"true_{group}_{w}"].to_numpy()
    out["sideslip"] = np.arctan2(log["true_vy"].to_numpy(), log["true_vx"].to_numpy())
    fz = np.stack([log[f"true_fz_{w}"].to_numpy() for w in WHEEL_NAMES])
    out["ltr"] = (fz[1] + fz[3] - fz[0] - fz[2]) / fz.sum(axis=0)
    return out


def _audit(log: pd.DataFrame, est: pd.DataFrame, case: str) -> list[dict]:
    rows = []
    moving = log["true_vx"].to_numpy() >= 3.0
    for q, truth in _truths(log).items():
        if q not in est or f"{q}_std" not in est:
            continue
        keep = moving.copy()
        if q.startswith("mu_"):
            keep &= est[f"mu_identified_{q[3:]}"].to_numpy().astype(bool)
        err = est[q].to_numpy() - truth
        std = est[f"{q}_std"].to_numpy()
        keep &= np.isfinite(err) & np.isfinite(std) & (std > 0)
        if keep.sum() == 0:
            continue
        z = err[keep] / std[keep]
        rows.append({"case": case, "q": q, "cover": float(np.mean(np.abs(z) <= 2.0)),
                     "nrms": float(np.sqrt(np.mean(z * z)))})
    return rows


def coverage() -> str:
    nominal = load_vehicle()
    truth = perturbed_vehicle(nominal)
    rows: list[dict] = []
    for maneuver in MANEUVERS:
        for mu in (0.3, 0.5, 0.8, 1.0):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                log = simulate(maneuver, mu=mu, vehicle=truth, seed=1)
                est = estimate(log, nominal).frame
            rows += _audit(log, est, f"{maneuver} mu {mu}")
    for name in ("brake-mu0.8", "ramp-steer-mu0.3"):
        folder = REFERENCE / name
        if (folder / "log.csv").is_file():
            log = pd.read_csv(folder / "log.csv")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                est = estimate(log, load_vehicle(folder / "vehicle.toml")).frame
            rows += _audit(log, est, f"reference {name}")
    table = pd.DataFrame(rows)
    lines = ["| quantity | runs | covered < 0.9 of the time | median normalised RMS |",
             "| --- | --- | --- | --- |"]
    for q, group in table.groupby("q", sort=False):
        under = group[group["cover"] < 0.9]
        names = ", ".join(f"{c} ({v:.2f})" for c, v in zip(under["case"], under["cover"],
                                                            strict=True))
        lines.append(f"| {q} | {len(group)} | {len(under)}{': ' + names if names else ''} |"
                     f" {group['nrms'].median():.2f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(coverage())
