"""The road's peak friction under each wheel: a grid posterior over mu, per wheel.

The paper's RLS (eq. 23-26, :mod:`gripwatch.estimation.rls`) identifies the friction the
tire *uses*, ``|F| / Fz``. This module estimates the friction the road *offers*, ``mu``,
which goes beyond the paper (see ``shared/spec/paper-notes.md``, "What the method really
estimates"): it fits a tire force-slip shape with ``mu`` unknown to the estimated forces,
slips and normal forces.

Measurement model (per wheel, normalised by the normal force)::

    y = |F| / Fz                                   resultant force per unit load
    e = |(c_x s_x, c_y s_y (1 + rho))|             stiffness-weighted theoretical slip
    x = e / mu                                     slip relative to the sliding limit
    y = mu * g(x)

with the theoretical slips ``s_x = kappa / (1 + kappa)``, ``s_y = tan(alpha) / (1 + kappa)``
(the theoretical slip of Pacejka 2012, ch. 3), ``c_x, c_y`` the slip stiffnesses per unit
load (1/-), ``rho`` the relative error of the lateral slip (below, "The filter's slip
error"), and ``g`` a normalised saturation shape. The shape of the road's tire is unknown, so
several are carried as hypotheses (rows of :data:`SHAPES`; the posterior weighs them per
wheel):

- brush model, parabolic pressure: ``g_b(x) = 1 - (1 - x/3)^3 = x - x^2/3 + x^3/27`` for
  ``x < 3``, else 1 (Pacejka 2012, sec. 3.3, ``theta sigma = x / 3`` with
  ``theta = C / (3 mu Fz)``; combined slip as in Svendenius & Gafvert 2003); it bends early;
- Dugoff's model: ``g_d(x) = x`` for ``x <= 1/2``, else ``1 - 1/(4 x)`` (Dugoff, Fancher,
  Segel 1970, with the speed-dependent friction reduction left out); linear to half the
  friction, then saturating slowly; carried as its average with the brush;
- three Magic-Formula *shapes* ``sin(C atan(phi - E (phi - atan phi)))``, ``phi = x / C``
  (Pacejka 2012, eq. 4.6; unit slope at the origin, flat past the peak), with shape factors
  ``(C, E)`` spanning those of the real tire files in ``shared/data/tir`` (lateral
  ``PCY1``/``PEY1`` of the Sedan Pac2002, MF 6.1 and MF 5.2 files: 1.35/0.0, 1.48/-0.35,
  1.89/0.46). These are generic shapes, not the simulator's tire: every real file keeps
  67-74 % of the linear force at 85 % of its friction, where the brush keeps 60 % and
  Dugoff 51 %, so with the textbook shapes alone a tire near its limit read as a
  higher mu.

The simulator's Magic Formula is never used: its coefficients are unknown to an estimator.

Why a grid posterior (and not an EKF/RLS on mu)
    The likelihood of ``mu`` is flat and one-sided in gentle driving (any mu above the
    friction in use fits a linear force-slip relation), sharp once the tire bends its curve,
    and bimodal in between. A Gaussian filter on ``(mu, c)`` linearises that away: it either
    moves mu on information it does not have (a confident low mu in gentle driving) or needs
    ad hoc gates. A posterior on a fixed grid of ``N_MU`` bins over ``[mu_min, mu_max]``
    (the prior: mu unknown in [0.1, 1.2]) represents all three cases exactly, gives honest
    one-sigma values (a flat posterior has a sigma of ~0.3), makes the friction in use a hard
    lower bound at once (bins below it lose their likelihood), and costs a few hundred flops
    per wheel update, no allocation.

Stiffness
    The stiffnesses ``c_x, c_y`` are unknown too, and their error trades against mu in the
    bend of the curve. Each (mu, shape) bin carries its own Kalman filter on ``(c_x, c_y)``,
    the slip error ``rho`` and the force's slow error (below; a Rao-Blackwellised grid): the
    stiffness that bin would need is learned from the linear part of the curve (gentle
    driving); the bin's weight is the
    innovation likelihood (which includes the stiffness uncertainty) times the prior density
    of the stiffness it has moved to (``stiffness_prior_weight``), so that no bin fits the
    data with an implausible stiffness for free. Where the tire slides (``x`` large) the
    stiffness gets no update, as there it has no effect.

The filter's slip error
    The lateral slip comes from the filter's sideslip, whose error is slow and a share of
    the slip: in a quasi-static turn the lateral accelerometer's bias and the cornering
    stiffness trade against each other until the turn settles, so the slips of a whole
    build-up are too large (or too small) by one share, as large as the filter's own
    variance says. Counted as white slip noise this error averages away: on the CommonRoad
    car's ramp steers the slips were too large by a third while the tires were linear, and
    correct at the limit: a curve that bends too little, and mu read 1.1-1.16 (one sigma
    0.05-0.07) on roads of 0.8 and 1.0. So each bin's filter carries a third state beside
    its stiffnesses, the relative slip error ``rho`` (``s_y (1 + rho)`` enters the shape): a
    Gauss-Markov process of correlation time ``slip_scale_time``, relaxing to the filter's
    current relative slip variance ``var(s_y) / s_y^2`` (the slip floored at 0.01, where an
    error is an offset rather than a share) capped at ``slip_scale_max^2``, and its mean
    held within +-``slip_scale_max`` (the largest share admitted; a bound, like the
    stiffnesses'); the filter's lateral slip variance then leaves the white slip noise. The
    time step is taken on every call, also where the gates below skip the update, and the
    variance starts at the cap (the first step brings it down to the filter's). No prior
    penalty is charged on ``rho``: its variance bounds it to what the filter admits, and a
    penalty favoured the bins that ignore the filter's error. The cap trades honesty for
    speed: where the filter's sideslip sigma overstates its error (the reference ramp steer
    at its limit: 2-3 times its RMS error; the CommonRoad ramp steers at theirs: 2 times,
    though 0.8-0.9 times through the build-up), a wide ``rho`` lets a tire at its limit pass
    for a linear one on a grippier road for seconds (cap 0.3: that log's peak friction
    within 0.1 for 0.42 of its window, 0.72 with white slip noise; 0.15: 0.61, its rear
    tires, at 0.97-0.98 of their limit, ending at 0.35 with a 2-sigma of 0.18-0.19 where it
    was 0.11-0.12). Measured over 15 CommonRoad runs with the cap at 0.15: the 2-sigma band
    covers the truth for 0.93 of the windows (0.87 with white slip noise), within 0.1 for
    0.52 (0.52); on noise seeds 2 and 3 of the same maneuvers, not used to choose the cap,
    0.92 (0.84) and 0.51 (0.50); the project's own 24 runs unchanged (0.93, 0.98); a
    correlation time of 1 s measured alike.

Model error and the slip and force noise
    The innovation variance adds the force noise (EKF covariance, passed in), the slip noise
    mapped through the local slope, and a shape error of ``shape_error * mu * min(x, 1)``
    (brush, Dugoff and a real tire differ by up to ~8 % of mu in the bend). Beyond the peak
    a real tire's force falls off (the brush saturates flat), to 60-90 % of the peak deep in
    sliding: a force up to ``falloff * mu * clip((x - 1.5) / 4.5, 0, 1)`` below the
    prediction costs nothing, so a sliding tire bounds mu from below (``mu >= |F|/Fz``) and
    only loosely from above.

The normal force's and the split's slow error
    ``y`` divides a force by a normal force, and on an inner wheel both are partly models: the
    load transfer (CG height, roll-stiffness split; ``transfer_rel_std``) and the axle's
    left/right split of the lateral force (unobservable). Their errors are biases that last as
    long as the turn: on the CommonRoad car's ramp steer on mu 0.8 the inner wheels' friction
    in use read 0.94 where the truth was 0.75 (normal force 905 against 655 N, lateral force
    849 against 489 N, each inside its reported 1.5 sigma). Counted as noise of correlation
    time ``load_corr_time`` (0.3 s), a 10 s turn was 33 independent draws of that error, and
    the inner wheels read 1.09 +- 0.09 on the mu 0.8 road. So each bin's filter carries a
    fourth state beside ``c_x, c_y, rho``: the error of ``y`` in units of its current
    sigma, ``y_meas = y + bias * bias_std``, a Gauss-Markov process of unit variance and
    correlation time ``force_bias_time`` (3 s). ``bias_std`` is the sigma that the load
    transfer's model error (``transfer_var``) and the split's (``force_bias_var``) give y,
    signed: each of the two is a fixed relative error of the car times a quantity that
    changes sign with the transfer (the transfer itself; the split's departure from the
    load-proportional share), so one state explains the same error before and after a
    steering reversal, with the sign of the larger of the two (the caller's ``bias_sign``).
    Unsigned, the mu 0.5 sine with dwell read 0.88, its band covering the truth 0.53 of the
    time. The rest of the normal force's variance (the filter's own, the static load's) stays
    noise of correlation time ``load_corr_time``. ``force_bias_time = 0`` counts all of it
    as such noise, as before. Measured (seed 1; seeds 2 and 3 of the same maneuvers, not used
    to choose anything, in brackets): over the 15 CommonRoad runs of ``validation/run.py``
    the band covers the truth 0.93 -> 0.97 (0.91 -> 0.97, 0.94 -> 0.975) of the evaluation
    time, within 0.1 0.54 -> 0.57 (0.54 -> 0.58, 0.52 -> 0.55), the mu 0.8 ramp steer covered
    0.53 -> 0.94 (0.63 -> 1.00 on both); the project's own 24 runs within 0.1 0.932 -> 0.936
    (0.925 -> 0.924, 0.930 -> 0.936), covered 0.98 (unchanged); the reference logs as they
    were.

The stiffness's load dependence
    A real tire's slip stiffness per unit load changes with the load: its cornering
    stiffness ``K = p_Ky1 F_z0 sin(p_Ky4 atan(F_z / (p_Ky2 F_z0)))`` (Pacejka 2012, eq.
    4.E25) falls per unit load as the load grows, ``d ln(K / F_z) / d ln F_z = -0.03, -0.27,
    -0.40, -0.68`` at the nominal load of the MF 5.2, MF 6.1/6.2, Sedan Pac2002 and 185/80R14
    files of ``shared/data/tir``, and the longitudinal ``(p_Kx1 + p_Kx2 dfz) exp(p_Kx3 dfz)``
    rises, by 0.13-0.42 per unit ``dfz``. The bins' stiffnesses are the tire's at its static
    load; ``cx_load_exponent``, ``cy_load_exponent`` scale them as ``(Fz / static
    load)^exponent`` (the load ratio clipped to 0.25-2.5), which scales the slips the shapes
    see. Both are 0 by default: no sensor here sees how an axle's lateral force splits between
    its wheels, where the exponent acts, so the data cannot choose it, and the cars measured
    disagree. Measured with -0.35 lateral (the real files' median; seed 1 of
    ``validation/run.py``'s runs): the project's 24 runs within 0.1 for 0.936 -> 0.965 of the
    windows (runs at 0.9 or more 19 -> 21; the simulator's tire has -0.47), but the 15
    CommonRoad runs, whose tires' stiffness is proportional to the load, 0.574 -> 0.514 and
    their band's cover 0.969 -> 0.949 (the mu 0.8 lane change 0.95 -> 0.45); with -0.2,
    0.957 and 0.537; carrying the exponent's uncertainty (0.2-0.35) in the slip error
    ``rho`` did not help the CommonRoad runs. +0.25 longitudinal moved the reference braking
    from 1.00 to 0.64. Whoever knows the car's tire can set them from its file.

Correlated evidence
    The inputs are filtered estimates and their errors are slow: counting each 100 Hz sample
    as new evidence would make the posterior overconfident. Each wheel is updated every
    ``update_period`` seconds, and an update's log likelihood is weighted by
    ``elapsed / tau``, ``tau`` the variance-weighted correlation time of its error terms
    (force noise and the bins' own states ``corr_time``, normal-force error ``load_corr_time``
    where it is not a state, slip error ``slip_corr_time``, shape error ``shape_corr_time``),
    i.e. the number of independent samples it holds. The ``-1/2 log S`` normaliser of the
    Gaussian likelihood is left out:
    it differs between bins (a saturated bin predicts a force insensitive to the slip) and,
    repeated at every update on errors that are in fact slow biases, made a confident
    friction-in-use estimate out of gentle driving; without it ambiguous evidence keeps the
    posterior broad. Reported: the posterior median (``report_median``) and the posterior
    sigma with ``std_floor`` added in quadrature (no fitted curve pins a real tire's peak
    better than a few hundredths).

Memory and change
    Between updates the posterior diffuses by a slow random walk
    (``mu_walk`` per sqrt(s): the sigma grows slowly once the excitation ends; the mean does
    not drift towards the friction in use) and a small probability ``jump_rate`` per
    second of a change of surface mixes in the prior. Together they form a jump-Markov grid
    filter, which is the Bayesian change detector: a tire that saturates at a lower level, or
    uses more friction than the estimate, moves the posterior within a few updates.

Along the track
    The rear wheel on each side runs where the front wheel ran (a wheelbase later): what one
    of them learnt of the road is evidence for the other. Each wheel's reported mu is its own
    posterior times its track partner's, widened by ``track_std`` (tires differ a little) and
    mixed with the flat prior (share ``track_mix``: the partner may be on another surface,
    e.g. just past a change). A wheel that never nears its limit (a rear axle in a front-
    limited turn or under front-biased braking) so reports the road its partner probed; a
    wheel with evidence of its own keeps it, since the mixture never excludes a value. Each
    wheel's own posterior, and so the evidence, stays its own (no double counting over time).
    Left and right are not shared: split-mu roads are common. The wheelbase delay is left
    out (a tenth of a second at speed).

Load sensitivity
    A real tire's peak friction falls with its load (typically 5-10 % per doubling). The
    bins' mu is the road's friction at the wheel's static load (the definition of
    ``true_mu`` in the reference logs); the tire's peak at the current load is taken as
    ``mu (1 + load_sensitivity (Fz / Fz_static - 1))``, a generic -0.05 by default.

Identifiability
    Reported as ``identified`` when the posterior sigma is below ``identified_std``. Below
    the speed ``min_speed``, with a near-zero normal force, with a slip beyond ``max_slip``
    (locked or spinning wheel: the slip estimate is meaningless), or with a slip within its
    noise (``s_x^2 / var_x + s_y^2 / var_y < min_slip_snr``, the variances with their
    floors) no update is made. The last gate is for long straight driving: there the slip
    is its error (a rolling radius a tenth of a per cent off is a slip of 0.001, the floor
    0.004), and the fit, which takes the slip's magnitude, sees a slip that wanders while
    the force stays put, a curve that has bent: over the hour-long benign drive's 50 min
    straight (tires at 0.02-0.04 of their friction) every wheel's posterior drifted from
    0.72 to 0.21 +- 0.13 on a road of 0.8, and the detector called the road slippery. With
    the gate it holds at 0.67-0.72 while its sigma widens to 0.31 (the memory fading). It
    also stops each bin's stiffness learning from such points. Its price: the mu 0.3
    braking's rear left, on the low-friction threshold (upper bound 0.400), is no longer
    called slippery (docs/validation.md); the other runs moved by the last digit (thresholds
    of 0.25-1 alike). A gate on the slip itself selects the points whose noise is large: fed 30 min
    of white slip noise of 0.0015 (under the floors) at a steady force of 0.03, it let a
    few through and the median fell from 0.81 to 0.31, wide (0.35; ungated: 0.78). Taking
    the noise's share off the slip's magnitude instead (a positive-part shrink) raised 39
    false friction warnings in the benign drive: not taken.

Departures: the paper has no peak-friction estimator; the brush model is the isotropic
friction, anisotropic stiffness form with the force magnitude only (its direction is not
used); the normal forces come from :mod:`normal_forces`, the forces and slips from the
filter (see :mod:`estimator` for how the slips are formed).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from enum import IntEnum

import numpy as np
from numba import njit

from gripwatch.compiled import NO_REFCOUNT, aligned_zeros

N_MU = 40
"""Number of mu bins of the grid."""


def magic_formula_peak(c: float, e: float) -> float:
    """Normalised slip ``x`` (linear force over peak force) of the peak of
    ``sin(C atan(phi - E (phi - atan phi)))``, ``phi = x / C``: where ``C atan(.) = pi/2``."""
    if not (1.0 < c < 2.0) or not e < 1.0:
        raise ValueError(f"the Magic Formula shape needs 1 < C < 2 and E < 1, got C={c}, E={e}")
    target = math.tan(math.pi / (2.0 * c))
    lo, hi = 0.0, 1e3  # phi - E (phi - atan phi) rises monotonically in phi for E < 1
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid - e * (mid - math.atan(mid)) < target:
            lo = mid
        else:
            hi = mid
    return c * 0.5 * (lo + hi)


SHAPES = np.array([(bw, c, e, magic_formula_peak(c, e) if bw < 0 else 0.0)
                   for bw, c, e in ((0.5, 0.0, 0.0), (-1.0, 1.35, 0.0), (-1.0, 1.48, -0.35),
                                    (-1.0, 1.89, 0.46))])
"""Shape hypotheses, one row each: ``(brush_weight, C, E, x_peak)``. ``brush_weight >= 0``:
that blend of the brush shape g_b and Dugoff's g_d; ``< 0``: the Magic Formula shape of shape
factor C and curvature E, ``x_peak`` its peak's normalised slip. The three Magic Formula rows
are the lateral C and E (PCY1, PEY1) of real tires' property files in ``shared/data/tir``:
``Sedan_Pac02Tire`` (1.35, -0.01) and ``mf_185_80R14`` (1.47, 0.00), ``MagicFormula61``
(1.48, -0.35), ``MagicFormula52`` (1.89, 0.46)."""
N_SHAPES = SHAPES.shape[0]
N_BINS = N_MU * N_SHAPES
SCRATCH_SIZE = 7 * N_BINS
"""Floats of the scratch array :func:`peak_friction_update` needs."""
TRACK_SCRATCH_SIZE = 5 * N_MU + 1
"""Floats of the scratch array :func:`track_prior` needs (at most :data:`SCRATCH_SIZE`)."""
if TRACK_SCRATCH_SIZE > SCRATCH_SIZE:
    raise ImportError("the estimator passes peak_friction_update's scratch to track_prior")


def magic_formula_shape(x: float, c: float, e: float) -> tuple[float, float]:
    """``sin(C atan(psi))``, ``psi = phi - E (phi - atan phi)``, ``phi = x / C`` (Pacejka
    2012, eq. 4.6 with BCD the stiffness, so that ``x`` is the linear force over the peak),
    and its slope in ``x``; exact, for the tables of :func:`shape`."""
    phi = x / c
    psi = phi - e * (phi - math.atan(phi))
    th = c * math.atan(psi)
    dpsi = 1.0 - e * phi * phi / (1.0 + phi * phi)
    return math.sin(th), math.cos(th) * dpsi / (1.0 + psi * psi)


N_TABLE = 256
"""Intervals of each Magic Formula shape's table over ``[0, x_peak]``."""
SHAPE_TABLE = np.zeros((N_SHAPES, N_TABLE + 1, 2))
"""``(g, g')`` of each Magic Formula row at ``N_TABLE + 1`` even nodes up to its peak: the
posterior evaluates a shape per bin, and four transcendentals per evaluation cost more than
a Hermite cubic (error ~1e-10 in g, ~1e-7 in g' at this spacing)."""
for _s in range(N_SHAPES):
    if SHAPES[_s, 0] < 0.0:
        for _i in range(N_TABLE + 1):
            SHAPE_TABLE[_s, _i] = magic_formula_shape(_i * SHAPES[_s, 3] / N_TABLE,
                                                      SHAPES[_s, 1], SHAPES[_s, 2])
