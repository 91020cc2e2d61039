"""Normal forces (eq. 17 corrected): static invariants, closed-form load transfer, Jacobian."""

from __future__ import annotations

import numpy as np
import pytest

from gripwatch.estimation.normal_forces import (
    N_JAC,
    jacobian_states,
    load_covariance,
    load_transfer_ratio_of,
    normal_force_std_of,
    normal_forces,
)
from gripwatch.estimation.process_model import GRAVITY, N_STATES, P, S, f
from gripwatch.model.params import static_wheel_loads as static_loads

COLS = np.empty(N_JAC, dtype=np.int64)
jacobian_states(COLS)


def load_cov(cov, jac):
    """The wheel loads' covariance J P J' as the estimator's kernel forms it."""
    w = np.empty((4, 4))
    load_covariance(cov, jac, COLS, np.empty((N_JAC + 4, N_JAC)), w)
    return w


def rest_state(vehicle):
    x = np.zeros(N_STATES)
    x[S.VX] = 20.0
    x[S.RADIUS_FL:S.RADIUS_FL + 4] = vehicle.tire.unloaded_radius
    return x


def loads(x, steer, p):
    fz = np.empty(4)
    jac = np.empty((4, N_JAC))
    normal_forces(x, steer, p, fz, jac)
    return fz, jac


def steady_body(x, p, u, coords, rates):
    """Set ``coords`` where the filter's own model holds the body still (linear in them)."""
    x = x.copy()
    x[coords] = 0.0
    a0 = f(x, u, p)[rates]
    jac = np.empty((len(rates), len(coords)))
    for j, c in enumerate(coords):
        xj = x.copy()
        xj[c] = 0.01
        jac[:, j] = (f(xj, u, p)[rates] - a0) / 0.01
    x[coords] = np.linalg.solve(jac, -a0)
    return x


def steady_angle(x, p, angle, rate_dot, u):
    return steady_body(x, p, u, [angle], [rate_dot])[angle]


def test_static_loads_sum_to_weight_and_split_by_other_axle(vehicle, model_params):
    fz, _ = loads(rest_state(vehicle), 0.0, model_params)
    g = vehicle.geometry
    weight = vehicle.mass.total * GRAVITY
    assert abs(fz.sum() - weight) < 1e-3 * weight
    front = (fz[0] + fz[1]) / fz.sum()
    assert front == pytest.approx(g.cg_to_rear_axle / g.wheelbase, rel=1e-9)
    # the paper's eq. (17) as printed would give L_f / L to the front: not that
    assert abs(front - g.cg_to_front_axle / g.wheelbase) > 0.02
    np.testing.assert_allclose(fz, static_loads(vehicle), rtol=1e-12)


def test_steady_cornering_load_transfer_closed_form(vehicle, model_params):
    p = model_params
    g = vehicle.geometry
    m, mb = vehicle.mass.total, vehicle.mass.sprung
    ay = 6.0
    x = rest_state(vehicle)
    fy_front = m * ay * g.cg_to_rear_axle / g.wheelbase
    fy_rear = m * ay * g.cg_to_front_axle / g.wheelbase
    x[S.FY_FL] = x[S.FY_FR] = fy_front / 2
    x[S.FY_RL] = x[S.FY_RR] = fy_rear / 2
    u = np.zeros(9)
    x[S.ROLL] = steady_angle(x, p, S.ROLL, S.ROLL_RATE, u)
    assert x[S.ROLL] > 0.0  # a left turn rolls the body right side down
    fz, _ = loads(x, 0.0, p)
    height = g.cg_height_front + vehicle.tire.unloaded_radius  # CG above the ground
    track = g.track_width_front
    transfer = 0.5 * ((fz[1] + fz[3]) - (fz[0] + fz[2]))  # each side's gain/loss
    r0 = vehicle.tire.unloaded_radius
    unsprung = 2 * (vehicle.mass.unsprung_front + vehicle.mass.unsprung_rear)
    # m a_y h / track with h the whole car's CG height: sprung mass at H above the ground,
    # the unsprung masses at their wheel centres
    h_cg = (mb * height + unsprung * r0) / m
    closed = m * ay * h_cg / track
    # the sprung CG moves out as it rolls (the filter's arm of that gravity moment)
    shift = mb * GRAVITY * p[P.GRAVITY_ARM] * x[S.ROLL] / track
    assert transfer == pytest.approx(closed + shift, rel=1e-6)
    # the roll shift only adds (this soft car rolls 8 degrees at 0.6 g)
    assert closed < transfer < 1.3 * closed
    assert abs(fz.sum() - m * GRAVITY) < 1e-3 * m * GRAVITY
    fz, jac = loads(x, 0.0, p)
    ltr, ltr_std = load_transfer_ratio_of(fz, load_cov(np.eye(N_STATES) * 1e-6, jac))
    assert ltr == pytest.approx(2 * transfer / fz.sum(), rel=1e-12)
    assert ltr > 0.0 and ltr_std > 0.0


