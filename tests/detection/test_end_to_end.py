"""End to end: simulate, estimate, detect; score against the truth of the simulated log.

The truth car is the nominal one perturbed (+5 % mass, +10 % inertia, as the estimation
interface note asks); the estimator and the detector get the nominal car. The true episodes
follow the fixed definition in ``truth.toml``; the detector runs with its packaged defaults.
What is checked is what the tuned defaults reach: every true friction-limit, wheel-lift and
rollover-risk episode of the ramp steer, lane change and J-turn (road mu 0.8, and 0.5) is
detected; on mu 0.8 the friction warning that is on when a tire reaches the limit began at
least 0.3 s before, in the ramp steer and the lane change; the ten-minute benign drive raises
no event. (In the lane change this lead relies on the friction warning's 0.5 s release
delay holding the first half's warning through the steering reversal: the utilization
passes through zero 0.3 s before the second half's limit, so no detector on the
utilization itself can warn that early; see ``friction.hold``.)
"""

from __future__ import annotations

import warnings

import pytest

from gripwatch.detection.detector import evaluate
from gripwatch.detection.margins import static_wheel_loads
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


@pytest.mark.xfail(strict=True, reason="issue 4, not met: on mu 0.3 a tire at 0.8 of the "
                   "friction uses 0.24 of a dry road's, and the peak friction is not identified "
                   "before the limit (docs/validation.md, Detection against the truth)")
@pytest.mark.parametrize("maneuver", ("ramp-steer", "lane-change"))
def test_friction_warning_before_the_limit_on_a_low_friction_road(maneuver):
    nominal = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulation.simulate(maneuver, mu=0.3,
                                  vehicle=simulation.perturbed_vehicle(nominal), seed=1)
    result = evaluate(log, estimate(log, nominal).frame, load_thresholds(),
                      static_loads=static_wheel_loads(nominal))
    leads = result["scores"]["by_kind"]["friction_limit"]["lead_times"]
    assert leads and min(leads) >= MIN_LEAD, leads
