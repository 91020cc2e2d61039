"""The whole estimator: API, streaming equals batch, uneven sample times, dropouts."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gripwatch.estimation import EstimateResult, Estimator, estimate, estimation_metrics
from gripwatch.io.columns import ESTIMATE_COLUMNS
from gripwatch.model.params import load_vehicle

# the team's shared data beside the repository (as in tests/conftest.py)
REFERENCE_LOGS = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "reference-logs"


@pytest.fixture(scope="module")
def ramp():
    """The first 8 s of the independent reference ramp-steer log, with its vehicle."""
    # (not ``from conftest import``: with several tests/*/conftest.py that name is ambiguous)
    folder = REFERENCE_LOGS / "ramp-steer-mu0.3"
    if not (folder / "log.csv").is_file():
        pytest.skip("reference log ramp-steer-mu0.3 not available")
    log, veh = folder / "log.csv", folder / "vehicle.toml"
    frame = pd.read_csv(log)
    return frame[frame["t"] < 8.0].reset_index(drop=True), load_vehicle(veh)


def test_estimate_log_has_every_spec_column(ramp):
    frame, vehicle = ramp
    result = estimate(frame, vehicle)
    assert isinstance(result, EstimateResult)
    missing = set(ESTIMATE_COLUMNS) - set(result.frame.columns)
    assert not missing
    assert len(result.frame) == len(frame)
    np.testing.assert_array_equal(result.frame["t"], frame["t"])
    assert np.isfinite(result.frame.drop(columns=["utilization_fl"]).to_numpy(float)).all()
    assert result.info["sensors"] == "standard"
    assert "omega_fl" in result.info["measurements_used"]
    assert result.dropouts["speed"] == 0


def test_paper_sensor_set_uses_four_measurements(ramp):
    frame, vehicle = ramp
    info = estimate(frame, vehicle, sensors="paper").info
    sensors = [m for m in info["measurements_used"] if "prior" not in m]
    assert sensors == ["speed", "yaw_rate", "ax", "ay"]
    assert any("longitudinal force" in note for note in info["unobservable"])


def test_accepts_path_and_sensor_log(ramp, tmp_path):
    from gripwatch.io import validate_frame

    frame, vehicle = ramp
    path = tmp_path / "log.csv"
    frame.iloc[:300].to_csv(path, index=False)
    a = estimate(path, vehicle).frame
    b = estimate(validate_frame(frame.iloc[:300]), vehicle).frame
    pd.testing.assert_frame_equal(a, b, rtol=1e-9, atol=1e-9)


def test_streaming_equals_batch(ramp):
    frame, vehicle = ramp
    frame = frame.iloc[:400].copy()
    frame.loc[50:60, "omega_fl"] = np.nan  # dropouts are coasted over the same way
    frame.loc[120, "yaw_rate"] = np.nan
    frame.loc[200:205, "brake_torque_fl"] = np.nan
    batch = estimate(frame, vehicle).frame
    est = Estimator(vehicle, columns=list(frame.columns))
    rows = [est.step(rec) for rec in frame.to_dict("records")]
    stream = pd.DataFrame(rows)[list(batch.columns)]
    pd.testing.assert_frame_equal(stream, batch, check_dtype=False, rtol=0, atol=1e-12)


def test_uneven_sample_times_and_dropouts(ramp):
    frame, vehicle = ramp
    rng = np.random.default_rng(3)
    keep = np.sort(np.r_[0, rng.choice(np.arange(1, len(frame)), len(frame) // 2,
                                       replace=False)])
    uneven = frame.iloc[keep].reset_index(drop=True)
    uneven.loc[100:140, ["omega_rr", "roll_rate"]] = np.nan
    full = estimate(frame, vehicle).frame.iloc[keep].reset_index(drop=True)
    with pytest.warns(UserWarning, match="no samples between"):  # a 0.11 s hole, told
        result = estimate(uneven, vehicle)
    part = result.frame
    assert result.dropouts["omega_rr"] == 41 and result.dropouts["roll_rate"] == 41
    assert np.isfinite(part["vx"]).all()
    # same physics on half the samples, at times up to ~0.1 s apart (sub-stepped predict)
    assert np.max(np.abs(part["vx"] - full["vx"])) < 0.1
    assert np.max(np.abs(part["fz_fl"] - full["fz_fl"])) < 0.05 * full["fz_fl"].mean()
    tail = slice(len(part) // 2, None)
    assert np.max(np.abs(part["mu_used_fr"][tail] - full["mu_used_fr"][tail])) < 0.05


def test_streaming_refuses_time_going_back(ramp):
    frame, vehicle = ramp
    est = Estimator(vehicle, columns=list(frame.columns))
    est.step(frame.iloc[0].to_dict())
    with pytest.raises(ValueError):
        est.step(frame.iloc[0].to_dict())
    row = est.step(frame.iloc[1].to_dict())
    assert math.isfinite(row["mu_fl"]) and row["t"] == frame["t"][1]


def test_reference_log_errors_are_small(ramp):
    frame, vehicle = ramp
    m = estimation_metrics(frame, estimate(frame, vehicle).frame, vehicle)
    q = m["quantities"]
    assert q["vx"]["rmse"] < 0.05
    assert q["sideslip"]["rmse"] < math.radians(0.5)  # the target
    for w in ("fl", "fr", "rl", "rr"):
        assert q[f"fz_{w}"]["rmse_pct"] < 5.0
        assert q[f"mu_used_{w}"]["rmse"] < 0.05
    assert q["fy_front"]["rmse_pct"] < 5.0 and q["fy_rear"]["rmse_pct"] < 5.0


def test_tuning_parts_are_accepted(ramp):
    from gripwatch.estimation.ekf import FilterTuning
    from gripwatch.estimation.peak_friction import PeakFrictionTuning

    frame, vehicle = ramp
    frame = frame.iloc[:200]
    base = estimate(frame, vehicle).frame
    same = estimate(frame, vehicle, tuning=FilterTuning()).frame
    pd.testing.assert_frame_equal(base, same)
    wide = estimate(frame, vehicle, tuning=PeakFrictionTuning(std_floor=0.2)).frame
    assert (wide["mu_fl_std"] >= 0.2).all()


def test_paper_sensors_keep_the_vehicle_files_mass(ramp):
    frame, vehicle = ramp
    res = estimate(frame, vehicle, sensors="paper")
    assert not res.info["mass_observable"]
    assert (res.frame["mass"] == vehicle.mass.total).all()
    assert np.allclose(res.frame["mass_std"], 0.08 * vehicle.mass.total)
    for w in ("fl", "fr", "rl", "rr"):
        assert np.isfinite(res.frame[f"utilization_{w}"]).all()


def test_lateral_share_follows_the_slip_direction():
    from gripwatch.estimation import peak_friction as pf
    from gripwatch.estimation.estimator import SLIP_DIRECTION_FLOOR, _lateral_direction

    p = pf.pack_peak_friction()
    cx, cy = p[pf.PF.CX0], p[pf.PF.CY0]
    assert _lateral_direction(0.0, 0.05, p) == pytest.approx(1.0)  # pure cornering
    assert _lateral_direction(0.0, 0.0, p) == pytest.approx(1.0)  # no slip: no direction
    assert _lateral_direction(0.0, -0.05, p) == pytest.approx(1.0)  # either turn direction
    # a spinning inner front wheel (kappa 1.4, alpha 12 deg): the force lies along the slip
    sx, sy = 1.4 / 2.4, math.tan(math.radians(12.0)) / 2.4
    ex, ey, e0 = cx * sx, cy * sy, SLIP_DIRECTION_FLOOR
    share = _lateral_direction(sx, sy, p)
    assert share == pytest.approx(math.hypot(ey, e0) / math.sqrt(ex**2 + ey**2 + e0**2))
    assert share < 0.2
    # a locked wheel: the theoretical slip is large along x
    assert _lateral_direction(-20.0, 20.0 * math.tan(math.radians(3.0)), p) < 0.05


def test_a_spinning_inner_wheel_gets_little_of_its_axles_lateral_force():
    """Front drive, ramp steer on mu 0.8: the unloaded inner front wheel spins up (kappa >
    0.2) and carries a small part of its load-proportional share; the split follows it."""
    import warnings
    from dataclasses import replace

    from gripwatch.estimation.estimator import EstimatorTuning
    from gripwatch.model.params import static_wheel_loads
    from gripwatch.simulation import perturbed_vehicle, simulate

    nominal = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulate("ramp-steer", mu=0.8, vehicle=perturbed_vehicle(nominal), seed=3)
    late = (log["t"] > 8.0).to_numpy()
    assert (log["true_kappa_fl"].to_numpy()[late] > 0.2).all()  # the premise: it spins
    fz0 = static_wheel_loads(nominal)[0]

    def inner_front_error(tuning):
        est = estimate(log, nominal, tuning=tuning).frame
        err = est["fy_fl"].to_numpy() - log["true_fy_fl"].to_numpy()
        return float(np.sqrt(np.mean(err[late] ** 2)) / fz0)

    split = inner_front_error(EstimatorTuning())
    assert split < 0.08
    assert inner_front_error(replace(EstimatorTuning(), load_split=False)) > split


def _brush(c, f, a):
    q = 1.0 - c * a / (3.0 * f)
    return f * (1.0 - q**3) if q > 0 else f


def _bisect(fun, lo, hi, value):
    """x in [lo, hi] with fun(x) = value, fun rising."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fun(mid) < value else (lo, mid)
    return 0.5 * (lo + hi)