def test_steady_braking_load_transfer_closed_form(vehicle, model_params):
    p = model_params
    g = vehicle.geometry
    m, mb = vehicle.mass.total, vehicle.mass.sprung
    ax = -6.0
    x = rest_state(vehicle)
    x[S.VX] = 0.0  # no aerodynamic drag in the filter's model: the forces alone
    x[S.FX_FL:S.FX_FL + 4] = m * ax / 4
    u = np.zeros(9)
    x = steady_body(x, p, u, [S.PITCH, S.HEAVE], [S.PITCH_RATE, S.HEAVE_RATE])
    assert x[S.PITCH] > 0.0  # nose down under braking (ISO 8855)
    fz, _ = loads(x, 0.0, p)
    height = g.cg_height_front + vehicle.tire.unloaded_radius
    gain_front = (fz[0] + fz[1]) - static_loads(vehicle)[:2].sum()
    r0 = vehicle.tire.unloaded_radius
    unsprung = 2 * (vehicle.mass.unsprung_front + vehicle.mass.unsprung_rear)
    closed = -ax * (mb * height + unsprung * r0) / g.wheelbase
    shift = mb * GRAVITY * p[P.GRAVITY_ARM] * x[S.PITCH] / g.wheelbase
    assert gain_front == pytest.approx(closed + shift, rel=1e-6)
    assert abs(fz.sum() - m * GRAVITY) < 1e-3 * m * GRAVITY


def test_a_steered_wheels_lateral_force_pitches_the_body_as_its_body_x_share(vehicle,
                                                                             model_params):
    """Steered left, a front tire's lateral force has a body-x part -Fy sin(delta) (a drag):
    it moves load forward as a longitudinal force of that body-x part does."""
    steer, force = 0.15, 3000.0
    lateral = rest_state(vehicle)
    lateral[S.FY_FL] = lateral[S.FY_FR] = force
    longitudinal = rest_state(vehicle)
    # tire-frame Fx whose body-x part Fx cos(delta) is the same -Fy sin(delta)
    longitudinal[S.FX_FL] = longitudinal[S.FX_FR] = -force * np.tan(steer)
    fz_lat, _ = loads(lateral, steer, model_params)
    fz_lon, _ = loads(longitudinal, steer, model_params)
    np.testing.assert_allclose(fz_lat, fz_lon, rtol=1e-12)
    assert fz_lat[:2].sum() > static_loads(vehicle)[:2].sum() + 50.0


def test_jacobian_matches_finite_differences(vehicle, model_params, rng):
    x = rest_state(vehicle)
    x[COLS] += rng.normal(0, 1, N_JAC) * np.r_[0.01, 0.1, 0.01, 0.1, 0.01, 0.1,
                                              [500.0] * 8]
    steer = 0.1
    _, jac = loads(x, steer, model_params)
    for a, col in enumerate(COLS):
        step = 1e-6 if a < 6 else 1e-2
        xp = x.copy()
        xp[col] += step
        xm = x.copy()
        xm[col] -= step
        num = (loads(xp, steer, model_params)[0] - loads(xm, steer, model_params)[0]) / (2 * step)
        np.testing.assert_allclose(jac[:, a], num, rtol=1e-6, atol=1e-6)


def test_uncertainty_positive_and_propagated(vehicle, model_params, rng):
    x = rest_state(vehicle)
    x[S.FY_FL:S.FY_FL + 4] = 2000.0
    fz, jac = loads(x, 0.05, model_params)
    a = rng.normal(size=(N_STATES, N_STATES))
    cov = a @ a.T * 1e-3
    std = np.empty(4)
    normal_force_std_of(load_cov(cov, jac), model_params, fz, 0.0, 0.0, std)
    full = np.zeros((4, N_STATES))
    full[:, COLS] = jac
    np.testing.assert_allclose(std, np.sqrt(np.diag(full @ cov @ full.T)), rtol=1e-10)
    assert np.all(std > 0)
    # the model terms only add
    std2 = np.empty(4)
    normal_force_std_of(load_cov(cov, jac), model_params, fz, 0.1, 0.03, std2)
    assert np.all(std2 > std)
    assert np.all(std2 >= 0.03 * static_loads(vehicle) - 1e-9)


