"""Local observability of the EKF's states for a chosen sensor set, along a trajectory.

Measure: the filter's posterior-to-prior variance ratio. Two covariance recursions run along
the trajectory with the filter's own linearisation (``F = I + A dt``, ``H`` the sensor rows):
one with the measurement updates (Joseph form, as the filter), one without (the prior: what
the process model alone knows). For a state, or a linear combination ``d' x`` of states (such as
the left/right split of an axle's longitudinal force), the ratio
``d' P_post d / d' P_prior d``, averaged over the second half of the trajectory, says how much
the sensors teach: near 0 the direction is well observed, near 1 the sensors see nothing of it
(the classical rank test of the stacked ``H, H F, H F^2 ...`` answers only yes/no; the ratio
also grades "weakly observable" and accounts for the process noise, which is what limits an
estimate in practice).

Departure from the textbook Gramian: the ratio depends on the filter's noise levels (Q, R,
P0), which is intended -- it reports what *this* filter can resolve. The ratio is relative:
a direction whose prior variance grows without bound (an integrated random walk) can show a
small ratio and still a large posterior; read ``posterior_std`` (absolute, in the state's
unit) beside it. The tire-prior
pseudo-measurements are left out by default, so the report says what the sensors alone reveal;
``include_priors=True`` shows what the filter gets with them (and with the rolling
pseudo-measurement of each wheel whose speed is not measured).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gripwatch.estimation import ekf
from gripwatch.estimation import process_model as pm
from gripwatch.estimation.process_model import N_SENSOR_MEAS, N_STATES, S
from gripwatch.wheels import WHEEL_NAMES

OBSERVABLE_BELOW = 0.1
"""Ratio below which a direction is reported observable ("yes")."""
WEAK_BELOW = 0.6
"""Ratio below which it is reported weakly observable ("weak"); above: "no"."""


def _unit(*pairs: tuple[int, float]) -> np.ndarray:
    d = np.zeros(N_STATES)
    for i, w in pairs:
        d[int(i)] = w
    return d


def default_directions() -> dict[str, np.ndarray]:
    """Named state combinations worth reporting besides the single states."""
    return {
        "fx_split_front (fl-fr)": _unit((S.FX_FL, 1.0), (S.FX_FR, -1.0)),
        "fx_split_rear (rl-rr)": _unit((S.FX_RL, 1.0), (S.FX_RR, -1.0)),
        "fx_front_minus_rear": _unit((S.FX_FL, 1.0), (S.FX_FR, 1.0), (S.FX_RL, -1.0),
                                     (S.FX_RR, -1.0)),
        "fx_sum": _unit((S.FX_FL, 1.0), (S.FX_FR, 1.0), (S.FX_RL, 1.0), (S.FX_RR, 1.0)),
        "fy_split_front (fl-fr)": _unit((S.FY_FL, 1.0), (S.FY_FR, -1.0)),
        "fy_split_rear (rl-rr)": _unit((S.FY_RL, 1.0), (S.FY_RR, -1.0)),
        "fy_front_axle": _unit((S.FY_FL, 1.0), (S.FY_FR, 1.0)),
        "fy_rear_axle": _unit((S.FY_RL, 1.0), (S.FY_RR, 1.0)),
        "fy_sum": _unit((S.FY_FL, 1.0), (S.FY_FR, 1.0), (S.FY_RL, 1.0), (S.FY_RR, 1.0)),
    }


def _classify(ratio: float) -> str:
    if ratio < OBSERVABLE_BELOW:
        return "yes"
    if ratio < WEAK_BELOW:
        return "weak"
    return "no"


def observability_report(vehicle, sensors: str, x_trajectory, u_trajectory, dt: float = 0.01,
                         *, tuning: ekf.FilterTuning | None = None, columns_present=None,
                         include_priors: bool = False, directions=None,
                         stride: int = 1) -> pd.DataFrame:
    """Which states (and named combinations) the sensor set leaves weakly observable.

    Args:
        vehicle: the nominal ``Vehicle`` (the filter's parameters).
        sensors: ``"paper"`` or ``"standard"``.
        x_trajectory: (T, N_STATES) states along the log (the filter's estimates, or a truth).
        u_trajectory: (T, N_INPUTS) inputs.
        dt: sample step of the trajectory, s.
        tuning: filter tuning (Q, R, P0); default ``FilterTuning()``.
        columns_present: log columns; default: every sensor column.
        include_priors: also apply the tire-prior pseudo-measurements (and the rolling one of
            each wheel whose speed is not measured).
        directions: {name: (N_STATES,) vector} to report besides the states; default
            :func:`default_directions`.
        stride: use every stride-th sample (the step becomes stride * dt).

    Returns:
        DataFrame with columns ``quantity``, ``measure`` (posterior / prior variance, averaged
        over the second half), ``observable`` ("yes" / "weak" / "no") and ``posterior_std``
        (the filter's one-sigma, in the state's unit, same average).
    """
    tuning = tuning or ekf.FilterTuning()
    p = pm.pack_params(vehicle, tuning)
    if columns_present is None:
        columns_present = [c for c in pm.MEASUREMENT_COLUMNS if c] + list(pm.INPUT_COLUMNS)
    z_valid = ekf.sensor_mask(sensors, columns_present)
    if not include_priors:
        z_valid[N_SENSOR_MEAS:] = False
    u_mask = ekf.input_mask(sensors, columns_present)
    rows = np.flatnonzero(z_valid)
    # with the priors: the rolling pseudo-measurement of each wheel without a speed sensor
    rolling = [] if not include_priors or p[pm.P.ROLLING_SLIP_STD] <= 0.0 else [
        j for j in range(pm.Z.OMEGA_FL, pm.Z.OMEGA_RR + 1) if not z_valid[j]]
    idx = np.zeros(16, dtype=np.int64)
    val = np.zeros(16)
    xs = np.asarray(x_trajectory, dtype=float)[::stride]
    us = np.asarray(u_trajectory, dtype=float)[::stride] * u_mask
    step = dt * stride
    q = tuning.q_vector(sensors) * step
    r_diag = tuning.r_vector()
    P_post = tuning.p0_matrix()
    P_prior = P_post.copy()
    directions = default_directions() if directions is None else directions
    names = list(pm.STATE_NAMES) + list(directions)
    dmat = np.vstack([np.eye(N_STATES)] + [np.asarray(v, float)[None, :]
                                           for v in directions.values()])
    n_t = xs.shape[0]
    acc = np.zeros(len(names))
    acc_var = np.zeros(len(names))
    n_acc = 0
    eye = np.eye(N_STATES)
    for k in range(n_t):
        x = xs[k]
        u = us[k]
        if k > 0:
            fm = eye + pm.jacobian(xs[k - 1], us[k - 1], p) * step
            P_post = fm @ P_post @ fm.T + np.diag(q)
            P_prior = fm @ P_prior @ fm.T + np.diag(q)
        hm = pm.measurement_jacobian(x, u, p)
        for j in [*rows, *rolling]:
            h = hm[j]
            r = r_diag[j]
            if j >= N_SENSOR_MEAS:
                i = (j - N_SENSOR_MEAS) % 4
                force = pm.prior_force(j, x, u, p)
                r = r + pm.prior_sigma(i, force, x, p, j >= N_SENSOR_MEAS + 4) ** 2
            elif j in rolling:
                _, nnz, sig = pm.rolling_row(j - pm.Z.OMEGA_FL, x, u, p, idx, val)
                h = np.zeros(N_STATES)
                np.add.at(h, idx[:nnz], val[:nnz])
                r = r + sig * sig
            b = P_post @ h
            s = h @ b + r
            kg = b / s
            ikh = eye - np.outer(kg, h)
            P_post = ikh @ P_post @ ikh.T + r * np.outer(kg, kg)
        P_post = 0.5 * (P_post + P_post.T)
        P_prior = 0.5 * (P_prior + P_prior.T)
        if k >= n_t // 2:
            post = np.einsum("ij,jk,ik->i", dmat, P_post, dmat)
            prior = np.einsum("ij,jk,ik->i", dmat, P_prior, dmat)
            acc += post / np.maximum(prior, 1e-300)
            acc_var += post
            n_acc += 1
    ratio = acc / max(n_acc, 1)
    return pd.DataFrame({
        "quantity": names,
        "measure": ratio,
        "observable": [_classify(v) for v in ratio],
        "posterior_std": np.sqrt(acc_var / max(n_acc, 1)),
    })


def state_from_truth(frame: pd.DataFrame, vehicle=None) -> np.ndarray:
    """A (T, N_STATES) trajectory from a simulated log's ``true_`` columns.

    Rates are numerical derivatives; heave is not in the log (0); force derivatives are
    numerical derivatives; offsets 0. Useful for :func:`observability_report` on a simulated
    log, where the truth is the natural linearisation point.
    """
    t = frame["t"].to_numpy(dtype=float)
    x = np.zeros((len(frame), N_STATES))

    def col(name):
        return frame[name].to_numpy(dtype=float)

    def deriv(v):
        return np.gradient(v, t) if len(t) > 1 else np.zeros_like(v)

    x[:, S.VX] = col("true_vx")
    x[:, S.VY] = col("true_vy")
    x[:, S.YAW_RATE] = col("yaw_rate") if "true_yaw_rate" not in frame else col("true_yaw_rate")
    x[:, S.PITCH] = col("true_pitch")
    x[:, S.PITCH_RATE] = deriv(x[:, S.PITCH])
    x[:, S.ROLL] = col("true_roll")
    x[:, S.ROLL_RATE] = deriv(x[:, S.ROLL])
    for i, w in enumerate(WHEEL_NAMES):
        x[:, S.OMEGA_FL + i] = col(f"true_omega_{w}")
        x[:, S.RADIUS_FL + i] = col(f"true_radius_{w}")
        x[:, S.FX_FL + i] = col(f"true_fx_{w}")
        x[:, S.FX_RATE_FL + i] = deriv(x[:, S.FX_FL + i])
        x[:, S.FY_FL + i] = col(f"true_fy_{w}")
        x[:, S.FY_RATE_FL + i] = deriv(x[:, S.FY_FL + i])
    return x
