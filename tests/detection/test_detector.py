"""The detector: one event per episode, streaming equals batch, scoring counts exactly."""

from __future__ import annotations

import numpy as np
import pytest

from gripwatch.detection import detector as D
from gripwatch.detection.margins import truth_columns
from gripwatch.detection.thresholds import load_truth_thresholds
from gripwatch.io import read_events

# The fixed spec levels without prediction (truth.toml), so that these tests do not move
# when the detector's defaults are tuned; tests of prediction switch it on explicitly.
SPEC = load_truth_thresholds()

DT = 0.01


def _bumps(t):
    """Front-left utilization: a dithering warning episode, then one reaching the limit."""
    u = np.full(t.size, 0.3)
    a = (t >= 1.0) & (t < 3.0)
    # dithers across 0.8 (0.75 .. 0.85) twenty times, never falls below 0.7 (clear level)
    u[a] = 0.8 + 0.05 * np.sign(np.sin(2 * np.pi * 10 * (t[a] - 1.0) + 0.1))
    b = (t >= 4.0) & (t < 6.0)
    u[b] = 0.6 + 0.4 * np.sin(np.pi * (t[b] - 4.0) / 2.0)  # peaks at 1.0 at t = 5
    return u


def _fl_only(util):
    u = np.full((util.size, 4), 0.3)
    u[:, 0] = util
    return u


def test_hysteresis_one_event_per_episode(estimate_factory):
    t = np.arange(0.0, 7.0, DT)
    u = _bumps(t)
    ev = D.detect(estimate_factory(t, utilization=_fl_only(u)), SPEC)
    fr = [e for e in ev if e.kind == "friction_limit"]
    assert len(fr) == 2, fr
    first, second = fr
    assert first.wheel == "fl" and second.wheel == "fl"
    assert first.severity == "warning" and first.t_limit is None
    i0 = np.argmax(u >= 0.8)
    assert first.t_start == t[i0]
    assert first.t_end == pytest.approx(3.0)  # first sample below the 0.7 clear level
    assert first.peak == pytest.approx(0.85)
    # second episode: warning at u = 0.8, limit at u = 0.95, both on exact sample times
    k_warn = np.flatnonzero((t >= 4.0) & (u >= 0.8))[0]
    k_lim = np.flatnonzero((t >= 4.0) & (u >= 0.95))[0]
    assert second.t_start == t[k_warn] and second.t_limit == t[k_lim]
    assert second.severity == "limit"
    assert second.peak == pytest.approx(1.0, abs=1e-3)
    assert "front-left" in second.message


def test_without_hysteresis_the_dither_would_chatter(estimate_factory):
    # the same dithering signal with the clear level just under the warning level splits
    # into many events: the hysteresis is what makes it one
    t = np.arange(0.0, 3.5, DT)
    th = SPEC.replace(friction={"clear": 0.79, "min_duration": 0.0})
    ev = D.detect(estimate_factory(t, utilization=_fl_only(_bumps(t))), th)
    assert len([e for e in ev if e.kind == "friction_limit"]) >= 10


def test_short_spike_dropped(estimate_factory):
    t = np.arange(0.0, 1.0, DT)
    u = np.full(t.size, 0.3)
    u[50:52] = 0.99  # 0.02 s, shorter than min_duration 0.05 s
    assert D.detect(estimate_factory(t, utilization=_fl_only(u)), SPEC) == []
    u[50:60] = 0.99
    (e,) = D.detect(estimate_factory(t, utilization=_fl_only(u)), SPEC)
    assert e.duration == pytest.approx(0.1) and e.severity == "limit"


