"""Sensor logs, estimate logs and event logs in and out, per ``shared/spec/sensor-log.md``.

Reading
    :func:`read_log` reads a sensor log from CSV (a header line, then one sample a row),
    Parquet, or MDF4 (``.mf4``/``.mdf``, through the optional ``asammdf`` package:
    ``pip install gripwatch[mdf]``) and checks it with :func:`validate_frame`. The checks, each
    refused with a :class:`LogFormatError` that names the column and the row:

    - a required column (``t``, ``steer``, ``speed``, ``yaw_rate``, ``ax``, ``ay``) missing;
    - a value that is not a number in any column the spec names;
    - ``t`` missing in a row (empty or NaN), infinite, or not strictly increasing;
    - a value outside the physical bounds of :mod:`gripwatch.io.columns`.

    An empty cell or NaN in a sensor column is a dropout: counted in
    :attr:`SensorLog.dropouts`, not an error. Sample times need not be evenly spaced. Columns
    the spec does not name are carried through untouched. Rows are numbered as in the file:
    row 1 is the first data row after the header (blank lines are skipped, as both CSV
    readers do); for a DataFrame, row ``i + 1`` is position ``i``.

    CSV goes through ``pyarrow.csv`` (multi-threaded) with the spec's columns typed float64.
    A column that will not convert (a stray word, a cell of blanks) is read again as text and
    converted by validation, which finds the first offending row or reads the blanks as
    dropouts; only what pyarrow cannot parse at all (a ragged line) goes to pandas.

Writing
    :func:`write_table`, :func:`write_events` and :func:`write_json` write atomically through
    :func:`atomic_output`: into a hidden temporary file in the target's directory, renamed over
    the target with :func:`os.replace` only once it is complete. A failure half way leaves the
    previous file (if any) as it was and no partial file behind. CSV floats are written in the
    shortest form that reads back to the same double, so a CSV round trip is exact.

Mapping files (foreign logs)
    A TOML file, given as ``mapping=`` (a path, or the same content as a dict), that says which
    channel or column of the file holds each spec column and how to bring it to SI::

        # The channel whose time stamps become t (MDF4 only): a spec name from [channels]
        # or a channel name. Default: the channel mapped to "speed".
        time_base = "speed"

        [channels]             # spec name = channel (MDF4) or column (CSV/Parquet) name
        speed = "VehSpd"
        steer = "SteerAngleRoad"
        yaw_rate = "YawRate"
        ax = "AccelX"
        ay = "AccelY"
        omega_fl = "WhlSpdFL"

        [scale]                # optional: SI value = factor * logged value
        speed = "km/h"         # a unit name from columns.UNIT_FACTORS ...
        steer = 0.0011         # ... or a number (here deg -> rad over a 16:1 steering ratio)
        yaw_rate = "deg/s"
        omega_fl = "rpm"

    A ``[scale]`` factor may be negative to flip a sign convention to ISO 8855. Keys of
    ``[channels]`` that the spec does not name become extra columns under that name.

    MDF4: only the mapped channels are read (without a mapping, every channel whose name is a
    spec column). Each is resampled onto the time stamps of the ``time_base`` channel by linear
    interpolation (``numpy.interp``); a base time outside a channel's recorded span, or inside
    a gap of more than :data:`MDF_GAP_FACTOR` times that channel's median sample interval and
    more than one such interval from both of the gap's ends, is left NaN, so a logger's
    dropout stays a dropout instead of being bridged. For CSV and
    Parquet ``[channels]`` renames columns (``t`` included) and ``time_base`` is not used.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import math
import os
import re
import tempfile
import tomllib
import warnings
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from gripwatch.io.columns import (
    DEFAULTS,
    ESTIMATE_COLUMNS,
    ESTIMATE_REQUIRED,
    EVENT_FIELDS,
    EVENT_KINDS,
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    SENSOR_COLUMN_NAMES,
    SENSOR_LOG_COLUMNS,
    TIME,
    TRUTH_PREFIX,
    UNIT_FACTORS,
    UNIT_SI,
)
from gripwatch.wheels import WHEEL_NAMES

CSV_SUFFIXES = (".csv",)
PARQUET_SUFFIXES = (".parquet", ".pq")
MDF_SUFFIXES = (".mf4", ".mdf")
MDF_GAP_FACTOR = 2.5
"""An MDF4 channel gap longer than this many median sample intervals is left as dropouts."""

_CSV_TEXT_RETRIES = 8
"""Columns the CSV fast path re-reads as text before giving the file to pandas."""

_MDF_HINT = "reading MDF4 logs needs the optional asammdf package: pip install gripwatch[mdf]"


class LogFormatError(ValueError):
    """A log that cannot be used. The message names the file, the column and the row.

    ``column`` and ``row`` (1-based data row, as in the file) are also kept as attributes,
    ``None`` where they do not apply.
    """

    def __init__(
        self, message: str, *, source: str | None = None, column: str | None = None,
        row: int | None = None,
    ) -> None:
        super().__init__(f"{source}: {message}" if source else message)
        self.source = source
        self.column = column
        self.row = row


@dataclass(frozen=True)
class SensorLog:
    """A validated sensor log.

    ``frame`` holds the samples: every column the spec names as float64 under its spec name,
    any other column as it came, on a fresh 0-based RangeIndex. ``dropouts`` counts the NaN
    samples of each sensor column present (zero included); NaN in a ``true_`` column is
    allowed and not counted. ``optional_present`` lists the optional sensor columns the log
    has, in the spec's order; ``has_truth`` says whether any ``true_`` column is present.
    Arrays taken from ``frame`` may be read-only views (pandas copy-on-write): copy before
    changing them in place.
    """

    frame: pd.DataFrame
    source: str
    dropouts: Mapping[str, int]
    optional_present: tuple[str, ...]
    has_truth: bool

    @property
    def data(self) -> pd.DataFrame:
        """Same as :attr:`frame`."""
        return self.frame

    def __len__(self) -> int:
        return len(self.frame)

    def __contains__(self, name: object) -> bool:
        return name in self.frame.columns

    @property
    def t(self) -> np.ndarray:
        """Sample times in s, float64, strictly increasing."""
        return self.frame[TIME.name].to_numpy()

    @property
    def truth_columns(self) -> tuple[str, ...]:
        """Names of the ``true_`` columns present, in file order."""
        return tuple(c for c in self.frame.columns if str(c).startswith(TRUTH_PREFIX))

    @property
    def total_dropouts(self) -> int:
        return int(sum(self.dropouts.values()))

    def has(self, name: str) -> bool:
        """Whether the log has column ``name``."""
        return name in self.frame.columns

    def sensor(self, name: str) -> np.ndarray:
        """Samples of a spec column as float64, NaN at dropouts.

        An absent optional column with a spec default (the drive and brake torques, 0 N m)
        reads as that default; any other absent column raises ``KeyError``.
        """
        if name in self.frame.columns:
            return self.frame[name].to_numpy(dtype=np.float64)
        if name in DEFAULTS:
            return np.full(len(self.frame), DEFAULTS[name])
        raise KeyError(f"{self.source}: log has no column {name!r}")

    def wheel_sensor(self, prefix: str) -> np.ndarray | None:
        """Per-wheel samples ``prefix_fl .. prefix_rr`` as an (n, 4) array in Wheel order.

        Returns ``None`` when none of the four is present and there is no default; a partial
        set reads the missing wheels as NaN (or their default).
        """
        names = [f"{prefix}_{w}" for w in WHEEL_NAMES]
        if not any(n in self.frame.columns or n in DEFAULTS for n in names):
            return None
        out = np.full((len(self.frame), 4), np.nan)
        for i, n in enumerate(names):
            if n in self.frame.columns or n in DEFAULTS:
                out[:, i] = self.sensor(n)
        return out


# ------------------------------------------------------------------------------------------
# Mapping files
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ChannelMapping:
    """A parsed mapping file: spec name -> source channel, SI scale factors, MDF time base."""

    channels: Mapping[str, str]
    scale: Mapping[str, float]
    time_base: str | None = None


def load_mapping(mapping: str | os.PathLike | Mapping[str, Any]) -> ChannelMapping:
    """Read and check a mapping file (see the module docstring for its format)."""
    where = "mapping"
    if isinstance(mapping, Mapping):
        doc = dict(mapping)
    else:
        where = str(mapping)
        try:
            with open(mapping, "rb") as fh:
                doc = tomllib.load(fh)
        except FileNotFoundError:
            raise LogFormatError("mapping file not found", source=where) from None
        except tomllib.TOMLDecodeError as exc:
            raise LogFormatError(f"not valid TOML: {exc}", source=where) from None
    unknown = set(doc) - {"channels", "scale", "time_base"}
    if unknown:
        raise LogFormatError(f"unknown key(s) {sorted(unknown)} (expected [channels], [scale], "
                             "time_base)", source=where)
    channels = doc.get("channels", {})
    if not isinstance(channels, Mapping) or not channels:
        raise LogFormatError("[channels] table missing or empty", source=where)
    for key, value in channels.items():
        if not isinstance(value, str) or not value:
            raise LogFormatError(f"[channels] {key}: expected a channel name string, got "
                                 f"{value!r}", source=where, column=key)
    sources = list(channels.values())
    dup = sorted({s for s in sources if sources.count(s) > 1})
    if dup:
        raise LogFormatError(f"[channels]: channel(s) {dup} mapped to more than one column",
                             source=where)
    scale: dict[str, float] = {}
    for key, value in dict(doc.get("scale", {})).items():
        if key not in channels:
            raise LogFormatError(f"[scale] {key}: not a key of [channels]", source=where,
                                 column=key)
        if isinstance(value, str):
            if value not in UNIT_FACTORS:
                raise LogFormatError(f"[scale] {key}: unknown unit {value!r}; known: "
                                     f"{sorted(UNIT_FACTORS)} or a number", source=where,
                                     column=key)
            factor = UNIT_FACTORS[value]
            column = SENSOR_LOG_COLUMNS.get(key, TIME if key == TIME.name else None)
            if column is not None and UNIT_SI[value] != column.unit:
                raise LogFormatError(f"[scale] {key}: {value!r} converts to {UNIT_SI[value]},"
                                     f" but {key!r} is in {column.unit}", source=where,
                                     column=key)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            factor = float(value)
        else:
            raise LogFormatError(f"[scale] {key}: expected a number or unit name, got "
                                 f"{value!r}", source=where, column=key)
        if not math.isfinite(factor) or factor == 0.0:
            raise LogFormatError(f"[scale] {key}: factor must be finite and non-zero",
                                 source=where, column=key)
        scale[key] = factor
    time_base = doc.get("time_base")
    if time_base is not None and not isinstance(time_base, str):
        raise LogFormatError(f"time_base: expected a string, got {time_base!r}", source=where)
    return ChannelMapping(MappingProxyType(dict(channels)), MappingProxyType(scale), time_base)


# ------------------------------------------------------------------------------------------
# Validation
# ------------------------------------------------------------------------------------------
def _time_text(t: float) -> str:
    """A time with the digits that tell two samples apart (Unix-epoch times too)."""
    return f"{t:.3f}" if abs(t) >= 1e4 else f"{t:.6g}"


def _at(i: int, t: np.ndarray | None) -> str:
    """'row 17 (t=0.16 s)' for 0-based position i."""
    if t is not None and i < len(t) and math.isfinite(t[i]):
        return f"row {i + 1} (t={_time_text(t[i])} s)"
    return f"row {i + 1}"


def _as_float(s: pd.Series, name: str, source: str, t: np.ndarray | None) -> np.ndarray:
    """Column as float64 with NaN for missing cells; a non-number names the column and row."""
    dtype = s.dtype
    if pd.api.types.is_timedelta64_dtype(dtype):  # a duration (Parquet, pandas): in seconds
        return s.dt.total_seconds().to_numpy(dtype=np.float64, na_value=np.nan)
    if pd.api.types.is_datetime64_any_dtype(dtype):
        raise LogFormatError(f"column {name!r}: date-times at {_at(0, t)}, expected seconds "
                             "(a number; subtract the start time)", source=source,
                             column=name, row=1)
    if pd.api.types.is_bool_dtype(dtype):
        raise LogFormatError(f"column {name!r}: boolean values at {_at(0, t)}, expected "
                             "numbers", source=source, column=name, row=1)
    if dtype == np.float64:
        return s.to_numpy()
    if pd.api.types.is_numeric_dtype(dtype):
        return s.to_numpy(dtype=np.float64, na_value=np.nan)
    # Text or objects: convert, and find the first cell that is neither empty nor a number.
    conv = pd.to_numeric(s, errors="coerce")
    missing = s.isna().to_numpy()
    failed = conv.isna().to_numpy() & ~missing
    if failed.any():
        as_text = s.astype(str).str.strip()
        failed &= (as_text != "").to_numpy()
    if failed.any():
        i = int(np.flatnonzero(failed)[0])
        raise LogFormatError(f"column {name!r}: non-numeric value {s.iloc[i]!r} at {_at(i, t)}",
                             source=source, column=name, row=i + 1)
    return conv.to_numpy(dtype=np.float64, na_value=np.nan)


def _check_float32_time(column: pd.Series, source: str) -> None:
    """Refuse a float32 ``t`` too coarse for its samples: float32 holds 24 bits, so at 50000 s
    (a time of day) it resolves 4 ms and at 1.7e9 s (Unix time) 128 s; refused where that
    is 5 % of the sample interval."""
    if column.dtype != np.float32 or len(column) < 2:
        return
    raw = column.to_numpy()
    largest = np.float32(np.nanmax(np.abs(raw)))
    resolution = float(np.spacing(largest))
    interval = float(np.nanmedian(np.diff(raw.astype(np.float64))))
    if resolution > 0.05 * max(interval, 0.0) or not interval > 0.0:
        spacing = (f"against samples {interval:.3g} s apart" if interval > 0.0
                   else "so that most samples share one time")
        raise LogFormatError(
            f"column 't' is float32: at t = {float(largest):.6g} s it tells times apart only"
            f" to {resolution:.3g} s, {spacing}; store t as float64 (or as seconds since the"
            " log's start)", source=source, column=TIME.name)


def _check_time(t: np.ndarray, source: str) -> None:
    name = TIME.name
    bad = ~np.isfinite(t)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        what = "missing (empty or NaN)" if np.isnan(t[i]) else f"not finite ({t[i]})"
        raise LogFormatError(f"column {name!r}: time {what} at row {i + 1}", source=source,
                             column=name, row=i + 1)
    if len(t) > 1:
        bad = ~(np.diff(t) > 0.0)
        if bad.any():
            i = int(np.flatnonzero(bad)[0]) + 1
            hint = (" (times this large lose their fraction of a second in float32: was t"
                    " written from float32?)" if abs(t[i]) > 1e6 and t[i] == t[i - 1] else "")
            raise LogFormatError(
                f"column {name!r}: not strictly increasing at {_at(i, t)}: previous row "
                f"{i} has t={_time_text(t[i - 1])} s{hint}", source=source, column=name,
                row=i + 1)


# what an out-of-bounds value of these columns usually is
_UNIT_HINTS = {
    "steer": " (in degrees, or the steering-wheel angle? the log format wants the road-wheel"
             " angle in rad)",
    "yaw_rate": " (in deg/s? the log format wants rad/s)",
    "roll_rate": " (in deg/s? the log format wants rad/s)",
    "pitch_rate": " (in deg/s? the log format wants rad/s)",
    "speed": " (in km/h? the log format wants m/s)",
    **{f"omega_{w}": " (in rpm? the log format wants rad/s)" for w in WHEEL_NAMES},
}


def _check_bounds(arr: np.ndarray, name: str, source: str, t: np.ndarray) -> None:
    col = SENSOR_LOG_COLUMNS[name]
    lo = -np.inf if col.lower is None else col.lower
    hi = np.inf if col.upper is None else col.upper
    # fmin/fmax skip NaN, so a dropout is never out of bounds; +-inf always is. The first
    # offending row is located only when the cheap reductions say there is one.
    if len(arr) and (np.fmin.reduce(arr) >= lo and np.fmax.reduce(arr) <= hi
                     and (np.isfinite(lo) and np.isfinite(hi) or not np.isinf(arr).any())):
        return
    bad = (arr < lo) | (arr > hi) | np.isinf(arr)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise LogFormatError(
            f"column {name!r}: value {arr[i]:.6g} {col.unit} at {_at(i, t)} is outside the "
            f"physical bounds {col.bounds_text()}{_UNIT_HINTS.get(name, '')}", source=source,
            column=name, row=i + 1)


def _validate(df: pd.DataFrame, source: str, scale: Mapping[str, float] | None) -> SensorLog:
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"expected a pandas DataFrame, got {type(df).__name__}")
    if TIME.name not in df.columns and df.index.name == TIME.name:
        df = df.reset_index()
    names = [str(c) for c in df.columns]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise LogFormatError(f"duplicate column(s) {dup}", source=source, column=dup[0])
    if list(df.columns) != names:
        df = df.set_axis(names, axis=1)
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        by_case = {n.lower(): n for n in names}
        cased = [f"{by_case[c]!r} for {c!r}" for c in missing if c in by_case]
        raise LogFormatError(
            f"required column {missing[0]!r} missing"
            + (f" (also missing: {missing[1:]})" if len(missing) > 1 else "")
            + (f"; names are case-sensitive: {', '.join(cased)}?" if cased else "")
            + f"; columns present: {names[:12]}{' ...' if len(names) > 12 else ''}",
            source=source, column=missing[0])
    if len(df) == 0:
        raise LogFormatError("no data rows", source=source)
    scale = scale or {}

    _check_float32_time(df[TIME.name], source)
    t = _as_float(df[TIME.name], TIME.name, source, None)
    if TIME.name in scale:
        t = t * scale[TIME.name]
    _check_time(t, source)

    converted: dict[str, np.ndarray] = {TIME.name: t}
    dropouts: dict[str, int] = {}
    empty: list[str] = []
    for name in df.columns:
        if name == TIME.name or name not in SENSOR_LOG_COLUMNS:
            continue
        arr = _as_float(df[name], name, source, t)
        if name in scale:
            arr = arr * scale[name]
        _check_bounds(arr, name, source, t)
        if name in SENSOR_COLUMN_NAMES and len(arr) and np.isnan(arr).all():
            # a sensor the logger lists but never recorded: not a whole log of dropouts
            # (the estimator would coast on a sensor it does not have)
            if name in REQUIRED_COLUMNS:
                raise LogFormatError(
                    f"required column {name!r} has no value: all {len(arr)} of its cells are"
                    " empty", source=source, column=name)
            empty.append(name)
            continue
        converted[name] = arr
        if name in SENSOR_COLUMN_NAMES:
            dropouts[name] = int(np.count_nonzero(np.isnan(arr)))
    if empty:
        warnings.warn(f"{source}: column(s) {empty} have no value in any row; taken as absent"
                      " (a torque as 0, the spec's default; a sensor as not fitted)",
                      stacklevel=3)
        df = df.drop(columns=empty)

    # A shallow copy (copy-on-write): only the columns that needed converting are replaced,
    # so a frame that is already float64 costs no copy.
    data = df.copy(deep=False)
    if not data.index.equals(pd.RangeIndex(len(data))):
        data.index = pd.RangeIndex(len(data))
    for c, arr in converted.items():
        if data[c].dtype != np.float64 or not np.shares_memory(data[c].to_numpy(), arr):
            data[c] = arr
    return SensorLog(
        frame=data,
        source=source,
        dropouts=MappingProxyType(dropouts),
        optional_present=tuple(c for c in OPTIONAL_COLUMNS if c in converted),
        has_truth=any(c.startswith(TRUTH_PREFIX) for c in data.columns),
    )


def validate_frame(df: pd.DataFrame, source: str = "<frame>") -> SensorLog:
    """Check an in-memory sensor log against the spec and wrap it as a :class:`SensorLog`.

    ``df`` has the spec's column names (``t`` may also be the index's name); ``source`` is
    the name used in error messages. Raises :class:`LogFormatError` as :func:`read_log` does;
    row ``i + 1`` in a message is position ``i`` of the frame. The frame is not modified.
    """
    return _validate(df, source, None)


# ------------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------------
def _csv_header(path: Path, source: str) -> list[str]:
    with open(path, newline="", encoding="utf-8-sig") as fh:
        for line in fh:
            if line.strip():
                return [name.strip() for name in next(csv.reader([line]))]
    raise LogFormatError("empty file: no header line", source=source)


def _read_csv(path: Path, source: str, rename: Mapping[str, str],
              known: Mapping[str, Any] = SENSOR_LOG_COLUMNS) -> pd.DataFrame:
    header = _csv_header(path, source)
    if len(header) == 1:
        for sep, name in ((";", "semicolon"), ("\t", "tab")):
            if sep in header[0]:
                raise LogFormatError(
                    f"the header is one column, {header[0][:60]!r}: the file looks"
                    f" {name}-separated; the log format is CSV with ',' between fields and"
                    " '.' as the decimal point", source=source)
    if len(set(header)) != len(header):
        dup = sorted({n for n in header if header.count(n) > 1})
        raise LogFormatError(f"duplicate column(s) {dup} in the header", source=source,
                             column=dup[0])
    numeric = [h for h in header if rename.get(h, h) in known]
    # Fast path: pyarrow with the spec's columns as float64. When a column will not convert
    # (a word, a cell of blanks), pyarrow names it; read that one as text and let validation
    # find the row, so that one bad cell costs one more fast read, not a slow one.
    as_text: list[str] = []
    ragged = None
    for _ in range(_CSV_TEXT_RETRIES + 1):
        types = {h: (pa.string() if h in as_text else pa.float64()) for h in numeric}
        try:
            table = pacsv.read_csv(
                path,
                read_options=pacsv.ReadOptions(column_names=header, skip_rows=1),
                convert_options=pacsv.ConvertOptions(column_types=types,
                                                     strings_can_be_null=True),
            )
            return table.to_pandas(split_blocks=True, self_destruct=True)
        except (pa.ArrowInvalid, pa.ArrowNotImplementedError, pa.ArrowTypeError) as exc:
            short = re.search(r"Expected (\d+) columns, got (\d+): (.{0,40})", str(exc))
            if short:
                ragged = (f"a row has {short.group(2)} of the header's {short.group(1)}"
                          f" fields ({short.group(3)!r}...): an interrupted write? Its missing"
                          " cells are taken as dropouts")
                break
            found = re.match(r"In CSV column #(\d+)", str(exc))
            bad = header[int(found.group(1))] if found else None
            if bad is None or bad not in numeric or bad in as_text:
                break
            as_text.append(bad)
    # Slow path: pandas, with the spec's columns as text so that validation finds the row.
    try:
        frame = pd.read_csv(
            path, header=0, names=header, encoding="utf-8-sig",
            dtype={h: str for h in numeric}, low_memory=False,
        )
        if ragged is not None:
            warnings.warn(f"{source}: {ragged}", stacklevel=4)
        return frame
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        hint = ""
        if "Expected" in str(exc) and "fields" in str(exc):
            hint = (" (more fields than the header's: a decimal comma? the log format"
                    " writes '.' as the decimal point)")
        raise LogFormatError(f"cannot parse CSV: {exc}{hint}", source=source) from None


def _read_parquet(path: Path, source: str) -> pd.DataFrame:
    try:
        return pq.read_table(path).to_pandas(split_blocks=True, self_destruct=True)
    except (pa.ArrowInvalid, OSError) as exc:
        raise LogFormatError(f"cannot read Parquet: {exc}", source=source) from None


def _interp_channel(t: np.ndarray, ts: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Linear interpolation of samples (ts, x) at times t; NaN outside and across long gaps."""
    if len(ts) == 0:
        return np.full(len(t), np.nan)
    if len(ts) == len(t) and np.array_equal(ts, t):
        return x.copy()
    if len(ts) == 1:
        return np.where(t == ts[0], x[0], np.nan)
    y = np.interp(t, ts, x, left=np.nan, right=np.nan)
    dts = np.diff(ts)
    typical = np.median(dts)
    j = np.clip(np.searchsorted(ts, t), 1, len(ts) - 1)
    in_gap = dts[j - 1] > MDF_GAP_FACTOR * typical
    # within one ordinary sample interval of a real sample the value is still known
    near = np.minimum(t - ts[j - 1], ts[j] - t) <= typical
    y[in_gap & ~near] = np.nan
    return y


