"""The 14-degree-of-freedom vehicle model: right-hand side and a fixed-step RK4.

Degrees of freedom (paper, section 2): longitudinal, lateral and yaw motion of the whole
car; heave, pitch and roll of the sprung mass; the vertical motion of each of the four
unsprung masses; the spin of each wheel. Transient tire slip (one relaxation state per
wheel and direction) and the planar position complete the state (:mod:`.state`).

Derived by Newton-Euler in ISO 8855 axes (x forward, y left, z up; pitch nose down
positive, roll right side down positive). Per-wheel corner positions ``(x_i, y_i)`` are
relative to the CG; front wheels are steered by ``delta``. Where this departs from the
paper's printed equations (see ``shared/spec/paper-notes.md``):

- Eq. (1), (2): ``yaw_rate * v`` stands outside the ``1/m`` bracket, and a front wheel's
  lateral body-frame force is ``Fx sin(delta) + Fy cos(delta)`` (the paper prints ``-``).
  Aerodynamic drag ``c_d vx |vx|`` acts on the body (not in the paper).
- Eq. (3) is used as printed, written as ``sum(x_i Fy_b,i - y_i Fx_b,i)``.
- Eq. (4)-(6): the paper lumps tire and suspension into K, B; here each corner has its
  suspension (K_i, B_i) between sprung and unsprung mass and the tire's vertical
  stiffness below (Gillespie 1992, ch. 5; the standard 7-DOF ride model). Rear corner
  displacements use ``L_r`` (the paper prints ``L_f``). Every wheel's longitudinal ground
  force pitches the body the same way (arm = CG height above ground, ``h_i + R_i``); the
  roll moment is ``sum (h_i + R_i) Fy_b,i``; both subtract the unsprung masses' own
  inertia force (arm ``h_i``) so that the steady-state load transfer equals the whole
  car's ``m a H_cg / L`` exactly. Pitch and roll carry the gravity moment of the
  displaced sprung mass, ``m_b g h sin(angle)`` (destabilising). Pitch is nose-down
  positive (ISO), the paper's is nose-up.
- Inertial coupling of roll and pitch accelerations into the planar equations is
  neglected (the planar equations treat the car as one rigid body), as in the paper.
- Eq. (7): brake torque opposes rotation and can only bring the wheel towards rest: it
  is ``T_b * clip(omega / omega_lock, -1, 1)``, so a brake never spins a wheel backwards
  (a locked wheel creeps at most at ``omega_lock``).
- Tire forces come from :func:`gripwatch.tire.tire_forces` on transient slips with first-
  order relaxation (Pacejka 2012, sec. 7.2.1: ``sigma dkappa'/dt + |V_x| kappa' = -V_sx``),
  which stays well defined down to standstill. The rolling radius follows from the tire's
  deflection (:func:`gripwatch.tire.rolling_radius`); a normal force never pulls (a lifted
  wheel, ``Fz = 0``, makes no force).

Static equilibrium: ``L_f`` and ``L_r`` are taken from the whole car's CG, and the sprung
mass is distributed between the axles so that the static axle loads are exactly
``m g L_r / L`` and ``m g L_f / L``; the sprung CG (a few mm from the whole car's for the
Table 1 car) is placed at the whole car's in the pitch equation.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit

from gripwatch import compiled
from gripwatch.compiled import NO_REFCOUNT
from gripwatch.model import state as _state
from gripwatch.model.params import GRAVITY, Vehicle, static_wheel_loads
from gripwatch.model.state import (
    BRAKE,
    DRIVE,
    N_AUX,
    N_STATES,
    OMEGA,
    SLIP_X,
    SLIP_Y,
    WHEEL_VZ,
    WHEEL_Z,
    A,
    S,
    U,
)
from gripwatch.scenarios import road as _road
from gripwatch.scenarios.road import road_grade, road_height, road_mu
from gripwatch.tire import dispatch as _dispatch
from gripwatch.tire import dugoff as _dugoff
from gripwatch.tire import kinds as _kinds
from gripwatch.tire import magic_formula as _magic_formula
from gripwatch.tire import relaxation_lengths, rolling_radius, tire_forces

# Modules whose compiled functions this module's compiled functions call.
DEPENDENCIES = (_state, _road, _dispatch, _dugoff, _kinds, _magic_formula)
compiled.refresh_cache(__file__, DEPENDENCIES)



class VP(IntEnum):
    """Vehicle-level scalar parameters packed for the compiled code."""

    MASS = 0
    SPRUNG_MASS = 1
    YAW_INERTIA = 2
    PITCH_INERTIA = 3
    ROLL_INERTIA = 4
    WHEEL_INERTIA = 5
    GRAVITY = 6
    DRAG = 7  # 0.5 rho C_d A, kg/m
    PITCH_GRAVITY_ARM = 8  # m_b g h, N m/rad (pitch)
    ROLL_GRAVITY_ARM = 9  # m_b g h, N m/rad (roll)
    TIRE_VERTICAL_STIFFNESS = 10  # N/m
    TIRE_VERTICAL_DAMPING = 11  # N s/m
    UNLOADED_RADIUS = 12  # m
    OMEGA_LOCK = 13  # rad/s, brake friction regularisation
    CAMBER = 14  # rad, static camber (left and right mirrored), 0 by default
    MAX_SLIP_RATE = 15  # 1/s, largest |V|/sigma of the transient slip states
    LOW_SPEED = 16  # m/s, below which the tire's zero-slip offsets fade out
    MIN_SLIP_SPEED = 17  # m/s, smallest speed dividing the quasi-static slip


N_VP = len(VP)


class WP(IntEnum):
    """Per-wheel parameters: rows of a (N_WP, 4) array, columns in Wheel order."""

    X = 0  # m, longitudinal position from the CG
    Y = 1  # m, lateral position from the CG (left positive)
    SPRING = 2  # N/m
    DAMPER = 3  # N s/m
    UNSPRUNG_MASS = 4  # kg
    CG_HEIGHT = 5  # m, sprung CG above the wheel centre (h_i)
    FZ_STATIC = 6  # N, static normal force
    STEERED = 7  # 1 for front wheels
    SIDE = 8  # +1 left, -1 right


N_WP = len(WP)

DEFAULT_DRAG_AREA = 0.7  # m^2, C_d A of a mid-size sedan (C_d 0.30, A 2.3 m^2)
AIR_DENSITY = 1.2  # kg/m^3


def pack_vehicle(
    vehicle: Vehicle,
    drag_area: float = DEFAULT_DRAG_AREA,
    tire_vertical_damping: float = 50.0,
    omega_lock: float = 1.0,
    max_slip_rate: float = 400.0,
    low_speed: float = 3.0,
    min_slip_speed: float = 2.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Vehicle-level and per-wheel parameter arrays for :func:`rhs`."""
    m = vehicle.mass
    g = vehicle.geometry
    L = g.wheelbase
    vp = np.zeros(N_VP)
    vp[VP.MASS] = m.total
    vp[VP.SPRUNG_MASS] = m.sprung
    vp[VP.YAW_INERTIA] = vehicle.inertia.yaw
    vp[VP.PITCH_INERTIA] = vehicle.inertia.pitch
    vp[VP.ROLL_INERTIA] = vehicle.inertia.roll
    vp[VP.WHEEL_INERTIA] = vehicle.inertia.wheel
    vp[VP.GRAVITY] = GRAVITY
    vp[VP.DRAG] = 0.5 * AIR_DENSITY * drag_area
    h_mean = (g.cg_height_front * g.cg_to_rear_axle + g.cg_height_rear * g.cg_to_front_axle) / L
    vp[VP.PITCH_GRAVITY_ARM] = m.sprung * GRAVITY * h_mean
    vp[VP.ROLL_GRAVITY_ARM] = m.sprung * GRAVITY * h_mean
    vp[VP.TIRE_VERTICAL_STIFFNESS] = vehicle.tire.vertical_stiffness
    vp[VP.TIRE_VERTICAL_DAMPING] = tire_vertical_damping
    vp[VP.UNLOADED_RADIUS] = vehicle.tire.unloaded_radius
    vp[VP.OMEGA_LOCK] = omega_lock
    vp[VP.MAX_SLIP_RATE] = max_slip_rate
    vp[VP.LOW_SPEED] = low_speed
    vp[VP.MIN_SLIP_SPEED] = min_slip_speed

    wp = np.zeros((N_WP, 4))
    wp[WP.X] = [g.cg_to_front_axle, g.cg_to_front_axle, -g.cg_to_rear_axle, -g.cg_to_rear_axle]
    wp[WP.SIDE] = [1.0, -1.0, 1.0, -1.0]
    wp[WP.Y] = wp[WP.SIDE] * 0.5 * np.array(
        [g.track_width_front, g.track_width_front, g.track_width_rear, g.track_width_rear]
    )
    s = vehicle.suspension
    wp[WP.SPRING] = [s.stiffness_front, s.stiffness_front, s.stiffness_rear, s.stiffness_rear]
    wp[WP.DAMPER] = [s.damping_front, s.damping_front, s.damping_rear, s.damping_rear]
    wp[WP.UNSPRUNG_MASS] = [m.unsprung_front, m.unsprung_front, m.unsprung_rear, m.unsprung_rear]
    wp[WP.CG_HEIGHT] = [g.cg_height_front, g.cg_height_front, g.cg_height_rear, g.cg_height_rear]
    wp[WP.FZ_STATIC] = static_wheel_loads(vehicle)
    wp[WP.STEERED] = [1.0, 1.0, 0.0, 0.0]
    return vp, wp


