"""``gripwatch demo``: the paper's experiment end to end on the Table 1 car.

Three runs, each simulated on a "true" car that differs from the one the estimator is given
(mass +5 %, inertias +10 %, and a Magic Formula tire whose coefficients the estimator never
sees), with sensor noise and bias:

1. an ISO 3888-2 double lane change on a mu 0.8 road (the paper's Section 5 setting),
2. a slowly increasing steer on a mu 0.3 road (the tires saturate),
3. a J-turn on a mu 1.0 road that lifts the inner wheels.

Each is estimated, its events detected and scored against the truth, and written as a
sensor log, an estimate log, an event log, figures (PNG and SVG) and a self-contained HTML
report. The printed table gives the paper's headline, the peak friction estimated against
the true 0.8, and the events found.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gripwatch.model.params import load_vehicle, static_wheel_loads
from gripwatch.wheels import WHEEL_NAMES


@dataclass(frozen=True)
class DemoRun:
    name: str
    maneuver: str
    mu: float
    seed: int


SHORT = {"friction_limit": "friction", "wheel_lift": "lift", "rollover_risk": "rollover",
         "low_friction": "low-mu"}

RUNS = (
    DemoRun("lane-change-mu0.8", "lane-change", 0.8, 1),
    DemoRun("ramp-steer-mu0.3", "ramp-steer", 0.3, 2),
    DemoRun("j-turn-mu1.0", "j-turn", 1.0, 3),
)


def _peak_mu_summary(est, log) -> tuple[float, float, float]:
    """(final peak-mu estimate, its std, true mu): the best-identified wheel at the end."""
    last = est.iloc[-1]
    stds = np.array([last.get(f"mu_{w}_std", math.nan) for w in WHEEL_NAMES], dtype=float)
    mus = np.array([last.get(f"mu_{w}", math.nan) for w in WHEEL_NAMES], dtype=float)
    ok = np.isfinite(mus) & np.isfinite(stds)
    if not ok.any():
        return math.nan, math.nan, float(log["true_mu_fl"].iloc[-1])
    i = int(np.argmin(np.where(ok, stds, np.inf)))
    return float(mus[i]), float(stds[i]), float(log[f"true_mu_{WHEEL_NAMES[i]}"].iloc[-1])


COMPILE_WAIT = 300.0
"""s, longest wait for the second process's compile (25-34 s on a 2-core machine)."""


def compile_estimation() -> None:
    """Compile (or load from numba's disk cache) the estimator and the detector's kernels.

    Runs them once on a short synthetic log (straight driving, every column of the standard
    sensor set and of the truth), so it needs no simulator: :func:`run_demo` starts it in a
    second process that compiles these while the first compiles the simulator.
    """
    import pandas as pd

    from gripwatch.detection.detector import detect, true_events
    from gripwatch.estimation import estimate
    from gripwatch.estimation.metrics import estimation_metrics

    car = load_vehicle()
    n = 60
    speed, radius = 20.0, 0.3
    cols = {"t": np.arange(n) * 0.01, "steer": 0.0, "speed": speed, "yaw_rate": 0.0,
            "ax": 0.0, "ay": 0.0, "roll_rate": 0.0, "pitch_rate": 0.0,
            "true_vx": speed, "true_vy": 0.0, "true_roll": 0.0, "true_pitch": 0.0}
    loads = static_wheel_loads(car)
    for w, load in zip(WHEEL_NAMES, loads, strict=True):
        cols.update({f"omega_{w}": speed / radius, f"drive_torque_{w}": 0.0,
                     f"brake_torque_{w}": 0.0, f"true_omega_{w}": speed / radius,
                     f"true_radius_{w}": radius, f"true_fx_{w}": 0.0, f"true_fy_{w}": 0.0,
                     f"true_fz_{w}": load, f"true_mu_{w}": 0.8})
    log = pd.DataFrame({k: np.broadcast_to(v, n).astype(float) for k, v in cols.items()})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a 0.6 s log of a constant state, for the compiler
        est = estimate(log, car).frame
    detect(est)
    true_events(log)
    estimation_metrics(log, est, car)


