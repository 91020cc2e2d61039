"""The EKF's process and measurement model: Jacobians, signs, invariants, closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gripwatch.estimation import process_model as pm
from gripwatch.estimation.process_model import GRAVITY, N_INPUTS, N_STATES, P, S, U, Z
from gripwatch.model.params import load_vehicle


@pytest.fixture(scope="module")
def veh():
    return load_vehicle()


@pytest.fixture(scope="module")
def params(veh):
    return pm.pack_params(veh)


def random_state(rng, p):
    """A driving state with every term of the model active."""
    x = np.zeros(N_STATES)
    x[S.VX] = 15.0 + 10.0 * rng.random()
    x[S.VY] = rng.normal(0.0, 0.5)
    x[S.YAW_RATE] = rng.normal(0.0, 0.3)
    x[S.HEAVE:S.ROLL_RATE + 1] = rng.normal(0.0, 0.02, size=6)
    r0 = p[P.UNLOADED_RADIUS]
    x[S.RADIUS_FL:S.RADIUS_RR + 1] = r0 - rng.random(4) * 0.02
    x[S.OMEGA_FL:S.OMEGA_RR + 1] = x[S.VX] / x[S.RADIUS_FL] * (1 + rng.normal(0, 0.02, 4))
    x[S.FX_FL:S.FX_RR + 1] = rng.normal(0.0, 1500.0, 4)
    x[S.FX_RATE_FL:S.FX_RATE_RR + 1] = rng.normal(0.0, 3000.0, 4)
    x[S.FY_FL:S.FY_RR + 1] = rng.normal(0.0, 1500.0, 4)
    x[S.FY_RATE_FL:S.FY_RATE_RR + 1] = rng.normal(0.0, 3000.0, 4)
    x[S.BIAS_YAW_RATE:S.BIAS_PITCH_RATE + 1] = rng.normal(0.0, 1e-3, 5)
    # a real stiffness: at 0 every slip entry of the lateral priors' rows would be 0
    x[S.CORNERING_STIFFNESS] = p[P.C_ALPHA] + rng.normal(0.0, 3.0)
    x[S.BIAS_STEER] = rng.normal(0.0, 2e-3)
    return x


def corner_case_states(rng, p):
    """States where the model's nonlinear branches are active."""
    states = []
    x = random_state(rng, p)
    x[S.VY], x[S.YAW_RATE] = 3.0, 0.5  # large slip angles
    x[S.OMEGA_FL] *= 0.7  # -30 % slip
    x[S.OMEGA_RR] *= 1.2
    states.append(("large slip", x))
    x = random_state(rng, p)
    x[S.ROLL], x[S.HEAVE], x[S.PITCH] = 0.2, 0.0, 0.0  # inner wheels: modelled load < 0
    fz = np.zeros(4)
    pm.normal_force_model(x, p, fz)
    assert fz.min() < 0.0
    states.append(("lifted wheel", x))
    for speed in (1.0, 0.3):
        x = random_state(rng, p)
        x[S.VX] = speed
        x[S.VY] = 0.2 * speed
        x[S.OMEGA_FL:S.OMEGA_RR + 1] = speed / x[S.RADIUS_FL:S.RADIUS_RR + 1]
        states.append((f"{speed} m/s", x))
    x = random_state(rng, p)
    x[S.OMEGA_FL], x[S.OMEGA_FR] = 1.9, 2.2  # inside the turning/locked blend
    x[S.OMEGA_RL] = 0.2  # locked
    states.append(("lock blend", x))
    return states


def random_input(rng):
    u = np.zeros(N_INPUTS)
    u[U.STEER] = rng.normal(0.0, 0.1)
    u[U.DRIVE_TORQUE_FL:U.DRIVE_TORQUE_RR + 1] = rng.normal(0.0, 200.0, 4)
    u[U.BRAKE_TORQUE_FL:U.BRAKE_TORQUE_RR + 1] = np.abs(rng.normal(0.0, 300.0, 4))
    return u


def finite_difference(fun, x, rel=1e-6):
    cols = []
    for j in range(x.size):
        h = rel * max(1.0, abs(x[j]))
        xp = x.copy()
        xm = x.copy()
        xp[j] += h
        xm[j] -= h
        cols.append((fun(xp) - fun(xm)) / (2 * h))
    return np.column_stack(cols)