del _s, _i


class G(IntEnum):
    """Rows of one wheel's grid state array ``state[wheel, G.X, bin]``."""

    W = 0  # posterior weight of the bin (the weights sum to 1)
    CX = 1  # longitudinal slip stiffness per unit load, 1/-
    CY = 2  # lateral (cornering) stiffness per unit load, 1/rad
    PXX = 3  # stiffness covariance
    PXY = 4
    PYY = 5
    RHO = 6  # the lateral slip's relative error in this bin's fit (the filter's sideslip), -
    PXR = 7  # its covariance with the stiffnesses
    PYR = 8
    PRR = 9
    BIAS = 10  # the slow error of y = |F| / Fz in this bin's fit, in its sigmas (below), -
    PXB = 11  # its covariance with the stiffnesses and the slip error
    PYB = 12
    PRB = 13
    PBB = 14


N_ROWS = 15


class PF(IntEnum):
    """Index map of the packed peak-friction parameter vector."""

    MU_MIN = 0
    MU_MAX = 1
    CX0 = 2
    CY0 = 3
    C_REL_STD = 4
    C_WALK = 5
    C_MIN = 6
    C_MAX = 7
    SHAPE_ERROR = 8
    FALLOFF = 9
    TEMPER = 10
    UPDATE_PERIOD = 11
    MU_WALK = 12
    JUMP_RATE = 13
    MIN_SPEED = 14
    MIN_LOAD = 15
    MAX_SLIP = 16
    SLIP_X_STD_FLOOR = 17
    FORCE_STD_FLOOR = 18
    IDENTIFIED_STD = 19
    Y_STD_FLOOR = 20
    CORR_TIME = 21
    SLIP_Y_STD_FLOOR = 22
    LOAD_CORR_TIME = 23
    SLIP_CORR_TIME = 24
    SHAPE_CORR_TIME = 25
    REPORT_MEDIAN = 26
    STD_FLOOR = 27
    LOAD_SENSITIVITY = 28
    STIFFNESS_PRIOR_WEIGHT = 29
    TRACK_STD = 30
    TRACK_MIX = 31
    SLIP_SCALE_TIME = 32
    SLIP_SCALE_MAX = 33
    MIN_SLIP_SNR = 34
    FORCE_BIAS_TIME = 35
    CX_LOAD_EXPONENT = 36
    CY_LOAD_EXPONENT = 37


