"""Logs in and out: sensor logs (CSV, Parquet, MDF4), estimate and event logs, atomic writes.

The file formats are those of ``shared/spec/sensor-log.md``; the columns, units and physical
bounds live in :mod:`gripwatch.io.columns`, the readers and writers in :mod:`gripwatch.io.logs`.
"""

from gripwatch.io.columns import EVENT_FIELDS, EVENT_KINDS
from gripwatch.io.logs import (
    LogFormatError,
    SensorLog,
    atomic_output,
    atomic_outputs,
    check_outputs,
    check_same_samples,
    load_mapping,
    read_estimate,
    read_events,
    read_log,
    read_table,
    validate_frame,
    write_events,
    write_json,
    write_table,
)

__all__ = [
    "EVENT_FIELDS",
    "EVENT_KINDS",
    "LogFormatError",
    "SensorLog",
    "atomic_output",
    "atomic_outputs",
    "check_outputs",
    "check_same_samples",
    "load_mapping",
    "read_estimate",
    "read_events",
    "read_log",
    "read_table",
    "validate_frame",
    "write_events",
    "write_json",
    "write_table",
]
