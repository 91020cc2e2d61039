"""Process and measurement model of the estimator's extended Kalman filter.

Source: the paper (Turnip, Nguyen, Hong), section 2, eq. (1)-(7) for the vehicle, section 3,
eq. (8)-(9) for the state-space form and the force model; derived again from Newton-Euler
on the body with moments about the (sprung-mass) centre of gravity, ISO 8855 axes: x forward,
y left, z up, yaw and steer positive left, roll positive right side down, pitch positive nose
down. All SI.

State ``x`` (index map :class:`S`, 40 entries)::

    vx, vy            m/s    CG velocity in the vehicle frame
    yaw_rate          rad/s
    heave, heave_rate m, m/s sprung-mass vertical displacement from static equilibrium, up +
    pitch, pitch_rate rad    nose down +
    roll, roll_rate   rad    right side down +
    omega_XX          rad/s  wheel spin
    radius_XX         m      effective rolling radius
    fx_XX             N      longitudinal tire force in the wheel frame
    fy_XX             N      lateral tire force in the wheel frame
    fx_rate_XX        N/s    derivative of fx_XX
    fy_rate_XX        N/s    derivative of fy_XX
    bias_yaw_rate, bias_ax, bias_ay, bias_roll_rate, bias_pitch_rate
                             offsets of those sensors (Gauss-Markov, time constant tau_bias)
    cornering_stiffness 1/rad the tires' cornering stiffness per unit normal load, as the
                             lateral tire prior uses it (Gauss-Markov about the generic
                             c_alpha, time constant tau_cornering_stiffness)
    bias_steer        rad    offset of the steer as the front slips see it, measured minus
                             true (Gauss-Markov, tau_bias): the steering sensor's zero, and
                             on a real car also any front/rear difference of the tires'
                             lateral offsets (ply steer, conicity, a thrust angle); the front
                             tires' lateral slips take ``steer - bias_steer``; the force
                             rotations (eq. 1-2, 5-6 and the ax, ay rows) the raw steer

Input ``u`` (:class:`U`): road-wheel steer angle of the front wheels, drive torque per wheel,
brake torque magnitude per wheel.

Where this departs from the paper (see also shared/spec/paper-notes.md):

- Eq. (1), (2): ``yaw_rate*vy`` and ``-yaw_rate*vx`` stand outside the 1/m; a front wheel's
  body-frame lateral force is ``Fx sin(delta) + Fy cos(delta)`` (the paper has ``-``).
- Eq. (4)-(6): corner displacement ``z_i = heave - x_i pitch + y_i roll`` with the wheel's own
  longitudinal and lateral position (the paper uses L_f for the rear). The suspension force on
  the body at a corner is ``-K_i z_i - B_i dz_i/dt``; K_i is the suspension spring in series with
  the tire's vertical stiffness (the paper lumps suspension and tire into K, B; the wheels'
  vertical degrees of freedom are not states of the filter).
- Eq. (5) pitch (ISO, nose down +): every wheel's body-frame longitudinal ground force pitches the
  body the same way, moment ``-H_i F_xb,i`` with ``H_i = h_i + R_i`` the CG height above the
  ground (roll and pitch axes at the ground, as in the paper). The unsprung masses' own inertia
  forces ``m_u,i a`` act at their wheel centres, ``h_i`` below the CG, and are subtracted, so
  the steady load transfer is the whole car's. The displaced sprung mass adds the gravity
  moment ``m_b g h theta`` (arm: see below).
- Eq. (6) roll: ``sum H_i F_yb,i - a_y sum m_u,i h_i + sum y_i F_s,i + m_b g h phi`` --
  lateral forces only, suspension restoring.
- Gravity moment arm: the sprung CG's height above the wheel centres, ``h``
  (``gravity_arm_to_ground`` switches to ``h + R``). With the tire's compliance lumped in
  series the roll axis is not well defined; on the project's simulated logs (14 DOF, perturbed
  car) the steady roll gain with ``h`` is within a few per cent, with ``h + R`` about 10 %
  too high.
- Aerodynamic drag ``c_d vx |vx|`` with a generic c_d (not in the paper; the vehicle file has
  none), and a road force ``f_0`` (0 here; the estimator sets both from its longitudinal
  balance, :func:`gripwatch.estimation.rls.mass_update`: on a grade ``f_0 = m g sin(theta)``,
  the logged ``ax`` having gravity removed). Sensor offsets of yaw rate, ax, ay, roll and
  pitch rate are states (nearly constant Gauss-Markov), added to those measurements.
- Eq. (7): the brake torque opposes the rotation, ``T_b tanh(omega/omega_eps)`` (smooth so the
  Jacobian exists; at standstill it does not spin the wheel backwards). A locked wheel
  (``|omega|`` below about 2 rad/s) holds whatever brake torque the tire transmits, so eq. (7)
  says nothing there: ``domega/dt = gamma eq.(7) - (1 - gamma) omega / tau_lock`` with a smooth
  rolling weight gamma (:func:`_grip`); the forces of locked wheels then come from the
  accelerations and the tire prior.
- Eq. (9): the force model keeps the paper's state vector of section 3 (force and its first
  derivative, not the second) and makes the derivative a first-order Gauss-Markov process,
  ``dF'/dt = -F'/tau_F + w``, so the covariance stays bounded along directions the sensors do not
  see. The rolling radius (a state without an equation in the paper) relaxes with time constant
  ``tau_R`` to its prior: the file's effective rolling radius if given, else
  ``R0 - c_R Fz/k_t`` with the model's normal force.
- The normal force used by the tire prior and the radius prior is eq. (17) with the corrected
  index: the static load plus the suspension's force deviation, ``Fz_i = Fz0_i + F_s,i``.
- Tire prior pseudo-measurements (not in the paper), which make sideslip and the left/right split
  of the lateral forces observable: ``Fy_i ~ -mu Fz_i tanh(c_alpha alpha_i / mu)`` and
  ``Fx_i ~ mu Fz_i tanh(c_kappa kappa_i / mu)`` -- the linear (brush, small-slip) tire
  ``-c_alpha Fz alpha`` with a generic stiffness per unit load, saturating at the friction
  ``mu = p[MU_PRIOR_i]`` (0.8, a dry road, unless a caller supplies an estimate); nothing of
  the simulator's tire. The lateral one's stiffness falls from c_alpha to mu on a locked wheel
  (a sliding tire's force opposes its sliding velocity). The longitudinal one fades out below
  walking pace (``v^2/(v^2 + v_f^2)``); it also carries, through the slip, the wheel speeds'
  information on vx (which matters when the car slides sideways). Their standard deviation
  grows with the size of the prior force and with the tire's utilization ``|F| / (mu Fz)`` so
  that near the limit they stop pulling, and is load-proportional so that a common error
  (another road friction) leaves the split between wheels right; see :func:`prior_sigma`.
  Generic values: c_alpha = 14 /rad and c_kappa = 15 per unit load (passenger-car radial
  tires), chosen before the simulator existed and left there.
- The lateral prior's cornering stiffness is a state (``cornering_stiffness``, one for the
  four tires), starting at the generic c_alpha and drawn back to it only over
  ``tau_cornering_stiffness``: real tires span 12-25 /rad per unit load, and a stiffness
  wrong by half makes every slip angle, so the sideslip, wrong by as much. The filter learns
  it where the tire prior and the kinematics disagree: ``vy`` integrates ``ay - r vx``
  (exact for the log format's gravity-free ``ay``), and in a turn only one stiffness makes
  the slip angles that kinematics implies carry the measured lateral forces. Sensors give
  it in transients and, from straight driving where every tire's slip is ~0, through the
  build-up of a turn.

Discretisation is left to ``ekf.py``; this module gives the continuous ``f(x, u, p)`` and its
Jacobian, and the measurement functions with their sparse Jacobian rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import IntEnum

import numpy as np
from numba import njit

from gripwatch.compiled import NO_REFCOUNT
from gripwatch.model.params import GRAVITY, static_wheel_loads
from gripwatch.wheels import WHEEL_NAMES, corner_positions


class S(IntEnum):
    """State index map."""

    VX = 0
    VY = 1
    YAW_RATE = 2
    HEAVE = 3
    HEAVE_RATE = 4
    PITCH = 5
    PITCH_RATE = 6
    ROLL = 7
    ROLL_RATE = 8
    OMEGA_FL = 9
    OMEGA_FR = 10
    OMEGA_RL = 11
    OMEGA_RR = 12
    RADIUS_FL = 13
    RADIUS_FR = 14
    RADIUS_RL = 15
    RADIUS_RR = 16
    FX_FL = 17
    FX_FR = 18
    FX_RL = 19
    FX_RR = 20
    FY_FL = 21
    FY_FR = 22
    FY_RL = 23
    FY_RR = 24
    # the states after the forces follow only themselves (A's rows there are diagonal):
    # ekf.predict takes A's off-diagonal rows as the leading block
    FX_RATE_FL = 25
    FX_RATE_FR = 26
    FX_RATE_RL = 27
    FX_RATE_RR = 28
    FY_RATE_FL = 29
    FY_RATE_FR = 30
    FY_RATE_RL = 31
    FY_RATE_RR = 32
    BIAS_YAW_RATE = 33
    BIAS_AX = 34
    BIAS_AY = 35
    BIAS_ROLL_RATE = 36
    BIAS_PITCH_RATE = 37
    CORNERING_STIFFNESS = 38
    BIAS_STEER = 39


N_STATES = len(S)
STATE_NAMES: tuple[str, ...] = tuple(s.name.lower() for s in S)
STATE_UNITS: tuple[str, ...] = (
    ("m/s", "m/s", "rad/s", "m", "m/s", "rad", "rad/s", "rad", "rad/s")
    + ("rad/s",) * 4 + ("m",) * 4 + ("N",) * 4 + ("N/s",) * 4 + ("N",) * 4 + ("N/s",) * 4
    + ("rad/s", "m/s^2", "m/s^2", "rad/s", "rad/s") + ("1/rad", "rad")
)


class U(IntEnum):
    """Input index map."""

    STEER = 0
    DRIVE_TORQUE_FL = 1
    DRIVE_TORQUE_FR = 2
    DRIVE_TORQUE_RL = 3
    DRIVE_TORQUE_RR = 4
    BRAKE_TORQUE_FL = 5
    BRAKE_TORQUE_FR = 6
    BRAKE_TORQUE_RL = 7
    BRAKE_TORQUE_RR = 8


N_INPUTS = len(U)
INPUT_COLUMNS: tuple[str, ...] = ("steer",) + tuple(
    f"drive_torque_{w}" for w in WHEEL_NAMES
) + tuple(f"brake_torque_{w}" for w in WHEEL_NAMES)


class Z(IntEnum):
    """Measurement index map; the last eight are tire-prior pseudo-measurements (z = 0)."""

    SPEED = 0
    YAW_RATE = 1
    AX = 2
    AY = 3
    OMEGA_FL = 4
    OMEGA_FR = 5
    OMEGA_RL = 6
    OMEGA_RR = 7
    ROLL_RATE = 8
    PITCH_RATE = 9
    FY_PRIOR_FL = 10
    FY_PRIOR_FR = 11
    FY_PRIOR_RL = 12
    FY_PRIOR_RR = 13
    FX_PRIOR_FL = 14
    FX_PRIOR_FR = 15
    FX_PRIOR_RL = 16
    FX_PRIOR_RR = 17


N_MEAS = len(Z)
N_SENSOR_MEAS = 10
"""Measurements 0..9 come from sensors; 10..17 are pseudo-measurements."""
MEASUREMENT_COLUMNS: tuple[str | None, ...] = (
    ("speed", "yaw_rate", "ax", "ay")
    + tuple(f"omega_{w}" for w in WHEEL_NAMES)
    + ("roll_rate", "pitch_rate")
    + (None,) * 8
)
MEASUREMENT_NAMES: tuple[str, ...] = tuple(z.name.lower() for z in Z)


class P(IntEnum):
    """Parameter vector index map (see :func:`pack_params`)."""

    MASS = 0           # m, total
    SPRUNG_MASS = 1    # m_b
    YAW_INERTIA = 2
    PITCH_INERTIA = 3
    ROLL_INERTIA = 4
    WHEEL_INERTIA = 5
    X_FL = 6           # wheel positions from the CG (4 each)
    Y_FL = 10
    H_FL = 14          # CG height above the wheel centre, per wheel
    K_FL = 18          # lumped corner stiffness (suspension in series with tire)
    B_FL = 22          # corner damping
    FZ0_FL = 26        # static wheel load
    MU_PRIOR_FL = 30   # friction the tire prior assumes (callers may overwrite online)
    UNLOADED_RADIUS = 34
    TIRE_STIFFNESS = 35
    EFFECTIVE_RADIUS = 36   # <= 0: not given, use R0 - c_R Fz/k_t
    GRAVITY_ARM = 37        # H in the gravity moments m_b g H angle
    UNSPRUNG_ARM = 38       # sum of m_u,i h_i, kg m (unsprung inertia acts h_i below the CG)
    TAU_FORCE_RATE = 39
    TAU_RADIUS = 40
    RADIUS_LOAD_FACTOR = 41  # c_R
    OMEGA_EPS = 42
    SLIP_SPEED = 43          # v0 regularising slip at low speed
    C_ALPHA = 44             # cornering stiffness per unit load, 1/rad
    C_KAPPA = 45             # longitudinal slip stiffness per unit load
    PRIOR_SIGMA_FLOOR = 46   # N
    PRIOR_SIGMA_REL = 47     # fraction of |prior force|
    PRIOR_SIGMA_UTIL = 48    # times mu Fz util^2
    PRIOR_FZ_MIN_FRACTION = 49
    SPEED_EPS = 50
    DRAG = 51                # aerodynamic drag coefficient c_d in c_d vx |vx|, kg/m
    TAU_BIAS = 52            # s, correlation time of the sensor biases
    SPRUNG_SHARE = 53        # m_b / m (not used by the filter's model; for callers)
    LOCK_OMEGA = 54          # rad/s, wheel speed below which a wheel counts as locked
    LOCK_WIDTH = 55          # rad/s, width of the turning/locked blend
    TAU_LOCK = 56            # s, a locked wheel's speed relaxes to 0 with this time constant
    PRIOR_SIGMA_FLOOR_X = 57  # floor of the longitudinal prior's sigma, share of Fz
    PRIOR_FADE_SPEED = 58     # m/s, the longitudinal prior fades out below about this speed
    PRIOR_SIGMA_LOCKED = 59   # sigma of a locked wheel's longitudinal prior, share of Fz
    ROLLING_SLIP_STD = 60     # slip sigma of the rolling pseudo-measurement (<= 0: off)
    ROAD_FORCE = 61           # N, road load that does not grow with speed (grade; callers set it)
    TAU_CORNERING = 62        # s, the cornering-stiffness state relaxes to C_ALPHA so slowly
    UPDATE_INTERVAL = 63      # s, time since the previous update (callers set it; see ekf)
    STIFFNESS_SLIP = 64       # rad, slip angle from which a lateral prior teaches the stiffness
    RELAXATION_LENGTH = 65    # m, the tires' lateral relaxation length (<= 0: none)
    SLIP_STEER = 66           # rad, the steer as the front tires' slip sees it (NaN: the input)
    N = 67


N_PARAMS = int(P.N)

PRIOR_REFERENCE_INTERVAL = 0.01
"""s, the update interval at which the pseudo-measurements' sigmas hold as stated (100 Hz):
a tire prior is a slow model error, not a new independent reading at every sample, so its
variance scales with this over the actual interval (the same information per second at any
log rate)."""


@dataclass(frozen=True)
class ModelTuning:
    """Generic assumptions of the filter's model (nothing here comes from the simulator).

    Attributes:
        tau_force_rate: s, correlation time of the tire-force derivatives (Gauss-Markov).
        tau_radius: s, time constant with which the rolling radius returns to its prior.
        radius_load_factor: c_R in the radius prior R0 - c_R Fz / k_t (1: loaded radius).
        omega_eps: rad/s, smoothing of the brake torque's sign at standstill.
        slip_speed: m/s, v0 in sqrt(v^2 + v0^2), the denominator of the slips.
        c_alpha: 1/rad, cornering stiffness per unit normal load of the linear tire prior:
            the initial value and the prior of the ``cornering_stiffness`` state.
        c_kappa: -, longitudinal slip stiffness per unit normal load.
        prior_sigma_floor: N, smallest standard deviation of the lateral tire prior.
        prior_sigma_floor_x: -, smallest standard deviation of the longitudinal prior, as a
            share of the normal force.
        prior_fade_speed: m/s, the longitudinal prior is multiplied by v^2 / (v^2 + v_f^2).
        prior_sigma_locked: -, standard deviation of a locked wheel's longitudinal prior, as a
            share of the load (locked wheels share one sliding friction).
        tau_cornering_stiffness: s, correlation time of the cornering-stiffness state (it
            relaxes to c_alpha, its prior, this slowly).
        relaxation_length: m, the tires' lateral relaxation length sigma_alpha: the front
            tires' slip takes the steer through the first-order lag
            ``sigma dalpha'/dt + |v_x| alpha' = |v_x| alpha`` (Pacejka 2012, sec. 7.2.1), so
            that their tire priors and slips see the steer as a tire does
            (:func:`slip_steer`); |v_x| is taken at least ``slip_speed``, so that at rest the
            steer still relaxes (in sigma / slip_speed, 0.5 s); <= 0: at once.
        stiffness_slip: rad, a lateral prior informs the cornering stiffness with the weight
            (alpha / stiffness_slip)^2 / (1 + (alpha / stiffness_slip)^2) of its evidence
            (:func:`stiffness_evidence`); <= 0: fully at any slip.
        gravity_arm_to_ground: the arm of the displaced sprung mass's gravity moment is the CG
            height above the ground (roll/pitch axes at the ground, True) or above the wheel
            centres (False).
        prior_sigma_rel: -, extra standard deviation as a fraction of the prior force.
        prior_sigma_util: -, extra standard deviation mu Fz util^2 (grows at the limit).
        mu_prior: -, friction the prior assumes for its utilization, until told better.
        prior_fz_min_fraction: -, the prior's normal force is at least this times static.
        drag: kg/m, generic aerodynamic drag c_d (force c_d vx |vx|; 0.5 rho C_d A of a sedan).
        tau_bias: s, correlation time of the sensor biases, the steering sensor's too
            (Gauss-Markov): 1e5 s, constant over a drive, as a sensor's offset is. It was
            600 s while the filter took the steer as exact, when an undecayed yaw-rate bias
            followed the steer's offset over an hour (docs/usage.md, "Sensor offsets").
        lock_omega, lock_width: rad/s, a wheel turning slower than lock_omega (blend width
            lock_width) counts as locked: eq. (7) is switched off, since the brake torque then
            no longer says what the tire transmits.
        tau_lock: s, time constant with which a locked wheel's speed goes to 0.
        rolling_slip_std: -, where a wheel's speed is not measured (the paper's sensor set),
            one-sigma of its longitudinal slip in the rolling pseudo-measurement
            (:func:`rolling_row`); widened with the brake torque; <= 0: none.
    """

    tau_force_rate: float = 0.25
    tau_radius: float = 5.0
    radius_load_factor: float = 1.0
    omega_eps: float = 0.5
    slip_speed: float = 1.0
    c_alpha: float = 14.0
    c_kappa: float = 15.0
    prior_sigma_floor: float = 80.0
    prior_sigma_rel: float = 0.3
    prior_sigma_util: float = 2.0
    mu_prior: float = 0.8
    prior_fz_min_fraction: float = 0.05
    drag: float = 0.4
    tau_bias: float = 1.0e5
    tau_cornering_stiffness: float = 600.0
    stiffness_slip: float = 0.003
    relaxation_length: float = 0.5
    lock_omega: float = 2.0
    lock_width: float = 0.3
    tau_lock: float = 0.2
    prior_sigma_floor_x: float = 0.08
    prior_fade_speed: float = 2.0
    gravity_arm_to_ground: bool = False
    prior_sigma_locked: float = 0.3
    rolling_slip_std: float = 0.03


def pack_params(vehicle, tuning=None) -> np.ndarray:
    """Parameter vector (float64, index map :class:`P`) from a ``Vehicle``.

    ``tuning`` is a :class:`ModelTuning`, or any object with a ``.model`` attribute holding one
    (``ekf.FilterTuning``), or None for the defaults.
    """
    if tuning is None:
        mt = ModelTuning()
    elif isinstance(tuning, ModelTuning):
        mt = tuning
    else:
        mt = tuning.model
    g = vehicle.geometry
    p = np.zeros(N_PARAMS)
    m = vehicle.mass.total
    mb = vehicle.mass.sprung
    p[P.MASS] = m
    p[P.SPRUNG_MASS] = mb
    p[P.YAW_INERTIA] = vehicle.inertia.yaw
    p[P.PITCH_INERTIA] = vehicle.inertia.pitch
    p[P.ROLL_INERTIA] = vehicle.inertia.roll
    p[P.WHEEL_INERTIA] = vehicle.inertia.wheel
    xw, yw = corner_positions(g.cg_to_front_axle, g.cg_to_rear_axle,
                              g.track_width_front, g.track_width_rear)
    p[P.X_FL:P.X_FL + 4] = xw
    p[P.Y_FL:P.Y_FL + 4] = yw
    p[P.H_FL:P.H_FL + 4] = [g.cg_height_front] * 2 + [g.cg_height_rear] * 2
    kt = vehicle.tire.vertical_stiffness
    s = vehicle.suspension
    ks = np.array([s.stiffness_front] * 2 + [s.stiffness_rear] * 2)
    p[P.K_FL:P.K_FL + 4] = ks * kt / (ks + kt)  # springs in series
    p[P.B_FL:P.B_FL + 4] = [s.damping_front] * 2 + [s.damping_rear] * 2
    wheelbase = g.wheelbase
    p[P.FZ0_FL:P.FZ0_FL + 4] = static_wheel_loads(vehicle)  # eq. (17), corrected index
    p[P.MU_PRIOR_FL:P.MU_PRIOR_FL + 4] = mt.mu_prior
    r0 = vehicle.tire.unloaded_radius
    p[P.UNLOADED_RADIUS] = r0
    p[P.TIRE_STIFFNESS] = kt
    re = vehicle.tire.effective_rolling_radius
    p[P.EFFECTIVE_RADIUS] = re if re is not None else -1.0
    h_ground = (g.cg_to_rear_axle * g.cg_height_front + g.cg_to_front_axle * g.cg_height_rear)
    p[P.GRAVITY_ARM] = h_ground / wheelbase + (r0 if mt.gravity_arm_to_ground else 0.0)
    mu_f = vehicle.mass.unsprung_front
    mu_r = vehicle.mass.unsprung_rear
    p[P.UNSPRUNG_ARM] = 2.0 * (mu_f * g.cg_height_front + mu_r * g.cg_height_rear)
    p[P.TAU_FORCE_RATE] = mt.tau_force_rate
    p[P.TAU_RADIUS] = mt.tau_radius
    p[P.RADIUS_LOAD_FACTOR] = mt.radius_load_factor
    p[P.OMEGA_EPS] = mt.omega_eps
    p[P.SLIP_SPEED] = mt.slip_speed
    p[P.C_ALPHA] = mt.c_alpha
    p[P.C_KAPPA] = mt.c_kappa
    p[P.PRIOR_SIGMA_FLOOR] = mt.prior_sigma_floor
    p[P.PRIOR_SIGMA_REL] = mt.prior_sigma_rel
    p[P.PRIOR_SIGMA_UTIL] = mt.prior_sigma_util
    p[P.PRIOR_FZ_MIN_FRACTION] = mt.prior_fz_min_fraction
    p[P.SPEED_EPS] = 1e-3
    p[P.DRAG] = mt.drag
    p[P.TAU_BIAS] = mt.tau_bias
    p[P.SPRUNG_SHARE] = mb / m
    p[P.LOCK_OMEGA] = mt.lock_omega
    p[P.LOCK_WIDTH] = mt.lock_width
    p[P.TAU_LOCK] = mt.tau_lock
    p[P.PRIOR_SIGMA_FLOOR_X] = mt.prior_sigma_floor_x
    p[P.PRIOR_FADE_SPEED] = mt.prior_fade_speed
    p[P.PRIOR_SIGMA_LOCKED] = mt.prior_sigma_locked
    p[P.ROLLING_SLIP_STD] = mt.rolling_slip_std
    p[P.ROAD_FORCE] = 0.0
    p[P.TAU_CORNERING] = mt.tau_cornering_stiffness
    p[P.UPDATE_INTERVAL] = PRIOR_REFERENCE_INTERVAL
    p[P.STIFFNESS_SLIP] = mt.stiffness_slip
    p[P.RELAXATION_LENGTH] = mt.relaxation_length
    p[P.SLIP_STEER] = math.nan  # until a caller runs the relaxation (estimator.run_kernel)
    return p


def model_tuning_fields() -> tuple[str, ...]:
    return tuple(f.name for f in fields(ModelTuning))


# Plain integer aliases of S for the njit code (taken from S: a reordered S cannot leave
# them behind).
_VX, _VY, _R = int(S.VX), int(S.VY), int(S.YAW_RATE)
_ZS, _ZSD, _TH, _THD, _PH, _PHD = (int(S.HEAVE), int(S.HEAVE_RATE), int(S.PITCH),
                                   int(S.PITCH_RATE), int(S.ROLL), int(S.ROLL_RATE))
_OM, _RAD, _FX, _FXD, _FY, _FYD = (int(S.OMEGA_FL), int(S.RADIUS_FL), int(S.FX_FL),
                                   int(S.FX_RATE_FL), int(S.FY_FL), int(S.FY_RATE_FL))
_BR, _BAX, _BAY, _BP, _BT = (int(S.BIAS_YAW_RATE), int(S.BIAS_AX), int(S.BIAS_AY),
                             int(S.BIAS_ROLL_RATE), int(S.BIAS_PITCH_RATE))
_CA = int(S.CORNERING_STIFFNESS)
_BD = int(S.BIAS_STEER)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _suspension_force(i, x, p):
    """Suspension force deviation on the body at corner i (up +), eq. (4) corrected."""
    xi = p[6 + i]
    yi = p[10 + i]
    zi = x[_ZS] - xi * x[_TH] + yi * x[_PH]
    zdi = x[_ZSD] - xi * x[_THD] + yi * x[_PHD]
    return -p[18 + i] * zi - p[22 + i] * zdi


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _suspension_force_grad(i, p):
    """d F_s,i / d(heave, heave_rate, pitch, pitch_rate, roll, roll_rate), a 6-tuple (a tuple,
    not an array: the kernels allocate nothing)."""
    xi = p[6 + i]
    yi = p[10 + i]
    k = p[18 + i]
    b = p[22 + i]
    return (-k, -b, k * xi, b * xi, -k * yi, -b * yi)


_SUSP_STATES = np.array([_ZS, _ZSD, _TH, _THD, _PH, _PHD], dtype=np.int64)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def normal_force_model(x, p, out):
    """Wheel loads of the filter's model, eq. (17) corrected: Fz0_i + F_s,i (N), into out[4]."""
    for i in range(4):
        out[i] = p[26 + i] + _suspension_force(i, x, p)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _grip(i, x, c, s, p):
    """Rolling weight gamma of wheel i (1 turning, 0 locked) and d gamma / d(vx, vy, r, omega, R):
    ``(gamma, (d_vx, d_vy, d_r, d_omega, d_R))``.

    The brake torque acts in full on a wheel that turns; a wheel at rest is held by static
    friction in the brake, whatever the brake torque. gamma = (1 + tanh((|omega| - omega_lock)
    / width)) / 2 with a smooth |omega|. (c, s: the wheel's steer cosine and sine; unused, kept
    so the rolling test can later depend on the wheel's own speed.)
    """
    om = x[_OM + i]
    spin = math.sqrt(om * om + 0.01)
    th = math.tanh((spin - p[54]) / p[55])
    gamma = 0.5 * (1.0 + th)
    dg = 0.5 * (1.0 - th * th) / p[55]
    return gamma, (0.0, 0.0, 0.0, dg * om / spin, 0.0)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"})
