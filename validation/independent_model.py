"""Sensor logs from an independent vehicle model, for judging the estimator on a foreign car.

The model is the multi-body model of the CommonRoad vehicle models (``pip install
commonroad-vehicle-models``; Althoff and Wuersching, "CommonRoad: Vehicle Models", 2020,
section 6 and Tab. 6-7), parameter set 2 (a BMW 320i): 29 states, PAC2002-style Magic Formula
tires with combined slip, lateral suspension compliance. gripwatch shares no equations with
it. The logs come out in the format of ``shared/spec/sensor-log.md``, with the sensor noise
that ``shared/data/reference-logs/README.md`` states, so that maneuvers beyond the two
reference logs can be tried (the team keeps more such logs apart; nothing is tuned to these).

Replaying the reference logs' own inputs through this module reproduces their truth closely
(tests: the ramp steer on mu 0.3, its first 12 s, vy within 0.02 m/s, normal forces within
1 %, lateral forces within 3 %; the braking's forces within 0.5 % in steady braking and 2 %
through the pitch transient of its onset) once three choices are made as the reference logs
show them:

- the road friction is ``p_dx1 = p_dy1 = mu`` (the pure-slip peak at any load: the model's
  friction has no load dependence), which is the logs' ``true_mu``;
- the tires see no camber (the reference logs start with 0.1 N of lateral force; with the
  model's camber thrust it is 80 N) and no horizontal or vertical shift of the longitudinal
  curve (free-rolling wheels there turn at exactly vx / R);
- the model's wheel named L is on the ISO right (its wheel speeds use ``vx + T/2 r`` for it),
  and its roll and pitch are the negatives of ISO 8855's.

Fixed-step RK4 at 1 ms in plain Python: about 0.5 s of computing per simulated second.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from gripwatch.wheels import WHEEL_NAMES

try:
    import vehiclemodels.utils.tire_model as _tire_model
    from vehiclemodels.init_mb import init_mb
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
    from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb
except ImportError:  # pragma: no cover - an optional validation dependency
    vehicle_dynamics_mb = None

# gripwatch's fl, fr, rl, rr <- the model's RF, LF, RR, LR (its L is the ISO right side)
WHEEL_ORDER = (1, 0, 3, 2)
# white noise of the reference logs (their README): one standard deviation
NOISE = {"speed": 0.05, "yaw_rate": 0.005, "roll_rate": 0.005, "pitch_rate": 0.005,
         "ax": 0.05, "ay": 0.05, "omega": 0.05}
STEP = 1e-3  # s, RK4
LOG_STEP = 0.01  # s, 100 Hz as the reference logs


def available() -> bool:
    return vehicle_dynamics_mb is not None


@contextlib.contextmanager
def _tires_without_camber():
    """The reference logs' tires: camber 0 in every Magic Formula call of the model."""
    lateral = _tire_model.formula_lateral
    lateral_comb = _tire_model.formula_lateral_comb
    longitudinal = _tire_model.formula_longitudinal
    _tire_model.formula_lateral = lambda a, g, fz, p: lateral(a, 0.0, fz, p)
    _tire_model.formula_lateral_comb = (
        lambda k, a, g, mu, fz, f0, p: lateral_comb(k, a, 0.0, mu, fz, f0, p))
    _tire_model.formula_longitudinal = lambda k, g, fz, p: longitudinal(k, 0.0, fz, p)
    try:
        yield
    finally:
        _tire_model.formula_lateral = lateral
        _tire_model.formula_lateral_comb = lateral_comb
        _tire_model.formula_longitudinal = longitudinal


def parameters(mu: float):
    """Parameter set 2 on a road of peak friction ``mu``."""
    p = parameters_vehicle2()
    p.tire.p_dx1 = mu
    p.tire.p_dy1 = mu
    p.tire.p_hx1 = 0.0
    p.tire.p_vx1 = 0.0
    return p


def _rhs(x, u, p) -> np.ndarray:
    # the model clamps negative wheel spin by writing into its argument: give it a copy
    return np.asarray(vehicle_dynamics_mb(list(x), u, p), dtype=float)


def _rk4(x, u, p, dt):
    k1 = _rhs(x, u, p)
    k2 = _rhs(x + 0.5 * dt * k1, u, p)
    k3 = _rhs(x + 0.5 * dt * k2, u, p)
    k4 = _rhs(x + dt * k3, u, p)
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _torques(p, accel):
    """Per-wheel (drive, brake) torques, N m, of the model's acceleration input (model order).

    The model turns its acceleration input into a drive torque m R a (a > 0) or a brake
    torque, split between the axles by ``T_se`` and ``T_sb``.
    """
    total = p.m * p.R_w * accel
    front_drive, front_brake = 0.5 * p.T_se, 0.5 * p.T_sb
    if total > 0:
        drive = np.array([front_drive, front_drive, 0.5 - front_drive, 0.5 - front_drive])
        return drive * total, np.zeros(4)
    brake = np.array([front_brake, front_brake, 0.5 - front_brake, 0.5 - front_brake])
    return np.zeros(4), -brake * total


