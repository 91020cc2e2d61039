"""Monte Carlo robustness studies: simulate, estimate, detect and score, run after run.

:func:`run_study` reads a study file (:mod:`gripwatch.study.spec`), plans every run up
front, runs them in chunks on an executor (:mod:`gripwatch.study.pool`), checkpoints each
chunk, and finally writes one table ``results.parquet`` (a row per run: its inputs and
every metric), the summary figures and ``summary.txt``.

One run: the *true* car is the nominal car with the sampled factors applied (masses
together, inertias, CG height; the tire through the Magic Formula scaling factors LKY and
LKX of its .tir file), the sensor errors are the default :class:`~gripwatch.sensors.SensorNoise`
with its white-noise and bias sigmas scaled by their factors; the maneuver is simulated on
the true car, the estimator gets the *nominal* car, the detector's events are scored
against the true events of the log (true car's static loads), and
:func:`~gripwatch.estimation.metrics.estimation_metrics` gives the errors.

Reproducibility: the factors and the noise seed of draw ``d`` (the index of (maneuver, mu,
sample) in the grid) come from ``SeedSequence(seed).spawn(n_draws)[d]``, computed in the
caller before anything is submitted, so a table depends on the study file alone, not on
the number of workers, the executor or the order in which chunks finish. Within a draw
each uncertain quantity has its own child sequence (in the fixed order of
``UNCERTAIN_PARAMETERS``): adding a distribution to a study does not change the draws of
the others. Runs that differ only in their sensor set share their draw.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from gripwatch.study.pool import ChunkRun, open_executor, read_chunks, run_checkpointed
from gripwatch.study.spec import UNCERTAIN_PARAMETERS, Study, load_study

RESULTS_FILE = "results.parquet"
MANIFEST_FILE = "study.json"
SUMMARY_FILE = "summary.txt"
CHUNK_DIR = "chunks"

INPUT_COLUMNS = ("run", "chunk", "maneuver", "mu", "sensors", "sample", "study_seed",
                 "noise_seed", *(f"factor.{k}" for k in UNCERTAIN_PARAMETERS))
OUTCOME_COLUMNS = ("duration", "samples", "rolled_over_at", "estimate_finite")
_STATE_COLUMNS = ("vx", "vy", "yaw_rate", "roll", "pitch")
TRAILING_COLUMNS = ("error", "warnings", "seconds", "seconds_cpu", "seconds_simulate",
                    "seconds_estimate", "seconds_detect")
"""Timing columns all start with ``seconds``: everything else is reproducible exactly."""

_NOISE_FIELDS = ("speed", "yaw_rate", "accel", "body_rate", "wheel_speed", "steer")
_BIAS_FIELDS = ("yaw_rate_bias", "accel_bias", "body_rate_bias", "steer_bias",
                "torque_relative")


@dataclass(frozen=True)
class RunSpec:
    """One planned run: where it sits in the grid, its factors and its noise seed."""

    run: int
    maneuver: str
    mu: float
    sample: int
    noise_seed: int
    factors: dict[str, float] = field(default_factory=dict)
    sensors: str = "standard"


@dataclass(frozen=True)
class RunContext:
    """What every run of a study needs, sent with each chunk (small and picklable)."""

    study: Study
    vehicle_data: dict[str, Any]  # the nominal car as TOML-shaped dicts (see vehicle_of)
    thresholds: Any  # detection Thresholds
    tire_text: str  # the nominal tire's .tir file, written out on the worker

    @property
    def vehicle(self):
        return vehicle_of(self.vehicle_data)


_VEHICLES: dict[str, Any] = {}


def vehicle_of(data: dict[str, Any]):
    """The Vehicle of ``to_dict`` data, rebuilt once per process.

    Vehicles travel to workers as plain dicts (a Vehicle holds a mappingproxy, which does
    not pickle). The tire file is left out: the worker may be another machine, and the
    nominal car's tire is never used (the true car gets its own copy of the .tir text).
    """
    key = json.dumps(data, sort_keys=True, default=str)
    car = _VEHICLES.get(key)
    if car is None:
        from gripwatch.model.params import from_dict

        data = json.loads(key)
        data["tire"].pop("property_file", None)
        car = _VEHICLES[key] = from_dict(data)
    return car


def plan_runs(study: Study) -> list[RunSpec]:
    """Every run of ``study`` in order: maneuver, mu, sensor set, Monte Carlo sample.

    The random draws belong to (maneuver, mu, sample): runs that differ only in their
    sensor set share the true car and the noise seed (a paired comparison of the sets).
    """
    n_draws = len(study.maneuvers) * len(study.mu) * study.runs
    draws = [_draw(study, seq) for seq in np.random.SeedSequence(study.seed).spawn(n_draws)]
    runs: list[RunSpec] = []
    for a, maneuver in enumerate(study.maneuvers):
        for b, mu in enumerate(study.mu):
            for sensors in study.sensors:
                for sample in range(study.runs):
                    factors, noise_seed = draws[(a * len(study.mu) + b) * study.runs + sample]
                    runs.append(RunSpec(len(runs), maneuver, float(mu), sample, noise_seed,
                                        dict(factors), sensors))
    return runs


def _draw(study: Study, seq: np.random.SeedSequence) -> tuple[dict[str, float], int]:
    """The factors and the noise seed of one draw (``seq`` is spawned from once only:
    a SeedSequence's children depend on how many it has already spawned)."""
    param_seq, noise_seq = seq.spawn(2)
    factors = {}
    for key, key_seq in zip(UNCERTAIN_PARAMETERS, param_seq.spawn(len(UNCERTAIN_PARAMETERS)),
                            strict=True):
        dist = study.uncertainty.get(key)
        factors[key] = 1.0 if dist is None else dist.sample(np.random.default_rng(key_seq))
    return factors, int(noise_seq.generate_state(1, np.uint32)[0])


def chunks_of(runs: list[RunSpec], size: int) -> list[list[RunSpec]]:
    return [runs[k:k + size] for k in range(0, len(runs), size)]


# --- one run (on a worker) -----------------------------------------------------------------

_SCALING_LINE = re.compile(r"^(\s*{key}\s*=\s*)([-+0-9.eE]+)(.*)$", re.IGNORECASE)


def scaled_tire_text(text: str, factors: dict[str, float]) -> str:
    """The .tir text with its scaling factors multiplied (``{"LKY": 0.9, ...}``).

    A factor missing from the file (its default is 1) is added to [SCALING_COEFFICIENTS].
    """
    lines = text.splitlines()
    for key, factor in factors.items():
        pattern = re.compile(_SCALING_LINE.pattern.format(key=key), re.IGNORECASE)
        for n, line in enumerate(lines):
            m = pattern.match(line)
            if m:
                lines[n] = f"{m.group(1)}{float(m.group(2)) * factor!r}{m.group(3)}"
                break
        else:
            head = next((n for n, line in enumerate(lines)
                         if line.strip().upper() == "[SCALING_COEFFICIENTS]"), None)
            if head is None:
                lines += ["[SCALING_COEFFICIENTS]"]
                head = len(lines) - 1
            lines.insert(head + 1, f"{key} = {factor!r}")
    return "\n".join(lines) + "\n"


def truth_vehicle(nominal, factors: dict[str, float], tire_file: Path):
    """The true car of a run: the nominal car with the sampled factors applied."""
    m, g, i = nominal.mass, nominal.geometry, nominal.inertia
    fm = factors["mass"]
    fi = factors["inertia"]
    return nominal.replace(
        mass={"total": m.total * fm, "sprung": m.sprung * fm,
              "unsprung_front": m.unsprung_front * fm, "unsprung_rear": m.unsprung_rear * fm},
        inertia={"yaw": i.yaw * fi * factors["yaw_inertia"],
                 "pitch": i.pitch * fi * factors["pitch_inertia"],
                 "roll": i.roll * fi * factors["roll_inertia"]},
        geometry={"cg_height_front": g.cg_height_front * factors["cg_height"],
                  "cg_height_rear": g.cg_height_rear * factors["cg_height"]},
        tire={"property_file": str(tire_file)},
    )


def sensor_noise(factors: dict[str, float]):
    """The default sensor errors with white noise and biases scaled by their factors."""
    from gripwatch.sensors import SensorNoise

    base = SensorNoise()
    values = {k: getattr(base, k) * factors["sensor_noise"] for k in _NOISE_FIELDS}
    values |= {k: getattr(base, k) * factors["sensor_bias"] for k in _BIAS_FIELDS}
    return SensorNoise(**values)


def flatten(prefix: str, obj: Any, out: dict[str, float]) -> None:
    """Numeric leaves of a nested dict as ``prefix.a.b`` floats (None -> NaN; lists skipped)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            flatten(f"{prefix}.{k}", v, out)
    elif obj is None:
        out[prefix] = math.nan
    elif isinstance(obj, (bool, np.bool_)):
        out[prefix] = float(obj)
    elif isinstance(obj, (int, float, np.integer, np.floating)):
        out[prefix] = float(obj)


def _event_scores(scores: dict) -> dict[str, float]:
    out: dict[str, float] = {}
    for kind, s in scores["by_kind"].items():
        flatten(f"events.{kind}", {k: v for k, v in s.items() if k != "lead_times"}, out)
    flatten("events.total", scores["total"], out)
    return out


def float_columns(frame: pd.DataFrame) -> dict[str, np.ndarray]:
    """The numeric columns of a frame as arrays, in one conversion (the detector takes a
    mapping too; per-column Series access costs more than the detection itself)."""
    numeric = frame.select_dtypes(include=["number", "bool"])
    values = numeric.to_numpy(dtype=np.float64)
    return {str(c): values[:, j] for j, c in enumerate(numeric.columns)}


def _tire_file() -> Path:
    """A fresh temporary .tir path (the caller deletes it; no folder is left behind)."""
    fd, name = tempfile.mkstemp(prefix="gripwatch-tire-", suffix=".tir")
    os.close(fd)
    return Path(name)


def run_one(ctx: RunContext, spec: RunSpec) -> dict[str, Any]:
    """Simulate, estimate, detect and score one run; never raises (errors become a row)."""
    from gripwatch.detection.detector import detect, score_events, true_events
    from gripwatch.detection.margins import static_wheel_loads
    from gripwatch.estimation import estimate, estimation_metrics
    from gripwatch.simulation import simulate

    study = ctx.study
    nominal = ctx.vehicle
    row: dict[str, Any] = {
        "run": spec.run, "chunk": spec.run // study.chunk_size, "maneuver": spec.maneuver,
        "mu": spec.mu, "sensors": spec.sensors, "sample": spec.sample, "study_seed": study.seed,
        "noise_seed": spec.noise_seed,
    }
    row |= {f"factor.{k}": float(v) for k, v in spec.factors.items()}
    row |= {"duration": math.nan, "samples": 0, "rolled_over_at": math.nan,
            "estimate_finite": math.nan, "error": "", "warnings": ""}
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    tire_file = _tire_file()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            tire_file.write_text(scaled_tire_text(ctx.tire_text, {
                "LKY": spec.factors["cornering_stiffness"],
                "LKX": spec.factors["longitudinal_stiffness"]}))
            truth = truth_vehicle(nominal, spec.factors, tire_file)
            log = simulate(spec.maneuver, mu=spec.mu, vehicle=truth, rate=study.rate,
                           seed=spec.noise_seed, noise=sensor_noise(spec.factors),
                           dt=study.dt, **study.maneuver_options.get(spec.maneuver, {}))
            t1 = time.perf_counter()
            row["duration"] = float(log["t"].iloc[-1] - log["t"].iloc[0]) if len(log) else 0.0
            row["samples"] = len(log)
            rolled = log.attrs.get("rolled_over_at")
            row["rolled_over_at"] = math.nan if rolled is None else float(rolled)
            result = estimate(log, nominal, sensors=spec.sensors)
            t2 = time.perf_counter()
            states = result.frame[[c for c in _STATE_COLUMNS if c in result.frame]]
            row["estimate_finite"] = float(np.isfinite(states.to_numpy(dtype=float)).all())
            detected = detect(float_columns(result.frame), ctx.thresholds,
                              static_loads=static_wheel_loads(nominal))
            truth_events = true_events(float_columns(log),
                                       static_loads=static_wheel_loads(truth))
            row |= _event_scores(score_events(detected, truth_events, study.tolerance))
            metrics: dict[str, float] = {}
            flatten("metrics", estimation_metrics(log, result.frame, nominal), metrics)
            row |= metrics
            t3 = time.perf_counter()
            row |= {"seconds_simulate": t1 - t0, "seconds_estimate": t2 - t1,
                    "seconds_detect": t3 - t2}
        except Exception as exc:  # recorded, and the study goes on
            row["error"] = f"{type(exc).__name__}: {exc}"
        finally:
            tire_file.unlink(missing_ok=True)
    row["warnings"] = "; ".join(sorted({str(w.message) for w in caught}))
    row["seconds"] = time.perf_counter() - t0
    row["seconds_cpu"] = time.process_time() - cpu0  # below "seconds" when the CPU is shared
    return row


def run_chunk(ctx: RunContext, specs: list[RunSpec]) -> list[dict[str, Any]]:
    """The rows of one chunk of runs (the task a worker executes)."""
    return [run_one(ctx, spec) for spec in specs]


# --- the study (in the caller) -------------------------------------------------------------


def order_columns(frame: pd.DataFrame) -> pd.DataFrame:
    """Inputs first, then outcomes, metrics (sorted), errors and timings."""
    fixed = [c for c in INPUT_COLUMNS + OUTCOME_COLUMNS if c in frame]
    tail = [c for c in TRAILING_COLUMNS if c in frame]
    middle = sorted(c for c in frame.columns if c not in fixed and c not in tail)
    out = frame[fixed + middle + tail].sort_values("run", kind="stable").reset_index(drop=True)
    for c in middle:
        out[c] = out[c].astype("float64")
    return out


def _manifest(study: Study, digest: str) -> dict[str, Any]:
    from gripwatch import __version__

    return {"digest": digest, "study": study.to_dict(), "total_runs": study.total_runs,
            "chunks": study.n_chunks, "chunk_size": study.chunk_size,
            "source": None if study.source is None else str(study.source),
            "gripwatch": __version__}


def _check_manifest(out: Path, study: Study, digest: str) -> None:
    from gripwatch.io import write_json

    path = out / MANIFEST_FILE
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            old = {}
        if old.get("digest") != digest:
            raise ValueError(
                f"{out} holds the results of a different study (digest"
                f" {str(old.get('digest'))[:12]}, this one {digest[:12]}); give another"
                " --out or delete that folder")
        from gripwatch import __version__

        if old.get("gripwatch") != __version__:
            # the chunks on disk came from other code: one table would mix two versions
            raise ValueError(
                f"{out} holds results of gripwatch {old.get('gripwatch')}, this is "
                f"{__version__}; give another --out or delete that folder to run it afresh")
        return
    write_json(_manifest(study, digest), path)


def write_results(frame: pd.DataFrame, path: Path, digest: str, study: Study) -> None:
    """The final table, atomically, with the study in its Parquet metadata."""
    from gripwatch.io import atomic_output

    table = pa.Table.from_pandas(frame, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[b"gripwatch.digest"] = digest.encode()
    meta[b"gripwatch.study"] = json.dumps(study.to_dict(), sort_keys=True).encode()
    table = table.replace_schema_metadata(meta)
    with atomic_output(path) as tmp:
        pq.write_table(table, tmp)


def tire_text_of(vehicle) -> str:
    from gripwatch.tire import DEFAULT_TIRE_FILE

    path = vehicle.tire.property_file or DEFAULT_TIRE_FILE
    return Path(path).read_text(encoding="utf-8")


def run_study(study_path: str | Path, out: str | Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True, figures: bool = True) -> str:
    """Run (or resume) the study of ``study_path`` (a file or a :class:`Study`) into the
    folder ``out``; returns a printable summary (a :class:`gripwatch.api.RunSummary`, whose
    ``failed`` counts the runs that failed: the command line then exits 1).

    ``workers``: local processes (default: every core; 1: this process); ``scheduler``:
    the address ``tcp://HOST:PORT`` of a running Dask scheduler to run on instead;
    ``progress``: a progress bar with runs done and time left; ``figures``: write the
    summary figures (about 3 s of matplotlib).

    Writes ``out/results.parquet`` (one row per run), ``out/figures/*.png``,
    ``out/summary.txt``; keeps ``out/chunks/`` (the checkpoints) and ``out/study.json``.
    Chunks already on disk from the same study are not run again.
    """
    from gripwatch.detection.thresholds import load_thresholds
    from gripwatch.model.params import load_vehicle, to_dict
    from gripwatch.study.figures import study_figures
    from gripwatch.study.summary import summarize

    study = study_path if isinstance(study_path, Study) else load_study(study_path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    digest = study.digest()
    _check_manifest(out, study, digest)

    vehicle = load_vehicle(study.vehicle)
    ctx = RunContext(study=study, vehicle_data=to_dict(vehicle),
                     thresholds=load_thresholds(study.thresholds),
                     tire_text=tire_text_of(vehicle))
    chunks = chunks_of(plan_runs(study), study.chunk_size)
    chunk_dir = out / CHUNK_DIR

    def chunk_path(i: int) -> Path:
        return chunk_dir / f"chunk-{i:05d}.parquet"

    t0 = time.perf_counter()
    with open_executor(workers, scheduler) as where:
        stats: ChunkRun = run_checkpointed(
            where, run_chunk, ctx, chunks, chunk_path, digest,
            label=f"study {study.name}", progress=progress)
        description = where.description
    frame = order_columns(read_chunks([chunk_path(i) for i in range(len(chunks))]))
    if len(frame) != study.total_runs:
        raise RuntimeError(f"{len(frame)} rows on disk for {study.total_runs} runs")
    write_results(frame, out / RESULTS_FILE, digest, study)
    written = study_figures(frame, out / "figures") if figures else []
    wall = time.perf_counter() - t0
    text = summarize(study, frame, stats, description, wall, out / RESULTS_FILE, written)
    from gripwatch.io import atomic_output

    with atomic_output(out / SUMMARY_FILE) as tmp:
        tmp.write_text(text + "\n", encoding="utf-8")
    from gripwatch.api import RunSummary

    return RunSummary(text, failed=(frame["error"] != "").sum())


def read_results(out: str | Path) -> pd.DataFrame:
    """The results table of the finished study folder ``out``."""
    return pq.read_table(Path(out) / RESULTS_FILE).to_pandas()
