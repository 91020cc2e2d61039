"""EKF kernels: agreement with numpy and with the linear Kalman filter, a car at rest, an hour
without excitation, NEES/NIS consistency on the filter's own model, gating, dropouts."""

from __future__ import annotations

import types
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from gripwatch.estimation import ekf
from gripwatch.estimation import process_model as pm
from gripwatch.estimation.process_model import N_INPUTS, N_MEAS, N_STATES, P, S, U, Z
from gripwatch.model.params import load_vehicle

# the team's shared data beside the repository (as in tests/conftest.py)
REFERENCE_LOGS = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "reference-logs"
SENSOR_COLUMNS = ["speed", "yaw_rate", "ax", "ay", "omega_fl", "omega_fr", "omega_rl",
                  "omega_rr", "roll_rate", "pitch_rate"]
SENSOR_SIGMA = np.array([0.05, 0.005, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.005, 0.005])


@pytest.fixture(scope="module")
def veh():
    return load_vehicle()


@pytest.fixture(scope="module")
def tuning():
    return ekf.FilterTuning()


@pytest.fixture(scope="module")
def params(veh, tuning):
    return pm.pack_params(veh, tuning)


def driving_state(p, speed=20.0):
    x = np.zeros(N_STATES)
    x[S.VX] = speed
    rad = p[P.UNLOADED_RADIUS] - p[P.FZ0_FL:P.FZ0_FL + 4] / p[P.TIRE_STIFFNESS]
    x[S.RADIUS_FL:S.RADIUS_RR + 1] = rad
    x[S.OMEGA_FL:S.OMEGA_RR + 1] = speed / rad
    return x


def wide_bounds():
    return np.vstack([np.full(N_STATES, 1e-30), np.full(N_STATES, 1e30)])


@pytest.mark.parametrize("wheel_speeds", ["measured", "rolling pseudo-measurement"])
def test_numba_and_numpy_versions_agree(params, tuning, wheel_speeds):
    rng = np.random.default_rng(3)
    x = driving_state(params)
    x[S.VY] = 0.3
    x[S.YAW_RATE] = 0.2
    x[S.FY_FL:S.FY_RR + 1] = [2000.0, 1500.0, 1800.0, 1300.0]
    x[S.FX_FL:S.FX_RR + 1] = [-500.0, -500.0, 300.0, 300.0]
    a = rng.normal(size=(N_STATES, 2 * N_STATES))
    corr = a @ a.T
    d0 = np.sqrt(np.diag(tuning.p0_matrix()) / np.diag(corr))
    P0 = corr * np.outer(d0, d0)  # a full, well-conditioned positive definite start
    u = np.zeros(N_INPUTS)
    u[U.STEER] = 0.05
    u[U.DRIVE_TORQUE_RL:U.DRIVE_TORQUE_RR + 1] = 150.0
    u[U.BRAKE_TORQUE_FL] = 80.0
    q = tuning.q_vector("standard")
    vb = tuning.var_bounds()
    r = tuning.r_vector()
    gate = tuning.gate_vector()
    z_valid = np.ones(N_MEAS, dtype=bool)
    if wheel_speeds != "measured":
        z_valid[Z.OMEGA_FL:Z.OMEGA_RR + 1] = False
    z = pm.measurement_function(x, u, params)
    z[:10] += rng.normal(0.0, 1.0, 10) * SENSOR_SIGMA
    ws = ekf.make_workspace()
    status = np.zeros(N_MEAS, dtype=np.int64)
    x1, P1 = x.copy(), P0.copy()
    x2, P2 = x.copy(), P0.copy()
    for step in range(3):
        ekf.predict(x1, P1, u, params, q, 0.01, vb, ws)
        nis1, n1 = ekf.update(x1, P1, z, z_valid, u, params, r, gate, vb, ws, status)
        x2, P2 = ekf.predict_numpy(x2, P2, u, params, q, 0.01, vb)
        x2, P2, nis2, n2, status2 = ekf.update_numpy(x2, P2, z, z_valid, u, params, r, gate, vb,
                                                     step=step)
        np.testing.assert_array_equal(status, status2)
        if wheel_speeds != "measured":  # the wheel-speed rows ran, as pseudo-measurements
            assert (status[Z.OMEGA_FL:Z.OMEGA_RR + 1] != ekf.STATUS_SKIPPED).all()
        assert n1 == n2
        assert nis1 == pytest.approx(nis2, rel=1e-9)
    # Same within 1e-9 relative to each entry's own scale (rounding differs: sparse vs dense).
    scale_x = np.abs(x2) + np.sqrt(np.diag(P2))
    assert np.max(np.abs(x1 - x2) / scale_x) < 1e-9
    d = np.sqrt(np.outer(np.diag(P2), np.diag(P2)))
    assert np.max(np.abs(P1 - P2) / d) < 1e-9


