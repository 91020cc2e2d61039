"""Extended Kalman filter kernels: prediction and sequential scalar measurement update.

Source: the paper, section 3, eq. (8)-(16), with the process and measurement models of
:mod:`gripwatch.estimation.process_model`. Departures from the paper (see paper-notes.md):

- Time update: the state by one Euler step of eq. (14); the covariance by the discrete
  ``P = F P F' + Qd`` with ``F = I + A dt`` and ``Qd = diag(q) dt`` (not eq. (13)'s Euler step
  of the continuous Riccati equation, which can lose positive definiteness). ``F P F'`` is
  formed from the few non-zeros of A (about 100 off the diagonal, of 1600, in 25 of its 40
  rows) as ``D P D + dt (G D + D G') + dt^2 E G'`` with ``D`` F's diagonal, ``E`` the rest of
  A and ``G = E P`` (25 rows): about half the arithmetic of F's rows applied twice, the same
  product to rounding (1e-11 relative after a minute of log); the diagonal of P is then held within
  ``[var_min, var_max]`` (a too-large variance is reduced by scaling its row and column, which
  keeps P positive definite).
- Measurement update: one scalar measurement at a time, each with its own sparse Jacobian row
  (re-linearised after the previous scalar), in Joseph form
  ``P = (I - K h) P (I - K h)' + K r K'`` (not eq. (12)); P is symmetrised exactly at the end
  of every update.
- Tire-prior pseudo-measurements (process_model.py) alternate between the axles: the front
  wheels' on even updates, the rear's on odd ones, each with twice its variance -- the same
  information per second at half the cost (``ALTERNATE_PRIORS``). Every pseudo-measurement's
  variance also scales as 0.01 s over the interval since the last update
  (``P.UPDATE_INTERVAL``, :func:`_interval_scale`): the same information per second at any
  log rate, since a tire model's error is slow, not new at every sample. A wheel's longitudinal
  prior is skipped while its speed sensor is used and it is not near lock: eq. (7) then ties
  its force to the measured spin and the torques, better than a guessed tire curve does.
- A wheel without a speed sensor in the log (the paper's set) gets the rolling
  pseudo-measurement of :func:`process_model.rolling_row` in its wheel-speed row, every
  update, down-weighted like a prior beyond the prior's gate: its spin stays near the
  free-rolling speed unless the brake torque can lock it.
- Innovation gating: a sensor measurement whose normalised innovation squared exceeds its gate
  (chi-square, one degree of freedom; default 40, wheel speeds 400: a locking wheel outruns the
  model without being a faulty sensor) is rejected and counted; after
  ``MAX_CONSECUTIVE_REJECTS`` rejections in a row it is accepted again, so a filter that has
  drifted recovers. A wheel speed beyond its gate a second time in a row is taken as a jump
  of that tire's force instead (:func:`_force_reset`: variance added along the force and the
  spin it drives until the innovation sits on the gate; a one-sample spike is still
  rejected). A tire prior beyond its gate (9) is not rejected but down-weighted (its
  variance raised until the innovation sits on the gate), so an inconsistent prior stops
  pulling.
- Dropouts: a NaN in ``z`` skips that measurement.

Speed (benchmarks/run.py; README, "Performance"): 8.1-8.3 us per 100 Hz sample on an AMD
EPYC with ``run_filter``'s outputs, 3.65-3.7 of it the prediction and 3.85-3.9 the update
(timed apart). Before the prediction's ``D P D + ...`` form and the kernels' compilation
without reference counting (``compiled.NO_REFCOUNT``) it took 11.6-12.2 us there (5.3-5.9
prediction, F's rows applied twice, each pass 1.6 us and the transpose between them 0.5;
5.7-6.0 update) and 8.6 on an Intel Xeon. The update's scalar rows are applied to P four at
a time (``_apply_pending``: their Joseph terms held as (K, T, b) and each later row's
``P h'`` corrected for the pending ones), one pass over whole rows of P per group (0.55 us,
the multiply-adds' limit here), then P mirrored to exact symmetry by 4 x 4 blocks (0.23 us).
The workspaces and the estimator's covariance sit on 64-byte boundaries
(``compiled.aligned_zeros``; 7.7 against 8.2-8.4 us a step when numpy's 16-byte alignment
left them off 32; ``run_filter``'s P is numba's copy, on 32). Measured and
dropped: loops over a triangle with a start index not known to be >= 0 (numba's
negative-index test stops their vectorisation: slower), and the last group on the upper
triangle's blocks of four rows, starting at a multiple of 4 (1 us slower an update);
loops over the 25 rows of A's block and the 15 after it apart (2.4 times the time of one
loop over 40: LLVM vectorises 16 wide and leaves the rest scalar); loops with a trip count
known when compiling (``n = N_STATES`` in ``_sparse_combination``: the prediction 1.1 us
slower; the pass split as 32 + 8: the update 1.3 us slower); LLVM's
``-force-vector-interleave=2`` (no scalar remainder in a loop of 40: 0.25 us faster a
step, but an option of the whole process, which would change every other numba user's code
too); six rows per pass (no faster per row); BLAS (one GEMM over all rows plus the
corrections: no faster at this size); the upper triangle for every group with ``P h'`` read
from it (the column reads are strided); and every row of an update held pending to one pass
over the upper triangle at its end (each row's corrections for the rows before it cost
more than the passes saved).

All kernels work in place on preallocated arrays (:func:`make_workspace`) and allocate nothing
per step. ``predict_numpy`` / ``update_numpy`` do the same arithmetic with dense numpy
operations and the model evaluated as plain Python (no numba), for the benchmark.
"""

from __future__ import annotations

import math
import types
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numba.core.registry import CPUDispatcher

from gripwatch import compiled
from gripwatch.compiled import NO_REFCOUNT
from gripwatch.estimation import process_model as pm
from gripwatch.estimation.process_model import (
    MEASUREMENT_COLUMNS,
    MEASUREMENT_NAMES,
    N_INPUTS,
    N_MEAS,
    N_SENSOR_MEAS,
    N_STATES,
    STATE_NAMES,
    ModelTuning,
    S,
    U,
    Z,
    measurement_row,
    pack_params,
    prior_sigma,
    rolling_row,
    stiffness_evidence,
)
from gripwatch.wheels import WHEEL_NAMES

compiled.refresh_cache(__file__, [pm])

__all__ = [
    "FilterTuning", "MAX_CONSECUTIVE_REJECTS", "MEASUREMENT_NAMES", "N_MEAS", "N_STATES",
    "STATE_NAMES", "S", "U", "Z", "STATUS_DOWNWEIGHTED", "STATUS_FORCE_RESET", "STATUS_REJECTED",
    "STATUS_SKIPPED", "N_STATUS",
    "STATUS_USED", "initial_state", "input_mask", "make_workspace", "measurement_vector",
    "input_vector", "pack_params", "predict", "predict_numpy", "sensor_mask", "update",
    "update_numpy",
]