def test_brush_axle_share_limits_and_balance():
    from gripwatch.estimation.estimator import _brush_axle_share

    c_l, c_r, f_l, f_r = 3.0e4, 6.0e4, 1500.0, 5000.0
    # a tiny force: shared by stiffness
    assert _brush_axle_share(10.0, c_l, c_r, f_l, f_r, 0.0) == pytest.approx(1 / 3, rel=1e-3)
    # at or past the sum of the sliding forces: by sliding force
    assert _brush_axle_share(6500.0, c_l, c_r, f_l, f_r, 0.0) == pytest.approx(1500 / 6500)
    assert _brush_axle_share(-9000.0, c_l, c_r, f_l, f_r, 0.0) == pytest.approx(1500 / 6500)
    # in between, a slip angle too small for the total: both tires at one slip angle,
    # their forces summing to the total
    for total in (1000.0, 3000.0, 5000.0, 6400.0):
        share = _brush_axle_share(total, c_l, c_r, f_l, f_r, 0.0)
        a = _bisect(lambda x: _brush(c_r, f_r, x), 0.0, 3.0 * f_r / c_r, (1 - share) * total)
        assert _brush(c_l, f_l, a) == pytest.approx(share * total, rel=1e-6)
        assert 1500 / 6500 < share < 1 / 3 + 1e-9  # the light tire saturates first
        # a slip angle below the common one changes nothing
        assert _brush_axle_share(total, c_l, c_r, f_l, f_r, 0.5 * a) == share
    assert _brush_axle_share(-3000.0, c_l, c_r, f_l, f_r, 0.0) == pytest.approx(
        _brush_axle_share(3000.0, c_l, c_r, f_l, f_r, 0.0))
    # a slip angle that would give more than the total: the road offers less; at that slip
    # the curves scaled to the lower friction give the total, shared as they give it
    for total, slip in ((1000.0, 0.3), (3000.0, 0.05), (3000.0, 0.1), (2000.0, 0.04)):
        share = _brush_axle_share(total, c_l, c_r, f_l, f_r, slip)

        def curves(k, slip=slip):
            return _brush(c_l, k * f_l, slip) + _brush(c_r, k * f_r, slip)

        k = _bisect(curves, total / (f_l + f_r), 1.0, total)
        assert share == pytest.approx(_brush(c_l, k * f_l, slip) / total, rel=1e-6)
    # far past both sliding slips: by sliding force whatever the total
    assert _brush_axle_share(1000.0, c_l, c_r, f_l, f_r, 0.3) == pytest.approx(1500 / 6500)