def test_wheel_lift_and_rollover(estimate_factory):
    t = np.arange(0.0, 4.0, DT)
    n = t.size
    fz = np.full((n, 4), 4000.0)
    # load moves to the right side, the front-left wheel lifts fully from 1.5 to 2.0 s
    shift = np.clip((t - 1.0) * 8000.0, 0.0, 4000.0) * (t < 2.0)
    fz[:, 0] -= shift
    fz[:, 1] += shift
    ev = D.detect(estimate_factory(t, fz=fz), SPEC.replace(rollover={"lookahead": 0.5}))
    lift = [e for e in ev if e.kind == "wheel_lift"]
    roll = [e for e in ev if e.kind == "rollover_risk"]
    assert len(lift) == 1 and lift[0].wheel == "fl"
    assert lift[0].peak == pytest.approx(0.0) and lift[0].severity == "limit"
    # 10 % of the mean wheel load (4000 N) is 400 N: reached when shift = 3600 N
    assert lift[0].t_start == t[np.flatnonzero(fz[:, 0] <= 400.0)[0]]
    assert lift[0].t_start == pytest.approx(1.45, abs=1.01 * DT)
    assert len(roll) == 1 and roll[0].wheel == ""
    assert roll[0].peak == pytest.approx(0.5)  # 2 x 4000 N of 16000 N: LTR = 0.5
    # |LTR| never reaches 0.8: the warning comes from the predicted LTR (rate 1 /s x 0.5 s)
    assert roll[0].severity == "warning"
    # the load went right (LTR > 0): the left wheels unload, and the message says so
    assert roll[0].side == "left" and "(left wheels unloading)" in roll[0].message
    mirrored = fz[:, [1, 0, 3, 2]]
    roll_m = [e for e in D.detect(estimate_factory(t, fz=mirrored),
                                  SPEC.replace(rollover={"lookahead": 0.5}))
              if e.kind == "rollover_risk"]
    assert len(roll_m) == 1 and roll_m[0].side == "right"


def test_predicted_ltr_warns_before_the_level(estimate_factory):
    t = np.arange(0.0, 3.0, DT)
    ltr = np.clip(1.5 * (t - 1.0), 0.0, 0.75)  # reaches 0.75 at 1.5 s, never 0.8
    ltr[t > 2.0] = 0.0
    frame = estimate_factory(t, ltr=ltr)
    ahead = SPEC.replace(rollover={"lookahead": 0.5})
    (e,) = [e for e in D.detect(frame, ahead) if e.kind == "rollover_risk"]
    assert e.severity == "warning" and e.peak == pytest.approx(0.75)
    assert e.t_start < 1.5  # the predicted |LTR| crossed 0.8 first
    th0 = SPEC.replace(rollover={"lookahead": 0.0})
    assert [e for e in D.detect(frame, th0) if e.kind == "rollover_risk"] == []


def test_low_friction_needs_confidence(estimate_factory):
    t = np.arange(0.0, 2.0, DT)
    sure = D.detect(estimate_factory(t, mu=0.3, mu_std=0.02), SPEC)
    assert {e.wheel for e in sure if e.kind == "low_friction"} == {"fl", "fr", "rl", "rr"}
    assert all(e.peak == pytest.approx(0.3) for e in sure)
    unsure = D.detect(estimate_factory(t, mu=0.3, mu_std=0.1), SPEC)
    assert [e for e in unsure if e.kind == "low_friction"] == []


def test_nan_ends_an_episode_and_never_starts_one(estimate_factory):
    t = np.arange(0.0, 1.0, DT)
    u = np.full(t.size, 0.9)
    u[50:] = np.nan
    (e,) = D.detect(estimate_factory(t, utilization=_fl_only(u)), SPEC)
    assert e.t_start == 0.0 and e.t_end == t[50]
    nothing = estimate_factory(t, utilization=np.full((t.size, 4), np.nan))
    assert D.detect(nothing, SPEC) == []


def _noisy_estimate_from_truth(log, seed=1):
    """A fake estimate: the reference log's truth with noise on forces and mu."""
    import pandas as pd

    rng = np.random.default_rng(seed)
    cols = truth_columns(log)
    keep = {k: v for k, v in cols.items() if k == "t" or k.startswith(
        ("fx_", "fy_", "fz_", "mu_", "vx", "vy"))}
    frame = pd.DataFrame(keep)
    for c in frame.columns:
        if c.startswith(("fx_", "fy_", "fz_")):
            frame[c] = frame[c] + rng.normal(0.0, 60.0, len(frame))
    for w in ("fl", "fr", "rl", "rr"):
        frame[f"mu_{w}_std"] = 0.03
        frame = frame.drop(columns=[f"mu_std_{w}"], errors="ignore")
    return frame