def _wheel_kinematics(x, p):
    """Longitudinal slip and slip angle of each wheel (model order), the model's definitions.

    Slip 1 - R omega / u with u the wheel-plane speed; slip angle from the body's lateral
    speed at the axle, corrected by the unsprung axle's roll rate (Althoff and Wuersching,
    section 6).
    """
    vx, r, vy, delta = x[3], x[5], x[10], x[2]
    half_f, half_r = 0.5 * p.T_f, 0.5 * p.T_r
    plane = np.array([
        (vx + half_f * r) * math.cos(delta) + (vy + p.a * r) * math.sin(delta),
        (vx - half_f * r) * math.cos(delta) + (vy + p.a * r) * math.sin(delta),
        vx + half_r * r, vx - half_r * r])
    plane = np.maximum(plane, 0.0)
    slip = 1.0 - p.R_w * x[23:27] / plane
    lat_f = vy + p.a * r - x[14] * (p.R_w - x[16])
    lat_r = vy - p.b * r - x[19] * (p.R_w - x[21])
    angle = np.array([math.atan(lat_f / (vx + half_f * r)) - delta,
                      math.atan(lat_f / (vx - half_f * r)) - delta,
                      math.atan(lat_r / (vx + half_r * r)),
                      math.atan(lat_r / (vx - half_r * r))])
    return slip, angle


def _normal_forces(x, p) -> np.ndarray:
    """Tire deflection times the tire's vertical rate, each wheel (model order)."""
    f = x[16] + p.R_w * (math.cos(x[13]) - 1.0)
    r = x[21] + p.R_w * (math.cos(x[18]) - 1.0)
    return p.K_zt * np.array([f - 0.5 * p.T_f * math.sin(x[13]), f + 0.5 * p.T_f * math.sin(x[13]),
                              r - 0.5 * p.T_r * math.sin(x[18]), r + 0.5 * p.T_r * math.sin(x[18])])


def _tire_forces(x, p, fz):
    """(Fx, Fy) of each wheel in its own frame (model order), by the model's tire functions."""
    slip, angle = _wheel_kinematics(x, p)
    fx = np.empty(4)
    fy = np.empty(4)
    for i in range(4):
        fx0 = _tire_model.formula_longitudinal(slip[i], 0.0, fz[i], p.tire)
        fy0, mu_y = _tire_model.formula_lateral(angle[i], 0.0, fz[i], p.tire)
        fx[i] = _tire_model.formula_longitudinal_comb(slip[i], angle[i], fx0, p.tire)
        fy[i] = _tire_model.formula_lateral_comb(slip[i], angle[i], 0.0, mu_y, fz[i], fy0,
                                                 p.tire)
    return fx, fy


@dataclass(frozen=True)
class Maneuver:
    """Open-loop road-wheel angle, and either an acceleration command or a speed to hold."""

    name: str
    duration: float  # s
    steer: Callable[[float], float]  # rad, of time
    accel: Callable[[float], float] | None = None  # m/s^2 of time; None: hold the speed
    speed: float = 80.0 / 3.6  # m/s, initial (and held)


def _smooth_step(t, t0, width):
    """0 before t0, 1 after t0 + width, a cosine in between."""
    s = min(max((t - t0) / width, 0.0), 1.0)
    return 0.5 - 0.5 * math.cos(math.pi * s)


def _sine_pulse(t, t0, period, amplitude):
    if t0 <= t <= t0 + period:
        return amplitude * math.sin(2.0 * math.pi * (t - t0) / period)
    return 0.0