def _params(veh, effective_radius_given):
    """The filter's parameters, the tire's effective rolling radius given or derived."""
    if effective_radius_given:
        veh = veh.replace(tire={"effective_rolling_radius": veh.tire.unloaded_radius - 0.01})
    return pm.pack_params(veh)


@pytest.mark.parametrize("effective_radius_given", [False, True])
def test_process_jacobian_matches_finite_differences(veh, effective_radius_given):
    rng = np.random.default_rng(1)
    p = _params(veh, effective_radius_given)
    for _ in range(5):
        x = random_state(rng, p)
        u = random_input(rng)
        # Keep a wheel near standstill so the brake's tanh has slope.
        x[S.OMEGA_FL] = 0.2
        a = pm.jacobian(x, u, p)
        a_fd = finite_difference(lambda xx, u=u: pm.f(xx, u, p), x)
        scale = np.abs(a_fd).max(axis=1, keepdims=True) + 1e-9
        assert np.all(np.abs(a - a_fd) <= 1e-6 * scale + 1e-9)


@pytest.mark.parametrize("effective_radius_given", [False, True])
def test_jacobians_match_finite_differences_where_the_model_bends(veh, effective_radius_given):
    """Large slips, a lifted wheel (the priors' load floor), 1 and 0.3 m/s, the lock blend."""
    rng = np.random.default_rng(4)
    p = _params(veh, effective_radius_given)
    for name, x in corner_case_states(rng, p):
        u = random_input(rng)
        for analytic, fun in ((pm.jacobian, pm.f),
                              (pm.measurement_jacobian, pm.measurement_function)):
            jac = analytic(x, u, p)
            jac_fd = finite_difference(lambda xx, u=u, fun=fun: fun(xx, u, p), x)
            scale = np.abs(jac_fd).max(axis=1, keepdims=True) + 1e-9
            assert np.all(np.abs(jac - jac_fd) <= 1e-5 * scale + 1e-9), (name, analytic)


def test_measurement_jacobian_matches_finite_differences(params):
    rng = np.random.default_rng(2)
    for _ in range(5):
        x = random_state(rng, params)
        u = random_input(rng)
        hm = pm.measurement_jacobian(x, u, params)
        h_fd = finite_difference(lambda xx, u=u: pm.measurement_function(xx, u, params), x)
        scale = np.abs(h_fd).max(axis=1, keepdims=True) + 1e-9
        assert np.all(np.abs(hm - h_fd) <= 1e-6 * scale + 1e-9)


def test_static_loads_sum_to_weight(veh, params):
    assert params[P.FZ0_FL:P.FZ0_FL + 4].sum() == pytest.approx(veh.mass.total * GRAVITY)
    out = np.zeros(4)
    pm.normal_force_model(np.zeros(N_STATES), params, out)
    assert out.sum() == pytest.approx(veh.mass.total * GRAVITY)
    # front static share L_r / L
    g = veh.geometry
    assert out[:2].sum() / out.sum() == pytest.approx(g.cg_to_rear_axle / g.wheelbase)


def test_standstill_is_an_equilibrium(params):
    x = np.zeros(N_STATES)
    x[S.CORNERING_STIFFNESS] = params[P.C_ALPHA]  # at its prior: no drift
    x[S.RADIUS_FL:S.RADIUS_RR + 1] = (params[P.UNLOADED_RADIUS]
                                      - params[P.FZ0_FL:P.FZ0_FL + 4]
                                      / params[P.TIRE_STIFFNESS])
    u = np.zeros(N_INPUTS)
    u[U.BRAKE_TORQUE_FL:] = 500.0  # a held brake does not turn a wheel at rest
    np.testing.assert_allclose(pm.f(x, u, params), 0.0, atol=1e-12)


def test_signs_follow_iso_8855(params):
    """Braking dives the nose at either axle; a left-hand lateral force rolls right side down;
    a front Fx with left steer pushes left (eq. 2 corrected)."""
    u = np.zeros(N_INPUTS)
    base = np.zeros(N_STATES)
    base[S.RADIUS_FL:S.RADIUS_RR + 1] = params[P.UNLOADED_RADIUS]
    for i in range(4):
        x = base.copy()
        x[S.FX_FL + i] = -1000.0
        xd = pm.f(x, u, params)
        assert xd[S.PITCH_RATE] > 0.0  # nose down
        assert xd[S.VX] == pytest.approx(-1000.0 / params[P.MASS])
        x = base.copy()
        x[S.FY_FL + i] = 1000.0
        assert pm.f(x, u, params)[S.ROLL_RATE] > 0.0  # right side down
    x = base.copy()
    x[S.FX_FL] = 1000.0
    u[U.STEER] = 0.1
    assert pm.f(x, u, params)[S.VY] == pytest.approx(1000.0 * math.sin(0.1) / params[P.MASS])
    # Yaw: a left-side drive force yaws right, a front lateral force yaws left.
    u[U.STEER] = 0.0
    assert pm.f(x, u, params)[S.YAW_RATE] < 0.0
    x = base.copy()
    x[S.FY_FL] = 1000.0
    assert pm.f(x, u, params)[S.YAW_RATE] > 0.0


