"""RLS of eq. (23)-(26): limiting case (lambda = 1 is least squares) and tracking."""

from __future__ import annotations

import numpy as np
import pytest

from gripwatch.estimation.rls import rls_run, rls_update, rls_update_wheels


def test_lambda_one_equals_batch_least_squares(rng):
    n = 500
    phi = rng.uniform(500.0, 6000.0, n)
    y = 0.37 * phi + rng.normal(0.0, 200.0, n)
    theta0, p0 = 0.2, 1e-3
    est = rls_run(y, phi, theta0, p0, 1.0, np.inf)
    for k in (0, 10, 99, n - 1):
        # least squares with the prior (theta0, p0) as one more observation: exact solution
        num = theta0 / p0 + np.sum(phi[: k + 1] * y[: k + 1])
        den = 1.0 / p0 + np.sum(phi[: k + 1] ** 2)
        assert abs(est[k] - num / den) < 1e-10
    # and with a vague prior it is plain batch least squares
    est = rls_run(y, phi, 0.0, 1e2, 1.0, np.inf)
    batch = np.sum(phi * y) / np.sum(phi * phi)
    assert abs(est[-1] - batch) < 1e-10


def test_forgetting_equals_exponentially_weighted_least_squares(rng):
    """With lambda < 1 (and no covariance cap) RLS minimises
    sum_i lambda^(k-i) (y_i - phi_i theta)^2 + lambda^(k+1) (theta - theta0)^2 / p0."""
    n, lam = 300, 0.95
    phi = rng.uniform(500.0, 6000.0, n)
    y = np.where(np.arange(n) < 150, 0.8, 0.3) * phi + rng.normal(0.0, 200.0, n)
    theta0, p0 = 0.2, 1e-6
    est = rls_run(y, phi, theta0, p0, lam, np.inf)
    for k in (0, 20, 149, 160, n - 1):
        w = lam ** (k - np.arange(k + 1))
        prior = lam ** (k + 1) / p0
        expected = (prior * theta0 + np.sum(w * phi[: k + 1] * y[: k + 1])) / (
            prior + np.sum(w * phi[: k + 1] ** 2))
        assert est[k] == pytest.approx(expected, rel=1e-9), k


def test_forgetting_tracks_a_step(rng):
    n = 2000
    phi = rng.uniform(2000.0, 4000.0, n)
    truth = np.where(np.arange(n) < 1000, 0.8, 0.3)
    y = truth * phi + rng.normal(0.0, 30.0, n)
    est = rls_run(y, phi, 0.5, 1e-6, 0.95, 1e-4)
    assert abs(est[990] - 0.8) < 0.02
    assert abs(est[1150] - 0.3) < 0.02  # 150 samples after the step: memory ~20 samples
    # lambda = 1 cannot follow: it averages the two halves
    slow = rls_run(y, phi, 0.5, 1e-6, 1.0, np.inf)
    assert slow[1150] > 0.6


def test_covariance_bounded_with_zero_regressor():
    theta, p = 0.5, 1e-6
    for _ in range(10000):
        theta, p = rls_update(theta, p, 0.0, 0.0, 0.9, 1e-3)
    assert p <= 1e-3 and theta == 0.5


def test_wheels_kernel_matches_scalar(rng):
    theta = np.full(4, 0.1)
    p = np.full(4, 1e-5)
    y = rng.uniform(0, 3000, 4)
    phi = rng.uniform(2000, 5000, 4)
    expected = [rls_update(0.1, 1e-5, y[i], phi[i], 0.97, 1.0) for i in range(4)]
    rls_update_wheels(theta, p, y, phi, 0.97, 1.0)
    for i in range(4):  # to rounding (the compiler may fuse multiply-adds differently)
        assert theta[i] == pytest.approx(expected[i][0], rel=1e-13)
        assert p[i] == pytest.approx(expected[i][1], rel=1e-13)


# ----------------------------------------------------------------------------------------
# vehicle mass from the longitudinal balance

from gripwatch.estimation import rls  # noqa: E402

M0, IW, C0 = 2000.0, 4.0, 0.4
RADIUS = np.full(4, 0.35)


def _balance_log(m, c, ax_of_t, t, v0=25.0, front_brake=0.65):
    """Exact eq. (7) torques for a car of mass m and drag c: ax(t) given, no tire slip."""
    dt = t[1] - t[0]
    ax = ax_of_t(t)
    v = v0 + np.concatenate([[0.0], np.cumsum(0.5 * (ax[1:] + ax[:-1]) * dt)])
    omega = np.repeat((v / RADIUS[0])[:, None], 4, axis=1)
    total = m * ax + c * v * np.abs(v)  # sum of the tire forces
    dom = ax / RADIUS[0]
    drive = np.zeros((len(t), 4))
    brake = np.zeros((len(t), 4))
    for k in range(len(t)):
        if total[k] >= 0.0:  # front-wheel drive
            fx = np.array([0.5, 0.5, 0.0, 0.0]) * total[k]
        else:
            share = np.array([front_brake, front_brake, 1 - front_brake, 1 - front_brake]) / 2
            fx = share * total[k]
        net = RADIUS * fx + IW * dom[k]  # T_drive - T_brake, eq. (7)
        drive[k] = np.maximum(net, 0.0)
        brake[k] = np.maximum(-net, 0.0)
    return ax, v, omega, drive, brake