def maneuvers(mu: float = 0.8) -> dict[str, Maneuver]:
    """The maneuvers tried on the independent model (road-wheel angles, rad).

    The lane change's steering scales with the road's friction, as a driver's would: at
    mu 0.5 the 0.8 road's 0.06 rad spins the car.
    """
    def lane_change(amplitude):
        return lambda t: (_sine_pulse(t, 1.0, 2.2, amplitude)
                          - _sine_pulse(t, 4.0, 2.2, amplitude))

    def sine_dwell(amplitude):
        f = 0.7
        quarter = 0.75 / f

        def steer(t):
            t = t - 1.0
            if t < 0:
                return 0.0
            if t < quarter:
                return amplitude * math.sin(2 * math.pi * f * t)
            if t < quarter + 0.5:
                return -amplitude
            t2 = t - 0.5
            if t2 < 1.0 / f:
                return amplitude * math.sin(2 * math.pi * f * t2)
            return 0.0
        return steer

    return {
        "lane-change": Maneuver("lane-change", 9.0, lane_change(0.075 * mu)),
        "sine-dwell": Maneuver("sine-dwell", 8.0, sine_dwell(0.05 * mu)),
        "step-steer": Maneuver("step-steer", 7.0, lambda t: 0.04 * _smooth_step(t, 1.0, 0.25)),
        "ramp-steer": Maneuver("ramp-steer", 20.0,
                               lambda t: 0.003 * min(max(t - 1.0, 0.0), 16.0)),
        "brake-turn": Maneuver(
            "brake-turn", 8.0, lambda t: 0.02 * _smooth_step(t, 0.5, 1.0),
            accel=lambda t: -3.0 * _smooth_step(t, 3.0, 0.3)),
        "brake": Maneuver("brake", 7.0, lambda t: 0.0,
                          accel=lambda t: -0.25 * 9.81 * _smooth_step(t, 1.0, 0.3)),
        "accelerate": Maneuver("accelerate", 8.0, lambda t: 0.0,
                               accel=lambda t: 1.2 * _smooth_step(t, 1.0, 0.5), speed=12.0),
        "j-turn": Maneuver("j-turn", 6.0, lambda t: 0.09 * _smooth_step(t, 1.0, 0.3)),
    }


def simulate_log(maneuver: Maneuver, mu: float, seed: int = 0) -> pd.DataFrame:
    """A sensor log with truth (the spec's columns) of ``maneuver`` on a road of ``mu``."""
    if not available():
        raise RuntimeError("needs commonroad-vehicle-models (pip install "
                           "commonroad-vehicle-models)")
    p = parameters(mu)
    rng = np.random.default_rng(seed)
    rows = []
    order = list(WHEEL_ORDER)
    with _tires_without_camber():
        x = np.asarray(init_mb([0.0, 0.0, 0.0, maneuver.speed, 0.0, 0.0, 0.0], p), dtype=float)
        for _ in range(int(round(3.0 / STEP))):  # settle on the springs, holding the speed
            x = _rk4(x, [0.0, 2.0 * (maneuver.speed - x[3])], p, STEP)
        x[0] = x[1] = x[4] = 0.0
        speed_error_integral = 0.0
        n = int(round(maneuver.duration / STEP))
        every = int(round(LOG_STEP / STEP))
        for k in range(n + 1):
            t = k * STEP
            if maneuver.accel is None:  # a PI speed controller, as a driver holds the speed
                err = maneuver.speed - x[3]
                speed_error_integral += err * STEP
                accel = 1.0 * err + 0.5 * speed_error_integral
            else:
                accel = maneuver.accel(t)
            steer_next = maneuver.steer(t + STEP)
            if k % every == 0:
                xdot = _rhs(x, [0.0, accel], p)
                fz = _normal_forces(x, p)
                fx, fy = _tire_forces(x, p, fz)
                drive, brake = _torques(p, accel)
                row = {"t": t, "steer": x[2], "speed": math.hypot(x[3], x[10]),
                       "yaw_rate": x[5], "ax": xdot[3] - x[5] * x[10],
                       "ay": xdot[10] + x[5] * x[3], "roll_rate": -x[7], "pitch_rate": -x[9]}
                for j, w in enumerate(WHEEL_NAMES):
                    i = order[j]
                    row[f"omega_{w}"] = x[23 + i]
                    row[f"drive_torque_{w}"] = drive[i]
                    row[f"brake_torque_{w}"] = brake[i]
                row.update(true_vx=x[3], true_vy=x[10], true_roll=-x[6], true_pitch=-x[8])
                for j, w in enumerate(WHEEL_NAMES):
                    i = order[j]
                    row[f"true_omega_{w}"] = x[23 + i]
                    row[f"true_radius_{w}"] = p.R_w
                    row[f"true_fx_{w}"] = fx[i]
                    row[f"true_fy_{w}"] = fy[i]
                    row[f"true_fz_{w}"] = fz[i]
                    row[f"true_mu_{w}"] = mu
                rows.append(row)
            if k == n:
                break
            x = _rk4(x, [(steer_next - x[2]) / STEP, accel], p, STEP)
            if not (np.all(np.isfinite(x)) and x[3] > 1.0):
                raise RuntimeError(f"{maneuver.name} on mu {mu}: the model lost control at "
                                   f"t = {t:.2f} s (spun or stopped)")
    frame = pd.DataFrame(rows)
    for col, sigma in NOISE.items():
        cols = [f"omega_{w}" for w in WHEEL_NAMES] if col == "omega" else [col]
        for c in cols:
            frame[c] = frame[c] + rng.normal(0.0, sigma, len(frame))
    return frame
