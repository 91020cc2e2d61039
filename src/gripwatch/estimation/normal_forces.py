"""Normal (vertical) tire forces from the filter's state, with their one-sigma, and the LTR.

Paper, section 4, eq. (17): ``F_N = -K z - B dz/dt + m_i g + (m_b / 2) g L_i / (L_f + L_r)``.
Departures (see ``shared/spec/paper-notes.md``):

- the static load of an axle is weighted by the *other* axle's distance: each front wheel
  carries ``m g L_r / (2 L)``, each rear wheel ``m g L_f / (2 L)`` (eq. 17 with the index
  corrected; ``m`` the total mass, i.e. the sprung share plus the wheel's own mass);
- roll: the suspension's roll deflection ``z_i = y_i roll`` of the filter (roll is seen by
  the roll-rate sensor and the lateral forces), giving ``-K_i y_i roll - B_i y_i droll/dt``
  at each corner, as the filter's process model has it (``process_model._suspension_force``,
  eq. 6 corrected with the unsprung masses' inertia). In steady cornering this is
  Newton-Euler for the whole car about the ground: ``dFz = (a_y (m_b H + sum m_u R)
  + m_b g H_g phi) / L_w`` per side, ``H = h + R`` the sprung CG above the ground, the
  unsprung masses at their wheel centres (the last term: the sprung mass moves out as it
  rolls; ``H_g`` the filter's arm of that moment, ``P.GRAVITY_ARM``).
- heave and pitch: the filter's heave and pitch angle are seen only through the pitch rate
  (an integrated, drifting quantity) and carry the road's unknown profile; a drift of a
  centimetre of heave would move the total load by several kN. So the total load is
  ``m g`` (flat road, no vertical acceleration is measured) and the front/rear transfer is
  the quasi-static moment balance of the body-frame longitudinal forces about the ground,
  ``dFz_front = (-a_x (m_b H + sum m_u R) + m_b g H_g theta_qs) / L`` with the pitch
  ``theta_qs`` at which the filter's suspension (heave free) holds that moment, ``a_x``
  from the filter's tire forces (sum of the body-frame forces over m: the accelerometer's
  reading as the filter explains it). :func:`normal_forces` leaves the pitch dynamics (a
  well damped 1-2 Hz mode) out; :func:`normal_forces_dynamic` passes the moment through that
  mode, ``I theta'' = M - k_pitch theta - c theta'`` with the suspension's pitch stiffness
  and damping (heave free) and the filter's pitch inertia, the wheels feeling
  ``k_s theta + c theta'``: the lag and small overshoot of the transfer at a brake onset
  (measured on a simulated 0.6 g stop: worst-wheel Fz RMSE 3.3 % of static instead of
  5.0 %, the onset's 0.5 s from 10-14 % to 3-4 %).
- the tires' vertical compliance: the roll's share of the transfer reaches the ground
  through each wheel, which the tire spring holds (:func:`tire_vertical_lag`; the damper's
  force arrives 18 ms late and reduced to 0.88 on the Table 1 car): at the steering
  reversals of a mu 0.5 lane change the transfer's error 346 -> 120 N RMSE, the peak LTR
  0.73 -> 0.67 against the truth's 0.67 (the simulator's wheels have mass and tire springs).

Uncertainty: the first-order (linearised) propagation ``J P J'`` of the filter covariance
through the roll states and the eight force states (the 14-entry layout keeps the heave
and pitch states, with zero entries), plus a model term: a relative
error ``transfer_rel_std`` of the load transfer (CG height, roll-stiffness split) and
``static_rel_std`` of the static load (the CG position is never known exactly). The mass:
``p[P.MASS]``, ``p[P.SPRUNG_MASS]`` and ``p[P.FZ0_XX]`` are those the caller passes; the
estimator passes its online mass estimate (``rls.mass_update``) and adds the mass's own
one-sigma to the reported ``fz_XX_std``.

All kernels are ``numba.njit``, arrays only; state and parameter index maps are the filter's
(:mod:`gripwatch.estimation.process_model`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gripwatch import compiled
from gripwatch.compiled import NO_REFCOUNT
from gripwatch.estimation import process_model as _process_model
from gripwatch.estimation.process_model import GRAVITY, P, S

compiled.refresh_cache(__file__, [_process_model])

# njit-friendly integer aliases
_ZS, _ZSD, _TH, _THD, _PH, _PHD = int(S.HEAVE), int(S.HEAVE_RATE), int(S.PITCH), \
    int(S.PITCH_RATE), int(S.ROLL), int(S.ROLL_RATE)
_RAD, _FX, _FY = int(S.RADIUS_FL), int(S.FX_FL), int(S.FY_FL)
_PX, _PY, _PH_, _PK, _PB, _PFZ0 = int(P.X_FL), int(P.Y_FL), int(P.H_FL), int(P.K_FL), \
    int(P.B_FL), int(P.FZ0_FL)
_PM, _PMB, _PGARM, _PARMU = int(P.MASS), int(P.SPRUNG_MASS), int(P.GRAVITY_ARM), \
    int(P.UNSPRUNG_ARM)
_PIP = int(P.PITCH_INERTIA)
_PKT = int(P.TIRE_STIFFNESS)

N_JAC = 14
"""Jacobian layout: the 6 body states (heave, pitch, roll and rates) and the 8 tire forces."""

TRANSFER_REL_STD = 0.1
"""Default relative one-sigma of the modelled load transfer."""
STATIC_REL_STD = 0.03
"""Default relative one-sigma of the static wheel loads."""


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def jacobian_states(out: np.ndarray) -> None:
    """The state indices of the 14 Jacobian entries (into ``out``, int64)."""
    out[0] = _ZS
    out[1] = _ZSD
    out[2] = _TH
    out[3] = _THD
    out[4] = _PH
    out[5] = _PHD
    for j in range(4):
        out[6 + j] = _FX + j
        out[10 + j] = _FY + j


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def normal_forces(x: np.ndarray, steer: float, p: np.ndarray, fz: np.ndarray,
                  jac: np.ndarray) -> None:
    """Wheel loads ``fz[4]`` (N) and their Jacobian ``jac[4, 14]`` w.r.t. :func:`jacobian_states`.

    ``x`` the filter state (:class:`S`), ``steer`` the road-wheel angle of the front wheels,
    ``p`` the filter's parameter vector (:class:`P`). See the module docstring.
    """
    _normal_forces(x, steer, p, fz, jac)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _pitch_stiffness(p):
    """(k_s, c_s, k_pitch): the suspension's pitch stiffness and damping with the heave free,
    and k_s less the displaced sprung mass's gravity moment (N m/rad, N m s/rad)."""
    sk = 0.0
    skx = 0.0
    skx2 = 0.0
    sb = 0.0
    sbx = 0.0
    sbx2 = 0.0
    for i in range(4):
        k = p[_PK + i]
        b = p[_PB + i]
        xi = p[_PX + i]
        sk += k
        skx += k * xi
        skx2 += k * xi * xi
        sb += b
        sbx += b * xi
        sbx2 += b * xi * xi
    k_s = skx2 - skx * skx / sk
    c_s = sbx2 - sbx * sbx / sb if sb > 0.0 else 0.0
    return k_s, c_s, k_s - p[_PMB] * GRAVITY * p[_PGARM]


