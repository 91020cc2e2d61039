"""Standard test maneuvers, as driver input tables for the simulator.

All steering angles are road-wheel angles (rad, positive left); speeds in m/s. Each
builder returns a :class:`Scenario`; :data:`MANEUVERS` maps the command-line names to them.

- ``ramp-steer``: slowly increasing steer at constant speed (ISO 4138, "slowly increasing
  steer" method; NHTSA uses 13.5 deg/s at the hand wheel, about 0.85 deg/s at the road
  wheel with a 16:1 ratio).
- ``step-steer``: ISO 7401 step input, steer rise in 0.15 s to an angle held for 4 s.
- ``sine-dwell``: FMVSS 126 sine with dwell, 0.7 Hz, 500 ms dwell after the third quarter
  period, throttle released, from 80 km/h; amplitude ``scale`` times the road-wheel angle
  that gives 0.3 g in the standard's slowly increasing steer characterisation (or given).
  The standard steps ``scale`` from 1.5 to 6.5; the default 3.0 is a severe run that the
  Table 1 car survives (at 4 it spins on mu 0.8, at 5 it rolls over on mu 1.0: its static
  stability factor t / 2H is 0.84).
- ``lane-change``: ISO 3888-2 severe double lane change, driven by a path-following driver.
- ``brake``: straight braking at a given deceleration.
- ``brake-turn``: ISO 7975 braking in a turn: steady circle (R = 100 m, ay = 5 m/s^2),
  then braking at a given deceleration with the steering held.
- ``split-brake``: straight braking on split friction (left high, right low) with the
  steering held straight and a fixed brake torque (no ABS).
- ``j-turn``: NHTSA-style J-turn for rollover: fast steer to a large angle, held,
  throttle released.
- ``benign``: ten minutes of highway and country-road driving with gentle curves and speed
  changes, for false-alarm tests (ay below 2.5 m/s^2, |ax| below 1.5 m/s^2).
- ``start-stop``: town driving from rest, for false-alarm tests at launches and stops (as a
  real log begins and ends): ``cycles`` times a wait, pulling away at 2 m/s^2 to 50 km/h, a
  gentle curve (ay 1.3 m/s^2), a stop at 2.5 m/s^2 and a wait; each change of
  acceleration takes ``onset`` seconds, as a driver's pedal does.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gripwatch.model.params import GRAVITY
from gripwatch.scenarios.driver import LongMode
from gripwatch.scenarios.road import Road

TABLE_DT = 0.01  # s, resolution of the input tables


@dataclass(frozen=True)
class Scenario:
    """Driver inputs over time, the road, and how the car enters the maneuver."""

    name: str
    duration: float  # s
    initial_speed: float  # m/s
    steer: np.ndarray  # rad, road-wheel angle at t = k * TABLE_DT (open loop)
    long_mode: np.ndarray  # LongMode per table sample
    speed_ref: np.ndarray  # m/s
    accel_ref: np.ndarray  # m/s^2, feed-forward
    drive_torque: np.ndarray  # (n, 4) N m, used in LongMode.TORQUE
    brake_torque: np.ndarray  # (n, 4) N m, used in LongMode.TORQUE
    road: Road = field(default_factory=Road)
    path_x: np.ndarray = field(default_factory=lambda: np.zeros(0))  # m, for path following
    path_y: np.ndarray = field(default_factory=lambda: np.zeros(0))  # m
    description: str = ""

    @property
    def follows_path(self) -> bool:
        return self.path_x.size > 0

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.steer.size) * TABLE_DT


def _grid(duration: float) -> np.ndarray:
    return np.arange(int(round(duration / TABLE_DT)) + 1) * TABLE_DT


def _base(name: str, duration: float, speed: float, road: Road, description: str,
          **tables: np.ndarray) -> Scenario:
    t = _grid(duration)
    n = t.size
    defaults = {
        "steer": np.zeros(n),
        "long_mode": np.full(n, float(LongMode.SPEED)),
        "speed_ref": np.full(n, speed),
        "accel_ref": np.zeros(n),
        "drive_torque": np.zeros((n, 4)),
        "brake_torque": np.zeros((n, 4)),
    }
    defaults.update(tables)
    return Scenario(name=name, duration=float(t[-1]), initial_speed=speed, road=road,
                    description=description, **defaults)


def _smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def _steer_for_curvature(curvature: np.ndarray, speed: np.ndarray | float, wheelbase: float,
                         understeer_gradient: float) -> np.ndarray:
    """rad, the road-wheel angle of a steady turn of ``curvature`` (1/m) at ``speed`` (m/s):
    the kinematic L / R plus the understeer gradient (rad per m/s^2) times a_y = v^2 / R
    (Gillespie 1992, eq. 6-15)."""
    return curvature * (wheelbase + understeer_gradient * np.square(speed))


def ramp_steer(road: Road, speed: float = 80 / 3.6, rate: float = math.radians(0.85),
               duration: float = 25.0, start: float = 1.0, max_steer: float = 0.6) -> Scenario:
    t = _grid(duration)
    steer = np.clip(rate * (t - start), 0.0, max_steer)
    return _base("ramp-steer", duration, speed, road,
                 f"slowly increasing steer at {speed * 3.6:.0f} km/h, {math.degrees(rate):.2f}"
                 " deg/s road-wheel", steer=steer)


def step_steer(road: Road, speed: float = 80 / 3.6, angle: float = math.radians(2.0),
               rise_time: float = 0.15, start: float = 1.0, hold: float = 4.0) -> Scenario:
    duration = start + rise_time + hold
    t = _grid(duration)
    steer = angle * np.clip((t - start) / rise_time, 0.0, 1.0)
    return _base("step-steer", duration, speed, road,
                 f"ISO 7401 step steer to {math.degrees(angle):.1f} deg at {speed * 3.6:.0f} km/h",
                 steer=steer)


def sine_dwell(road: Road, speed: float = 80 / 3.6, amplitude: float | None = None,
               scale: float = 3.0, steer_at_0_3g: float | None = None,
               frequency: float = 0.7, dwell: float = 0.5, start: float = 1.0,
               after: float = 3.0) -> Scenario:
    if amplitude is None:
        if steer_at_0_3g is None:
            raise ValueError("sine-dwell needs an amplitude or the steer angle at 0.3 g")
        amplitude = scale * steer_at_0_3g
    period = 1.0 / frequency
    duration = start + period + dwell + after
    t = _grid(duration)
    tau = t - start
    steer = np.zeros_like(t)
    first = (tau >= 0) & (tau < 0.75 * period)
    steer[first] = amplitude * np.sin(2 * math.pi * frequency * tau[first])
    in_dwell = (tau >= 0.75 * period) & (tau < 0.75 * period + dwell)
    steer[in_dwell] = -amplitude
    last = (tau >= 0.75 * period + dwell) & (tau < period + dwell)
    steer[last] = amplitude * np.sin(2 * math.pi * frequency * (tau[last] - dwell))
    mode = np.where(tau >= 0.0, float(LongMode.COAST), float(LongMode.SPEED))
    return _base("sine-dwell", duration, speed, road,
                 f"FMVSS 126 sine with dwell, amplitude {math.degrees(amplitude):.1f} deg",
                 steer=steer, long_mode=mode)


def lane_change(road: Road, speed: float = 72 / 3.6, vehicle_width: float = 1.8,
                run_in: float = 40.0) -> Scenario:
    """ISO 3888-2 course: sections of 12, 13.5, 11, 12.5 and 12 m; lane 3 offset 1 m
    beyond lane 1's edge. The driver follows a smooth path through the gates' centres."""
    lane1 = 1.1 * vehicle_width + 0.25
    lane3 = vehicle_width + 1.0
    offset = 0.5 * lane1 + 1.0 + 0.5 * lane3
    x0 = run_in
    sections = np.cumsum([0.0, 12.0, 13.5, 11.0, 12.5, 12.0]) + x0
    length = sections[-1] + 60.0
    px = np.linspace(-50.0, length, 4000)
    # Lateral moves span the transition sections plus half of the gates on either side.
    up = _smoothstep((px - (sections[0] + 6.0)) / (sections[2] + 5.5 - sections[0] - 6.0))
    down = _smoothstep((px - (sections[3] - 5.5)) / (sections[4] + 6.0 - sections[3] + 5.5))
    py = offset * (up - down)
    duration = (length - 20.0) / speed
    scenario = _base("lane-change", duration, speed, road,
                     f"ISO 3888-2 double lane change at {speed * 3.6:.0f} km/h")
    return dataclasses.replace(scenario, path_x=px, path_y=py)


def brake(road: Road, speed: float = 100 / 3.6, deceleration: float = 0.6 * GRAVITY,
          start: float = 1.0, final_speed: float = 2.0) -> Scenario:
    braking = (speed - final_speed) / deceleration
    duration = start + braking + 0.5
    t = _grid(duration)
    tau = np.clip(t - start, 0.0, braking)
    vref = speed - deceleration * tau
    aref = np.where((t >= start) & (t <= start + braking), -deceleration, 0.0)
    return _base("brake", duration, speed, road,
                 f"straight braking at {deceleration:.1f} m/s^2 from {speed * 3.6:.0f} km/h",
                 speed_ref=vref, accel_ref=aref)


def brake_turn(road: Road, radius: float = 100.0, lateral_acceleration: float = 5.0,
               deceleration: float = 4.0, circle_time: float = 6.0,
               wheelbase: float = 3.048, understeer_gradient: float = 0.004,
               final_speed: float = 5.0) -> Scenario:
    speed = math.sqrt(lateral_acceleration * radius)
    # Steady circle: a path-free open-loop angle from the bicycle model, refined by a
    # slow ramp-in so that the car settles.
    steer0 = wheelbase / radius + understeer_gradient * lateral_acceleration
    braking = (speed - final_speed) / deceleration
    duration = circle_time + braking
    t = _grid(duration)
    steer = steer0 * _smoothstep(t / 2.0)
    tau = np.clip(t - circle_time, 0.0, braking)
    vref = speed - deceleration * tau
    aref = np.where((t >= circle_time) & (t <= circle_time + braking), -deceleration, 0.0)
    return _base("brake-turn", duration, speed, road,
                 f"ISO 7975 braking in a turn: R {radius:.0f} m, ay {lateral_acceleration:.1f}"
                 f" m/s^2, braking {deceleration:.1f} m/s^2",
                 steer=steer, speed_ref=vref, accel_ref=aref)


def split_brake(road: Road, speed: float = 80 / 3.6, brake_torque_front: float = 1400.0,
                brake_torque_rear: float = 700.0, start: float = 1.0,
                duration: float = 5.0) -> Scenario:
    t = _grid(duration)
    on = _smoothstep((t - start) / 0.2)
    brake_tab = np.outer(on, [brake_torque_front, brake_torque_front, brake_torque_rear,
                              brake_torque_rear])
    mode = np.where(t >= start, float(LongMode.TORQUE), float(LongMode.SPEED))
    return _base("split-brake", duration, speed, road,
                 f"split-mu braking from {speed * 3.6:.0f} km/h, mu left {road.mu_left},"
                 f" right {road.mu_right}, steering held",
                 long_mode=mode, brake_torque=brake_tab)


def j_turn(road: Road, speed: float = 80 / 3.6, angle: float = math.radians(3.0),
           rise_time: float = 0.25, start: float = 1.0, hold: float = 4.0) -> Scenario:
    duration = start + rise_time + hold
    t = _grid(duration)
    steer = angle * np.clip((t - start) / rise_time, 0.0, 1.0)
    mode = np.where(t >= start, float(LongMode.COAST), float(LongMode.SPEED))
    return _base("j-turn", duration, speed, road,
                 f"J-turn to {math.degrees(angle):.1f} deg road-wheel at {speed * 3.6:.0f} km/h",
                 steer=steer, long_mode=mode)


def benign(road: Road, duration: float = 600.0, wheelbase: float = 3.048,
           understeer_gradient: float = 0.004) -> Scenario:
    """Highway (30 m/s, radii >= 800 m) then country road (20 m/s, radii >= 250 m)."""
    t = _grid(duration)
    half = 0.5 * duration
    speed = np.where(t < half, 30.0, 20.0)
    # Speed changes at 0.5 m/s^2.
    ramp = np.clip((t - half) / 20.0, 0.0, 1.0)
    speed = 30.0 - 10.0 * ramp
    accel = np.where((t > half) & (t < half + 20.0), -0.5, 0.0)
    curvature = np.zeros_like(t)
    # Curves as smooth bumps of curvature: (start s, length s, radius m, sign).
    curves = [(30, 25, 1200, 1), (80, 30, 900, -1), (140, 20, 800, 1), (200, 35, 1500, -1),
              (250, 25, 1000, 1), (320, 15, 300, 1), (350, 12, 250, -1), (390, 20, 400, 1),
              (430, 10, 260, -1), (470, 18, 350, 1), (510, 14, 280, -1), (550, 20, 500, 1)]
    for start, length, radius, sign in curves:
        s = (t - start) / length
        inside = (s >= 0) & (s <= 1)
        curvature[inside] += sign / radius * np.sin(math.pi * s[inside]) ** 2
    steer = _steer_for_curvature(curvature, speed, wheelbase, understeer_gradient)
    return _base("benign", duration, 30.0, road,
                 "ten minutes of highway and country-road driving with gentle curves",
                 steer=steer, speed_ref=speed, accel_ref=accel)


def start_stop(road: Road, speed: float = 50 / 3.6, acceleration: float = 2.0,
               deceleration: float = 2.5, curve_radius: float = 150.0, wait: float = 3.0,
               cruise: float = 10.0, cycles: int = 2, onset: float = 0.5,
               wheelbase: float = 3.048, understeer_gradient: float = 0.004) -> Scenario:
    """Wait, pull away, cruise through a curve, stop; ``cycles`` times, then a last wait."""
    if (cycles < 1 or speed <= 0 or acceleration <= 0 or deceleration <= 0 or onset < 0
            or wait < 0 or cruise < 0 or curve_radius <= 0):
        raise ValueError("start-stop needs cycles >= 1; positive speed, acceleration, "
                         "deceleration and curve_radius; onset, wait and cruise >= 0")
    launch = speed / acceleration + onset  # the onsets' half-ramps cost onset / 2 each
    stop = speed / deceleration + onset
    cycle = wait + launch + cruise + stop
    duration = cycles * cycle + wait
    t = _grid(duration)
    accel = np.zeros_like(t)
    curvature = np.zeros_like(t)
    ramp = max(onset, TABLE_DT)
    for c in range(cycles):
        t0 = c * cycle + wait
        t_stop = t0 + launch + cruise
        for start, end, level in ((t0, t0 + launch, acceleration),
                                  (t_stop, t_stop + stop, -deceleration)):
            accel += level * (_smoothstep((t - start) / ramp)
                              - _smoothstep((t - end + ramp) / ramp))
        s = (t - (t0 + launch + 0.1 * cruise)) / (0.8 * cruise)
        inside = (s >= 0) & (s <= 1)
        curvature[inside] += (-1) ** c / curve_radius * np.sin(math.pi * s[inside]) ** 2
    speed_ref = np.clip(np.cumsum(accel) * TABLE_DT, 0.0, speed)
    accel = np.where((speed_ref <= 0.0) & (accel < 0.0), 0.0, accel)
    steer = _steer_for_curvature(curvature, speed_ref, wheelbase, understeer_gradient)
    return _base("start-stop", duration, 0.0, road,
                 f"{cycles} x pull away to {speed * 3.6:.0f} km/h, curve, stop",
                 steer=steer, speed_ref=speed_ref, accel_ref=accel)


ManeuverBuilder = Callable[..., Scenario]

MANEUVERS: dict[str, ManeuverBuilder] = {
    "ramp-steer": ramp_steer,
    "step-steer": step_steer,
    "sine-dwell": sine_dwell,
    "lane-change": lane_change,
    "brake": brake,
    "brake-turn": brake_turn,
    "split-brake": split_brake,
    "j-turn": j_turn,
    "benign": benign,
    "start-stop": start_stop,
}