def test_streaming_equals_batch(ramp_steer_log, estimate_factory):
    log = ramp_steer_log.iloc[::4].reset_index(drop=True)  # 25 Hz keeps the loop short
    frame = _noisy_estimate_from_truth(log)
    # add a rollover and a lift episode by hand so that every kind is exercised
    t = frame["t"].to_numpy()
    shift = 2600.0 * np.exp(-((t - 5.0) / 0.4) ** 2)
    frame["fz_rl"] = frame["fz_rl"] - shift
    frame["fz_rr"] = frame["fz_rr"] + shift
    th = SPEC.replace(wheel_lift={"fraction": 0.3, "clear_fraction": 0.4},
                                   rollover={"warning": 0.25, "clear": 0.2, "limit": 0.3,
                                             "lookahead": 0.5},
                                   friction={"lookahead": 0.3, "hold": 0.3})
    batch = D.detect(frame, th)
    assert {e.kind for e in batch} == set(D.KINDS)
    det = D.Detector(th)
    streamed = []
    seen_active = False
    active_roll_sides = set()
    for _, row in frame.iterrows():
        streamed.extend(det.update(row))
        active = det.active()
        seen_active |= bool(active)
        active_roll_sides |= {e.side for e in active if e.kind == "rollover_risk"}
    streamed.extend(det.finish())
    assert seen_active
    assert sorted(streamed, key=D._sort_key) == batch
    # the lamp shows the side too: the load went to the right, the left wheels unload
    assert active_roll_sides == {"left"}
    assert {e.side for e in batch if e.kind == "rollover_risk"} == {"left"}


def test_score_events_counts_and_lead_time():
    def ev(t0, t1, kind="friction_limit", wheel="fl", t_limit=None):
        return D.Event(t0, t1, kind, wheel, 1.0, "", "warning" if t_limit is None else
                       "limit", t_limit)

    true = [
        ev(1.0, 3.0, t_limit=2.0),
        ev(5.0, 6.0, wheel="fr", t_limit=5.5),
        ev(8.0, 9.0, kind="wheel_lift", wheel="rl"),
        ev(12.0, 13.0, t_limit=12.5),
        ev(30.0, 32.0, t_limit=31.5),
    ]
    detected = [
        ev(1.4, 3.2),                            # matches true[0], lead 0.6
        ev(1.8, 2.5),                            # also matches; the earlier one counts
        ev(5.0, 6.0, wheel="rr"),                # wrong wheel: false alarm, fr missed
        ev(9.3, 9.5, kind="wheel_lift", wheel="rl"),  # 0.3 s after: within 0.5 s tolerance
        ev(20.0, 21.0, kind="rollover_risk", wheel=""),  # false alarm
        ev(12.7, 13.0),                          # after the true limit: lead -0.2
        ev(29.8, 30.5),                          # matches, but is off at the limit (31.5)
    ]
    s = D.score_events(detected, true, tolerance=0.5)
    fr = s["by_kind"]["friction_limit"]
    assert (fr["true"], fr["detected"], fr["missed"], fr["reported"], fr["false_alarms"]) == \
        (4, 3, 1, 5, 1)
    assert fr["lead_times"] == pytest.approx([0.6, -0.2])
    assert fr["unwarned_limits"] == 1
    # first true limit at 2.0 s; warnings on then started at 1.4 and 1.8 s
    assert fr["vehicle_lead_time"] == pytest.approx(0.6)
    assert fr["min_lead_time"] == pytest.approx(-0.2)
    wl = s["by_kind"]["wheel_lift"]
    assert (wl["true"], wl["detected"], wl["missed"], wl["false_alarms"]) == (1, 1, 0, 0)
    ro = s["by_kind"]["rollover_risk"]
    assert (ro["true"], ro["false_alarms"]) == (0, 1)
    assert s["total"] == {"true": 5, "detected": 4, "missed": 1, "reported": 7,
                          "false_alarms": 2}
    tight = D.score_events(detected, true, tolerance=0.1)["by_kind"]["wheel_lift"]
    assert (tight["missed"], tight["false_alarms"]) == (1, 1)
    table = D.format_scores(s)
    assert "friction_limit" in table and "total" in table
    import json

    json.dumps(s)  # JSON-ready


def test_a_rollover_warning_for_the_other_side_is_a_false_alarm():
    def roll(t0, t1, side):
        return D.Event(t0, t1, "rollover_risk", "", 0.9, "", "warning", None, side)

    true = [roll(4.9, 5.9, "left")]
    s = D.score_events([roll(4.7, 5.8, "left"), roll(6.1, 6.4, "right")], true)
    ro = s["by_kind"]["rollover_risk"]
    assert (ro["detected"], ro["false_alarms"]) == (1, 1)
    wrong = D.score_events([roll(4.7, 5.8, "right")], true)["by_kind"]["rollover_risk"]
    assert (wrong["missed"], wrong["false_alarms"]) == (1, 1)
    # an event that names no side (another tool's) matches either
    unknown = D.score_events([roll(4.7, 5.8, "")], true)["by_kind"]["rollover_risk"]
    assert (unknown["detected"], unknown["false_alarms"]) == (1, 0)


