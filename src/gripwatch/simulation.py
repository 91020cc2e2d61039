"""The simulator: runs a maneuver on the 14-DOF model and writes the sensor log.

``simulate("ramp-steer", mu=0.3)`` returns a pandas DataFrame in the sensor-log format of
``shared/spec/sensor-log.md``: the sensor channels (with seeded noise and bias unless
``noise=False``) and every ``true_`` column, plus a few extra truth columns (``true_x``,
``true_y``, ``true_yaw``, ``true_yaw_rate``, ``true_ax``, ``true_ay``, ``true_heave``,
``true_steer``, ``true_kappa_XX``, ``true_alpha_XX``) that the format carries through.

The model integrates at ``dt`` (1 ms by default) with RK4, the driver acting every step,
and the log is sampled every ``round(1 / (rate dt))`` steps. Long runs show a progress bar.
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numba import njit

from gripwatch import compiled
from gripwatch.model import dynamics as _dynamics
from gripwatch.model.dynamics import (
    AIR_DENSITY,
    DEFAULT_DRAG_AREA,
    N_WORK,
    initial_state,
    pack_vehicle,
    rhs_into,
    rk4_step,
)
from gripwatch.model.params import (
    GRAVITY,
    Vehicle,
    VehicleFileError,
    load_vehicle,
    static_wheel_loads,
)
from gripwatch.model.state import BRAKE, DRIVE, N_AUX, N_INPUTS, N_STATES, OMEGA, A, S, U
from gripwatch.scenarios import driver as _driver
from gripwatch.scenarios import maneuvers as _maneuvers
from gripwatch.scenarios import road as _road
from gripwatch.scenarios.driver import CP, CS, N_CP, N_CS, driver_inputs_into
from gripwatch.scenarios.maneuvers import MANEUVERS, TABLE_DT, Scenario, ramp_steer
from gripwatch.scenarios.road import Road
from gripwatch.sensors import NO_NOISE, SensorNoise, add_sensor_noise
from gripwatch.tire import load_tire
from gripwatch.wheels import WHEEL_NAMES

compiled.refresh_cache(__file__, [_dynamics, _driver, _maneuvers, _road,
                                  *_dynamics.DEPENDENCIES])


@dataclasses.dataclass(frozen=True)
class DriverSettings:
    """How the simulated car is driven (not part of the vehicle file)."""

    front_drive_share: float = 1.0  # the paper: drive torque on the front wheels
    front_brake_share: float = 0.65
    max_drive_torque: float = 4000.0  # N m at the wheels, total
    max_brake_torque: float = 12000.0  # N m, total
    speed_gain: float = 1.5  # 1/s
    speed_integral_gain: float = 0.5  # 1/s^2
    preview_time: float = 0.55  # s, pure-pursuit look-ahead
    min_preview: float = 4.0  # m
    max_steer: float = 0.6  # rad, road wheel
    max_steer_rate: float = 1.2  # rad/s, road wheel (about 1100 deg/s at the hand wheel)
    drag_area: float = DEFAULT_DRAG_AREA  # m^2, C_d A


def pack_driver(vehicle: Vehicle, settings: DriverSettings, follows_path: bool) -> np.ndarray:
    cp = np.zeros(N_CP)
    cp[CP.KP_SPEED] = settings.speed_gain
    cp[CP.KI_SPEED] = settings.speed_integral_gain
    cp[CP.FRONT_DRIVE_SHARE] = settings.front_drive_share
    cp[CP.FRONT_BRAKE_SHARE] = settings.front_brake_share
    cp[CP.MAX_DRIVE] = settings.max_drive_torque
    cp[CP.MAX_BRAKE] = settings.max_brake_torque
    cp[CP.PREVIEW_TIME] = settings.preview_time
    cp[CP.MIN_PREVIEW] = settings.min_preview
    cp[CP.WHEELBASE] = vehicle.geometry.wheelbase
    cp[CP.CG_TO_REAR] = vehicle.geometry.cg_to_rear_axle
    cp[CP.MAX_STEER] = settings.max_steer
    cp[CP.MAX_STEER_RATE] = settings.max_steer_rate
    cp[CP.RADIUS] = vehicle.tire.unloaded_radius
    cp[CP.MASS] = vehicle.mass.total
    cp[CP.DRAG] = 0.5 * AIR_DENSITY * settings.drag_area  # the driver knows the drag
    cp[CP.PATH_MODE] = 1.0 if follows_path else 0.0
    return cp


RUNNING, DIVERGED, ROLLED_OVER = 0, 1, 2
ROLLOVER_ANGLE = 0.7  # rad: past this the car is on its side and the small-angle model ends


@njit(cache=True)
def _run_chunk(x, t0, n_steps, dt, decimation, step0, vp, wp, tires, road, steer_tab, mode_tab,
               vref_tab, aref_tab, drive_tab, brake_tab, path_x, path_y, cp, cs,
               out_x, out_u, out_aux, out_acc, sample0):
    """Integrate ``n_steps`` steps from ``x`` at ``t0``; store every ``decimation``-th state.

    ``step0`` is the global index of the first step, so sampling is independent of how the
    run is chunked. Returns the final state, the number of samples written, the status
    (RUNNING, DIVERGED or ROLLED_OVER) and the number of steps taken.
    """
    aux = np.zeros((N_AUX, 4))
    work = np.zeros((N_WORK, N_STATES))
    u = np.zeros(N_INPUTS)
    xdot = np.zeros(N_STATES)
    x = x.copy()
    written = 0
    for k in range(n_steps):
        t = t0 + k * dt
        driver_inputs_into(t, dt, x, TABLE_DT, steer_tab, mode_tab, vref_tab, aref_tab,
                           drive_tab, brake_tab, path_x, path_y, cp, cs, u)
        if (step0 + k) % decimation == 0:
            rhs_into(x, u, vp, wp, tires, road, aux, xdot)
            j = sample0 + written
            out_x[j] = x
            out_u[j] = u
            out_aux[j] = aux
            # Acceleration of the CG in the vehicle frame, gravity removed (spec: ax, ay).
            out_acc[j, 0] = xdot[S.VX] - x[S.YAW_RATE] * x[S.VY]
            out_acc[j, 1] = xdot[S.VY] + x[S.YAW_RATE] * x[S.VX]
            written += 1
        rk4_step(x, u, dt, vp, wp, tires, road, aux, work)
        if not np.isfinite(x[S.VX] + x[S.ROLL] + x[OMEGA] + x[OMEGA + 3]):
            return x, written, DIVERGED, k
        if abs(x[S.ROLL]) > ROLLOVER_ANGLE:
            return x, written, ROLLED_OVER, k
    return x, written, RUNNING, n_steps


class SimulationError(RuntimeError):
    """The integration diverged or the inputs are unusable."""


def _check_path(path_x: np.ndarray, path_y: np.ndarray) -> None:
    """A path to follow: as many y as x, finite, x non-decreasing (the driver interpolates y
    at a preview x, compiled, without checks of its own)."""
    if path_x.ndim != 1 or path_x.shape != path_y.shape:
        raise SimulationError(f"the scenario's path has {path_x.size} x and {path_y.size} y "
                              "points: they must pair up")
    if not (np.all(np.isfinite(path_x)) and np.all(np.isfinite(path_y))):
        raise SimulationError("the scenario's path holds a NaN or infinite point")
    if np.any(np.diff(path_x) < 0.0):
        k = int(np.flatnonzero(np.diff(path_x) < 0.0)[0]) + 1
        raise SimulationError(f"the scenario's path x decreases at point {k} "
                              f"({path_x[k - 1]:g} -> {path_x[k]:g} m): it must not")


def tire_coefficients(vehicle: Vehicle) -> np.ndarray:
    """(4, n) coefficient rows of the vehicle's tire, mirrored for the right-hand side."""
    prop = vehicle.tire.property_file
    if prop is not None and not Path(prop).is_file():
        raise VehicleFileError(f"{vehicle.source or vehicle.name}: [tire] property_file "
                               f"{str(prop)!r} does not "
                               "exist (the simulator needs the tire's .tir file; the estimator "
                               "does not)")
    tire = load_tire(prop)
    if vehicle.tire.model == "dugoff":
        # Dugoff's tire with the Magic Formula tire's slopes at the mean static load.
        tire = tire.to_dugoff(float(static_wheel_loads(vehicle).mean()))
    rows = [tire.coefficients_for_side("left" if name.endswith("l") else "right")
            for name in WHEEL_NAMES]
    return np.ascontiguousarray(np.vstack(rows))