def test_numpy_version_runs_without_numba():
    pure = ekf._pure_python(pm.measurement_row)
    assert isinstance(pure, types.FunctionType)
    assert all(not hasattr(v, "py_func") for v in pure.__globals__.values()
               if callable(v) and getattr(v, "__module__", "") == pm.__name__)


def test_jacobian_pattern_covers_every_nonzero(params):
    ws = ekf.make_workspace()
    iwork = ws[2]
    mask = np.eye(N_STATES, dtype=bool)  # the diagonal is always used
    for i in range(N_STATES):
        mask[i, iwork[ekf._I_COL + iwork[i]:ekf._I_COL + iwork[i + 1]]] = True
    rng = np.random.default_rng(5)
    for _ in range(10):
        x = driving_state(params) + rng.normal(0.0, 1.0, N_STATES)
        u = rng.normal(0.0, 100.0, N_INPUTS)
        a = pm.jacobian(x, u, params)
        assert not np.any((a != 0.0) & ~mask)


def test_ekf_equals_linear_kalman_filter_in_the_linear_limit(veh, tuning):
    """About a standstill with small deviations the model is linear (the bilinear terms are of
    second order); the EKF's sparse F P F' and sequential Joseph updates then give the dense
    textbook Kalman filter x = x + K (z - H x), P = (I - K H) P with the batch gain."""
    veh = veh.replace(tire={"effective_rolling_radius": veh.tire.unloaded_radius})
    p = pm.pack_params(veh, tuning)
    eps = 1e-5
    x_bar = np.zeros(N_STATES)
    x_bar[S.RADIUS_FL:S.RADIUS_RR + 1] = p[P.EFFECTIVE_RADIUS]
    x_bar[S.CORNERING_STIFFNESS] = p[P.C_ALPHA]  # its equilibrium (the generic value)
    u = np.zeros(N_INPUTS)
    a = pm.jacobian(x_bar, u, p)
    rows = [Z.YAW_RATE, Z.AX, Z.AY, Z.OMEGA_FL, Z.OMEGA_FR, Z.OMEGA_RL, Z.OMEGA_RR,
            Z.ROLL_RATE, Z.PITCH_RATE]
    h = pm.measurement_jacobian(x_bar, u, p)[rows]
    z_valid = np.zeros(N_MEAS, dtype=bool)
    z_valid[rows] = True
    scale = np.sqrt(np.diag(tuning.p0_matrix()))
    P0 = np.diag((eps * scale) ** 2)
    q = eps**2 * tuning.q_vector("standard")
    r_diag = eps**2 * tuning.r_vector()
    gate = np.zeros(N_MEAS)
    vb = wide_bounds()
    dt = 0.01
    rng = np.random.default_rng(7)
    x_true = x_bar + eps * scale * rng.normal(size=N_STATES)
    x_ekf = x_bar.copy()
    P_ekf = P0.copy()
    x_kf = np.zeros(N_STATES)  # deviation from x_bar
    P_kf = P0.copy()
    fm = np.eye(N_STATES) + a * dt
    ws = ekf.make_workspace()
    status = np.zeros(N_MEAS, dtype=np.int64)
    for _ in range(60):
        x_true = x_true + pm.f(x_true, u, p) * dt
        z = np.zeros(N_MEAS)
        z[rows] = h @ (x_true - x_bar) + np.sqrt(r_diag[rows]) * rng.normal(size=len(rows))
        ekf.predict(x_ekf, P_ekf, u, p, q, dt, vb, ws)
        ekf.update(x_ekf, P_ekf, z, z_valid, u, p, r_diag, gate, vb, ws, status)
        x_kf = fm @ x_kf
        P_kf = fm @ P_kf @ fm.T + np.diag(q * dt)
        s_mat = h @ P_kf @ h.T + np.diag(r_diag[rows])
        k_mat = P_kf @ h.T @ np.linalg.inv(s_mat)
        x_kf = x_kf + k_mat @ (z[rows] - h @ x_kf)
        P_kf = (np.eye(N_STATES) - k_mat @ h) @ P_kf
    dev = (x_ekf - x_bar) / (eps * scale)
    # They differ only by the model's second-order terms: O(eps) relative.
    np.testing.assert_allclose(dev, x_kf / (eps * scale), atol=1e-3)
    d = np.outer(eps * scale, eps * scale)
    np.testing.assert_allclose(P_ekf / d, P_kf / d, atol=10 * eps)


