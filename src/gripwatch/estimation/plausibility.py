"""Checks that a log's sensors agree with each other as a car's do, before estimating.

A sensor in the wrong unit or sign convention is inside the physical bounds the log reader
checks (speed in km/h, wheel speeds in rpm, a yaw rate in deg/s, ay with y to the right,
the steering-wheel angle for the road-wheel angle), and the estimator then computes
confident nonsense from it. Three kinematic relations a moving car obeys whatever its
tires do show these, each over the whole log (medians, so a slide or a few bad samples do
not trip them):

- a rolling wheel's rim speed is the car's: omega R / V near 1 where the wheels roll free
  (not 9.55 as in rpm, 3.6 R as a rim speed in km/h, R as one in m/s, or 0.28 with V in
  km/h);
- in a steady turn ay = dvy/dt + r V with dvy/dt near 0: ay / (r V) near 1 where the car
  does not slide, not -1 (a y-right sign) nor 1/57 (r in deg/s);
- the steering angle needed for a turn is the kinematic L r / V plus the understeer's
  share (Gillespie 1992, eq. 6-15): delta V / (L r) about 1-3 in the linear range (its
  lower tail is judged, above 6 flagged), not the steering ratio of 12-20 of a
  steering-wheel angle, and of the yaw rate's sign.

A fourth finds a stuck sensor: a value held exactly while what it measures visibly changes
(the yaw rate while ay swings, ax while the speed falls). A fifth, a braking the log's
torques do not explain when it has no brake torques (the spec takes them as 0).

Each gives a message naming the column and the likely cause; the estimator warns with it.
Quantiles, not means, judge the turns: a sliding car and a saturated front axle break the
relations for part of a log without anything being wrong with the sensors.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gripwatch.wheels import WHEEL_NAMES

MIN_SAMPLES = 50
"""Samples that must meet a check's conditions (moving, turning) before it judges."""


def _ratios(num: np.ndarray, den: np.ndarray, mask: np.ndarray) -> np.ndarray | None:
    keep = mask & np.isfinite(num) & np.isfinite(den) & (np.abs(den) > 0)
    if np.count_nonzero(keep) < MIN_SAMPLES:
        return None
    return num[keep] / den[keep]


def _smooth(values: np.ndarray, samples: int) -> np.ndarray:
    return pd.Series(values).rolling(samples, center=True, min_periods=1).mean().to_numpy()


