"""The detector: margins (:mod:`gripwatch.detection.margins`) in, events out.

Each criterion is a *channel*: one wheel's friction, one wheel's normal force, the vehicle's
load transfer, one wheel's peak friction estimate. A channel has an *enter* margin (an episode
starts when it is <= 0), a *clear* margin (the episode ends when it is > 0, or NaN) and a
*limit* margin (the episode is marked ``severity='limit'`` once it is <= 0). Enter and clear
are different levels, so a quantity wandering around one level gives one episode, not many
(hysteresis in amplitude); and an episode ends only once the clear condition has held for the
kind's ``hold`` time, so two bursts with a short lull between them (the two halves of a lane
change) are one warning, as a warning lamp with a release delay shows it (hysteresis in
time). Episodes shorter than the kind's ``min_duration`` are dropped.

An episode covers ``[t_start, t_end)``: ``t_start`` is the first sample past the enter level,
``t_end`` the first sample past the clear level from which it stayed clear for ``hold``
(or the last sample of the log).
``t_limit`` is the first sample past the limit level (NaN if never).

The batch :func:`detect` and the streaming :class:`Detector` run the same numba kernels on
the same numbers (the batch on whole arrays, the stream one sample at a time, with the state
carried), so they give the same events; a test checks it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from gripwatch import compiled
from gripwatch.detection import margins as _margins
from gripwatch.detection.margins import (
    Columns,
    Margins,
    MarginState,
    as_columns,
    compute_margins,
    truth_columns,
)
from gripwatch.detection.thresholds import Thresholds, load_thresholds, load_truth_thresholds
from gripwatch.io.columns import ESTIMATE_REQUIRED
from gripwatch.wheels import WHEEL_NAMES

# numba keys a cached function by its own file only (see gripwatch.compiled)
compiled.refresh_cache(__file__, [_margins])

KINDS: tuple[str, ...] = ("friction_limit", "wheel_lift", "rollover_risk", "low_friction")
"""Event kinds of the spec, in the order they are listed."""

WHEEL_WORDS = {"fl": "front-left", "fr": "front-right", "rl": "rear-left", "rr": "rear-right"}


@dataclass(frozen=True)
class Event:
    """One critical situation (a record of the spec's event log, plus two optional fields).

    ``peak`` is the most critical value of the quantity that triggered it: the highest
    utilization (friction_limit), the lowest normal-force ratio Fz / reference
    (wheel_lift), the highest |LTR| (rollover_risk), the lowest peak-friction estimate
    (low_friction). ``severity`` is 'limit' if the limit level was crossed, else 'warning';
    ``t_limit`` [s] when it was first crossed (None if never). ``side``, for rollover_risk
    only: the side whose wheels unload, ``"left"`` (LTR > 0 at the peak) or ``"right"``.
    """

    t_start: float
    t_end: float
    kind: str
    wheel: str
    peak: float
    message: str
    severity: str = "warning"
    t_limit: float | None = None
    side: str = ""

    @property
    def duration(self) -> float:
        """t_end - t_start [s]."""
        return self.t_end - self.t_start

    def to_record(self) -> dict:
        """A JSON-ready dict in the spec's field order, then severity, t_limit and side."""
        return asdict(self)


# the limit clause that :func:`_message` appends to a friction or rollover message
_LIMIT_CLAUSE = re.compile(r", (?:at the limit|\|LTR\| past \S+) from (-?\d+(?:\.\d+)?) s$")
# how :func:`_message` starts these two kinds' messages
# ("rollover risk: ..." before the side was named: read back too)
_OWN_MESSAGE = {"friction_limit": " tire used up to ", "rollover_risk": "rollover risk"}
_SIDE_CLAUSE = re.compile(r"^rollover risk \((left|right) wheels unloading\)")


def event_from_record(record: Mapping) -> Event:
    """An :class:`Event` from an event-log record (:func:`gripwatch.io.read_events`).

    The log holds the spec's six fields; severity and ``t_limit`` are recovered where they
    can be. A wheel lift or a low friction is at its limit from its start (the detector's
    limit level is its enter level). A friction or rollover event written by this detector
    says in its message when it crossed the limit (``..., at the limit from 1.15 s``); its
    message without that clause means a warning only; a rollover message names the side
    that unloads. Any other message (another tool's): severity and side ``""``, unknown.
    """
    kind = str(record["kind"])
    t_start = float(record["t_start"])
    message = str(record.get("message") or "")
    severity, t_limit = "", None
    if kind in ("wheel_lift", "low_friction"):
        severity, t_limit = "limit", t_start
    elif kind in _OWN_MESSAGE and _OWN_MESSAGE[kind] in message:
        found = _LIMIT_CLAUSE.search(message)
        severity = "limit" if found else "warning"
        t_limit = float(found.group(1)) if found else None
    side = _SIDE_CLAUSE.match(message) if kind == "rollover_risk" else None
    return Event(t_start, float(record["t_end"]), kind, record.get("wheel") or "",
                 float(record["peak"]), message, severity, t_limit,
                 side.group(1) if side else "")


def _sort_key(e: Event) -> tuple:
    return (e.t_start, KINDS.index(e.kind) if e.kind in KINDS else 99, e.wheel)


# --- the hysteresis kernel -------------------------------------------------------------------

# state: [active, t_start, t_limit, peak, t_last, clear_since, aux at the peak]
_STATE_SIZE = 7


@njit(cache=True)
def _scan(t, enter, clear, limit, value, aux, peak_is_max, hold, state):  # pragma: no cover
    """Run the episode state machine over samples; ``state`` is updated in place.

    An open episode ends once its clear condition (clear margin > 0, or NaN) has held for
    ``hold`` seconds without a break; its ``t_end`` is when that condition began. With
    ``hold = 0`` it ends at the first clear sample. Returns an (m, 5) array of closed
    episodes: t_start, t_end, t_limit, peak, and ``aux`` at the peak's sample.
    """
    n = t.shape[0]
    out = np.empty((n, 5))
    m = 0
    for k in range(n):
        if state[0] == 0.0:
            if enter[k] <= 0.0:  # False for NaN
                state[0] = 1.0
                state[1] = t[k]
                state[2] = t[k] if limit[k] <= 0.0 else np.nan
                state[3] = value[k]
                state[6] = aux[k]
                state[4] = t[k]
                state[5] = np.nan
            continue
        if not (clear[k] <= 0.0):  # cleared, or NaN: no evidence the situation goes on
            if np.isnan(state[5]):
                state[5] = t[k]
            if t[k] - state[5] >= hold:
                out[m, 0] = state[1]
                out[m, 1] = state[5]
                out[m, 2] = state[2]
                out[m, 3] = state[3]
                out[m, 4] = state[6]
                m += 1
                state[0] = 0.0
                # this sample cannot start the next episode: past the clear level it is
                # not past the enter level (clear < enter)
            continue
        state[5] = np.nan  # back in the episode: the hold starts afresh next time
        if np.isnan(state[2]) and limit[k] <= 0.0:
            state[2] = t[k]
        v = value[k]
        if not np.isnan(v):
            if np.isnan(state[3]) or (peak_is_max and v > state[3]) or (
                    not peak_is_max and v < state[3]):
                state[3] = v
                state[6] = aux[k]
        state[4] = t[k]
    return out[:m]


def _new_state() -> np.ndarray:
    return np.zeros(_STATE_SIZE)


@dataclass(frozen=True)
class _Channel:
    kind: str
    wheel: str
    enter: np.ndarray
    clear: np.ndarray
    limit: np.ndarray
    value: np.ndarray
    aux: np.ndarray  # kept at the peak: the signed LTR for rollover_risk
    peak_is_max: bool
    min_duration: float
    hold: float


def _channels(m: Margins, th: Thresholds) -> list[_Channel]:
    """The detector's channels from the margins, in a fixed order."""
    out = []
    for i, w in enumerate(WHEEL_NAMES):
        out.append(_Channel("friction_limit", w, m.friction_warning[:, i],
                            m.friction_clear[:, i], m.friction_limit[:, i],
                            m.utilization[:, i], m.utilization[:, i], True,
                            th.friction.min_duration,
                            th.friction.hold))
    with np.errstate(divide="ignore", invalid="ignore"):
        load_ratio = m.fz / m.reference_load
    for i, w in enumerate(WHEEL_NAMES):
        # a lifted wheel is at its limit as soon as it is past the lift level
        out.append(_Channel("wheel_lift", w, m.wheel_lift[:, i], m.wheel_lift_clear[:, i],
                            m.wheel_lift[:, i], load_ratio[:, i], load_ratio[:, i], False,
                            th.wheel_lift.min_duration, th.wheel_lift.hold))
    out.append(_Channel("rollover_risk", "", m.rollover_warning, m.rollover_clear,
                        m.rollover_limit, np.abs(m.ltr), m.ltr, True,
                        th.rollover.min_duration,
                        th.rollover.hold))
    for i, w in enumerate(WHEEL_NAMES):
        out.append(_Channel("low_friction", w, m.low_friction[:, i],
                            m.low_friction_clear[:, i], m.low_friction[:, i], m.mu[:, i],
                            m.mu[:, i], False, th.low_friction.min_duration, th.low_friction.hold))
    return out


def _message(kind: str, wheel: str, peak: float, severity: str, t0: float, t1: float,
             t_limit: float, th: Thresholds, side: str = "") -> str:
    where = WHEEL_WORDS.get(wheel, "vehicle")
    span = f"from {t0:.2f} s to {t1:.2f} s"
    if kind == "friction_limit":
        lim = f", at the limit from {t_limit:.2f} s" if severity == "limit" else ""
        # the utilization is judged against a cautious friction: say which
        fr = th.friction
        cautious = ([f"its estimate less {fr.mu_sigmas:g} sigma"] if fr.mu_sigmas > 0.0
                    else []) + ([f"at least {fr.min_mu:g}"] if not math.isnan(fr.min_mu)
                                else [])
        basis = (f"the friction it can count on ({', '.join(cautious)})" if cautious
                 else "the road's friction")
        return f"{where} tire used up to {100 * peak:.0f} % of {basis} {span}{lim}"
    if kind == "wheel_lift":
        return (f"{where} wheel nearly off the ground: normal force down to "
                f"{100 * peak:.0f} % of its reference load {span}")
    if kind == "rollover_risk":
        lim = f", |LTR| past {th.rollover.limit:g} from {t_limit:.2f} s" \
            if severity == "limit" else ""
        which = f" ({side} wheels unloading)" if side else ""
        return f"rollover risk{which}: |LTR| up to {peak:.2f} {span}{lim}"
    if kind == "low_friction":
        return (f"low road friction under the {where} wheel: peak friction estimate "
                f"{peak:.2f} (confidently below {th.low_friction.threshold:g}) {span}")
    return f"{kind} {where} {span}"


def _side(ch: _Channel, ltr_at_peak: float) -> str:
    """The side whose wheels unload in a rollover risk (LTR > 0: the right side carries the
    load, the left unloads); ``""`` for other kinds, or an LTR of 0 or NaN."""
    if ch.kind != "rollover_risk":
        return ""
    return "left" if ltr_at_peak > 0.0 else "right" if ltr_at_peak < 0.0 else ""


def _episodes_to_events(ch: _Channel, episodes: np.ndarray, th: Thresholds) -> list[Event]:
    events = []
    for t0, t1, tl, peak, aux in episodes:
        if t1 - t0 < ch.min_duration:
            continue
        severity = "warning" if math.isnan(tl) else "limit"
        side = _side(ch, aux)
        events.append(Event(float(t0), float(t1), ch.kind, ch.wheel, float(peak),
                            _message(ch.kind, ch.wheel, peak, severity, t0, t1, tl, th,
                                     side),
                            severity, None if math.isnan(tl) else float(tl), side))
    return events


def _close_open(ch: _Channel, state: np.ndarray, th: Thresholds) -> list[Event]:
    if state[0] == 0.0:
        return []
    t_end = state[4] if np.isnan(state[5]) else state[5]
    episode = np.array([[state[1], t_end, state[2], state[3], state[6]]])
    state[0] = 0.0
    return _episodes_to_events(ch, episode, th)


# --- batch ---------------------------------------------------------------------------------


def _run(cols: Columns, th: Thresholds, static_loads) -> list[Event]:
    m = compute_margins(cols, th, static_loads)
    events: list[Event] = []
    for ch in _channels(m, th):
        state = _new_state()
        eps = _scan(m.t, ch.enter, ch.clear, ch.limit, ch.value, ch.aux, ch.peak_is_max,
                    ch.hold, state)
        events.extend(_episodes_to_events(ch, eps, th))
        events.extend(_close_open(ch, state, th))
    return sorted(events, key=_sort_key)


def detect(estimate_frame, thresholds: Thresholds | None = None,
           static_loads: Sequence[float] | None = None) -> list[Event]:
    """Events of an estimate log (DataFrame of the estimate-log spec), sorted by start.

    ``static_loads`` (N, fl fr rl rr; e.g. :func:`margins.static_wheel_loads`) is the
    wheel-lift reference; by default each sample's mean wheel load ``sum(Fz) / 4``.
    """
    th = thresholds or load_thresholds()
    cols = as_columns(estimate_frame)
    _check_estimate_columns(cols)
    return _run(cols, th, static_loads)


def _check_estimate_columns(cols: Mapping) -> None:
    """Refuse an estimate without a column the detector reads: without ``mu_fl``, say, it
    would judge no wheel's friction at all (the margins fall back to NaN)."""
    missing = [c for c in ESTIMATE_REQUIRED if c not in cols]
    if missing:
        raise ValueError(f"the estimate lacks column {missing[0]!r}, which the detector "
                         "reads (or it is not numeric)")


def true_events(log_frame, thresholds: Thresholds | None = None,
                static_loads: Sequence[float] | None = None) -> list[Event]:
    """The events the ground truth of a simulated log holds, by the same rules as
    :func:`detect` (true forces, true normal forces, true peak friction with zero std).

    ``thresholds`` default to the fixed reference definition
    (:func:`~gripwatch.detection.thresholds.load_truth_thresholds`, ``truth.toml``), not the
    detector's tunable defaults. Whatever is given, the look-aheads are set to zero: a true
    episode is the true quantity itself past its level; prediction is the detector's means
    of warning early, not part of the truth.
    """
    th = (thresholds or load_truth_thresholds()).replace(
        rollover={"lookahead": 0.0}, friction={"lookahead": 0.0})
    return _run(truth_columns(log_frame), th, static_loads)


def evaluate(log_frame, estimate_frame, thresholds: Thresholds | None = None,
             static_loads: Sequence[float] | None = None, tolerance: float = 0.5,
             truth: Thresholds | None = None) -> dict:
    """Detect on an estimate, find the true events of its simulated log, and score them.

    Returns ``{"events": [...], "true_events": [...], "scores": score_events(...)}``.
    ``thresholds`` are the detector's (default: the packaged defaults); ``truth`` the
    definition of a true episode (default: ``truth.toml``).
    """
    events = detect(estimate_frame, thresholds, static_loads)
    truth_events = true_events(log_frame, truth, static_loads)
    return {"events": events, "true_events": truth_events,
            "scores": score_events(events, truth_events, tolerance)}


# --- streaming -----------------------------------------------------------------------------


class Detector:
    """The detector one sample at a time, for a control loop.

    ``update(row)`` takes one estimate-log row (a mapping or a pandas Series) and returns the
    episodes that *ended* at this sample; :meth:`active` lists the episodes open now (with
    ``t_end`` the latest sample time), which is what a warning lamp shows; :meth:`finish`
    closes what is still open at the end of the log. The events of all ``update`` calls plus
    ``finish`` equal :func:`detect` on the whole log.
    """

    def __init__(self, thresholds: Thresholds | None = None,
                 static_loads: Sequence[float] | None = None):
        self.thresholds = thresholds or load_thresholds()
        self.static_loads = None if static_loads is None else np.asarray(static_loads, float)
        self._margin_state = MarginState()
        self._states: list[np.ndarray] | None = None
        self._last: list[_Channel] | None = None
        self._t_last = math.nan

    def update(self, row: Mapping[str, float]) -> list[Event]:
        """Feed one sample; returns the events that ended at it.

        Refuses (``ValueError``) a sample without a column the detector reads, and a ``t``
        that is not finite or does not increase; the detector's state is then unchanged.
        """
        cols = as_columns(dict(row.items()) if hasattr(row, "items") else row)
        _check_estimate_columns(cols)
        t = float(cols["t"][-1])
        if not math.isfinite(t):
            raise ValueError(f"sample has no finite 't' ({t})")
        if not t > self._t_last and math.isfinite(self._t_last):
            raise ValueError(f"t = {t} does not increase (previous {self._t_last})")
        m = compute_margins(cols, self.thresholds, self.static_loads, self._margin_state)
        channels = _channels(m, self.thresholds)
        if self._states is None:
            self._states = [_new_state() for _ in channels]
        self._last = channels
        self._t_last = float(m.t[-1])
        events: list[Event] = []
        for ch, state in zip(channels, self._states, strict=True):
            eps = _scan(m.t, ch.enter, ch.clear, ch.limit, ch.value, ch.aux, ch.peak_is_max,
                    ch.hold, state)
            events.extend(_episodes_to_events(ch, eps, self.thresholds))
        return sorted(events, key=_sort_key)

    def active(self) -> list[Event]:
        """Episodes open now (not yet ended), with t_end = the latest sample time.

        An open episode is listed even if it is still shorter than ``min_duration``.
        """
        if self._states is None or self._last is None:
            return []
        out = []
        for ch, s in zip(self._last, self._states, strict=True):
            if s[0] != 0.0:
                sev = "warning" if math.isnan(s[2]) else "limit"
                side = _side(ch, s[6])
                out.append(Event(float(s[1]), self._t_last, ch.kind, ch.wheel, float(s[3]),
                                 _message(ch.kind, ch.wheel, s[3], sev, s[1], self._t_last,
                                          s[2], self.thresholds, side), sev,
                                 None if math.isnan(s[2]) else float(s[2]), side))
        return sorted(out, key=_sort_key)

    def finish(self) -> list[Event]:
        """Close the episodes still open at the end of the log and return them."""
        if self._states is None or self._last is None:
            return []
        events: list[Event] = []
        for ch, s in zip(self._last, self._states, strict=True):
            events.extend(_close_open(ch, s, self.thresholds))
        return sorted(events, key=_sort_key)


# --- scoring -------------------------------------------------------------------------------


def _overlaps(a: Event, b: Event, tolerance: float) -> bool:
    return a.t_start <= b.t_end + tolerance and b.t_start <= a.t_end + tolerance


def score_events(detected: Iterable[Event], true: Iterable[Event], tolerance: float = 0.5,
                 kinds: Sequence[str] = KINDS) -> dict:
    """Compare detected events with the true ones.

    A true and a detected event *match* when they have the same kind and wheel (and, for a
    rollover risk, the same unloading side where both name one: a warning for the other side
    is a false alarm) and their intervals, each widened by ``tolerance`` [s], overlap. Per
    kind: ``true`` (number of true events), ``detected`` (true events with at least one
    match), ``missed`` (true events with none), ``false_alarms`` (detected events matching
    no true event), ``reported`` (number of detected events). For friction_limit (and any
    kind whose true events carry a ``t_limit``): ``lead_times`` [s], one per matched true
    episode that reached the limit: true ``t_limit`` minus the start of the earliest
    matching detected event that is on at ``t_limit`` (positive: the warning came first and
    was still on), or, if none is on then, minus the start of the first matching one that
    begins later (negative: late). A true limit crossing whose matching warnings all ended
    before it counts in ``unwarned_limits`` instead (a warning that has gone out does not
    warn of the limit).
    Also their minimum and mean, and ``vehicle_lead_time``: the first true limit crossing of
    the kind (any wheel) minus the start of the earliest detected event of the kind (any
    wheel) on at that moment (or starting within ``tolerance`` after it; None if neither).
    Returns a JSON-ready dict with ``by_kind``, ``total`` and ``matches`` (index pairs into
    the sorted lists).
    """
    det = sorted(detected, key=_sort_key)
    tru = sorted(true, key=_sort_key)
    matches: list[tuple[int, int]] = []
    for i, te in enumerate(tru):
        for j, de in enumerate(det):
            if (te.kind == de.kind and te.wheel == de.wheel
                    and (not te.side or not de.side or te.side == de.side)
                    and _overlaps(te, de, tolerance)):
                matches.append((i, j))
    by_kind: dict[str, dict] = {}
    all_kinds = list(kinds) + sorted({e.kind for e in tru + det} - set(kinds))
    for kind in all_kinds:
        ti = [i for i, e in enumerate(tru) if e.kind == kind]
        dj = [j for j, e in enumerate(det) if e.kind == kind]
        matched_t = {i for i, _ in matches if i in ti}
        matched_d = {j for _, j in matches if j in dj}
        leads = []
        unwarned = 0
        for i in sorted(matched_t):
            t_lim = tru[i].t_limit
            if t_lim is None:
                continue
            mine = [det[j] for ii, j in matches if ii == i]
            on = [d.t_start for d in mine if d.t_start <= t_lim <= d.t_end]
            late = [d.t_start for d in mine if d.t_start > t_lim]
            if on:
                leads.append(t_lim - min(on))
            elif late:
                leads.append(t_lim - min(late))
            else:
                unwarned += 1
        # vehicle level: when the first tire reached its limit, since when had a warning of
        # this kind (any wheel) been on?
        limits = [tru[i].t_limit for i in ti if tru[i].t_limit is not None]
        vehicle_lead = None
        if limits:
            t_first = min(limits)
            on = [det[j].t_start for j in dj if det[j].t_start <= t_first <= det[j].t_end]
            late = [det[j].t_start for j in dj
                    if t_first < det[j].t_start <= t_first + tolerance]
            if on:
                vehicle_lead = t_first - min(on)
            elif late:
                vehicle_lead = t_first - min(late)
        by_kind[kind] = {
            "true": len(ti),
            "detected": len(matched_t),
            "missed": len(ti) - len(matched_t),
            "reported": len(dj),
            "false_alarms": len(dj) - len(matched_d),
            "lead_times": leads,
            "unwarned_limits": unwarned,
            "vehicle_lead_time": vehicle_lead,
            "min_lead_time": min(leads) if leads else None,
            "mean_lead_time": float(np.mean(leads)) if leads else None,
        }
    total = {key: sum(v[key] for v in by_kind.values())
             for key in ("true", "detected", "missed", "reported", "false_alarms")}
    return {"by_kind": by_kind, "total": total, "matches": [list(p) for p in matches],
            "tolerance": tolerance}


def format_scores(scores: dict) -> str:
    """The scores of :func:`score_events` as a fixed-width text table."""
    head = ("kind", "true", "detected", "missed", "reported", "false alarms", "min lead [s]",
            "unwarned", "vehicle lead [s]")
    rows = [head]

    def num(v):
        return "" if v is None else f"{v:.2f}"

    for kind, s in scores["by_kind"].items():
        rows.append((kind, str(s["true"]), str(s["detected"]), str(s["missed"]),
                     str(s["reported"]), str(s["false_alarms"]), num(s["min_lead_time"]),
                     str(s["unwarned_limits"]), num(s["vehicle_lead_time"])))
    tot = scores["total"]
    rows.append(("total", str(tot["true"]), str(tot["detected"]), str(tot["missed"]),
                 str(tot["reported"]), str(tot["false_alarms"]), "", "", ""))
    widths = [max(len(r[c]) for r in rows) for c in range(len(head))]
    lines = ["  ".join(cell.ljust(widths[c]) if c == 0 else cell.rjust(widths[c])
                       for c, cell in enumerate(r)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


# --- output --------------------------------------------------------------------------------


def events_frame(events: Iterable[Event]):
    """The events as a pandas DataFrame with the spec's columns first."""
    import pandas as pd

    cols = ["t_start", "t_end", "kind", "wheel", "peak", "message", "severity", "t_limit",
            "side"]
    return pd.DataFrame([asdict(e) for e in events], columns=cols)


def save_events(events: Sequence[Event], path) -> None:
    """Write events as JSON lines (``.jsonl``) or CSV (``.csv``), atomically, through
    :func:`gripwatch.io.write_events` (the spec's six fields; severity and the time the
    limit was crossed are in the message)."""
    from gripwatch.io import write_events

    write_events(list(events), path)