def test_steady_roll_and_pitch_closed_form(params):
    """With constant forces, roll and pitch settle where the springs and gravity balance the
    ground-force moment less the unsprung masses' own (at the wheel centres):
    phi = sum (H_i - sum(m_u h)/m) Fy_i / (K_phi - m_b g H)."""
    p = params
    fy = np.array([2500.0, 1500.0, 2200.0, 1300.0])
    fx = np.array([-1500.0, -1500.0, -800.0, -800.0])
    x = np.zeros(N_STATES)
    x[S.RADIUS_FL:S.RADIUS_RR + 1] = p[P.UNLOADED_RADIUS]
    x[S.FY_FL:S.FY_RR + 1] = fy
    x[S.FX_FL:S.FX_RR + 1] = fx
    xs = p[P.X_FL:P.X_FL + 4]
    ys = p[P.Y_FL:P.Y_FL + 4]
    k = p[P.K_FL:P.K_FL + 4]
    height = p[P.H_FL:P.H_FL + 4] + p[P.UNLOADED_RADIUS]
    arm_u = p[P.UNSPRUNG_ARM]
    grav = p[P.SPRUNG_MASS] * GRAVITY * p[P.GRAVITY_ARM]
    # Solve the linear 3x3 static balance for heave, pitch, roll (corner z = zs - x th + y ph).
    g = np.column_stack([np.ones(4), -xs, ys])
    stiffness = g.T @ np.diag(k) @ g - np.diag([0.0, grav, grav])
    arm = height - arm_u / p[P.MASS]
    load = np.array([0.0, -arm @ fx, arm @ fy])
    # Balance: -(G' K G) v + diag(0, grav, grav) v + load = 0, v = (heave, pitch, roll).
    zs, th, ph = np.linalg.solve(stiffness, load)
    x[S.HEAVE], x[S.PITCH], x[S.ROLL] = zs, th, ph
    xd = pm.f(x, np.zeros(N_INPUTS), p)
    assert abs(xd[S.HEAVE_RATE]) < 1e-9
    assert abs(xd[S.PITCH_RATE]) < 1e-9
    assert abs(xd[S.ROLL_RATE]) < 1e-9
    assert ph > 0.0 and th > 0.0  # a left turn rolls right side down, braking dives
    # The symmetric-car closed form of the roll angle.
    if np.allclose(ys[[0, 2]], -ys[[1, 3]]) and np.allclose(xs[:2], xs[0]):
        k_phi = np.sum(k * ys * ys)
        assert ph == pytest.approx(arm @ fy / (k_phi - grav), rel=1e-9)


def test_tire_prior_is_linear_brush_at_small_slip_and_saturates(params):
    """The prior's force is mu Fz tanh(c Fz slip / (mu Fz)): -c_alpha Fz alpha and
    c_kappa Fz kappa at small slip (module docstring), at most mu Fz."""
    x = np.zeros(N_STATES)
    x[S.VX] = 20.0
    x[S.CORNERING_STIFFNESS] = params[P.C_ALPHA]
    rad = 0.35
    x[S.RADIUS_FL:S.RADIUS_RR + 1] = rad
    u = np.zeros(N_INPUTS)
    fz = params[P.FZ0_FL + 2]
    vden = math.hypot(20.0, params[P.SLIP_SPEED])
    x[S.VY] = 0.002
    x[S.OMEGA_FL:S.OMEGA_RR + 1] = 20.0 * 1.0001 / rad
    alpha = math.atan(0.002 / vden)  # rear wheel, no yaw rate
    assert pm.prior_force(Z.FY_PRIOR_RL, x, u, params) == pytest.approx(
        -params[P.C_ALPHA] * fz * alpha, rel=1e-4)
    kappa = (20.0 * 1.0001 - 20.0) / vden
    fade = 400.0 / (400.0 + params[P.PRIOR_FADE_SPEED] ** 2)
    assert pm.prior_force(Z.FX_PRIOR_RL, x, u, params) == pytest.approx(
        fade * params[P.C_KAPPA] * fz * kappa, rel=1e-4)
    x[S.VY] = 10.0  # turning wheel, far beyond the peak: saturated at mu Fz
    mu = params[P.MU_PRIOR_FL + 2]
    assert pm.prior_force(Z.FY_PRIOR_RL, x, u, params) == pytest.approx(-mu * fz, rel=1e-3)
    x[S.OMEGA_FL:S.OMEGA_RR + 1] = 0.0  # locked: slides, force against the sliding velocity
    alpha = math.atan(10.0 / vden)
    assert pm.prior_force(Z.FY_PRIOR_RL, x, u, params) == pytest.approx(
        -mu * fz * math.tanh(alpha), rel=1e-2)  # ~ sin(alpha) for moderate angles
    assert pm.prior_force(Z.FX_PRIOR_RL, x, u, params) == pytest.approx(-fade * mu * fz,
                                                                         rel=1e-3)