N_PF = 38


@dataclass(frozen=True)
class PeakFrictionTuning:
    """Tuning of the peak-friction estimator (SI; stiffness per unit normal force)."""

    mu_min: float = 0.1
    mu_max: float = 1.2
    cx0: float = 22.0  # prior longitudinal slip stiffness / Fz, typical car tire 15-30
    cy0: float = 18.0  # prior cornering stiffness / Fz, 1/rad, typical 12-25
    c_rel_std: float = 0.35  # prior relative one-sigma of the stiffnesses
    c_walk: float = 0.02  # stiffness random walk, (1/-) per sqrt(s)
    c_min: float = 5.0
    c_max: float = 60.0
    shape_error: float = 0.06  # shape model error, fraction of mu in the bend
    falloff: float = 0.2  # free force fall-off deep in sliding, fraction of mu
    temper: float = 1.0  # extra exponent on each update's likelihood
    update_period: float = 0.1  # s between two updates of one wheel
    mu_walk: float = 0.01  # random walk of the road's mu, per sqrt(s)
    jump_rate: float = 0.0005  # probability per second of a change of surface
    min_speed: float = 5.0  # m/s, below it the slips are too noisy
    min_load: float = 200.0  # N
    max_slip: float = 0.5  # |theoretical slip| beyond which no update is made
    slip_x_std_floor: float = 0.004  # longitudinal slip error not in the covariance (radius)
    slip_y_std_floor: float = 0.005  # lateral slip error not in the covariance (sideslip)
    force_std_floor: float = 80.0  # N, force error not in the EKF covariance
    identified_std: float = 0.1  # posterior sigma below which mu counts as identified
    y_std_floor: float = 0.01  # floor of the normalised force noise
    corr_time: float = 0.1  # s, correlation time of the force noise (filtered estimates)
    load_corr_time: float = 0.3  # s, of the normal-force error, with force_bias_time = 0
    slip_corr_time: float = 0.1  # s, of the slip error not in rho (longitudinal, floors)
    shape_corr_time: float = 0.1  # s, of the tire-shape model error
    report_median: bool = True  # report the posterior median (else the mean)
    std_floor: float = 0.04  # added in quadrature to the reported sigma (shape model limit)
    load_sensitivity: float = -0.05  # relative change of the tire peak mu per unit Fz/Fz0 - 1
    stiffness_prior_weight: float = 1.0  # weight of the stiffness prior in the bin weights
    # the wheel ahead or behind on the same side runs on the same track: its posterior,
    # widened by track_std and mixed with the flat prior (share track_mix: the surface or the
    # tire may differ), is a prior for this wheel's reported friction (track_std < 0: off)
    track_std: float = 0.05
    track_mix: float = 0.05
    # s, correlation time of the lateral slip's relative error that the filter's covariance
    # holds, carried in each bin's fit (0: counted as white slip noise instead)
    slip_scale_time: float = 3.0
    slip_scale_max: float = 0.15  # largest one-sigma of that relative error, -
    # no update where the slip is within its noise: s_x^2 / var_x + s_y^2 / var_y below this
    min_slip_snr: float = 1.0
    # s, correlation time of the slow error of |F| / Fz (the normal force's and the axle
    # split's), carried in each bin's fit (0: counted with load_corr_time instead)
    force_bias_time: float = 3.0
    # exponents of the slip stiffnesses per unit load in the load, c(Fz) = c (Fz / static
    # load)^exponent (module docstring, "The stiffness's load dependence"; 0: none)
    cx_load_exponent: float = 0.0
    cy_load_exponent: float = 0.0

    def pack(self) -> np.ndarray:
        if not self.y_std_floor > 0.0:
            # the innovation variance's only floor that holds past the peak (S > 0 there)
            raise ValueError(f"y_std_floor must be positive, got {self.y_std_floor!r}")
        for name in ("cx0", "cy0"):
            # a bin whose filter does not update keeps its stiffness only inside the clamp
            if not self.c_min <= getattr(self, name) <= self.c_max:
                raise ValueError(f"{name} must lie within c_min..c_max ({self.c_min}, "
                                 f"{self.c_max}), got {getattr(self, name)!r}")
        p = np.empty(N_PF)
        for name, value in asdict(self).items():
            p[PF[name.upper()]] = float(value)
        return p