def steer_at_0_3g(vehicle: Vehicle, speed: float = 80 / 3.6, dt: float = 0.001) -> float:
    """FMVSS 126 characterisation: road-wheel angle at 0.3 g in slowly increasing steer.

    Linear regression of steer against lateral acceleration over 0.1-0.375 g in a ramp
    steer at 80 km/h on a high-friction road (49 CFR 571.126, S7.6).
    """
    scenario = ramp_steer(Road.uniform(1.0), speed=speed, duration=6.0)
    frame = run_scenario(scenario, vehicle, rate=100.0, dt=dt, noise=None)
    ay = frame["true_ay"].to_numpy()
    steer = frame["true_steer"].to_numpy()
    sel = (ay > 0.1 * GRAVITY) & (ay < 0.375 * GRAVITY)
    if sel.sum() < 10:
        raise SimulationError("the characterisation ramp did not reach 0.375 g")
    slope, intercept = np.polyfit(ay[sel], steer[sel], 1)
    return float(slope * 0.3 * GRAVITY + intercept)


def build_scenario(maneuver: str, mu: float = 0.8, vehicle: Vehicle | None = None,
                   **options: Any) -> Scenario:
    """The named maneuver on a road of friction ``mu`` (or ``road=Road(...)``)."""
    if maneuver not in MANEUVERS:
        raise ValueError(f"unknown maneuver {maneuver!r}; choose from {', '.join(MANEUVERS)}")
    vehicle = vehicle or load_vehicle()
    road = options.pop("road", None)
    if road is None:
        if maneuver == "split-brake":
            road = Road.split_mu(mu_left=mu, mu_right=options.pop("mu_low", 0.2))
        else:
            road = Road.uniform(mu)
    if maneuver == "sine-dwell" and "amplitude" not in options and "steer_at_0_3g" not in options:
        options["steer_at_0_3g"] = steer_at_0_3g(vehicle)
    if maneuver in ("brake-turn", "benign"):
        options.setdefault("wheelbase", vehicle.geometry.wheelbase)
    return MANEUVERS[maneuver](road, **options)