def test_true_events_on_reference_log(ramp_steer_log):
    ev = D.true_events(ramp_steer_log)
    fr = [e for e in ev if e.kind == "friction_limit"]
    # the reference README: the tires saturate on this 0.3 road
    assert {e.wheel for e in fr} == {"fl", "fr", "rl", "rr"}
    assert all(e.severity == "limit" and e.t_limit > e.t_start for e in fr)
    lf = [e for e in ev if e.kind == "low_friction"]
    assert len(lf) == 4 and all(e.peak == pytest.approx(0.3) for e in lf)
    with pytest.raises(ValueError):
        D.true_events(ramp_steer_log[["t", "speed"]])


def test_save_events_round_trip(tmp_path, estimate_factory):
    t = np.arange(0.0, 1.0, DT)
    u = np.full(t.size, 0.3)
    u[20:60] = 0.97
    events = D.detect(estimate_factory(t, utilization=_fl_only(u)), SPEC)
    for name in ("ev.jsonl", "ev.csv"):
        D.save_events(events, tmp_path / name)
        back = read_events(tmp_path / name)
        assert len(back) == len(events) == 1
        assert back[0]["kind"] == "friction_limit" and back[0]["wheel"] == "fl"
        assert back[0]["t_start"] == events[0].t_start
        assert back[0]["message"] == events[0].message
    frame = D.events_frame(events)
    assert list(frame.columns[:6]) == ["t_start", "t_end", "kind", "wheel", "peak", "message"]


def test_severity_and_limit_time_survive_the_event_log(tmp_path, estimate_factory):
    """The log holds the spec's six fields; the report rebuilds severity and t_limit."""
    t = np.arange(0.0, 4.0, DT)
    n = t.size
    u = np.full(n, 0.3)
    u[20:60] = 0.97  # front-left past the limit
    u[300:340] = 0.85  # a warning only
    fz = np.full((n, 4), 4000.0)
    shift = np.clip((t - 1.0) * 8000.0, 0.0, 4000.0) * (t < 2.0)
    fz[:, 0] -= shift
    fz[:, 1] += shift
    events = D.detect(estimate_factory(t, utilization=_fl_only(u), fz=fz),
                      SPEC.replace(rollover={"lookahead": 0.5}))
    kinds = {(e.kind, e.severity) for e in events}
    assert {("friction_limit", "limit"), ("friction_limit", "warning"),
            ("wheel_lift", "limit"), ("rollover_risk", "warning")} <= kinds
    for name in ("ev.jsonl", "ev.csv"):
        D.save_events(events, tmp_path / name)
        back = [D.event_from_record(r) for r in read_events(tmp_path / name)]
        assert [(e.kind, e.wheel, e.severity, e.side) for e in back] == \
            [(e.kind, e.wheel, e.severity, e.side) for e in events]
        for b, e in zip(back, events, strict=True):
            if e.t_limit is None:
                assert b.t_limit is None
            else:
                assert b.t_limit == pytest.approx(e.t_limit, abs=0.005)  # 2 decimals
    # the message says against which friction the use is judged
    assert "% of the road's friction" in events[0].message
    cautious = D.detect(estimate_factory(t, utilization=_fl_only(u)), D.load_thresholds())
    assert "of the friction it can count on (its estimate less 1.5 sigma, at least 0.35)" in \
        cautious[0].message
    # a message of the version before the side was named reads back too
    old = D.event_from_record({"t_start": 1.0, "t_end": 2.0, "kind": "rollover_risk",
                               "wheel": None, "peak": 0.95, "message":
                               "rollover risk: |LTR| up to 0.95 from 1.00 s to 2.00 s, "
                               "|LTR| past 0.9 from 1.50 s"})
    assert (old.severity, old.t_limit, old.side) == ("limit", 1.5, "")
    # another tool's message: severity unknown, not a guess
    other = D.event_from_record({"t_start": 1.0, "t_end": 2.0, "kind": "friction_limit",
                                 "wheel": "fl", "peak": 0.99, "message": "slip!"})
    assert other.severity == "" and other.t_limit is None