def _runs(same_as_previous: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(starts, stops) of the runs of a sequence, stop inclusive: a run goes on while
    ``same_as_previous[k]`` is true (its first entry is ignored)."""
    starts = np.flatnonzero(np.r_[True, ~same_as_previous[1:]])
    return starts, np.r_[starts[1:], len(same_as_previous)] - 1


def implausible_sensors(frame: pd.DataFrame, rolling_radius: float,
                        wheelbase: float) -> list[str]:
    """Messages for the sensors whose values disagree with the others as no car's do.

    ``rolling_radius`` (m) and ``wheelbase`` (m) are the vehicle file's.
    """
    notes: list[str] = []
    t = frame["t"].to_numpy(dtype=float)
    speed = frame["speed"].to_numpy(dtype=float)
    yaw = frame["yaw_rate"].to_numpy(dtype=float)
    ay = frame["ay"].to_numpy(dtype=float)
    ax = frame["ax"].to_numpy(dtype=float)
    steer = frame["steer"].to_numpy(dtype=float)
    if len(t) < MIN_SAMPLES:
        return notes
    moving = speed > 3.0
    # where the wheels roll free (no hard braking, driving or cornering: no locked or
    # spinning wheel), and where the car turns steadily (a sliding or spinning car's ay is
    # not r V: its vy changes)
    window = max(int(round(0.2 / max(float(np.median(np.diff(t))), 1e-3))), 1)
    yaw_accel = np.gradient(_smooth(yaw, window), t)
    free_rolling = moving & (np.abs(ax) < 1.0) & (np.abs(ay) < 2.0)
    steady_turn = moving & (np.abs(ay) > 1.0) & (np.abs(yaw_accel) < 0.1)

    wheel_ratios = {}
    for w in WHEEL_NAMES:
        col = f"omega_{w}"
        if col in frame:
            ratios = _ratios(frame[col].to_numpy(dtype=float) * rolling_radius, speed,
                             free_rolling)
            if ratios is not None:
                wheel_ratios[col] = float(np.median(ratios))
    # the speed's own evidence of km/h: its rate against ax (3.6), ay against r V (0.28)
    rate = np.gradient(_smooth(speed, window), t)
    longitudinal = _ratios(rate, ax, moving & (np.abs(ax) > 1.0))
    lateral_kmh = _ratios(ay, yaw * speed, steady_turn & (np.abs(yaw * speed) > 0.5))
    speed_kmh_evidence = (
        (longitudinal is not None and 3.0 < np.median(longitudinal) < 4.3)
        or (lateral_kmh is not None and 0.2 < np.percentile(lateral_kmh, 80) < 0.35))

    def near(value, target):
        return abs(value / target - 1.0) < 0.06

    # a rolling wheel's omega R_unloaded / V is 1.00-1.05 (the effective radius is a little
    # under the unloaded one), a driven wheel's on ice up to 1.12 at steady speed; wheel
    # speeds in km/h of rim speed give 3.6 R on every wheel, 1.1-1.37 for the usual radii
    # (0.3-0.38 m), undetectable below R = 0.31 m
    all_kmh = (len(wheel_ratios) > 0 and 3.6 * rolling_radius > 1.1
               and all(near(r, 3.6 * rolling_radius) for r in wheel_ratios.values()))
    bad = {c: r for c, r in wheel_ratios.items() if not 0.8 < r < 1.25 or all_kmh}
    speed_in_kmh = (bool(bad) and len(bad) == len(wheel_ratios)
                    and all(near(r, 1.0 / 3.6) for r in bad.values())
                    and (speed_kmh_evidence or not any(near(r, rolling_radius)
                                                       for r in bad.values())))
    if speed_in_kmh:
        notes.append(f"column 'speed': the wheels' rim speed omega R is {min(bad.values()):.2f}"
                     f"-{max(bad.values()):.2f} of it, as if it were in km/h (0.28); speed"
                     " must be in m/s")
    else:
        for col, ratio in bad.items():
            if 8.0 < ratio < 11.0:
                unit = " (as in rpm: 9.55)"
            elif near(ratio, 3.6 * rolling_radius):
                unit = f" (as a rim speed in km/h: 3.6 R = {3.6 * rolling_radius:.3g})"
            elif near(ratio, rolling_radius):
                unit = f" (as a rim speed in m/s: R = {rolling_radius:.3g})"
            else:
                unit = ""
            notes.append(f"column {col!r}: its rim speed omega R is {ratio:.3g} times the"
                         f" speed, where a rolling wheel's is about 1{unit}; wheel speeds must"
                         " be in rad/s (R the vehicle file's rolling radius,"
                         f" {rolling_radius:.3f} m)")

    if speed_in_kmh:  # the turns' relations take the speed too: one cause, one message
        return notes
    # A car that does not slide turns no faster than its lateral acceleration allows: r V at
    # most a little over the largest ay. Far above it, throughout the turns, r is not in
    # rad/s; within it, the upper quintile of ay / (r V) is near 1 (a sliding car turns
    # more than it accelerates sideways, for much of a sine with dwell on ice).
    centripetal = np.abs(yaw * speed)
    ay_max = float(np.nanpercentile(np.abs(ay), 99))
    turning = steady_turn & (centripetal > 0.5)
    lateral = None
    if np.count_nonzero(turning) >= MIN_SAMPLES and (
            np.median(centripetal[turning]) > 3.0 * max(ay_max, 1.0)):
        notes.append(f"column 'yaw_rate': in turns yaw_rate * speed is"
                     f" {np.median(centripetal[turning]) / max(ay_max, 1.0):.3g} times the"
                     " largest ay, where a car's is at most about 1: as if the yaw rate were"
                     " in deg/s; it must be in rad/s")
    else:
        ratios = _ratios(ay, yaw * speed, turning & (centripetal < 1.5 * ay_max))
        lateral = None if ratios is None else float(np.percentile(ratios, 80))
    if lateral is not None and not 0.5 < lateral < 2.0:
        if lateral < 0.0:
            cause = ("opposite signs: is one of them in a y-right (SAE) convention? ISO 8855"
                     " has y and positive yaw to the left")
        else:
            cause = "ay must be in m/s^2 and the yaw rate in rad/s"
        notes.append(f"columns 'ay' and 'yaw_rate': in steady turns ay is {lateral:.3g} times"
                     f" yaw_rate * speed, where a car's is about 1: {cause}")
    elif lateral is not None:
        # the linear range, the lower tail: a saturated front axle (plowing) takes any
        # steering angle, and a slow ramp steer spends most of its time there
        gains = _ratios(steer * speed, wheelbase * yaw, steady_turn & (np.abs(ay) < 4.0))
        gain = None if gains is None else float(np.percentile(gains, 5))
        if gain is not None and np.median(gains) < 0.0:
            notes.append("column 'steer': in steady turns it has the opposite sign of the yaw"
                         " rate: ISO 8855 steers positive to the left, as the yaw rate")
        elif gain is not None and gain > 6.0:
            notes.append(f"column 'steer': in steady turns it is {gain:.3g} times the kinematic"
                         f" angle L r / V (L = {wheelbase:.3f} m), where a car's is about 1-3:"
                         " as a steering-wheel angle would be (steering ratios are 12-20); the"
                         " log format wants the road-wheel angle")
    return notes


# sensor -> (what must change meanwhile, how much, its unit): a column held exactly while
# that moves is stuck (a sensor that reads the same value in straight driving is not)
_WITNESSES = {
    "yaw_rate": ("ay", 1.0, "m/s^2"), "roll_rate": ("ay", 1.0, "m/s^2"),
    "ay": ("yaw_rate_x_speed", 1.0, "m/s^2"), "ax": ("speed", 1.0, "m/s"),
    "pitch_rate": ("ax", 1.0, "m/s^2"), "speed": ("ax", 1.0, "m/s^2"),
    **{f"omega_{w}": ("speed", 1.0, "m/s") for w in WHEEL_NAMES},
}
STUCK_SECONDS = 2.0
"""How long a sensor must hold one value while its witness moves to count as stuck."""


def stuck_sensors(frame: pd.DataFrame) -> list[str]:
    """Messages for the sensors that hold one exact value for ``STUCK_SECONDS`` or more
    while the car moves and the quantity that drives them changes (a wheel speed of exactly
    0 is a locked wheel's, not a stuck sensor's)."""
    notes: list[str] = []
    t = frame["t"].to_numpy(dtype=float)
    if len(t) < 3:
        return notes
    speed = frame["speed"].to_numpy(dtype=float)
    witnesses = {"yaw_rate_x_speed": frame["yaw_rate"].to_numpy(dtype=float) * speed}
    for column, (witness, change, unit) in _WITNESSES.items():
        if column not in frame or (witness not in frame and witness not in witnesses):
            continue
        values = frame[column].to_numpy(dtype=float)
        other = witnesses.get(witness)
        if other is None:
            other = frame[witness].to_numpy(dtype=float)
        # runs of one exact value (a NaN, a dropout, is never equal: it ends a run)
        starts, stops = _runs(np.r_[False, values[1:] == values[:-1]])
        long = np.flatnonzero(t[stops] - t[starts] >= STUCK_SECONDS)
        for j in long:
            a, b = starts[j], stops[j] + 1
            if column.startswith("omega_") and values[a] == 0.0:
                continue
            seen_speed, seen_other = speed[a:b], other[a:b]
            if not (np.isfinite(seen_speed).any() and np.isfinite(seen_other).any()):
                continue
            moved = float(np.nanmax(seen_other) - np.nanmin(seen_other))
            if np.nanmin(seen_speed) > 3.0 and moved > change:
                notes.append(f"column {column!r}: holds {values[a]:.6g} from t = {t[a]:.6g}"
                             f" to {t[b - 1]:.6g} s while {witness} changes by {moved:.3g}"
                             f" {unit}: a stuck sensor?")
                break
    return notes


def unexplained_deceleration(frame: pd.DataFrame, has_brake_torques: bool, mass: float,
                             radius: float) -> list[str]:
    """A message for 0.5 s of braking (ax below -2 m/s^2) that the log's torques do not
    explain, when it has no brake torques: the spec takes them as 0, and the filter then
    puts the deceleration's force where eq. (7) allows none. ``mass`` (kg) and ``radius``
    (m, the unloaded one) are the vehicle file's."""
    if has_brake_torques or len(frame) < 3:
        return []
    t = frame["t"].to_numpy(dtype=float)
    ax = pd.Series(frame["ax"].to_numpy(dtype=float)).rolling(5, center=True,
                                                               min_periods=1).median()
    ax = ax.to_numpy()
    drive = np.zeros(len(frame))
    for w in WHEEL_NAMES:
        if f"drive_torque_{w}" in frame:
            drive += np.nan_to_num(frame[f"drive_torque_{w}"].to_numpy(dtype=float))
    # a negative drive torque (engine braking, regeneration) explains its share
    braking = (ax < -2.0) & (drive > 0.5 * mass * ax * radius)
    starts, stops = _runs(np.r_[False, braking[1:] == braking[:-1]])
    long = [a for a, b in zip(starts, stops, strict=True)
            if braking[a] and t[b] - t[a] >= 0.5]
    if not long:
        return []
    return [f"the log has no brake torques (brake_torque_XX, taken as 0), yet the car"
            f" decelerates by more than 2 m/s^2 from t = {t[long[0]]:.6g} s: the wheels'"
            " longitudinal forces, the friction and the mass are wrong there; log the brake"
            " torques"]