def _run_mass(t, ax, v, omega, drive, brake, mp):
    ms = np.empty(rls.N_MASS_STATE)
    rls.mass_reset(ms, mp)
    used = 0
    for k in range(len(t)):
        used += rls.mass_update(ms, mp, t[k], omega[k], drive[k], brake[k], RADIUS, 0.0, 0.0,
                                ax[k], v[k])
    return ms, used


def braking_then_cruise(t):
    return np.where((t > 1.0) & (t < 3.0), -6.0, 0.0) + np.where(t > 5.0, 0.3 * np.sin(t), 0.0)


def test_mass_and_drag_from_an_exact_balance():
    t = np.arange(0.0, 12.0, 0.01)
    ax, v, omega, drive, brake = _balance_log(1.08 * M0, 0.55, braking_then_cruise, t)
    # a vague prior: the data alone, exact up to the filtering of the steps in a_x
    mp = rls.pack_mass_params(M0, IW, C0, prior_rel_std=1.0, drag_prior_std=10.0)
    ms, used = _run_mass(t, ax, v, omega, drive, brake, mp)
    assert used > 0.9 * len(t)
    assert abs(ms[rls.ME_M] / (1.08 * M0) - 1.0) < 5e-4
    assert abs(ms[rls.ME_C] - 0.55) < 0.01
    # the default prior (8 %) weighs a few hundredths of the two seconds of braking
    mp = rls.pack_mass_params(M0, IW, C0)
    ms, used = _run_mass(t, ax, v, omega, drive, brake, mp)
    assert abs(ms[rls.ME_M] / (1.08 * M0) - 1.0) < 4e-3
    # the torques' scale error floors the reported sigma once the data decide
    sd = rls.mass_std(ms, mp)
    assert 0.019 * ms[rls.ME_M] < sd < 0.03 * ms[rls.ME_M]


def test_mass_stays_nominal_at_constant_speed():
    t = np.arange(0.0, 20.0, 0.01)
    ax, v, omega, drive, brake = _balance_log(1.1 * M0, 0.4, lambda t: 0.0 * t, t)
    mp = rls.pack_mass_params(M0, IW, C0, prior_rel_std=0.08)
    ms, used = _run_mass(t, ax, v, omega, drive, brake, mp)
    assert used > 0  # the drag is learnt
    assert ms[rls.ME_M] == M0
    assert rls.mass_std(ms, mp) == 0.08 * M0


def test_the_road_load_follows_a_change():
    """The drag and the road force stand for the whole road load (wind, grade): a step from
    0.3 to 0.8 kg/m of drag at constant speed (a headwind, or 1.5 % of grade) is followed
    within 20 s; learnt once and frozen (no random walks) it would still read about the
    average of the two."""
    t = np.arange(0.0, 120.0, 0.01)
    first = _balance_log(M0, 0.3, lambda t: 0.0 * t, t)
    second = _balance_log(M0, 0.8, lambda t: 0.0 * t, t)
    later = t >= 60.0
    ax, v, omega, drive, brake = (np.where(later if a.ndim == 1 else later[:, None], b, a)
                                  for a, b in zip(first, second, strict=True))
    true_load = 0.8 * v[-1] ** 2
    for walks, close in (((0.01, 0.003), True), ((0.0, 0.0), False)):
        mp = rls.pack_mass_params(M0, IW, C0, drag_random_walk=walks[0],
                                  road_force_random_walk=walks[1])
        ms = np.empty(rls.N_MASS_STATE)
        rls.mass_reset(ms, mp)
        at_80 = None
        for k in range(len(t)):
            rls.mass_update(ms, mp, t[k], omega[k], drive[k], brake[k], RADIUS, 0.0, 0.0,
                            ax[k], v[k])
            if at_80 is None and t[k] >= 80.0:
                at_80 = ms[rls.ME_C] * v[k] ** 2 + ms[rls.ME_F0]
        assert (abs(at_80 / true_load - 1.0) < 0.05) == close, (walks, at_80, true_load)
        assert ms[rls.ME_M] == M0  # constant speed: the mass is not touched


def test_a_locked_wheel_gives_no_sample_and_the_mass_is_clamped():
    t = np.arange(0.0, 6.0, 0.01)
    ax, v, omega, drive, brake = _balance_log(1.6 * M0, 0.4, braking_then_cruise, t)
    mp = rls.pack_mass_params(M0, IW, C0, clamp=0.25)
    locked = omega.copy()
    locked[:, 2] = 0.0
    ms, used = _run_mass(t, ax, v, locked, drive, brake, mp)
    assert used == 0 and ms[rls.ME_M] == M0
    ms, used = _run_mass(t, ax, v, omega, drive, brake, mp)
    # held at the clamp (the road force takes a little of what the mass cannot)
    assert 1.24 * M0 < ms[rls.ME_M] <= 1.25 * M0
