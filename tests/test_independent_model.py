"""The estimator on a car it was not built around: the CommonRoad multi-body model.

``validation/independent_model.py`` writes sensor logs from the CommonRoad vehicle models'
multi-body model (parameter set 2, PAC2002-style tires). These tests check first that it is
the model behind the team's reference logs (replaying their inputs gives their truth), then
that the estimator holds the issue's targets on a maneuver the reference logs do not have.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("vehiclemodels")

from gripwatch.estimation import estimate  # noqa: E402
from gripwatch.estimation.metrics import estimation_metrics  # noqa: E402
from gripwatch.model.params import load_vehicle  # noqa: E402
from gripwatch.wheels import WHEEL_NAMES  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT.parent / "shared" / "data" / "reference-logs"


def _load_generator():
    spec = importlib.util.spec_from_file_location(
        "independent_model", ROOT / "validation" / "independent_model.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["independent_model"] = module
    spec.loader.exec_module(module)
    return module


im = _load_generator()


def _reference_vehicle():
    path = REFERENCE / "ramp-steer-mu0.3" / "vehicle.toml"
    if not path.is_file():
        pytest.skip(f"reference logs not found at {REFERENCE}")
    return load_vehicle(path)


def test_replaying_the_reference_ramp_steer_gives_its_truth():
    """The reference log's own steering and drive torque, 12 s of it, through the generator."""
    _reference_vehicle()
    ref = pd.read_csv(REFERENCE / "ramp-steer-mu0.3" / "log.csv")
    ref = ref[ref["t"] <= 12.0].reset_index(drop=True)
    p = im.parameters(0.3)
    t = ref["t"].to_numpy()
    steer = ref["steer"].to_numpy()
    # the model's drive torque m R a goes half to each rear wheel (T_se = 0)
    accel = 2.0 * ref["drive_torque_rl"].to_numpy() / (p.m * p.R_w)
    maneuver = im.Maneuver("replay", 12.0, lambda s: float(np.interp(s, t, steer)),
                           accel=lambda s: float(np.interp(s, t, accel)))
    log = im.simulate_log(maneuver, 0.3, seed=0)
    late = ref["t"].to_numpy() > 6.0
    assert np.abs(log["true_vy"] - ref["true_vy"])[late].max() < 0.02
    for w in WHEEL_NAMES:
        fz = ref[f"true_fz_{w}"]
        assert (np.abs(log[f"true_fz_{w}"] - fz) / fz)[late].max() < 0.01, w
        fy = ref[f"true_fy_{w}"]
        assert (np.abs(log[f"true_fy_{w}"] - fy)[late] / fy[late].abs().max()).max() < 0.03, w
        # ISO wheel naming: the outer (right) wheels of this left turn carry more load
    assert (log["true_fz_fr"][late] > log["true_fz_fl"][late]).all()
    assert (log["true_roll"][late] > 0).all()  # a left turn rolls the body right side down