@pytest.mark.parametrize("mu", [0.5, 1.0])
def test_the_inner_tires_friction_in_use_in_a_steady_turn(mu):
    """Step steer, 2.4 deg of slip: on mu 1.0 the light inner tires use 0.77 of the friction
    and the outer 0.50 (cornering stiffness per unit load falls with load); on mu 0.5 both
    are near their limit and use about the same. Shared by normal force alone, the inner
    tires read 0.56 on mu 1.0 (RMSE 0.20-0.23); with the brush split 0.06-0.08 (the outer
    tires' friction, at 0.5 of the road's, is not identified: read 0.8, it moves the split
    towards the limit's)."""
    import warnings
    from dataclasses import replace

    from gripwatch.estimation.estimator import EstimatorTuning
    from gripwatch.simulation import perturbed_vehicle, simulate

    nominal = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulate("step-steer", mu=mu, vehicle=perturbed_vehicle(nominal), seed=1)
    late = (log["t"] > 2.0).to_numpy()

    def inner_error(tuning):
        est = estimate(log, nominal, tuning=tuning).frame
        errors = []
        for w in ("fl", "rl"):
            used = np.hypot(log[f"true_fx_{w}"], log[f"true_fy_{w}"]) / log[f"true_fz_{w}"]
            err = est[f"mu_used_{w}"].to_numpy() - used.to_numpy()
            errors.append(float(np.sqrt(np.mean(err[late] ** 2))))
        return max(errors)

    error = inner_error(EstimatorTuning())
    assert error < (0.04 if mu == 0.5 else 0.1)
    assert inner_error(replace(EstimatorTuning(), split_stiffness_peak_load=0.0)) > (
        error + 0.01 if mu == 0.5 else 0.15)