def test_locked_wheel_ignores_the_brake_torque(params):
    """Eq. (7) holds for a rolling wheel; a locked one (omega R << v) does not feel Tb."""
    x = np.zeros(N_STATES)
    x[S.VX] = 20.0
    x[S.RADIUS_FL:S.RADIUS_RR + 1] = 0.35
    x[S.OMEGA_FL:S.OMEGA_RR + 1] = 20.0 / 0.35
    x[S.FX_FL] = -2000.0
    u = np.zeros(N_INPUTS)
    u[U.BRAKE_TORQUE_FL] = 1500.0
    rolling = pm.f(x, u, params)[S.OMEGA_FL]
    assert rolling == pytest.approx((-1500.0 + 0.35 * 2000.0) / params[P.WHEEL_INERTIA],
                                    rel=1e-6)
    x[S.OMEGA_FL] = 0.05
    locked = pm.f(x, u, params)[S.OMEGA_FL]
    assert abs(locked) < 1.0
    u[U.BRAKE_TORQUE_FL] = 3000.0
    # Eq. (7) would change the wheel's acceleration by this much; the locked wheel's by < 1 %.
    eq7_change = 1500.0 * math.tanh(0.05 / params[P.OMEGA_EPS]) / params[P.WHEEL_INERTIA]
    assert abs(pm.f(x, u, params)[S.OMEGA_FL] - locked) < 0.01 * eq7_change


def test_prior_sigma_grows_with_utilization(params):
    x = np.zeros(N_STATES)
    sig = []
    for f in (0.0, 1000.0, 3000.0, 5000.0):
        x[S.FY_FL] = f
        sig.append(pm.prior_sigma(0, 0.0, x, params))
    assert np.all(np.diff(sig) > 0.0)
    assert sig[0] == pytest.approx(params[P.PRIOR_SIGMA_FLOOR])


def _rolling(x, u, p, i):
    idx = np.zeros(16, dtype=np.int64)
    val = np.zeros(16)
    h, nnz, sigma = pm.rolling_row(i, x, u, p, idx, val)
    row = np.zeros(N_STATES)
    np.add.at(row, idx[:nnz], val[:nnz])
    return h, row, sigma


def test_rolling_pseudo_measurement_jacobian_and_meaning(params):
    rng = np.random.default_rng(4)
    for _ in range(5):
        x = random_state(rng, params)
        u = random_input(rng)
        for i in range(4):
            _, row, _ = _rolling(x, u, params, i)
            fd = finite_difference(lambda xx, u=u, i=i: np.array([_rolling(xx, u, params, i)[0]]),
                                   x)[0]
            assert np.allclose(row, fd, rtol=1e-6, atol=1e-9 * np.abs(fd).max())
    # a free-rolling wheel reads 0; a wheel spinning 5 % fast reads 5 % of its speed
    x = random_state(rng, params)
    x[S.YAW_RATE] = 0.0
    x[S.VY] = 0.0
    u = np.zeros(N_INPUTS)
    for i in range(4):
        x[S.OMEGA_FL + i] = x[S.VX] / x[S.RADIUS_FL + i]
        assert _rolling(x, u, params, i)[0] == pytest.approx(0.0, abs=1e-9)
        x[S.OMEGA_FL + i] *= 1.05
        assert _rolling(x, u, params, i)[0] == pytest.approx(0.05 * x[S.OMEGA_FL + i] / 1.05)
    # its sigma: the slip's (rolling_slip_std of the speed), widened as the brake torque
    # nears what the tire can hold (a wheel braked to its limit may lock)
    sig0 = _rolling(x, u, params, 2)[2]
    v = math.hypot(x[S.VX], params[P.SLIP_SPEED])
    assert sig0 == pytest.approx(params[P.ROLLING_SLIP_STD] * v / x[S.RADIUS_RL])
    fz = params[P.FZ0_FL + 2]  # the body at rest: the prior's normal force is the static load
    x[S.HEAVE:S.ROLL_RATE + 1] = 0.0
    u[U.BRAKE_TORQUE_RL] = x[S.RADIUS_RL] * params[P.MU_PRIOR_FL + 2] * fz
    assert _rolling(x, u, params, 2)[2] > 30.0 * sig0