def test_replaying_the_reference_braking_gives_its_truth():
    """The reference braking's own torques through the generator: the model's brake split
    (66 % front) and ISO pitch (nose down positive under braking) as the log has them."""
    _reference_vehicle()
    ref = pd.read_csv(REFERENCE / "brake-mu0.8" / "log.csv")
    ref = ref[ref["t"] <= 4.5].reset_index(drop=True)
    p = im.parameters(float(ref["true_mu_fl"].iloc[0]))
    t = ref["t"].to_numpy()
    # the model's brake torque m R |a| goes T_sb / 2 to each front wheel
    accel = (2.0 * ref["drive_torque_rl"] - ref["brake_torque_fl"] / (0.5 * p.T_sb)).to_numpy()
    accel = accel / (p.m * p.R_w)
    maneuver = im.Maneuver("replay", 4.5, lambda s: 0.0,
                           accel=lambda s: float(np.interp(s, t, accel)))
    log = im.simulate_log(maneuver, float(ref["true_mu_fl"].iloc[0]), seed=0)
    braking = ref["brake_torque_fl"].to_numpy() > 100.0
    steady = braking & (ref["t"].to_numpy() > 3.0)
    assert steady.sum() > 100
    for w in WHEEL_NAMES:
        for q in ("fx", "fz"):
            truth = ref[f"true_{q}_{w}"].to_numpy()
            mine = log[f"true_{q}_{w}"].to_numpy()
            scale = np.abs(truth).max()
            # the pitch transient of the brake onset within 2 %, the steady braking 0.5 %
            assert np.max(np.abs(mine - truth)[braking]) < 0.02 * scale, (w, q)
            assert np.max(np.abs(mine - truth)[steady]) < 0.005 * scale, (w, q)
    assert (log["true_pitch"].to_numpy()[braking][-50:] > 0.02).all()
    np.testing.assert_allclose(log["brake_torque_fl"].to_numpy()[braking],
                               ref["brake_torque_fl"].to_numpy()[braking], rtol=1e-6)


def test_the_tire_forces_balance_the_wheel_spin():
    """The truth Fx the generator recomputes is the model's: eq. (7) of any wheel model,
    I_w omega' = T - R Fx, holds on the logged truth to the RK4 step's accuracy."""
    maneuver = im.maneuvers(0.8)["brake-turn"]
    log = im.simulate_log(maneuver, 0.8, seed=0)
    p = im.parameters(0.8)
    dt = log["t"].diff().to_numpy()[1:]
    for w in WHEEL_NAMES:
        omega = log[f"true_omega_{w}"].to_numpy()
        domega = np.diff(omega) / dt
        torque = (log[f"drive_torque_{w}"] - np.sign(omega) * log[f"brake_torque_{w}"]).to_numpy()
        fx = log[f"true_fx_{w}"].to_numpy()
        implied = 0.5 * (fx[1:] + fx[:-1])
        model = (0.5 * (torque[1:] + torque[:-1]) - p.I_y_w * domega) / p.R_w
        scale = np.abs(fx).max()
        assert np.percentile(np.abs(implied - model), 95) < 0.02 * scale, w


@pytest.fixture(scope="module")
def lane_change():
    """A double lane change on mu 0.8 (not among the reference logs) and its estimate
    (standard sensors, the reference logs' vehicle file)."""
    vehicle = _reference_vehicle()
    log = im.simulate_log(im.maneuvers(0.8)["lane-change"], 0.8, seed=3)
    return vehicle, log, estimate(log, vehicle).frame


def test_the_estimator_holds_its_targets_on_the_foreign_car_s_lane_change(lane_change):
    """States and forces within the issue's targets, the peak friction found within 0.1
    once the tires have probed it."""
    vehicle, log, est = lane_change
    q = estimation_metrics(log, est, vehicle)["quantities"]
    assert q["vx"]["rmse"] <= 0.1
    assert math.degrees(q["sideslip"]["rmse"]) <= 0.5
    assert math.degrees(q["roll"]["rmse"]) <= 0.3
    for w in WHEEL_NAMES:
        assert q[f"fx_{w}"]["rmse_pct"] <= 5.0, w
        assert q[f"fz_{w}"]["rmse_pct"] <= 5.0, w
    for axle in ("front", "rear"):
        assert q[f"fy_{axle}"]["rmse_pct"] <= 5.0, axle
    last = est.iloc[-1]
    for w in WHEEL_NAMES:
        assert abs(last[f"mu_{w}"] - 0.8) < 0.1, w
        assert abs(last[f"mu_{w}"] - 0.8) < 2.0 * last[f"mu_{w}_std"] + 0.02, w


