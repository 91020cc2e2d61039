"""Batches of logs: ``gripwatch estimate`` over a folder, a glob or a list, a row per log.

Each log goes through :func:`gripwatch.api.estimate_one` (the same function as a single
``gripwatch estimate``), writing ``<stem>.estimate.parquet`` and ``<stem>.events.jsonl``
into the output folder; the rows (log, samples, dropouts, events, seconds, error, and the
flattened metrics and event scores where the log carries ground truth) go to
``batch.parquet``. It runs on the same executors as a study (:mod:`gripwatch.study.pool`),
with the same fault tolerance: a log that cannot be read or estimated is a row with its
error; finished chunks are checkpointed under ``.batch-chunks/`` and a rerun of the same
batch (same files, unchanged, same settings) skips them; ``batch.parquet`` is written
atomically at the end.

Per-log outputs are written by the worker itself, so a Dask cluster on other machines must
see the logs and the output folder at the same paths (a shared file system).
"""

from __future__ import annotations

import hashlib
import json
import time
import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from gripwatch.study.pool import open_executor, read_chunks, run_checkpointed
from gripwatch.study.sweep import _event_scores, flatten, vehicle_of

BATCH_FILE = "batch.parquet"
CHUNK_DIR = ".batch-chunks"
LOGS_PER_CHUNK = 4
LEADING = ("index", "log", "estimate", "events_file", "samples", "dropouts", "events")
TRAILING = ("warnings", "error", "seconds")


@dataclass(frozen=True)
class BatchContext:
    vehicle_data: dict[str, Any]  # the car as to_dict data (a Vehicle does not pickle)
    sensors: str
    thresholds: str | None
    mapping: str | None


@dataclass(frozen=True)
class LogItem:
    index: int
    log: str
    estimate: str
    events: str


def output_names(paths: list[Path]) -> list[str]:
    """Output stems: the log's stem, or ``<stem>-<n>`` when stems repeat in the batch."""
    counts = Counter(p.stem for p in paths)
    seen: Counter[str] = Counter()
    names = []
    for p in paths:
        if counts[p.stem] > 1:
            seen[p.stem] += 1
            names.append(f"{p.stem}-{seen[p.stem]}")
        else:
            names.append(p.stem)
    return names


def estimate_log(ctx: BatchContext, item: LogItem) -> dict[str, Any]:
    """One log through :func:`gripwatch.api.estimate_one`; never raises (errors are rows)."""
    from gripwatch.api import estimate_one

    row: dict[str, Any] = {"index": item.index, "log": item.log, "estimate": item.estimate,
                           "events_file": item.events, "samples": 0, "dropouts": 0,
                           "events": 0, "warnings": "", "error": ""}
    t0 = time.perf_counter()
    try:
        # a log's warnings (a pause, a sensor in the wrong unit) belong to its row, not to
        # a worker's stderr in Python's format
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            summary = estimate_one(item.log, item.estimate, vehicle_of(ctx.vehicle_data),
                                   ctx.sensors, None,
                                   item.events, ctx.thresholds, ctx.mapping)
        row["warnings"] = " | ".join(dict.fromkeys(str(w.message) for w in caught))
        row["samples"] = int(summary["samples"])
        row["dropouts"] = int(summary.get("dropouts", 0))
        row["events"] = int(summary.get("events", 0))
        metrics = dict(summary.get("metrics") or {})
        scores = metrics.pop("events", None)
        values: dict[str, float] = {}
        flatten("metrics", metrics, values)
        if scores is not None:
            values |= _event_scores(scores)
        row |= values
    except Exception as exc:  # recorded, and the batch goes on
        row["error"] = f"{type(exc).__name__}: {exc}"
    row["seconds"] = time.perf_counter() - t0
    return row


def estimate_chunk(ctx: BatchContext, items: list[LogItem]) -> list[dict[str, Any]]:
    return [estimate_log(ctx, item) for item in items]


def _digest(items: list[LogItem], ctx: BatchContext) -> str:
    h = hashlib.sha256()
    settings = {"sensors": ctx.sensors, "thresholds": ctx.thresholds, "mapping": ctx.mapping,
                "vehicle": ctx.vehicle_data}
    h.update(json.dumps(settings, sort_keys=True, default=str).encode())
    for path in (ctx.thresholds, ctx.mapping):
        if path is not None and Path(path).is_file():
            h.update(Path(path).read_bytes())
    for item in items:
        p = Path(item.log)
        stat = p.stat() if p.exists() else None
        h.update(json.dumps([item.log, item.estimate, item.events,
                             None if stat is None else [stat.st_size, stat.st_mtime_ns]]
                            ).encode())
    return h.hexdigest()


