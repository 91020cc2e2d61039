"""Maneuvers, roads and user inputs: each does what its standard or its docstring says."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from gripwatch.model.dynamics import GRAVITY
from gripwatch.model.params import load_vehicle
from gripwatch.scenarios.maneuvers import MANEUVERS, sine_dwell
from gripwatch.scenarios.road import Road, road_height, road_mu
from gripwatch.scenarios.user import ScenarioFileError, scenario_from_table
from gripwatch.simulation import simulate, steer_at_0_3g
from gripwatch.wheels import WHEEL_NAMES


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


@pytest.mark.parametrize("name", [m for m in MANEUVERS if m != "benign"])
def test_every_maneuver_runs_and_logs_finite_values(name, vehicle):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        frame = simulate(name, mu=0.8, vehicle=vehicle, seed=1)
    assert len(frame) > 100
    assert np.isfinite(frame.select_dtypes("number").to_numpy()).all()
    assert (frame[[f"true_fz_{w}" for w in WHEEL_NAMES]].to_numpy() >= 0).all()


def test_start_stop_pulls_away_from_rest_and_stops(vehicle):
    frame = simulate("start-stop", mu=0.8, vehicle=vehicle, noise=False)
    vx = frame["true_vx"].to_numpy()
    t = frame["t"].to_numpy()
    assert abs(vx[0]) < 1e-6 and abs(vx[-1]) < 0.05  # a log that begins and ends at rest
    assert vx.max() == pytest.approx(50 / 3.6, abs=0.3)
    # two pull-aways: the speed leaves rest twice
    moving = vx > 1.0
    assert np.count_nonzero(np.diff(moving.astype(int)) == 1) == 2
    # town driving: at most 2.5 m/s^2 of braking and 2 of acceleration (with the speed
    # controller's overshoot), a gentle curve
    ax = np.gradient(vx, t)
    assert -2.8 < ax.min() < -2.2 and 1.8 < ax.max() < 2.3
    assert np.abs(frame["true_ay"]).max() < 2.0


def test_road_friction_layouts():
    road = Road.split_mu(mu_left=0.9, mu_right=0.2).pack()
    assert road_mu(10.0, 0.5, road) == 0.9 and road_mu(10.0, -0.5, road) == 0.2
    step = Road.mu_step(0.8, 0.3, step_x=50.0).pack()
    assert road_mu(49.9, 0.0, step) == 0.8 and road_mu(50.1, 0.0, step) == 0.3
    bump = Road.uniform(0.8).with_bump(10.0, 2.0, 0.05).pack()
    assert road_height(9.0, bump) == (0.0, 0.0)
    height, slope = road_height(11.0, bump)
    assert height == pytest.approx(0.05) and slope == pytest.approx(0.0, abs=1e-12)
    h1, _ = road_height(10.5, bump)
    h2, _ = road_height(10.5 + 1e-6, bump)
    assert road_height(10.5, bump)[1] == pytest.approx((h2 - h1) / 1e-6, rel=1e-4)


def test_split_mu_braking_yaws_towards_the_high_friction_side(vehicle):
    frame = simulate("split-brake", mu=0.9, vehicle=vehicle, noise=False)
    braking = (frame["t"] > 1.3) & (frame["t"] < 1.8)
    assert (frame.loc[braking, "true_mu_fl"] == 0.9).all()
    assert (frame.loc[braking, "true_mu_fr"] == 0.2).all()
    # More braking force on the left: the car yaws left (positive yaw rate).
    assert frame.loc[braking, "true_yaw"].iloc[-1] > 0.01
    assert -frame.loc[braking, "true_fx_fl"].mean() > -frame.loc[braking, "true_fx_fr"].mean()


def test_a_mu_step_along_the_road_shows_in_the_log(vehicle):
    road = Road.mu_step(0.8, 0.3, step_x=60.0)
    frame = simulate("step-steer", vehicle=vehicle, noise=False, road=road)
    before = frame["true_x"] < 55.0
    after = frame["true_x"] > 65.0
    assert (frame.loc[before, "true_mu_rl"] == 0.8).all()
    assert (frame.loc[after, "true_mu_rl"] == 0.3).all()


def test_a_bump_lifts_the_body(vehicle):
    road = Road.uniform(0.8).with_bump(x=30.0, length=3.0, height=0.06)
    frame = simulate("step-steer", vehicle=vehicle, noise=False, road=road, angle=0.0)
    assert frame["true_heave"].max() > 0.01
    assert frame["true_fz_fl"].max() > 1.2 * frame["true_fz_fl"].iloc[0]


def test_sine_dwell_follows_fmvss_126(vehicle):
    delta = steer_at_0_3g(vehicle)
    # The linear range: a few tenths of a degree of road-wheel angle per 0.1 g.
    assert math.radians(0.5) < delta < math.radians(3.0)
    scenario = sine_dwell(Road.uniform(0.8), steer_at_0_3g=delta, scale=5.0)
    t = scenario.times - 1.0
    amplitude = 5.0 * delta
    period = 1 / 0.7
    assert scenario.steer[np.argmin(np.abs(t - period / 4))] == pytest.approx(amplitude, rel=1e-3)
    dwell = (t > 0.75 * period + 0.01) & (t < 0.75 * period + 0.49)
    assert np.allclose(scenario.steer[dwell], -amplitude)
    assert np.all(scenario.steer[t > period + 0.5 + 0.01] == 0.0)


def test_lane_change_follows_the_iso_3888_2_path(vehicle):
    frame = simulate("lane-change", mu=1.0, vehicle=vehicle, noise=False, speed=60 / 3.6)
    x = frame["true_x"].to_numpy()
    y = frame["true_y"].to_numpy()
    # Lane 3 of the course (x0 40 m + 25.5 .. 36.5 m): the car is over 2.5 m to the left.
    in_lane_3 = (x > 40 + 27.0) & (x < 40 + 35.0)
    assert y[in_lane_3].min() > 2.5
    # Back in lane 5 at the end, heading straight.
    assert abs(y[x > 40 + 61 + 15].mean()) < 0.6


def test_straight_braking_reaches_the_asked_deceleration(vehicle):
    frame = simulate("brake", mu=0.8, vehicle=vehicle, noise=False, deceleration=5.0)
    mid = (frame["t"] > 2.0) & (frame["t"] < 4.0)
    assert frame.loc[mid, "true_ax"].mean() == pytest.approx(-5.0, abs=0.3)


def test_benign_drive_stays_gentle(vehicle):
    frame = simulate("benign", mu=0.8, vehicle=vehicle, noise=False)
    assert frame["t"].iloc[-1] >= 599.0
    assert np.abs(frame["true_ay"]).max() < 2.5
    assert np.abs(frame["true_ax"]).max() < 1.5
    assert frame["true_vx"].min() > 15.0


def test_an_input_table_replays(vehicle):
    original = simulate("step-steer", mu=0.8, vehicle=vehicle, noise=False)
    replay = simulate(scenario_from_table(original[["t", "steer", "true_vx"]]
                                          .rename(columns={"true_vx": "speed"})),
                      vehicle=vehicle, noise=False)
    late = replay["t"] > 3.0
    assert replay.loc[late, "true_yaw_rate"].mean() == pytest.approx(
        original.loc[original["t"] > 3.0, "true_yaw_rate"].mean(), rel=0.02)
    with pytest.raises(ScenarioFileError, match="speed"):
        scenario_from_table(original[["t", "steer"]])


def test_dugoff_tire_vehicle(vehicle, tmp_path):
    text = vehicle.source.read_text().replace('model = "magic-formula"', 'model = "dugoff"')
    text = text.replace("../tires/", str(vehicle.source.parent.parent / "tires") + "/")
    path = tmp_path / "dugoff.toml"
    path.write_text(text)
    car = load_vehicle(path)
    frame = simulate("ramp-steer", mu=0.5, vehicle=car, noise=False, duration=15.0)
    ay = frame["true_ay"].to_numpy() / GRAVITY
    assert 0.42 < ay.max() < 0.53


def test_the_drivers_path_interpolation_is_numpys():
    """The driver interpolates its path without numba's np.interp (which allocates per call):
    the same values, ends held, of repeated x the last point's, NaN for NaN."""
    from gripwatch.scenarios.driver import _interp

    rng = np.random.default_rng(3)
    xp = np.sort(rng.uniform(0.0, 100.0, 60))
    fp = rng.normal(size=60)
    for xq in np.concatenate([rng.uniform(-10.0, 110.0, 500), xp]):
        assert _interp(xq, xp, fp) == pytest.approx(np.interp(xq, xp, fp), abs=1e-12)
    xr = np.array([1.0, 1.0, 2.0, 2.0, 3.0])
    fr = np.array([5.0, 6.0, 7.0, 8.0, 9.0])
    for xq in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0):
        assert _interp(xq, xr, fr) == np.interp(xq, xr, fr)
    assert math.isnan(_interp(math.nan, xr, fr))
    assert _interp(math.nan, np.array([1.0]), np.array([4.0])) == 4.0


def test_a_path_that_cannot_be_followed_is_refused(vehicle):
    import dataclasses

    from gripwatch.simulation import SimulationError, build_scenario

    lane = build_scenario("lane-change", mu=0.8, vehicle=vehicle)
    bad_x = lane.path_x.copy()
    bad_x[10] = bad_x[9] - 1.0
    for path_x, path_y, words in ((bad_x, lane.path_y, "decreases at point 10"),
                                  (lane.path_x, lane.path_y[:-1], "must pair up"),
                                  (lane.path_x, lane.path_y * np.nan, "NaN")):
        with pytest.raises(SimulationError, match=words):
            simulate(dataclasses.replace(lane, path_x=path_x, path_y=path_y), vehicle=vehicle,
                     noise=False)