def pack_peak_friction(tuning: PeakFrictionTuning | None = None) -> np.ndarray:
    """The packed parameter vector (index map :class:`PF`)."""
    return (tuning or PeakFrictionTuning()).pack()


def mu_grid(p: np.ndarray) -> np.ndarray:
    """Bin centres of the mu grid."""
    lo, hi = p[PF.MU_MIN], p[PF.MU_MAX]
    width = (hi - lo) / N_MU
    return lo + width * (0.5 + np.arange(N_MU))


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def reset_peak_friction(state: np.ndarray, p: np.ndarray) -> None:
    """The prior: flat in mu and shape, each bin's stiffness at the prior (in place)."""
    cx0 = p[PF.CX0]
    cy0 = p[PF.CY0]
    rel = p[PF.C_REL_STD]
    for w in range(state.shape[0]):
        for b in range(N_BINS):
            state[w, G.W, b] = 1.0 / N_BINS
            state[w, G.CX, b] = cx0
            state[w, G.CY, b] = cy0
            state[w, G.PXX, b] = (rel * cx0) ** 2
            state[w, G.PXY, b] = 0.0
            state[w, G.PYY, b] = (rel * cy0) ** 2
            state[w, G.RHO, b] = 0.0
            state[w, G.PXR, b] = 0.0
            state[w, G.PYR, b] = 0.0
            # at the largest: the first update scales it down to the filter's
            state[w, G.PRR, b] = p[PF.SLIP_SCALE_MAX] ** 2 if p[PF.SLIP_SCALE_TIME] > 0 else 0.0
            state[w, G.BIAS, b] = 0.0
            state[w, G.PXB, b] = 0.0
            state[w, G.PYB, b] = 0.0
            state[w, G.PRB, b] = 0.0
            state[w, G.PBB, b] = 1.0 if p[PF.FORCE_BIAS_TIME] > 0 else 0.0


def new_peak_friction_state(p: np.ndarray, n_wheels: int = 4) -> np.ndarray:
    """A fresh state array ``(n_wheels, N_ROWS, N_BINS)`` at the prior."""
    state = aligned_zeros((n_wheels, N_ROWS, N_BINS))  # its loops vectorise
    reset_peak_friction(state, p)
    return state


@njit(cache=True, error_model="numpy", inline="always", **NO_REFCOUNT)
def _magic_formula_table(x: float, s: int) -> tuple[float, float]:
    """``(g, g')`` of Magic Formula row ``s`` (:func:`magic_formula_shape`) by cubic Hermite
    interpolation of its table; flat past the peak like the brush (the fall-off is the
    caller's allowance). Selects, not branches: loops over the bins vectorise."""
    x_peak = SHAPES[s, 3]
    h = x_peak / N_TABLE
    u = min(x, x_peak) / h
    i = min(int(u), N_TABLE - 1)
    t = u - i
    g0 = SHAPE_TABLE[s, i, 0]
    d0 = SHAPE_TABLE[s, i, 1] * h
    g1 = SHAPE_TABLE[s, i + 1, 0]
    d1 = SHAPE_TABLE[s, i + 1, 1] * h
    t2 = t * t
    c2 = 3.0 * (g1 - g0) - 2.0 * d0 - d1
    c3 = 2.0 * (g0 - g1) + d0 + d1
    below = x < x_peak
    g = g0 + t * d0 + t2 * c2 + t2 * t * c3 if below else 1.0
    dg = (d0 + 2.0 * t * c2 + 3.0 * t2 * c3) / h if below else 0.0
    return g, dg


