"""The whole estimator: EKF, normal forces, friction in use and the road's peak friction.

One numba kernel, :func:`run_kernel`, runs every step of a log: the EKF time update
(``ekf.predict``, sub-stepped so that no step exceeds ``max_dt``; the sample times need not
be evenly spaced) and measurement update (``ekf.update``), the normal forces of eq. (17)
corrected (:mod:`normal_forces`), the paper's RLS of eq. (23)-(26) for the friction in use
(:mod:`rls`), and the grid posterior of the road's peak friction (:mod:`peak_friction`), into
preallocated outputs. :func:`estimate` runs it over a whole log; :class:`Estimator` runs the
same kernel one sample at a time for a control loop, so both give the same numbers.

Departures from the paper:

- the RLS forgetting factor is ``lambda = exp(-dt / rls_time_constant)`` per sample, so its
  memory is a time, whatever the sample rate (the paper's lambda is per sample); the forces
  it is fed are already filtered, so its default memory is short (0.02 s, lambda 0.61 at
  100 Hz: with 0.05 s it lagged a brake step enough to miss 0.05 RMSE in 3 more of the 24
  validation runs);
- the slips of eq. (18)-(21) are computed with each wheel's own velocity,
  ``(vx - r y_i, vy + r x_i)`` rotated into the wheel frame by the steer angle for the front
  wheels (paper-notes.md, eq. 18-19), the measured wheel speed where there is a sample (else
  the filter's), and the wheel's free-rolling radius: ``v_wheel / omega`` averaged while the
  wheel transmits little longitudinal force, is on the ground (a fifth of its static load)
  and rolls (spin within 5 % of the ground speed): under braking or drive the filter's
  radius state trades off against the very slip to be measured, and a lifted wheel spinning
  free would teach a radius far too small;
- lateral forces: the split of an axle's estimated total between its two wheels is not
  observable (paper-notes.md, "Observability"). With ``load_split`` it is shared as two
  brush tires at one slip angle on a uniform road share it (:func:`_brush_axle_share`): by
  cornering stiffness short of the limit, the lighter tire stiffer per unit load
  (``split_stiffness_peak_load``), by sliding force (normal force times the axle's friction
  estimate) at it; each weighted by the lateral share of its slip's direction, so that a
  spinning inner wheel (front drive in a hard turn) or a locked one carries little lateral
  force. (Shared by normal force alone, the lightly loaded inner tire of a hard turn short of
  the limit read a friction in use too low: 13 of 24 validation runs within 0.05, 17 now.)
- the peak friction is beyond the paper (see :mod:`peak_friction`). Its estimate is fed
  back as the friction the filter's tire prior assumes (``P.MU_PRIOR_XX``,
  ``feedback_mu``), a wheel not yet identified taking the best identified wheel's, so that
  the prior saturates near the road's real limit;
- a peak-friction update is skipped while the filter rejects that wheel's speed or resets
  its force (a transient it does not follow), and the force's variance there includes
  ``force_lag`` times its rate.
- the vehicle's mass is estimated online (not in the paper; :func:`rls.mass_update`): each
  wheel's longitudinal force from its spin, eq. (7), with the logged drive and brake torques
  and the measured wheel speed, summed against ``m a_x`` plus the aerodynamic drag (its
  coefficient a second unknown). It needs the wheel speeds and all torques (the standard
  sensor set); only braking or accelerating (filtered ``|a_x| >= mass_min_accel``) tells
  the mass: at constant speed (a steady turn, a step steer) it stays the vehicle file's, with
  its prior sigma (``mass_prior_rel_std``). The estimated mass sets the static loads and the
  load transfer of the normal forces and (``mass_estimation="filter"``) the filter's ``m``
  and static loads; the unsprung masses are kept, the sprung mass takes the difference, and
  the static loads scale with the mass (the extra load at the CG). Its sigma includes the
  logged torques' scale error (``torque_rel_std``) and enters each ``fz_XX_std``. With
  ``"filter"`` the learnt drag and road force (a grade) replace the filter's generic drag;
- a normal force is never below zero: past lift-off the linear load transfer would make it
  pull (and the LTR pass +-1); the ``fz_XX`` columns and the LTR take it as 0, its one-sigma
  stays the linear model's, and the other wheels keep their linear loads (their sum then
  exceeds the weight by what the lifted wheel would have pulled: 3.6 % at most in a mu 1.0
  J-turn);
- the friction in use divides by ``max(Fz, fz_floor Fz0)`` (ill-conditioned near lift-off);
  the utilization ``mu_used / mu`` takes mu at least 0.05 and is never NaN;
- the front/rear load transfer follows the body's pitch mode driven by the filter's forces
  (``pitch_dynamics``; :func:`normal_forces.normal_forces_dynamic`), not the filter's pitch
  states (which drift in long turns).

Output columns beyond the spec: ``yaw_rate``, ``roll_rate``, ``pitch_rate``, ``heave`` (with
``_std``), ``ltr_std``, ``mu_identified_XX``, ``slip_x_XX``, ``slip_y_XX`` (the theoretical
slips used), ``nis``, ``n_measurements``, ``mass`` and ``mass_std`` (kg).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numba import njit

from gripwatch import compiled
from gripwatch.compiled import NO_REFCOUNT
from gripwatch.estimation import ekf, plausibility, rls
from gripwatch.estimation import normal_forces as nf
from gripwatch.estimation import peak_friction as pf
from gripwatch.estimation import process_model as pm
from gripwatch.estimation.process_model import N_INPUTS, N_MEAS, N_STATES, P, S
from gripwatch.estimation.rls import rls_update
from gripwatch.wheels import WHEEL_NAMES

# numba keys a cached function by its own file only: drop this module's cache when a kernel
# it calls changes (see gripwatch.compiled).
compiled.refresh_cache(__file__, [ekf, pm, nf, pf, rls])

# rows of the per-step "misc" output
M_LTR, M_LTR_STD, M_SIDESLIP, M_SIDESLIP_STD, M_NIS, M_NUSED, M_MASS, M_MASS_STD = range(8)
N_MISC = 8

# loop configuration vector
(C_MAX_DT, C_FEEDBACK, C_RLS_TAU, C_RLS_P0, C_RLS_PMAX, C_TRANSFER_STD, C_STATIC_STD,
 C_FREE_ROLL, C_RADIUS_TAU, C_RADIUS_STD, C_FORCE_LAG, C_LOAD_SPLIT, C_MASS, C_FZ_FLOOR,
 C_PITCH_DYN, C_SPLIT_KY_PEAK, C_SPLIT_STD, C_ATTITUDE_STD, C_RADIUS_LEARNT,
 C_RADIUS_PRIOR_STD, C_STILL_TIME, C_STILL_SPEED, C_STILL_OMEGA, C_STILL_YAW_STD,
 C_STILL_VY_STD, C_STILL_GYRO_STD, C_TIRE_LAG) = range(27)
N_CFG = 27
Z_OMEGA = int(pm.Z.OMEGA_FL)
Z_SPEED = int(pm.Z.SPEED)
Z_YAW_RATE = int(pm.Z.YAW_RATE)
Z_ROLL_RATE = int(pm.Z.ROLL_RATE)
Z_PITCH_RATE = int(pm.Z.PITCH_RATE)
STANDSTILL_FILTER_TIME = 0.1
"""s, low-pass of the speed sensors for the standstill check: the simulator's sensor noise
(0.05 m/s, 0.05 rad/s at 100 Hz) comes down to 0.011, a fifth of the thresholds. With
``standstill_time`` on top, the start-stop drive's stops count as at rest 0.8-1.0 s after
the car falls below 0.05 m/s (about 0.5 s after it stops)."""
_STILL_UNKNOWN = 1e9  # a low-pass of the standstill check not yet started: reads as moving
EFFECTIVE_RADIUS_SHARE = 1.0 / 3.0
"""Share of the tire's vertical deflection by which the effective rolling radius falls
short of the unloaded one, R_e ~ R_0 - (R_0 - R_loaded) / 3 (the contact patch's
sin(theta)/theta; Jazar, Vehicle Dynamics: Theory and Application)."""
_PRIOR_REFERENCE_INTERVAL = pm.PRIOR_REFERENCE_INTERVAL
Z_AX = int(pm.Z.AX)
U_DRIVE = int(pm.U.DRIVE_TORQUE_FL)
U_BRAKE = int(pm.U.BRAKE_TORQUE_FL)
MASS_MODES = {"off": 0.0, "loads": 1.0, "filter": 2.0}

# nominal values the estimated mass scales (``loads_nominal``)
L_UNSPRUNG, L_FZ0 = 0, 1  # total unsprung mass; 4 static wheel loads
N_LOADS = 5

# carried clock/state of the loop
K_T_PREV, K_STARTED = 0, 1
K_PF_LAST = 2  # 4 entries: time of each wheel's last peak-friction update
K_MU_MEAN = 6  # 4 entries: each wheel's peak-friction mean and one-sigma, as last computed
K_MU_STD = 10  # (the posterior changes only when it is updated; with the track prior on,
# the fused moments are the reported ones and these are not formed)
K_MU_STALE = 14  # 4 entries: 1 when the posterior changed since its moments were computed
K_FUSED_MEAN = 18  # 4 + 4 entries: the reported mu and sigma with the track partner's prior
K_FUSED_STD = 22
K_STILL_TIME = 26  # s the car has been at rest so far (0 while it moves)
K_STILL_TOTAL = 27  # s of standstill updates over the log
K_STILL_SPEED = 28  # the speed sensor, low-passed over STANDSTILL_FILTER_TIME
K_STILL_OMEGA = 29  # 4 entries: each wheel-speed sensor, low-passed likewise
N_CLOCK = 33
TRACK_PARTNER = (2, 3, 0, 1)  # fl-rl, fr-rr: the wheel ahead or behind on the same track


@dataclass(frozen=True)
class EstimatorTuning:
    """Tuning of the whole estimator (SI).

    Attributes:
        filter: the EKF's noise levels, gates and model assumptions (``ekf.FilterTuning``).
        peak: the peak-friction estimator's (``peak_friction.PeakFrictionTuning``).
        max_dt: s, longest EKF prediction step; a longer sample interval is sub-stepped.
        max_gap: s, a longer interval between two samples (a logger pause; or a time column
            not in seconds) restarts the filter at the sample after it, from that sample as
            at a log's start: the car's motion over the gap is unknown, and sub-stepping
            across it would cost time in proportion to the gap (a 10^4 s gap: 10^6 steps).
            The friction and mass estimates carry on, as do the filter's rolling radii,
            sensor biases and cornering stiffness; the peak friction's posterior widens
            over the gap as over any time without evidence.
        rls_time_constant: s, memory of the friction-in-use RLS (lambda = exp(-dt/tau)).
        rls_p0: initial RLS covariance (1/N^2).
        rls_p_max: bound of the RLS covariance (against wind-up).
        transfer_rel_std: relative one-sigma of the modelled load transfer.
        static_rel_std: relative one-sigma of the static wheel loads (mass, CG position).
        static_attitude_std: rad, one-sigma of the body's roll and pitch at rest, which the
            filter takes as zero: no sensor here sees a static attitude (a load in the boot,
            a passenger on one side, the tire pressures, the suspension's own trim). One
            occupant moves the Table 1 car's body by 0.07 deg of pitch (75 kg 0.6 m behind
            the CG against its springs' 3.4e5 N m/rad) and 0.16 deg of roll (0.35 m to one
            side against 9.2e4 N m/rad): 0.1 deg. Added to the reported roll and pitch
            sigmas only; the filter's covariance describes the motion about that attitude.
        feedback_mu: the friction the filter's tire prior assumes: ``"off"`` (the filter's
            own ``mu_prior``), ``"own"`` (each wheel's peak-friction estimate) or
            ``"shared"`` (a wheel whose friction is not identified takes the best
            identified wheel's).
        free_rolling_force: |Fx| / Fz below which a wheel counts as free rolling.
        radius_time_constant: s, how fast the free-rolling radius follows the filter's.
        radius_std: m, one-sigma of the free-rolling radius used in the slips. The
            ``radius_XX`` columns report that radius once the wheel has rolled free (before,
            the filter's), with this one-sigma and the load's effect on it.
        radius_learn_time: s, free rolling a wheel must have been seen for before its
            free-rolling radius counts as learnt (one-sigma ``radius_std``; before, the
            relative one-sigma ``radius_prior_rel_std``; at most ``radius_time_constant``).
            Until the wheel first rolls free its slips take the effective rolling radius of
            the vehicle file (its ``effective_rolling_radius``, else ``R0 - (R0 - R_loaded)
            / 3``: :data:`EFFECTIVE_RADIUS_SHARE`), then the running mean of its
            free-rolling radius. (The filter's radius state is not a
            prior for them: it starts at the loaded radius, 3.6 % short of the effective one
            on the Table 1 car, and under drive or braking trades off against the slip; a
            drive that started from rest and pulled away read its driven wheels' slip as
            -0.02 against a true 0.024, the peak friction's stiffnesses learnt 40 per unit
            load from it, and the first stop then read a dry road's friction as 0.3.)
        radius_prior_rel_std: relative one-sigma of that prior radius (tread wear alone moves
            a passenger tire's radius by about 2 %).
        standstill_time: s; the car counts as at rest once the speed sensor and every
            wheel-speed sensor used, each low-passed (:data:`STANDSTILL_FILTER_TIME`), have
            read below ``standstill_speed`` (m/s) and ``standstill_wheel_speed`` (rad/s) for
            this long.
            At rest each sample adds the pseudo-measurements yaw rate = 0 (one-sigma
            ``standstill_yaw_rate_std``, rad/s) and v_y = 0 (``standstill_vy_std``, m/s): a
            car whose wheels do not turn neither yaws nor slides, so the yaw gyro's reading
            is its offset (taken with ``standstill_gyro_std``, rad/s, a yaw-rate sensor's
            white noise at 100 Hz) and is read off at every stop, as an ESC calibrates its
            gyro; after twice ``standstill_time`` at rest (the body has settled) the roll-
            and pitch-rate gyros' too, with roll and pitch rate = 0 (same one-sigma).
            (Without it a log starting at rest with a gyro 0.02 rad/s off kept a yaw rate of
            0.016 rad/s while parked, and once moving drifted to 27 deg of sideslip; roll-
            and pitch-rate gyros 0.005 rad/s off put the roll 1.1 deg off.)
            ``standstill_time = 0``: off.
            Creeping at full lock within the wheel-speed threshold (0.018 m/s on the Table 1
            car) is a yaw rate of at most 0.004 rad/s. It needs the wheel speeds (off with
            the paper's sensors: a speed sensor alone does not tell a creep from rest) and
            trusts them: wheel-speed sensors that read 0 while the car creeps (passive ones
            below 1-3 km/h) and a speed derived from them would pass a creep for rest, and a
            creep at 0.3 m/s at full lock yaws at 0.05 rad/s. A dropout of any speed sensor
            used ends the time at rest.
        force_lag: s, lag of the filtered force behind the slip in a transient; the force
            rate times it is added to the force's one-sigma for the peak-friction update.
        load_split: share each axle's estimated lateral force between its wheels in
            proportion to their normal forces, each times the lateral share of its slip's
            direction (a spinning or locked wheel carries little lateral force); the
            ``fy_XX`` columns, the friction in use and the peak friction use it. False keeps
            the filter's own split.
        split_stiffness_peak_load: with ``load_split``, the normal force, in static wheel
            loads, at which a tire's cornering stiffness peaks: the ``PKY2`` of the Magic
            Formula's ``Ky = PKY1 Fz0 sin(2 atan(Fz / (PKY2 Fz0)))`` (Pacejka 2012, eq.
            4.E25, camber left out). Short of the limit an axle's force is then shared by
            the two tires' brush curves (:func:`_brush_axle_share`), so the lightly loaded
            inner tire, stiffer per unit load, carries more than its share of the load.
            Passenger-car property files have PKY2 of 1.4-3.3 about a nominal load near the
            static one (``shared/data/tir``); 2 is the Pacejka 2012 passenger-car tire's
            (``Sedan_Pac02Tire``). 0: shared as at the friction limit.
        mass_estimation: ``"filter"`` (the estimated mass sets the normal forces' static
            loads and load transfer and the filter's parameter vector: its ``m`` in the
            force balances, its static loads), ``"loads"`` (normal forces only) or
            ``"off"`` (the vehicle file's mass throughout). See :func:`rls.mass_update`.
        mass_prior_rel_std: one-sigma of the vehicle file's mass, share of it.
        mass_min_accel: m/s^2, the filtered |a_x| from which a sample informs the mass.
        torque_rel_std: relative error of the logged torques (constant over a drive): the
            floor of the mass's one-sigma once it is learnt.
        pitch_dynamics: the front/rear load transfer goes through the body's pitch mode
            (``normal_forces.normal_forces_dynamic``); False: quasi-static.
        tire_lag: the roll's share of the load transfer reaches the ground through the
            tires' vertical compliance (``normal_forces.tire_vertical_lag``), where the roll
            rate is measured; False: at once.
        split_model_std: with ``load_split``, the one-sigma error of the split's departure
            from the load-proportional share, as a fraction of that departure (the same force,
            of opposite signs, on the two wheels). The departure comes from the assumed load
            dependence of the cornering stiffness (``split_stiffness_peak_load``): right for
            tires like the project's, wrong for a tire whose stiffness is proportional to its
            load (the independent model's, where the brush split gave the inner tire of a hard
            turn twice its share and a confidently high peak friction). At the limit the
            split is by sliding force and the departure vanishes. It is a slow bias: the
            peak-friction update counts it with the normal force's correlation time.
        fz_floor: the friction in use |F| / Fz takes Fz at least this share of the static
            load (near lift-off the ratio is ill-conditioned; the ``fz_XX`` columns are not
            floored, so a lift-off still shows there and in the LTR, as a load of 0).
    """

    filter: ekf.FilterTuning = field(default_factory=ekf.FilterTuning)
    peak: pf.PeakFrictionTuning = field(default_factory=pf.PeakFrictionTuning)
    max_dt: float = 0.01
    max_gap: float = 2.0
    rls_time_constant: float = 0.02
    rls_p0: float = 1e-6
    rls_p_max: float = 1e-4
    transfer_rel_std: float = nf.TRANSFER_REL_STD
    static_rel_std: float = nf.STATIC_REL_STD
    static_attitude_std: float = math.radians(0.1)
    feedback_mu: str = "shared"
    free_rolling_force: float = 0.05
    radius_time_constant: float = 2.0
    radius_std: float = 0.0015
    radius_learn_time: float = 0.5
    radius_prior_rel_std: float = 0.01
    standstill_time: float = 0.5
    standstill_speed: float = 0.05
    standstill_wheel_speed: float = 0.05
    standstill_yaw_rate_std: float = 0.002
    standstill_vy_std: float = 0.01
    standstill_gyro_std: float = 0.003
    force_lag: float = 0.1
    load_split: bool = True
    split_stiffness_peak_load: float = 2.0
    mass_estimation: str = "filter"
    mass_prior_rel_std: float = 0.08
    mass_min_accel: float = 1.0
    torque_rel_std: float = 0.02
    fz_floor: float = 0.05
    pitch_dynamics: bool = True
    tire_lag: bool = True
    split_model_std: float = 1.0

    def config(self) -> np.ndarray:
        c = np.empty(N_CFG)
        c[C_MAX_DT] = self.max_dt
        c[C_FEEDBACK] = {"off": 0.0, "own": 1.0, "shared": 2.0}[self.feedback_mu]
        c[C_RLS_TAU] = self.rls_time_constant
        c[C_RLS_P0] = self.rls_p0
        c[C_RLS_PMAX] = self.rls_p_max
        c[C_TRANSFER_STD] = self.transfer_rel_std
        c[C_STATIC_STD] = self.static_rel_std
        c[C_FREE_ROLL] = self.free_rolling_force
        c[C_RADIUS_TAU] = self.radius_time_constant
        c[C_RADIUS_STD] = self.radius_std
        c[C_FORCE_LAG] = self.force_lag
        c[C_RADIUS_LEARNT] = self.radius_learn_time
        c[C_RADIUS_PRIOR_STD] = self.radius_prior_rel_std
        c[C_STILL_TIME] = self.standstill_time
        c[C_STILL_SPEED] = self.standstill_speed
        c[C_STILL_OMEGA] = self.standstill_wheel_speed
        c[C_STILL_YAW_STD] = self.standstill_yaw_rate_std
        c[C_STILL_VY_STD] = self.standstill_vy_std
        c[C_STILL_GYRO_STD] = self.standstill_gyro_std
        c[C_LOAD_SPLIT] = 1.0 if self.load_split else 0.0
        c[C_MASS] = MASS_MODES[self.mass_estimation]
        c[C_FZ_FLOOR] = self.fz_floor
        c[C_PITCH_DYN] = 1.0 if self.pitch_dynamics else 0.0
        c[C_TIRE_LAG] = 1.0 if self.tire_lag else 0.0
        c[C_SPLIT_KY_PEAK] = self.split_stiffness_peak_load
        c[C_SPLIT_STD] = self.split_model_std
        c[C_ATTITUDE_STD] = self.static_attitude_std
        return c


# ----------------------------------------------------------------------------------------
# the kernel


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, inline="always",
      **NO_REFCOUNT)
def _wheel_slip(i, x, cov, steer, p, omega_meas, omega_var, rad, rad_var):
    """Theoretical slips of wheel i (eq. 18-21 corrected) and their variances.

    The wheel's velocity comes from the filter (vx, vy, yaw rate); its spin from the wheel-speed
    sensor where it has a sample (``omega_meas`` not NaN, variance ``omega_var``), else from the
    filter; its rolling radius ``rad`` is the free-rolling radius (see :func:`run_kernel`).
    """
    xi = p[6 + i]
    _, _, vxw, vyw = pm.wheel_frame_velocity(i, x, steer, p)
    io = S.OMEGA_FL + i
    if math.isnan(omega_meas):
        om = x[io]
        var_om = cov[io, io]
    else:
        om = omega_meas
        var_om = omega_var
    sx, sy = pf.theoretical_slip(vxw, vyw, om, rad)
    v2 = max(vxw * vxw, 1.0)
    # first-order variances (the small steer rotation of the velocity errors neglected)
    var_sx = (rad * rad * var_om + om * om * rad_var
              + (rad * om) ** 2 / v2 * cov[S.VX, S.VX]) / v2
    var_sy = (cov[S.VY, S.VY] + xi * xi * cov[S.YAW_RATE, S.YAW_RATE]
              + 2.0 * xi * cov[S.VY, S.YAW_RATE]) / v2
    if i < 2:
        # a front wheel's angle is the steer less bias_steer: d s_y / d bias = v_x / |v_x|
        db = vxw / math.sqrt(v2)
        var_sy += db * (db * cov[S.BIAS_STEER, S.BIAS_STEER]
                        + 2.0 * (cov[S.VY, S.BIAS_STEER] + xi * cov[S.YAW_RATE, S.BIAS_STEER])
                        / math.sqrt(v2))
    return sx, sy, max(var_sx, 0.0), max(var_sy, 0.0), vxw


SLIP_DIRECTION_FLOOR = 0.02
"""Stiffness-weighted slip (force per unit load, -) below which a slip's direction is taken
as lateral: the slip estimates' noise (a few thousandths) must not turn it at will."""


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, inline="always",
      **NO_REFCOUNT)
def _lateral_direction(slip_x, slip_y, pf_p):
    """Share of a tire's force that is lateral, from the direction of its slip: ``|c_y s_y| /
    |(c_x s_x, c_y s_y)|`` with the peak-friction prior's stiffnesses per unit load.

    Isotropic friction (Pacejka 2012, sec. 3.3, combined slip of the brush model): the force
    lies along the stiffness-weighted slip, so a spinning or locked wheel carries little
    lateral force. Both parts are floored by :data:`SLIP_DIRECTION_FLOOR` (a slip too small
    to have a direction counts as lateral).

    Departure: at the friction limit this is exact for the brush model; in its linear range
    the brush model's lateral force does not yet depend on the longitudinal slip, and the
    full brush weight (with the estimated peak friction) was tried: on the project's
    simulated runs it split the axles worse than this (friction in use within 0.05 in 9 of
    24 runs against 10, peak friction in band 0.89 of the time against 0.94), as the Magic
    Formula's combined slip reduces the lateral force with the longitudinal slip from the
    start.
    """
    ex = pf_p[pf.PF.CX0] * slip_x
    ey = pf_p[pf.PF.CY0] * slip_y
    e0 = SLIP_DIRECTION_FLOOR
    return math.sqrt(ey * ey + e0 * e0) / math.sqrt(ex * ex + ey * ey + e0 * e0)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, inline="always",
      **NO_REFCOUNT)
def _brush_force(c, f, a):
    """Lateral brush force (N) and its slopes d/da, d/df at slip angle ``a`` (rad) of a tire of
    linear stiffness ``c`` (N/rad) and sliding force ``f`` (N): ``f (1 - (1 - c a / (3
    f))^3)`` up to the sliding slip ``3 f / c``, then ``f`` (Pacejka 2012, sec. 3.3,
    parabolic pressure)."""
    q = 1.0 - c * a / (3.0 * f)
    if q <= 0.0:
        return f, 0.0, 1.0
    q2 = q * q
    return f * (1.0 - q2 * q), c * q2, 1.0 - 3.0 * q2 + 2.0 * q2 * q


_NEWTON_RTOL = 1e-12  # relative step at which _brush_axle_share's Newton steps stop


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _brush_axle_share(total, c_l, c_r, f_l, f_r, slip):
    """Left tire's share of an axle's lateral force ``total`` (N, any sign) when both tires
    run at one slip angle on brush curves (:func:`_brush_force`) of linear stiffness ``c_l,
    c_r`` (N/rad) and sliding force ``f_l, f_r`` (N, > 0); ``slip`` (rad, >= 0) is the slip
    angle estimated from the motion.

    Short of the limit the tires share by stiffness, at it by sliding force. Where is the
    axle on its curves? If the curves at ``slip`` give more than the total, the road offers
    less than ``f`` (just onto a slippery patch, the friction estimate is still the old
    road's): both sliding forces are scaled by the ``k < 1`` that makes them give the total
    at that slip. Otherwise the slip estimate is the smaller (a tire stiffer than the
    prior's) and the common slip angle is solved from the total. Both by Newton's method,
    at most 12 and 16 steps, stopping once a step moves the root by less than 1e-12 of it:
    where Newton converges quadratically the root is then exact to rounding (it took 3-4
    steps, then wandered by an ulp or two until the cap, as it did when every call ran all
    the steps: 200 ns a call, 0.4 us a sample); near the sliding limit, where it gains only a
    third per step, the cap ends it as before. The result moved by 4e-11 relative at most
    (300000 random axles); it is a function of the inputs alone, so a streamed log still
    gives the batch result to the last digit.
    """
    target = abs(total)
    if target >= f_l + f_r:
        return f_l / (f_l + f_r)
    fy_l, _, _ = _brush_force(c_l, f_l, slip)
    fy_r, _, _ = _brush_force(c_r, f_r, slip)
    if fy_l + fy_r > target:
        # the total is a concave, rising function of k: from k = 1 above the root a first
        # step lands at or below it, then the steps rise monotonically to it
        k_lo = target / (f_l + f_r)
        k = 1.0
        for _ in range(12):
            fy_l, _, dk_l = _brush_force(c_l, k * f_l, slip)
            fy_r, _, dk_r = _brush_force(c_r, k * f_r, slip)
            slope = dk_l * f_l + dk_r * f_r
            if slope <= 0.0:
                break
            k_new = min(max(k + (target - fy_l - fy_r) / slope, k_lo), 1.0)
            done = abs(k_new - k) <= _NEWTON_RTOL * k
            k = k_new
            if done:
                break
        fy_l, _, _ = _brush_force(c_l, k * f_l, slip)
        fy_r, _, _ = _brush_force(c_r, k * f_r, slip)
        return fy_l / max(fy_l + fy_r, 1e-12)
    # the total is a concave, rising function of the slip angle: from the linear guess the
    # steps rise monotonically to the root (by 2/3 per step only within a few per cent of
    # the sliding sum)
    a_sl = max(3.0 * f_l / c_l, 3.0 * f_r / c_r)
    a = target / (c_l + c_r)
    for _ in range(16):
        fy_l, da_l, _ = _brush_force(c_l, f_l, a)
        fy_r, da_r, _ = _brush_force(c_r, f_r, a)
        if da_l + da_r <= 0.0:
            break
        a_new = min(a + (target - fy_l - fy_r) / (da_l + da_r), a_sl)
        done = abs(a_new - a) <= _NEWTON_RTOL * a
        a = a_new
        if done:
            break
    fy_l, _, _ = _brush_force(c_l, f_l, a)
    fy_r, _, _ = _brush_force(c_r, f_r, a)
    return fy_l / max(fy_l + fy_r, 1e-12)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, inline="always",
      **NO_REFCOUNT)
def _slip_radius_var(radius_free, i, cfg):
    """m^2, the variance of the radius wheel i's slips take (``radius_learn_time``)."""
    if radius_free[1, i] >= cfg[C_RADIUS_LEARNT]:
        return cfg[C_RADIUS_STD] ** 2
    return (cfg[C_RADIUS_PRIOR_STD] * radius_free[0, i]) ** 2


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _effective_radius_prior(p, static_load):
    """m, a wheel's free-rolling radius before it is learnt: the vehicle file's effective
    rolling radius, else R0 - (R0 - R_loaded) / 3 at the static load (see
    ``EstimatorTuning.radius_learn_time``)."""
    if p[P.EFFECTIVE_RADIUS] > 0.0:
        return p[P.EFFECTIVE_RADIUS]
    return p[P.UNLOADED_RADIUS] - EFFECTIVE_RADIUS_SHARE * static_load / p[P.TIRE_STIFFNESS]


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _at_rest(k, z, z_valid, x, dt, cfg, clock):
    """Whether the car has been at rest for ``standstill_time`` (EstimatorTuning): the speed
    sensor and each wheel-speed sensor used, low-passed over STANDSTILL_FILTER_TIME, near
    zero, and the filter's v_x too; never without wheel speeds. A dropout of a speed sensor
    used restarts the count. Updates the low-passes and the time at rest in ``clock``."""
    if dt <= 0.0:
        # the log's first sample or a restart: from "moving" until the sensors say otherwise
        clock[K_STILL_SPEED] = _STILL_UNKNOWN
        for i in range(4):
            clock[K_STILL_OMEGA + i] = _STILL_UNKNOWN
        clock[K_STILL_TIME] = 0.0
        return False
    a = 1.0 - math.exp(-dt / STANDSTILL_FILTER_TIME)
    still = abs(x[S.VX]) < 2.0 * cfg[C_STILL_SPEED]
    wheels = 0
    if z_valid[Z_SPEED]:
        v = z[k, Z_SPEED]
        if math.isnan(v):
            still = False
        else:
            clock[K_STILL_SPEED] = v if clock[K_STILL_SPEED] == _STILL_UNKNOWN else (
                clock[K_STILL_SPEED] + a * (v - clock[K_STILL_SPEED]))
            still = still and abs(clock[K_STILL_SPEED]) < cfg[C_STILL_SPEED]
    for i in range(4):
        if z_valid[Z_OMEGA + i]:
            wheels += 1
            om = z[k, Z_OMEGA + i]
            if math.isnan(om):
                still = False
            else:
                j = K_STILL_OMEGA + i
                clock[j] = om if clock[j] == _STILL_UNKNOWN else clock[j] + a * (om - clock[j])
                still = still and abs(clock[j]) < cfg[C_STILL_OMEGA]
    still = still and wheels >= 2
    clock[K_STILL_TIME] = clock[K_STILL_TIME] + dt if still else 0.0
    return clock[K_STILL_TIME] >= cfg[C_STILL_TIME]


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _gyro_at_rest(k, z, z_valid, x, cov, row, rate, bias, scale, cfg, var_bounds, ws):
    """At rest: the rate state ``rate`` is 0 and gyro row ``row`` reads its offset ``bias``.

    The rate is pinned (one-sigma ``standstill_yaw_rate_std``), then the offset takes the
    reading with the gyro's own noise (``standstill_gyro_std``) and what is left of the rate's
    variance; both variances scale by ``scale`` (0.01 s over the interval). The filter's row
    for that gyro, which carries model error as well (five times the sensor's noise, so the
    offset would take minutes), skips the sample: it is set to NaN here and its value
    returned for the caller to put back after the update (NaN: nothing taken).
    """
    ekf.state_update(x, cov, rate, 0.0, scale * cfg[C_STILL_YAW_STD] ** 2, var_bounds, ws)
    reading = z[k, row]
    if not z_valid[row] or math.isnan(reading):
        return math.nan
    ekf.state_update(x, cov, bias, reading - x[rate],
                     scale * cfg[C_STILL_GYRO_STD] ** 2 + cov[rate, rate], var_bounds, ws)
    z[k, row] = math.nan
    return reading


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def run_kernel(
    k0, k1, t, z, u, z_valid,
    x, cov, p, q, r_diag, gate, var_bounds, ws, status, u_prev,
    rls_theta, rls_p, radius_free, pf_state, pf_last_point, pf_scratch, pf_marg, pf_p, mus,
    cfg, clock, wheel_slip,
    fz, fz_jac, fz_std, jac_cols, nf_scratch, fz_cov, fy_split, status_counts,
    mass_state, mass_p, p_loads, loads_nominal, mass_scratch, nf_state,
    out_x, out_var, out_fz, out_fz_std, out_mu_used, out_mu, out_mu_std, out_misc, out_slip,
):
    """Run samples ``k0 .. k1-1`` in place (inputs indexed [sample, quantity]; outputs
    [quantity, sample], but ``out_x`` and ``out_var`` [sample, state]).

    The filter state (``x``, ``cov``, workspaces), the friction estimators' states and
    ``clock`` carry over between calls, so running a log in pieces gives the same result.
    ``p_loads`` is the parameter vector of the normal forces (``p`` with the estimated mass),
    ``loads_nominal`` the vehicle file's unsprung mass and static loads (:data:`L_FZ0`),
    ``mass_scratch`` a (4, 4) scratch array, ``nf_state[10]`` the normal forces' pitch mode
    (2) and the tires' vertical lag (8),
    ``pf_marg`` (3, 4, N_MU) each wheel's mu posterior, the prior it gives its track partner
    and a scratch row; ``wheel_slip`` (5, 4) a scratch array.
    """
    track = pf_p[pf.PF.TRACK_STD] > 0.0
    max_dt = cfg[C_MAX_DT]
    period = pf_p[pf.PF.UPDATE_PERIOD]
    min_speed = pf_p[pf.PF.MIN_SPEED]
    for k in range(k0, k1):
        tk = t[k]
        uk = u[k]
        if clock[K_STARTED] > 0.0:
            dt = tk - clock[K_T_PREV]
            nsub = int(math.ceil(dt / max_dt - 1e-9))
            if nsub < 1:
                nsub = 1
            h = dt / nsub
            for _ in range(nsub):
                ekf.predict(x, cov, u_prev, p, q, h, var_bounds, ws)  # input held from k-1
        else:
            dt = 0.0
            if clock[K_STARTED] == 0.0:
                # the log's first sample; a restart after a gap (-1) keeps the peak
                # friction's clocks, so that its posterior widens over the gap's time
                for i in range(4):
                    clock[K_PF_LAST + i] = tk - (i * period) / 4.0
                    clock[K_MU_STALE + i] = 1.0
            clock[K_STARTED] = 1.0
        clock[K_T_PREV] = tk
        p[P.UPDATE_INTERVAL] = dt if dt > 0.0 else _PRIOR_REFERENCE_INTERVAL
        # the steer as the front tires' slip sees it, through their relaxation (pm.slip_steer):
        # sigma ds/dt + |v_x| s = |v_x| u solved exactly over the interval for the steer
        # interpolated linearly between its samples (first-order hold), time constant
        # tau = sigma / |v_x|, |v_x| at least P.SLIP_SPEED; a = exp(-dt / tau)
        relax = p[P.RELAXATION_LENGTH]
        if relax > 0.0:
            if dt > 0.0 and not math.isnan(p[P.SLIP_STEER]):  # NaN: not started (defensive)
                tau = relax / max(abs(x[S.VX]), p[P.SLIP_SPEED])
                a = math.exp(-dt / tau)
                p[P.SLIP_STEER] = (uk[0] - a * (u_prev[0] - p[P.SLIP_STEER])
                                   - (uk[0] - u_prev[0]) * (tau / dt) * (1.0 - a))
            else:
                p[P.SLIP_STEER] = uk[0]
        taken_yaw = taken_roll = taken_pitch = math.nan
        if cfg[C_STILL_TIME] > 0.0 and _at_rest(k, z, z_valid, x, dt, cfg, clock):
            # at rest: no yaw, no sideslip velocity (EstimatorTuning.standstill_time); before
            # the sensors' update, so that each gyro's reading is taken as its offset
            scale = _PRIOR_REFERENCE_INTERVAL / dt
            ekf.state_update(x, cov, S.VY, 0.0, scale * cfg[C_STILL_VY_STD] ** 2,
                             var_bounds, ws)
            taken_yaw = _gyro_at_rest(k, z, z_valid, x, cov, Z_YAW_RATE, S.YAW_RATE,
                                      S.BIAS_YAW_RATE, scale, cfg, var_bounds, ws)
            # the body's pitch and roll settle after the stop (0.2 mrad/s of pitch rate 0.8 s
            # after the start-stop drive's stops, 0.01 mrad/s after 1.5 s): their gyros later
            if clock[K_STILL_TIME] >= 2.0 * cfg[C_STILL_TIME]:
                taken_roll = _gyro_at_rest(k, z, z_valid, x, cov, Z_ROLL_RATE, S.ROLL_RATE,
                                           S.BIAS_ROLL_RATE, scale, cfg, var_bounds, ws)
                taken_pitch = _gyro_at_rest(k, z, z_valid, x, cov, Z_PITCH_RATE,
                                            S.PITCH_RATE, S.BIAS_PITCH_RATE, scale, cfg,
                                            var_bounds, ws)
            clock[K_STILL_TOTAL] += dt
        nis, n_used = ekf.update(x, cov, z[k], z_valid, uk, p, r_diag, gate, var_bounds,
                                 ws, status)
        # the gyros' rows skipped the samples taken as their offsets (_gyro_at_rest)
        if not math.isnan(taken_yaw):
            z[k, Z_YAW_RATE] = taken_yaw
        if not math.isnan(taken_roll):
            z[k, Z_ROLL_RATE] = taken_roll
        if not math.isnan(taken_pitch):
            z[k, Z_PITCH_RATE] = taken_pitch
        for j in range(uk.shape[0]):
            u_prev[j] = uk[j]
        for m in range(N_MEAS):
            status_counts[m, status[m]] += 1
        steer = uk[0]
        # relaxed, less the steer's offset: the slips' lateral part needs it; their longitudinal
        # part takes it too: the angle's difference d moves s_x by about (v_y / v_x) d, second
        # order in the small angles (the free-rolling radius below is learnt with the raw steer)
        tire_steer = pm.tire_steer(x, uk, p)
        # the vehicle's mass from the longitudinal balance (eq. 7 per wheel against m a_x)
        if cfg[C_MASS] > 0.0:
            for i in range(4):
                mass_scratch[0, i] = z[k, Z_OMEGA + i]
                mass_scratch[1, i] = uk[U_DRIVE + i]
                mass_scratch[2, i] = uk[U_BRAKE + i]
                r_i = radius_free[0, i]
                mass_scratch[3, i] = r_i if r_i > 0.0 else x[S.RADIUS_FL + i]
            rls.mass_update(mass_state, mass_p, tk, mass_scratch[0], mass_scratch[1],
                            mass_scratch[2], mass_scratch[3], steer,
                            x[S.FY_FL] + x[S.FY_FR], z[k, Z_AX], x[S.VX])
            mass = mass_state[rls.ME_M]
            scale = mass / mass_p[rls.MP_M0]
            p_loads[P.MASS] = mass
            p_loads[P.SPRUNG_MASS] = mass - loads_nominal[L_UNSPRUNG]
            p_loads[P.SPRUNG_SHARE] = p_loads[P.SPRUNG_MASS] / mass
            for i in range(4):
                p_loads[P.FZ0_FL + i] = scale * loads_nominal[L_FZ0 + i]
            if cfg[C_MASS] > 1.0:
                p[P.MASS] = mass
                # the learnt road load (drag and road force), not the generic drag: a wrong
                # road load is a steady v_x' error, which the filter's v_y r term absorbs in
                # a turn (0.5 deg of sideslip on the reference ramp steer, whose car has no
                # drag; more on a grade)
                p[P.DRAG] = mass_state[rls.ME_C]
                p[P.ROAD_FORCE] = mass_state[rls.ME_F0]
                p[P.SPRUNG_MASS] = p_loads[P.SPRUNG_MASS]
                p[P.SPRUNG_SHARE] = p_loads[P.SPRUNG_SHARE]
                for i in range(4):
                    p[P.FZ0_FL + i] = p_loads[P.FZ0_FL + i]
        mass_sd = rls.mass_std(mass_state, mass_p)
        mass_rel = mass_sd / mass_state[rls.ME_M]
        # normal forces, eq. (17) corrected, with their one-sigma, and the LTR
        if cfg[C_PITCH_DYN] > 0.0:
            nf.normal_forces_dynamic(x, steer, p_loads, fz, fz_jac, nf_state[:2], dt)
        else:
            nf.normal_forces(x, steer, p_loads, fz, fz_jac)
        if cfg[C_TIRE_LAG] > 0.0 and z_valid[Z_ROLL_RATE]:
            # only where the gyro holds the filter's roll to the body's: with the paper's
            # sensors the roll is the model's own, and the lag on it made the transfer worse
            # (a mu 0.5 lane change: 299 -> 483 N RMSE)
            nf.tire_vertical_lag(x, fz, p_loads, nf_state[2:], dt)
        nf.load_covariance(cov, fz_jac, jac_cols, nf_scratch, fz_cov)
        nf.normal_force_std_of(fz_cov, p_loads, fz, cfg[C_TRANSFER_STD], cfg[C_STATIC_STD],
                               fz_std)
        # a normal force never pulls: past lift-off the linear load transfer would go below
        # zero (and the LTR past +-1), the ground holds the wheel at zero
        for i in range(4):
            if fz[i] < 0.0:
                fz[i] = 0.0
        ltr, ltr_std = nf.load_transfer_ratio_of(fz, fz_cov)
        lam = math.exp(-dt / cfg[C_RLS_TAU]) if dt > 0.0 else 1.0
        # each wheel's theoretical slips first: the lateral split below uses them
        for i in range(4):
            fx = x[S.FX_FL + i]
            # free-rolling (effective) radius, by its definition: wheel-centre speed over
            # wheel spin while the wheel transmits little longitudinal force. The filter's
            # radius state is not used for the slip: under braking or drive it trades off
            # against the slip, which is what is to be measured.
            if radius_free[0, i] <= 0.0:
                radius_free[0, i] = _effective_radius_prior(p, p_loads[P.FZ0_FL + i])
            om_meas = z[k, Z_OMEGA + i]
            # on the ground (half its static load at least: a wheel near lift-off carries no
            # force because it carries no load, and may spin free) and rolling with it (the
            # spin within 5 % of the ground speed at the radius so far)
            loaded = fz[i] > 0.2 * p_loads[P.FZ0_FL + i]
            if (dt > 0.0 and loaded and abs(fx) < cfg[C_FREE_ROLL] * fz[i]
                    and not math.isnan(om_meas) and om_meas > 1.0):
                _, _, vxw, _ = pm.wheel_frame_velocity(i, x, steer, p)
                if vxw > min_speed and abs(om_meas * radius_free[0, i] / vxw - 1.0) < 0.05:
                    # running mean over the free-rolling time so far, then a low pass
                    radius_free[1, i] = min(radius_free[1, i] + dt, cfg[C_RADIUS_TAU])
                    a = dt / radius_free[1, i]
                    radius_free[0, i] += a * (vxw / om_meas - radius_free[0, i])
            sx, sy, vsx, vsy, vxw = _wheel_slip(
                i, x, cov, tire_steer, p, z[k, Z_OMEGA + i], r_diag[Z_OMEGA + i],
                radius_free[0, i], _slip_radius_var(radius_free, i, cfg))
            wheel_slip[0, i] = sx
            wheel_slip[1, i] = sy
            wheel_slip[2, i] = vsx
            wheel_slip[3, i] = vsy
            wheel_slip[4, i] = vxw
            out_slip[i, k] = sx
            out_slip[4 + i, k] = sy
        # lateral forces: the axle's total is observed (ay, yaw rate), its split between the
        # two wheels only through the filter's tire prior (paper-notes.md, "Observability").
        # With load_split the axle total is shared as two brush tires at one slip angle on a
        # uniform road would share it (:func:`_brush_axle_share`): by cornering stiffness
        # short of the limit, by sliding force (normal force times friction) at it, each
        # times the lateral share of its slip's direction (:func:`_lateral_direction`): a
        # spinning or locked wheel, its force along its slip, carries little lateral force.
        for a in range(2):
            il = 2 * a
            ir = il + 1
            total = x[S.FY_FL + il] + x[S.FY_FL + ir]
            var_total = (cov[S.FY_FL + il, S.FY_FL + il] + cov[S.FY_FL + ir, S.FY_FL + ir]
                         + 2.0 * cov[S.FY_FL + il, S.FY_FL + ir])
            d_l = _lateral_direction(wheel_slip[0, il], wheel_slip[1, il], pf_p)
            d_r = _lateral_direction(wheel_slip[0, ir], wheel_slip[1, ir], pf_p)
            w_l = max(fz[il], 0.0) * d_l
            w_r = max(fz[ir], 0.0) * d_r
            share_l = w_l / (w_l + w_r) if w_l + w_r > 1.0 else 0.5
            load_share_l = share_l
            ky_peak = cfg[C_SPLIT_KY_PEAK]
            if ky_peak > 0.0 and w_l > 1.0 and w_r > 1.0:
                # short of the limit the tires share by cornering stiffness, higher per unit
                # load on the lighter tire; at the limit by sliding force. Both tires' brush
                # curves take the lower of their two friction estimates: a wheel's own would
                # feed back (more share, more friction in use, a higher estimate, more share).
                fz0_l = p_loads[P.FZ0_FL + il]
                fz0_r = p_loads[P.FZ0_FL + ir]
                # Ky = PKY1 Fz0 sin(2 atan(Fz / (PKY2 Fz0))), sin(2 atan z) = 2 z / (1 + z^2),
                # scaled so that the prior's cornering stiffness per unit load holds at the
                # static load (z = 1 / PKY2 there)
                ky_scale = pf_p[pf.PF.CY0] * (ky_peak * ky_peak + 1.0) / (2.0 * ky_peak)
                z_l = fz[il] / (ky_peak * fz0_l)
                z_r = fz[ir] / (ky_peak * fz0_r)
                c_l = ky_scale * d_l * fz0_l * 2.0 * z_l / (1.0 + z_l * z_l)
                c_r = ky_scale * d_r * fz0_r * 2.0 * z_r / (1.0 + z_r * z_r)
                k_mu = K_FUSED_MEAN if track else K_MU_MEAN
                mu_a = max(min(clock[k_mu + il], clock[k_mu + ir]), 0.1)
                slip_a = 0.5 * (abs(wheel_slip[1, il]) + abs(wheel_slip[1, ir]))
                share_l = _brush_axle_share(total, c_l, c_r, mu_a * w_l, mu_a * w_r, slip_a)
            for i in (il, ir):
                if cfg[C_LOAD_SPLIT] > 0.0 and w_l + w_r > 1.0:
                    share = share_l if i == il else 1.0 - share_l
                    fy_split[0, i] = share * total
                    fy_split[1, i] = share * share * var_total
                    # the split is a model (unobservable: paper-notes.md). Its departure from
                    # the load-proportional share (the brush curves' stiffness per unit load)
                    # is the doubtful part; its error, the same force on both wheels with
                    # opposite signs, is a slow bias
                    bias = cfg[C_SPLIT_STD] * (share_l - load_share_l) * total
                    fy_split[2, i] = bias * bias
                    fy_split[3, i] = bias if i == il else -bias
                else:
                    fy_split[0, i] = x[S.FY_FL + i]
                    fy_split[1, i] = cov[S.FY_FL + i, S.FY_FL + i]
                    fy_split[2, i] = 0.0
                    fy_split[3, i] = 0.0
        changed = 0  # bit i: wheel i's posterior changed in this step
        for i in range(4):
            fx = x[S.FX_FL + i]
            fy = fy_split[0, i]
            fres = math.sqrt(fx * fx + fy * fy)
            sx = wheel_slip[0, i]
            sy = wheel_slip[1, i]
            vsx = wheel_slip[2, i]
            vsy = wheel_slip[3, i]
            vxw = wheel_slip[4, i]
            # friction in use, eq. (23)-(26): y = |F|, regressor F_N, floored: |F| / F_N is
            # ill-conditioned as F_N -> 0 (a lifting wheel), and F_N < 0 (the linear load
            # transfer past lift-off) would turn the ratio's sign
            fz_reg = max(fz[i], cfg[C_FZ_FLOOR] * p_loads[P.FZ0_FL + i])
            rls_theta[i], rls_p[i] = rls_update(rls_theta[i], rls_p[i], fres, fz_reg, lam,
                                                cfg[C_RLS_PMAX])
            # the road's peak friction
            if tk - clock[K_PF_LAST + i] >= period - 1e-9:
                elapsed = tk - clock[K_PF_LAST + i]
                # no update while the filter refuses this wheel's speed (a transient it does
                # not follow: its force and slip are not to be trusted)
                if vxw > min_speed and (status[Z_OMEGA + i] != ekf.STATUS_REJECTED
                                        and status[Z_OMEGA + i] != ekf.STATUS_FORCE_RESET):
                    ix = S.FX_FL + i
                    if fres > 1e-6:
                        fvar = (fx * fx * cov[ix, ix] + fy * fy * fy_split[1, i]) / (fres * fres)
                        frate = (fx * x[S.FX_RATE_FL + i] + fy * x[S.FY_RATE_FL + i]) / fres
                        split_var = fy * fy * fy_split[2, i] / (fres * fres)
                        split_err = fy * fy_split[3, i] / fres  # its signed effect on |F|
                    else:
                        fvar = 0.5 * (cov[ix, ix] + fy_split[1, i])
                        frate = 0.0
                        split_var = 0.5 * fy_split[2, i]
                        split_err = 0.0
                    # the slow errors that follow the load transfer, each with its sign (the
                    # peak friction carries them as one state: peak_friction's docstring):
                    # the transfer model's, as |F| / Fz sees it, and the split's
                    fz0 = p_loads[P.FZ0_FL + i]
                    transfer_err = cfg[C_TRANSFER_STD] * (fz[i] - fz0)
                    transfer_eff = -fres / max(fz[i], 1.0) * transfer_err
                    bias_sign = transfer_eff if abs(transfer_eff) >= abs(split_err) else split_err
                    # in a fast transient the filtered force lags the slip (which comes from
                    # the wheel speed at once): a lag of force_lag seconds, as variance
                    fvar += (cfg[C_FORCE_LAG] * frate) ** 2
                    pf.peak_friction_update(pf_state, i, pf_p, mus, elapsed, fx, fy, fz[i],
                                            fvar, fz_std[i] ** 2, sx, sy, vsx, vsy,
                                            pf_last_point[i], pf_scratch, fz0, split_var,
                                            transfer_err * transfer_err,
                                            1.0 if bias_sign >= 0.0 else -1.0)
                    clock[K_PF_LAST + i] = tk
                    clock[K_MU_STALE + i] = 1.0
            if clock[K_MU_STALE + i] > 0.0:
                pf.marginal(pf_state, i, pf_marg[0, i])
                if track:  # the fused moments below are reported (and split the axles)
                    pf.track_prior(pf_marg[0, i], pf_p, pf_marg[1, i], pf_scratch)
                else:
                    clock[K_MU_MEAN + i], clock[K_MU_STD + i] = pf.moments_of(
                        pf_marg[0, i], mus, pf_p)
                clock[K_MU_STALE + i] = 0.0
                changed |= 1 << i
            mean = clock[K_MU_MEAN + i]
            sd = clock[K_MU_STD + i]
            out_fz[i, k] = fz[i]
            # the mass's share: F and F_N share it, so the friction's evidence leaves it out
            out_fz_std[i, k] = math.sqrt(fz_std[i] ** 2
                                         + (mass_rel * p_loads[P.FZ0_FL + i]) ** 2)
            out_mu_used[i, k] = rls_theta[i]
            out_mu[i, k] = mean
            out_mu_std[i, k] = sd
        if track:
            # the road under a wheel is what its track partner found there too: report each
            # wheel's posterior times the partner's (widened, mixed) posterior
            for i in range(4):
                j = TRACK_PARTNER[i]
                if changed & ((1 << i) | (1 << j)):
                    clock[K_FUSED_MEAN + i], clock[K_FUSED_STD + i] = pf.fused_moments(
                        pf_marg[0, i], pf_marg[1, j], mus, pf_p, pf_marg[2, i])
                out_mu[i, k] = clock[K_FUSED_MEAN + i]
                out_mu_std[i, k] = clock[K_FUSED_STD + i]
        if cfg[C_FEEDBACK] > 0.0:
            # the friction the filter's tire prior assumes: each wheel's own estimate, or,
            # where that is not identified, the best identified wheel's (the road under the
            # four wheels is usually one road: a rear tire's saturation is seen only through
            # the sideslip, which the prior shapes)
            best = -1
            for i in range(4):
                if out_mu_std[i, k] < pf_p[pf.PF.IDENTIFIED_STD] and (
                        best < 0 or out_mu_std[i, k] < out_mu_std[best, k]):
                    best = i
            for i in range(4):
                value = out_mu[i, k]
                if (cfg[C_FEEDBACK] > 1.0 and best >= 0
                        and out_mu_std[i, k] >= pf_p[pf.PF.IDENTIFIED_STD]):
                    value = out_mu[best, k]
                p[P.MU_PRIOR_FL + i] = max(value, 0.1)
        for j in range(N_STATES):
            out_x[k, j] = x[j]
            out_var[k, j] = max(cov[j, j], 0.0)
        # What the filter's covariance does not carry, in the reported sigmas (the model's
        # own error, as the normal forces' transfer_rel_std): the roll and pitch angles and
        # the LTR are off by the error of the mass, CG height and roll/pitch stiffness
        # (a relative error, transfer_rel_std), the angles also by the body's unobserved
        # attitude at rest (static_attitude_std); a wheel's lateral force by its axle's split,
        # unobservable (paper-notes.md): the split model's bias, and the error of the load
        # share from the normal forces' (anti-correlated across the axle: one transfer)
        rel = cfg[C_TRANSFER_STD]
        attitude_var = cfg[C_ATTITUDE_STD] ** 2
        out_var[k, S.ROLL] += (rel * x[S.ROLL]) ** 2 + attitude_var
        out_var[k, S.PITCH] += (rel * x[S.PITCH]) ** 2 + attitude_var
        for a in range(2):
            il = 2 * a
            ir = il + 1
            fz_l = max(fz[il], 0.0)
            fz_r = max(fz[ir], 0.0)
            both = fz_l + fz_r
            share_std = ((fz_r * fz_std[il] + fz_l * fz_std[ir]) / (both * both)
                         if both > 1.0 else 0.5)
            total = fy_split[0, il] + fy_split[0, ir]
            for i in (il, ir):
                out_x[k, S.FY_FL + i] = fy_split[0, i]
                out_var[k, S.FY_FL + i] = (max(fy_split[1, i], 0.0) + fy_split[2, i]
                                           + (total * share_std) ** 2)
        for i in range(4):
            if radius_free[1, i] > 0.0:
                # the rolling radius reported is the free-rolling one the slips use (wheel-
                # centre speed over spin, learnt while the wheel rolls free), not the
                # filter's state, which holds the loaded-radius prior. It is an average over
                # the loads it was learnt at; the effective radius moves with the load by a
                # third of the tire's deflection, R_e ~ R_0 - (R_0 - R_loaded) / 3 (the
                # contact patch's sin(theta)/theta; Jazar, Vehicle Dynamics: Theory and
                # Application), which its one-sigma takes in
                dr = EFFECTIVE_RADIUS_SHARE * (fz[i] - p_loads[P.FZ0_FL + i]) / p[
                    P.TIRE_STIFFNESS]
                out_x[k, S.RADIUS_FL + i] = radius_free[0, i]
                out_var[k, S.RADIUS_FL + i] = _slip_radius_var(radius_free, i, cfg) + dr * dr
        vx = x[S.VX]
        vy = x[S.VY]
        v2 = vx * vx + vy * vy
        out_misc[M_LTR, k] = ltr
        out_misc[M_LTR_STD, k] = math.sqrt(ltr_std * ltr_std + (rel * ltr) ** 2)
        out_misc[M_SIDESLIP, k] = math.atan2(vy, vx)
        if v2 > 1e-6:
            var_b = (vx * vx * cov[S.VY, S.VY] + vy * vy * cov[S.VX, S.VX]
                     - 2.0 * vx * vy * cov[S.VX, S.VY]) / (v2 * v2)
        else:
            var_b = 0.0
        out_misc[M_SIDESLIP_STD, k] = math.sqrt(max(var_b, 0.0))
        out_misc[M_NIS, k] = nis
        out_misc[M_NUSED, k] = n_used
        out_misc[M_MASS, k] = mass_state[rls.ME_M]
        out_misc[M_MASS_STD, k] = mass_sd


# ----------------------------------------------------------------------------------------
# Python side


_STATE_COLUMNS = (
    ("vx", S.VX), ("vy", S.VY), ("yaw_rate", S.YAW_RATE), ("roll", S.ROLL),
    ("pitch", S.PITCH), ("roll_rate", S.ROLL_RATE), ("pitch_rate", S.PITCH_RATE),
    ("heave", S.HEAVE), ("cornering_stiffness", S.CORNERING_STIFFNESS),
)


def estimate_columns() -> list[str]:
    """Columns of the estimate log, in order (spec names, then the extras)."""
    cols = ["t"]
    for name, _ in _STATE_COLUMNS:
        cols += [name, name + "_std"]
    for group in ("omega", "radius", "fx", "fy", "fz", "mu"):
        for w in WHEEL_NAMES:
            cols += [f"{group}_{w}", f"{group}_{w}_std"]
    cols += ["sideslip", "sideslip_std"]
    cols += [f"mu_used_{w}" for w in WHEEL_NAMES]
    cols += [f"utilization_{w}" for w in WHEEL_NAMES]
    cols += ["ltr", "ltr_std"]
    cols += [f"mu_identified_{w}" for w in WHEEL_NAMES]
    cols += [f"slip_x_{w}" for w in WHEEL_NAMES] + [f"slip_y_{w}" for w in WHEEL_NAMES]
    cols += ["nis", "n_measurements", "mass", "mass_std"]
    return cols


MU_FLOOR = 0.05
"""Smallest road friction the utilization divides by (mu_used / mu)."""


def _utilization(used, mu):
    """mu_used / mu, NaN-free: mu floored at :data:`MU_FLOOR`, a missing mu taken as 1."""
    mu = np.where(np.isfinite(mu), mu, 1.0)
    ratio = used / np.maximum(mu, MU_FLOOR)
    return np.where(np.isfinite(ratio), ratio, 0.0)


class _Outputs:
    """Preallocated per-sample outputs of the kernel."""

    def __init__(self, n: int):
        # the states by sample: the kernel writes a sample's 40 states and variances
        # contiguously (by quantity, 80 stores into as many pages per sample cost 0.8 us of
        # the 12 us step); the other outputs by quantity, each a column of the estimate log
        self.x = np.empty((n, N_STATES))
        self.var = np.empty((n, N_STATES))  # the states' variances (their sqrt: once, here)
        self.fz = np.empty((4, n))
        self.fz_std = np.empty((4, n))
        self.mu_used = np.empty((4, n))
        self.mu = np.empty((4, n))
        self.mu_std = np.empty((4, n))
        self.misc = np.empty((N_MISC, n))
        self.slip = np.empty((8, n))

    def columns(self, t: np.ndarray, identified_std: float) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {"t": t}
        for name, idx in _STATE_COLUMNS:
            out[name] = np.ascontiguousarray(self.x[:, idx])
            out[name + "_std"] = np.sqrt(self.var[:, idx])
        for group, base in (("omega", S.OMEGA_FL), ("radius", S.RADIUS_FL), ("fx", S.FX_FL),
                            ("fy", S.FY_FL)):
            for i, w in enumerate(WHEEL_NAMES):
                out[f"{group}_{w}"] = np.ascontiguousarray(self.x[:, base + i])
                out[f"{group}_{w}_std"] = np.sqrt(self.var[:, base + i])
        for i, w in enumerate(WHEEL_NAMES):
            out[f"fz_{w}"] = self.fz[i]
            out[f"fz_{w}_std"] = self.fz_std[i]
        for i, w in enumerate(WHEEL_NAMES):
            out[f"mu_{w}"] = self.mu[i]
            out[f"mu_{w}_std"] = self.mu_std[i]
        out["sideslip"] = self.misc[M_SIDESLIP]
        out["sideslip_std"] = self.misc[M_SIDESLIP_STD]
        for i, w in enumerate(WHEEL_NAMES):
            out[f"mu_used_{w}"] = self.mu_used[i]
        for i, w in enumerate(WHEEL_NAMES):
            out[f"utilization_{w}"] = _utilization(self.mu_used[i], self.mu[i])
        out["ltr"] = self.misc[M_LTR]
        out["ltr_std"] = self.misc[M_LTR_STD]
        for i, w in enumerate(WHEEL_NAMES):
            out[f"mu_identified_{w}"] = self.mu_std[i] < identified_std
        for i, w in enumerate(WHEEL_NAMES):
            out[f"slip_x_{w}"] = self.slip[i]
            out[f"slip_y_{w}"] = self.slip[4 + i]
        out["nis"] = self.misc[M_NIS]
        out["n_measurements"] = self.misc[M_NUSED].astype(np.int64)
        out["mass"] = self.misc[M_MASS]
        out["mass_std"] = self.misc[M_MASS_STD]
        return out

    def row(self, k: int, t: float, identified_std: float) -> dict[str, Any]:
        """Row ``k`` as a dict of Python scalars, same names and order as :meth:`columns`."""
        x = self.x[k].tolist()
        sd = np.sqrt(self.var[k]).tolist()
        fz = self.fz[:, k].tolist()
        fz_sd = self.fz_std[:, k].tolist()
        mu = self.mu[:, k].tolist()
        mu_sd = self.mu_std[:, k].tolist()
        used = self.mu_used[:, k].tolist()
        misc = self.misc[:, k].tolist()
        slip = self.slip[:, k].tolist()
        out: dict[str, Any] = {"t": t}
        for name, idx in _STATE_COLUMNS:
            out[name] = x[idx]
            out[name + "_std"] = sd[idx]
        for group, base in (("omega", S.OMEGA_FL), ("radius", S.RADIUS_FL), ("fx", S.FX_FL),
                            ("fy", S.FY_FL)):
            for i, w in enumerate(WHEEL_NAMES):
                out[f"{group}_{w}"] = x[base + i]
                out[f"{group}_{w}_std"] = sd[base + i]
        for i, w in enumerate(WHEEL_NAMES):
            out[f"fz_{w}"] = fz[i]
            out[f"fz_{w}_std"] = fz_sd[i]
        for i, w in enumerate(WHEEL_NAMES):
            out[f"mu_{w}"] = mu[i]
            out[f"mu_{w}_std"] = mu_sd[i]
        out["sideslip"] = misc[M_SIDESLIP]
        out["sideslip_std"] = misc[M_SIDESLIP_STD]
        for i, w in enumerate(WHEEL_NAMES):
            out[f"mu_used_{w}"] = used[i]
        for i, w in enumerate(WHEEL_NAMES):
            out[f"utilization_{w}"] = float(_utilization(np.float64(used[i]),
                                                         np.float64(mu[i])))
        out["ltr"] = misc[M_LTR]
        out["ltr_std"] = misc[M_LTR_STD]
        for i, w in enumerate(WHEEL_NAMES):
            out[f"mu_identified_{w}"] = mu_sd[i] < identified_std
        for i, w in enumerate(WHEEL_NAMES):
            out[f"slip_x_{w}"] = slip[i]
            out[f"slip_y_{w}"] = slip[4 + i]
        out["nis"] = misc[M_NIS]
        out["n_measurements"] = int(misc[M_NUSED])
        out["mass"] = misc[M_MASS]
        out["mass_std"] = misc[M_MASS_STD]
        return out


_KEPT_OVER_A_GAP = np.array([*range(S.RADIUS_FL, S.RADIUS_RR + 1),
                             *range(S.BIAS_YAW_RATE, S.BIAS_STEER + 1)])
"""States that a restart after a gap keeps: the car's and the sensors', not the motion's."""
_SENSOR_BIASES = ((S.BIAS_YAW_RATE, pm.Z.YAW_RATE), (S.BIAS_AX, pm.Z.AX), (S.BIAS_AY, pm.Z.AY),
                  (S.BIAS_ROLL_RATE, pm.Z.ROLL_RATE), (S.BIAS_PITCH_RATE, pm.Z.PITCH_RATE),
                  (S.BIAS_STEER, -1))
"""(offset state, measurement row; -1: the steer input) of the sensor offsets reported."""


class Estimator:
    """Streaming estimator: one sample in, one row of the estimate log out.

    ``Estimator(vehicle=None, sensors="standard", tuning=None, columns=None)``;
    ``columns`` are the sensor columns the log will have (default: all the spec's), which
    decide the measurements used. :meth:`step` takes a mapping of column name to value
    (missing or NaN: a dropout, coasted over) and returns the row as a dict. The numbers are
    those of :func:`estimate` on the same samples.
    """

    def __init__(self, vehicle=None, sensors: str = "standard",
                 tuning: EstimatorTuning | None = None, columns=None):
        from gripwatch.model.params import load_vehicle

        self.vehicle = vehicle if vehicle is not None else load_vehicle()
        self.sensors = sensors
        if isinstance(tuning, ekf.FilterTuning):
            tuning = EstimatorTuning(filter=tuning)
        elif isinstance(tuning, pf.PeakFrictionTuning):
            tuning = EstimatorTuning(peak=tuning)
        self.tuning = tuning or EstimatorTuning()
        ft = self.tuning.filter
        if columns is None:
            columns = [c for c in pm.MEASUREMENT_COLUMNS if c] + list(pm.INPUT_COLUMNS)
        self.columns_present = tuple(columns)
        self.z_valid = ekf.sensor_mask(sensors, self.columns_present)
        self.u_mask = ekf.input_mask(sensors, self.columns_present)
        # a log with some wheels' drive torques has the others' as 0 (the spec's default:
        # a front-driven car logs the front ones); none at all leaves them unknown
        drive_known = bool(self.u_mask[pm.U.DRIVE_TORQUE_FL:pm.U.DRIVE_TORQUE_RR + 1].any())
        self.p = pm.pack_params(self.vehicle, ft)
        self.q = ft.q_vector(sensors, drive_torque_known=drive_known,
                             roll_rate_measured=bool(self.z_valid[pm.Z.ROLL_RATE]))
        self.r_diag = ft.r_vector()
        self.gate = ft.gate_vector()
        self.var_bounds = ft.var_bounds()
        self.ws = ekf.make_workspace()
        self.u_prev = np.zeros(N_INPUTS)
        self.status = np.zeros(N_MEAS, dtype=np.int64)
        self.status_counts = np.zeros((N_MEAS, ekf.N_STATUS), dtype=np.int64)
        self.pf_p = pf.pack_peak_friction(self.tuning.peak)
        self.mus = pf.mu_grid(self.pf_p)
        self.pf_state = pf.new_peak_friction_state(self.pf_p)
        self.pf_last_point = np.zeros((4, 3))
        self.pf_scratch = compiled.aligned_zeros(pf.SCRATCH_SIZE)
        self.pf_marg = compiled.aligned_zeros((3, 4, pf.N_MU))
        self.wheel_slip = np.zeros((5, 4))  # s_x, s_y, their variances, wheel speed
        self.rls_theta = np.zeros(4)
        self.rls_p = np.full(4, self.tuning.rls_p0)
        self.radius_free = np.zeros((2, 4))  # value, free-rolling time seen
        self.cfg = self.tuning.config()
        self.clock = np.zeros(N_CLOCK)
        self.fz = np.empty(4)
        self.fz_jac = np.empty((4, nf.N_JAC))
        self.fz_std = np.empty(4)
        self.jac_cols = np.empty(nf.N_JAC, dtype=np.int64)
        nf.jacobian_states(self.jac_cols)
        self.nf_scratch = np.empty((nf.N_JAC + 4, nf.N_JAC))  # nf.load_covariance's
        self.fz_cov = np.empty((4, 4))  # the wheel loads' covariance, as the filter's implies
        # force, its variance, the split's bias variance, that bias (signed)
        self.fy_split = np.zeros((4, 4))
        # the mass: observable where each wheel's force follows from eq. (7), i.e. with the
        # wheel speeds and all the torques; else it stays the vehicle file's
        tun = self.tuning
        mass_observable = bool(
            self.z_valid[pm.Z.OMEGA_FL:pm.Z.OMEGA_RR + 1].all()
            and self.u_mask[pm.U.DRIVE_TORQUE_FL:pm.U.BRAKE_TORQUE_RR + 1].all())
        if not 0.0 <= tun.radius_learn_time <= tun.radius_time_constant:
            raise ValueError("radius_learn_time must be within [0, radius_time_constant] (the "
                             f"free-rolling time counted stops there), got "
                             f"{tun.radius_learn_time!r}")
        for name in ("radius_prior_rel_std", "standstill_speed", "standstill_wheel_speed",
                     "standstill_yaw_rate_std", "standstill_vy_std", "standstill_gyro_std"):
            if not getattr(tun, name) > 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(tun, name)!r}")
        if not tun.standstill_time >= 0.0:
            raise ValueError(f"standstill_time must be >= 0 (0: off), got "
                             f"{tun.standstill_time!r}")
        if tun.mass_estimation not in MASS_MODES:
            raise ValueError(f"mass_estimation must be one of {sorted(MASS_MODES)}, "
                             f"got {tun.mass_estimation!r}")
        if not mass_observable:
            self.cfg[C_MASS] = 0.0
        self.mass_observable = mass_observable
        self.mass_p = rls.pack_mass_params(
            float(self.p[P.MASS]), float(self.p[P.WHEEL_INERTIA]), float(self.p[P.DRAG]),
            prior_rel_std=tun.mass_prior_rel_std, min_accel=tun.mass_min_accel,
            torque_rel_std=tun.torque_rel_std)
        self.mass_state = np.empty(rls.N_MASS_STATE)
        rls.mass_reset(self.mass_state, self.mass_p)
        self.p_loads = self.p.copy()
        self.loads_nominal = np.empty(N_LOADS)
        self.loads_nominal[L_UNSPRUNG] = self.p[P.MASS] - self.p[P.SPRUNG_MASS]
        self.loads_nominal[L_FZ0:L_FZ0 + 4] = self.p[P.FZ0_FL:P.FZ0_FL + 4]
        self.mass_scratch = np.empty((4, 4))
        self.nf_state = np.zeros(10)
        self.x: np.ndarray | None = None
        self.cov: np.ndarray | None = None
        self._u_last = np.zeros(N_INPUTS)
        self._one = _Outputs(1)
        self._t = np.empty(1)
        self._z = np.empty((1, N_MEAS))
        self._u = np.empty((1, N_INPUTS))
        self.samples = 0
        self.restarts: list[float] = []  # t of the last sample before each restarting gap
        self.source = ""  # the log's name in messages (``estimate`` sets it)

    # -- both paths
    def _start(self, first_sample) -> None:
        x, cov = ekf.initial_state(first_sample, self.vehicle, self.tuning.filter, self.p)
        self.x = compiled.aligned_copy(x)  # the kernels' loops over them vectorise
        self.cov = compiled.aligned_copy(cov)

    def _restart(self, sample) -> None:
        """After a gap longer than ``tuning.max_gap``: the filter's motion states (speeds,
        attitude, wheel spins, tire forces) start afresh from this sample; what belongs to
        the car and its sensors carries on with its covariance (rolling radii, sensor
        biases, cornering stiffness), as do the friction and mass estimates."""
        kept = _KEPT_OVER_A_GAP
        x_old, cov_old = self.x.copy(), self.cov.copy()
        self._start(sample)
        ekf.forget_recent(self.ws)  # no rejection streak, nor a Jacobian, from before the gap
        self.x[kept] = x_old[kept]
        block = cov_old[np.ix_(kept, kept)]
        self.cov[kept, :] = 0.0
        self.cov[:, kept] = 0.0
        self.cov[np.ix_(kept, kept)] = block
        self.clock[K_STARTED] = -1.0  # no prediction across the gap (run_kernel)
        self.restarts.append(float(self.clock[K_T_PREV]))
        if len(self.restarts) == 1:
            where = f"{self.source}: " if self.source else ""
            warnings.warn(f"{where}a gap of more than {self.tuning.max_gap:g} s after t = "
                          f"{self.restarts[0]:.6g} s: the filter restarts (is t in seconds?)",
                          stacklevel=3)

    def _run(self, k0, k1, t, z, u, out: _Outputs) -> None:
        run_kernel(
            k0, k1, t, z, u, self.z_valid,
            self.x, self.cov, self.p, self.q, self.r_diag, self.gate, self.var_bounds,
            self.ws, self.status, self.u_prev,
            self.rls_theta, self.rls_p, self.radius_free, self.pf_state, self.pf_last_point,
            self.pf_scratch, self.pf_marg,
            self.pf_p, self.mus, self.cfg, self.clock, self.wheel_slip,
            self.fz, self.fz_jac, self.fz_std, self.jac_cols, self.nf_scratch, self.fz_cov,
            self.fy_split, self.status_counts,
            self.mass_state, self.mass_p, self.p_loads, self.loads_nominal, self.mass_scratch,
            self.nf_state,
            out.x, out.var, out.fz, out.fz_std, out.mu_used, out.mu, out.mu_std, out.misc,
            out.slip,
        )
        self.samples += k1 - k0

    # -- streaming
    def step(self, sample: Mapping[str, float]) -> dict[str, float]:
        """Process one sample (column name -> value); the estimate-log row as a dict."""
        def get(name):
            try:
                v = sample[name]
            except KeyError:
                return math.nan
            return math.nan if v is None else float(v)

        t = get("t")
        if not math.isfinite(t):
            raise ValueError("sample has no finite 't'")
        if self.clock[K_STARTED] > 0.0 and not t > self.clock[K_T_PREV]:
            raise ValueError(f"t = {t} does not increase (previous {self.clock[K_T_PREV]})")
        if self.x is None:
            self._start(sample)
        elif t - self.clock[K_T_PREV] > self.tuning.max_gap:
            self._restart(sample)
        for k, col in enumerate(pm.MEASUREMENT_COLUMNS):
            self._z[0, k] = get(col) if col is not None else 0.0
        for k, col in enumerate(pm.INPUT_COLUMNS):
            if not self.u_mask[k]:
                self._u[0, k] = 0.0
                continue
            v = get(col)
            if math.isnan(v):
                v = self._u_last[k]  # a dropped input holds its last value
            self._u_last[k] = v
            self._u[0, k] = v
        self._t[0] = t
        self._run(0, 1, self._t, self._z, self._u, self._one)
        return self._one.row(0, t, self.tuning.peak.identified_std)

    def info(self) -> dict[str, Any]:
        """Sensor set, measurement rows used, gate rejections, NIS bookkeeping, and the
        sensor offsets the filter ended with (``sensor_biases``: name -> (value, sigma))."""
        names = pm.MEASUREMENT_NAMES
        return {
            "sensors": self.sensors,
            "measurements_used": [names[k] for k in range(N_MEAS) if self.z_valid[k]],
            "inputs_used": [pm.INPUT_COLUMNS[k] for k in range(N_INPUTS) if self.u_mask[k]],
            "rejected": {names[k]: int(self.status_counts[k, ekf.STATUS_REJECTED])
                         for k in range(N_MEAS) if self.status_counts[k, ekf.STATUS_REJECTED]},
            "downweighted_priors": {
                names[k]: int(self.status_counts[k, ekf.STATUS_DOWNWEIGHTED])
                for k in range(N_MEAS) if self.status_counts[k, ekf.STATUS_DOWNWEIGHTED]},
            "force_resets": {
                names[k]: int(self.status_counts[k, ekf.STATUS_FORCE_RESET])
                for k in range(N_MEAS) if self.status_counts[k, ekf.STATUS_FORCE_RESET]},
            "used": {names[k]: int(self.status_counts[k, ekf.STATUS_USED])
                     for k in range(N_MEAS) if self.status_counts[k, ekf.STATUS_USED]},
            "samples": int(self.samples),
            # s of the log at rest, where the standstill updates ran (standstill_time)
            "standstill_seconds": float(self.clock[K_STILL_TOTAL]),
            # the offsets of the sensors used, as the filter ends the log: (value, one-sigma)
            "sensor_biases": {} if self.x is None else {
                pm.STATE_NAMES[j]: (float(self.x[j]), math.sqrt(max(self.cov[j, j], 0.0)))
                for j, row in _SENSOR_BIASES
                if (self.z_valid[row] if row >= 0 else self.u_mask[pm.U.STEER])},
        }


@dataclass(frozen=True)
class EstimateResult:
    """What :func:`estimate` returns.

    ``frame``: the estimate log (spec columns, their ``_std``, and extras:
    ``yaw_rate``, ``roll_rate``, ``pitch_rate``, ``heave``, ``ltr_std``,
    ``mu_identified_XX``, ``nis``, ``n_measurements``); ``dropouts``: NaN samples per sensor
    column of the log; ``info``: sensor set, measurements used, gate rejections, NIS
    statistics, timing.
    """

    frame: pd.DataFrame
    dropouts: Mapping[str, int]
    info: dict[str, Any]


def _as_sensor_log(log):
    from gripwatch import io as gio

    if isinstance(log, gio.SensorLog):
        return log
    if isinstance(log, (str, Path)):
        return gio.read_log(log)
    if isinstance(log, pd.DataFrame):
        return gio.validate_frame(log)
    raise TypeError(f"log must be a SensorLog, a DataFrame or a path, got {type(log).__name__}")


def _pauses(t: np.ndarray, typical: float, max_gap: float) -> list[tuple[float, float]]:
    """(start, end) of the intervals without samples longer than 5 typical intervals and
    0.1 s, up to ``max_gap`` (beyond it the filter restarts, and says so)."""
    if typical <= 0.0 or len(t) < 2:
        return []
    dt = np.diff(t)
    long = np.flatnonzero((dt > max(5.0 * typical, 0.1)) & (dt <= max_gap))
    return [(float(t[k]), float(t[k + 1])) for k in long]


def estimate(log, vehicle=None, sensors: str = "standard",
             tuning: EstimatorTuning | None = None) -> EstimateResult:
    """Estimate states, tire forces, normal forces and friction over a whole sensor log.

    ``log``: a ``gripwatch.io.SensorLog``, a DataFrame in the sensor-log format, or a path
    (CSV, Parquet, MDF4); ``vehicle``: a ``Vehicle`` (default: the paper's Table 1 car);
    ``sensors``: ``"paper"`` (speed, yaw rate, ax, ay, steer, brake torques) or
    ``"standard"`` (adds wheel speeds, roll and pitch rates and drive torques, where the log
    has them); ``tuning``: an :class:`EstimatorTuning` (or just its ``ekf.FilterTuning`` or
    ``peak_friction.PeakFrictionTuning`` part; None: the defaults).
    """
    t0 = time.perf_counter()
    slog = _as_sensor_log(log)
    frame = slog.frame
    est = Estimator(vehicle, sensors=sensors, tuning=tuning, columns=list(frame.columns))
    est.source = slog.source
    # a writable copy: pandas may hand out a read-only view, and numba would compile the
    # kernel a second time for it (20 s more compiling; and the streaming path's
    # machine code, compiled for writable arrays, could round a last digit differently)
    t = np.array(frame["t"].to_numpy(dtype=np.float64), copy=True)
    n = len(t)
    z = ekf.measurement_vector(frame)
    u = ekf.input_vector(frame, est.u_mask)
    out = _Outputs(n)
    # a handful of samples far apart may be a real log; many are a time column in ms
    typical = float(np.median(np.diff(t))) if n >= 10 else 0.0
    if typical > est.tuning.max_gap:
        raise ValueError(
            f"{slog.source}: column 't': the median interval between samples is "
            f"{typical:.6g} s, longer than max_gap ({est.tuning.max_gap:g} s): t must be in "
            "seconds (is it in milliseconds?)")
    tire = est.vehicle.tire
    braked = bool(est.u_mask[pm.U.BRAKE_TORQUE_FL:pm.U.BRAKE_TORQUE_RR + 1].any())
    implausible = (
        plausibility.unexplained_deceleration(frame, braked, est.vehicle.mass.total,
                                              tire.unloaded_radius)
        + plausibility.implausible_sensors(frame,
                                           tire.effective_rolling_radius or tire.unloaded_radius,
                                           est.vehicle.geometry.wheelbase)
        + plausibility.stuck_sensors(frame))
    for note in implausible:
        warnings.warn(f"{slog.source}: {note}", stacklevel=2)
    if n and t[-1] - t[0] < 1.0:
        warnings.warn(f"{slog.source}: the log is {n} sample(s), {t[-1] - t[0]:.3g} s long:"
                      " too short for the filter to settle or the friction to be identified"
                      " (the estimate stays near its priors)", stacklevel=2)
    pauses = _pauses(t, typical, est.tuning.max_gap)
    if pauses:
        shown = ", ".join(f"{a:.6g}-{b:.6g} s" for a, b in pauses[:5])
        more = f" and {len(pauses) - 5} more" if len(pauses) > 5 else ""
        warnings.warn(f"{slog.source}: no samples between t = {shown}{more} (the filter"
                      " predicts across a pause, on the last inputs)", stacklevel=2)
    if n:
        est._start(frame.iloc[0])
        t1 = time.perf_counter()
        # pieces between the gaps longer than max_gap, the filter restarted after each
        gaps = (np.flatnonzero(np.diff(t) > est.tuning.max_gap) + 1).tolist()
        for k0, k1 in zip([0, *gaps], [*gaps, n], strict=True):
            if k0 > 0:
                est._restart(frame.iloc[k0])
            est._run(k0, k1, t, z, u, out)
        t_kernel = time.perf_counter() - t1
    else:
        t_kernel = 0.0
    cols = out.columns(t, est.tuning.peak.identified_std)
    # the columns are fresh arrays of this call: wrap them, do not consolidate them into
    # one block (a copy of the whole log: a second per hour of 100 Hz log)
    result = pd.DataFrame(cols, copy=False)
    info = est.info()
    nis = out.misc[M_NIS]
    used = out.misc[M_NUSED]
    total_used = float(used.sum())
    info["nis_mean_per_measurement"] = float(nis.sum() / total_used) if total_used else math.nan
    info["nis_median_per_sample"] = float(np.median(nis / np.maximum(used, 1))) if n else math.nan
    info["sample_count"] = n
    info["kernel_seconds"] = t_kernel
    info["total_seconds"] = time.perf_counter() - t0
    info["unobservable"] = _unobservable(sensors, est)
    info["restarts"] = list(est.restarts)
    info["pauses"] = pauses
    info["implausible"] = implausible
    info["mass_observable"] = est.mass_observable
    info["mass_final"] = float(est.mass_state[rls.ME_M])
    info["drag_final"] = float(est.mass_state[rls.ME_C])
    info["road_force_final"] = float(est.mass_state[rls.ME_F0])
    return EstimateResult(frame=result, dropouts=dict(slog.dropouts), info=info)


def _unobservable(sensors: str, est: Estimator) -> list[str]:
    """What the sensor set leaves to the tire priors (paper-notes.md, "Observability")."""
    notes = ["left/right split of each axle's lateral force (tire prior only)"]
    if not est.z_valid[pm.Z.OMEGA_FL:pm.Z.OMEGA_RR + 1].all():
        notes.append("each wheel's longitudinal force (no wheel speeds: tire prior only)")
    if not est.mass_observable:
        notes.append("vehicle mass (no wheel speeds or torques: the vehicle file's)")
    else:
        notes.append("vehicle mass at constant speed (only braking or accelerating tell it)")
    if not est.z_valid[pm.Z.ROLL_RATE]:
        notes.append("roll (model only, no roll rate)")
    if not est.z_valid[pm.Z.PITCH_RATE]:
        notes.append("pitch (model only, no pitch rate)")
    if (sensors == "standard"
            and not est.u_mask[pm.U.DRIVE_TORQUE_FL:pm.U.DRIVE_TORQUE_RR + 1].any()):
        notes.append("each wheel's longitudinal force, loosely (no drive torques in the log:"
                     " an unknown torque at each wheel)")
    if not est.u_mask[pm.U.BRAKE_TORQUE_FL:pm.U.BRAKE_TORQUE_RR + 1].any():
        notes.append("brake torques (none in the log: taken as 0, the spec's default)")
    return notes