ALTERNATE_PRIORS = True
"""Apply the front wheels' tire priors on even updates and the rear's on odd ones, each with
twice the variance (the same information per second, half the cost)."""
MAX_CONSECUTIVE_REJECTS = 3  # then accept: a filter that drifted recovers
WHEEL_SPEED_REJECTS_BEFORE_RESET = 1  # a one-sample spike is rejected; then the force jumps
STATUS_SKIPPED = 0
STATUS_USED = 1
STATUS_REJECTED = 2
STATUS_DOWNWEIGHTED = 3
STATUS_FORCE_RESET = 4  # a wheel speed beyond its gate, taken as the tire force's jump
N_STATUS = 5

_GROUP = 4  # scalar updates applied to P together
_ROLLING_SLIP_STD = int(pm.P.ROLLING_SLIP_STD)
_CORNERING = int(S.CORNERING_STIFFNESS)
_UPDATE_INTERVAL = int(pm.P.UPDATE_INTERVAL)
_FZ0 = int(pm.P.FZ0_FL)
_UNLOADED_RADIUS = int(pm.P.UNLOADED_RADIUS)
_WHEEL_INERTIA = int(pm.P.WHEEL_INERTIA)
_PRIOR_REFERENCE_INTERVAL = pm.PRIOR_REFERENCE_INTERVAL
_V_K = 4  # workspace vector rows: gains, T = total K - b, and b of the pending rows
_V_T = _V_K + _GROUP
_V_B = _V_T + _GROUP
_N_VECS = _V_B + _GROUP
# Workspace: (matrices (4, N, N): A, G = E P, G', E G' (see predict);
# vectors (_N_VECS, N): xdot, b (F's diagonal in predict), F's diagonal times dt (predict),
# row values (a row of A's in predict), then the pending rows' K, T, b; ints: CSR pattern
# of A, measurement-row indices, consecutive-rejection counters, the update counter, A's
# rows with off-diagonal terms: how many, the leading ones).
_I_PTR = 0
_I_COL = N_STATES + 1
_I_IDX = _I_COL + N_STATES * N_STATES
_I_REJ = _I_IDX + 16
_I_STEP = _I_REJ + N_MEAS  # update counter: the tire priors alternate between the axles
_I_NROWS = _I_STEP + 1  # A's rows 0.._I_NROWS-1 hold its off-diagonal terms
_I_SIZE = _I_NROWS + 1


def _jacobian_pattern() -> np.ndarray:
    """Structural non-zeros of A: union over random states and inputs."""
    rng = np.random.default_rng(12345)
    p = np.abs(rng.normal(size=pm.N_PARAMS)) + 0.5
    p[pm.P.EFFECTIVE_RADIUS] = -1.0
    mask = np.zeros((N_STATES, N_STATES), dtype=bool)
    # the plain-Python twin: compiling the dense jacobian for this alone cost the first run
    # after an install 0.7 s more
    jacobian = _pure_python(pm.jacobian)
    for _ in range(4):
        x = rng.normal(size=N_STATES)
        u = rng.normal(size=N_INPUTS)
        mask |= jacobian(x, u, p) != 0.0
    return mask