PITCH_SUBSTEP = 0.002
"""s, longest integration step of the pitch mode in :func:`normal_forces_dynamic`."""


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def normal_forces_dynamic(x: np.ndarray, steer: float, p: np.ndarray, fz: np.ndarray,
                          jac: np.ndarray, pitch: np.ndarray, dt: float) -> None:
    """:func:`normal_forces` with the front/rear transfer through the body's pitch mode.

    The quasi-static transfer assumes the body at the pitch that holds the moment ``M`` of
    the inertia forces; the body gets there through its pitch mode (1-2 Hz, well damped),
    ``I theta'' = M - k_pitch theta - c theta'``, and the wheels feel the suspension's
    ``k_s theta + c theta'`` (lag at the onset of braking, a small overshoot). ``pitch[2]``
    carries (theta, theta') of this model between calls, driven only by the filter's forces
    (so it does not drift as the filter's own pitch can, module docstring); ``dt`` the time
    since the last call (``<= 0``: start at the quasi-static pitch). ``jac`` stays the
    quasi-static one (force errors are slow next to the pitch mode). Steady: equal to
    :func:`normal_forces`.
    """
    m_x = _normal_forces(x, steer, p, fz, jac)
    k_s, c_s, k_pitch = _pitch_stiffness(p)
    inertia = p[_PIP]
    if dt <= 0.0:
        pitch[0] = m_x / k_pitch
        pitch[1] = 0.0
    else:
        n = int(math.ceil(dt / PITCH_SUBSTEP))
        h = dt / n
        for _ in range(n):  # semi-implicit Euler
            pitch[1] += h * (m_x - k_pitch * pitch[0] - c_s * pitch[1]) / inertia
            pitch[0] += h * pitch[1]
    wheelbase = p[_PX + 0] - p[_PX + 2]
    # front axle gain: quasi-static -(1 + grav/k_pitch) M / L = -k_s theta_qs / L
    d_qs = -(k_s / k_pitch) * m_x / wheelbase
    d_dyn = -(k_s * pitch[0] + c_s * pitch[1]) / wheelbase
    for i in range(4):
        sign = 0.5 if i < 2 else -0.5
        fz[i] += sign * (d_dyn - d_qs)