def simulate_sensor_log(p, x0, u_seq, dt, rng, noise=True):
    """Measurements of a known trajectory of the filter's model (deterministic truth)."""
    n_t = u_seq.shape[0]
    xs = np.empty((n_t, N_STATES))
    zs = np.zeros((n_t, N_MEAS))
    x = x0.copy()
    for k in range(n_t):
        if k > 0:
            x = x + pm.f(x, u_seq[k - 1], p) * dt
        xs[k] = x
        zs[k] = pm.measurement_function(x, u_seq[k], p)
        if noise:
            zs[k, :10] += SENSOR_SIGMA * rng.normal(size=10)
        zs[k, 10:] = 0.0
    return xs, zs


def test_mirror_copies_the_upper_triangle_to_the_lower():
    """ekf._mirror_upper works by 4 x 4 blocks: every lower entry from its upper twin, the
    upper triangle and the diagonal untouched."""
    rng = np.random.default_rng(7)
    a = rng.normal(size=(N_STATES, N_STATES))
    m = a.copy()
    ekf._mirror_upper(m)
    upper = np.triu_indices(N_STATES)
    np.testing.assert_array_equal(m[upper], a[upper])
    np.testing.assert_array_equal(m, m.T)


def test_a_state_pseudo_measurement_is_the_kalman_update():
    """ekf.state_update (the standstill's zero yaw rate and v_y) against the textbook form
    x + P e (z - x_j) / (P_jj + r), P - P e e' P / (P_jj + r), on a random covariance."""
    rng = np.random.default_rng(4)
    a = rng.normal(size=(N_STATES, N_STATES))
    cov = a @ a.T / N_STATES + 0.1 * np.eye(N_STATES)
    x = rng.normal(size=N_STATES)
    j, z, r = S.YAW_RATE, 0.0, 1e-3
    s = cov[j, j] + r
    x_ref = x + cov[:, j] * (z - x[j]) / s
    cov_ref = cov - np.outer(cov[:, j], cov[:, j]) / s
    bounds = np.stack([np.full(N_STATES, 1e-12), np.full(N_STATES, 1e6)])
    x1, cov1 = x.copy(), cov.copy()
    ekf.state_update(x1, cov1, j, z, r, bounds, ekf.make_workspace())
    np.testing.assert_allclose(x1, x_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cov1, cov_ref, rtol=1e-10, atol=1e-12)
    assert np.array_equal(cov1, cov1.T)
    assert np.linalg.eigvalsh(cov1).min() > 0


