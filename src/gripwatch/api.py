"""File-level functions behind the command line, usable from Python as they are.

Each reads its inputs, calls the library (simulation, estimation, detection, report) and
writes its outputs atomically, so a run that fails half way leaves nothing that looks whole.
"""

from __future__ import annotations

import glob
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from gripwatch.model.params import Vehicle, load_vehicle

LOG_SUFFIXES = (".csv", ".parquet", ".pq", ".mf4", ".mdf")


def _vehicle(vehicle: Vehicle | str | Path | None) -> Vehicle:
    return vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)


class RunSummary(str):
    """The printable summary of a run (a ``str``), with ``failed``: how many of its logs or
    runs failed (a batch or a study goes on past them; the command line then exits 1)."""

    failed: int

    def __new__(cls, text: str, failed: int = 0) -> RunSummary:
        summary = super().__new__(cls, text)
        summary.failed = int(failed)
        return summary


def _check_table_suffix(path: Path) -> None:
    if path.suffix.lower() not in (".csv", ".parquet", ".pq"):
        raise ValueError(f"{path}: output must end in .csv or .parquet")


def _check_events_suffix(path: str | Path | None) -> None:
    if path is not None and Path(path).suffix.lower() not in (".jsonl", ".csv"):
        raise ValueError(f"{path}: an event log must end in .jsonl or .csv")


def simulate_to_file(out: str | Path, maneuver: str | None = None,
                     scenario: str | Path | None = None,
                     inputs: str | Path | None = None, mu: float = 0.8,
                     vehicle: Vehicle | str | Path | None = None, rate: float = 100.0,
                     dt: float = 0.001, seed: int = 0, noise: bool = True,
                     progress: bool = False, grade: float = 0.0) -> pd.DataFrame:
    """Simulate (a maneuver, a TOML scenario or a table of inputs) and write the log.

    ``grade``: the road's slope dz/dX (0.04: 4 % uphill at the start); a scenario file sets
    it in its ``[road]`` table instead.
    """
    from gripwatch.io import read_table, write_table
    from gripwatch.scenarios.road import Road
    from gripwatch.scenarios.user import load_scenario, scenario_from_table
    from gripwatch.simulation import simulate

    out = Path(out)
    _check_table_suffix(out)
    car = _vehicle(vehicle)
    options: dict[str, Any] = {}
    if scenario is not None:
        if grade != 0.0:
            raise ValueError("a scenario file sets the grade in its [road] table, not --grade")
        target: Any = load_scenario(scenario, vehicle=car)
    elif inputs is not None:
        target = scenario_from_table(read_table(inputs), road=Road.uniform(mu).with_grade(grade),
                                     name=Path(inputs).stem)
    elif maneuver is not None:
        target = maneuver
        if grade != 0.0:
            road = Road.split_mu(mu, 0.2) if maneuver == "split-brake" else Road.uniform(mu)
            options["road"] = road.with_grade(grade)
    else:
        raise ValueError("give a maneuver, a scenario file or an input table")
    frame = simulate(target, mu=mu, vehicle=car, rate=rate, dt=dt, seed=seed, noise=noise,
                     progress=progress, **options)
    write_table(frame, out)
    return frame


def expand_logs(patterns: Sequence[str | Path]) -> list[Path]:
    """Files named directly, every log in a named folder, or the matches of a glob."""
    found: list[Path] = []
    for pattern in patterns:
        path = Path(pattern)
        if path.is_dir():
            found.extend(sorted(p for p in path.iterdir() if p.suffix.lower() in LOG_SUFFIXES))
        elif path.exists():
            found.append(path)
        else:
            matches = sorted(Path(p) for p in glob.glob(str(pattern), recursive=True))
            if not matches:
                raise FileNotFoundError(f"no log matches {str(pattern)!r}")
            found.extend(matches)
    return found