def _read_mdf(path: Path, source: str, mapping: ChannelMapping | None) -> tuple[pd.DataFrame,
                                                                                 dict[str, float]]:
    try:
        from asammdf import MDF
    except ImportError:
        raise ImportError(f"{source}: {_MDF_HINT}") from None
    try:
        mdf = MDF(str(path))
    except Exception as exc:  # asammdf raises its own and builtin exceptions for bad files
        raise LogFormatError(f"cannot read MDF4: {exc}", source=source) from None
    with mdf:
        names = set(mdf.channels_db)
        if mapping is None:
            channels = {n: n for n in SENSOR_LOG_COLUMNS if n in names and n != TIME.name}
            scale: dict[str, float] = {}
            time_base = "speed"
        else:
            channels = dict(mapping.channels)
            scale = dict(mapping.scale)
            time_base = mapping.time_base or "speed"
        if TIME.name in channels:
            raise LogFormatError("MDF4: t comes from the time stamps of the time_base "
                                 "channel; do not map 't' in [channels]", source=source,
                                 column=TIME.name)
        for spec, ch in channels.items():
            if ch not in names:
                raise LogFormatError(f"MDF4: channel {ch!r} (mapped to column {spec!r}) not in "
                                     "the file", source=source, column=spec)
        base = channels.get(time_base, time_base)
        if base not in names:
            raise LogFormatError(f"MDF4: time base channel {base!r} not in the file",
                                 source=source, column=TIME.name)
        try:
            t = np.asarray(mdf.get(base).timestamps, dtype=np.float64)
            cols: dict[str, np.ndarray] = {TIME.name: t}
            for spec, ch in channels.items():
                sig = mdf.get(ch)
                ts = np.asarray(sig.timestamps, dtype=np.float64)
                try:
                    x = np.asarray(sig.samples, dtype=np.float64)
                except (TypeError, ValueError):
                    raise LogFormatError(f"MDF4: channel {ch!r} (column {spec!r}) is not "
                                         "numeric", source=source, column=spec) from None
                if x.ndim != 1:
                    raise LogFormatError(f"MDF4: channel {ch!r} (column {spec!r}) is not a "
                                         "scalar signal", source=source, column=spec)
                if len(ts) > 1 and not np.all(np.diff(ts) > 0):
                    raise LogFormatError(f"MDF4: channel {ch!r} time stamps not increasing",
                                         source=source, column=spec)
                cols[spec] = _interp_channel(t, ts, x)
        except LogFormatError:
            raise
        except Exception as exc:  # asammdf's MdfException (e.g. an ambiguous channel name)
            raise LogFormatError(f"MDF4: {exc}", source=source) from None
    return pd.DataFrame(cols), scale


