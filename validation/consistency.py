"""Filter consistency on the simulator's logs: NEES and NIS over Monte Carlo runs.

The test suite checks the filter's consistency on data of its own model (``tests/estimation/
test_ekf.py``), where it holds. Here the truth is the simulator's (the truth car of the
accuracy tables: 5 % more mass, 10 % more inertia, a Magic Formula tire the filter does not
know), each run with its own noise seed, stepped through the streaming ``Estimator`` to read
the filter's full covariance. Per group of states the normalised estimation error squared
(NEES) is averaged over the runs at each sample; for a consistent filter that average lies
inside the 95 % chi-square interval of (runs x dof) / runs at 95 % of the samples. The NIS
is that of the sensor rows the filter used, per row.

The lateral forces are compared as axle sums (their split is a model assumption, not an
observation), the wheels' slip and force rates and the biases have no truth to compare with.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import stats

from gripwatch.estimation.estimator import Estimator
from gripwatch.estimation.process_model import N_STATES, S
from gripwatch.model.params import load_vehicle
from gripwatch.simulation import perturbed_vehicle, simulate
from gripwatch.wheels import WHEEL_NAMES

# (label, rows of the state, truth columns); axle sums of the lateral forces are added below
GROUPS = (
    ("vx, vy, yaw rate, roll, pitch", [S.VX, S.VY, S.YAW_RATE, S.ROLL, S.PITCH],
     ["true_vx", "true_vy", "true_yaw_rate", "true_roll", "true_pitch"]),
    ("roll alone", [S.ROLL], ["true_roll"]),
    ("wheel speeds", list(range(S.OMEGA_FL, S.OMEGA_RR + 1)),
     [f"true_omega_{w}" for w in WHEEL_NAMES]),
    ("Fx of each wheel", list(range(S.FX_FL, S.FX_RR + 1)),
     [f"true_fx_{w}" for w in WHEEL_NAMES]),
)


def _axle_sums():
    t = np.zeros((2, N_STATES))
    t[0, [S.FY_FL, S.FY_FR]] = 1.0
    t[1, [S.FY_RL, S.FY_RR]] = 1.0
    return t


def consistency(maneuver: str = "step-steer", mu: float = 1.0, runs: int = 50,
                skip_s: float = 1.0, sensors: str = "standard") -> str:
    """Markdown table of the run-averaged NEES per group and the NIS per sensor row."""
    nominal = load_vehicle()
    truth_car = perturbed_vehicle(nominal)
    axle = _axle_sums()
    names = [g[0] for g in GROUPS] + ["Fy of each axle"]
    dofs = [len(g[1]) for g in GROUPS] + [2]
    nees = {name: [] for name in names}
    nis, n_used = [], []
    for run in range(runs):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            log = simulate(maneuver, mu=mu, vehicle=truth_car, seed=1000 + run)
        est = Estimator(nominal, sensors=sensors, columns=list(log.columns))
        keep = log["t"].to_numpy() >= log["t"].iloc[0] + skip_s
        truths = [log[cols].to_numpy() for _, _, cols in GROUPS]
        fy_axles = np.stack([log["true_fy_fl"] + log["true_fy_fr"],
                             log["true_fy_rl"] + log["true_fy_rr"]], axis=1)
        per_run = {name: [] for name in names}
        run_nis, run_used = [], []
        for k, row in enumerate(log.to_dict("records")):
            out = est.step(row)
            if not keep[k]:
                continue
            x, cov = est.x, est.cov
            for (name, rows, _), truth in zip(GROUPS, truths, strict=True):
                e = truth[k] - x[rows]
                per_run[name].append(e @ np.linalg.solve(cov[np.ix_(rows, rows)], e))
            e = fy_axles[k] - axle @ x
            per_run["Fy of each axle"].append(e @ np.linalg.solve(axle @ cov @ axle.T, e))
            run_nis.append(out["nis"])
            run_used.append(out["n_measurements"])
        for name in names:
            nees[name].append(per_run[name])
        nis.append(run_nis)
        n_used.append(run_used)
    lines = [f"{sensors.capitalize()} sensors, {runs} runs of the {maneuver} on mu {mu:g}"
             f" (noise seeds 1000-{999 + runs}), from {skip_s:g} s:", "",
             "| states | dof | average NEES | 95 % interval of the run average |"
             " samples inside |",
             "| --- | --- | --- | --- | --- |"]
    for name, dof in zip(names, dofs, strict=True):
        avg = np.mean(np.array(nees[name]), axis=0)
        lo, hi = stats.chi2.ppf([0.025, 0.975], runs * dof) / runs
        inside = np.mean((avg > lo) & (avg < hi))
        lines.append(f"| {name} | {dof} | {avg.mean():.2f} | {lo:.2f} - {hi:.2f} |"
                     f" {inside:.2f} |")
    nis_a, used_a = np.array(nis), np.array(n_used)
    rows_k = np.maximum(np.round(used_a.mean(axis=0)), 1.0)  # sensor rows per sample
    avg = nis_a.mean(axis=0)
    lo, hi = stats.chi2.ppf([[0.025], [0.975]], runs * rows_k) / runs
    inside = np.mean((avg > lo) & (avg < hi))
    n_typ = int(np.median(rows_k))
    lo_t, hi_t = stats.chi2.ppf([0.025, 0.975], runs * n_typ) / runs
    lines.append(f"| NIS of the sensor rows used | {n_typ} (typical) | {avg.mean():.2f} |"
                 f" {lo_t:.2f} - {hi_t:.2f} | {inside:.2f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(consistency())
    print()
    print(consistency(sensors="paper"))