def estimate_one(log_path: str | Path, out: str | Path, vehicle: Vehicle | str | Path | None = None,
                 sensors: str = "standard", metrics: str | Path | None = None,
                 events: str | Path | None = None, thresholds: str | Path | None = None,
                 mapping: str | Path | None = None) -> dict[str, Any]:
    """Estimate one log; write the estimate log (and metrics, events). Returns a summary.

    The outputs are written together once all are computed: if any cannot be, none is.
    """
    from gripwatch.estimation import estimate
    from gripwatch.io import atomic_outputs, check_outputs, read_log, write_json, write_table

    out = Path(out)
    _check_table_suffix(out)
    _check_events_suffix(events)
    if thresholds is not None and events is None:
        raise ValueError("thresholds are the detector's: give an event log (--events) too")
    check_outputs([out, events, metrics])  # before the work, not after it
    car = _vehicle(vehicle)
    log = read_log(log_path, mapping=mapping)
    result = estimate(log, car, sensors=sensors)
    summary: dict[str, Any] = {
        "log": str(log_path), "samples": len(log.frame), "sensors": sensors,
        "dropouts": int(sum(result.dropouts.values())),
        "seconds": round(float(result.info.get("total_seconds", float("nan"))), 3),
    }
    if result.info.get("mass_observable"):
        # what the longitudinal balance learnt of the car and the road (at the log's end)
        summary["vehicle"] = {"mass_kg": round(result.info["mass_final"], 1),
                              "mass_std_kg": round(float(result.frame["mass_std"].iloc[-1]), 1),
                              "drag_kg_per_m": round(result.info["drag_final"], 3),
                              "road_force_n": round(result.info["road_force_final"], 1)}
    # the sensors' offsets the filter ends with (value, one-sigma; SI units) and how long the
    # car stood still, where the yaw gyro's offset is read directly
    biases = result.info.get("sensor_biases") or {}
    if biases:
        summary["sensor_offsets"] = {name: [float(f"{v:.4g}"), float(f"{sd:.2g}")]
                                     for name, (v, sd) in biases.items()}
    if result.info.get("standstill_seconds"):
        summary["standstill_s"] = round(float(result.info["standstill_seconds"]), 2)
    if result.info.get("restarts"):
        summary["restarts"] = result.info["restarts"]
    if result.info.get("pauses"):
        summary["pauses"] = result.info["pauses"]
    by_column = {c: n for c, n in result.dropouts.items() if n}
    if by_column:
        summary["dropouts_by_column"] = by_column
    # what these sensors leave unobserved, beyond what no sensor set sees (the lateral split)
    summary["unobserved"] = [note for note in result.info.get("unobservable", [])[1:]
                             if not note.startswith("vehicle mass at constant speed")]
    detected = None
    if events is not None:
        detected = _detect(result.frame, thresholds, car)
        summary["events"] = len(detected)
    table: dict[str, Any] | None = None
    if log.has_truth:
        from gripwatch.estimation.metrics import estimation_metrics

        table = estimation_metrics(log.frame, result.frame, car)
        if detected is not None:
            try:
                table["events"] = _score(log.frame, detected, car)
            except ValueError as exc:  # the truth lacks a normal force or force column
                table["events"] = {"note": f"no event scores: {exc}"}
        summary["metrics"] = table
    elif metrics is not None:
        table = {"note": "the log has no true_ columns: no metrics"}
    with atomic_outputs([out, events, metrics]) as (out_tmp, events_tmp, metrics_tmp):
        write_table(result.frame, out_tmp)
        if events_tmp is not None:
            _write_events(detected, events_tmp)
        if metrics_tmp is not None:
            write_json(table, metrics_tmp)
    return summary


def _detect(frame, thresholds, car):
    from gripwatch.detection.detector import detect
    from gripwatch.detection.margins import static_wheel_loads
    from gripwatch.detection.thresholds import load_thresholds

    return detect(frame, load_thresholds(thresholds), static_loads=static_wheel_loads(car))


def _write_events(found, path):
    from gripwatch.io import write_events

    write_events(found, path)


def _score(log_frame, detected, car) -> dict:
    """Detected events against the truth's, by the fixed reference definition of the truth
    (``data/detection/truth.toml``), never by the detector's own tunable thresholds."""
    from gripwatch.detection.detector import score_events, true_events
    from gripwatch.detection.margins import static_wheel_loads

    truth = true_events(log_frame, static_loads=static_wheel_loads(car))
    return score_events(detected, truth)


def estimate_files(logs: Sequence[str | Path], out: str | Path, vehicle=None,
                   sensors: str = "standard", metrics=None, events=None, thresholds=None,
                   mapping=None, workers: int | None = None) -> str:
    """``gripwatch estimate``: one log, or a batch (a folder, glob or list) in parallel."""
    paths = expand_logs(logs)
    if len(paths) == 1 and Path(out).suffix:
        summary = estimate_one(paths[0], out, vehicle, sensors, metrics, events, thresholds,
                               mapping)
        return RunSummary(format_summary(summary))
    from gripwatch.study.batch import BATCH_FILE, estimate_batch

    if metrics is not None or events is not None:
        raise ValueError(
            f"{len(paths)} logs: a batch writes each log's events beside its estimate"
            f" (NAME.events.jsonl in {out}) and every log's metrics into {out}/{BATCH_FILE};"
            " --events and --metrics name the files of one log")
    return estimate_batch(paths, out_dir=Path(out), vehicle=vehicle, sensors=sensors,
                          thresholds=thresholds, mapping=mapping, workers=workers)