def test_static_car_stays_static(params, tuning):
    x_true = np.zeros(N_STATES)
    x_true[S.RADIUS_FL:S.RADIUS_RR + 1] = (params[P.UNLOADED_RADIUS]
                                           - params[P.FZ0_FL:P.FZ0_FL + 4]
                                           / params[P.TIRE_STIFFNESS])
    n_t = 1000
    u_seq = np.zeros((n_t, N_INPUTS))
    rng = np.random.default_rng(11)
    _, zs = simulate_sensor_log(params, x_true, u_seq, 0.01, rng)
    t = np.arange(n_t) * 0.01
    z_valid = ekf.sensor_mask("standard", SENSOR_COLUMNS)
    x0, P0 = ekf.initial_state({"speed": 0.0}, None, tuning, params)
    xs, var, nis, n_used, status = ekf.run_filter(
        x0, P0, t, u_seq, zs, z_valid, params, tuning.q_vector("standard"),
        tuning.r_vector(), tuning.gate_vector(), tuning.var_bounds(), ekf.make_workspace())
    tail = xs[500:]
    assert np.abs(tail[:, S.VX]).max() < 0.05
    assert np.abs(tail[:, S.VY]).max() < 0.05
    # the roll angle follows the integrated roll-rate gyro (its noise: a slow random walk),
    # held by the roll model only loosely (q_roll_rate_with_gyro): within 0.1 deg
    assert np.abs(tail[:, S.ROLL]).max() < 2e-3
    assert np.abs(tail[:, S.PITCH]).max() < 1e-3
    fz0 = params[P.FZ0_FL]
    # Zero horizontal forces within the noise the wheel-speed sensors leave (5 % of the
    # static load is the accuracy target; the RMS is far below).
    for first in (S.FX_FL, S.FY_FL):
        forces = tail[:, first:first + 4]
        assert np.abs(forces).max() < 0.05 * fz0
        assert np.sqrt(np.mean(forces**2)) < 0.01 * fz0
    fz = np.zeros(4)
    pm.normal_force_model(xs[-1], params, fz)
    np.testing.assert_allclose(fz, params[P.FZ0_FL:P.FZ0_FL + 4], rtol=0.02)


@pytest.mark.parametrize("sensors", ["standard", "paper"])
def test_covariance_bounded_symmetric_pd_over_an_hour(params, tuning, sensors):
    """Straight running at constant speed for one hour at 100 Hz: nothing excites the forces'
    split, yet every variance settles below its ceiling (bounded by the model, not the clamp)
    and P stays symmetric positive definite."""
    n_t = 360_000
    dt = 0.01
    x_true = driving_state(params)
    rng = np.random.default_rng(13)
    z_one = pm.measurement_function(x_true, np.zeros(N_INPUTS), params)
    zs = np.tile(z_one, (n_t, 1))
    zs[:, :10] += SENSOR_SIGMA * rng.normal(size=(n_t, 10))
    zs[:, 10:] = 0.0
    u_seq = np.zeros((n_t, N_INPUTS))
    t = np.arange(n_t) * dt
    z_valid = ekf.sensor_mask(sensors, SENSOR_COLUMNS)
    x0, P0 = ekf.initial_state({"speed": 20.0}, None, tuning, params)
    ws = ekf.make_workspace()
    xs, var, nis, n_used, status = ekf.run_filter(
        x0, P0, t, u_seq, zs, z_valid, params, tuning.q_vector(sensors), tuning.r_vector(),
        tuning.gate_vector(), tuning.var_bounds(), ws)
    ceiling = tuning.var_bounds()[1]
    assert np.all(np.isfinite(var))
    assert np.all(var[-1] < 0.25 * ceiling)
    # Variances are not growing: the last ten minutes' largest value is no larger than the
    # largest of ten minutes in the middle of the hour (a random walk would grow as sqrt(t)).
    assert np.all(var[-60_000:].max(axis=0) <= 1.2 * var[150_000:210_000].max(axis=0) + 1e-15)
    # Rebuild the final P by filtering the last sample again and check PD and symmetry.
    x, P = xs[-1].copy(), np.diag(var[-1])
    assert np.all(np.abs(xs[-1, S.VX] - 20.0) < 0.05)
    st = np.zeros(N_MEAS, dtype=np.int64)
    x, P = x0.copy(), P0.copy()
    for k in range(3000):  # 30 s of the same input, keeping the full matrix this time
        ekf.predict(x, P, u_seq[k], params, tuning.q_vector(sensors), dt,
                    tuning.var_bounds(), ws)
        ekf.update(x, P, zs[k], z_valid, u_seq[k], params, tuning.r_vector(),
                   tuning.gate_vector(), tuning.var_bounds(), ws, st)
    np.testing.assert_array_equal(P, P.T)
    d = np.sqrt(np.diag(P))
    assert np.linalg.eigvalsh(P / np.outer(d, d)).min() > 0.0