def test_each_axles_force_pitches_the_body_about_its_own_cg_height(veh):
    """As in the simulator: a wheel's body-x force pitches with the arm h_i + R_i, less the
    unsprung masses' inertia (m_u h at the wheel centres); h_f != h_r, each axle its own."""
    car = veh.replace(geometry={"cg_height_front": 0.45, "cg_height_rear": 0.62})
    p = pm.pack_params(car)
    u = np.zeros(N_INPUTS)
    base = np.zeros(N_STATES)
    base[S.RADIUS_FL:S.RADIUS_RR + 1] = 0.3
    m = car.mass
    unsprung_arm = 2 * (m.unsprung_front * 0.45 + m.unsprung_rear * 0.62)
    for wheel, height in ((0, 0.45), (2, 0.62)):
        x = base.copy()
        x[S.FX_FL + wheel] = -1000.0
        moment = pm.f(x, u, p)[S.PITCH_RATE] * car.inertia.pitch
        assert moment == pytest.approx((height + 0.3) * 1000.0 - 1000.0 / m.total
                                       * unsprung_arm, rel=1e-9), wheel


def test_front_lateral_priors_see_the_relaxed_steer(params):
    """The front tires' lateral priors (and the stiffness evidence) take the steer the
    estimator's relaxation left in ``P.SLIP_STEER``; the longitudinal priors, the rear tires
    and an unset (NaN) slot take the input itself."""
    rng = np.random.default_rng(5)
    x = random_state(rng, params)
    u = random_input(rng)
    relaxed = params.copy()
    relaxed[P.SLIP_STEER] = u[U.STEER] - 0.02
    u_relaxed = u.copy()
    u_relaxed[U.STEER] = relaxed[P.SLIP_STEER]
    assert math.isnan(params[P.SLIP_STEER])
    for k in (Z.FY_PRIOR_FL, Z.FY_PRIOR_FR):
        assert pm.prior_force(k, x, u, relaxed) == pm.prior_force(k, x, u_relaxed, params)
        assert pm.prior_force(k, x, u, relaxed) != pm.prior_force(k, x, u, params)
        i = k - Z.FY_PRIOR_FL
        assert pm.stiffness_evidence(i, x, u, relaxed) == pm.stiffness_evidence(
            i, x, u_relaxed, params)
    for k in (Z.FY_PRIOR_RL, Z.FY_PRIOR_RR, Z.FX_PRIOR_FL, Z.FX_PRIOR_FR):
        assert pm.prior_force(k, x, u, relaxed) == pm.prior_force(k, x, u, params)


def test_the_steer_bias_state_is_taken_off_the_front_slips_only(params):
    """``bias_steer`` is the steering sensor's offset: the front lateral priors see
    ``steer - bias``; the rear and the longitudinal priors do not depend on it."""
    rng = np.random.default_rng(6)
    x = random_state(rng, params)
    u = random_input(rng)
    shifted = x.copy()
    shifted[S.BIAS_STEER] += 0.01
    u_less = u.copy()
    u_less[U.STEER] -= 0.01
    for k in (Z.FY_PRIOR_FL, Z.FY_PRIOR_FR):
        assert pm.prior_force(k, shifted, u, params) == pytest.approx(
            pm.prior_force(k, x, u_less, params), rel=1e-12)
    for k in (Z.FY_PRIOR_RL, Z.FY_PRIOR_RR, Z.FX_PRIOR_FL, Z.FX_PRIOR_RR):
        assert pm.prior_force(k, shifted, u, params) == pm.prior_force(k, x, u, params)