def read_log(path: str | os.PathLike, *, mapping: str | os.PathLike | Mapping | None = None
             ) -> SensorLog:
    """Read and validate a sensor log: CSV, Parquet or MDF4, chosen by the file's suffix.

    ``mapping`` is a mapping file (path or parsed dict; format in the module docstring) that
    renames the file's channels to the spec's names and converts them to SI. Raises
    :class:`LogFormatError` for a log the spec refuses, ``FileNotFoundError`` for a missing
    file, and ``ImportError`` for MDF4 without ``asammdf``.
    """
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise FileNotFoundError(f"{source}: no such log file")
    cmap = load_mapping(mapping) if mapping is not None else None
    suffix = path.suffix.lower()
    scale: Mapping[str, float] | None = None
    if suffix in MDF_SUFFIXES:
        df, scale = _read_mdf(path, source, cmap)
    elif suffix in CSV_SUFFIXES or suffix in PARQUET_SUFFIXES:
        rename = {src: spec for spec, src in cmap.channels.items()} if cmap else {}
        if suffix in CSV_SUFFIXES:
            df = _read_csv(path, source, rename)
        else:
            df = _read_parquet(path, source)
        if cmap is not None:
            absent = [(spec, src) for spec, src in cmap.channels.items() if src not in df.columns]
            if absent:
                spec, src = absent[0]
                raise LogFormatError(f"column {src!r} (mapped to {spec!r}) not in the file",
                                     source=source, column=spec)
            clash = [spec for spec in cmap.channels if spec in df.columns
                     and spec not in rename]
            if clash:
                raise LogFormatError(f"column {clash[0]!r} is both in the file and a mapping "
                                     "target", source=source, column=clash[0])
            df = df.rename(columns=rename)
            scale = cmap.scale
    else:
        raise LogFormatError(
            f"unknown log format {suffix!r}: expected one of "
            f"{CSV_SUFFIXES + PARQUET_SUFFIXES + MDF_SUFFIXES}", source=source)
    return _validate(df, source, scale)