def test_nees_and_nis_consistent_on_own_model(params, tuning):
    """50 Monte Carlo runs of a gentle slalom generated by the filter's own process model with
    its own process and measurement noise: average NEES and NIS inside the 95 % chi-square
    bounds (this checks the filter's algebra, not the model)."""
    runs = 50
    n_t = 200
    dt = 0.01
    rng = np.random.default_rng(17)
    q = tuning.q_vector("standard")
    r_diag = tuning.r_vector()
    z_valid = ekf.sensor_mask("standard", SENSOR_COLUMNS)
    z_valid[Z.FY_PRIOR_FL:] = False  # the truth has no tire prior
    rows = np.flatnonzero(z_valid)
    gate = np.zeros(N_MEAS)
    vb = wide_bounds()
    t = np.arange(n_t) * dt
    u_seq = np.zeros((n_t, N_INPUTS))
    u_seq[:, U.STEER] = 0.04 * np.sin(2 * np.pi * 0.5 * t)
    u_seq[:, U.DRIVE_TORQUE_RL:U.DRIVE_TORQUE_RR + 1] = 100.0
    x_hat0 = driving_state(params)
    P0 = tuning.p0_matrix()
    L0 = np.sqrt(np.diag(P0))
    nees = np.zeros((runs, n_t))
    nis = np.zeros((runs, n_t))
    for run in range(runs):
        x = x_hat0 + L0 * rng.normal(size=N_STATES)
        xs = np.empty((n_t, N_STATES))
        zs = np.zeros((n_t, N_MEAS))
        for k in range(n_t):
            if k > 0:
                x = (x + pm.f(x, u_seq[k - 1], params) * dt
                     + np.sqrt(q * dt) * rng.normal(size=N_STATES))
            xs[k] = x
            zs[k] = pm.measurement_function(x, u_seq[k], params)
            zs[k, rows] += np.sqrt(r_diag[rows]) * rng.normal(size=len(rows))
        xf, Pf = x_hat0.copy(), P0.copy()
        ws = ekf.make_workspace()
        st = np.zeros(N_MEAS, dtype=np.int64)
        for k in range(n_t):
            if k > 0:
                ekf.predict(xf, Pf, u_seq[k - 1], params, q, dt, vb, ws)
            nis[run, k], _ = ekf.update(xf, Pf, zs[k], z_valid, u_seq[k], params, r_diag,
                                         gate, vb, ws, st)
            e = xs[k] - xf
            d = np.sqrt(np.diag(Pf))
            nees[run, k] = (e / d) @ np.linalg.solve(Pf / np.outer(d, d), e / d)
    m = len(rows)
    lo_x, hi_x = stats.chi2.ppf([0.025, 0.975], runs * N_STATES) / runs
    lo_z, hi_z = stats.chi2.ppf([0.025, 0.975], runs * m) / runs
    avg_nees = nees.mean(axis=0)
    avg_nis = nis.mean(axis=0)
    assert lo_x < avg_nees.mean() < hi_x
    assert lo_z < avg_nis.mean() < hi_z
    assert np.mean((avg_nees > lo_x) & (avg_nees < hi_x)) > 0.85
    assert np.mean((avg_nis > lo_z) & (avg_nis < hi_z)) > 0.85