def test_truth_has_no_look_ahead(estimate_factory):
    # |LTR| ramps quickly to 0.75: the detector warns from the predicted LTR, the truth
    # (|LTR| itself below the 0.8 warning level) holds no rollover episode
    t = np.arange(0.0, 3.0, DT)
    fz = np.full((t.size, 4), 4000.0)
    shift = 3000.0 * np.clip(2.0 * (t - 1.0), 0.0, 1.0) * (t < 2.0)
    fz[:, [0, 2]] -= shift[:, None]
    fz[:, [1, 3]] += shift[:, None]
    est = estimate_factory(t, fz=fz)
    log = est.rename(columns={c: f"true_{c}" for c in est.columns
                              if c.startswith(("fx_", "fy_", "fz_", "vx", "vy"))})
    assert [e.kind for e in D.detect(est, SPEC.replace(rollover={"lookahead": 0.5}))] == \
        ["rollover_risk"]
    assert D.true_events(log) == []


def test_predicted_utilization_warns_early(estimate_factory):
    # utilization rises at 1.5 /s (0.8 to 0.95 in 0.1 s, as in a lane change)
    t = np.arange(0.0, 2.0, DT)
    u = np.clip(1.5 * np.clip(t - 0.5, 0.0, None), None, 1.0)
    frame = estimate_factory(t, utilization=_fl_only(u))
    (now,) = D.detect(frame, SPEC)
    th = SPEC.replace(friction={"lookahead": 0.3})
    (early,) = D.detect(frame, th)
    assert now.t_start == t[np.flatnonzero(u >= 0.8)[0]]
    assert now.t_limit == early.t_limit == t[np.flatnonzero(u >= 0.95)[0]]
    # the filtered rate, 1.5 (1 - exp(-s / 0.1)) /s after the onset, has nearly converged
    # when u + rate * 0.3 reaches 0.8 (at u ~ 0.38): the warning comes ~0.28 s earlier
    assert now.t_start - early.t_start == pytest.approx(0.28, abs=0.02)


def test_hold_merges_bursts_with_a_short_lull(estimate_factory):
    t = np.arange(0.0, 4.0, DT)
    u = np.full(t.size, 0.1)
    u[(t >= 1.0) & (t < 1.5)] = 0.97
    u[(t >= 1.8) & (t < 2.4)] = 0.9   # 0.3 s lull in between
    frame = estimate_factory(t, utilization=_fl_only(u))
    two = D.detect(frame, SPEC)
    assert [x for e in two for x in (e.t_start, e.t_end)] == pytest.approx([1.0, 1.5, 1.8, 2.4])
    (one,) = D.detect(frame, SPEC.replace(friction={"hold": 0.5}))
    # one warning from the first burst to the start of the lasting clear
    assert (one.t_start, one.t_end) == pytest.approx((1.0, 2.4))
    assert one.t_limit == pytest.approx(1.0) and one.peak == pytest.approx(0.97)
    # a lull longer than the hold still splits
    assert len(D.detect(frame, SPEC.replace(friction={"hold": 0.25}))) == 2


def test_the_detector_refuses_an_estimate_it_cannot_read_whole(estimate_factory):
    """Without fz_fl every wheel's lift went unjudged (the margins fall back to NaN), and a
    NaN or backward t ended or dropped open episodes silently."""
    t = np.arange(0.0, 1.0, DT)
    u = np.full(t.size, 0.3)
    u[5:15] = 0.97  # an episode open when the bad samples come
    frame = estimate_factory(t, utilization=_fl_only(u))
    with pytest.raises(ValueError, match="'fz_fl'"):
        D.detect(frame.drop(columns="fz_fl"))
    det = D.Detector(SPEC)
    rows = frame.to_dict("records")
    with pytest.raises(ValueError, match="'mu_rr'"):
        det.update({k: v for k, v in rows[0].items() if k != "mu_rr"})
    for row in rows[:10]:
        det.update(row)
    for bad_t in (float("nan"), rows[5]["t"], rows[9]["t"]):
        with pytest.raises(ValueError, match="'t'|does not increase"):
            det.update(rows[10] | {"t": bad_t})
    det.update(rows[10])  # the refused samples left the state as it was
    assert [e.kind for e in det.active()] == ["friction_limit"]
    assert det.finish() == D.detect(frame.iloc[:11], SPEC)