def read_table(path: str | os.PathLike) -> pd.DataFrame:
    """Read any CSV or Parquet table (an estimate log, say) without sensor-log checks.

    Columns that the sensor-log or estimate-log spec names come back as float64 from CSV
    too (where a column of whole numbers would otherwise read as integers); others are
    typed by pyarrow's inference.
    """
    path = Path(path)
    source = str(path)
    suffix = path.suffix.lower()
    if suffix in CSV_SUFFIXES:
        header = _csv_header(path, source)
        known = {h: pa.float64() for h in header
                 if h in SENSOR_LOG_COLUMNS or h in ESTIMATE_COLUMNS}
        try:
            table = pacsv.read_csv(
                path,
                read_options=pacsv.ReadOptions(column_names=header, skip_rows=1),
                convert_options=pacsv.ConvertOptions(column_types=known,
                                                     strings_can_be_null=True),
            )
        except pa.ArrowInvalid as exc:
            raise LogFormatError(f"cannot read CSV: {exc}", source=source) from None
        return table.to_pandas(split_blocks=True, self_destruct=True)
    if suffix in PARQUET_SUFFIXES:
        return _read_parquet(path, source)
    raise LogFormatError(f"unknown table format {suffix!r}: expected .csv or .parquet",
                         source=str(path))