@njit(cache=True, **NO_REFCOUNT)
def rhs_into(x, u, vp, wp, tires, road, aux, xdot):
    """dx/dt of the 14-DOF model at state ``x`` with inputs ``u``, written into ``xdot``.

    ``tires`` is a (4, n) array of tire coefficient rows (already mirrored for each side),
    ``road`` the packed road description, ``aux`` a (N_AUX, 4) array the function fills
    with each wheel's forces, load, radius, friction and slips. Allocates nothing.
    """
    m = vp[VP.MASS]
    m_b = vp[VP.SPRUNG_MASS]
    k_t = vp[VP.TIRE_VERTICAL_STIFFNESS]
    c_t = vp[VP.TIRE_VERTICAL_DAMPING]
    r0 = vp[VP.UNLOADED_RADIUS]

    px = x[S.X]
    py = x[S.Y]
    psi = x[S.YAW]
    vx = x[S.VX]
    vy = x[S.VY]
    r = x[S.YAW_RATE]
    heave = x[S.HEAVE]
    heave_rate = x[S.HEAVE_RATE]
    pitch = x[S.PITCH]
    pitch_rate = x[S.PITCH_RATE]
    roll = x[S.ROLL]
    roll_rate = x[S.ROLL_RATE]
    cpsi = math.cos(psi)
    spsi = math.sin(psi)
    steer = u[U.STEER]
    cd = math.cos(steer)
    sd = math.sin(steer)

    sum_fx_b = 0.0
    sum_fy_b = 0.0
    yaw_moment = 0.0
    heave_force = 0.0
    pitch_spring = 0.0
    roll_spring = 0.0
    pitch_ground = 0.0  # moment of the ground forces about the CG, without the unsprung part
    roll_ground = 0.0
    unsprung_moment_arm = 0.0  # sum m_u h, kg m

    for i in range(4):
        xi = wp[WP.X, i]
        yi = wp[WP.Y, i]
        # Corner displacement of the sprung mass (Eq. (4)-(6) of the paper, with L_r at the rear).
        z_body = heave - xi * pitch + yi * roll
        vz_body = heave_rate - xi * pitch_rate + yi * roll_rate
        z_wheel = x[WHEEL_Z + i]
        vz_wheel = x[WHEEL_VZ + i]
        f_susp = -wp[WP.SPRING, i] * (z_body - z_wheel) - wp[WP.DAMPER, i] * (vz_body - vz_wheel)

        # Road under the wheel (earth frame).
        gx = px + xi * cpsi - yi * spsi
        gy = py + xi * spsi + yi * cpsi
        vgx = (vx - r * yi) * cpsi - (vy + r * xi) * spsi
        z_road, slope = road_height(gx, road)
        vz_road = slope * vgx
        mu = road_mu(gx, gy, road)

        # Tire vertical: a normal force never pulls.
        deflection = wp[WP.FZ_STATIC, i] / k_t + z_road - z_wheel
        fz = k_t * deflection + c_t * (vz_road - vz_wheel)
        if deflection <= 0.0 or fz < 0.0:
            fz = 0.0
        radius = rolling_radius(tires[i], fz)

        # Wheel-centre velocity, rotated into the wheel frame for steered wheels.
        vxi = vx - r * yi
        vyi = vy + r * xi
        if wp[WP.STEERED, i] > 0.0:
            c = cd
            s = sd
        else:
            c = 1.0
            s = 0.0
        vxw = vxi * c + vyi * s
        vyw = -vxi * s + vyi * c

        # Transient slip, first-order relaxation (Pacejka 2012, sec. 7.2.1).
        sigma_kappa, sigma_alpha = relaxation_lengths(tires[i], fz)
        speed_w = abs(vxw)
        # Near lift-off the relaxation length tends to zero and the slip state becomes
        # stiff; flooring sigma at |V| / MAX_SLIP_RATE keeps the RK4 step stable at 1 ms
        # while the force, proportional to a vanishing load, no longer matters.
        sigma_floor = max(speed_w, vp[VP.LOW_SPEED]) / vp[VP.MAX_SLIP_RATE]
        sigma_kappa = max(sigma_kappa, sigma_floor)
        sigma_alpha = max(sigma_alpha, sigma_floor)
        omega = x[OMEGA + i]
        kappa = x[SLIP_X + i]
        tan_alpha = x[SLIP_Y + i]
        # Below LOW_SPEED the decay uses LOW_SPEED, so the slips relax to zero at rest
        # instead of holding the last value (kappa = -V_sx / max(|V_x|, LOW_SPEED)).
        decay = max(speed_w, vp[VP.LOW_SPEED])
        xdot[SLIP_X + i] = (omega * radius - vxw - decay * kappa) / sigma_kappa
        xdot[SLIP_Y + i] = (vyw - decay * tan_alpha) / sigma_alpha
        if speed_w < vp[VP.LOW_SPEED]:
            # At low speed the slip state's memory would act as a spring that pushes a
            # stopped car back; blend towards the quasi-static slip computed with a
            # regularised speed, which acts as a damper (a common low-speed treatment,
            # cf. Pacejka 2012, sec. 8.6).
            weight = speed_w / vp[VP.LOW_SPEED]
            regularised = max(speed_w, vp[VP.MIN_SLIP_SPEED])
            kappa = weight * kappa + (1.0 - weight) * (omega * radius - vxw) / regularised
            tan_alpha = weight * tan_alpha + (1.0 - weight) * vyw / regularised
        alpha = math.atan(tan_alpha)
        kappa_c = min(max(kappa, -1.5), 1.5)
        gamma = vp[VP.CAMBER] * wp[WP.SIDE, i]
        fx, fy = tire_forces(tires[i], fz, kappa_c, alpha, gamma, mu)
        if speed_w < vp[VP.LOW_SPEED]:
            # A tire at rest makes no force at zero slip: fade out its zero-slip offsets
            # (ply steer, conicity, horizontal shifts) below LOW_SPEED, as MF-Tyre does
            # below VXLOW; otherwise a parked car would creep.
            fx0, fy0 = tire_forces(tires[i], fz, 0.0, 0.0, gamma, mu)
            fade = 1.0 - speed_w / vp[VP.LOW_SPEED]
            fx -= fade * fx0
            fy -= fade * fy0

        fxb = fx * c - fy * s
        fyb = fx * s + fy * c
        height = wp[WP.CG_HEIGHT, i] + (r0 - fz / k_t)  # CG above ground at this corner
        pitch_ground -= height * fxb
        roll_ground += height * fyb
        sum_fx_b += fxb
        sum_fy_b += fyb
        yaw_moment += xi * fyb - yi * fxb  # Eq. (3) of the paper

        # Wheel spin, Eq. (7) of the paper, brake acting against rotation.
        lock = min(max(omega / vp[VP.OMEGA_LOCK], -1.0), 1.0)
        brake = u[BRAKE + i] * lock
        xdot[OMEGA + i] = (u[DRIVE + i] - brake - radius * fx) / vp[VP.WHEEL_INERTIA]

        # Unsprung vertical: tire load change minus the suspension force on the wheel.
        m_u = wp[WP.UNSPRUNG_MASS, i]
        unsprung_moment_arm += m_u * wp[WP.CG_HEIGHT, i]
        xdot[WHEEL_Z + i] = vz_wheel
        xdot[WHEEL_VZ + i] = (fz - wp[WP.FZ_STATIC, i] - f_susp) / m_u

        heave_force += f_susp
        pitch_spring += -xi * f_susp
        roll_spring += yi * f_susp

        aux[A.FX, i] = fx
        aux[A.FY, i] = fy
        aux[A.FZ, i] = fz
        aux[A.RADIUS, i] = radius
        aux[A.MU, i] = mu
        aux[A.KAPPA, i] = kappa_c
        aux[A.ALPHA, i] = alpha
        aux[A.VX_WHEEL, i] = vxw

    drag = vp[VP.DRAG] * vx * abs(vx)
    ax = (sum_fx_b - drag) / m  # acceleration of the CG, vehicle frame, gravity-free
    ay = sum_fy_b / m

    # The unsprung masses' own inertia forces act at the wheel centres, h below the CG
    # (on a grade, with gravity's share along the road: the external forces per unit mass).
    pitch_ground += ax * unsprung_moment_arm
    roll_ground -= ay * unsprung_moment_arm

    # A road grade: gravity's component along the road, -m g sin(theta) in the earth X (the
    # grade resistance, Gillespie 1992, ch. 2), acts at the CG (no moment about it); in the
    # vehicle frame it has a share on each axis.
    # Its normal share, cos(theta), is left at 1 (0.08 % of the load at 4 %).
    g_along = vp[VP.GRAVITY] * road_grade(road)
    if g_along != 0.0:
        ax -= g_along * cpsi
        ay += g_along * spsi

    xdot[S.X] = vx * cpsi - vy * spsi
    xdot[S.Y] = vx * spsi + vy * cpsi
    xdot[S.YAW] = r
    xdot[S.VX] = ax + r * vy  # Eq. (1), corrected
    xdot[S.VY] = ay - r * vx  # Eq. (2), corrected
    xdot[S.YAW_RATE] = yaw_moment / vp[VP.YAW_INERTIA]  # Eq. (3)
    xdot[S.HEAVE] = heave_rate
    xdot[S.HEAVE_RATE] = heave_force / m_b  # Eq. (4)
    xdot[S.PITCH] = pitch_rate
    xdot[S.PITCH_RATE] = (
        pitch_spring + pitch_ground + vp[VP.PITCH_GRAVITY_ARM] * math.sin(pitch)
    ) / vp[VP.PITCH_INERTIA]  # Eq. (5), corrected
    xdot[S.ROLL] = roll_rate
    xdot[S.ROLL_RATE] = (
        roll_spring + roll_ground + vp[VP.ROLL_GRAVITY_ARM] * math.sin(roll)
    ) / vp[VP.ROLL_INERTIA]  # Eq. (6), corrected


