"""How good an estimate is, against the ground truth of a simulated log.

:func:`estimation_metrics` compares an estimate log (the ``frame`` of
:func:`gripwatch.estimation.estimate`) with the ``true_`` columns of the sensor log it came
from and returns a JSON-ready dict; :func:`format_metrics` prints it as a table.

Error figures (``estimate - truth``), over the samples where the true speed is at least
``min_speed`` (slips and sideslip lose their meaning near standstill):

- ``vx``, ``vy`` (m/s), ``yaw_rate`` (rad/s, where the log has ``true_yaw_rate``),
  ``sideslip`` (rad, truth ``atan2(true_vy, true_vx)``), ``roll``, ``pitch`` (rad): RMSE
  and largest absolute error;
- per wheel ``omega_XX`` (rad/s), ``radius_XX`` (m), ``fx_XX``, ``fy_XX`` and ``fz_XX``
  (N, and in % of the static wheel load; a wheel's ``fy`` carries the axle's split, which
  the sensors do not see: judge the axles' below), ``mu_used_XX`` against the
  true friction in use ``hypot(true_fx, true_fy) / true_fz``, evaluated only where the true
  normal force is at least ``min_load_fraction`` (10 %) of the static wheel load: the ratio
  is ill-conditioned as Fz -> 0 (a wheel lifting off; its forces and load go to zero
  together), and a lift-off is judged by the normal forces themselves, which are evaluated
  everywhere;
- per axle ``fy_front``, ``fy_rear``: the axle's total lateral force (N, and in % of the
  static axle load; the split between the two wheels is not observable, see
  paper-notes.md).

Peak friction, per wheel (``peak_mu``): the evaluation window starts ``settle`` (1 s) after
the tire first uses ``utilization_start`` (60 %) of the road's friction (true ``|F| / Fz``
over ``true_mu``), and ends when the road's friction under that wheel changes (``true_mu``
moves by more than 0.02 from its value at the start) or at the end of the log. Over the
window: ``time_in_band`` (fraction of samples with ``|mu - true_mu| <= band``, band 0.1),
``coverage_2sigma`` (fraction with ``|mu - true_mu| <= 2 mu_std``), ``identified`` (fraction
flagged identified), the RMSE and the final values. A wheel that never reaches the start
utilization has ``window_s = 0`` and no figures (``None``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from gripwatch.model.params import static_wheel_loads
from gripwatch.wheels import WHEEL_NAMES


def _num(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _errors(err: np.ndarray, unit: str, scale: float | None = None) -> dict[str, Any]:
    err = np.asarray(err, dtype=float)
    err = err[np.isfinite(err)]
    if err.size == 0:
        return {"unit": unit, "rmse": None, "max": None, "n": 0}
    out: dict[str, Any] = {
        "unit": unit,
        "rmse": _num(np.sqrt(np.mean(err * err))),
        "max": _num(np.max(np.abs(err))),
        "n": int(err.size),
    }
    if scale:
        out["rmse_pct"] = _num(100.0 * out["rmse"] / scale)
        out["max_pct"] = _num(100.0 * out["max"] / scale)
    return out


def _peak_mu_window(t, true_mu, util, settle, start_util, change_tol):
    """(start, stop) sample indices of the peak-mu evaluation window, or None."""
    hit = np.flatnonzero(util >= start_util)
    if hit.size == 0:
        return None
    t_start = t[hit[0]] + settle
    start = int(np.searchsorted(t, t_start - 1e-12))
    if start >= len(t):
        return None
    ref = true_mu[start]
    changed = np.flatnonzero(np.abs(true_mu[start:] - ref) > change_tol)
    stop = start + int(changed[0]) if changed.size else len(t)
    return start, stop


def estimation_metrics(log_frame: pd.DataFrame, estimate_frame: pd.DataFrame, vehicle, *,
                       min_speed: float = 3.0, band: float = 0.1, settle: float = 1.0,
                       utilization_start: float = 0.6, change_tol: float = 0.02,
                       min_load_fraction: float = 0.1) -> dict[str, Any]:
    """Errors of an estimate against the truth of its log; see the module docstring.

    ``log_frame`` the sensor log with its ``true_`` columns, ``estimate_frame`` the estimate
    log of the same samples (same length and order), ``vehicle`` the vehicle whose static
    loads scale the force errors (normally the nominal one given to the estimator).
    """
    if len(log_frame) != len(estimate_frame):
        raise ValueError(f"log has {len(log_frame)} rows, estimate {len(estimate_frame)}")
    lf = log_frame.reset_index(drop=True)
    ef = estimate_frame.reset_index(drop=True)
    fz0 = static_wheel_loads(vehicle)
    if "true_vx" in lf:
        keep = lf["true_vx"].to_numpy(dtype=float) >= min_speed
    else:
        keep = np.ones(len(lf), dtype=bool)

    def err(est_col: str, true_values) -> np.ndarray:
        return (ef[est_col].to_numpy(dtype=float) - np.asarray(true_values, dtype=float))[keep]

    q: dict[str, Any] = {}
    for name, unit in (("vx", "m/s"), ("vy", "m/s"), ("yaw_rate", "rad/s"), ("roll", "rad"),
                       ("pitch", "rad")):
        if f"true_{name}" in lf and name in ef:
            q[name] = _errors(err(name, lf[f"true_{name}"]), unit)
    if {"true_vx", "true_vy"} <= set(lf.columns) and "sideslip" in ef:
        q["sideslip"] = _errors(err("sideslip", np.arctan2(lf["true_vy"], lf["true_vx"])),
                                "rad")
    for i, w in enumerate(WHEEL_NAMES):
        for name, unit, scale in (("omega", "rad/s", None), ("radius", "m", None),
                                  ("fx", "N", fz0[i]), ("fy", "N", fz0[i]),
                                  ("fz", "N", fz0[i])):
            col = f"{name}_{w}"
            if f"true_{col}" in lf and col in ef:
                q[col] = _errors(err(col, lf[f"true_{col}"]), unit, scale)
        tcols = [f"true_fx_{w}", f"true_fy_{w}", f"true_fz_{w}"]
        if set(tcols) <= set(lf.columns) and f"mu_used_{w}" in ef:
            true_fz = lf[tcols[2]].to_numpy(dtype=float)
            loaded = true_fz >= min_load_fraction * fz0[i]
            with np.errstate(divide="ignore", invalid="ignore"):
                used = np.hypot(lf[tcols[0]], lf[tcols[1]]).to_numpy() / true_fz
            used = np.where(loaded, used, np.nan)  # _errors drops the NaN samples
            q[f"mu_used_{w}"] = _errors(err(f"mu_used_{w}", used), "-")
    for axle, (a, b) in (("front", (0, 1)), ("rear", (2, 3))):
        wa, wb = WHEEL_NAMES[a], WHEEL_NAMES[b]
        cols = [f"true_fy_{wa}", f"true_fy_{wb}"]
        if set(cols) <= set(lf.columns) and {f"fy_{wa}", f"fy_{wb}"} <= set(ef.columns):
            est = ef[f"fy_{wa}"].to_numpy(dtype=float) + ef[f"fy_{wb}"].to_numpy(dtype=float)
            tru = lf[cols[0]].to_numpy(dtype=float) + lf[cols[1]].to_numpy(dtype=float)
            q[f"fy_{axle}"] = _errors((est - tru)[keep], "N", fz0[a] + fz0[b])

    peak: dict[str, Any] = {}
    t = lf["t"].to_numpy(dtype=float)
    for w in WHEEL_NAMES:
        need = [f"true_mu_{w}", f"true_fx_{w}", f"true_fy_{w}", f"true_fz_{w}"]
        if not set(need) <= set(lf.columns) or f"mu_{w}" not in ef:
            continue
        true_mu = lf[need[0]].to_numpy(dtype=float)
        fz = lf[need[3]].to_numpy(dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            util = np.hypot(lf[need[1]], lf[need[2]]).to_numpy() / (fz * true_mu)
        util = np.where(keep & np.isfinite(util), util, 0.0)
        window = _peak_mu_window(t, true_mu, util, settle, utilization_start, change_tol)
        mu = ef[f"mu_{w}"].to_numpy(dtype=float)
        sd = ef[f"mu_{w}_std"].to_numpy(dtype=float) if f"mu_{w}_std" in ef else None
        entry: dict[str, Any] = {"first_utilization_t": None, "window_s": 0.0,
                                 "time_in_band": None, "coverage_2sigma": None,
                                 "identified": None, "rmse": None,
                                 "final_mu": _num(mu[-1]) if len(mu) else None,
                                 "final_std": _num(sd[-1]) if sd is not None and len(sd)
                                 else None,
                                 "final_true_mu": _num(true_mu[-1]) if len(mu) else None}
        hit = np.flatnonzero(util >= utilization_start)
        if hit.size:
            entry["first_utilization_t"] = _num(t[hit[0]])
        if window is not None:
            a, b = window
            sel = slice(a, b)
            e = mu[sel] - true_mu[sel]
            entry["window_s"] = _num(t[b - 1] - t[a]) if b > a else 0.0
            entry["time_in_band"] = _num(np.mean(np.abs(e) <= band))
            entry["rmse"] = _num(np.sqrt(np.mean(e * e)))
            if sd is not None:
                entry["coverage_2sigma"] = _num(np.mean(np.abs(e) <= 2.0 * sd[sel]))
            flag = f"mu_identified_{w}"
            if flag in ef:
                entry["identified"] = _num(np.mean(ef[flag].to_numpy(dtype=float)[sel]))
        peak[w] = entry
    return {"samples": int(len(lf)), "samples_evaluated": int(keep.sum()),
            "min_speed": min_speed, "min_load_fraction": min_load_fraction,
            "quantities": q, "peak_mu": peak,
            "peak_mu_settings": {"band": band, "settle_s": settle,
                                 "utilization_start": utilization_start}}


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if v != 0.0 and (abs(v) >= 1e4 or abs(v) < 1e-3):
            return f"{v:.3g}"
        return f"{v:.{digits}g}"
    return str(v)


def metrics_rows(metrics: dict[str, Any]) -> tuple[list[list[str]], list[list[str]]]:
    """Table rows: (quantity rows, peak-mu rows), as strings."""
    qrows = [["quantity", "unit", "RMSE", "max", "RMSE %", "max %"]]
    for name, m in metrics["quantities"].items():
        qrows.append([name, m["unit"], _fmt(m["rmse"]), _fmt(m["max"]),
                      _fmt(m.get("rmse_pct")), _fmt(m.get("max_pct"))])
    prows = [["wheel", "window s", "in band", "2-sigma cover", "identified", "RMSE",
              "final mu", "final std", "true mu"]]
    for w, m in metrics["peak_mu"].items():
        prows.append([w, _fmt(m["window_s"], 3), _fmt(m["time_in_band"], 3),
                      _fmt(m["coverage_2sigma"], 3), _fmt(m["identified"], 3),
                      _fmt(m["rmse"], 3), _fmt(m["final_mu"], 3), _fmt(m["final_std"], 3),
                      _fmt(m["final_true_mu"], 3)])
    return qrows, prows


def format_metrics(metrics: dict[str, Any], rich: bool = False):
    """The metrics as a plain-text table (str), or as a ``rich`` renderable if ``rich``."""
    qrows, prows = metrics_rows(metrics)
    if rich:
        from rich.console import Group
        from rich.table import Table

        tables = []
        for title, rows in (("estimation errors", qrows), ("peak friction", prows)):
            table = Table(title=title)
            for h in rows[0]:
                table.add_column(h, justify="right" if h not in ("quantity", "wheel", "unit")
                                 else "left")
            for r in rows[1:]:
                table.add_row(*r)
            tables.append(table)
        return Group(*tables)
    out = []
    for rows in (qrows, prows):
        widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
        for k, r in enumerate(rows):
            out.append("  ".join(c.ljust(widths[j]) if j == 0 else c.rjust(widths[j])
                                 for j, c in enumerate(r)))
            if k == 0:
                out.append("  ".join("-" * wd for wd in widths))
        out.append("")
    return "\n".join(out).rstrip() + "\n"