def read_estimate(path: str | os.PathLike) -> pd.DataFrame:
    """Read an estimate log (CSV or Parquet) for the detector or the report, checked.

    As a sensor log is: every column of :data:`ESTIMATE_REQUIRED` present (a detector
    missing, say, ``mu_fl`` would see no friction limit on any wheel), at least one row,
    ``t`` finite and strictly increasing, the spec's columns numeric; each error names the
    column and the row (:class:`LogFormatError`). A NaN cell is kept (a gap the detector
    does not judge). Other columns are carried through as read.
    """
    path = Path(path)
    source = str(path)
    if not path.is_file():
        raise FileNotFoundError(f"{source}: no such estimate log")
    suffix = path.suffix.lower()
    if suffix in CSV_SUFFIXES:
        df = _read_csv(path, source, {}, known=ESTIMATE_COLUMNS)
    elif suffix in PARQUET_SUFFIXES:
        df = _read_parquet(path, source)
    else:
        raise LogFormatError(f"unknown estimate log format {suffix!r}: expected .csv or "
                             ".parquet", source=source)
    df = df.set_axis([str(c) for c in df.columns], axis=1)
    missing = [c for c in ESTIMATE_REQUIRED if c not in df.columns]
    if missing:
        hint = ""
        if all(c in df.columns for c in REQUIRED_COLUMNS):
            hint = " (this is a sensor log: `gripwatch estimate` makes the estimate log)"
        raise LogFormatError(f"estimate log lacks column {missing[0]!r}{hint}",
                             source=source, column=missing[0])
    if len(df) == 0:
        raise LogFormatError("no data rows", source=source)
    _check_float32_time(df[TIME.name], source)
    t = _as_float(df[TIME.name], TIME.name, source, None)
    _check_time(t, source)
    df = df.copy(deep=False)
    df[TIME.name] = t
    for name in df.columns:
        if name != TIME.name and name in ESTIMATE_COLUMNS and df[name].dtype != np.float64:
            df[name] = _as_float(df[name], name, source, t)
    return df