@njit(cache=True, error_model="numpy", inline="always", **NO_REFCOUNT)
def _brush_dugoff(x: float, a: float) -> tuple[float, float]:
    """``(g, g')`` of ``a`` brush + ``(1 - a)`` Dugoff; selects, not branches."""
    # Brush, parabolic pressure (Pacejka 2012, sec. 3.3): 1 - (1 - theta sigma)^3, theta sigma = x/3
    brush = x < 3.0
    gb = x - x * x / 3.0 + x * x * x / 27.0 if brush else 1.0
    dgb = 1.0 - 2.0 * x / 3.0 + x * x / 9.0 if brush else 0.0
    # Dugoff 1970: linear below half the friction, then 1 - 1/(4 x).
    linear = x <= 0.5
    gd = x if linear else 1.0 - 0.25 / x
    dgd = 1.0 if linear else 0.25 / (x * x)
    return a * gb + (1.0 - a) * gd, a * dgb + (1.0 - a) * dgd


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def shape(x: float, s: int) -> tuple[float, float]:
    """Normalised force ``g(x)`` and its slope ``g'(x)`` of shape hypothesis ``s``
    (a row of :data:`SHAPES`)."""
    if SHAPES[s, 0] < 0.0:
        return _magic_formula_table(x, s)
    return _brush_dugoff(x, SHAPES[s, 0])


@njit(cache=True, error_model="numpy", inline="always", **NO_REFCOUNT)
def theoretical_slip(vx_wheel: float, vy_wheel: float, omega: float, radius: float
                     ) -> tuple[float, float]:
    """Theoretical slips ``(s_x, s_y)`` of a wheel from its own velocity in its frame.

    ``kappa = (R omega - v_x) / |v_x|`` and ``tan(alpha) = -v_y / |v_x|`` (signed so that a
    positive slip gives a positive force in ISO axes), then ``s = (kappa, tan alpha) /
    (1 + kappa)`` (the theoretical slip, Pacejka 2012, ch. 3); the paper's eq. (20) is this
    with the wheel's own velocity. ``1 + kappa`` is floored at 0.05 (a locked wheel).
    """
    vxa = abs(vx_wheel)
    if vxa < 1e-3:
        vxa = 1e-3
    kappa = (radius * omega - vx_wheel) / vxa
    tan_alpha = -vy_wheel / vxa
    den = 1.0 + kappa
    if den < 0.05:
        den = 0.05
    return kappa / den, tan_alpha / den


_LOG2E = 1.4426950408889634
_LN2_HI = 0.6931471803691238  # ln 2 split in two (Cody-Waite): r below is exact
_LN2_LO = 1.9082149292705877e-10
_ROUND_SHIFT = 6755399441055744.0  # 1.5 * 2**52: adding it rounds to an integer


@njit(cache=True, error_model="numpy", inline="always", fastmath={"contract"}, **NO_REFCOUNT)
def _exp_nonpositive(a: float) -> float:
    """exp(a) for a <= 0, to 1e-14 relative (exp(-700) for a below -700).

    Written here because numba's ``np.exp`` is a scalar libm call (vectorised exp needs
    Intel's SVML runtime): this one is plain arithmetic, so the posterior's normalisation
    loop vectorises, five times faster. a = n ln 2 + r with |r| <= ln 2 / 2, exp(r) by its
    Taylor series to r^11 (remainder below 7e-15), times 2^n set in the exponent bits.
    n is rounded by adding 1.5 2^52 (the sum's low mantissa bits are then n, two's
    complement), not by a conversion to an integer: AVX2 has no packed double-to-int64
    conversion, so that part stayed scalar (0.15-0.2 us of a wheel's update). Inlined, it
    takes its caller's fastmath flags: a caller must not allow reassociation
    (``fastmath=True`` or ``"reassoc"``), which folds ``(x + 1.5 2^52) - 1.5 2^52`` to ``x``
    and leaves n unrounded (off by up to sqrt 2; a test checks the callers' flags).
    """
    a = max(a, -700.0)
    shifted = a * _LOG2E + _ROUND_SHIFT
    n = shifted - _ROUND_SHIFT
    r = a - n * _LN2_HI - n * _LN2_LO
    e = 1.0 + r * (1.0 + r * (1.0 / 2 + r * (1.0 / 6 + r * (1.0 / 24 + r * (
        1.0 / 120 + r * (1.0 / 720 + r * (1.0 / 5040 + r * (1.0 / 40320 + r * (
            1.0 / 362880 + r * (1.0 / 3628800 + r * (1.0 / 39916800)))))))))))
    # the low 12 bits of the sum's bits are n's (|n| < 1024); + 1023, shifted: 2^n
    return e * np.int64((np.float64(shifted).view(np.int64) + 1023) << 52).view(np.float64)


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _diffuse(state: np.ndarray, wheel: int, p: np.ndarray, elapsed: float,
             scratch: np.ndarray) -> None:
    """Time update of one wheel's posterior: mu random walk, jump mixing, stiffness walk."""
    width = (p[PF.MU_MAX] - p[PF.MU_MIN]) / N_MU
    a = p[PF.MU_WALK] ** 2 * elapsed / (2.0 * width * width)  # discrete heat equation
    if a > 0.25:
        a = 0.25
    jump = p[PF.JUMP_RATE] * elapsed
    if jump > 0.5:
        jump = 0.5
    for b in range(N_BINS):
        scratch[b] = state[wheel, G.W, b]
    for s in range(N_SHAPES):
        o = s * N_MU
        for k in range(N_MU):
            left = scratch[o + k - 1] if k > 0 else scratch[o + k]
            right = scratch[o + k + 1] if k < N_MU - 1 else scratch[o + k]
            w = (1.0 - 2.0 * a) * scratch[o + k] + a * (left + right)
            state[wheel, G.W, o + k] = (1.0 - jump) * w + jump / N_BINS
    q = p[PF.C_WALK] ** 2 * elapsed
    for b in range(N_BINS):
        state[wheel, G.PXX, b] += q
        state[wheel, G.PYY, b] += q


