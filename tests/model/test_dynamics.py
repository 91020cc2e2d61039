"""The 14-DOF model: invariants, closed forms, symmetry, convergence and limit behaviour."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from gripwatch.model.dynamics import (
    GRAVITY,
    initial_state,
    pack_vehicle,
    rhs,
)
from gripwatch.model.params import load_vehicle, static_wheel_loads
from gripwatch.model.state import N_AUX, N_INPUTS, A, S
from gripwatch.scenarios.driver import LongMode
from gripwatch.scenarios.maneuvers import _base
from gripwatch.scenarios.road import Road
from gripwatch.simulation import run_scenario, simulate, tire_coefficients
from gripwatch.tire import load_tire
from gripwatch.wheels import WHEEL_NAMES

FZ = [f"true_fz_{w}" for w in WHEEL_NAMES]


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


def test_static_loads_sum_to_weight_and_split_by_axle_distances(vehicle):
    scenario = _base("rest", 3.0, 0.0, Road.uniform(0.8), "standing still")
    frame = run_scenario(scenario, vehicle)
    fz = frame[FZ].to_numpy()
    weight = vehicle.mass.total * GRAVITY
    assert np.all(np.abs(fz.sum(axis=1) - weight) < 1e-3 * weight)
    g = vehicle.geometry
    front = fz[-1, :2].sum() / fz[-1].sum()
    assert front == pytest.approx(g.cg_to_rear_axle / g.wheelbase, rel=1e-3)
    # The car stays at rest.
    assert np.abs(frame["true_vx"]).max() < 1e-6
    assert np.abs(frame["true_roll"]).max() < 1e-9
    assert np.abs(frame["true_x"]).max() < 1e-6


def _steady_yaw_rate(vehicle, angle, speed):
    frame = simulate("step-steer", mu=1.0, vehicle=vehicle, noise=False, angle=angle,
                     speed=speed, hold=6.0)
    tail = frame["t"] > frame["t"].iloc[-1] - 1.0
    return frame.loc[tail, "true_yaw_rate"].mean(), frame.loc[tail, "true_ay"].mean()


def test_steady_cornering_matches_the_linear_bicycle_model(vehicle):
    speed = 80 / 3.6
    angle = math.radians(0.3)
    r_left, ay = _steady_yaw_rate(vehicle, angle, speed)
    r_right, _ = _steady_yaw_rate(vehicle, -angle, speed)
    assert 0.3 < ay < 1.5  # low lateral acceleration: the linear range
    gain = 0.5 * (r_left - r_right) / angle  # mirrored runs cancel the tire's ply steer
    # Bicycle model (Gillespie 1992, eq. 6-16): r/delta = V / (L + K V^2),
    # K = (m / L) (L_r / C_f - L_f / C_r), axle cornering stiffness from the tire's own slope.
    tire = load_tire(vehicle.tire.property_file)
    fz = static_wheel_loads(vehicle)
    c_front = 2 * abs(tire.slip_stiffnesses(fz[0])[1])
    c_rear = 2 * abs(tire.slip_stiffnesses(fz[2])[1])
    g = vehicle.geometry
    k = vehicle.mass.total / g.wheelbase * (g.cg_to_rear_axle / c_front
                                            - g.cg_to_front_axle / c_rear)
    expected = speed / (g.wheelbase + k * speed**2)
    assert gain == pytest.approx(expected, rel=0.03)


def test_left_turn_rolls_the_body_right(vehicle):
    frame = simulate("step-steer", mu=1.0, vehicle=vehicle, noise=False,
                     angle=math.radians(2.0))
    end = frame.iloc[-1]
    assert end["true_yaw_rate"] > 0 and end["true_ay"] > 0
    assert end["true_roll"] > 0.01  # right side down
    assert end["true_fz_fr"] > end["true_fz_fl"] and end["true_fz_rr"] > end["true_fz_rl"]


def test_braking_pitches_the_nose_down(vehicle):
    frame = simulate("brake", mu=0.8, vehicle=vehicle, noise=False)
    braking = (frame["true_ax"] < -4.0) & (frame["t"] > 2.0) & (frame["t"] < 4.5)
    assert braking.sum() > 100
    assert (frame.loc[braking, "true_pitch"] > 0.005).all()
    assert (frame.loc[braking, "true_fz_fl"] > static_wheel_loads(vehicle)[0] * 1.1).all()


def test_mirrored_steering_gives_mirrored_results(vehicle):
    from gripwatch.scenarios.maneuvers import sine_dwell

    left = sine_dwell(Road.uniform(0.8), amplitude=math.radians(4.0))
    right = dataclasses.replace(left, steer=-left.steer)
    a = run_scenario(left, vehicle)
    b = run_scenario(right, vehicle)
    scale = {"true_vy": 1.0, "true_yaw_rate": 1.0, "true_roll": 0.1, "true_fz_fl": 1e4}
    for col, sign in [("true_vy", -1), ("true_yaw_rate", -1), ("true_roll", -1),
                      ("true_vx", 1), ("true_pitch", 1)]:
        err = np.abs(a[col].to_numpy() - sign * b[col].to_numpy()).max()
        assert err < 1e-9 * scale.get(col, 30.0), col
    for l_w, r_w in [("fl", "fr"), ("rl", "rr")]:
        assert np.abs(a[f"true_fz_{l_w}"] - b[f"true_fz_{r_w}"]).max() < 1e-6
        assert np.abs(a[f"true_fy_{l_w}"] + b[f"true_fy_{r_w}"]).max() < 1e-6


def _symmetric_vehicle(vehicle):
    """Equal axles, pitch inertia m_b a^2 and roll inertia m_b (t/2)^2: corners decouple."""
    half = 1.5
    m_u = 85.0
    sprung = vehicle.mass.sprung
    return vehicle.replace(
        mass={"total": sprung + 4 * m_u, "unsprung_front": m_u, "unsprung_rear": m_u},
        geometry={"cg_to_front_axle": half, "cg_to_rear_axle": half,
                  "track_width_rear": vehicle.geometry.track_width_front,
                  "cg_height_front": 1e-6, "cg_height_rear": 1e-6},
        inertia={"pitch": sprung * half**2,
                 "roll": sprung * (0.5 * vehicle.geometry.track_width_front) ** 2},
        suspension={"stiffness_rear": vehicle.suspension.stiffness_front,
                    "damping_front": 1e-6, "damping_rear": 1e-6},
    )


def test_quarter_car_heave_and_wheel_hop_frequencies(vehicle):
    car = _symmetric_vehicle(vehicle)
    vp, wp = pack_vehicle(car, tire_vertical_damping=0.0)
    tires = tire_coefficients(car)
    road = Road.uniform(0.8).pack()
    x0 = initial_state(car, 0.0, tires)
    u = np.zeros(N_INPUTS)
    aux = np.zeros((N_AUX, 4))
    vertical = [S.HEAVE, S.HEAVE_RATE, S.PITCH, S.PITCH_RATE, S.ROLL, S.ROLL_RATE,
                *range(S.WHEEL_Z_FL, S.WHEEL_VZ_RR + 1)]
    jac = np.zeros((len(vertical), len(vertical)))
    eps = 1e-7
    for j, col in enumerate(vertical):
        step = np.zeros_like(x0)
        step[col] = eps
        d = (rhs(x0 + step, u, vp, wp, tires, road, aux)
             - rhs(x0 - step, u, vp, wp, tires, road, aux)) / (2 * eps)
        jac[:, j] = d[vertical]
    freqs = np.sort(np.abs(np.linalg.eigvals(jac).imag)) / (2 * math.pi)
    # Quarter car (Gillespie 1992, sec. 5): m_s m_u w^4 - (m_s (k + k_t) + m_u k) w^2 + k k_t = 0
    m_s = car.mass.sprung / 4
    m_u = car.mass.unsprung_front
    k = car.suspension.stiffness_front
    k_t = car.tire.vertical_stiffness
    roots = np.roots([m_s * m_u, -(m_s * (k + k_t) + m_u * k), k * k_t])
    heave, hop = np.sqrt(np.sort(roots)) / (2 * math.pi)
    assert np.min(np.abs(freqs - heave)) / heave < 0.02
    assert np.min(np.abs(freqs - hop)) / hop < 0.02
    assert 1.0 < heave < 2.0 and 8.0 < hop < 12.0


def test_halving_the_step_changes_a_sine_dwell_by_less_than_0_1_percent(vehicle):
    from gripwatch.scenarios.maneuvers import sine_dwell

    scenario = sine_dwell(Road.uniform(0.8), amplitude=math.radians(6.0))
    coarse = run_scenario(scenario, vehicle, dt=0.001)
    fine = run_scenario(scenario, vehicle, dt=0.0005)
    states = ["true_x", "true_y", "true_vx", "true_vy", "true_yaw_rate", "true_heave",
              "true_roll", "true_pitch", *[f"true_omega_{w}" for w in WHEEL_NAMES]]
    for col in states:
        a = coarse[col].to_numpy()
        b = fine[col].to_numpy()
        scale = np.ptp(b) if np.ptp(b) > 0 else 1.0
        assert np.abs(a - b).max() < 1e-3 * max(scale, np.abs(b).max() * 0.01), col


def test_ramp_steer_on_mu_0_3_saturates_near_0_3_g(vehicle):
    frame = simulate("ramp-steer", mu=0.3, vehicle=vehicle, noise=False)
    ay = frame["true_ay"].to_numpy() / GRAVITY
    assert 0.27 < ay.max() < 0.32
    late = frame["t"].to_numpy() > 10.0
    assert ay[late].max() < 0.31  # levels off: more steer brings no more grip


def test_j_turn_at_high_mu_lifts_the_inner_wheels(vehicle):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frame = simulate("j-turn", mu=1.0, vehicle=vehicle, noise=False)
    inner = frame[["true_fz_fl", "true_fz_rl"]].to_numpy()
    assert (inner <= 0.0).any()
    assert (frame[FZ].to_numpy() >= 0.0).all()  # a normal force never pulls
    lifted = inner[:, 1] <= 0.0
    # A lifted wheel makes no force.
    assert np.all(frame.loc[lifted, "true_fx_rl"] == 0.0)
    assert np.all(frame.loc[lifted, "true_fy_rl"] == 0.0)


def test_brake_never_spins_a_wheel_backwards(vehicle):
    t = np.arange(0, 601) * 0.01
    n = t.size
    brake = np.zeros((n, 4))
    brake[t >= 0.5] = [2500.0, 2500.0, 1500.0, 1500.0]
    scenario = _base("hard-stop", 6.0, 10.0, Road.uniform(0.8), "locked wheels to a stop",
                     long_mode=np.full(n, float(LongMode.TORQUE)), brake_torque=brake)
    frame = run_scenario(scenario, vehicle)
    omega = frame[[f"true_omega_{w}" for w in WHEEL_NAMES]].to_numpy()
    assert omega.min() > -1e-6
    assert frame["true_vx"].iloc[-1] < 0.5  # the car has stopped (creeping at most)


def test_the_log_has_every_spec_column_and_noise_is_seeded(vehicle):
    a = simulate("step-steer", mu=0.8, vehicle=vehicle, seed=3)
    b = simulate("step-steer", mu=0.8, vehicle=vehicle, seed=3)
    c = simulate("step-steer", mu=0.8, vehicle=vehicle, seed=4)
    required = ["t", "steer", "speed", "yaw_rate", "ax", "ay"]
    per_wheel = ["omega", "drive_torque", "brake_torque", "true_omega", "true_radius",
                 "true_fx", "true_fy", "true_fz", "true_mu"]
    truth = ["true_vx", "true_vy", "true_roll", "true_pitch"]
    for col in required + truth + [f"{p}_{w}" for p in per_wheel for w in WHEEL_NAMES]:
        assert col in a.columns, col
    assert a.equals(b)
    assert not np.allclose(a["yaw_rate"], c["yaw_rate"])
    assert np.allclose(a["true_yaw_rate"], c["true_yaw_rate"])
    noise = (a["yaw_rate"] - a["true_yaw_rate"]).std()
    assert 0.0005 < noise < 0.01
    assert np.all(np.diff(a["t"]) > 0)
    assert a["true_mu_fl"].iloc[0] == pytest.approx(0.8)


def test_rolling_radius_follows_the_load(vehicle):
    frame = simulate("step-steer", mu=1.0, vehicle=vehicle, noise=False,
                     angle=math.radians(2.0))
    end = frame.iloc[-1]
    assert end["true_fz_fr"] > end["true_fz_fl"]
    assert end["true_radius_fr"] < end["true_radius_fl"] < vehicle.tire.unloaded_radius


def test_aux_forces_match_the_log(vehicle):
    vp, wp = pack_vehicle(vehicle)
    tires = tire_coefficients(vehicle)
    x = initial_state(vehicle, 20.0, tires)
    aux = np.zeros((N_AUX, 4))
    rhs(x, np.zeros(N_INPUTS), vp, wp, tires, Road.uniform(0.8).pack(), aux)
    assert aux[A.FZ].sum() == pytest.approx(vehicle.mass.total * GRAVITY, rel=1e-9)


def test_steady_cornering_load_transfer_matches_the_moment_balance(vehicle):
    # Whole-car moment about the ground centre line in steady cornering (Gillespie 1992,
    # ch. 6): (sum Fz_right - sum Fz_left) t / 2 = (m_b H_b + m_u R_l) a_y + m_b g h sin(roll).
    frame = simulate("step-steer", mu=1.0, vehicle=vehicle, noise=False,
                     angle=math.radians(1.5), hold=6.0)
    end = frame.iloc[-1]
    g = vehicle.geometry
    fz = static_wheel_loads(vehicle)
    loaded_radius = vehicle.tire.unloaded_radius - fz.mean() / vehicle.tire.vertical_stiffness
    m_b = vehicle.mass.sprung
    m_u = 2 * (vehicle.mass.unsprung_front + vehicle.mass.unsprung_rear)
    h = g.cg_height_front
    moment = ((m_b * (h + loaded_radius) + m_u * loaded_radius) * end["true_ay"]
              + m_b * GRAVITY * h * math.sin(end["true_roll"]))
    transfer = 0.5 * ((end["true_fz_fr"] + end["true_fz_rr"]) - (end["true_fz_fl"]
                                                                  + end["true_fz_rl"]))
    assert end["true_ay"] > 3.0
    assert transfer == pytest.approx(moment / g.track_width_front, rel=0.01)


def test_a_grade_takes_m_g_sin_theta_and_shifts_load_to_the_rear(vehicle):
    """Cruising up a 4 % grade: the tires push m g sin(theta) more (plus m times the small
    difference in acceleration), the accelerometer (gravity removed, as the spec has it)
    reads no more than that acceleration, and the load moves to the rear axle as the
    whole-car pitch moment balance says (as for cornering: Gillespie 1992, ch. 6)."""
    from gripwatch.model.params import GRAVITY

    runs = {}
    for grade in (0.0, 0.04):
        frame = simulate("brake", mu=0.8, vehicle=vehicle, noise=False, start=8.0,
                         road=Road.uniform(0.8).with_grade(grade))
        cruise = (frame["t"] > 5.0) & (frame["t"] < 8.0)
        runs[grade] = {
            "fx": sum(frame[f"true_fx_{w}"] for w in WHEEL_NAMES)[cruise].mean(),
            "ax": frame["true_ax"][cruise].mean(),
            "ax_log": frame["ax"][cruise].mean(),
            "rear": (frame["true_fz_rl"] + frame["true_fz_rr"])[cruise].mean(),
            "pitch": frame["true_pitch"][cruise].mean(),
        }
    flat, up = runs[0.0], runs[0.04]
    m = vehicle.mass.total
    weight_along = m * GRAVITY * 0.04 / math.sqrt(1.0 + 0.04**2)
    expected = weight_along + m * (up["ax"] - flat["ax"])
    assert up["fx"] - flat["fx"] == pytest.approx(expected, rel=0.01)
    assert abs(up["ax_log"] - up["ax"]) < 1e-9  # no gravity in the logged acceleration
    # (sum Fz_rear - its flat value) L = (m_b H_b + m_u R_l) a - m_b g h d(sin pitch), with
    # a the extra tire force per unit mass (gravity and inertia act together at the CGs)
    fz = static_wheel_loads(vehicle)
    loaded_radius = vehicle.tire.unloaded_radius - fz.mean() / vehicle.tire.vertical_stiffness
    m_b = vehicle.mass.sprung
    m_u = 2 * (vehicle.mass.unsprung_front + vehicle.mass.unsprung_rear)
    h = vehicle.geometry.cg_height_front
    a = (up["fx"] - flat["fx"]) / m
    moment = ((m_b * (h + loaded_radius) + m_u * loaded_radius) * a
              - m_b * GRAVITY * h * (math.sin(up["pitch"]) - math.sin(flat["pitch"])))
    assert up["pitch"] < flat["pitch"]  # nose up
    assert up["rear"] - flat["rear"] == pytest.approx(moment / vehicle.geometry.wheelbase,
                                                      rel=0.01)


def test_turning_on_a_grade_sees_gravity_across_the_car(vehicle):
    """Heading across the slope (yaw 90 deg from uphill), gravity's share along the road is
    lateral: a car going straight needs m g sin(theta) of lateral tire force."""
    from gripwatch.model.dynamics import pack_vehicle, rhs

    vp, wp = pack_vehicle(vehicle)
    tires = tire_coefficients(vehicle)
    aux = np.zeros((N_AUX, 4))
    x = np.zeros(len(S))
    x[S.VX] = 20.0
    x[S.YAW] = math.pi / 2
    for i in range(4):
        x[S.OMEGA_FL + i] = 20.0 / vehicle.tire.unloaded_radius
    u = np.zeros(N_INPUTS)
    flat = rhs(x, u, vp, wp, tires, Road.uniform(0.8).pack(), aux)
    slope = rhs(x, u, vp, wp, tires, Road.uniform(0.8).with_grade(0.04).pack(), aux)
    from gripwatch.model.params import GRAVITY

    g_along = GRAVITY * 0.04 / math.sqrt(1.0 + 0.04**2)
    # facing +Y, the downhill (-X) direction is the car's right: it is pushed to -y
    assert slope[S.VY] - flat[S.VY] == pytest.approx(g_along, rel=1e-9)
    assert slope[S.VX] - flat[S.VX] == pytest.approx(0.0, abs=1e-9)


def test_each_axles_longitudinal_force_pitches_the_body_about_its_own_cg_height(vehicle):
    """Newton-Euler about the sprung CG: a wheel's longitudinal ground force has the arm of
    the CG's height above the ground at that corner, h_i + R_i, less the unsprung mass's
    own inertia (acting at the wheel centres). With h_f != h_r each axle its own."""
    from gripwatch.model.dynamics import VP, state_with_aux

    car = vehicle.replace(geometry={"cg_height_front": 0.45, "cg_height_rear": 0.62})
    vp, wp = pack_vehicle(car)
    tires = tire_coefficients(car)
    road = Road.uniform(0.8).pack()
    u = np.zeros(N_INPUTS)
    base = initial_state(car, 20.0, tires)
    xdot0, aux0 = state_with_aux(base, u, vp, wp, tires, road)
    r0, k_t = car.tire.unloaded_radius, car.tire.vertical_stiffness
    m = car.mass
    unsprung_arm = 2 * (m.unsprung_front * 0.45 + m.unsprung_rear * 0.62)
    for wheel, height in ((0, 0.45), (2, 0.62)):
        x = base.copy()
        x[S.SLIP_X_FL + wheel] = -0.03  # 3 % brake slip (the tire's relaxed slip state)
        xdot, aux = state_with_aux(x, u, vp, wp, tires, road)
        d_fx = aux[A.FX, wheel] - aux0[A.FX, wheel]
        assert d_fx < -1000.0
        d_moment = (xdot[S.PITCH_RATE] - xdot0[S.PITCH_RATE]) * vp[VP.PITCH_INERTIA]
        arm = height + r0 - aux[A.FZ, wheel] / k_t
        expected = -arm * d_fx + d_fx / m.total * unsprung_arm
        assert d_moment == pytest.approx(expected, rel=1e-6), wheel
        assert d_moment > 0.0  # braking dives the nose at either axle