def _compile_estimation_elsewhere() -> subprocess.Popen | None:
    """:func:`compile_estimation` in another process, where there is a core for it."""
    from gripwatch.study.pool import available_cores

    if available_cores() < 2:
        return None
    try:
        return subprocess.Popen(
            [sys.executable, "-c", "from gripwatch.demo import compile_estimation as c; c()"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        return None


def _render_figure(name: str, folder: Path, log, est, events, thresholds, truth) -> bytes:
    """One figure of a run as PNG and SVG; returns the PNG. The figures are most of the
    demo's time once the kernels are compiled, so :func:`run_demo` shares them out among
    worker processes."""
    import matplotlib.pyplot as plt

    from gripwatch.report.figures import make_figure, save_figure

    fig = make_figure(name, log, est, events, thresholds, truth)
    png, _ = save_figure(fig, folder / "figures" / name, formats=("png", "svg"))
    plt.close(fig)
    return png.read_bytes()


def _render_pool():
    """Two worker processes for :func:`_render_figure` where there are two cores, else None."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from gripwatch.study.pool import available_cores

    if available_cores() < 2:
        return None
    # spawn: a fresh interpreter, not a fork of one holding compiled code and BLAS threads
    return ProcessPoolExecutor(max_workers=2, mp_context=multiprocessing.get_context("spawn"))


def run_demo(out: str | Path = "demo-output", quiet: bool = False) -> str:
    """Run the demo into ``out``; returns the printed summary."""
    from gripwatch.detection.detector import detect, score_events, true_events
    from gripwatch.detection.thresholds import load_thresholds
    from gripwatch.estimation import estimate
    from gripwatch.estimation.metrics import estimation_metrics
    from gripwatch.io import write_events, write_json, write_table
    from gripwatch.report.figures import FIGURE_NAMES
    from gripwatch.report.html import write_report
    from gripwatch.simulation import perturbed_vehicle, simulate

    started = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    nominal = load_vehicle()
    truth_car = perturbed_vehicle(nominal)
    thresholds = load_thresholds()
    loads = static_wheel_loads(nominal)
    rows = []
    summary = {}
    # After an install most of the demo's first minute is numba compiling: the estimator
    # and detector compile in a second process while this one compiles and runs the
    # simulator, and this one then loads them from the disk cache.
    compiling = _compile_estimation_elsewhere()
    logs = []
    for run in RUNS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a J-turn may end in a rollover: the log says so
            logs.append(simulate(run.maneuver, mu=run.mu, vehicle=truth_car, seed=run.seed))
    if compiling is not None:
        # its failure or a hang costs only the time: this process compiles what is missing
        try:
            compiling.wait(timeout=COMPILE_WAIT)
        except subprocess.TimeoutExpired:
            compiling.kill()
    pool = _render_pool()
    rendering = []
    try:
        for run, log in zip(RUNS, logs, strict=True):
            folder = out / run.name
            folder.mkdir(exist_ok=True)
            result = estimate(log, nominal, sensors="standard")
            est = result.frame
            events = detect(est, thresholds, static_loads=loads)
            truth = true_events(log, static_loads=loads)  # the fixed definition of the truth
            scores = score_events(events, truth)
            metrics = estimation_metrics(log, est, nominal)
            metrics["events"] = scores
            write_table(log, folder / "log.csv")
            write_table(est, folder / "estimate.csv")
            write_events(events, folder / "events.jsonl")
            write_json(metrics, folder / "metrics.json")
            (folder / "figures").mkdir(exist_ok=True)
            job = (folder, log, est, events, thresholds, truth)
            if pool is None:
                figures = {name: _render_figure(name, *job) for name in FIGURE_NAMES}
            else:
                figures = {name: pool.submit(_render_figure, name, *job)
                           for name in FIGURE_NAMES}
            report = (log, est, events, folder / "report.html")
            report_options = dict(metrics=metrics, title=f"gripwatch demo: {run.name}",
                                  vehicle_name=nominal.name, thresholds=thresholds,
                                  true_events=truth, scores=scores)
            rendering.append((figures, report, report_options))
            mu_hat, mu_std, mu_true = _peak_mu_summary(est, log)
            kinds = sorted({e.kind for e in events})
            counts = ", ".join(f"{SHORT[k]} {sum(e.kind == k for e in events)}"
                               for k in kinds)
            totals = scores["total"]
            rows.append((run.name, mu_true, mu_hat, mu_std, counts or "none", totals))
            summary[run.name] = {"mu_true": mu_true, "mu_estimate": mu_hat, "mu_std": mu_std,
                                 "events": len(events), "kinds": kinds, "scores": totals}
        for figures, report, report_options in rendering:
            # a worker's failure is raised here; the report embeds the PNGs just written
            pngs = {name: fig if isinstance(fig, bytes) else fig.result()
                    for name, fig in figures.items()}
            write_report(*report, figures=pngs, **report_options)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    elapsed = time.perf_counter() - started
    write_json(summary, out / "summary.json")
    lines = [f"gripwatch demo: Table 1 car; the estimator has the nominal car, the truth is"
             f" 5 % heavier with 10 % more inertia and its own Magic Formula tire; in {out}/",
             "",
             f"{'run':<19} {'true mu':>7}  {'peak mu (+-2 sigma)':>19}  {'events found':<34}"
             f" true episodes: detected/missed, false alarms"]
    for name, mu_true, mu_hat, mu_std, counts, totals in rows:
        est_text = "not identified" if not math.isfinite(mu_hat) else (
            f"{mu_hat:.2f} +- {2 * mu_std:.2f}")
        lines.append(f"{name:<19} {mu_true:>7.2f}  {est_text:>19}  {counts:<34}"
                     f" {totals['true']}: {totals['detected']}/{totals['missed']},"
                     f" {totals['false_alarms']}")
    lines.append("")
    lines.append(f"reports: {', '.join(str(out / r.name / 'report.html') for r in RUNS)}")
    lines.append(f"done in {elapsed:.1f} s")
    return "\n".join(lines)