def check_same_samples(log_frame: pd.DataFrame, estimate_frame: pd.DataFrame, *,
                       log_source: str = "log", estimate_source: str = "estimate") -> None:
    """Refuse an estimate that is not of this log: the estimate log has one row per sample
    of its sensor log, at the same ``t``. The message names the first row that differs."""
    n_log, n_est = len(log_frame), len(estimate_frame)
    if n_log != n_est:
        raise LogFormatError(f"{estimate_source} has {n_est} rows but the log {log_source} "
                             f"has {n_log}: not an estimate of that log",
                             source=estimate_source)
    t_log = log_frame[TIME.name].to_numpy(dtype=float)
    t_est = estimate_frame[TIME.name].to_numpy(dtype=float)
    differ = ~np.isclose(t_log, t_est, rtol=0.0, atol=1e-6)
    if differ.any():
        i = int(np.flatnonzero(differ)[0])
        raise LogFormatError(
            f"column 't' at row {i + 1}: {t_est[i]:.6g} s, but the log {log_source} has "
            f"{t_log[i]:.6g} s there: not an estimate of that log",
            source=estimate_source, column=TIME.name, row=i + 1)


# ------------------------------------------------------------------------------------------
# Writing
# ------------------------------------------------------------------------------------------
@contextlib.contextmanager
def atomic_output(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it over ``path``.

    The temporary file is hidden (``.name.<random>.tmp<suffix>``, keeping the suffix so that
    writers which pick a format by suffix still work) and in the same directory, so the final
    :func:`os.replace` is atomic. If the block raises, the temporary file is deleted, ``path``
    is left as it was, and the exception propagates. Missing parent directories are created.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=target.parent or "."
        )
    except (FileExistsError, NotADirectoryError):
        raise NotADirectoryError(f"cannot write {target}: a file is in the way of its folder "
                                 f"{target.parent}") from None
    except OSError as exc:  # name the file asked for, not the temporary one
        raise OSError(exc.errno, f"cannot write {target}: {exc.strerror}") from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"{tmp}: the writer produced no file")
        with open(tmp, "rb") as fh:  # data on disk before the name points at it
            os.fsync(fh.fileno())
        mode = 0o666 & ~_umask()
        os.chmod(tmp, mode)  # mkstemp makes 0600; give the file ordinary permissions
        try:
            os.replace(tmp, target)
        except OSError as exc:  # name the file asked for, not the temporary one
            raise OSError(exc.errno, f"cannot write {target}: {exc.strerror}") from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def check_outputs(paths: Iterable[str | os.PathLike | None]) -> None:
    """Refuse, before any work, outputs that cannot be written: a target that is a folder,
    a folder that is a file, or one file named for two outputs (``None``: not wanted)."""
    seen: dict[Path, Path] = {}
    for p in paths:
        if p is None:
            continue
        path = Path(p)
        if path.is_dir():
            raise IsADirectoryError(f"cannot write {path}: it is a folder")
        for parent in path.parents:
            if parent.exists():
                if not parent.is_dir():
                    raise NotADirectoryError(f"cannot write {path}: {parent} is a file")
                break
        key = path.resolve()
        if key in seen:
            raise ValueError(f"{seen[key]} and {path} name the same file for two outputs")
        seen[key] = path