def format_summary(summary: dict[str, Any]) -> str:
    lines = [f"{summary['log']}: {summary['samples']} samples, sensors {summary['sensors']},"
             f" {summary['dropouts']} dropouts, {summary['seconds']} s"]
    if "vehicle" in summary:
        v = summary["vehicle"]
        lines.append(f"learnt at the end: mass {v['mass_kg']:.0f} +- {v['mass_std_kg']:.0f} kg,"
                     f" drag {v['drag_kg_per_m']:.2f} kg/m, road force {v['road_force_n']:.0f} N"
                     " (a grade's m g sin(theta), uphill positive)")
    if summary.get("sensor_offsets"):
        units = {"bias_ax": "m/s^2", "bias_ay": "m/s^2", "bias_steer": "rad"}
        parts = [f"{name.removeprefix('bias_')} {v:+.4g} +- {sd:.2g} {units.get(name, 'rad/s')}"
                 for name, (v, sd) in summary["sensor_offsets"].items()]
        lines.append("sensor offsets at the end: " + ", ".join(parts))
    if summary.get("standstill_s"):
        lines.append(f"at rest for {summary['standstill_s']:.1f} s (the yaw gyro's offset read"
                     " there)")
    if summary.get("dropouts_by_column"):
        worst = sorted(summary["dropouts_by_column"].items(), key=lambda kv: -kv[1])
        lines.append("dropouts by column: " + ", ".join(f"{c} {n}" for c, n in worst[:6])
                     + (" ..." if len(worst) > 6 else ""))
    if summary.get("pauses"):
        shown = ", ".join(f"{a:.6g}-{b:.6g} s" for a, b in summary["pauses"][:3])
        lines.append(f"no samples in {len(summary['pauses'])} pause(s): {shown}"
                     + (" ..." if len(summary["pauses"]) > 3 else ""))
    for note in summary.get("unobserved", []):
        lines.append(f"not observed with these sensors: {note}")
    if "restarts" in summary:
        first = summary["restarts"][0]
        lines.append(f"the filter restarted after {len(summary['restarts'])} gap(s) in the log "
                     f"(the first after t = {first:.6g} s)")
    if "events" in summary:
        lines.append(f"events: {summary['events']}")
    if "metrics" in summary:
        from gripwatch.estimation.metrics import format_metrics

        lines.append(format_metrics(summary["metrics"]))
    return "\n".join(lines)


def detect_file(estimate_path: str | Path, out: str | Path, thresholds=None, vehicle=None,
                log: str | Path | None = None, metrics: str | Path | None = None) -> str:
    """``gripwatch detect``: events of an estimate log; scored against a log's truth.

    The estimate log is checked (:func:`gripwatch.io.read_estimate`), and the log to score
    against must be the one it was estimated from. Outputs are written together once all
    are computed.
    """
    from gripwatch.detection.detector import format_scores
    from gripwatch.io import (
        atomic_outputs,
        check_outputs,
        check_same_samples,
        read_estimate,
        read_log,
        write_json,
    )

    if metrics is not None and log is None:
        raise ValueError("the scores need the sensor log with the truth: give --log too")
    _check_events_suffix(out)
    check_outputs([out, metrics])
    car = _vehicle(vehicle)
    frame = read_estimate(estimate_path)
    scores = None
    if log is not None:
        sensor_log = read_log(log)
        check_same_samples(sensor_log.frame, frame, log_source=str(log),
                           estimate_source=str(estimate_path))
    found = _detect(frame, thresholds, car)
    if log is not None:
        scores = _score(sensor_log.frame, found, car)
    with atomic_outputs([out, metrics]) as (out_tmp, metrics_tmp):
        _write_events(found, out_tmp)
        if metrics_tmp is not None:
            write_json(scores, metrics_tmp)
    text = f"wrote {out}: {len(found)} events"
    if scores is not None:
        text += "\n" + format_scores(scores)
    return text


def report_files(log_path: str | Path, estimate_path: str | Path, out: str | Path,
                 events: str | Path | None = None, vehicle=None) -> Path:
    """``gripwatch report``: one self-contained HTML file from a log and its estimate."""
    from gripwatch.detection.detector import event_from_record, true_events
    from gripwatch.detection.margins import static_wheel_loads
    from gripwatch.io import check_same_samples, read_estimate, read_events, read_log
    from gripwatch.report.html import write_report

    car = _vehicle(vehicle)
    log = read_log(log_path)
    est = read_estimate(estimate_path)
    check_same_samples(log.frame, est, log_source=str(log_path),
                       estimate_source=str(estimate_path))
    found = [event_from_record(e) for e in read_events(events)] if events else []
    metrics = None
    truth = None
    if log.has_truth:
        from gripwatch.estimation.metrics import estimation_metrics

        metrics = estimation_metrics(log.frame, est, car)
        truth = true_events(log.frame, static_loads=static_wheel_loads(car))
    return write_report(log.frame, est, found, out, metrics=metrics, vehicle_name=car.name,
                        true_events=truth, title=f"gripwatch report: {Path(log_path).name}")


def to_json(obj: Any) -> str:
    return json.dumps(obj, indent=2, default=str)