def simulate(
    maneuver: str | Scenario,
    *,
    mu: float = 0.8,
    vehicle: Vehicle | str | Path | None = None,
    rate: float = 100.0,
    seed: int = 0,
    noise: bool | SensorNoise = True,
    dt: float = 0.001,
    driver: DriverSettings | None = None,
    progress: bool = False,
    **maneuver_options: Any,
) -> pd.DataFrame:
    """Simulate a maneuver and return its sensor log with ground truth (a DataFrame).

    ``maneuver`` is a name from :data:`gripwatch.scenarios.maneuvers.MANEUVERS` or a
    :class:`Scenario`; ``mu`` the road's peak friction; ``rate`` the log rate in Hz;
    ``dt`` the integration step in s. Extra keyword arguments go to the maneuver builder
    (``speed=``, ``angle=``, ``deceleration=``, ``road=Road(...)``...).
    """
    if not isinstance(vehicle, Vehicle):
        vehicle = load_vehicle(vehicle)
    if isinstance(maneuver, Scenario):
        scenario = maneuver
    else:
        scenario = build_scenario(maneuver, mu=mu, vehicle=vehicle, **maneuver_options)
    if noise is True:
        noise_model: SensorNoise | None = SensorNoise()
    elif noise is False:
        noise_model = None
    else:
        noise_model = noise
    return run_scenario(scenario, vehicle, rate=rate, dt=dt, noise=noise_model, seed=seed,
                        driver=driver, progress=progress)