@contextlib.contextmanager
def atomic_outputs(paths: Iterable[str | os.PathLike | None]) -> Iterator[list[Path | None]]:
    """:func:`atomic_output` for several files written together: a temporary path for each
    (``None`` for a ``None``), renamed over their targets only once the block has written
    them all, the first first; if the block or that first rename fails, none of the targets
    is touched. Call :func:`check_outputs` before the work, so that a later rename failing
    is as unlikely as it can be made."""
    paths = list(paths)
    check_outputs(paths)
    with contextlib.ExitStack() as stack:
        # entered last to first: the stack renames in reverse, so the first goes first,
        # and if its rename fails the others are deleted unrenamed
        tmps = [None if p is None else stack.enter_context(atomic_output(p))
                for p in reversed(paths)]
        yield tmps[::-1]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _frame_of(df: Any) -> pd.DataFrame:
    if isinstance(df, SensorLog):
        return df.frame
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"expected a pandas DataFrame, got {type(df).__name__}")
    return df


def write_table(df: pd.DataFrame | SensorLog, path: str | os.PathLike) -> Path:
    """Write a table to CSV or Parquet (by suffix), atomically; the index is not written.

    CSV: a header line, comma-separated, floats in shortest round-trip form (exact), NaN
    as an empty cell (a dropout when read back). Parquet: the columns as they are.
    Returns the path written.
    """
    frame = _frame_of(df)
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in CSV_SUFFIXES + PARQUET_SUFFIXES:
        raise LogFormatError(f"unknown table format {suffix!r}: expected .csv or .parquet",
                             source=str(path))
    names = [str(c) for c in frame.columns]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: duplicate column names {names}")
    table = pa.Table.from_pandas(frame.set_axis(names, axis=1), preserve_index=False)
    with atomic_output(path) as tmp:
        if suffix in PARQUET_SUFFIXES:
            # dictionary encoding only where values repeat (flags, counts, text): on float
            # signals it never pays, and trying it triples the writing time
            coded = [f.name for f in table.schema if not pa.types.is_floating(f.type)]
            pq.write_table(table, tmp, use_dictionary=coded)
        else:
            with open(tmp, "w", newline="", encoding="utf-8") as fh:
                csv.writer(fh, lineterminator="\n").writerow(names)
            with open(tmp, "ab") as fh:
                pacsv.write_csv(table, fh, pacsv.WriteOptions(include_header=False))
    return path


def write_json(obj: Any, path: str | os.PathLike, *, indent: int = 2) -> Path:
    """Write ``obj`` as JSON, atomically.

    numpy scalars and arrays, dataclasses, Paths and mappings are converted; NaN and
    infinities become ``null`` so that the file is standard JSON.
    """
    path = Path(path)
    text = json.dumps(_jsonable(obj), indent=indent, allow_nan=False)
    with atomic_output(path) as tmp:
        tmp.write_text(text + "\n", encoding="utf-8")
    return path


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, Path):
        return str(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _jsonable({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)})
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "item"):  # 0-d arrays and other numpy-like scalars
        return _jsonable(obj.item())
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")