def test_a_wheel_that_lifts_and_spins_does_not_teach_the_rolling_radius():
    """Lane change on mu 1.0: the front right wheel lifts, spins up under drive torque
    (kappa > 1) and lands. Its free-rolling radius must not be learnt from that spin, or
    every later slip carries the offset (it did: -2.5 % for seconds)."""
    import warnings

    from gripwatch.simulation import perturbed_vehicle, simulate

    nominal = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulate("lane-change", mu=1.0, vehicle=perturbed_vehicle(nominal), seed=1)
    kappa = log["true_kappa_fr"].to_numpy()
    assert kappa.max() > 0.5 and (log["true_fz_fr"].to_numpy() <= 0).any()  # the premise
    est = estimate(log, nominal).frame
    t = log["t"].to_numpy()
    after = (t > 5.0) & (t < 7.0)  # landed, rolling again
    true_sx = kappa / (1.0 + kappa)
    offset = np.mean(est["slip_x_fr"].to_numpy()[after] - true_sx[after])
    assert abs(offset) < 0.01


def test_a_lifted_wheel_carries_no_load_and_the_ltr_stays_within_one():
    """J-turn on mu 1.0: the inner rear wheel lifts. Past lift-off the linear load transfer
    would make its normal force pull (down to -700 N) and the LTR pass 1; the estimate log
    holds the wheel at zero load, as the ground does."""
    import warnings

    from gripwatch.simulation import perturbed_vehicle, simulate

    nominal = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulate("j-turn", mu=1.0, vehicle=perturbed_vehicle(nominal), seed=1)
    assert (log["true_fz_rl"].to_numpy() <= 0).any()  # the premise: a wheel lifts
    est = estimate(log, nominal).frame
    fz = est[[f"fz_{w}" for w in ("fl", "fr", "rl", "rr")]].to_numpy()
    assert fz.min() == 0.0  # reached, not passed
    assert np.abs(est["ltr"].to_numpy()).max() <= 1.0
    # the other three keep the linear model's loads: the total exceeds the weight by what
    # the lifted wheel would have pulled (a few per cent), never falls short of it but for
    # the tires' vertical lag, whose time constants differ front and rear (1e-4)
    total = fz.sum(axis=1) / fz[0].sum()
    assert total.min() > 1.0 - 1e-3 and total.max() < 1.06


