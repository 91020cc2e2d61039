"""Friction in use by recursive least squares: the paper's eq. (23)-(26), per wheel.

Model (eq. 23): ``y(t) = phi(t) theta(t) + e(t)`` with the output ``y = |F|``, the resultant
of the estimated longitudinal and lateral tire forces, the regressor ``phi = F_N`` (the
normal force of eq. 17), and the parameter ``theta = mu``. With one parameter the gain,
covariance and parameter updates (eq. 24-26) are scalars::

    K = P phi / (lambda + phi P phi)                     (24)
    P = (P - P phi phi P / (lambda + phi P phi)) / lambda (25)
    theta = theta + K (y - phi theta)                    (26)

What it identifies (``shared/spec/paper-notes.md``): the friction *in use*, ``|F| / F_N``
averaged over the memory ``1 / (1 - lambda)`` samples, not the road's peak; it equals the
peak only while the tire is saturated. The estimate log calls it ``mu_used_XX``.

Departure: the covariance is bounded (``p_max``) so that with lambda < 1 and a regressor
near zero (a lifted wheel) it cannot blow up ("covariance wind-up"); with ``p_max = inf``
the recursion is the paper's exactly.

Beyond the paper, the same least squares with three parameters estimates the vehicle's
mass, its aerodynamic drag and a road force that does not grow with the speed (a grade,
rolling resistance) (:func:`mass_update`) from the longitudinal force balance of the whole
car, each wheel's force taken from its spin (eq. 7) with the logged torques. The mass is
observable only under braking or acceleration (filtered ``|a_x| >= min_accel``): at
constant speed it stays at its prior (the vehicle file's mass, ``prior_rel_std``), and the
road load alone is learnt (at one speed the drag and the road force are one number; their
priors and random walks share it out, the road force taking most: grades change faster
than the drag). Without wheel speeds and drive torques (the paper's sensor set) there
is no per-wheel force to balance and the estimator keeps the prior.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gripwatch.compiled import NO_REFCOUNT
from gripwatch.model.params import GRAVITY


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, inline="always",
      **NO_REFCOUNT)
def rls_update(theta: float, p: float, y: float, phi: float, forgetting: float,
               p_max: float) -> tuple[float, float]:
    """One step of eq. (24)-(26) for a scalar parameter; returns (theta, P)."""
    den = forgetting + phi * p * phi
    gain = p * phi / den  # eq. (24)
    p_new = (p - p * phi * phi * p / den) / forgetting  # eq. (25)
    if p_new > p_max:
        p_new = p_max
    theta_new = theta + gain * (y - phi * theta)  # eq. (26)
    return theta_new, p_new


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def rls_update_wheels(theta: np.ndarray, p: np.ndarray, y: np.ndarray, phi: np.ndarray,
                      forgetting: float, p_max: float) -> None:
    """Eq. (24)-(26) for each wheel, in place on ``theta[4]`` and ``p[4]``."""
    for i in range(theta.shape[0]):
        theta[i], p[i] = rls_update(theta[i], p[i], y[i], phi[i], forgetting, p_max)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"})
def rls_run(y: np.ndarray, phi: np.ndarray, theta0: float, p0: float, forgetting: float,
            p_max: float) -> np.ndarray:
    """Run the recursion over a whole sequence; the parameter after each sample."""
    out = np.empty(y.shape[0])
    theta = theta0
    p = p0
    for k in range(y.shape[0]):
        theta, p = rls_update(theta, p, y[k], phi[k], forgetting, p_max)
        out[k] = theta
    return out


# ----------------------------------------------------------------------------------------
# Vehicle mass (and the road load: drag, grade) from the longitudinal force balance
#
# The whole car (Newton, body x):  sum_i Fxb_i - c_d vx |vx| - f_0 = m a_x,
# Fxb_i = Fx_i cos(delta_i) - Fy_i sin(delta_i), each wheel's Fx_i from its spin, eq. (7):
# I_w domega_i/dt = T_drive,i - T_brake,i - R_i Fx_i, with the logged torques and the measured
# wheel speeds (not the filter's Fx states: those are fitted to a_x with the mass assumed,
# so they cannot tell the mass). Three unknowns, theta = (m, c_d, f_0), regressor
# (a_x, vx |vx|, 1): braking and accelerating tell the mass, steady driving the road load,
# f_0 the part that does not grow with the speed: the road's grade (m g sin(theta), since
# the logged a_x has gravity removed) and the rolling resistance. (Mass and grade from the
# longitudinal balance by least squares: Vahidi, Stefanopoulou and Peng 2005.)

# state vector of the mass estimator (float64, N_MASS_STATE)
N_THETA = 3       # theta = (m, c_d, f_0), in a row from ME_M
(ME_M, ME_C, ME_F0, ME_T, ME_WARM, ME_F, ME_F_RAW, ME_AX, ME_AX_RAW,
 ME_V2, ME_V2_RAW) = range(11)
ME_P = 11                        # N_THETA^2 entries: the covariance of theta, row-major
ME_OM = ME_P + N_THETA**2        # 4 entries: low-passed wheel speeds
ME_OM_RAW = ME_OM + 4            # 4 entries: the last sample's wheel speeds
ME_K = ME_OM_RAW + 4             # scratch: the gains, then I - K phi' and (I - K phi') P
ME_A = ME_K + N_THETA
ME_AP = ME_A + N_THETA**2
N_MASS_STATE = ME_AP + N_THETA**2
ME_P00, ME_P11, ME_P22 = (ME_P + i * (N_THETA + 1) for i in range(N_THETA))  # variances

# parameters of the mass estimator (float64, N_MASS_PARAMS)
(MP_M0, MP_SIGMA_M0, MP_C0, MP_SIGMA_C0, MP_TAU_LP, MP_TAU_CORR, MP_SIGMA_F0, MP_SIGMA_F_REL,
 MP_CLAMP, MP_Q_REL, MP_C_MAX, MP_WHEEL_INERTIA, MP_MIN_SPEED, MP_MIN_ROLL, MP_TORQUE_REL,
 MP_MIN_AX, MP_Q_DRAG, MP_SIGMA_F00, MP_Q_F0) = range(19)
N_MASS_PARAMS = 19


def pack_mass_params(nominal_mass: float, wheel_inertia: float, drag0: float, *,
                     prior_rel_std: float = 0.08, drag_prior_std: float = 0.2,
                     lowpass: float = 0.1, correlation_time: float = 0.2,
                     force_noise: float = 100.0, force_noise_rel: float = 0.03,
                     clamp: float = 0.25, random_walk_rel: float = 0.0003,
                     drag_max: float = 2.0, min_speed: float = 3.0, min_rolling: float = 0.2,
                     torque_rel_std: float = 0.02, min_accel: float = 1.0,
                     drag_random_walk: float = 0.01, road_force_prior_std: float = 0.02,
                     road_force_random_walk: float = 0.003) -> np.ndarray:
    """Parameters of :func:`mass_update` (SI).

    ``prior_rel_std`` one-sigma of the prior on the mass, as a share of ``nominal_mass`` (a
    payload of a few passengers and luggage); ``drag0``, ``drag_prior_std`` the prior on c_d
    (kg/m, force c_d vx |vx|); ``lowpass`` s, the first-order filter applied to both sides of
    the balance (it commutes with the derivative of the wheel speed, so the balance holds
    between the filtered quantities); ``correlation_time`` s, over which the filtered
    residuals count as one independent sample; ``force_noise`` N and ``force_noise_rel``
    (share of the force) the residual's one-sigma (unmodelled forces, torque errors);
    ``clamp`` the mass stays within ``(1 +- clamp) nominal_mass``; ``random_walk_rel`` the
    mass's random walk, share of the mass per sqrt(s) (a load change); ``drag_max`` kg/m, the
    largest drag accepted; ``min_speed`` m/s; ``min_rolling`` a wheel turning slower than this
    share of the free-rolling speed counts as locked (eq. 7 then does not say what the tire
    transmits); ``torque_rel_std`` the relative error of the logged torques, constant over a
    drive (ECU estimates): it never averages out, so it floors the reported mass sigma;
    ``min_accel`` m/s^2: only a sample whose filtered |a_x| reaches it informs the mass
    (below, the accelerometer's bias, a few hundredths of m/s^2, and the unmodelled
    resistances would be a large share of m a_x); the others inform the road load alone.
    ``drag_random_walk`` kg/m per sqrt(s): the drag changes with the wind, so it is a random
    walk, not a constant learnt once. ``road_force_prior_std`` and ``road_force_random_walk``
    (per sqrt(s)) are the prior and the random walk of ``f_0``, the road load that does not
    grow with the speed (grade, rolling resistance), as a share of the nominal weight: 0.02
    is a 2 % grade; a road climbs or falls by a few per cent within tens of seconds.
    """
    mp = np.empty(N_MASS_PARAMS)
    mp[MP_M0] = nominal_mass
    mp[MP_SIGMA_M0] = prior_rel_std * nominal_mass
    mp[MP_C0] = drag0
    mp[MP_SIGMA_C0] = drag_prior_std
    mp[MP_TAU_LP] = lowpass
    mp[MP_TAU_CORR] = correlation_time
    mp[MP_SIGMA_F0] = force_noise
    mp[MP_SIGMA_F_REL] = force_noise_rel
    mp[MP_CLAMP] = clamp
    mp[MP_Q_REL] = random_walk_rel
    mp[MP_C_MAX] = drag_max
    mp[MP_WHEEL_INERTIA] = wheel_inertia
    mp[MP_MIN_SPEED] = min_speed
    mp[MP_MIN_ROLL] = min_rolling
    mp[MP_TORQUE_REL] = torque_rel_std
    mp[MP_MIN_AX] = min_accel
    mp[MP_Q_DRAG] = drag_random_walk
    weight = nominal_mass * GRAVITY
    mp[MP_SIGMA_F00] = road_force_prior_std * weight
    mp[MP_Q_F0] = road_force_random_walk * weight
    return mp


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def mass_reset(ms: np.ndarray, mp: np.ndarray) -> None:
    """The prior: nominal mass and drag, their variances, no filtered history."""
    for j in range(N_MASS_STATE):
        ms[j] = 0.0
    ms[ME_M] = mp[MP_M0]
    ms[ME_C] = mp[MP_C0]
    ms[ME_F0] = 0.0
    ms[ME_P00] = mp[MP_SIGMA_M0] ** 2
    ms[ME_P11] = mp[MP_SIGMA_C0] ** 2
    ms[ME_P22] = mp[MP_SIGMA_F00] ** 2
    ms[ME_WARM] = -1.0


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _theta_update(ms: np.ndarray, phi: tuple, e: float, r: float, update_mass: bool) -> None:
    """theta += K e, P = (I - K phi') P (I - K phi')' + K r K' (eq. 24-26 for the
    ``N_THETA`` parameters, the covariance in Joseph's form), the mass's gain 0 unless
    ``update_mass``."""
    n = N_THETA
    den = r
    for i in range(n):
        g = 0.0
        for j in range(n):
            g += ms[ME_P + n * i + j] * phi[j]
        ms[ME_K + i] = g
        den += phi[i] * g
    for i in range(n):
        ms[ME_K + i] /= den  # eq. (24)
    if not update_mass:
        ms[ME_K] = 0.0
    for i in range(n):
        ms[ME_M + i] += ms[ME_K + i] * e  # eq. (26); ME_M, ME_C, ME_F0 in a row
        for j in range(n):
            ms[ME_A + n * i + j] = (1.0 if i == j else 0.0) - ms[ME_K + i] * phi[j]
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for m in range(n):
                acc += ms[ME_A + n * i + m] * ms[ME_P + n * m + j]
            ms[ME_AP + n * i + j] = acc
    for i in range(n):  # eq. (25)
        for j in range(i, n):
            acc = ms[ME_K + i] * r * ms[ME_K + j]
            for m in range(n):
                acc += ms[ME_AP + n * i + m] * ms[ME_A + n * j + m]
            ms[ME_P + n * i + j] = acc
            ms[ME_P + n * j + i] = acc


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def mass_update(ms: np.ndarray, mp: np.ndarray, t: float, omega: np.ndarray,
                drive: np.ndarray, brake: np.ndarray, radius: np.ndarray, steer: float,
                fy_front: float, ax: float, vx: float) -> bool:
    """One sample of the mass/drag estimator; True if the sample was used for the RLS.

    ``omega[4]`` measured wheel speeds (rad/s), ``drive[4]``, ``brake[4]`` the logged
    torques (N m), ``radius[4]`` the wheels' rolling radii (m), ``steer`` the front wheels'
    angle, ``fy_front`` the front axle's lateral force (N; its component along the body x
    axis is part of the balance in a turn), ``ax`` the measured longitudinal acceleration,
    ``vx`` the filter's speed. A sample with a missing value, at low speed or with a locked
    wheel breaks the filtered history: it restarts there and is used after ``3 lowpass`` s.
    The weighted RLS (weight ``dt / correlation_time``) with a prior is eq. (24)-(26) for a
    three-parameter theta without forgetting, plus random walks of the mass (slow), the drag
    and the road force.
    """
    ok = not (math.isnan(ax) or math.isnan(vx)) and vx > mp[MP_MIN_SPEED]
    if ok:
        for i in range(4):
            w = omega[i]
            if math.isnan(w) or math.isnan(drive[i]) or math.isnan(brake[i]) \
                    or w * radius[i] < mp[MP_MIN_ROLL] * vx:
                ok = False
                break
    if not ok:
        ms[ME_WARM] = -1.0
        return False
    cd = math.cos(steer)
    f_raw = -fy_front * math.sin(steer)
    for i in range(4):
        c = cd if i < 2 else 1.0
        f_raw += (drive[i] - brake[i]) / radius[i] * c  # eq. (7), torque part
    v2 = vx * abs(vx)
    if ms[ME_WARM] < 0.0:  # (re)start the filtered history at this sample
        ms[ME_WARM] = 0.0
        ms[ME_T] = t
        ms[ME_F] = f_raw
        ms[ME_AX] = ax
        ms[ME_V2] = v2
        ms[ME_F_RAW] = f_raw
        ms[ME_AX_RAW] = ax
        ms[ME_V2_RAW] = v2
        for i in range(4):
            ms[ME_OM + i] = omega[i]
            ms[ME_OM_RAW + i] = omega[i]
        return False
    h = t - ms[ME_T]
    if not h > 0.0:
        return False
    ms[ME_T] = t
    a = h / (mp[MP_TAU_LP] + h)
    # the wheel speeds' difference sits half a sample back: so do the other inputs
    ms[ME_F] += a * (0.5 * (f_raw + ms[ME_F_RAW]) - ms[ME_F])
    ms[ME_AX] += a * (0.5 * (ax + ms[ME_AX_RAW]) - ms[ME_AX])
    ms[ME_V2] += a * (0.5 * (v2 + ms[ME_V2_RAW]) - ms[ME_V2])
    ms[ME_F_RAW] = f_raw
    ms[ME_AX_RAW] = ax
    ms[ME_V2_RAW] = v2
    y = ms[ME_F]
    iw = mp[MP_WHEEL_INERTIA]
    for i in range(4):
        c = cd if i < 2 else 1.0
        step = a * (omega[i] - ms[ME_OM + i])  # filtered domega/dt times h
        ms[ME_OM + i] += step
        ms[ME_OM_RAW + i] = omega[i]
        y -= iw * step / h / radius[i] * c  # eq. (7), wheel inertia part
    ms[ME_WARM] += h
    # random walks: the mass slowly (a load change between stops), the drag (wind) and the
    # road force (grade) faster; each variance at most its prior's
    ms[ME_P00] = min(ms[ME_P00] + (mp[MP_Q_REL] * mp[MP_M0]) ** 2 * h, mp[MP_SIGMA_M0] ** 2)
    ms[ME_P11] = min(ms[ME_P11] + mp[MP_Q_DRAG] ** 2 * h, mp[MP_SIGMA_C0] ** 2)
    ms[ME_P22] = min(ms[ME_P22] + mp[MP_Q_F0] ** 2 * h, mp[MP_SIGMA_F00] ** 2)
    if ms[ME_WARM] < 3.0 * mp[MP_TAU_LP]:
        return False
    phi0 = ms[ME_AX]
    phi1 = ms[ME_V2]
    sig = mp[MP_SIGMA_F0] ** 2 + (mp[MP_SIGMA_F_REL] * y) ** 2
    r = sig * mp[MP_TAU_CORR] / h
    e = y - phi0 * ms[ME_M] - phi1 * ms[ME_C] - ms[ME_F0]
    # too little acceleration to tell the mass: the mass is held (its gain 0) and only the
    # road load (c_d, f_0) learns; the covariance by Joseph's form, valid for any gain
    tells_mass = abs(phi0) >= mp[MP_MIN_AX]
    _theta_update(ms, (phi0 if tells_mass else 0.0, phi1, 1.0), e, r, tells_mass)
    lo = (1.0 - mp[MP_CLAMP]) * mp[MP_M0]
    hi = (1.0 + mp[MP_CLAMP]) * mp[MP_M0]
    ms[ME_M] = min(max(ms[ME_M], lo), hi)
    ms[ME_C] = min(max(ms[ME_C], 0.0), mp[MP_C_MAX])
    return True


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def mass_std(ms: np.ndarray, mp: np.ndarray) -> float:
    """One-sigma of the mass estimate: the RLS's, with the floor of the torques' scale error.

    The logged torques' relative error is constant over a drive, so it does not average out:
    it enters in the share that the data (not the prior) contributes to the estimate.
    """
    p0 = mp[MP_SIGMA_M0] ** 2
    learned = max(0.0, 1.0 - ms[ME_P00] / p0)
    floor = mp[MP_TORQUE_REL] * ms[ME_M]
    return math.sqrt(ms[ME_P00] + learned * floor * floor)