# ------------------------------------------------------------------------------------------
# Event logs
# ------------------------------------------------------------------------------------------
EVENT_SUFFIXES = (".jsonl", ".csv")


def _event_record(ev: Any, index: int, source: str) -> dict[str, Any]:
    """One event as a dict of EVENT_FIELDS, checked; accepts a mapping or an attribute object."""
    def field(name: str) -> Any:
        if isinstance(ev, Mapping):
            if name not in ev:
                raise LogFormatError(f"event {index + 1}: field {name!r} missing",
                                     source=source, column=name, row=index + 1)
            return ev[name]
        if not hasattr(ev, name):
            raise LogFormatError(f"event {index + 1}: field {name!r} missing", source=source,
                                 column=name, row=index + 1)
        return getattr(ev, name)

    rec: dict[str, Any] = {}
    for name in ("t_start", "t_end", "peak"):
        value = field(name)
        try:
            v = float("nan") if value is None or value == "" else float(value)
        except (TypeError, ValueError):
            raise LogFormatError(f"event {index + 1}: field {name!r} is not a number: "
                                 f"{value!r}", source=source, column=name,
                                 row=index + 1) from None
        rec[name] = v
    kind = field("kind")
    kind = getattr(kind, "value", kind)  # an Enum member reads as its value
    if kind not in EVENT_KINDS:
        raise LogFormatError(f"event {index + 1}: unknown kind {kind!r}; the spec's kinds are "
                             f"{list(EVENT_KINDS)}", source=source, column="kind",
                             row=index + 1)
    wheel = field("wheel")
    if wheel is not None and not isinstance(wheel, str):
        wheel = WHEEL_NAMES[int(wheel)]  # a Wheel enum member or its index
    wheel = wheel or None
    if wheel is not None and wheel not in WHEEL_NAMES:
        raise LogFormatError(f"event {index + 1}: wheel {wheel!r} is not one of "
                             f"{WHEEL_NAMES} or empty", source=source, column="wheel",
                             row=index + 1)
    message = field("message")
    if not math.isfinite(rec["t_start"]) or not math.isfinite(rec["t_end"]):
        raise LogFormatError(f"event {index + 1}: t_start and t_end must be finite",
                             source=source, column="t_start", row=index + 1)
    if rec["t_end"] < rec["t_start"]:
        raise LogFormatError(f"event {index + 1}: t_end {rec['t_end']} before t_start "
                             f"{rec['t_start']}", source=source, column="t_end", row=index + 1)
    return {
        "t_start": rec["t_start"],
        "t_end": rec["t_end"],
        "kind": str(kind),
        "wheel": wheel,
        "peak": rec["peak"],
        "message": "" if message is None else str(message),
    }


def write_events(events: Iterable[Any], path: str | os.PathLike) -> Path:
    """Write an event log atomically, as JSON lines (``.jsonl``) or CSV (``.csv``).

    Each event is a mapping or any object (a dataclass, say) with the fields
    :data:`EVENT_FIELDS`: ``t_start``, ``t_end`` (s), ``kind`` (one of the spec's kinds),
    ``wheel`` (``fl`` .. ``rr``, a Wheel, or ``None`` / ``""`` for the whole vehicle),
    ``peak`` and ``message``. The whole vehicle is written as ``null`` in JSON lines and as
    an empty cell in CSV; a NaN peak as ``null`` / empty.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in EVENT_SUFFIXES:
        raise LogFormatError(f"unknown event log format {suffix!r}: expected .jsonl or .csv",
                             source=str(path))
    records = [_event_record(ev, i, str(path)) for i, ev in enumerate(events)]
    with atomic_output(path) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            if suffix == ".jsonl":
                for rec in records:
                    fh.write(json.dumps(_jsonable(rec), allow_nan=False) + "\n")
            else:
                writer = csv.writer(fh, lineterminator="\n")
                writer.writerow(EVENT_FIELDS)
                for rec in records:
                    writer.writerow(_csv_cell(rec[f]) for f in EVENT_FIELDS)
    return path


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def read_events(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Read an event log written by :func:`write_events` (or by hand to the spec).

    Returns one dict per event with the keys :data:`EVENT_FIELDS`: floats ``t_start``,
    ``t_end`` and ``peak`` (NaN when absent), strings ``kind`` and ``message``, and ``wheel``
    a wheel name or ``None`` for the whole vehicle. Errors name the record (1-based).
    """
    path = Path(path)
    source = str(path)
    suffix = path.suffix.lower()
    raw: list[Any] = []
    if suffix == ".jsonl":
        with open(path, encoding="utf-8") as fh:
            for lineno, line in enumerate(fh, start=1):
                if not line.strip():
                    continue
                try:
                    raw.append(json.loads(line))
                except json.JSONDecodeError as exc:
                    raise LogFormatError(f"line {lineno}: not valid JSON: {exc}",
                                         source=source, row=lineno) from None
                if not isinstance(raw[-1], dict):
                    raise LogFormatError(f"line {lineno}: expected a JSON object",
                                         source=source, row=lineno)
    elif suffix == ".csv":
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.DictReader(fh)
            missing = [f for f in EVENT_FIELDS if f not in (reader.fieldnames or [])]
            if missing:
                raise LogFormatError(f"event log lacks column {missing[0]!r}", source=source,
                                     column=missing[0])
            raw = list(reader)
    else:
        raise LogFormatError(f"unknown event log format {suffix!r}: expected .jsonl or .csv",
                             source=source)
    return [_event_record(rec, i, source) for i, rec in enumerate(raw)]
