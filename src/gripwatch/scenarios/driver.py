"""The driver: a speed controller and a path-following steering controller (compiled).

Both run every integration step inside the simulation loop.

- Longitudinal (:class:`LongMode`): ``SPEED`` tracks the speed reference with a PI law and
  the reference acceleration as feed-forward, ``F = m a_ref + drag + m (k_p e + k_i int e)``,
  turned into drive torque on the driven axle or brake torque split front/rear (with a
  reference of 0 and under 0.5 m/s it holds at least 1500 N m of brake, as a foot on the
  pedal holds a stopped car); ``COAST``
  applies no torque (throttle released); ``TORQUE`` applies the tabulated torques as given.
- Lateral: open-loop road-wheel angle from the table, or pure pursuit (Coulter 1992) on a
  path ``Y(X)`` with a speed-proportional look-ahead, referenced at the rear axle.
"""

from __future__ import annotations

import math
from enum import IntEnum

from numba import njit

from gripwatch import compiled
from gripwatch.compiled import NO_REFCOUNT
from gripwatch.model import state as _state
from gripwatch.model.state import BRAKE, DRIVE, N_INPUTS, S, U

compiled.refresh_cache(__file__, [_state])


HOLD_SPEED = 0.5  # m/s: below it, with a reference of 0, the driver holds the car
HOLD_BRAKE_TORQUE = 1500.0  # N m, the whole car's brake torque that holds it at rest


class LongMode(IntEnum):
    SPEED = 0
    COAST = 1
    TORQUE = 2


class CP(IntEnum):
    """Driver parameters."""

    KP_SPEED = 0  # 1/s
    KI_SPEED = 1  # 1/s^2
    FRONT_DRIVE_SHARE = 2  # share of drive torque on the front axle
    FRONT_BRAKE_SHARE = 3  # share of brake torque on the front axle
    MAX_DRIVE = 4  # N m, total
    MAX_BRAKE = 5  # N m, total
    PREVIEW_TIME = 6  # s
    MIN_PREVIEW = 7  # m
    WHEELBASE = 8  # m
    CG_TO_REAR = 9  # m
    MAX_STEER = 10  # rad
    MAX_STEER_RATE = 11  # rad/s
    RADIUS = 12  # m, for force -> torque
    MASS = 13  # kg
    DRAG = 14  # kg/m
    PATH_MODE = 15  # 1 when steering follows the path


N_CP = len(CP)


class CS(IntEnum):
    """Driver memory."""

    SPEED_INTEGRAL = 0
    STEER = 1


N_CS = len(CS)


@njit(cache=True, **NO_REFCOUNT)
def _table(t, dt_table, values):
    k = t / dt_table
    i = int(k)
    n = values.shape[0]
    if i >= n - 1:
        return values[n - 1]
    if i < 0:
        return values[0]
    w = k - i
    return (1.0 - w) * values[i] + w * values[i + 1]


@njit(cache=True, **NO_REFCOUNT)
def _interp(xq, xp, fp):
    """np.interp for one point: xp non-decreasing (of a repeated xp, the last point's fp, as
    np.interp), the ends held, NaN for a NaN query. numba's np.interp boxes a scalar query into
    an array, an allocation the driver, called every step, must not make."""
    n = xp.shape[0]
    if n == 1 or xq >= xp[n - 1]:
        return fp[n - 1]
    if xq < xp[0]:
        return fp[0]
    # the last lo with xp[lo] <= xq: then xp[lo + 1] > xq
    lo = 0
    hi = n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= xq:
            lo = mid
        else:
            hi = mid
    span = xp[hi] - xp[lo]
    if not span > 0.0:  # only a NaN query gets here
        return xq
    slope = (fp[hi] - fp[lo]) / span
    return slope * (xq - xp[lo]) + fp[lo]  # numpy's order of operations