def load_reference(name):
    folder = REFERENCE_LOGS / name
    if not (folder / "log.csv").is_file():
        pytest.skip(f"reference log {name} not available")
    return pd.read_csv(folder / "log.csv"), load_vehicle(folder / "vehicle.toml")


def run_on_frame(df, vehicle, sensors="standard", tuning=None):
    tuning = tuning or ekf.FilterTuning()
    p = pm.pack_params(vehicle, tuning)
    z_valid = ekf.sensor_mask(sensors, df.columns)
    u_mask = ekf.input_mask(sensors, df.columns)
    zs = ekf.measurement_vector(df)
    us = ekf.input_vector(df, u_mask)
    x0, P0 = ekf.initial_state(df.iloc[0], vehicle, tuning, p)
    return ekf.run_filter(x0, P0, df["t"].to_numpy(), us, zs, z_valid, p,
                          tuning.q_vector(sensors), tuning.r_vector(), tuning.gate_vector(),
                          tuning.var_bounds(), ekf.make_workspace())


@pytest.mark.parametrize("name", ["brake-mu0.8", "ramp-steer-mu0.3"])
@pytest.mark.parametrize("sensors", ["standard", "paper"])
def test_reference_logs_nis_finite_and_outlier_gated(name, sensors):
    df, vehicle = load_reference(name)
    df = df.iloc[:1500].copy()
    k_out = 300
    df.loc[k_out, "yaw_rate"] += 0.5  # a 100-sigma spike
    df.loc[k_out + 5, "speed"] = np.nan  # a dropout
    df.loc[k_out + 10, "omega_fl"] += 30.0  # a wheel speed's one-sample spike
    xs, var, nis, n_used, status = run_on_frame(df, vehicle, sensors)
    assert np.all(np.isfinite(nis)) and np.all(np.isfinite(xs))
    assert status[k_out, Z.YAW_RATE] == ekf.STATUS_REJECTED
    assert status[k_out + 5, Z.SPEED] == ekf.STATUS_SKIPPED
    if sensors == "standard":  # rejected, not taken as a jump of the tire's force
        assert status[k_out + 10, Z.OMEGA_FL] == ekf.STATUS_REJECTED
        assert abs(xs[k_out + 10, S.FX_FL] - xs[k_out + 9, S.FX_FL]) < 200.0
    assert (status[:, :10] == ekf.STATUS_REJECTED).sum() <= 3
    # The NIS per measurement stays of order one (no divergence) on a car the filter was
    # not built around.
    assert np.median(nis / np.maximum(n_used, 1)) < 3.0
    # The spike did not move the yaw-rate estimate.
    assert abs(xs[k_out, S.YAW_RATE] - xs[k_out - 1, S.YAW_RATE]) < 0.02


def test_sensor_mask_and_inputs():
    paper = ekf.sensor_mask("paper", SENSOR_COLUMNS)
    assert paper[[Z.SPEED, Z.YAW_RATE, Z.AX, Z.AY]].all()
    assert not paper[Z.OMEGA_FL:Z.PITCH_RATE + 1].any()
    std = ekf.sensor_mask("standard", SENSOR_COLUMNS[:8])
    assert std[Z.OMEGA_FL:Z.OMEGA_RR + 1].all() and not std[Z.ROLL_RATE]
    assert not ekf.input_mask("paper", ["steer", "drive_torque_fl"])[U.DRIVE_TORQUE_FL]
    assert ekf.input_mask("standard", ["steer", "drive_torque_fl"])[U.DRIVE_TORQUE_FL]
    with pytest.raises(ValueError):
        ekf.sensor_mask("lidar", [])


