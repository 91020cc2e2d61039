"""End-to-end accuracy of the EKF alone on simulated logs with model mismatch.

The truth is the project's 14-DOF simulator with a perturbed car (mass +5 %, inertias +10 %)
and its Magic Formula tire; the filter runs with the nominal vehicle file and knows nothing of
that tire. Standard sensor set, per-run sensor offsets and noise from the simulator. Targets
(the project's): vx RMSE <= 0.1 m/s, sideslip <= 0.5 deg, roll and pitch <= 0.3 deg, Fx per
wheel <= 5 % of its static load, Fy per axle <= 5 % of the static axle load.
"""

from __future__ import annotations

import numpy as np
import pytest

from gripwatch.estimation import ekf
from gripwatch.estimation import process_model as pm
from gripwatch.estimation.process_model import S
from gripwatch.model.params import load_vehicle
from gripwatch.wheels import WHEEL_NAMES

simulation = pytest.importorskip("gripwatch.simulation")


def rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


@pytest.mark.parametrize("maneuver", ["lane-change", "brake", "sine-dwell", "ramp-steer"])
def test_standard_set_meets_the_targets_on_a_perturbed_car(maneuver):
    nominal = load_vehicle()
    truth = simulation.perturbed_vehicle(nominal)
    df = simulation.simulate(maneuver, mu=0.6, vehicle=truth, seed=1)
    tuning = ekf.FilterTuning()
    p = pm.pack_params(nominal, tuning)
    z_valid = ekf.sensor_mask("standard", df.columns)
    u_mask = ekf.input_mask("standard", df.columns)
    x0, P0 = ekf.initial_state(df.iloc[0], nominal, tuning, p)
    xs, var, nis, n_used, status = ekf.run_filter(
        x0, P0, df["t"].to_numpy(), ekf.input_vector(df, u_mask), ekf.measurement_vector(df),
        z_valid, p, tuning.q_vector("standard"), tuning.r_vector(), tuning.gate_vector(),
        tuning.var_bounds(), ekf.make_workspace())
    assert np.all(np.isfinite(xs))
    moving = df["true_vx"].to_numpy() > 1.0
    beta = np.arctan2(xs[:, S.VY], xs[:, S.VX])
    true_beta = np.arctan2(df["true_vy"], df["true_vx"]).to_numpy()
    assert rmse(xs[:, S.VX], df["true_vx"]) <= 0.1
    assert np.degrees(rmse(beta[moving], true_beta[moving])) <= 0.5
    assert np.degrees(rmse(xs[:, S.ROLL], df["true_roll"])) <= 0.3
    assert np.degrees(rmse(xs[:, S.PITCH], df["true_pitch"])) <= 0.3
    fz0 = np.array([df[f"true_fz_{w}"].iloc[0] for w in WHEEL_NAMES])
    for i, w in enumerate(WHEEL_NAMES):
        assert rmse(xs[:, S.FX_FL + i], df[f"true_fx_{w}"]) <= 0.05 * fz0[i]
    for first in (0, 2):
        est = xs[:, S.FY_FL + first] + xs[:, S.FY_FL + first + 1]
        true = df[f"true_fy_{WHEEL_NAMES[first]}"] + df[f"true_fy_{WHEEL_NAMES[first + 1]}"]
        assert rmse(est, true) <= 0.05 * (fz0[first] + fz0[first + 1])


def test_roll_follows_the_gyro_not_the_mismatched_roll_model():
    """Ramp steer on mu 0.8 into a long 0.7 g turn: the truth car's 5 % extra mass puts the
    roll model's equilibrium 0.4 deg low; with a roll-rate gyro the roll angle must stay
    with the gyro's integral (q_roll_rate_with_gyro)."""
    from gripwatch.estimation import estimate

    nominal = load_vehicle()
    truth = simulation.perturbed_vehicle(nominal)
    df = simulation.simulate("ramp-steer", mu=0.8, vehicle=truth, seed=1)
    est = estimate(df, nominal).frame
    turn = df["t"].to_numpy() > 5.0
    err = np.degrees(est["roll"].to_numpy() - df["true_roll"].to_numpy())[turn]
    assert np.sqrt(np.mean(err ** 2)) <= 0.3