def f(x, u, p):
    """Continuous process model dx/dt = f(x, u), eq. (1)-(7) and (9) corrected (see module doc)."""
    xdot = np.empty(x.shape[0])
    f_into(x, u, p, xdot)
    return xdot


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def f_into(x, u, p, xdot):
    m = p[0]
    mb = p[1]
    iz = p[2]
    ipitch = p[3]
    iroll = p[4]
    iw = p[5]
    arm_u = p[38]
    vx = x[_VX]
    vy = x[_VY]
    r = x[_R]
    delta = u[0]
    sd = math.sin(delta)
    cd = math.cos(delta)
    sum_fx = 0.0
    sum_fy = 0.0
    yaw_moment = 0.0
    pitch_ground = 0.0
    roll_ground = 0.0
    sum_fs = 0.0
    pitch_susp = 0.0
    roll_susp = 0.0
    tau_f = p[39]
    tau_r = p[40]
    re = p[36]
    for i in range(4):
        if i < 2:
            c = cd
            s = sd
        else:
            c = 1.0
            s = 0.0
        fx = x[_FX + i]
        fy = x[_FY + i]
        fxb = fx * c - fy * s
        fyb = fx * s + fy * c  # eq. (2) corrected sign of Fx sin(delta)
        xi = p[6 + i]
        yi = p[10 + i]
        sum_fx += fxb
        sum_fy += fyb
        yaw_moment += xi * fyb - yi * fxb  # eq. (3)
        height = p[14 + i] + x[_RAD + i]  # h_i + R_i, as in eq. (5)-(6)
        pitch_ground += -height * fxb
        roll_ground += height * fyb
        fs = _suspension_force(i, x, p)
        sum_fs += fs
        pitch_susp += -xi * fs
        roll_susp += yi * fs
        # Eq. (7), brake torque against the rotation.
        om = x[_OM + i]
        spin = (u[1 + i] - u[5 + i] * math.tanh(om / p[42]) - x[_RAD + i] * fx) / iw
        gamma, _ = _grip(i, x, c, s, p)
        xdot[_OM + i] = gamma * spin - (1.0 - gamma) * om / p[56]
        if re > 0.0:
            target = re
        else:
            target = p[34] - p[41] * (p[26 + i] + fs) / p[35]
        xdot[_RAD + i] = -(x[_RAD + i] - target) / tau_r
        # Eq. (9) with a Gauss-Markov derivative.
        xdot[_FX + i] = x[_FXD + i]
        xdot[_FXD + i] = -x[_FXD + i] / tau_f
        xdot[_FY + i] = x[_FYD + i]
        xdot[_FYD + i] = -x[_FYD + i] / tau_f
    # drag and the road force (p[61]: a grade's m g sin(theta)) on the body (not in the paper)
    ax = (sum_fx - p[51] * vx * abs(vx) - p[61]) / m
    ay = sum_fy / m
    xdot[_VX] = ax + r * vy  # eq. (1) corrected
    xdot[_VY] = ay - r * vx  # eq. (2) corrected
    xdot[_R] = yaw_moment / iz  # eq. (3)
    xdot[_ZS] = x[_ZSD]
    xdot[_ZSD] = sum_fs / mb  # eq. (4)
    grav = mb * GRAVITY * p[37]
    # The unsprung masses' own inertia forces act at the wheel centres, h_i below the CG:
    # the sprung body takes the ground-force moment less theirs.
    xdot[_TH] = x[_THD]
    xdot[_THD] = (pitch_ground + ax * arm_u + pitch_susp + grav * x[_TH]) / ipitch  # eq. (5)
    xdot[_PH] = x[_PHD]
    xdot[_PHD] = (roll_ground - ay * arm_u + roll_susp + grav * x[_PH]) / iroll  # eq. (6)
    tau_b = p[52]
    for k in range(_BR, _BT + 1):
        xdot[k] = -x[k] / tau_b
    xdot[_CA] = -(x[_CA] - p[44]) / p[62]
    xdot[_BD] = -x[_BD] / tau_b


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"})
def jacobian(x, u, p):
    """A = df/dx (eq. 15), dense N x N."""
    a = np.zeros((x.shape[0], x.shape[0]))
    jacobian_into(x, u, p, a)
    return a


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def jacobian_into(x, u, p, a):
    """Write df/dx into the dense array ``a`` (zeroed here)."""
    n = x.shape[0]
    for i in range(n):
        for j in range(n):
            a[i, j] = 0.0
    jacobian_fill(x, u, p, a)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def jacobian_fill(x, u, p, a):
    """Add df/dx into ``a`` whose structural non-zeros are zero on entry (others untouched)."""
    m = p[0]
    mb = p[1]
    iz = p[2]
    ipitch = p[3]
    iroll = p[4]
    iw = p[5]
    arm_u = p[38]
    tau_f = p[39]
    tau_r = p[40]
    re = p[36]
    delta = u[0]
    sd = math.sin(delta)
    cd = math.cos(delta)
    a[_VX, _VX] = -2.0 * p[51] * abs(x[_VX]) / m
    a[_VX, _VY] = x[_R]
    a[_VX, _R] = x[_VY]
    a[_THD, _VX] = arm_u * a[_VX, _VX] / ipitch
    for k in range(_BR, _BT + 1):
        a[k, k] = -1.0 / p[52]
    a[_CA, _CA] = -1.0 / p[62]
    a[_BD, _BD] = -1.0 / p[52]
    a[_VY, _VX] = -x[_R]
    a[_VY, _R] = -x[_VX]
    a[_ZS, _ZSD] = 1.0
    a[_TH, _THD] = 1.0
    a[_PH, _PHD] = 1.0
    for i in range(4):
        if i < 2:
            c = cd
            s = sd
        else:
            c = 1.0
            s = 0.0
        fx = x[_FX + i]
        fy = x[_FY + i]
        fxb = fx * c - fy * s
        fyb = fx * s + fy * c
        xi = p[6 + i]
        yi = p[10 + i]
        height = p[14 + i] + x[_RAD + i]
        a[_VX, _FX + i] = c / m
        a[_VX, _FY + i] = -s / m
        a[_VY, _FX + i] = s / m
        a[_VY, _FY + i] = c / m
        a[_R, _FX + i] = (xi * s - yi * c) / iz
        a[_R, _FY + i] = (xi * c + yi * s) / iz
        a[_THD, _FX + i] = (-height + arm_u / m) * c / ipitch
        a[_THD, _FY + i] = (height - arm_u / m) * s / ipitch
        a[_THD, _RAD + i] = -fxb / ipitch
        a[_PHD, _FX + i] = (height - arm_u / m) * s / iroll
        a[_PHD, _FY + i] = (height - arm_u / m) * c / iroll
        a[_PHD, _RAD + i] = fyb / iroll
        g6 = _suspension_force_grad(i, p)
        for k in range(6):
            col = _SUSP_STATES[k]
            a[_ZSD, col] += g6[k] / mb
            a[_THD, col] += -xi * g6[k] / ipitch
            a[_PHD, col] += yi * g6[k] / iroll
            if re <= 0.0:
                a[_RAD + i, col] = -p[41] * g6[k] / (p[35] * tau_r)
        om = x[_OM + i]
        th = math.tanh(om / p[42])
        spin = (u[1 + i] - u[5 + i] * th - x[_RAD + i] * fx) / iw
        gamma, g5 = _grip(i, x, c, s, p)
        tau_l = p[56]
        # d/dx of gamma * spin - (1 - gamma) * omega / tau_lock
        extra = spin + om / tau_l
        a[_OM + i, _VX] += g5[0] * extra
        a[_OM + i, _VY] += g5[1] * extra
        a[_OM + i, _R] += g5[2] * extra
        a[_OM + i, _OM + i] = (gamma * -u[5 + i] * (1.0 - th * th) / p[42] / iw
                               + g5[3] * extra - (1.0 - gamma) / tau_l)
        a[_OM + i, _RAD + i] = -gamma * fx / iw + g5[4] * extra
        a[_OM + i, _FX + i] = -gamma * x[_RAD + i] / iw
        a[_RAD + i, _RAD + i] = -1.0 / tau_r
        a[_FX + i, _FXD + i] = 1.0
        a[_FXD + i, _FXD + i] = -1.0 / tau_f
        a[_FY + i, _FYD + i] = 1.0
        a[_FYD + i, _FYD + i] = -1.0 / tau_f
    grav = mb * GRAVITY * p[37]
    a[_THD, _TH] += grav / ipitch
    a[_PHD, _PH] += grav / iroll