def run_scenario(scenario: Scenario, vehicle: Vehicle, *, rate: float = 100.0,
                 dt: float = 0.001, noise: SensorNoise | None = None, seed: int = 0,
                 driver: DriverSettings | None = None, progress: bool = False) -> pd.DataFrame:
    if not (0 < dt <= 0.01):
        raise ValueError(f"integration step dt must be in (0, 0.01] s, got {dt}")
    decimation = int(round(1.0 / (rate * dt)))
    if decimation < 1 or abs(decimation * dt * rate - 1.0) > 1e-6:
        raise ValueError(f"log rate {rate} Hz must divide the integration rate {1 / dt:g} Hz")
    driver = driver or DriverSettings()
    vp, wp = pack_vehicle(vehicle, drag_area=driver.drag_area)
    tires = tire_coefficients(vehicle)
    road = scenario.road.pack()
    cp = pack_driver(vehicle, driver, scenario.follows_path)
    cs = np.zeros(N_CS)
    x = initial_state(vehicle, scenario.initial_speed, tires)
    cs[CS.STEER] = scenario.steer[0]
    path_x = scenario.path_x if scenario.follows_path else np.zeros(2)
    path_y = scenario.path_y if scenario.follows_path else np.zeros(2)
    if scenario.follows_path:
        _check_path(path_x, path_y)

    n_steps = int(round(scenario.duration / dt))
    n_samples = (n_steps - 1) // decimation + 1
    out_x = np.zeros((n_samples, N_STATES))
    out_u = np.zeros((n_samples, N_INPUTS))
    out_aux = np.zeros((n_samples, N_AUX, 4))
    out_acc = np.zeros((n_samples, 2))
    tables = (scenario.steer, scenario.long_mode, scenario.speed_ref, scenario.accel_ref,
              np.ascontiguousarray(scenario.drive_torque),
              np.ascontiguousarray(scenario.brake_torque))

    chunk = max(decimation, int(round(1.0 / dt)))  # one simulated second per call
    written = 0
    step = 0
    rolled_over_at = None
    bar = _progress(n_steps * dt, scenario.name) if progress else None
    try:
        while step < n_steps:
            n = min(chunk, n_steps - step)
            x, count, status, taken = _run_chunk(
                x, step * dt, n, dt, decimation, step, vp, wp, tires, road, *tables, path_x,
                path_y, cp, cs, out_x, out_u, out_aux, out_acc, written)
            written += count
            step += taken
            if status == DIVERGED:
                raise SimulationError(
                    f"{scenario.name}: the integration diverged at t = {step * dt:.3f} s;"
                    " try a smaller dt"
                )
            if status == ROLLED_OVER:
                warnings.warn(f"{scenario.name}: the car rolled over at t = {step * dt:.2f} s;"
                              " the log ends there", stacklevel=2)
                rolled_over_at = step * dt
                break
            if bar is not None:
                bar[0].update(bar[1], completed=step * dt)
    finally:
        if bar is not None:
            bar[0].stop()
    frame = _to_frame(out_x[:written], out_u[:written], out_aux[:written], out_acc[:written],
                      decimation * dt, noise, seed)
    frame.attrs["maneuver"] = scenario.name
    frame.attrs["description"] = scenario.description
    frame.attrs["rolled_over_at"] = rolled_over_at
    return frame