TIRE_LAG_SUBSTEP = 0.002
"""s, longest integration step of the wheels' vertical lag in :func:`tire_vertical_lag`."""


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def tire_vertical_lag(x: np.ndarray, fz: np.ndarray, p: np.ndarray, lag: np.ndarray,
                      dt: float) -> None:
    """The roll part of the wheel loads ``fz[4]`` (in place) as the ground feels it through
    the tires.

    The loads above are those of a rigid tire under the filter's suspension, whose spring
    ``K`` is the suspension spring ``K_s`` and the tire's ``k_t`` in series: the roll gives
    a corner compression ``c = -y roll`` and a load change ``dF = K c + B c'``. The
    suspension in fact acts on the wheel, which the tire holds: the quarter car (Gillespie
    1992, ch. 5) with the wheel's mass left out, the tire's compression ``d`` follows ``(k_t
    + K_s) d + B d' = K_s c + B c'`` and the ground feels ``k_t d``: the same in steady
    state, but at a steering reversal, where the damper carries most of the transfer, the
    true load lagged the rigid tire's by 25 ms and the LTR read up to 0.15 too far ahead (18
    ms and 0.88 of the damper's force on the Table 1 car).
    The roll and its rate are the filter's, which the roll-rate gyro sees; the pitch part
    stays as :func:`normal_forces_dynamic` has it, whose body motion is a model of its own
    (with this lag on it too the braking onset's transfer came late). ``d`` is integrated
    exactly over substeps of at most :data:`TIRE_LAG_SUBSTEP`, ``c`` interpolated linearly
    within the step from its last value. ``lag[8]`` carries ``c`` and ``d`` of each wheel
    (m) between calls; ``dt`` is the time since the last call (``<= 0`` or over 1 s: start
    in steady state).
    """
    kt = p[_PKT]
    # past a second (a pause in the log) the lag has settled: start afresh
    n = int(math.ceil(dt / TIRE_LAG_SUBSTEP)) if 0.0 < dt <= 1.0 else 0
    h = dt / n if n > 0 else 0.0
    for i in range(4):
        k = p[_PK + i]
        b = p[_PB + i]
        yi = p[_PY + i]
        c_new = -yi * x[_PH]
        c_rate = -yi * x[_PHD]
        rigid = k * c_new + b * c_rate  # the roll part of fz[i]
        if n == 0 or b <= 0.0 or kt <= k:
            lag[i] = c_new
            lag[4 + i] = rigid / kt if kt > k else 0.0
            continue
        k_s = k * kt / (kt - k)  # the spring alone
        a_d = math.exp(-h * (kt + k_s) / b)
        c_old = lag[i]
        d = lag[4 + i]
        for j in range(n):
            # the input K_s c + B c' over the substep, c' the step's rate of the filter
            c_mid = c_old + (c_new - c_old) * (j + 0.5) / n
            d_ss = (k_s * c_mid + b * c_rate) / (kt + k_s)
            d = d_ss + (d - d_ss) * a_d
        lag[i] = c_new
        lag[4 + i] = d
        fz[i] += kt * d - rigid


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _normal_forces(x, steer, p, fz, jac):
    """:func:`normal_forces`; returns the pitch moment ``M`` of the inertia forces."""
    m = p[_PM]
    arm_u = p[_PARMU]  # sum m_u,i h_i: the unsprung masses sit h_i below the CG
    sd = math.sin(steer)
    cd = math.cos(steer)
    wheelbase = p[_PX + 0] - p[_PX + 2]
    for j in range(N_JAC):
        for i in range(4):
            jac[i, j] = 0.0
    # effective pitch stiffness with the heave free (flat road: the springs' sum stays 0)
    sk = 0.0
    skx = 0.0
    skx2 = 0.0
    for i in range(4):
        k = p[_PK + i]
        xi = p[_PX + i]
        sk += k
        skx += k * xi
        skx2 += k * xi * xi
    grav = p[_PMB] * GRAVITY * p[_PGARM]  # m_b g H, the displaced sprung mass's moment
    k_pitch = skx2 - skx * skx / sk - grav
    # pitch moment of the inertia forces about the ground, M = sum (H_i - arm_u/m) Fxb_i
    # (= ax (m_b H + sum m_u R): the unsprung masses' inertia acts at the wheel centres)
    m_x = 0.0
    for i in range(4):
        yi = p[_PY + i]
        k = p[_PK + i]
        b = p[_PB + i]
        # eq. (17) corrected, roll part of the corner deflection (the process model's)
        fz[i] = p[_PFZ0 + i] - k * yi * x[_PH] - b * yi * x[_PHD]
        jac[i, 4] = -k * yi
        jac[i, 5] = -b * yi
        if i < 2:
            c = cd
            s = sd
        else:
            c = 1.0
            s = 0.0
        arm = p[_PH_ + i] + x[_RAD + i] - arm_u / m
        m_x += arm * (x[_FX + i] * c - x[_FY + i] * s)
    # quasi-static pitch theta = -M / k_pitch; the front axle gains
    # (-M + m_b g H theta) / L, shared by its two wheels
    coef = -(1.0 + grav / k_pitch) / wheelbase
    dfront = coef * m_x
    for i in range(4):
        sign = 0.5 if i < 2 else -0.5
        fz[i] += sign * dfront
        for jw in range(4):
            arm = p[_PH_ + jw] + x[_RAD + jw] - arm_u / m
            if jw < 2:
                c = cd
                s = sd
            else:
                c = 1.0
                s = 0.0
            jac[i, 6 + jw] += sign * coef * arm * c
            jac[i, 10 + jw] += -sign * coef * arm * s
    return m_x


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def load_covariance(cov: np.ndarray, jac: np.ndarray, cols: np.ndarray, scratch: np.ndarray,
                    w: np.ndarray) -> None:
    """``W = J P J'`` (4 x 4, N^2) of the wheel loads, linearised as ``jac`` (4, N_JAC) over
    the states ``cols``, into ``w``; ``scratch`` is (N_JAC + 4, N_JAC).

    Dense over the N_JAC states, without branches: the sub-covariance gathered once, then two
    small products. With the loads' sigmas and the LTR's from it, 560 ns a sample against 810
    for a pass per wheel and one for the LTR, each skipping the zeros by branch; the first
    product's four rows in one pass (the product 485 -> 390 ns).
    """
    for a in range(N_JAC):
        ca = cols[a]
        for b in range(N_JAC):
            scratch[a, b] = cov[ca, cols[b]]
    for a in range(N_JAC):  # row N_JAC + j: P_sub J_j', the four rows in one pass
        acc0 = 0.0
        acc1 = 0.0
        acc2 = 0.0
        acc3 = 0.0
        for b in range(N_JAC):
            s = scratch[a, b]
            acc0 += s * jac[0, b]
            acc1 += s * jac[1, b]
            acc2 += s * jac[2, b]
            acc3 += s * jac[3, b]
        scratch[N_JAC, a] = acc0
        scratch[N_JAC + 1, a] = acc1
        scratch[N_JAC + 2, a] = acc2
        scratch[N_JAC + 3, a] = acc3
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for a in range(N_JAC):
                acc += jac[i, a] * scratch[N_JAC + j, a]
            w[i, j] = acc


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def normal_force_std_of(w: np.ndarray, p: np.ndarray, fz: np.ndarray, transfer_rel_std: float,
                        static_rel_std: float, std: np.ndarray) -> None:
    """One-sigma of each wheel load, ``sqrt(W_ii + model terms)``, into ``std[4]``; ``w`` from
    :func:`load_covariance`."""
    for i in range(4):
        fz0 = p[_PFZ0 + i]
        var = w[i, i] + (transfer_rel_std * (fz[i] - fz0)) ** 2 + (static_rel_std * fz0) ** 2
        std[i] = math.sqrt(max(var, 0.0))


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def load_transfer_ratio_of(fz: np.ndarray, w: np.ndarray) -> tuple[float, float]:
    """LTR = (right-side minus left-side normal force) / total, and its one-sigma from the
    loads' covariance ``w`` (:func:`load_covariance`).

    +1: the left wheels have lifted (a hard left turn); -1: the right wheels.
    """
    total = fz[0] + fz[1] + fz[2] + fz[3]
    if abs(total) < 1e-9:
        return 0.0, 0.0
    diff = fz[1] + fz[3] - fz[0] - fz[2]
    ltr = diff / total
    # d ltr / d fz_i = (side_i total - diff) / total^2, side +1 right, -1 left
    t2 = total * total
    g = ((-total - diff) / t2, (total - diff) / t2, (-total - diff) / t2, (total - diff) / t2)
    var = 0.0
    for i in range(4):
        for j in range(4):
            var += g[i] * g[j] * w[i, j]
    return ltr, math.sqrt(max(var, 0.0))