# ----------------------------------------------------------------------------------------
# Measurement model


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def prior_fz(i, x, p):
    """Normal force used by the tire priors, with its floor; returns (Fz, active)."""
    fz = p[26 + i] + _suspension_force(i, x, p)
    fz_min = p[49] * p[26 + i]
    if fz < fz_min:
        return fz_min, False
    return fz, True


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def prior_sigma(i, prior_force, x, p, longitudinal=False):
    """Standard deviation (N) of wheel i's tire prior.

    sigma^2 = floor^2 + F_ref (rel^2 |prior force| + util_coef^2 mu Fz util^4), with
    util = |F| / (mu Fz) and F_ref the mean static wheel load: wide where the linear tire is
    doubtful (large force, near the friction limit). Every term but the lateral floor is
    proportional to the wheel's load, so that where the priors of several wheels are wrong by
    the same factor (a friction other than mu_prior, locked wheels sliding at one friction)
    the accelerometers' total is shared in proportion to the loads. The longitudinal floor
    grows with speed (its slip hangs on the rolling radius, known to a few tenths of a per
    cent only).
    """
    fz, _ = prior_fz(i, x, p)
    f_ref = 0.25 * (p[26] + p[27] + p[28] + p[29])
    if longitudinal:
        vx = x[_VX]
        c = p[57] * abs(vx) / math.sqrt(vx * vx + p[43] * p[43]) + 0.005
        floor2 = f_ref * fz * c * c
    else:
        floor2 = p[46] * p[46]
    mu = p[30 + i]
    fx = x[_FX + i]
    fy = x[_FY + i]
    util = math.sqrt(fx * fx + fy * fy) / (mu * fz)
    u2 = util * util
    var = floor2 + f_ref * (p[47] * p[47] * abs(prior_force)
                            + p[48] * p[48] * mu * fz * u2 * u2)
    if longitudinal:
        # A locked wheel slides at the road's friction, like the other locked wheels: its
        # prior is wrong by a factor common to them (absorbed by ax), so it stays firm there.
        vx = x[_VX]
        om = x[_OM + i]
        rolling = 0.5 * (1.0 + math.tanh((math.sqrt(om * om + 0.01) - p[54]) / p[55]))
        locked = (1.0 - rolling) * vx * vx / (vx * vx + p[58] * p[58])  # not at rest
        c = p[59]
        var = (1.0 - locked) * var + locked * f_ref * fz * c * c
    return math.sqrt(var)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def stiffness_evidence(i, x, u, p):
    """Share (0-1) of wheel i's lateral prior's evidence that may move the cornering stiffness.

    Near zero slip the slip the filter sees is mostly its inputs' error (the steering angle,
    taken as exact when this was measured, and the gyro, each with a noise and a bias; the
    steer's noise now passes the relaxation and its offset is a state) and a tire's force
    there is not C alpha (ply steer, conicity): taken as evidence of C, a straight 30 s at
    108 km/h drove the stiffness from 14 to its floor of 4 /rad (the truth's is about 17),
    and with it every slip angle of the next curves. The evidence counts with the weight
    (alpha/a0)^2 / (1 + (alpha/a0)^2), a0 = ``P.STIFFNESS_SLIP``: a fifth at a0 / 2, a half
    at a0 (0.17 deg by default), 0.9 at 3 a0 (ekf.update scales the row's stiffness entry by
    it). Measured on the ten-minute benign drive: the stiffness ends at 10.8-12.1 /rad (5.4-6.1
    before) and the sideslip's RMSE is 0.12-0.15 deg (0.29-0.32), eight runs; on three of
    eight 90 s drives the steer error still pulls it to 5-8 /rad early on. The fourth power
    held it at 10-11 there and the sideslip at 0.10-0.12 deg, but the detector, whose
    friction floor is met sooner by a tire whose peak friction the truer slips leave
    unidentified, then raised 7 false friction warnings over those eight drives (the square:
    1; none before). The independent model's ramp steers, which learn the stiffness at
    larger slips, are left as they were by either.
    """
    a0 = p[64]
    if not a0 > 0.0:
        return 1.0
    c, s, vxw, vyw = wheel_frame_velocity(i, x, tire_steer(x, u, p), p)
    q = vyw / math.sqrt(vxw * vxw + p[43] * p[43]) / a0
    q2 = q * q
    return q2 / (1.0 + q2)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def slip_steer(u, p):
    """The road-wheel angle (rad) the front tires' lateral slip sees: the steer input after
    the tire's relaxation, ``P.SLIP_STEER``, which the estimator's kernel keeps (NaN, as
    :func:`pack_params` leaves it: the input ``u[0]`` itself).

    A tire's lateral force follows its slip with the lag sigma / |v_x| (Pacejka 2012,
    sec. 7.2.1; 17 ms at 30 m/s with sigma = 0.5 m), so the force at a sample answers the
    steer of the last few samples, not the last one. Taken at once, the steering sensor's
    white noise (0.5 mrad on the simulator's logs) entered every front prior's slip as an
    error in the regressor, which pulled the cornering stiffness down as errors in
    variables do: on three 90 s benign drives it fell from 14 to 5.2-8.0 /rad (13.4-13.7
    with a noise- and bias-free steer); relaxed, it held at 10.3-12.2 (docs/validation.md). Only the
    steer is
    relaxed: the slip's other terms, (v_y + x_i r) / v_x, come from the filter's states,
    which are smooth already.
    """
    s = p[66]
    if math.isnan(s):
        return u[0]
    return s


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, inline="always",
      **NO_REFCOUNT)