def _progress(total: float, name: str):
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    bar = Progress(TextColumn(f"simulating {name}"), BarColumn(),
                   TextColumn("{task.completed:.0f}/{task.total:.0f} s"), TimeRemainingColumn(),
                   transient=True)
    task = bar.add_task(name, total=total)
    bar.start()
    return bar, task


def _to_frame(xs, us, auxs, accs, sample_dt, noise, seed) -> pd.DataFrame:
    n = xs.shape[0]
    t = np.arange(n) * sample_dt
    speed = np.hypot(xs[:, S.VX], xs[:, S.VY])
    clean: dict[str, np.ndarray] = {
        "t": t,
        "steer": us[:, U.STEER].copy(),
        "speed": speed,
        "yaw_rate": xs[:, S.YAW_RATE].copy(),
        "ax": accs[:, 0].copy(),
        "ay": accs[:, 1].copy(),
        "roll_rate": xs[:, S.ROLL_RATE].copy(),
        "pitch_rate": xs[:, S.PITCH_RATE].copy(),
    }
    for i, w in enumerate(WHEEL_NAMES):
        clean[f"omega_{w}"] = xs[:, OMEGA + i].copy()
    for i, w in enumerate(WHEEL_NAMES):
        clean[f"drive_torque_{w}"] = us[:, DRIVE + i].copy()
    for i, w in enumerate(WHEEL_NAMES):
        clean[f"brake_torque_{w}"] = us[:, BRAKE + i].copy()
    if noise is not None:
        sensed = add_sensor_noise(clean, noise, np.random.default_rng(seed))
    else:
        sensed = add_sensor_noise(clean, NO_NOISE, np.random.default_rng(seed))
    columns = dict(sensed)
    columns["true_vx"] = xs[:, S.VX]
    columns["true_vy"] = xs[:, S.VY]
    columns["true_roll"] = xs[:, S.ROLL]
    columns["true_pitch"] = xs[:, S.PITCH]
    per_wheel = [("omega", None), ("radius", A.RADIUS), ("fx", A.FX), ("fy", A.FY),
                 ("fz", A.FZ), ("mu", A.MU)]
    for name, row in per_wheel:
        for i, w in enumerate(WHEEL_NAMES):
            columns[f"true_{name}_{w}"] = xs[:, OMEGA + i] if row is None else auxs[:, row, i]
    columns["true_x"] = xs[:, S.X]
    columns["true_y"] = xs[:, S.Y]
    columns["true_yaw"] = xs[:, S.YAW]
    columns["true_yaw_rate"] = xs[:, S.YAW_RATE]
    columns["true_ax"] = accs[:, 0]
    columns["true_ay"] = accs[:, 1]
    columns["true_heave"] = xs[:, S.HEAVE]
    columns["true_steer"] = us[:, U.STEER]
    for i, w in enumerate(WHEEL_NAMES):
        columns[f"true_kappa_{w}"] = auxs[:, A.KAPPA, i]
    for i, w in enumerate(WHEEL_NAMES):
        columns[f"true_alpha_{w}"] = auxs[:, A.ALPHA, i]
    return pd.DataFrame(columns)


def perturbed_vehicle(vehicle: Vehicle, mass_factor: float = 1.05,
                      inertia_factor: float = 1.10,
                      cg_height_factor: float = 1.0) -> Vehicle:
    """A 'true' car that differs from the nominal one, for estimator tests with mismatch."""
    m = vehicle.mass
    i = vehicle.inertia
    g = vehicle.geometry
    return vehicle.replace(
        mass={"total": m.total * mass_factor, "sprung": m.sprung * mass_factor,
              "unsprung_front": m.unsprung_front * mass_factor,
              "unsprung_rear": m.unsprung_rear * mass_factor},
        inertia={"yaw": i.yaw * inertia_factor, "pitch": i.pitch * inertia_factor,
                 "roll": i.roll * inertia_factor},
        geometry={"cg_height_front": g.cg_height_front * cg_height_factor,
                  "cg_height_rear": g.cg_height_rear * cg_height_factor},
    )