# the relative slip error's variance: the slip it is relative to is floored (near zero slip
# an error is an offset, not a share)
_SLIP_REL_MIN = 0.01


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _slip_scale_time_update(state: np.ndarray, wheel: int, elapsed: float, corr_time: float,
                            variance: float) -> None:
    """Each bin's relative lateral-slip error as a first-order Gauss-Markov process over
    ``elapsed`` s: it relaxes to zero with ``corr_time`` s, its variance to the stationary
    ``variance`` (the filter's current relative slip variance); a variance above it is
    scaled down with its row and column and the mean with it (a change of the variable's
    scale: the bin's covariance stays positive semi-definite and the mean as many sigmas
    from zero)."""
    a = math.exp(-elapsed / corr_time)
    for b in range(N_BINS):  # selects, not branches: it vectorises
        prr = a * a * state[wheel, G.PRR, b] + (1.0 - a * a) * variance
        over = prr > variance
        f = a * np.sqrt(variance / max(prr, 1e-300)) if over else a
        state[wheel, G.RHO, b] *= f
        state[wheel, G.PXR, b] *= f
        state[wheel, G.PYR, b] *= f
        state[wheel, G.PRB, b] *= f
        state[wheel, G.PRR, b] = variance if over else prr


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _force_bias_time_update(state: np.ndarray, wheel: int, elapsed: float, corr_time: float
                            ) -> None:
    """Each bin's slow error of ``y = |F| / Fz``, in its sigmas, as a first-order
    Gauss-Markov process of unit variance and correlation time ``corr_time`` s."""
    a = math.exp(-elapsed / corr_time)
    for b in range(N_BINS):
        state[wheel, G.BIAS, b] *= a
        state[wheel, G.PXB, b] *= a
        state[wheel, G.PYB, b] *= a
        state[wheel, G.PRB, b] *= a
        state[wheel, G.PBB, b] = a * a * state[wheel, G.PBB, b] + (1.0 - a * a)


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _stiffness_penalty(cx: float, cy: float, p: np.ndarray) -> float:
    """-log prior density of a stiffness pair (up to a constant): independent normals."""
    sx = p[PF.C_REL_STD] * p[PF.CX0]
    sy = p[PF.C_REL_STD] * p[PF.CY0]
    dx = (cx - p[PF.CX0]) / sx
    dy = (cy - p[PF.CY0]) / sy
    return 0.5 * (dx * dx + dy * dy)


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz", "afn"}, inline="always",
      **NO_REFCOUNT)
def _shape_pass(state, wheel, s, mus, load_factor, slip_x, slip_y, scratch):
    """Of shape ``s``'s bins ``b``: e, x, g, g' into ``scratch[(1, 2, 3, 4) N_BINS + b]``.

    One loop per kind of shape (the shape's branch hoisted out of it), so that it vectorises.
    Inlined: called on its own, ``s`` may be negative for all the compiler knows, and
    numba's wrap-around of a negative index in ``state[wheel, G.CX, s * N_MU + k]`` kept
    the loops scalar (1.2 us an update for the four shapes; 0.8 inlined).
    """
    nb = N_BINS
    o = s * N_MU
    for k in range(N_MU):
        b = o + k
        ex = state[wheel, G.CX, b] * slip_x
        ey = state[wheel, G.CY, b] * slip_y * (1.0 + state[wheel, G.RHO, b])
        e = max(np.sqrt(ex * ex + ey * ey), 1e-9)
        scratch[nb + b] = e
        scratch[2 * nb + b] = e / (mus[k] * load_factor)
    if SHAPES[s, 0] < 0.0:
        for k in range(N_MU):
            b = o + k
            scratch[3 * nb + b], scratch[4 * nb + b] = _magic_formula_table(
                scratch[2 * nb + b], s)
    else:
        a = SHAPES[s, 0]
        for k in range(N_MU):
            b = o + k
            scratch[3 * nb + b], scratch[4 * nb + b] = _brush_dugoff(scratch[2 * nb + b], a)


@njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz", "afn"}, **NO_REFCOUNT)
def peak_friction_update(
    state: np.ndarray,
    wheel: int,
    p: np.ndarray,
    mus: np.ndarray,
    elapsed: float,
    force_x: float,
    force_y: float,
    normal_force: float,
    force_var: float,
    normal_force_var: float,
    slip_x: float,
    slip_y: float,
    slip_x_var: float,
    slip_y_var: float,
    last_point: np.ndarray,
    scratch: np.ndarray,
    static_load: float = 0.0,
    force_bias_var: float = 0.0,
    transfer_var: float = 0.0,
    bias_sign: float = 0.0,
) -> bool:
    """One measurement update of one wheel's posterior (in place). Returns whether it ran.

    ``elapsed`` is the time since this wheel's last update (for the diffusion);
    ``force_var`` the variance of the resultant force (N^2), ``normal_force_var`` that of
    the normal force; ``last_point`` (3,) holds this wheel's last used (y, s_x, s_y) and is
    updated. ``static_load`` (N) is the wheel's static load: the bins' mu is the road's
    friction at that load, and the tire's peak at the current load is
    ``mu (1 + load_sensitivity (Fz / static_load - 1))`` (0: no load sensitivity, and
    ``bias_sign`` 0 takes one sign throughout).
    ``force_bias_var`` (N^2) is a slowly varying error of the resultant force beside its
    noise (the model error of an axle's left/right split) and ``transfer_var`` (N^2) the
    part of ``normal_force_var`` that the load transfer's model error makes: the two make
    the sigma of each bin's bias state, with the sign ``bias_sign`` (+-1; 0: + where the
    wheel carries no more than ``static_load``), and the rest of ``normal_force_var``
    counts as noise of correlation time ``load_corr_time`` (module docstring; with
    ``force_bias_time = 0`` all of it does). The caller applies the speed and period gates.
    """
    _diffuse(state, wheel, p, elapsed, scratch)
    t_scale = p[PF.SLIP_SCALE_TIME]
    if t_scale > 0.0:
        # each bin's relative slip error takes the filter's slip variance (docstring); its
        # time step is taken before the gates below, which skip an update but not the time
        rel_var = min(slip_y_var / max(slip_y * slip_y, _SLIP_REL_MIN ** 2),
                      p[PF.SLIP_SCALE_MAX] ** 2)
        _slip_scale_time_update(state, wheel, elapsed, t_scale, rel_var)
    fz = normal_force
    t_bias = p[PF.FORCE_BIAS_TIME]
    if t_bias > 0.0:
        _force_bias_time_update(state, wheel, elapsed, t_bias)  # before the gates, as rho's
    if fz < p[PF.MIN_LOAD]:
        return False
    smag = np.sqrt(slip_x * slip_x + slip_y * slip_y)
    if smag > p[PF.MAX_SLIP]:
        return False
    fres = np.sqrt(force_x * force_x + force_y * force_y)
    y = fres / fz
    # noise of y = |F|/Fz: force noise and normal-force noise, each relative
    fvar = force_var + p[PF.FORCE_STD_FLOOR] ** 2
    var_y = fvar / (fz * fz) + p[PF.Y_STD_FLOOR] ** 2  # force noise: short-lived
    # normal-force error and the force's model bias: slow (each bin's BIAS carries it, or
    # counted with its correlation time)
    var_z = (y * y * normal_force_var + force_bias_var) / (fz * fz)
    # the signed sigma of the errors that follow the load transfer (the transfer model's and
    # the split's); the rest of the normal force's (the filter's, the static load's) is noise
    bias_std = 0.0
    if t_bias > 0.0:
        bias_std = np.sqrt((y * y * transfer_var + force_bias_var) / (fz * fz))
        sign = bias_sign if bias_sign != 0.0 else (1.0 if fz <= static_load else -1.0)
        bias_std *= sign
        var_z = y * y * max(normal_force_var - transfer_var, 0.0) / (fz * fz)
    vsx = slip_x_var + p[PF.SLIP_X_STD_FLOOR] ** 2
    vsy = slip_y_var + p[PF.SLIP_Y_STD_FLOOR] ** 2
    if slip_x * slip_x / vsx + slip_y * slip_y / vsy < p[PF.MIN_SLIP_SNR]:
        return False  # the slip is its noise: module docstring, "Identifiability"
    if t_scale > 0.0:
        vsy = p[PF.SLIP_Y_STD_FLOOR] ** 2  # the filter's part is in each bin's rho
    # real tires lose peak friction with load (5-10 % per doubling of the load)
    load_factor = 1.0
    if static_load > 0.0:
        load_factor = 1.0 + p[PF.LOAD_SENSITIVITY] * (fz / static_load - 1.0)
        load_factor = min(max(load_factor, 0.7), 1.1)
        # the bins' stiffnesses are the tire's at its static load; at another load the
        # stiffness per unit load differs (module docstring), which scales the slip
        # the shape sees, and its noise with it
        qx = p[PF.CX_LOAD_EXPONENT]
        qy = p[PF.CY_LOAD_EXPONENT]
        if qx != 0.0 or qy != 0.0:
            ratio = min(max(fz / static_load, 0.25), 2.5)
            lx = ratio ** qx
            ly = ratio ** qy
            slip_x *= lx
            slip_y *= ly
            vsx *= lx * lx
            vsy *= ly * ly
    shape_err = p[PF.SHAPE_ERROR]
    falloff = p[PF.FALLOFF]
    temper = p[PF.TEMPER]
    c_min = p[PF.C_MIN]
    c_max = p[PF.C_MAX]
    sx2 = slip_x * slip_x
    # evidence weight: the errors are correlated in time (the filter's estimates are smooth,
    # the normal-force, slip and shape errors are slow biases), so an update counts as
    # elapsed / tau independent samples, tau the variance-weighted correlation time of its
    # error terms (per bin, below)
    t_y = p[PF.CORR_TIME]
    t_z = p[PF.LOAD_CORR_TIME]
    t_s = p[PF.SLIP_CORR_TIME]
    t_m = p[PF.SHAPE_CORR_TIME]
    last_point[0] = y
    last_point[1] = slip_x
    last_point[2] = slip_y
    # Passes over the bins, each free of branches so that it vectorises (one loop with the
    # shape's branches inside ran at 57 ns per bin): the slip and the shape of each bin, then
    # the bins' filters (below). scratch: [0, nb) log likelihood, then e, x, g, g' per bin.
    nb = N_BINS
    for s in range(N_SHAPES):
        _shape_pass(state, wheel, s, mus, load_factor, slip_x, slip_y, scratch)
    spw = p[PF.STIFFNESS_PRIOR_WEIGHT]
    cx0 = p[PF.CX0]
    cy0 = p[PF.CY0]
    csx = p[PF.C_REL_STD] * cx0
    csy = p[PF.C_REL_STD] * cy0
    rho_max = p[PF.SLIP_SCALE_MAX]  # the largest error admitted bounds the mean too
    # The bins' filters in four passes: each bin's prediction and slopes, its innovation
    # (likelihood and gains), then the stiffnesses' and the slip error's update, then the
    # bias's. In one loop the fourteen rows of the state took LLVM past its limit of run-time
    # alias checks, and it stayed scalar (1.1 -> 4.9 us an update). scratch: [0, nb) the
    # log likelihood; [nb, 7 nb) per bin dh/dc_x, x, dh/drho, dh/dc_y, the slip noise's
    # variance and g, then the gains for c_x, c_y, rho and the bias, S u and the innovation
    # times u (u: 1 where the bin's filter updates, else 0).
    for b in range(N_BINS):
        e = scratch[nb + b]
        g = scratch[3 * nb + b]
        dg = scratch[4 * nb + b]
        cx = state[wheel, G.CX, b]
        cy = state[wheel, G.CY, b]
        rho = state[wheel, G.RHO, b]
        sy_r = slip_y * (1.0 + rho)
        ex = cx * slip_x
        ey = cy * sy_r
        # d h / d c: dh/de = g'(x); de/dcx = cx sx^2 / e
        scratch[nb + b] = dg * cx * sx2 / e
        scratch[3 * nb + b] = dg * cy * ey * slip_y / e  # d h / d rho
        scratch[4 * nb + b] = dg * cy * sy_r * sy_r / e
        # slip noise through this bin's slope dh/ds = g' c^2 s / e (errors in variables)
        dsx = dg * cx * ex / e
        dsy = dg * cy * (1.0 + rho) * ey / e
        scratch[5 * nb + b] = dsx * dsx * vsx + dsy * dsy * vsy
        scratch[6 * nb + b] = g  # times mu below
    for s in range(N_SHAPES):
        o = s * N_MU
        for k in range(N_MU):
            b = o + k
            mu = mus[k] * load_factor
            hx = scratch[nb + b]
            x = scratch[2 * nb + b]
            hr = scratch[3 * nb + b]
            hy = scratch[4 * nb + b]
            var_s = scratch[5 * nb + b]
            h = mu * scratch[6 * nb + b] + state[wheel, G.BIAS, b] * bias_std
            pxx = state[wheel, G.PXX, b]
            pxy = state[wheel, G.PXY, b]
            pyy = state[wheel, G.PYY, b]
            pxr = state[wheel, G.PXR, b]
            pyr = state[wheel, G.PYR, b]
            prr = state[wheel, G.PRR, b]
            pxb = state[wheel, G.PXB, b]
            pyb = state[wheel, G.PYB, b]
            prb = state[wheel, G.PRB, b]
            pbb = state[wheel, G.PBB, b]
            # P h' of the bin's (c_x, c_y, rho, bias) filter (d h / d bias = bias_std), h P h'
            phx = pxx * hx + pxy * hy + pxr * hr + pxb * bias_std
            phy = pxy * hx + pyy * hy + pyr * hr + pyb * bias_std
            phr = pxr * hx + pyr * hy + prr * hr + prb * bias_std
            phb = pxb * hx + pyb * hy + prb * hr + pbb * bias_std
            var_c = hx * phx + hy * phy + hr * phr + bias_std * phb
            xm = min(x, 1.0)
            var_m = (shape_err * mu * xm) ** 2
            S = var_y + var_z + var_c + var_s + var_m
            tau = (t_y * (var_y + var_c) + t_z * var_z + t_s * var_s + t_m * var_m) / S
            weight = min(elapsed / tau, 1.0) * temper
            rr = y - h
            # beyond the peak a real tire's force falls off: a deficit up to falloff*mu is free
            ramp = min((x - 1.5) / 4.5, 1.0)
            r = min(rr + falloff * mu * ramp, 0.0) if (rr < 0.0 and x > 1.5) else rr
            # the filters update where the stiffness matters (the linear and bend region);
            # u in {0, 1} scales the step, so that the passes below need no select (LLVM
            # makes a select between a new value and the one loaded from the same place a
            # masked store, which is microcoded on AMD)
            u = 1.0 if (x < 1.5 and (hx != 0.0 or hy != 0.0)) else 0.0
            scratch[b] = -0.5 * weight * r * r / S
            scratch[nb + b] = phx / S
            scratch[2 * nb + b] = phy / S
            scratch[3 * nb + b] = phr / S
            scratch[4 * nb + b] = phb / S
            scratch[5 * nb + b] = S * u
            scratch[6 * nb + b] = rr * u
    for b in range(N_BINS):
        kx = scratch[nb + b]
        ky = scratch[2 * nb + b]
        kr = scratch[3 * nb + b]
        su = scratch[5 * nb + b]
        ru = scratch[6 * nb + b]
        cx = state[wheel, G.CX, b]
        cy = state[wheel, G.CY, b]
        # u = 0 leaves every row as it was: the means lie within their bounds, the
        # variances above their floors
        cx_new = min(max(cx + kx * ru, c_min), c_max)
        cy_new = min(max(cy + ky * ru, c_min), c_max)
        # the prior of the stiffness, charged as the bin's stiffness moves (the innovation
        # likelihood alone, without its normaliser, would let a bin buy any fit with an
        # implausible stiffness)
        dxn = (cx_new - cx0) / csx
        dyn = (cy_new - cy0) / csy
        dxo = (cx - cx0) / csx
        dyo = (cy - cy0) / csy
        scratch[b] -= spw * 0.5 * ((dxn * dxn + dyn * dyn) - (dxo * dxo + dyo * dyo))
        state[wheel, G.CX, b] = cx_new
        state[wheel, G.CY, b] = cy_new
        state[wheel, G.RHO, b] = min(max(state[wheel, G.RHO, b] + kr * ru, -rho_max), rho_max)
        # P - K S K'
        state[wheel, G.PXX, b] = max(state[wheel, G.PXX, b] - kx * kx * su, 1e-6)
        state[wheel, G.PXY, b] = state[wheel, G.PXY, b] - kx * ky * su
        state[wheel, G.PYY, b] = max(state[wheel, G.PYY, b] - ky * ky * su, 1e-6)
        state[wheel, G.PXR, b] = state[wheel, G.PXR, b] - kx * kr * su
        state[wheel, G.PYR, b] = state[wheel, G.PYR, b] - ky * kr * su
        state[wheel, G.PRR, b] = max(state[wheel, G.PRR, b] - kr * kr * su, 0.0)
    if t_bias > 0.0:
        for b in range(N_BINS):
            kx = scratch[nb + b]
            ky = scratch[2 * nb + b]
            kr = scratch[3 * nb + b]
            kb = scratch[4 * nb + b]
            su = scratch[5 * nb + b]
            state[wheel, G.BIAS, b] += kb * scratch[6 * nb + b]
            state[wheel, G.PXB, b] -= kx * kb * su
            state[wheel, G.PYB, b] -= ky * kb * su
            state[wheel, G.PRB, b] -= kr * kb * su
            state[wheel, G.PBB, b] = max(state[wheel, G.PBB, b] - kb * kb * su, 0.0)
    # Bayes: weight times likelihood (shifted by its largest log value), normalised
    mx = -1e300
    for b in range(N_BINS):
        if scratch[b] > mx:
            mx = scratch[b]
    for b in range(N_BINS):  # a loop of its own: it vectorises
        state[wheel, G.W, b] *= _exp_nonpositive(scratch[b] - mx)
    total = 0.0
    for b in range(N_BINS):
        total += state[wheel, G.W, b]
    for b in range(N_BINS):
        state[wheel, G.W, b] = max(state[wheel, G.W, b] / total, 1e-300)
    return True


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def marginal(state: np.ndarray, wheel: int, out: np.ndarray) -> None:
    """One wheel's posterior over the mu bins, shapes summed, normalised: ``out[N_MU]``."""
    total = 0.0
    for k in range(N_MU):
        acc = 0.0
        for s in range(N_SHAPES):
            acc += state[wheel, G.W, s * N_MU + k]
        out[k] = acc
        total += acc
    for k in range(N_MU):
        out[k] /= total


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def track_prior(marg: np.ndarray, p: np.ndarray, out: np.ndarray, scratch: np.ndarray
                ) -> None:
    """What wheel A's posterior ``marg`` says of the wheel on A's track, into ``out[N_MU]``.

    The same surface under a tire of the same kind: ``marg`` widened by a normal kernel of
    ``track_std`` (tires differ a little, wear, load) and mixed with the flat prior (share
    ``track_mix``: the other wheel may be on another surface, e.g. just past a change).
    ``scratch``: at least :data:`TRACK_SCRATCH_SIZE` floats (the kernel's weights and
    ``marg`` padded with zeros).
    """
    if scratch.shape[0] < TRACK_SCRATCH_SIZE:
        raise ValueError("track_prior: scratch holds fewer than TRACK_SCRATCH_SIZE floats")
    width = (p[PF.MU_MAX] - p[PF.MU_MIN]) / N_MU
    sig = p[PF.TRACK_STD] / width
    reach = min(int(3.0 * sig) + 1, N_MU)
    kernel = scratch
    for d in range(-reach, reach + 1):
        kernel[d + reach] = np.exp(-0.5 * (d / sig) ** 2)
    # out[k] = sum over j = k + d of marg[j] kernel[d], d ascending as a loop over j adds
    # them. The offset outermost and marg padded with zeros (a zero term adds nothing), so
    # that the inner loop runs over all N_MU bins with the same bounds for every offset
    # (850 -> 470 ns a call against per-bin sums over a window that varied with the bin).
    padded = 2 * N_MU + 1  # marg[j] at scratch[padded + reach + j]
    for j in range(2 * reach + N_MU):
        scratch[padded + j] = 0.0
    for j in range(N_MU):
        scratch[padded + reach + j] = marg[j]
    for k in range(N_MU):
        out[k] = 0.0
    for d in range(-reach, reach + 1):
        w = kernel[d + reach]
        o = padded + reach + d
        for k in range(N_MU):
            out[k] += scratch[o + k] * w
    total = 0.0
    for k in range(N_MU):
        total += out[k]
    mix = p[PF.TRACK_MIX]
    for k in range(N_MU):
        out[k] = (1.0 - mix) * out[k] / total + mix / N_MU


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def moments_of(weights: np.ndarray, mus: np.ndarray, p: np.ndarray) -> tuple[float, float]:
    """Reported mu (median or mean, see ``report_median``) and one-sigma of a posterior over
    the mu bins (``weights[N_MU]``, any scale)."""
    width = (p[PF.MU_MAX] - p[PF.MU_MIN]) / N_MU
    total = 0.0
    m1 = 0.0
    m2 = 0.0
    for k in range(N_MU):
        w = weights[k]
        total += w
        m1 += w * mus[k]
        m2 += w * mus[k] * mus[k]
    mean = m1 / total
    var = m2 / total - mean * mean + width * width / 12.0
    if var < 0.0:
        var = 0.0
    # the grid posterior knows only the noise it is told of; a brush or Dugoff curve fitted
    # to a real tire does not pin the peak better than a few hundredths
    var += p[PF.STD_FLOOR] ** 2
    if p[PF.REPORT_MEDIAN] > 0.0:
        # the median, interpolated within its bin; the sigma stays the posterior's
        acc = 0.0
        for k in range(N_MU):
            wk = weights[k]
            if acc + wk >= 0.5 * total:
                frac = (0.5 * total - acc) / wk if wk > 0.0 else 0.5
                return mus[k] - 0.5 * width + frac * width, np.sqrt(var)
            acc += wk
    return mean, np.sqrt(var)


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def fused_moments(own: np.ndarray, prior: np.ndarray, mus: np.ndarray, p: np.ndarray,
                  scratch: np.ndarray) -> tuple[float, float]:
    """Moments of ``own * prior`` (a wheel's posterior times its track partner's prior)."""
    for k in range(N_MU):
        scratch[k] = own[k] * prior[k]
    return moments_of(scratch, mus, p)


@njit(cache=True, error_model="numpy")
def peak_friction_moments(state: np.ndarray, wheel: int, mus: np.ndarray, p: np.ndarray
                          ) -> tuple[float, float]:
    """Posterior median (or mean) and one-sigma of mu for one wheel (shapes marginalised)."""
    m = np.empty(N_MU)
    marginal(state, wheel, m)
    return moments_of(m, mus, p)