def make_workspace() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Preallocated workspace ``ws`` for :func:`predict`, :func:`update` and
    :func:`state_update`.

    A tuple (float (4, N, N), float (_N_VECS, N), int64 (...)). The int part carries the sparsity
    pattern of A and the per-measurement counters of consecutive gate rejections: use one
    workspace per filter (it holds a little filter state).
    """
    mats = compiled.aligned_zeros((4, N_STATES, N_STATES))
    vecs = compiled.aligned_zeros((_N_VECS, N_STATES))
    iwork = np.zeros(_I_SIZE, dtype=np.int64)
    mask = _jacobian_pattern()
    np.fill_diagonal(mask, False)  # the diagonal is handled apart, with the copy
    nnz = 0
    for i in range(N_STATES):
        iwork[_I_PTR + i] = nnz
        for j in np.flatnonzero(mask[i]):
            iwork[_I_COL + nnz] = j
            nnz += 1
    iwork[_I_PTR + N_STATES] = nnz
    rows = np.flatnonzero(mask.any(axis=1))
    if not np.array_equal(rows, np.arange(rows.size)):
        # predict() takes them as a leading block: S orders the states so
        raise RuntimeError(f"A's rows with off-diagonal terms are not the leading ones: {rows}")
    if N_STATES % 4:
        raise RuntimeError(f"_mirror_upper works by 4 x 4 blocks, not on {N_STATES} states")
    iwork[_I_NROWS] = rows.size
    return mats, vecs, iwork


def forget_recent(ws) -> None:
    """Clear what a workspace remembers of the last samples (the gate-rejection counters and
    the last prediction's Jacobian), as at a filter's start: for a restart after a gap."""
    ws[0][0][:] = 0.0
    ws[2][_I_REJ:_I_REJ + N_MEAS] = 0


def rejection_counts(ws) -> np.ndarray:
    """Consecutive gate rejections per measurement row, as held in the workspace."""
    return ws[2][_I_REJ:_I_REJ + N_MEAS].copy()


# ----------------------------------------------------------------------------------------
# numba kernels


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, inline="always",
      **NO_REFCOUNT)
def _sparse_combination(P, idx, val, nnz, out, n):
    """out[:n] = sum_jj val[jj] P[idx[jj], :n] over jj < nnz (``P h'`` for a sparse row h of
    P symmetric; a row of ``E P`` for a row of A); the terms four at a time, so that each pass
    over ``out`` does four multiply-adds per load and store."""
    jj = 0
    if nnz >= 4:
        r1 = idx[0]
        r2 = idx[1]
        r3 = idx[2]
        r4 = idx[3]
        v1 = val[0]
        v2 = val[1]
        v3 = val[2]
        v4 = val[3]
        for c in range(n):
            out[c] = v1 * P[r1, c] + v2 * P[r2, c] + v3 * P[r3, c] + v4 * P[r4, c]
        jj = 4
    else:
        for c in range(n):
            out[c] = 0.0
    while jj + 4 <= nnz:
        r1 = idx[jj]
        r2 = idx[jj + 1]
        r3 = idx[jj + 2]
        r4 = idx[jj + 3]
        v1 = val[jj]
        v2 = val[jj + 1]
        v3 = val[jj + 2]
        v4 = val[jj + 3]
        for c in range(n):
            out[c] += v1 * P[r1, c] + v2 * P[r2, c] + v3 * P[r3, c] + v4 * P[r4, c]
        jj += 4
    while jj < nnz:
        r1 = idx[jj]
        v1 = val[jj]
        for c in range(n):
            out[c] += v1 * P[r1, c]
        jj += 1


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _sparse_rows_times(a, src, dst, iwork, val, ncols):
    """dst[i, :ncols] = sum_{j in pattern(i), j != i} a[i, j] src[j, :ncols] for A's rows
    i < m that hold its off-diagonal terms (:func:`_sparse_combination` on each; ``val`` is
    scratch of N)."""
    for i in range(iwork[_I_NROWS]):
        start = iwork[_I_PTR + i]
        nnz = iwork[_I_PTR + i + 1] - start
        cols = iwork[_I_COL + start:_I_COL + start + nnz]
        for kk in range(nnz):
            val[kk] = a[i, cols[kk]]
        _sparse_combination(src, cols, val, nnz, dst[i], ncols)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def predict(x, P, u, p, q, dt, var_bounds, ws):
    """Time update in place: x += f(x, u) dt (eq. 14); P = F P F' + diag(q) dt, F = I + A dt.

    Args:
        x: (N,) state, P: (N, N) covariance, both updated in place.
        u: (N_INPUTS,) input; p: parameters (``pack_params``).
        q: (N,) process-noise power spectral densities (unit of the state squared per second).
        dt: step, s (keep <= 0.02 s: the step is first order).
        var_bounds: (2, N) smallest and largest allowed variance per state.
        ws: workspace from :func:`make_workspace`.
    """
    mats, vecs, iwork = ws
    n = x.shape[0]
    a = mats[0]
    g = mats[1]
    gt = mats[2]
    egt = mats[3]
    xdot = vecs[0]
    d = vecs[1]
    ddt = vecs[2]
    pm.f_into(x, u, p, xdot)
    # Zero only the structural non-zeros (the rest of A stays 0 from the workspace).
    for i in range(n):
        a[i, i] = 0.0
        for kk in range(iwork[_I_PTR + i], iwork[_I_PTR + i + 1]):
            a[i, iwork[_I_COL + kk]] = 0.0
    pm.jacobian_fill(x, u, p, a)
    for i in range(n):
        x[i] += xdot[i] * dt
    # F = D + E dt, D = I + dt diag(A), E the off-diagonal part of A (non-zero in m of the
    # N rows):  F P F' = D P D + dt (G D + D G') + dt^2 E G',  G = E P  (m x N).
    # The same product as two passes of F's rows, in about half the arithmetic: only the m
    # rows of G are formed, and E G' only where E has rows.
    m = iwork[_I_NROWS]  # A's rows 0..m-1 hold its off-diagonal terms (make_workspace)
    for i in range(n):
        d[i] = 1.0 + a[i, i] * dt
        ddt[i] = d[i] * dt
    _sparse_rows_times(a, P, g, iwork, vecs[3], n)
    for r in range(m):
        for c in range(n):
            gt[c, r] = g[r, c]  # G' (N x m); its columns >= m stay 0
    # E G' (m x N, 0 beyond column m), over the first columns to a multiple of 16: LLVM
    # vectorises 16 at a time and leaves the rest scalar, so 32 columns take less than 40
    _sparse_rows_times(a, gt, egt, iwork, vecs[3], min(n, (m + 15) // 16 * 16))
    # One pass: P := D P D + dt (G D + D G') + dt^2 E G'. The loops run over whole rows of N:
    # LLVM vectorises a loop by 16 and leaves the rest scalar, so loops over the blocks
    # 0..m-1 (25) and m..N-1 (15) apart took 2.4 times as long.
    dt2 = dt * dt
    for c in range(m):
        dc = d[c]
        ddc = ddt[c]
        for j in range(n):
            P[c, j] = (P[c, j] * (dc * d[j]) + g[c, j] * ddt[j] + ddc * gt[c, j]
                       + dt2 * egt[c, j])
    for c in range(m, n):
        dc = d[c]
        ddc = ddt[c]
        for j in range(n):
            P[c, j] = P[c, j] * (dc * d[j]) + ddc * gt[c, j]
    for k in range(n):
        P[k, k] += q[k] * dt
    # symmetric up to rounding; the update symmetrises exactly (saves a pass here)
    _bound_diagonal(P, var_bounds)
    _clamp_state(x, p)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _mirror_upper(P):
    """Lower triangle := upper triangle.

    By 4 x 4 blocks, each read into sixteen locals and written back transposed: 230 ns
    against 400 for the element-wise loop over the triangle (N_STATES is a multiple of 4).
    """
    for bi in range(0, N_STATES, 4):
        for a in range(3):  # the diagonal block's own lower triangle
            for c in range(a + 1, 4):
                P[bi + c, bi + a] = P[bi + a, bi + c]
        for bj in range(bi + 4, N_STATES, 4):
            r = bi
            c = bj
            a00 = P[r, c]
            a01 = P[r, c + 1]
            a02 = P[r, c + 2]
            a03 = P[r, c + 3]
            a10 = P[r + 1, c]
            a11 = P[r + 1, c + 1]
            a12 = P[r + 1, c + 2]
            a13 = P[r + 1, c + 3]
            a20 = P[r + 2, c]
            a21 = P[r + 2, c + 1]
            a22 = P[r + 2, c + 2]
            a23 = P[r + 2, c + 3]
            a30 = P[r + 3, c]
            a31 = P[r + 3, c + 1]
            a32 = P[r + 3, c + 2]
            a33 = P[r + 3, c + 3]
            P[c, r] = a00
            P[c, r + 1] = a10
            P[c, r + 2] = a20
            P[c, r + 3] = a30
            P[c + 1, r] = a01
            P[c + 1, r + 1] = a11
            P[c + 1, r + 2] = a21
            P[c + 1, r + 3] = a31
            P[c + 2, r] = a02
            P[c + 2, r + 1] = a12
            P[c + 2, r + 2] = a22
            P[c + 2, r + 3] = a32
            P[c + 3, r] = a03
            P[c + 3, r + 1] = a13
            P[c + 3, r + 2] = a23
            P[c + 3, r + 3] = a33


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _bound_diagonal(P, var_bounds):
    """Diagonal within [var_min, var_max]: a too-large variance scales its row and column."""
    n = P.shape[0]
    for i in range(n):
        d = P[i, i]
        vmax = var_bounds[1, i]
        if d > vmax:
            s = math.sqrt(vmax / d)
            for j in range(n):
                P[i, j] *= s
                P[j, i] *= s
        elif not d >= var_bounds[0, i]:  # also catches NaN
            if math.isnan(d):
                for j in range(n):
                    P[i, j] = 0.0
                    P[j, i] = 0.0
                P[i, i] = vmax
            else:
                P[i, i] = var_bounds[0, i]


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _clamp_state(x, p):
    r0 = p[34]
    for i in range(4):
        k = S.RADIUS_FL + i
        if x[k] < 0.7 * r0:
            x[k] = 0.7 * r0
        elif x[k] > 1.1 * r0:
            x[k] = 1.1 * r0
    # a cornering stiffness per unit load outside [4, 40] /rad is no car tire's
    if x[_CORNERING] < 4.0:
        x[_CORNERING] = 4.0
    elif x[_CORNERING] > 40.0:
        x[_CORNERING] = 40.0


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _interval_scale(p):
    """Factor on a pseudo-measurement's variance for the interval since the last update.

    The tire priors and the rolling pseudo-measurement stand for a model, whose error is slow:
    applied at every update with a fixed variance, their weight would grow with the log's
    rate (twice as much information per second at 200 Hz as at 100, half at 50). Their
    variance holds at ``PRIOR_REFERENCE_INTERVAL`` and scales as its ratio to the interval,
    within [0.1, 10] (a pause counts as at most ten reference intervals).
    """
    interval = p[_UPDATE_INTERVAL]
    if not interval > 0.0:
        return 1.0
    scale = _PRIOR_REFERENCE_INTERVAL / interval
    if scale < 0.1:
        return 0.1
    if scale > 10.0:
        return 10.0
    return scale


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _force_reset(i, nu, total, gate, a, p, rejected):
    """Variance to add along wheel i's longitudinal force for a wheel speed beyond its gate.

    A wheel speed sensor rarely lies for two samples in a row; the wheel's model does: a
    wheel that lands after lift-off, or starts to lock, sees its tire force reverse within
    a few samples (measured: +8 kN to -8 kN in 30 ms), which the force's random walk cannot
    follow, and its spin then departs from the measured one by 20 rad/s in one interval.
    Rejecting the reading let the filter drift further, and its eventual acceptance, with
    the covariance still tight, threw the force the wrong way (-12.7 kN against +6.6 kN).
    Instead the innovation is taken as a jump of the force over the last interval: process
    noise ``bump`` along v = e_Fx + c e_omega, c = (d omega' / d Fx) * the time since the
    wheel's speed was last taken (the ``rejected`` intervals before this one too; ``a``, the
    last prediction's Jacobian), sized so that the innovation comes down to the ``gate``
    (an undershoot, which the update and the next samples finish, rather than an overshoot
    where the force changed within the interval). Returns (bump, c); bump 0 where the spin
    does not depend on the force (a locked wheel) or before any prediction.
    """
    slope = a[S.OMEGA_FL + i, S.FX_FL + i]
    # only a wheel that turns: locked (the lock blend's weight under one half) its spin does
    # not follow its force, and a bump sized by that small slope would be unbounded
    if not abs(slope) >= 0.5 * p[_UNLOADED_RADIUS] / p[_WHEEL_INERTIA]:  # R / I_w rolling
        return 0.0, 0.0
    c = slope * p[_UPDATE_INTERVAL] * (1.0 + rejected)
    excess = nu * nu / gate - total
    if not excess > 0.0:
        return 0.0, 0.0
    bump = excess / (c * c)
    # no jump beyond what a tire can give, 1.5 times its static load (two samples of a wheel
    # speed 30 rad/s off gave 17.6 kN, four times the load): the force moves by
    # bump c nu / (bump c^2 + total), at most ``most`` for
    # bump <= most total / (|c| (|nu| - most |c|)), where |nu| > most |c|
    most = 1.5 * p[_FZ0 + i]
    room = abs(nu) - most * abs(c)
    if room > 0.0:
        cap = most * total / (abs(c) * room)
        if bump > cap:
            bump = cap
    return bump, c



@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _weigh_stiffness_column(i, x, u, p, idx, val, nnz):
    """Wheel i's lateral prior row: its cornering-stiffness entry times the evidence weight
    of :func:`process_model.stiffness_evidence`. Near zero slip the row then neither moves
    the stiffness nor correlates it with the states it updates (scaling only the gain still
    built that correlation, through which the next rows moved the stiffness as before)."""
    weight = stiffness_evidence(i, x, u, p)  # a global name: the numpy twin's plain Python
    for jj in range(nnz):
        if idx[jj] == _CORNERING:
            val[jj] *= weight
            break  # a row holds a column once; and a loop that exits is not made masked stores


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def _wheel_speed_holds_fx(i, x, status):
    """Whether wheel i's longitudinal force needs no tire prior this update.

    With the wheel's speed measured (and used), eq. (7) ties its longitudinal force to the
    spin and the torques; only a wheel near lock (R omega below half the car's speed) slides
    with a reactive brake torque, where eq. (7) says nothing and the prior is the only
    information. Skipping the prior elsewhere saves two scalar updates per step.
    """
    if status[Z.OMEGA_FL + i] != STATUS_USED and status[Z.OMEGA_FL + i] != STATUS_FORCE_RESET:
        return False
    return x[S.RADIUS_FL + i] * x[S.OMEGA_FL + i] > 0.5 * x[S.VX]


@njit(cache=True, error_model="numpy", fastmath={"contract"}, **NO_REFCOUNT)
def _apply_pending(P, vecs, pending, upper_only):
    """P += sum_j K_j T_j' - B_j K_j' over the ``pending`` rows held in ``vecs``.

    The sum is symmetric: ``upper_only`` forms only the upper triangle (the caller mirrors).
    """
    if pending == 4:
        for i in range(N_STATES):
            c0 = i if upper_only else 0
            k1 = vecs[_V_K, i]
            k2 = vecs[_V_K + 1, i]
            k3 = vecs[_V_K + 2, i]
            k4 = vecs[_V_K + 3, i]
            b1 = vecs[_V_B, i]
            b2 = vecs[_V_B + 1, i]
            b3 = vecs[_V_B + 2, i]
            b4 = vecs[_V_B + 3, i]
            for c in range(c0, N_STATES):
                P[i, c] += (k1 * vecs[_V_T, c] - b1 * vecs[_V_K, c]
                            + k2 * vecs[_V_T + 1, c] - b2 * vecs[_V_K + 1, c]
                            + k3 * vecs[_V_T + 2, c] - b3 * vecs[_V_K + 2, c]
                            + k4 * vecs[_V_T + 3, c] - b4 * vecs[_V_K + 3, c])
        return
    for j in range(pending):
        for i in range(N_STATES):
            ki = vecs[_V_K + j, i]
            bi = vecs[_V_B + j, i]
            c0 = i if upper_only else 0
            for c in range(c0, N_STATES):
                P[i, c] += ki * vecs[_V_T + j, c] - bi * vecs[_V_K + j, c]


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def update(x, P, z, z_valid, u, p, r_diag, gate, var_bounds, ws, status):
    """Measurement update in place, one scalar at a time, Joseph form (eq. 10-11, not 12).

    Args:
        x, P: state and covariance (in place).
        z: (N_MEAS,) measurements in :class:`Z` order; NaN = dropout; the priors' entries are
            ignored (their measured value is 0 by construction).
        z_valid: (N_MEAS,) bool, which rows the sensor set uses (:func:`sensor_mask`).
        u, p: input and parameters.
        r_diag: (N_MEAS,) measurement-noise variances; for the prior rows it is added to
            ``prior_sigma()**2``.
        gate: (N_MEAS,) chi-square gate per row (<= 0: no gate).
        var_bounds: (2, N) variance bounds (only the floor matters here).
        ws: workspace from :func:`make_workspace`.
        status: (N_MEAS,) int out: STATUS_SKIPPED / USED / REJECTED / DOWNWEIGHTED.

    Returns:
        (nis, n_used): sum of normalised innovations squared of the sensor rows used, and
        their number (priors not included).
    """
    mats, vecs, iwork = ws
    n = x.shape[0]
    b = vecs[1]
    val = vecs[3]
    idx = iwork[_I_IDX:_I_IDX + 16]
    pending = 0  # rows whose Joseph terms are not yet in P
    nis = 0.0
    n_used = 0
    front_phase = iwork[_I_STEP] % 2 == 0
    iwork[_I_STEP] += 1
    for k in range(N_MEAS):
        status[k] = STATUS_SKIPPED
        # a wheel-speed row without its sensor: the rolling pseudo-measurement instead
        rolling = (not z_valid[k] and Z.OMEGA_FL <= k <= Z.OMEGA_RR
                   and p[_ROLLING_SLIP_STD] > 0.0)
        if not (z_valid[k] or rolling):
            continue
        prior_row = k >= N_SENSOR_MEAS
        if prior_row and ALTERNATE_PRIORS and (((k - N_SENSOR_MEAS) % 4 < 2) != front_phase):
            continue
        if (k >= Z.FX_PRIOR_FL and z_valid[Z.OMEGA_FL + k - Z.FX_PRIOR_FL]
                and _wheel_speed_holds_fx(k - Z.FX_PRIOR_FL, x, status)):
            continue
        pseudo = prior_row or rolling
        zk = 0.0 if pseudo else z[k]
        if math.isnan(zk):
            continue
        if pending == _GROUP:
            _apply_pending(P, vecs, pending, False)
            pending = 0
        r = r_diag[k]
        if rolling:
            h, nnz, sig = rolling_row(k - Z.OMEGA_FL, x, u, p, idx, val)
            r += sig * sig
        else:
            h, nnz = measurement_row(k, x, u, p, idx, val)
            if Z.FY_PRIOR_FL <= k <= Z.FY_PRIOR_RR:
                _weigh_stiffness_column(k - Z.FY_PRIOR_FL, x, u, p, idx, val, nnz)
        if prior_row:
            i = (k - N_SENSOR_MEAS) % 4
            force = x[S.FY_FL + i] if k < Z.FX_PRIOR_FL else x[S.FX_FL + i]
            sig = prior_sigma(i, force - h, x, p, k >= 14)
            r += sig * sig
            if ALTERNATE_PRIORS:
                r *= 2.0  # applied every other step: same information per second
        if pseudo:
            r *= _interval_scale(p)
        # b = P h', with P as the pending rows leave it: P_stored + sum_j K_j T_j' - B_j K_j'
        _sparse_combination(P, idx, val, nnz, b, n)
        for j in range(pending):
            th = 0.0
            kh = 0.0
            for jj in range(nnz):
                th += val[jj] * vecs[_V_T + j, idx[jj]]
                kh += val[jj] * vecs[_V_K + j, idx[jj]]
            for c in range(n):
                b[c] += vecs[_V_K + j, c] * th - vecs[_V_B + j, c] * kh
        s = 0.0
        for jj in range(nnz):
            s += val[jj] * b[idx[jj]]
        nu = zk - h
        total = s + r
        if not total > 0.0:
            continue
        d2 = nu * nu / total
        st = STATUS_USED
        g = gate[k]
        if rolling:
            g = gate[Z.FX_PRIOR_FL]  # a prior's gate: down-weighted, never rejected
        if g > 0.0 and d2 > g:
            bump = 0.0
            if (not pseudo and Z.OMEGA_FL <= k <= Z.OMEGA_RR
                    and iwork[_I_REJ + k] >= WHEEL_SPEED_REJECTS_BEFORE_RESET):
                bump, c = _force_reset(k - Z.OMEGA_FL, nu, total, g, mats[0], p,
                                       iwork[_I_REJ + k])
            if bump > 0.0:
                # P += bump v v', v = e_Fx + c e_omega; b = P h' gains bump v (v h')
                i_f = S.FX_FL + k - Z.OMEGA_FL
                i_w = S.OMEGA_FL + k - Z.OMEGA_FL
                vh = 0.0
                for jj in range(nnz):
                    if idx[jj] == i_f:
                        vh += val[jj]
                    elif idx[jj] == i_w:
                        vh += c * val[jj]
                P[i_f, i_f] += bump
                P[i_f, i_w] += bump * c
                P[i_w, i_f] += bump * c
                P[i_w, i_w] += bump * c * c
                b[i_f] += bump * vh
                b[i_w] += bump * c * vh
                s += bump * vh * vh
                total = s + r
                d2 = nu * nu / total
                st = STATUS_FORCE_RESET
            elif pseudo:
                total = nu * nu / g
                r = total - s
                st = STATUS_DOWNWEIGHTED
            elif iwork[_I_REJ + k] < MAX_CONSECUTIVE_REJECTS:
                iwork[_I_REJ + k] += 1
                status[k] = STATUS_REJECTED
                continue
        iwork[_I_REJ + k] = 0
        status[k] = st
        if not pseudo and st != STATUS_FORCE_RESET:  # a reset's NIS sits on the gate by design
            nis += d2
            n_used += 1
        inv_total = 1.0 / total
        # Joseph form for a scalar row h with gain K (b = P h', total = h P h' + r):
        # (I - K h) P (I - K h)' + K r K' = P - K b' - b K' + total K K'
        #                                 = P + K (total K - b)' - b K'
        # With the exact gain T = total K - b is 0 and this is the short form; T is formed
        # from the gain as computed, so the gain's rounding error dK enters P only as
        # total dK dK' (second order), which is what the Joseph form buys over eq. (12)
        # held as (K, T = total K - b, b) and applied to P four rows at a time (one pass over
        # P per four rows instead of four passes)
        for c in range(n):
            kc = b[c] * inv_total
            x[c] += kc * nu
            vecs[_V_K + pending, c] = kc
            vecs[_V_T + pending, c] = total * kc - b[c]
            vecs[_V_B + pending, c] = b[c]
        pending += 1
    # the last group over whole rows, then P mirrored (exactly symmetric)
    _apply_pending(P, vecs, pending, False)
    _mirror_upper(P)
    _bound_diagonal(P, var_bounds)
    _clamp_state(x, p)
    return nis, n_used


# ----------------------------------------------------------------------------------------
# plain numpy twins (same arithmetic, no numba) for the benchmark's ratio


_PURE_CACHE: dict = {}


def _pure_python(fn):
    """A plain-Python copy of an njit function whose njit callees are plain Python too."""
    _cache = _PURE_CACHE
    if fn in _cache:
        return _cache[fn]
    src = fn.py_func
    shadow: dict = {}
    pure = types.FunctionType(src.__code__, shadow, src.__name__, src.__defaults__,
                              src.__closure__)
    _cache[fn] = pure
    for name, obj in src.__globals__.items():
        shadow[name] = _pure_python(obj) if isinstance(obj, CPUDispatcher) else obj
    return pure


def predict_numpy(x, P, u, p, q, dt, var_bounds):
    """Same as :func:`predict` with dense numpy matrix products; returns (x, P) new arrays."""
    n = x.shape[0]
    f_py = _pure_python(pm.f)
    jac_py = _pure_python(pm.jacobian)
    xdot = f_py(x, u, p)
    a = jac_py(x, u, p)
    x_new = x + xdot * dt
    fm = np.eye(n) + a * dt
    p_new = fm @ P @ fm.T + np.diag(q * dt)
    p_new = _bound_numpy(p_new, var_bounds)
    _pure_python(_clamp_state)(x_new, p)
    return x_new, p_new


def _condition_numpy(P, var_bounds):
    return _bound_numpy(0.5 * (P + P.T), var_bounds)


def _bound_numpy(P, var_bounds):
    for i in range(P.shape[0]):
        d = P[i, i]
        if d > var_bounds[1, i]:
            s = math.sqrt(var_bounds[1, i] / d)
            P[i, :] *= s
            P[:, i] *= s
        elif d < var_bounds[0, i]:
            P[i, i] = var_bounds[0, i]
    return P


def update_numpy(x, P, z, z_valid, u, p, r_diag, gate, var_bounds, reject_counts=None,
                 step=0, a_prev=None):
    """Same as :func:`update` with dense numpy products; returns (x, P, nis, n_used, status).

    ``step`` is the number of updates before this one (the priors alternate between axles);
    ``a_prev`` the process Jacobian of the last prediction (:func:`_force_reset`; None:
    none, as in a fresh workspace).
    """
    n = x.shape[0]
    x = x.copy()
    P = P.copy()
    row_py = _pure_python(measurement_row)
    sigma_py = _pure_python(prior_sigma)
    if reject_counts is None:
        reject_counts = np.zeros(N_MEAS, dtype=np.int64)
    idx = np.zeros(16, dtype=np.int64)
    val = np.zeros(16)
    status = np.zeros(N_MEAS, dtype=np.int64)
    nis = 0.0
    n_used = 0
    eye = np.eye(n)
    front_phase = step % 2 == 0
    for k in range(N_MEAS):
        rolling = (not z_valid[k] and Z.OMEGA_FL <= k <= Z.OMEGA_RR
                   and p[_ROLLING_SLIP_STD] > 0.0)
        if not (z_valid[k] or rolling):
            continue
        prior_row = k >= N_SENSOR_MEAS
        if prior_row and ALTERNATE_PRIORS and (((k - N_SENSOR_MEAS) % 4 < 2) != front_phase):
            continue
        if (k >= Z.FX_PRIOR_FL and z_valid[Z.OMEGA_FL + k - Z.FX_PRIOR_FL]
                and _pure_python(_wheel_speed_holds_fx)(k - Z.FX_PRIOR_FL, x, status)):
            continue
        pseudo = prior_row or rolling
        zk = 0.0 if pseudo else z[k]
        if math.isnan(zk):
            continue
        r = r_diag[k]
        if rolling:
            h, nnz, sig = _pure_python(rolling_row)(k - Z.OMEGA_FL, x, u, p, idx, val)
            r += sig * sig
        else:
            h, nnz = row_py(k, x, u, p, idx, val)
            if Z.FY_PRIOR_FL <= k <= Z.FY_PRIOR_RR:
                _pure_python(_weigh_stiffness_column)(k - Z.FY_PRIOR_FL, x, u, p, idx, val,
                                                      nnz)
        hrow = np.zeros(n)
        np.add.at(hrow, idx[:nnz], val[:nnz])
        if prior_row:
            i = (k - N_SENSOR_MEAS) % 4
            force = x[S.FY_FL + i] if k < Z.FX_PRIOR_FL else x[S.FX_FL + i]
            r += sigma_py(i, force - h, x, p, k >= 14) ** 2
            if ALTERNATE_PRIORS:
                r *= 2.0
        if pseudo:
            r *= _pure_python(_interval_scale)(p)
        b = P @ hrow
        s = float(hrow @ b)
        nu = zk - h
        total = s + r
        if not total > 0.0:
            continue
        d2 = nu * nu / total
        st = STATUS_USED
        g = gate[Z.FX_PRIOR_FL] if rolling else gate[k]
        if g > 0.0 and d2 > g:
            bump = 0.0
            if (not pseudo and Z.OMEGA_FL <= k <= Z.OMEGA_RR
                    and reject_counts[k] >= WHEEL_SPEED_REJECTS_BEFORE_RESET
                    and a_prev is not None):
                bump, c = _pure_python(_force_reset)(k - Z.OMEGA_FL, nu, total, g, a_prev,
                                                     p, reject_counts[k])
            if bump > 0.0:
                v = np.zeros(n)
                v[S.FX_FL + k - Z.OMEGA_FL] = 1.0
                v[S.OMEGA_FL + k - Z.OMEGA_FL] = c
                P = P + bump * np.outer(v, v)
                b = P @ hrow
                s = float(hrow @ b)
                total = s + r
                d2 = nu * nu / total
                st = STATUS_FORCE_RESET
            elif pseudo:
                total = nu * nu / g
                r = total - s
                st = STATUS_DOWNWEIGHTED
            elif reject_counts[k] < MAX_CONSECUTIVE_REJECTS:
                reject_counts[k] += 1
                status[k] = STATUS_REJECTED
                continue
        reject_counts[k] = 0
        status[k] = st
        if not pseudo and st != STATUS_FORCE_RESET:  # a reset's NIS sits on the gate by design
            nis += d2
            n_used += 1
        kg = b / total
        x = x + kg * nu
        ikh = eye - np.outer(kg, hrow)
        P = ikh @ P @ ikh.T + r * np.outer(kg, kg)  # Joseph form
    P = _condition_numpy(P, var_bounds)
    _pure_python(_clamp_state)(x, p)
    return x, P, nis, n_used, status


# ----------------------------------------------------------------------------------------
# configuration


SENSOR_SETS = ("paper", "standard")


def sensor_mask(sensors: str, columns_present) -> np.ndarray:
    """Rows of :class:`Z` the filter uses: bool (N_MEAS,).

    ``"paper"``: speed, yaw rate, ax, ay (the paper's set) plus the tire priors (lateral and
    longitudinal). ``"standard"``: adds the ABS wheel speeds and the roll and pitch rates,
    where the log has them. The tire priors are always on (with wheel speeds the longitudinal
    prior matters only where eq. (7) is silent: locked wheels). Only columns in
    ``columns_present`` count.
    """
    if sensors not in SENSOR_SETS:
        raise ValueError(f"sensors must be one of {SENSOR_SETS}, got {sensors!r}")
    present = set(columns_present)
    mask = np.zeros(N_MEAS, dtype=bool)
    for k in (Z.SPEED, Z.YAW_RATE, Z.AX, Z.AY):
        mask[k] = MEASUREMENT_COLUMNS[k] in present
    mask[Z.FY_PRIOR_FL:Z.FY_PRIOR_RR + 1] = True
    if sensors == "standard":
        for k in range(Z.OMEGA_FL, Z.PITCH_RATE + 1):
            mask[k] = MEASUREMENT_COLUMNS[k] in present
    mask[Z.FX_PRIOR_FL:Z.FX_PRIOR_RR + 1] = True
    return mask


def input_mask(sensors: str, columns_present) -> np.ndarray:
    """Inputs of :class:`U` the filter reads from the log (others are held at 0): bool.

    ``"paper"``: steer and brake torques; ``"standard"``: also the drive torques.
    """
    if sensors not in SENSOR_SETS:
        raise ValueError(f"sensors must be one of {SENSOR_SETS}, got {sensors!r}")
    present = set(columns_present)
    mask = np.array([c in present for c in pm.INPUT_COLUMNS])
    if sensors == "paper":
        mask[U.DRIVE_TORQUE_FL:U.DRIVE_TORQUE_RR + 1] = False
    return mask


def measurement_vector(frame, z_mask=None) -> np.ndarray:
    """(rows, N_MEAS) measurements from a log DataFrame; missing columns and priors are NaN."""
    out = np.full((len(frame), N_MEAS), np.nan)
    for k, col in enumerate(MEASUREMENT_COLUMNS):
        if col is not None and col in frame.columns:
            out[:, k] = frame[col].to_numpy(dtype=float)
    out[:, N_SENSOR_MEAS:] = 0.0
    return out


def input_vector(frame, u_mask=None) -> np.ndarray:
    """(rows, N_INPUTS) inputs from a log DataFrame; missing or masked-out inputs are 0.

    A NaN input (dropout) is replaced by the last valid value (0 before the first).
    """
    out = np.zeros((len(frame), N_INPUTS))
    for k, col in enumerate(pm.INPUT_COLUMNS):
        if col in frame.columns and (u_mask is None or u_mask[k]):
            v = frame[col].to_numpy(dtype=float).copy()
            bad = np.isnan(v)
            if bad.any():
                keep = np.where(~bad, np.arange(len(v)), 0)
                np.maximum.accumulate(keep, out=keep)
                v = np.where(bad & (np.arange(len(v)) == keep), 0.0, v[keep])
                v[np.isnan(v)] = 0.0
            out[:, k] = v
    return out


def _group(values: dict[str, float]) -> np.ndarray:
    """Per-state vector from group values keyed by state-name prefix."""
    out = np.empty(N_STATES)
    for i, name in enumerate(STATE_NAMES):
        key = name
        for w in WHEEL_NAMES:
            if name.endswith("_" + w):
                key = name[: -len(w) - 1]
        out[i] = values[key]
    return out


@dataclass(frozen=True)
class FilterTuning:
    """Noise levels, initial uncertainty and gates of the filter, with defaults.

    ``q`` holds continuous process-noise densities per state group (state unit^2 / s), ``p0``
    initial standard deviations, ``var_max`` largest standard deviations, ``r`` measurement
    standard deviations per :class:`Z` row (sensor rows; prior rows add to prior_sigma).
    ``q_omega_no_drive_torque`` replaces ``q['omega']`` when drive torques are not inputs
    (paper sensor set): the unknown torque then becomes process noise;
    ``q_roll_rate_with_gyro`` replaces ``q['roll_rate']`` when the roll rate is measured.
    ``var_min_fraction`` sets each variance's floor as a share of its ceiling. Gates are
    chi-square values of one normalised innovation squared: sensors, wheel speeds, tire
    priors (down-weighting).

    The defaults were tuned on the project's simulated logs (five maneuvers at friction 0.3,
    0.6 and 1.0, a perturbed car, one noise seed) and checked on a second seed; the sensor
    standard deviations in ``r`` are somewhat above the simulator's white noise to cover the
    model's own errors. Nothing was tuned on the reference logs.

    Later, checked on the project's own logs (72 runs) and on logs of an independent model
    (``validation/independent_model.py``): ``vy``'s process noise is small (1e-3) because the
    log format's ``ay`` is gravity-free, so ``vy' = ay - r vx`` is exact but for the sensors'
    noise and bias; the lateral accelerometer's bias prior is 0.03 m/s^2 (an automotive MEMS
    sensor's, and above the simulator's 0.02), since a too-confident bias prior then drifts
    ``vy`` in a long slide; the longitudinal one stays 0.01, as an offset there is one number
    with the road force (a grade) that the longitudinal balance learns. The cornering
    stiffness starts at the generic 14 /rad with a sigma of 4 (real tires: 12-25). The
    yaw-rate gyro's offset prior is 1e-3 rad/s (1e-4 until the steer's offset became a state,
    ``bias_steer``, 2 mrad): with the offsets not decaying (``tau_bias``) it takes an
    uncalibrated gyro's +-0.01 rad/s without a false event in the ten-minute benign drive,
    at a small price on the short maneuvers' sideslip (docs/usage.md, "Sensor offsets").
    """

    model: ModelTuning = field(default_factory=ModelTuning)
    q: dict = field(default_factory=lambda: {
        "vx": 1e-2, "vy": 1e-3, "yaw_rate": 1e-3,
        "heave": 1e-9, "heave_rate": 1e-2, "pitch": 1e-9, "pitch_rate": 3e-4,
        "roll": 1e-9, "roll_rate": 3e-2, "omega": 1.0, "radius": 1e-8,
        "fx": 1e4, "fx_rate": 3e8, "fy": 1e4, "fy_rate": 1e9,
        "bias_yaw_rate": 1e-12, "bias_ax": 1e-8, "bias_ay": 1e-8, "bias_roll_rate": 1e-12,
        "bias_pitch_rate": 1e-12, "cornering_stiffness": 0.01, "bias_steer": 1e-12,
    })
    q_omega_no_drive_torque: float = 400.0
    # With a roll-rate gyro its integral holds the roll angle better than the roll model,
    # whose equilibrium is off by the error of the mass, CG height and roll stiffness (5 %
    # mass: 5 % of the roll angle, 0.4 deg at 0.7 g); the model keeps only a slow pull.
    q_roll_rate_with_gyro: float = 0.3
    p0: dict = field(default_factory=lambda: {
        "vx": 0.5, "vy": 0.3, "yaw_rate": 0.02,
        "heave": 0.01, "heave_rate": 0.05, "pitch": 0.01, "pitch_rate": 0.05,
        "roll": 0.01, "roll_rate": 0.05, "omega": 1.0, "radius": 0.005,
        "fx": 500.0, "fx_rate": 2000.0, "fy": 500.0, "fy_rate": 2000.0,
        "bias_yaw_rate": 1e-3, "bias_ax": 0.01, "bias_ay": 0.03, "bias_roll_rate": 1e-4,
        "bias_pitch_rate": 1e-4, "cornering_stiffness": 4.0, "bias_steer": 0.002,
    })
    var_max: dict = field(default_factory=lambda: {
        "vx": 10.0, "vy": 10.0, "yaw_rate": 1.0,
        "heave": 0.1, "heave_rate": 1.0, "pitch": 0.1, "pitch_rate": 1.0,
        "roll": 0.1, "roll_rate": 1.0, "omega": 100.0, "radius": 0.02,
        "fx": 2e4, "fx_rate": 1e5, "fy": 2e4, "fy_rate": 1e5,
        "bias_yaw_rate": 0.01, "bias_ax": 0.5, "bias_ay": 0.5, "bias_roll_rate": 0.01,
        "bias_pitch_rate": 0.01, "cornering_stiffness": 6.0, "bias_steer": 0.02,
    })
    var_min_fraction: float = 1e-12
    r: tuple = (0.1, 0.01, 0.15, 0.15, 0.1, 0.1, 0.1, 0.1, 0.01, 0.01) + (0.0,) * 8
    gate_sensor: float = 40.0    # chi-square(1): a 6.3-sigma innovation; wide (model lags)
    gate_prior: float = 9.0      # 3 sigma: beyond it the prior is down-weighted
    gate_wheel_speed: float = 400.0  # 20 sigma: a locking wheel outruns the model, not a fault

    def q_vector(self, sensors: str = "standard", drive_torque_known: bool | None = None,
                 roll_rate_measured: bool | None = None):
        """(N,) process-noise densities.

        ``drive_torque_known`` and ``roll_rate_measured`` default to what the sensor set
        has (``"standard"``: both, where the log has them).
        """
        q = _group(self.q)
        if drive_torque_known is None:
            drive_torque_known = sensors == "standard"
        if roll_rate_measured is None:
            roll_rate_measured = sensors == "standard"
        if not drive_torque_known:
            q[S.OMEGA_FL:S.OMEGA_RR + 1] = self.q_omega_no_drive_torque
        if roll_rate_measured:
            q[S.ROLL_RATE] = self.q_roll_rate_with_gyro
        return q

    def r_vector(self) -> np.ndarray:
        """(N_MEAS,) measurement-noise variances."""
        return np.asarray(self.r, dtype=float) ** 2

    def gate_vector(self) -> np.ndarray:
        """(N_MEAS,) chi-square gates: sensors, wheel speeds (wider), priors."""
        g = np.full(N_MEAS, self.gate_sensor)
        g[Z.OMEGA_FL:Z.OMEGA_RR + 1] = self.gate_wheel_speed
        g[N_SENSOR_MEAS:] = self.gate_prior
        return g

    def var_bounds(self) -> np.ndarray:
        """(2, N) smallest and largest variance per state."""
        vmax = _group(self.var_max) ** 2
        return np.vstack([vmax * self.var_min_fraction, vmax])

    def p0_matrix(self) -> np.ndarray:
        return np.diag(_group(self.p0) ** 2)


def initial_state(first_sample, vehicle, tuning: FilterTuning | None = None,
                  p: np.ndarray | None = None):
    """Initial state and covariance from the first log sample (mapping or DataFrame row).

    vx from the speed, vy = 0, yaw rate measured, body at rest on its springs, wheel speeds
    measured (else vx / R), radius at its prior, forces from ax and ay split by static load.
    """
    tuning = tuning or FilterTuning()
    if p is None:
        p = pack_params(vehicle, tuning)

    def get(name, default=0.0):
        try:
            v = float(first_sample[name])
        except (KeyError, IndexError, TypeError, ValueError):
            return default
        return default if math.isnan(v) else v

    x = np.zeros(N_STATES)
    x[S.CORNERING_STIFFNESS] = p[pm.P.C_ALPHA]
    speed = get("speed")
    x[S.VX] = speed
    x[S.YAW_RATE] = get("yaw_rate")
    fz0 = p[pm.P.FZ0_FL:pm.P.FZ0_FL + 4]
    re = p[pm.P.EFFECTIVE_RADIUS]
    for i, w in enumerate(WHEEL_NAMES):
        if re > 0:
            rad = re
        else:
            rad = p[pm.P.UNLOADED_RADIUS] - p[pm.P.RADIUS_LOAD_FACTOR] * fz0[i] / p[
                pm.P.TIRE_STIFFNESS]
        x[S.RADIUS_FL + i] = rad
        x[S.OMEGA_FL + i] = get(f"omega_{w}", speed / rad)
        share = fz0[i] / fz0.sum()
        x[S.FX_FL + i] = p[pm.P.MASS] * get("ax") * share
        x[S.FY_FL + i] = p[pm.P.MASS] * get("ay") * share
    return x, tuning.p0_matrix()


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"}, **NO_REFCOUNT)
def state_update(x, P, j, z, r, var_bounds, ws):
    """Measurement update with the scalar pseudo-measurement ``x[j] = z`` of variance ``r``.

    Joseph form, as :func:`update` (``P + K T' - b K'``, ``b = P e_j``, ``T = (P_jj + r) K -
    b``), then P symmetrised exactly and its diagonal bounded. For what is known without a
    sensor: a car at rest neither yaws nor slides (the estimator's standstill update).

    Args:
        x, P: state and covariance (in place).
        j: index of the state measured (:class:`S`); z: its value; r: the variance of that
            value (> 0).
        var_bounds: (2, N) variance bounds; ws: workspace from :func:`make_workspace` (the
            first pending row's vectors are scratch here).
    """
    mats, vecs, iwork = ws
    n = x.shape[0]
    total = P[j, j] + r
    if not total > 0.0:
        return
    nu = z - x[j]
    # one pending row of update()'s Joseph form: its (K, T, b) in the workspace, applied to
    # the upper triangle, mirrored
    for c in range(n):
        b = P[c, j]
        kc = b / total
        vecs[_V_K, c] = kc
        vecs[_V_T, c] = total * kc - b
        vecs[_V_B, c] = b
    for c in range(n):
        x[c] += vecs[_V_K, c] * nu
    _apply_pending(P, vecs, 1, True)
    _mirror_upper(P)
    _bound_diagonal(P, var_bounds)


@njit(cache=True, error_model="numpy", fastmath={"arcp", "contract"})
def run_filter(x0, P0, t, u_seq, z_seq, z_valid, p, q, r_diag, gate, var_bounds, ws):
    """Filter a whole log: predict to each sample time, then update with its measurements.

    Args:
        x0, P0: initial state and covariance at ``t[0]`` (not modified).
        t: (T,) sample times; u_seq: (T, N_INPUTS); z_seq: (T, N_MEAS) (NaN = dropout).
        Others as for :func:`predict` and :func:`update`.

    Returns:
        (xs (T, N), variances (T, N), nis (T,), n_used (T,), status (T, N_MEAS)): the posterior
        state and the diagonal of P after each sample's update. Steps longer than 0.01 s are
        split into equal sub-steps. The steer is taken as logged: the tires' relaxation of it
        (``P.SLIP_STEER``, left NaN here) is the estimator kernel's (estimator.run_kernel).
    """
    n_t = t.shape[0]
    n = x0.shape[0]
    x = x0.copy()
    P = P0.copy()
    xs = np.empty((n_t, n))
    var = np.empty((n_t, n))
    nis = np.empty(n_t)
    n_used = np.empty(n_t, dtype=np.int64)
    status = np.zeros((n_t, N_MEAS), dtype=np.int64)
    st = np.zeros(N_MEAS, dtype=np.int64)
    for k in range(n_t):
        if k > 0:
            dt_total = t[k] - t[k - 1]
            n_sub = int(math.ceil(dt_total / 0.01 - 1e-9))
            if n_sub < 1:
                n_sub = 1
            dt = dt_total / n_sub
            for _ in range(n_sub):
                predict(x, P, u_seq[k - 1], p, q, dt, var_bounds, ws)
        nis[k], n_used[k] = update(x, P, z_seq[k], z_valid, u_seq[k], p, r_diag, gate,
                                   var_bounds, ws, st)
        for j in range(N_MEAS):
            status[k, j] = st[j]
        for j in range(n):
            xs[k, j] = x[j]
            var[k, j] = P[j, j]
    return xs, var, nis, n_used, status