def test_reference_ramp_steer_ends_with_every_wheel_s_peak_friction_within_0_1():
    """Issue 3: on the independent model's mu 0.3 ramp steer (a car the estimator was not
    built around, its own vehicle file) the peak friction at the end is within 0.1 of the
    truth on every wheel, with a 2-sigma band that covers it."""
    folder = REFERENCE_LOGS / "ramp-steer-mu0.3"
    if not (folder / "log.csv").is_file():
        pytest.skip("reference log ramp-steer-mu0.3 not available")
    log = pd.read_csv(folder / "log.csv")
    last = estimate(log, load_vehicle(folder / "vehicle.toml")).frame.iloc[-1]
    for w in ("fl", "fr", "rl", "rr"):
        error = last[f"mu_{w}"] - log[f"true_mu_{w}"].iloc[-1]
        assert abs(error) < 0.1, (w, last[f"mu_{w}"])
        assert abs(error) < 2.0 * last[f"mu_{w}_std"], (w, last[f"mu_{w}_std"])


def test_a_restart_after_a_gap_keeps_what_belongs_to_the_car_and_streams_the_same():
    """A logger pause of 100 s: the motion restarts from the sample after it; the rolling
    radii, sensor biases and cornering stiffness the filter learnt carry on, and the
    streaming estimator does exactly what the batch does."""
    import warnings

    from gripwatch.estimation.ekf import FilterTuning
    from gripwatch.estimation.process_model import S
    from gripwatch.simulation import perturbed_vehicle, simulate

    nominal = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulate("lane-change", mu=0.8, vehicle=perturbed_vehicle(nominal), seed=2)
    k = 400  # 4 s in, after the first steer: the filter has learnt something
    log.loc[k:, "t"] += 100.0
    with pytest.warns(UserWarning, match="the filter restarts"):
        result = estimate(log, nominal)
    est = result.frame
    assert result.info["restarts"] == [pytest.approx(log["t"].iloc[k - 1])]
    for col in ("radius_fl", "radius_rr", "cornering_stiffness", "cornering_stiffness_std"):
        before, after = est[col].iloc[k - 1], est[col].iloc[k]
        assert abs(after - before) < 1e-3 * abs(before), col  # kept, not the prior
    assert est["cornering_stiffness"].iloc[k] != pytest.approx(est["cornering_stiffness"].iloc[0])
    # the motion restarts from the sample: speed from the log, sideslip from zero
    assert est["vx"].iloc[k] == pytest.approx(log["speed"].iloc[k], abs=0.3)
    stream = Estimator(nominal, columns=list(log.columns))
    rows, steer_offset = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for r in log.to_dict("records"):
            rows.append(stream.step(r))
            if len(rows) in (k, k + 1):  # the samples before and after the gap
                steer_offset.append((stream.x[S.BIAS_STEER],
                                     stream.cov[S.BIAS_STEER, S.BIAS_STEER]))
    # the steering sensor's offset is the car's too: kept with its variance, not its prior
    (b0, v0), (b1, v1) = steer_offset
    assert v0 < 0.8 * FilterTuning().p0["bias_steer"] ** 2
    assert v1 == pytest.approx(v0, rel=1e-3) and b1 == pytest.approx(b0, abs=1e-3 * v0**0.5)
    for col in ("vx", "vy", "fy_fl", "fz_rr", "mu_fl", "radius_fl"):
        np.testing.assert_allclose([r[col] for r in rows], est[col].to_numpy(), rtol=1e-9,
                                   atol=1e-9, err_msg=col)
    assert stream.restarts == result.info["restarts"]


def test_the_reported_rolling_radius_is_the_free_rolling_one_with_an_honest_band():
    """The truth car's effective rolling radius (356-360 mm) is not the loaded-radius prior
    of the filter's state (344-347 mm, never learnt: outside its band 98-100 % of the
    time); the radius the slips use, learnt while the wheels roll free, is reported."""
    import warnings

    from gripwatch.simulation import perturbed_vehicle, simulate

    nominal = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulate("lane-change", mu=0.8, vehicle=perturbed_vehicle(nominal), seed=1)
    est = estimate(log, nominal).frame
    for w in ("fl", "fr", "rl", "rr"):
        err = (est[f"radius_{w}"] - log[f"true_radius_{w}"]).to_numpy()
        assert np.sqrt(np.mean(err ** 2)) < 0.004, w  # 1.4-2.8 mm measured
        assert np.mean(np.abs(err) <= 2.0 * est[f"radius_{w}_std"].to_numpy()) > 0.95, w