def _order(frame: pd.DataFrame) -> pd.DataFrame:
    lead = [c for c in LEADING if c in frame]
    tail = [c for c in TRAILING if c in frame]
    middle = sorted(c for c in frame.columns if c not in lead and c not in tail)
    out = frame[lead + middle + tail].sort_values("index", kind="stable")
    out = out.reset_index(drop=True)
    for c in middle:
        out[c] = out[c].astype("float64")
    return out


def estimate_batch(paths, out_dir, vehicle=None, sensors: str = "standard", thresholds=None,
                   mapping=None, workers: int | None = None, scheduler: str | None = None,
                   progress: bool = True) -> str:
    """Estimate every log of ``paths`` into ``out_dir``; returns a printable summary (a
    :class:`gripwatch.api.RunSummary`, whose ``failed`` counts the logs that failed).

    ``paths``: log files (use :func:`gripwatch.api.expand_logs` for folders and globs);
    ``vehicle``: a ``Vehicle``, a vehicle file or None (the default car); ``sensors``,
    ``thresholds`` (a thresholds file) and ``mapping`` (an MDF4 channel mapping file) as
    for one log; ``workers``: local processes (default every core; 1: this process);
    ``scheduler``: a Dask scheduler address to run on instead; ``progress``: a progress
    bar with logs done and time left.
    """
    from gripwatch.io import write_table
    from gripwatch.model.params import Vehicle, load_vehicle, to_dict

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("no logs to estimate")
    car = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    ctx = BatchContext(vehicle_data=to_dict(car), sensors=sensors,
                       thresholds=None if thresholds is None else str(Path(thresholds).resolve()),
                       mapping=None if mapping is None else str(Path(mapping).resolve()))
    items = [LogItem(i, str(p.resolve()), str((out_dir / f"{n}.estimate.parquet").resolve()),
                     str((out_dir / f"{n}.events.jsonl").resolve()))
             for i, (p, n) in enumerate(zip(paths, output_names(paths), strict=True))]
    digest = _digest(items, ctx)
    chunks = [items[k:k + LOGS_PER_CHUNK] for k in range(0, len(items), LOGS_PER_CHUNK)]

    def chunk_path(i: int) -> Path:
        return out_dir / CHUNK_DIR / f"chunk-{i:05d}.parquet"

    t0 = time.perf_counter()
    with open_executor(workers, scheduler) as where:
        stats = run_checkpointed(where, estimate_chunk, ctx, chunks, chunk_path, digest,
                                 label="estimating logs", progress=progress)
        description = where.description
    frame = _order(read_chunks([chunk_path(i) for i in range(len(chunks))]))
    target = write_table(frame, out_dir / BATCH_FILE)
    wall = time.perf_counter() - t0
    from gripwatch.api import RunSummary

    return RunSummary(format_batch(frame, description, stats.computed, stats.resumed, wall,
                                   target), failed=(frame["error"] != "").sum())


def format_batch(frame: pd.DataFrame, where: str, computed: int, resumed: int, wall: float,
                 target: Path, max_rows: int = 20) -> str:
    failed = frame[frame["error"] != ""]
    lines = [f"estimated {len(frame)} logs on {where}: {len(failed)} failed,"
             f" {int(frame['samples'].sum())} samples; {computed} chunks run,"
             f" {resumed} resumed; {wall:.1f} s"]
    rows = [["log", "samples", "events", "seconds", "result"]]
    for _, r in frame.head(max_rows).iterrows():
        rows.append([Path(r["log"]).name, str(int(r["samples"])), str(int(r["events"])),
                     f"{r['seconds']:.2f}", "failed (below)" if r["error"] else "ok"])
    widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
    lines += ["  ".join(c.ljust(widths[j]) if j in (0, 4) else c.rjust(widths[j])
                        for j, c in enumerate(r)) for r in rows]
    if len(frame) > max_rows:
        lines.append(f"... and {len(frame) - max_rows} more")
    warned = frame[frame["warnings"] != ""] if "warnings" in frame else frame.iloc[:0]
    for _, r in warned.head(max_rows).iterrows():
        for message in r["warnings"].split(" | "):
            lines.append(f"warning: {message}")
    # each failure in full: the message names the file, the column and the row
    for _, r in failed.head(max_rows).iterrows():
        lines.append(f"failed: {r['log']}: {r['error']}")
    if len(failed) > max_rows:
        lines.append(f"... and {len(failed) - max_rows} more failures (the error column of"
                     f" {target.name})")
    lines.append(f"wrote {target}")
    return "\n".join(lines)
