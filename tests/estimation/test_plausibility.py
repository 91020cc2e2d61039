"""A sensor in the wrong unit or sign convention is named before the estimator runs on it."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from gripwatch.estimation import estimate
from gripwatch.estimation.plausibility import implausible_sensors
from gripwatch.model.params import load_vehicle
from gripwatch.simulation import perturbed_vehicle, simulate

NOMINAL = load_vehicle()
RADIUS = NOMINAL.tire.effective_rolling_radius or NOMINAL.tire.unloaded_radius
WHEELBASE = NOMINAL.geometry.wheelbase


def _log(maneuver, mu, seed=1):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate(maneuver, mu=mu, vehicle=perturbed_vehicle(NOMINAL), seed=seed)


@pytest.fixture(scope="module")
def turn():
    return _log("ramp-steer", 0.8)


@pytest.mark.parametrize("maneuver", ["ramp-steer", "sine-dwell", "lane-change", "brake",
                                      "brake-turn", "split-brake", "j-turn"])
@pytest.mark.parametrize("mu", [0.3, 1.0])
def test_a_cars_own_sensors_raise_nothing_even_at_the_limit(maneuver, mu):
    """Locked wheels, a plowing front axle and a car spinning on ice break the relations
    for part of a log; the checks' quantiles ride over them."""
    assert implausible_sensors(_log(maneuver, mu), RADIUS, WHEELBASE) == []


@pytest.mark.parametrize("column, factor, words", [
    ("omega_fl", 60 / (2 * math.pi), ["'omega_fl'", "rpm"]),
    ("speed", 3.6, ["'speed'", "km/h"]),
    ("ay", -1.0, ["'ay'", "y-right"]),
    ("yaw_rate", math.degrees(1.0), ["'yaw_rate'", "deg/s"]),
    ("steer", 15.0, ["'steer'", "steering-wheel angle"]),
    ("omega_fl", RADIUS, ["'omega_fl'", "rim speed in m/s"]),
])
def test_a_wrong_unit_or_sign_is_named(turn, column, factor, words):
    frame = turn.copy()
    frame[column] = frame[column] * factor
    notes = implausible_sensors(frame, RADIUS, WHEELBASE)
    assert len(notes) >= 1 and all(w in notes[0] for w in words), notes


def test_the_estimator_warns_with_the_file_and_the_column(turn):
    frame = turn.copy()
    frame["ay"] = -frame["ay"]
    with pytest.warns(UserWarning, match="columns 'ay' and 'yaw_rate'"):
        result = estimate(frame, NOMINAL)
    assert result.info["implausible"]
    assert np.isfinite(result.frame["vx"]).all()  # a warning, not a refusal


def test_a_stuck_sensor_is_named_with_its_span():
    from gripwatch.estimation.plausibility import stuck_sensors

    log = _log("lane-change", 0.8)
    assert stuck_sensors(log) == []
    stuck = log.copy()
    k = int(np.searchsorted(stuck["t"], 2.0))
    stuck.loc[k:, "yaw_rate"] = stuck.loc[k, "yaw_rate"]  # frozen from 2 s on
    notes = stuck_sensors(stuck)
    assert len(notes) == 1 and "'yaw_rate': holds" in notes[0] and "from t = 2" in notes[0]


@pytest.mark.parametrize("maneuver", ["ramp-steer", "lane-change", "brake", "benign"])
def test_no_sensor_of_a_moving_car_reads_as_stuck(maneuver):
    from gripwatch.estimation.plausibility import stuck_sensors

    assert stuck_sensors(_log(maneuver, 0.8)) == []


def test_a_locked_wheel_reading_zero_is_not_a_stuck_sensor():
    from gripwatch.estimation.plausibility import stuck_sensors

    log = _log("brake", 0.3)
    for w in ("fl", "fr", "rl", "rr"):  # an ABS sensor gives no pulse on a locked wheel
        log.loc[log[f"true_omega_{w}"] < 0.5, f"omega_{w}"] = 0.0
    assert (log["omega_fl"] == 0.0).sum() > 200
    assert stuck_sensors(log) == []


def test_wheel_speeds_as_a_rim_speed_in_kmh_are_named(turn):
    """3.6 R on every wheel: 1.31 on this car, inside what a slipping wheel may show alone."""
    frame = turn.copy()
    for w in ("fl", "fr", "rl", "rr"):
        frame[f"omega_{w}"] = frame[f"omega_{w}"] * 3.6 * RADIUS
    notes = implausible_sensors(frame, RADIUS, WHEELBASE)
    assert len(notes) == 4 and all("rim speed in km/h" in n for n in notes), notes