@pytest.mark.parametrize("maneuver, mu", [("step-steer", 1.0), ("ramp-steer", 0.8)])
def test_the_reported_sigmas_carry_the_model_error(maneuver, mu):
    """An audit of the 2-sigma bands against the truth found them far too narrow where the
    model, not the sensors, limits the estimate: each wheel's lateral force (its axle's
    split: covered 0.24-0.36 of the time in these runs, the inner wheels' sigma 4-85 N
    against errors of 45-240 N), the roll angle (the mass and roll stiffness: 0.34-0.74)
    and the LTR. Now the bands cover the truth most of the time."""
    import warnings

    from gripwatch.simulation import perturbed_vehicle, simulate

    nominal = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulate(maneuver, mu=mu, vehicle=perturbed_vehicle(nominal), seed=1)
    est = estimate(log, nominal).frame
    moving = log["true_vx"].to_numpy() >= 3.0

    def cover(name, truth):
        """Share of the time the 2-sigma band covers the truth, and the normalised RMS
        error (a band far wider than the errors, which covers trivially, gives a small one:
        0.23-0.88 measured here)."""
        err = (est[name].to_numpy() - truth)[moving]
        std = est[f"{name}_std"].to_numpy()[moving]
        return np.mean(np.abs(err) <= 2.0 * std), np.sqrt(np.mean((err / std) ** 2))

    for w in ("fl", "fr", "rl", "rr"):
        covered, nrms = cover(f"fy_{w}", log[f"true_fy_{w}"].to_numpy())
        assert covered > 0.9 and nrms > 0.15, w
        assert (est[f"fy_{w}_std"].to_numpy()[moving] > 0.0).all(), w
    covered, nrms = cover("roll", log["true_roll"].to_numpy())
    assert covered > 0.9 and nrms > 0.15
    fz = np.stack([log[f"true_fz_{w}"].to_numpy() for w in ("fl", "fr", "rl", "rr")])
    true_ltr = (fz[1] + fz[3] - fz[0] - fz[2]) / fz.sum(axis=0)
    covered, nrms = cover("ltr", true_ltr)
    # the LTR's band holds a 10 % error of the transfer model (CG height, roll-stiffness
    # split), which this car, with the filter's geometry, lacks: since the tires' vertical
    # lag its errors are an eighth of that sigma (0.12 on the step steer), not trivially less
    assert covered > 0.9 and nrms > 0.1


@pytest.mark.parametrize("name", ["brake-mu0.8", "ramp-steer-mu0.3"])
def test_the_attitude_bands_cover_an_independent_cars_roll_and_pitch(name):
    """The independent model's body sits at 0.069 deg of pitch at rest, which no sensor
    here sees: the filter's pitch band (0.02 deg at cruise) covered its truth 0.01 of the
    time on the ramp steer and 0.09 in the braking. The reported sigma now carries the
    unobserved attitude at rest (``static_attitude_std``, 0.1 deg from what one occupant's
    seat does to the Table 1 car, not from these logs)."""
    from gripwatch.estimation.estimator import EstimatorTuning

    folder = REFERENCE_LOGS / name
    if not (folder / "log.csv").is_file():
        pytest.skip(f"reference log {name} not available")
    frame, vehicle = pd.read_csv(folder / "log.csv"), load_vehicle(folder / "vehicle.toml")

    def cover(est, angle):
        err = est[angle].to_numpy() - frame[f"true_{angle}"].to_numpy()
        return np.mean(np.abs(err) <= 2.0 * est[f"{angle}_std"].to_numpy())

    est = estimate(frame, vehicle).frame
    assert cover(est, "pitch") > 0.95
    assert cover(est, "roll") > 0.95
    # not a vacuous band: a tenth of a degree at rest, a tenth of the angle from the load
    # transfer, and the filter's own
    for angle in ("pitch", "roll"):
        bound = np.hypot(math.radians(0.15), 0.15 * est[angle].abs())
        assert np.median(est[f"{angle}_std"] / bound) < 1.0, angle
    without = estimate(frame, vehicle, tuning=EstimatorTuning(static_attitude_std=0.0)).frame
    assert cover(without, "pitch") < 0.5