def test_pitch_mode_transfer_settles_to_the_quasi_static_and_follows_its_ode(vehicle,
                                                                             model_params):
    from scipy import signal

    from gripwatch.estimation.normal_forces import _pitch_stiffness, normal_forces_dynamic

    p = model_params
    x = rest_state(vehicle)
    x[S.FX_FL:S.FX_FL + 4] = -3000.0  # braking: a step of the pitch moment at t = 0
    fz_qs, _ = loads(x, 0.0, p)
    x0 = rest_state(vehicle)
    fz_static, _ = loads(x0, 0.0, p)
    state = np.zeros(2)
    fz = np.empty(4)
    jac = np.empty((4, N_JAC))
    normal_forces_dynamic(x0, 0.0, p, fz, jac, state, 0.0)  # start at rest
    assert np.allclose(fz, fz_static)
    dt = 0.01
    t = np.arange(1, 301) * dt
    front = np.empty(len(t))
    for k in range(len(t)):
        normal_forces_dynamic(x, 0.0, p, fz, jac, state, dt)
        front[k] = fz[0] - fz_static[0]
        assert fz.sum() == pytest.approx(fz_static.sum(), rel=1e-12)  # only a transfer
    step = fz_qs[0] - fz_static[0]
    assert step > 0.0
    # steady: the quasi-static transfer; on the way: (k_s + c s) / (I s^2 + c s + k_pitch)
    assert front[-1] == pytest.approx(step, rel=1e-4)
    k_s, c_s, k_pitch = _pitch_stiffness(p)
    sys = signal.lti([c_s, k_s], [p[P.PITCH_INERTIA], c_s, k_pitch])
    _, y = signal.step(sys, T=np.concatenate([[0.0], t]))  # scipy's step starts at T[0]
    y = y[1:]
    expected = step * y * k_pitch / k_s
    assert np.max(np.abs(front - expected)) < 0.02 * step
    assert front[0] < 0.5 * step  # the body takes its time: no instant transfer
    assert front.max() > step  # the damper's share overshoots a little


def test_the_roll_transfer_through_the_tires_follows_the_massless_wheel_and_settles(
        vehicle, model_params):
    """A roll that ramps for 0.3 s, then holds: the ground feels each corner's compression
    ``c = -y roll`` through ``k_t (K_s + B s) / (k_t + K_s + B s)`` (the suspension on a wheel
    held by the tire, the wheel's mass left out), and at rest exactly the rigid tire's load."""
    from scipy import signal

    from gripwatch.estimation.normal_forces import tire_vertical_lag

    p = model_params
    kt, k, b, y = p[P.TIRE_STIFFNESS], p[P.K_FL], p[P.B_FL], p[P.Y_FL]
    k_s = k * kt / (kt - k)  # the filter's K is the spring and the tire in series
    dt, rate = 0.01, np.deg2rad(20.0)
    t = np.arange(0, 101) * dt
    roll = np.minimum(t, 0.3) * rate
    roll_rate = np.where((t > 0.0) & (t <= 0.3), rate, 0.0)  # at rest at t = 0
    x = rest_state(vehicle)
    lag = np.zeros(8)
    fz = np.empty(4)
    jac = np.empty((4, N_JAC))
    change = np.empty((len(t), 2))  # corner fl: through the tires, rigid
    for i in range(len(t)):
        x[S.ROLL], x[S.ROLL_RATE] = roll[i], roll_rate[i]
        normal_forces(x, 0.0, p, fz, jac)
        rigid = fz[0] - p[P.FZ0_FL]
        tire_vertical_lag(x, fz, p, lag, dt if i else 0.0)
        change[i] = fz[0] - p[P.FZ0_FL], rigid
    sys = signal.lti([kt * b, kt * k_s], [b, kt + k_s])
    _, expected, _ = signal.lsim(sys, -y * roll, t)
    assert np.max(np.abs(change[:, 0] - expected)) < 0.02 * np.max(np.abs(expected))
    # the damper's share arrives late and reduced: below the rigid tire's while it ramps
    assert np.all(np.abs(change[5:30, 0]) < np.abs(change[5:30, 1]))
    assert change[-1, 0] == pytest.approx(change[-1, 1], rel=1e-6)  # settled