@njit(cache=True, **NO_REFCOUNT)
def driver_inputs_into(t, dt, x, dt_table, steer_tab, mode_tab, vref_tab, aref_tab, drive_tab,
                       brake_tab, path_x, path_y, cp, cs, u):
    """The input vector at time ``t`` for state ``x``, into ``u``; updates the driver memory
    ``cs``."""
    for j in range(N_INPUTS):
        u[j] = 0.0
    idx = min(max(int(t / dt_table + 0.5), 0), mode_tab.shape[0] - 1)
    mode = int(mode_tab[idx])

    # Steering.
    if cp[CP.PATH_MODE] > 0.0:
        psi = x[S.YAW]
        lr = cp[CP.CG_TO_REAR]
        xr = x[S.X] - lr * math.cos(psi)
        yr = x[S.Y] - lr * math.sin(psi)
        look = max(cp[CP.MIN_PREVIEW], cp[CP.PREVIEW_TIME] * abs(x[S.VX]))
        xt = xr + look * math.cos(psi)
        yt = _interp(xt, path_x, path_y)
        eta = math.atan2(yt - yr, xt - xr) - psi
        dist = math.hypot(xt - xr, yt - yr)
        target = math.atan(2.0 * cp[CP.WHEELBASE] * math.sin(eta) / dist)
    else:
        target = _table(t, dt_table, steer_tab)
    target = min(max(target, -cp[CP.MAX_STEER]), cp[CP.MAX_STEER])
    max_change = cp[CP.MAX_STEER_RATE] * dt
    steer = cs[CS.STEER] + min(max(target - cs[CS.STEER], -max_change), max_change)
    cs[CS.STEER] = steer
    u[U.STEER] = steer

    # Longitudinal.
    if mode == LongMode.TORQUE:
        for i in range(4):
            u[DRIVE + i] = _table(t, dt_table, drive_tab[:, i])
            u[BRAKE + i] = max(_table(t, dt_table, brake_tab[:, i]), 0.0)
        cs[CS.SPEED_INTEGRAL] = 0.0
    elif mode == LongMode.SPEED:
        v = x[S.VX]
        error = _table(t, dt_table, vref_tab) - v
        integral = cs[CS.SPEED_INTEGRAL] + error * dt
        integral = min(max(integral, -5.0), 5.0)  # anti-windup, m
        cs[CS.SPEED_INTEGRAL] = integral
        m = cp[CP.MASS]
        force = (m * _table(t, dt_table, aref_tab) + cp[CP.DRAG] * v * abs(v)
                 + m * (cp[CP.KP_SPEED] * error + cp[CP.KI_SPEED] * integral))
        torque = force * cp[CP.RADIUS]
        if _table(t, dt_table, vref_tab) <= 0.0 and v < HOLD_SPEED:
            # stopped, or stopping the last bit: the foot stays on the brake, as a driver's
            # does (a PI law alone lets the car creep: 0.04 m/s with the Table 1 car)
            torque = min(torque, -HOLD_BRAKE_TORQUE)
            cs[CS.SPEED_INTEGRAL] = 0.0
        if torque >= 0.0:
            torque = min(torque, cp[CP.MAX_DRIVE])
            front = cp[CP.FRONT_DRIVE_SHARE]
            u[DRIVE + 0] = 0.5 * front * torque
            u[DRIVE + 1] = 0.5 * front * torque
            u[DRIVE + 2] = 0.5 * (1.0 - front) * torque
            u[DRIVE + 3] = 0.5 * (1.0 - front) * torque
        else:
            torque = min(-torque, cp[CP.MAX_BRAKE])
            front = cp[CP.FRONT_BRAKE_SHARE]
            u[BRAKE + 0] = 0.5 * front * torque
            u[BRAKE + 1] = 0.5 * front * torque
            u[BRAKE + 2] = 0.5 * (1.0 - front) * torque
            u[BRAKE + 3] = 0.5 * (1.0 - front) * torque
    else:
        cs[CS.SPEED_INTEGRAL] = 0.0