def test_the_filter_learns_the_foreign_tires_cornering_stiffness(lane_change):
    """This car's tires have 21.9 /rad of cornering stiffness per unit load (its PKY1, no
    load dependence), the filter's generic prior 14: the stiffness state moves at least half
    the way in the lane change; in a step steer (mu 0.5) the sideslip is better for it than
    with the stiffness held at the prior (0.099 against 0.140 deg RMSE on this version;
    0.024 against 0.054 when the stiffness state came, before the steer's relaxation and
    offset and the wider gyro prior; in the independent ramp steers then 0.21 against 0.41
    and 0.28 against 0.66)."""
    from gripwatch.estimation.ekf import FilterTuning
    from gripwatch.estimation.estimator import EstimatorTuning

    vehicle, log, est = lane_change
    true_stiffness = -im.parameters(0.8).tire.p_ky1
    learnt = est["cornering_stiffness"].iloc[-1]
    assert abs(learnt - true_stiffness) < 0.5 * abs(14.0 - true_stiffness), learnt
    ft = FilterTuning()
    held = FilterTuning(q={**ft.q, "cornering_stiffness": 1e-12},
                        p0={**ft.p0, "cornering_stiffness": 1e-6})
    step = im.simulate_log(im.maneuvers(0.5)["step-steer"], 0.5, seed=3)
    est_learnt = estimate(step, vehicle).frame
    est_held = estimate(step, vehicle, tuning=EstimatorTuning(filter=held)).frame
    assert (est_held["cornering_stiffness"] - 14.0).abs().max() < 1e-3
    beta_true = np.arctan2(step["true_vy"], step["true_vx"])

    def rmse(frame):
        return float(np.sqrt(np.mean((frame["sideslip"] - beta_true) ** 2)))

    assert rmse(est_learnt) < 0.8 * rmse(est_held), (rmse(est_learnt), rmse(est_held))


def test_the_slow_errors_keep_the_ramp_steer_s_peak_friction_honest():
    """In a quasi-static ramp steer the filter's sideslip is too large while the tires are
    linear (its accelerometer bias and cornering stiffness trade against each other until
    the turn settles), by as much as its own variance says, and correct at the limit; the
    inner wheels' friction in use carries the load transfer's and the split's model errors.
    Counted as white noise (slip) and noise of 0.3 s (force) those errors made a curve that
    bends too little, and the peak friction read 1.14-1.16 on this mu 1.0 road, its 2-sigma
    band covering the truth 0.66 of the time and within 0.1 of it 0.15. Carried as slow
    errors of each fit, the slip's (``slip_scale_time``) or the force's
    (``force_bias_time``), the band covers it (measured 0.99-1.00 with either) and the
    estimate is within 0.1 for 0.57 (slip), 0.68 (force) and 0.82 (both, the default)."""
    from gripwatch.estimation.estimator import EstimatorTuning
    from gripwatch.estimation.peak_friction import PeakFrictionTuning

    vehicle = _reference_vehicle()
    log = im.simulate_log(im.maneuvers(1.0)["ramp-steer"], 1.0, seed=3)

    def scores(**peak_tuning):
        tuning = EstimatorTuning(peak=PeakFrictionTuning(**peak_tuning))
        est = estimate(log, vehicle, tuning=tuning).frame
        peak = estimation_metrics(log, est, vehicle)["peak_mu"]
        assert all(peak[w]["window_s"] > 5.0 for w in WHEEL_NAMES)
        return (np.mean([peak[w]["coverage_2sigma"] for w in WHEEL_NAMES]),
                np.mean([peak[w]["time_in_band"] for w in WHEEL_NAMES]))

    cover, in_band = scores()
    assert cover >= 0.9 and in_band >= 0.7
    for one_state in ({"slip_scale_time": 0.0}, {"force_bias_time": 0.0}):
        cover_one, in_band_one = scores(**one_state)
        assert cover_one >= 0.9 and in_band_one >= 0.45, one_state
    cover_white, in_band_white = scores(slip_scale_time=0.0, force_bias_time=0.0)
    assert cover_white < 0.8 and in_band_white < 0.3