@njit(cache=True)
def rhs(x, u, vp, wp, tires, road, aux):
    """dx/dt as a new array (see :func:`rhs_into`)."""
    xdot = np.empty(N_STATES)
    rhs_into(x, u, vp, wp, tires, road, aux, xdot)
    return xdot


N_WORK = 5  # rows of the RK4 work array


@njit(cache=True, **NO_REFCOUNT)
def rk4_step(x, u, dt, vp, wp, tires, road, aux, work):
    """One classical Runge-Kutta step of :func:`rhs_into`, inputs held, ``x`` updated in place.

    ``work`` is a preallocated (N_WORK, N_STATES) array, so the step allocates nothing.
    """
    n = x.shape[0]
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    rhs_into(x, u, vp, wp, tires, road, aux, k1)
    for j in range(n):
        xs[j] = x[j] + 0.5 * dt * k1[j]
    rhs_into(xs, u, vp, wp, tires, road, aux, k2)
    for j in range(n):
        xs[j] = x[j] + 0.5 * dt * k2[j]
    rhs_into(xs, u, vp, wp, tires, road, aux, k3)
    for j in range(n):
        xs[j] = x[j] + dt * k3[j]
    rhs_into(xs, u, vp, wp, tires, road, aux, k4)
    c = dt / 6.0
    for j in range(n):
        x[j] += c * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])


def initial_state(vehicle: Vehicle, speed: float, tires: np.ndarray) -> np.ndarray:
    """Steady straight running at ``speed`` m/s: static loads, free-rolling wheels."""
    x = np.zeros(N_STATES)
    x[S.VX] = speed
    fz = static_wheel_loads(vehicle)
    for i in range(4):
        x[OMEGA + i] = speed / rolling_radius(tires[i], fz[i])
    return x


def state_with_aux(x, u, vp, wp, tires, road):
    """Evaluate :func:`rhs` and return (xdot, aux) for inspection and tests."""
    aux = np.zeros((N_AUX, 4))
    xdot = rhs(x, u, vp, wp, tires, road, aux)
    return xdot, aux