def test_longitudinal_prior_only_where_the_wheel_speed_leaves_the_force_open(params, tuning):
    """With its speed measured a rolling wheel's Fx follows from eq. (7): no Fx prior; a
    wheel near lock (R omega < vx / 2) gets it, and so does one whose speed is missing."""
    z_valid = np.ones(N_MEAS, dtype=bool)
    u = np.zeros(N_INPUTS)

    def statuses(omega_fl, z_omega_fl):
        x = driving_state(params)
        x[S.OMEGA_FL] = omega_fl
        z = pm.measurement_function(x, u, params)
        z[Z.OMEGA_FL] = z_omega_fl
        status = np.zeros(N_MEAS, dtype=np.int64)
        P0 = tuning.p0_matrix()
        ekf.update(x, P0, z, z_valid, u, params, tuning.r_vector(), tuning.gate_vector(),
                   tuning.var_bounds(), ekf.make_workspace(), status)  # update 0: front axle
        return status

    rolling = driving_state(params)[S.OMEGA_FL]
    s = statuses(rolling, rolling)
    assert s[Z.FX_PRIOR_FL] == ekf.STATUS_SKIPPED and s[Z.FX_PRIOR_FR] == ekf.STATUS_SKIPPED
    assert s[Z.FY_PRIOR_FL] != ekf.STATUS_SKIPPED  # the lateral prior stays
    s = statuses(0.0, 0.0)  # locked
    assert s[Z.FX_PRIOR_FL] != ekf.STATUS_SKIPPED and s[Z.FX_PRIOR_FR] == ekf.STATUS_SKIPPED
    s = statuses(rolling, np.nan)  # dropout
    assert s[Z.FX_PRIOR_FL] != ekf.STATUS_SKIPPED


@pytest.mark.parametrize("interval", [0.005, 0.02])
def test_a_priors_information_per_second_does_not_depend_on_the_log_rate(params, tuning,
                                                                          interval):
    """The tire priors stand for a slow model error: n updates at 0.01 / n s give the
    covariance of one at 0.01 s (at any rate, the same information per second). Straight
    ahead the priors' innovations are 0, so the state, and their linearisation, stay put."""
    x0 = driving_state(params)
    x0[S.CORNERING_STIFFNESS] = params[P.C_ALPHA]
    z = np.zeros(N_MEAS)
    only_priors = np.zeros(N_MEAS, dtype=bool)
    only_priors[pm.N_SENSOR_MEAS:] = True
    u = np.zeros(N_INPUTS)

    def after(updates, dt):
        p = params.copy()
        p[P.UPDATE_INTERVAL] = dt
        x, cov = x0.copy(), tuning.p0_matrix()
        ws = ekf.make_workspace()
        status = np.zeros(N_MEAS, dtype=np.int64)
        for _ in range(updates):  # an even count: the axles' priors alternate
            ekf.update(x, cov, z, only_priors, u, p, tuning.r_vector(), np.zeros(N_MEAS),
                       wide_bounds(), ws, status)
        return cov

    reference = after(4, pm.PRIOR_REFERENCE_INTERVAL)  # 0.04 s: each axle twice
    n = round(4 * pm.PRIOR_REFERENCE_INTERVAL / interval)
    rows = [S.FY_FL, S.FY_RR, S.FX_FL, S.VY, S.YAW_RATE]
    np.testing.assert_allclose(np.diag(after(n, interval))[rows], np.diag(reference)[rows],
                               rtol=1e-6)
    # without the scaling, the updates of 0.04 s at 200 Hz would count twice (at 50 Hz half)
    assert not np.allclose(np.diag(after(n, pm.PRIOR_REFERENCE_INTERVAL))[rows],
                           np.diag(reference)[rows], rtol=0.05)