def test_a_landing_wheels_force_jump_is_followed_not_fought():
    """The mu 1.0 lane change lifts the front-right wheel, which spins up under drive torque
    and lands: its tire force swings from +8 kN to -8 kN in 30 ms. The filter rejected the
    (correct) wheel speed while its spin drifted 20-40 rad/s off, then threw the force the
    wrong way (-14.5 kN against +5.3). Now a wheel speed beyond its gate a second time is
    taken as a jump of that tire's force (``ekf._force_reset``)."""
    import warnings

    from gripwatch.simulation import perturbed_vehicle, simulate

    nominal = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulate("lane-change", mu=1.0, vehicle=perturbed_vehicle(nominal), seed=1)
    result = estimate(log, nominal)
    est = result.frame
    assert result.info["force_resets"].get("omega_fr", 0) >= 1
    spin_err = np.abs(est["omega_fr"] - log["omega_fr"]).to_numpy()
    assert spin_err.max() < 15.0  # 38 rad/s before; 12 now, at the one sample rejected
    fx_err = (est["fx_fr"] - log["true_fx_fr"]).to_numpy()
    static = nominal.mass.total * 9.81 * nominal.geometry.cg_to_rear_axle / (
        2 * nominal.geometry.wheelbase)
    assert np.sqrt(np.mean(fx_err ** 2)) < 0.2 * static  # 30 % before, 18 % now