def tire_steer(x, u, p):
    """The front wheels' angle (rad) in their tire slips: :func:`slip_steer` less the
    steering sensor's offset, the state ``bias_steer``."""
    return slip_steer(u, p) - x[_BD]


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, inline="always",
      **NO_REFCOUNT)
def wheel_frame_velocity(i, x, steer, p):
    """Wheel i's steer cosine and sine and its centre's velocity in its own frame:
    ``(cos, sin, v_x, v_y)`` (m/s), from the body's ``(vx - y_i r, vy + x_i r)`` rotated by
    the road-wheel angle ``steer`` (rad, front wheels only), eq. (18)-(19) corrected."""
    if i < 2:
        c = math.cos(steer)
        s = math.sin(steer)
    else:
        c = 1.0
        s = 0.0
    ub = x[_VX] - p[10 + i] * x[_R]
    vb = x[_VY] + p[6 + i] * x[_R]
    return c, s, ub * c + vb * s, -ub * s + vb * c


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def rolling_row(i, x, u, p, idx, val):
    """The rolling pseudo-measurement of wheel i, for a wheel whose speed is not measured.

    ``h = omega_i - v_x,i / R_i`` (the wheel's own longitudinal velocity in its frame over its
    radius: its free-rolling spin) with measured value 0, and its sparse Jacobian in
    ``idx, val``; returns ``(h, nnz, sigma)``, sigma (rad/s) its one-sigma.

    Why: without a wheel-speed sensor, omega is tied to the vehicle only through eq. (7)
    and the longitudinal tire prior, a stiff coupling (time constant I_w v / (R^2 C_x Fz),
    a few ms) that a prior applied every other 10 ms update cannot hold: a small error of
    the force estimate spun the wheel down within about a second to a phantom lock,
    where the prior stopped fitting and the force estimates ran away. A real tire's slip
    is a few per cent except under hard braking: the slip's sigma is ``rolling_slip_std``
    plus ``(T_b / T_lock)^2``, ``T_lock = R mu Fz`` the brake torque the tire cannot hold
    (the prior's friction and normal force), so a wheel braked to its limit may lock.
    Its limit: where the drive torque is not an input either (the paper's set), a driven
    wheel that spins up (the unloaded inner front wheel of a hard turn) is held to rolling.
    """
    c, s, vxw, _ = wheel_frame_velocity(i, x, u[0], p)
    xi = p[6 + i]
    yi = p[10 + i]
    radius = x[_RAD + i]
    inv_r = 1.0 / radius
    idx[0] = _OM + i
    val[0] = 1.0
    idx[1] = _VX
    val[1] = -c * inv_r
    idx[2] = _VY
    val[2] = -s * inv_r
    idx[3] = _R
    val[3] = -(-yi * c + xi * s) * inv_r
    idx[4] = _RAD + i
    val[4] = vxw * inv_r * inv_r
    fz, _ = prior_fz(i, x, p)
    t_lock = radius * p[30 + i] * fz
    brake = u[5 + i] / t_lock
    slip_std = p[60] + brake * brake  # p[60]: ROLLING_SLIP_STD
    v = math.sqrt(vxw * vxw + p[43] * p[43])
    return x[_OM + i] - vxw * inv_r, 5, slip_std * v * inv_r


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def measurement_row(k, x, u, p, idx, val):
    """Predicted measurement k and its sparse Jacobian row.

    Fills idx[:nnz], val[:nnz] with dh_k/dx; returns (h_k, nnz). For the tire priors
    (k >= 10) h is the residual ``F_i - F_prior_i(x)`` whose measured value is 0.
    """
    if k == 0:  # V = sqrt(vx^2 + vy^2)
        vx = x[_VX]
        vy = x[_VY]
        v = math.sqrt(vx * vx + vy * vy + p[50] * p[50])
        idx[0] = _VX
        val[0] = vx / v
        idx[1] = _VY
        val[1] = vy / v
        return v, 2
    if k == 1:
        idx[0] = _R
        val[0] = 1.0
        idx[1] = _BR
        val[1] = 1.0
        return x[_R] + x[_BR], 2
    if k == 2 or k == 3:  # ax, ay = sum of body-frame forces / m
        m = p[0]
        sd = math.sin(u[0])
        cd = math.cos(u[0])
        total = 0.0
        nnz = 0
        for i in range(4):
            if i < 2:
                c = cd
                s = sd
            else:
                c = 1.0
                s = 0.0
            fx = x[_FX + i]
            fy = x[_FY + i]
            if k == 2:
                total += fx * c - fy * s
                idx[nnz] = _FX + i
                val[nnz] = c / m
                nnz += 1
                if i < 2:
                    idx[nnz] = _FY + i
                    val[nnz] = -s / m
                    nnz += 1
            else:
                total += fx * s + fy * c
                idx[nnz] = _FY + i
                val[nnz] = c / m
                nnz += 1
                if i < 2:
                    idx[nnz] = _FX + i
                    val[nnz] = s / m
                    nnz += 1
        if k == 2:
            vx = x[_VX]
            idx[nnz] = _VX
            val[nnz] = -2.0 * p[51] * abs(vx) / m
            idx[nnz + 1] = _BAX
            val[nnz + 1] = 1.0
            return (total - p[51] * vx * abs(vx) - p[61]) / m + x[_BAX], nnz + 2
        idx[nnz] = _BAY
        val[nnz] = 1.0
        return total / m + x[_BAY], nnz + 1
    if k < 8:
        i = k - 4
        idx[0] = _OM + i
        val[0] = 1.0
        return x[_OM + i], 1
    if k == 8:
        idx[0] = _PHD
        val[0] = 1.0
        idx[1] = _BP
        val[1] = 1.0
        return x[_PHD] + x[_BP], 2
    if k == 9:
        idx[0] = _THD
        val[0] = 1.0
        idx[1] = _BT
        val[1] = 1.0
        return x[_THD] + x[_BT], 2
    # Tire priors.
    lateral = k < 14
    i = (k - 10) % 4
    c, s, vxw, vyw = wheel_frame_velocity(i, x, tire_steer(x, u, p) if lateral else u[0], p)
    xi = p[6 + i]
    yi = p[10 + i]
    # d(vxw, vyw) / d(vx, vy, r)
    dvxw0 = c
    dvxw1 = s
    dvxw2 = -yi * c + xi * s
    dvyw0 = -s
    dvyw1 = c
    dvyw2 = yi * s + xi * c
    v0 = p[43]
    vden = math.sqrt(vxw * vxw + v0 * v0)
    fz, fz_active = prior_fz(i, x, p)
    if lateral:
        q = vyw / vden
        alpha = math.atan(q)
        dadq = 1.0 / (1.0 + q * q)
        dq_dvyw = 1.0 / vden
        dq_dvxw = -vyw * vxw / (vden * vden * vden)
        mu = p[30 + i]
        # A turning wheel has the cornering stiffness c_alpha; a locked one slides, its force
        # against the sliding velocity: Fy = -mu Fz sin(alpha), i.e. stiffness mu.
        om = x[_OM + i]
        spin = math.sqrt(om * om + 0.01)
        thg = math.tanh((spin - p[54]) / p[55])
        gamma = 0.5 * (1.0 + thg)
        dgamma = 0.5 * (1.0 - thg * thg) / p[55] * om / spin
        ca = gamma * x[_CA] + (1.0 - gamma) * mu
        tq = math.tanh(ca * alpha / mu)
        prior = -mu * fz * tq  # brush-like: linear -ca Fz alpha at small slip, saturating
        h = x[_FY + i] - prior
        # dh/dx = e_Fy + ca fz sech^2 dalpha/dx + fz sech^2 alpha dca/domega + mu tanh dfz/dx
        sech2 = 1.0 - tq * tq
        slope = ca * fz * sech2 * dadq
        gvx = slope * (dq_dvyw * dvyw0 + dq_dvxw * dvxw0)
        gvy = slope * (dq_dvyw * dvyw1 + dq_dvxw * dvxw1)
        gr = slope * (dq_dvyw * dvyw2 + dq_dvxw * dvxw2)
        idx[0] = _FY + i
        val[0] = 1.0
        idx[1] = _VX
        val[1] = gvx
        idx[2] = _VY
        val[2] = gvy
        idx[3] = _R
        val[3] = gr
        idx[4] = _OM + i
        val[4] = fz * sech2 * alpha * (x[_CA] - mu) * dgamma
        idx[5] = _CA
        val[5] = fz * sech2 * alpha * gamma
        nnz = 6
        if i < 2:
            # the angle is slip_steer - bias: d(vxw, vyw)/d bias = (-vyw, vxw)
            idx[6] = _BD
            val[6] = slope * (dq_dvyw * vxw - dq_dvxw * vyw)
            nnz = 7
        coef = mu * tq
    else:
        om = x[_OM + i]
        rad = x[_RAD + i]
        num = om * rad - vxw
        kappa = num / vden
        dk_dvxw = -1.0 / vden - num * vxw / (vden * vden * vden)
        ck = p[45]
        mu = p[30 + i]
        tq = math.tanh(ck * kappa / mu)
        # Fade out at walking pace: a tire at rest makes no force, and there the slip is
        # wheel-speed noise over a small speed.
        vf2 = p[58] * p[58]
        den = vxw * vxw + vf2
        fade = vxw * vxw / den
        dfade = 2.0 * vxw * vf2 / (den * den)
        prior = fade * mu * fz * tq
        h = x[_FX + i] - prior
        slope = fade * ck * fz * (1.0 - tq * tq)
        dvx_total = slope * dk_dvxw + mu * fz * tq * dfade
        idx[0] = _FX + i
        val[0] = 1.0
        idx[1] = _OM + i
        val[1] = -slope * rad / vden
        idx[2] = _RAD + i
        val[2] = -slope * om / vden
        idx[3] = _VX
        val[3] = -dvx_total * dvxw0
        idx[4] = _VY
        val[4] = -dvx_total * dvxw1
        idx[5] = _R
        val[5] = -dvx_total * dvxw2
        nnz = 6
        coef = -fade * mu * tq
    if fz_active:
        xi_ = p[6 + i]
        yi_ = p[10 + i]
        kk = p[18 + i]
        bb = p[22 + i]
        # dFz/d(susp) = dFs/d(susp)
        idx[nnz] = _ZS
        val[nnz] = coef * -kk
        idx[nnz + 1] = _ZSD
        val[nnz + 1] = coef * -bb
        idx[nnz + 2] = _TH
        val[nnz + 2] = coef * kk * xi_
        idx[nnz + 3] = _THD
        val[nnz + 3] = coef * bb * xi_
        idx[nnz + 4] = _PH
        val[nnz + 4] = coef * -kk * yi_
        idx[nnz + 5] = _PHD
        val[nnz + 5] = coef * -bb * yi_
        nnz += 6
    return h, nnz


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"})
def prior_force(k, x, u, p):
    """The tire prior's force for pseudo-measurement k (10..17): F_i - residual."""
    idx = np.empty(16, dtype=np.int64)
    val = np.empty(16)
    h, _ = measurement_row(k, x, u, p, idx, val)
    i = (k - 10) % 4
    if k < 14:
        return x[_FY + i] - h
    return x[_FX + i] - h


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"})
def measurement_function(x, u, p):
    """All N_MEAS predicted measurements h(x, u) (priors as residuals)."""
    out = np.empty(18)
    idx = np.empty(16, dtype=np.int64)
    val = np.empty(16)
    for k in range(18):
        out[k], _ = measurement_row(k, x, u, p, idx, val)
    return out


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"})
def measurement_jacobian(x, u, p):
    """H = dh/dx (eq. 16), dense N_MEAS x N."""
    hm = np.zeros((18, x.shape[0]))
    idx = np.empty(16, dtype=np.int64)
    val = np.empty(16)
    for k in range(18):
        _, nnz = measurement_row(k, x, u, p, idx, val)
        for j in range(nnz):
            hm[k, idx[j]] += val[j]
    return hm
