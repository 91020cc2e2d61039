"""End to end: simulate, estimate, detect; score against the truth of the simulated log.

The truth car is the nominal one perturbed (+5 % mass, +10 % inertia, as the estimation
interface note asks); the estimator and the detector get the nominal car. The true episodes
follow the fixed definition in ``truth.toml``; the detector runs with its packaged defaults.
What is checked is what the tuned defaults reach: every true friction-limit, wheel-lift and
rollover-risk episode of the ramp steer, lane change and J-turn (road mu 0.8, and 0.5) is
detected; on mu 0.8 the friction warning that is on when a tire reaches the limit began at
least 0.3 s before, in the ramp steer and the lane change; the ten-minute benign drive
raises no event; on mu 0.3 the ramp steer is warned 0.3 s ahead too, and the lane change,
which no detector on the tires can warn that early (a test runs the detector's rules on the
truth), is a strict xfail. (On mu 0.8 the lane change's lead relies on the friction
warning's 0.5 s release delay holding the first half's warning through the steering
reversal: the utilization passes through zero 0.3 s before the second half's limit, so no
detector on the utilization itself can warn that early; see ``friction.hold``.)
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from gripwatch.detection.detector import detect, evaluate, score_events, true_events
from gripwatch.detection.margins import static_wheel_loads, truth_columns
from gripwatch.detection.thresholds import load_thresholds

simulation = pytest.importorskip("gripwatch.simulation")
try:
    from gripwatch.estimation import estimate
except ImportError:  # the package may not re-export it
    estimate = pytest.importorskip("gripwatch.estimation.estimator").estimate

from gripwatch.model.params import load_vehicle  # noqa: E402

MANEUVERS = ("ramp-steer", "lane-change", "j-turn")
CRITICAL = ("friction_limit", "wheel_lift", "rollover_risk")
MIN_LEAD = 0.3  # s


@pytest.fixture(scope="module")
def runs():
    nominal = load_vehicle()
    truth_car = simulation.perturbed_vehicle(nominal)
    loads = static_wheel_loads(nominal)
    th = load_thresholds()
    out = {}
    for name, mu in [(m, 0.8) for m in (*MANEUVERS, "benign")] + [(m, 0.5) for m in MANEUVERS]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a J-turn may end in a rollover stop
            log = simulation.simulate(name, mu=mu, vehicle=truth_car, seed=0)
        est = estimate(log, nominal).frame
        out[name if mu == 0.8 else f"{name} mu={mu}"] = evaluate(log, est, th,
                                                                   static_loads=loads)
    return out


@pytest.mark.parametrize("maneuver", [*MANEUVERS, *(f"{m} mu=0.5" for m in MANEUVERS)])
def test_every_true_critical_episode_detected(runs, maneuver):
    scores = runs[maneuver]["scores"]["by_kind"]
    assert sum(scores[k]["true"] for k in CRITICAL) > 0, "the maneuver is not critical"
    for kind in CRITICAL:
        assert scores[kind]["missed"] == 0, (maneuver, kind, scores[kind])


@pytest.mark.parametrize("maneuver", ("ramp-steer", "lane-change"))
def test_friction_warning_before_the_limit(runs, maneuver):
    fr = runs[maneuver]["scores"]["by_kind"]["friction_limit"]
    assert fr["lead_times"], "no true episode reached the limit"
    assert min(fr["lead_times"]) >= MIN_LEAD, fr["lead_times"]


def test_benign_drive_raises_nothing(runs):
    assert runs["benign"]["true_events"] == []
    assert runs["benign"]["events"] == [], runs["benign"]["events"][:5]


def _mu03_run(maneuver):
    nominal = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulation.simulate(maneuver, mu=0.3,
                                  vehicle=simulation.perturbed_vehicle(nominal), seed=1)
    return nominal, log


def test_friction_warning_before_the_limit_on_a_low_friction_road():
    # On mu 0.3 the peak friction is not identified before the limit; the warning comes from
    # the detector's friction floor (friction.min_mu): a tire at 0.8 of that road's friction
    # uses 0.24, 0.69 of a 0.35 floor, and the predicted utilization reaches the warning level
    nominal, log = _mu03_run("ramp-steer")
    result = evaluate(log, estimate(log, nominal).frame, load_thresholds(),
                      static_loads=static_wheel_loads(nominal))
    leads = result["scores"]["by_kind"]["friction_limit"]["lead_times"]
    assert len(leads) == 4 and min(leads) >= MIN_LEAD, leads


def _truth_detector_leads(log, loads):
    """Friction-warning leads of the detector's own rules run on the truth (the true forces,
    normal forces and road friction, zero std): what a detector that knew everything about
    the tires, and nothing ahead of them, could reach."""
    scores = score_events(detect(truth_columns(log), load_thresholds(), static_loads=loads),
                          true_events(log, static_loads=loads))["by_kind"]["friction_limit"]
    return scores["lead_times"], scores["vehicle_lead_time"]


def test_mu03_lane_change_saturates_too_soon_after_the_steering_begins_to_warn_03s_ahead():
    # The ISO 3888-2 course at 72 km/h on mu 0.3: the front left tire goes from the first
    # 0.05 deg of steering to 0.95 of its friction in under 0.4 s, and it uses under 0.2 of it
    # 0.3 s before the limit. The detector's rules fed the truth itself warn 0.22 s ahead;
    # the ramp steer, for contrast, 0.56 s.
    nominal, log = _mu03_run("lane-change")
    loads = static_wheel_loads(nominal)
    t = log["t"].to_numpy()
    first_limit = min(e.t_limit for e in true_events(log, static_loads=loads)
                      if e.kind == "friction_limit" and e.t_limit is not None)
    onset = t[np.argmax(np.abs(log["true_steer"].to_numpy()) > np.deg2rad(0.05))]
    assert first_limit - onset < 0.4
    w = "fl"
    used = np.hypot(log[f"true_fx_{w}"], log[f"true_fy_{w}"]) / log[f"true_fz_{w}"]
    utilization = (used / log[f"true_mu_{w}"]).to_numpy()
    assert np.nanmax(utilization[t <= first_limit - MIN_LEAD]) < 0.2
    leads, vehicle_lead = _truth_detector_leads(log, loads)
    assert min(leads) < MIN_LEAD and vehicle_lead < MIN_LEAD
    _, ramp = _mu03_run("ramp-steer")
    ramp_leads, _ = _truth_detector_leads(ramp, loads)
    assert min(ramp_leads) >= MIN_LEAD


@pytest.mark.xfail(strict=True, reason="issue 4, not met on mu 0.3: the lane change saturates "
                   "the front tires 0.37 s after the steering begins; even the detector's "
                   "rules on the truth warn only 0.22 s ahead (test above; docs/validation.md, "
                   "Detection against the truth)")
def test_friction_warning_before_the_limit_in_the_mu03_lane_change():
    nominal, log = _mu03_run("lane-change")
    result = evaluate(log, estimate(log, nominal).frame, load_thresholds(),
                      static_loads=static_wheel_loads(nominal))
    leads = result["scores"]["by_kind"]["friction_limit"]["lead_times"]
    assert leads and min(leads) >= MIN_LEAD, leads