def test_a_pause_in_the_log_and_braking_without_brake_torques_are_told():
    """A 0.5 s pause (shorter than max_gap, so no restart) and a braking log whose brake
    torques are absent (the spec's default 0): the estimator says so, with the times."""
    folder = REFERENCE_LOGS / "brake-mu0.8"
    if not (folder / "log.csv").is_file():
        pytest.skip("reference log brake-mu0.8 not available")
    frame, vehicle = pd.read_csv(folder / "log.csv"), load_vehicle(folder / "vehicle.toml")
    paused = frame[(frame["t"] < 2.0) | (frame["t"] >= 2.5)].reset_index(drop=True)
    with pytest.warns(UserWarning, match=r"no samples between t = 1\.99-2\.5 s"):
        result = estimate(paused, vehicle)
    assert result.info["pauses"] == [(pytest.approx(1.99), pytest.approx(2.5))]
    unbraked = frame.drop(columns=[c for c in frame if c.startswith("brake_torque_")])
    with pytest.warns(UserWarning, match="no brake torques .* decelerates"):
        result = estimate(unbraked, vehicle)
    assert any("brake torques" in note for note in result.info["unobservable"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the log as it is: neither
        result = estimate(frame, vehicle)
    assert result.info["pauses"] == [] and result.info["implausible"] == []


def test_a_log_too_short_to_settle_says_so(ramp):
    frame, vehicle = ramp
    with pytest.warns(UserWarning, match="5 sample.*too short"):
        result = estimate(frame.iloc[:5], vehicle)
    assert len(result.frame) == 5


def test_the_slip_steer_follows_the_tires_first_order_relaxation():
    """sigma ds/dt + v s = v u (Pacejka 2012, sec. 7.2.1), the steer u linear between its
    samples: a steer going from 0 to 0.01 rad between t = 0.09 and 0.10 s at 20 m/s reaches
    the front tires' slip as the exact response of a first-order lag tau = sigma / v to that
    ramp, then to a constant (the closed forms below, not the kernel's recursion); with the
    relaxation off the slot stays NaN (the prior takes the input itself)."""
    from gripwatch.estimation.ekf import FilterTuning
    from gripwatch.estimation.estimator import Estimator, EstimatorTuning
    from gripwatch.estimation.process_model import ModelTuning, P, S

    vehicle = load_vehicle()
    sigma = ModelTuning().relaxation_length
    assert sigma == 0.5
    dt, step = 0.01, 0.01
    for length in (sigma, 0.0):
        tuning = EstimatorTuning(filter=FilterTuning(model=ModelTuning(relaxation_length=length)))
        est = Estimator(vehicle, tuning=tuning, columns=["t", "speed", "steer"])
        seen, speeds = [], []
        for k in range(40):
            est.step({"t": dt * k, "speed": 20.0, "steer": 0.0 if k < 10 else step})
            seen.append(est.p[P.SLIP_STEER])
            speeds.append(est.x[S.VX])
        if length == 0.0:
            assert all(math.isnan(v) for v in seen)
            continue
        tau = sigma / np.mean(speeds)  # the filter's vx: 20 m/s within 1e-3
        assert np.allclose(speeds, 20.0, rtol=1e-3)
        ramp_end = step * (1.0 - tau / dt * (1.0 - math.exp(-dt / tau)))  # at t = 0.10 s
        expected = [0.0] * 10 + [step - (step - ramp_end) * math.exp(-(k - 10) * dt / tau)
                                 for k in range(10, 40)]
        np.testing.assert_allclose(seen, expected, rtol=2e-3, atol=1e-9)
        assert 0.0 < seen[10] < 0.5 * step  # the tire has not followed the step yet


def test_the_sensor_biases_reported_are_those_of_the_sensors_used(ramp):
    from gripwatch.estimation.ekf import FilterTuning

    frame, vehicle = ramp
    standard = estimate(frame, vehicle).info["sensor_biases"]
    assert set(standard) == {"bias_yaw_rate", "bias_ax", "bias_ay", "bias_roll_rate",
                             "bias_pitch_rate", "bias_steer"}
    paper = estimate(frame, vehicle, sensors="paper").info["sensor_biases"]
    assert set(paper) == {"bias_yaw_rate", "bias_ax", "bias_ay", "bias_steer"}
    value, sigma = paper["bias_steer"]
    assert 0.0 < sigma <= FilterTuning().p0["bias_steer"] and abs(value) < 3.0 * sigma


@pytest.mark.parametrize("field, value", [("radius_learn_time", 5.0),
                                          ("radius_prior_rel_std", 0.0),
                                          ("standstill_time", -1.0),
                                          ("standstill_gyro_std", -0.003)])
def test_impossible_standstill_and_radius_tuning_is_refused_by_name(field, value):
    from gripwatch.estimation.estimator import EstimatorTuning

    with pytest.raises(ValueError, match=field):
        Estimator(load_vehicle(), tuning=EstimatorTuning(**{field: value}))


def test_the_lateral_load_transfer_follows_the_simulator_s_tires_at_a_reversal():
    """The simulator's wheels have mass and ride on a tire spring; at the steering reversals
    of a lane change the damper carries most of the transfer, and the rigid tire's loads led
    the true ones by 25 ms: through the tires' vertical lag the transfer's error falls by
    more than half (346 -> 120 N RMSE), and the peak LTR reads 0.67 as the truth, not 0.73."""
    import warnings

    from gripwatch.estimation.estimator import EstimatorTuning
    from gripwatch.simulation import perturbed_vehicle, simulate

    nominal = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulate("lane-change", mu=0.5, vehicle=perturbed_vehicle(nominal), seed=1)

    def transfer(frame, prefix=""):
        fz = {w: frame[f"{prefix}fz_{w}"].to_numpy() for w in ("fl", "fr", "rl", "rr")}
        return (fz["fr"] + fz["rr"] - fz["fl"] - fz["rl"]) / 2.0

    truth = transfer(log, "true_")
    rmse = {}
    for lag in (False, True):
        est = estimate(log, nominal, tuning=EstimatorTuning(tire_lag=lag)).frame
        rmse[lag] = np.sqrt(np.mean((transfer(est) - truth) ** 2))
        if lag:
            true_ltr = truth * 2.0 / sum(log[f"true_fz_{w}"] for w in ("fl", "fr", "rl", "rr"))
            assert np.abs(est["ltr"]).max() == pytest.approx(np.abs(true_ltr).max(), abs=0.02)
    assert rmse[True] < 0.5 * rmse[False]