def _wheel_jump_run(params, tuning, x, u, jump_steps, jump, wheel=0, twin=False):
    """Predict + update for 6 samples, wheel speeds as predicted but ``jump`` rad/s on
    ``wheel`` at ``jump_steps``; with ``twin`` the numpy twin runs beside, compared."""
    p = params.copy()
    p[P.UPDATE_INTERVAL] = 0.01
    q, vb, r, gate = (tuning.q_vector("standard"), tuning.var_bounds(), tuning.r_vector(),
                      tuning.gate_vector())
    z_valid = np.ones(N_MEAS, dtype=bool)
    x1, p1 = x.copy(), tuning.p0_matrix()
    x2, p2 = x.copy(), tuning.p0_matrix()
    ws = ekf.make_workspace()
    status = np.zeros(N_MEAS, dtype=np.int64)
    rejects = np.zeros(N_MEAS, dtype=np.int64)
    jacobian = ekf._pure_python(pm.jacobian)
    seen = []
    for step in range(6):
        z = pm.measurement_function(x1, u, p)
        if step in jump_steps:
            z[Z.OMEGA_FL + wheel] += jump
        if twin:
            a_prev = jacobian(x2, u, p)
            x2, p2 = ekf.predict_numpy(x2, p2, u, p, q, 0.01, vb)
            x2, p2, nis2, _, st2 = ekf.update_numpy(x2, p2, z, z_valid, u, p, r, gate, vb,
                                                    reject_counts=rejects, step=step,
                                                    a_prev=a_prev)
        ekf.predict(x1, p1, u, p, q, 0.01, vb, ws)
        nis1, _ = ekf.update(x1, p1, z, z_valid, u, p, r, gate, vb, ws, status)
        seen.append(int(status[Z.OMEGA_FL + wheel]))
        if twin:
            np.testing.assert_array_equal(status, st2)
            np.testing.assert_allclose(x1, x2, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(p1, p2, rtol=1e-9, atol=1e-12)
            assert nis1 == pytest.approx(nis2, rel=1e-9)
    return x1, p1, seen


def test_a_wheel_speed_off_twice_is_a_bounded_force_jump_and_the_twins_agree(params, tuning):
    x = driving_state(params)
    x[S.CORNERING_STIFFNESS] = params[P.C_ALPHA]
    u = np.zeros(N_INPUTS)
    x_end, cov, seen = _wheel_jump_run(params, tuning, x, u, (2, 3, 4), 30.0, twin=True)
    assert seen[2] == ekf.STATUS_REJECTED and seen[3] == ekf.STATUS_FORCE_RESET
    # the jump is bounded by what a tire can give (it reached 17.6 kN, 4 loads, uncapped)
    assert abs(x_end[S.FX_FL]) < 3.5 * params[P.FZ0_FL]
    assert np.linalg.eigvalsh(cov).min() > 0.0


def test_a_locked_wheel_that_spins_up_again_is_no_force_jump(params, tuning):
    """Locked, a wheel's spin does not follow its force (the lock blend's slope is ~1e-7):
    a bump sized by it put 1e9 N on the wheel and sent vx to 4e8 m/s."""
    x = driving_state(params, speed=10.0)
    x[S.CORNERING_STIFFNESS] = params[P.C_ALPHA]
    x[S.OMEGA_FL] = 0.0
    x[S.FX_FL] = -3000.0
    u = np.zeros(N_INPUTS)
    u[U.BRAKE_TORQUE_FL] = 3000.0
    x_end, _, seen = _wheel_jump_run(params, tuning, x, u, (3, 4, 5), 20.0)
    assert ekf.STATUS_FORCE_RESET not in seen
    assert abs(x_end[S.FX_FL]) < 2.0 * params[P.FZ0_FL]
    assert abs(x_end[S.VX] - 10.0) < 0.5


def test_a_restart_forgets_the_rejection_streak_and_the_last_jacobian():
    ws = ekf.make_workspace()
    ws[0][0][S.OMEGA_FL, S.FX_FL] = -0.3
    ws[2][ekf._I_REJ + Z.OMEGA_FL] = 2
    ekf.forget_recent(ws)
    assert ekf.rejection_counts(ws).sum() == 0 and not ws[0][0].any()
