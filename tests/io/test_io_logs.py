"""Sensor logs in and out: round trips, the spec's refusals (naming column and row),
dropouts, carried-through columns, atomic writes, the reference logs."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from io_helpers import synthetic_frame

from gripwatch.io import (
    LogFormatError,
    atomic_output,
    atomic_outputs,
    read_log,
    read_table,
    validate_frame,
    write_json,
    write_table,
)
from gripwatch.io.columns import (
    OPTIONAL_COLUMNS,
    REQUIRED_COLUMNS,
    SENSOR_COLUMN_NAMES,
    SENSOR_LOG_COLUMNS,
)

REFERENCE_LOGS = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "reference-logs"


def _write_csv_text(path: Path, df: pd.DataFrame) -> None:
    """Plain-text CSV written independently of write_table, with repr() floats."""
    lines = [",".join(df.columns)]
    for row in df.itertuples(index=False):
        lines.append(",".join("" if (isinstance(v, float) and np.isnan(v)) else
                              (repr(v) if isinstance(v, float) else str(v)) for v in row))
    path.write_text("\n".join(lines) + "\n")


def _spec_columns(df: pd.DataFrame) -> list[str]:
    return [c for c in df.columns if c in SENSOR_LOG_COLUMNS]


# --- round trips -----------------------------------------------------------------------------
def test_parquet_round_trip_is_bit_identical(tmp_path, frame):
    frame.loc[3, "omega_fl"] = np.nan
    path = write_table(frame, tmp_path / "log.parquet")
    log = read_log(path)
    for c in frame.columns:
        a, b = frame[c].to_numpy(), log.frame[c].to_numpy()
        assert b.dtype == np.float64
        assert np.array_equal(np.isnan(a), np.isnan(b)), c
        ok = ~np.isnan(a)
        assert np.array_equal(a[ok].view(np.int64), b[ok].view(np.int64)), c


def test_csv_round_trip_within_1e9(tmp_path, frame):
    frame.loc[7, "ay"] = np.nan
    path = write_table(frame, tmp_path / "log.csv")
    log = read_log(path)
    assert list(log.frame.columns) == list(frame.columns)
    np.testing.assert_allclose(log.frame.to_numpy(), frame.to_numpy(), rtol=1e-9, atol=0.0)
    assert log.dropouts["ay"] == 1
    # header line in plain names, one line per row
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(frame.columns)
    assert len(lines) == len(frame) + 1


def test_csv_written_by_hand_reads_like_parquet(tmp_path, frame):
    _write_csv_text(tmp_path / "hand.csv", frame)
    a = read_log(tmp_path / "hand.csv").frame
    b = read_log(write_table(frame, tmp_path / "log.parquet")).frame
    pd.testing.assert_frame_equal(a, b, check_exact=False, rtol=1e-12)


def test_sensorlog_summary_fields(tmp_path, frame):
    sensor_only = frame[list(REQUIRED_COLUMNS) + ["omega_fr", "brake_torque_rl"]]
    log = read_log(write_table(sensor_only, tmp_path / "s.csv"))
    assert log.optional_present == ("omega_fr", "brake_torque_rl")
    assert not log.has_truth and log.truth_columns == ()
    assert set(log.dropouts) == set(REQUIRED_COLUMNS[1:]) | {"omega_fr", "brake_torque_rl"}
    assert log.total_dropouts == 0
    assert log.source == str(tmp_path / "s.csv")
    # absent torques read as the spec's default 0 N m; an absent wheel speed is an error
    np.testing.assert_array_equal(log.sensor("drive_torque_fl"), np.zeros(len(frame)))
    with pytest.raises(KeyError, match="omega_fl"):
        log.sensor("omega_fl")
    omega = log.wheel_sensor("omega")
    assert omega.shape == (len(frame), 4)
    assert np.isnan(omega[:, 0]).all() and np.array_equal(omega[:, 1], frame["omega_fr"])
    full = read_log(write_table(frame, tmp_path / "f.parquet"))
    assert full.has_truth and full.optional_present == OPTIONAL_COLUMNS


def test_table_without_spec_checks(tmp_path):
    df = pd.DataFrame({"t": [0.0, 1.0], "vx": [1.5, np.nan], "vx_std": [0.1, 0.2]})
    for suffix in (".csv", ".parquet"):
        back = read_table(write_table(df, tmp_path / f"est{suffix}"))
        pd.testing.assert_frame_equal(back, df)


# --- what the spec accepts -------------------------------------------------------------------
def test_dropouts_are_counted_not_refused(tmp_path, frame):
    text_frame = frame.astype(object)
    text_frame.loc[4, "speed"] = ""
    text_frame.loc[5, "speed"] = "NaN"
    text_frame.loc[9, "omega_rr"] = "  "  # blanks: pyarrow refuses, the slow path reads
    text_frame.loc[2, "roll_rate"] = "nan"
    path = tmp_path / "drop.csv"
    path.write_text(text_frame.to_csv(index=False))
    log = read_log(path)
    assert log.dropouts["speed"] == 2
    assert log.dropouts["omega_rr"] == 1
    assert log.dropouts["roll_rate"] == 1
    assert log.dropouts["steer"] == 0
    assert np.isnan(log.frame["speed"].iloc[[4, 5]]).all()
    assert log.frame["speed"].dtype == np.float64


def test_non_uniform_sample_times(tmp_path, frame):
    rng = np.random.default_rng(1)
    frame["t"] = 3.0 + np.cumsum(rng.uniform(1e-4, 0.2, len(frame)))
    log = read_log(write_table(frame, tmp_path / "nu.csv"))
    np.testing.assert_array_equal(log.t, frame["t"].to_numpy())


def test_extra_columns_carried_through(tmp_path, frame):
    frame["lap"] = np.arange(len(frame)) // 10
    frame["driver_note"] = [f"note {i}, ok" for i in range(len(frame))]
    frame["engine_temp"] = 90.0 + np.arange(len(frame)) * 1e-3
    frame.loc[3, "engine_temp"] = 1e9  # out of any bound: not a spec column, so not checked
    for suffix in (".csv", ".parquet"):
        log = read_log(write_table(frame, tmp_path / f"x{suffix}"))
        assert log.frame["lap"].tolist() == frame["lap"].tolist()
        assert log.frame["lap"].dtype.kind == "i"
        assert log.frame["driver_note"].tolist() == frame["driver_note"].tolist()
        np.testing.assert_array_equal(log.frame["engine_temp"], frame["engine_temp"])
        assert "lap" not in log.dropouts


def test_validate_frame_accepts_other_numeric_dtypes(frame):
    df = frame[list(REQUIRED_COLUMNS)].copy()
    df["steer"] = df["steer"].astype(np.float32)
    df["speed"] = pd.array(np.round(df["speed"]).astype(int), dtype="Int64")
    df.loc[2, "speed"] = pd.NA
    df = df.set_index("t")  # t as the index is accepted too
    log = validate_frame(df)
    assert log.frame["steer"].dtype == np.float64 and log.frame["speed"].dtype == np.float64
    assert log.dropouts["speed"] == 1
    assert log.source == "<frame>"
    np.testing.assert_array_equal(log.t, frame["t"].to_numpy())


def test_validate_frame_does_not_modify_its_input(frame):
    df = frame.copy()
    df["ax"] = df["ax"].astype(object)
    validate_frame(df)
    assert df["ax"].dtype == object
    pd.testing.assert_frame_equal(df.astype({"ax": float}), frame)


# --- what the spec refuses, each naming the column and the row --------------------------------
def _row_text(k: int, dt: float = 0.01) -> str:
    """The message fragment for 0-based position k of a synthetic frame."""
    return f"row {k + 1} (t={dt * k:.6g} s)"


@pytest.mark.parametrize("suffix", [".csv", ".parquet", None])
@pytest.mark.parametrize("column", REQUIRED_COLUMNS)
def test_missing_required_column(tmp_path, frame, suffix, column):
    df = frame.drop(columns=[column])
    with pytest.raises(LogFormatError) as exc:
        if suffix is None:
            validate_frame(df)
        else:
            read_log(write_table(df, tmp_path / f"m{suffix}"))
    assert f"required column '{column}' missing" in str(exc.value)
    assert exc.value.column == column


@pytest.mark.parametrize("suffix", [".csv", ".parquet", None])
@pytest.mark.parametrize("column,k", [("ay", 16), ("steer", 0), ("omega_fl", 49),
                                      ("true_fz_rr", 30)])
def test_non_numeric_value_names_column_and_row(tmp_path, frame, suffix, column, k):
    df = frame.astype({column: object})
    df.loc[k, column] = "abc"
    with pytest.raises(LogFormatError) as exc:
        if suffix is None:
            validate_frame(df, source="mine")
        elif suffix == ".csv":
            _write_csv_text(tmp_path / "bad.csv", df)
            read_log(tmp_path / "bad.csv")
        else:
            read_log(write_table(df.astype({column: str}), tmp_path / "bad.parquet"))
    msg = str(exc.value)
    assert f"column '{column}'" in msg and "non-numeric value 'abc'" in msg
    assert _row_text(k) in msg
    assert exc.value.row == k + 1


def test_spec_example_row_17(tmp_path, frame):
    df = frame.astype({"ax": object})
    df.loc[16, "ax"] = "1.0.3"
    _write_csv_text(tmp_path / "bad.csv", df)
    with pytest.raises(LogFormatError, match=r"column 'ax'.*row 17 \(t=0\.16 s\)"):
        read_log(tmp_path / "bad.csv")


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
@pytest.mark.parametrize("k,delta", [(5, 0.0), (20, -0.5), (49, -1e-9)])
def test_time_not_strictly_increasing(tmp_path, frame, suffix, k, delta):
    frame.loc[k, "t"] = frame.loc[k - 1, "t"] + delta
    with pytest.raises(LogFormatError) as exc:
        read_log(write_table(frame, tmp_path / f"t{suffix}"))
    msg = str(exc.value)
    assert "column 't'" in msg and "not strictly increasing" in msg
    assert f"row {k + 1} " in msg and f"previous row {k} " in msg
    assert exc.value.row == k + 1


@pytest.mark.parametrize("cell", ["", "NaN", "inf"])
def test_time_missing_or_infinite_is_an_error(tmp_path, frame, cell):
    df = frame.astype({"t": object})
    df.loc[2, "t"] = cell
    path = tmp_path / "t.csv"
    path.write_text(df.to_csv(index=False))
    with pytest.raises(LogFormatError, match=r"column 't'.* at row 3$"):
        read_log(path)


@pytest.mark.parametrize("suffix", [".csv", ".parquet", None])
@pytest.mark.parametrize("column,value", [
    ("speed", 10_000.0),   # 10 km/s
    ("steer", 30.0),       # 30 rad
    ("yaw_rate", -6.0),
    ("ax", 80.0),
    ("omega_rl", 1e4),
    ("brake_torque_fr", -1.0),  # a magnitude: negative is refused
    ("drive_torque_fl", 3e4),
    ("pitch_rate", np.inf),
    ("true_radius_fl", -0.3),
    ("true_mu_rr", 7.0),
])
def test_out_of_physical_bounds(tmp_path, frame, suffix, column, value):
    k = 12
    frame.loc[k, column] = value
    with pytest.raises(LogFormatError) as exc:
        if suffix is None:
            validate_frame(frame)
        else:
            read_log(write_table(frame, tmp_path / f"b{suffix}"))
    msg = str(exc.value)
    assert f"column '{column}': value {value:.6g}" in msg
    assert _row_text(k) in msg and "outside the physical bounds" in msg
    assert exc.value.column == column and exc.value.row == k + 1


def test_bounds_are_inclusive(frame):
    for name in SENSOR_COLUMN_NAMES:
        col = SENSOR_LOG_COLUMNS[name]
        frame.loc[0, name] = col.lower
        frame.loc[1, name] = col.upper
    validate_frame(frame)


def test_boolean_column_refused(frame):
    frame["speed"] = frame["speed"] > 0
    with pytest.raises(LogFormatError, match="column 'speed': boolean"):
        validate_frame(frame)


def test_empty_file_and_no_rows(tmp_path, frame):
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(LogFormatError, match="empty file"):
        read_log(tmp_path / "empty.csv")
    (tmp_path / "header.csv").write_text(",".join(frame.columns) + "\n")
    with pytest.raises(LogFormatError, match="no data rows"):
        read_log(tmp_path / "header.csv")
    with pytest.raises(LogFormatError, match="no data rows"):
        read_log(write_table(frame.iloc[:0], tmp_path / "none.parquet"))


def test_other_unreadable_files(tmp_path, frame):
    with pytest.raises(FileNotFoundError):
        read_log(tmp_path / "absent.csv")
    (tmp_path / "log.txt").write_text("t\n0\n")
    with pytest.raises(LogFormatError, match="unknown log format"):
        read_log(tmp_path / "log.txt")
    (tmp_path / "junk.parquet").write_bytes(b"not parquet at all")
    with pytest.raises(LogFormatError, match="cannot read Parquet"):
        read_log(tmp_path / "junk.parquet")
    ragged = tmp_path / "ragged.csv"
    ragged.write_text("t,steer,speed,yaw_rate,ax,ay\n0,0,1,0,0,0\n0.1,0,1,0,0,0,9,9\n")
    with pytest.raises(LogFormatError, match="cannot parse CSV"):
        read_log(ragged)
    dup = tmp_path / "dup.csv"
    dup.write_text("t,steer,speed,yaw_rate,ax,ay,ax\n0,0,1,0,0,0,0\n")
    with pytest.raises(LogFormatError, match="duplicate column.*'ax'"):
        read_log(dup)


def test_header_with_spaces_and_bom(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_text("\ufefft, steer ,speed,yaw_rate,ax,ay\n0,0.1,20,0,0,0\n0.5,0.2,21,0,0,0\n",
                    encoding="utf-8")
    log = read_log(path)
    assert list(log.frame.columns) == ["t", "steer", "speed", "yaw_rate", "ax", "ay"]
    np.testing.assert_array_equal(log.frame["steer"], [0.1, 0.2])


# --- mapping files for CSV / Parquet -----------------------------------------------------------
def test_mapping_renames_and_scales_csv(tmp_path, frame):
    foreign = pd.DataFrame({
        "Time_ms": frame["t"] * 1000.0,
        "VehSpd": frame["speed"] * 3.6,
        "SWA": frame["steer"] * 180.0 / np.pi * 15.0,  # steering-wheel angle, deg, 15:1
        "Yaw": -frame["yaw_rate"] * 180.0 / np.pi,     # deg/s, right-positive logger
        "AccX": frame["ax"] / 9.80665,
        "ay": frame["ay"],
    })
    mapping = tmp_path / "map.toml"
    mapping.write_text(
        '[channels]\nt = "Time_ms"\nspeed = "VehSpd"\nsteer = "SWA"\nyaw_rate = "Yaw"\n'
        'ax = "AccX"\n\n[scale]\nt = "ms"\nspeed = "km/h"\n'
        f"steer = {np.pi / 180.0 / 15.0!r}\nyaw_rate = {-np.pi / 180.0!r}\nax = \"g\"\n"
    )
    log = read_log(write_table(foreign, tmp_path / "foreign.csv"), mapping=mapping)
    for c in REQUIRED_COLUMNS:
        np.testing.assert_allclose(log.frame[c], frame[c], rtol=1e-12, atol=1e-15, err_msg=c)


def test_mapping_errors_name_the_key(tmp_path, frame):
    path = write_table(frame[list(REQUIRED_COLUMNS)], tmp_path / "a.csv")
    with pytest.raises(LogFormatError, match="'Nope' \\(mapped to 'speed'\\) not in the file"):
        read_log(path, mapping={"channels": {"speed": "Nope"}})
    with pytest.raises(LogFormatError, match=r"\[scale\] speed: unknown unit 'furlong'"):
        read_log(path, mapping={"channels": {"speed": "speed"}, "scale": {"speed": "furlong"}})
    with pytest.raises(LogFormatError, match=r"\[scale\] ax: not a key of \[channels\]"):
        read_log(path, mapping={"channels": {"speed": "speed"}, "scale": {"ax": 2.0}})
    with pytest.raises(LogFormatError, match="unknown key"):
        read_log(path, mapping={"channel": {"speed": "speed"}})
    # a scaled value is checked against the bounds in SI, after scaling
    with pytest.raises(LogFormatError, match="column 'speed'"):
        read_log(path, mapping={"channels": {"speed": "speed"}, "scale": {"speed": 1e3}})


# --- atomic writes ---------------------------------------------------------------------------
def _failing_writer(real):
    def fail(table, where, *args, **kwargs):
        # write part of the real output, then fail as a full disk would
        real(table.slice(0, max(1, table.num_rows // 2)), where, *args, **kwargs)
        raise OSError(28, "No space left on device")
    return fail


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_failed_write_leaves_nothing(tmp_path, frame, monkeypatch, suffix):
    module, name = (pacsv, "write_csv") if suffix == ".csv" else (pq, "write_table")
    monkeypatch.setattr(module, name, _failing_writer(getattr(module, name)))
    target = tmp_path / f"log{suffix}"
    with pytest.raises(OSError, match="No space left"):
        write_table(frame, target)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_failed_write_keeps_existing_good_file(tmp_path, frame, monkeypatch, suffix):
    target = write_table(frame, tmp_path / f"log{suffix}")
    good = target.read_bytes()
    module, name = (pacsv, "write_csv") if suffix == ".csv" else (pq, "write_table")
    monkeypatch.setattr(module, name, _failing_writer(getattr(module, name)))
    with pytest.raises(OSError):
        write_table(frame * 2.0, target)
    assert target.read_bytes() == good
    assert list(tmp_path.iterdir()) == [target]
    monkeypatch.undo()
    read_log(target)  # still a complete log


def test_atomic_output_helper(tmp_path):
    target = tmp_path / "fig.png"
    with atomic_output(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png" and tmp.name.startswith(".")
        tmp.write_bytes(b"complete")
        assert not target.exists()
    assert target.read_bytes() == b"complete"
    umask = os.umask(0o022)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask  # not mkstemp's 0600
    with pytest.raises(RuntimeError), atomic_output(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("plotting failed")
    assert target.read_bytes() == b"complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png"]
    with atomic_output(tmp_path / "new" / "dir" / "m.json") as tmp:
        tmp.write_text("{}")
    assert (tmp_path / "new" / "dir" / "m.json").read_text() == "{}"


def test_write_json(tmp_path):
    obj = {"rmse": np.float64(0.25), "n": np.int64(3), "per_wheel": np.array([1.0, np.nan]),
           "ok": np.bool_(True), "path": Path("a/b"), "bad": float("inf")}
    path = write_json(obj, tmp_path / "metrics.json")
    import json
    back = json.loads(path.read_text())
    assert back == {"rmse": 0.25, "n": 3, "per_wheel": [1.0, None], "ok": True,
                    "path": "a/b", "bad": None}
    with pytest.raises(TypeError):
        write_json({"x": object()}, path)
    assert json.loads(path.read_text()) == back  # the failed write left the old file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]


# --- the reference logs from an independent model ---------------------------------------------
@pytest.mark.parametrize("name", ["brake-mu0.8", "ramp-steer-mu0.3"])
def test_reference_logs_load(name):
    path = REFERENCE_LOGS / name / "log.csv"
    if not path.is_file():
        pytest.skip(f"reference log {path} absent")
    log = read_log(path)
    assert log.has_truth
    assert {"true_vx", "true_fz_fl", "true_mu_rr"} <= set(log.truth_columns)
    assert log.optional_present == OPTIONAL_COLUMNS
    assert len(log) > 100 and np.all(np.diff(log.t) > 0)
    assert all(log.frame[c].dtype == np.float64 for c in log.frame.columns)
    # the independent model's static normal loads hold the car up: sum Fz ~ m g at t = 0
    fz0 = sum(log.frame[f"true_fz_{w}"].iloc[0] for w in ("fl", "fr", "rl", "rr"))
    assert 5_000 < fz0 < 30_000


def test_large_log_smoke(tmp_path):
    """A few thousand rows through both formats: the fast paths agree with each other."""
    df = synthetic_frame(5000, seed=3)
    a = read_log(write_table(df, tmp_path / "big.csv")).frame
    b = read_log(write_table(df, tmp_path / "big.parquet")).frame
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert _spec_columns(df) == list(df.columns)


def test_data_is_an_alias_of_frame(frame):
    log = validate_frame(frame)
    assert log.data is log.frame
    assert "omega_fl" in log and "gear" not in log and log.has("ax")


def test_several_outputs_are_written_together_or_not_at_all(tmp_path):
    est, events, metrics = tmp_path / "est.csv", tmp_path / "ev.jsonl", tmp_path / "m.json"
    with atomic_outputs([est, None, metrics]) as (a, b, c):
        assert b is None
        a.write_text("t\n0\n")
        c.write_text("{}")
        assert not est.exists() and not metrics.exists()
    assert est.exists() and metrics.exists()
    est.unlink()
    metrics.unlink()
    # the first output's rename fails (a folder appeared there after the check): the others
    # are not renamed either, and no temporary file stays
    with pytest.raises(OSError, match=f"cannot write {est}"), \
            atomic_outputs([est, events, metrics]) as (a, b, c):
        for tmp in (a, b, c):
            tmp.write_text("x")
        est.mkdir()
    assert not events.exists() and not metrics.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["est.csv"]
    # refused before any temporary file is made
    with pytest.raises(ValueError, match="same file"), atomic_outputs([events, events]):
        pass


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_a_required_sensor_without_any_value_is_refused(tmp_path, frame, suffix):
    frame["yaw_rate"] = np.nan
    with pytest.raises(LogFormatError, match="required column 'yaw_rate' has no value") as exc:
        read_log(write_table(frame, tmp_path / f"empty{suffix}"))
    assert exc.value.column == "yaw_rate"


def test_an_optional_sensor_without_any_value_is_taken_as_absent(frame):
    """Not a whole log of dropouts: the estimator would coast on wheel speeds it has not."""
    for w in ("fl", "fr", "rl", "rr"):
        frame[f"omega_{w}"] = np.nan
    frame.loc[3, "ay"] = np.nan  # a real dropout stays one
    with pytest.warns(UserWarning, match="taken as absent"):
        log = validate_frame(frame)
    assert "omega_fl" not in log.frame and "omega_fl" not in log.dropouts
    assert "omega_fl" not in log.optional_present
    assert log.dropouts["ay"] == 1


@pytest.mark.parametrize("sep, name", [(";", "semicolon"), ("\t", "tab")])
def test_a_log_with_another_separator_is_named_so(tmp_path, frame, sep, name):
    path = tmp_path / "other.csv"
    frame.to_csv(path, sep=sep, index=False)
    with pytest.raises(LogFormatError, match=f"looks {name}-separated"):
        read_log(path)


def test_float32_epoch_times_are_refused_with_the_reason(tmp_path, frame):
    frame["t"] = (frame["t"] + 1.7e9).astype(np.float32)
    path = tmp_path / "f32.parquet"
    frame.to_parquet(path)
    with pytest.raises(LogFormatError, match="float32: at t = 1.7e.09 s it tells times apart"):
        read_log(path)


def test_epoch_times_in_messages_keep_their_digits(frame):
    frame["t"] = frame["t"] + 1.7e9
    frame.loc[5, "t"] = frame.loc[4, "t"]
    with pytest.raises(LogFormatError, match=r"t=1700000000\.\d{3} s\): previous row 5 has"):
        validate_frame(frame)


def test_a_truncated_row_is_told_and_its_cells_are_dropouts(tmp_path, frame):
    path = write_table(frame, tmp_path / "ragged.csv")
    lines = path.read_text().splitlines()
    lines[8] = ",".join(lines[8].split(",")[:5])  # an interrupted write
    path.write_text("\n".join(lines) + "\n")
    with pytest.warns(UserWarning, match=r"a row has 5 of the header's \d+ fields"):
        log = read_log(path)
    assert len(log.frame) == len(frame) and np.isnan(log.frame.loc[7, "omega_fl"])


def test_float32_times_of_day_are_refused_and_a_short_log_from_zero_is_not(tmp_path, frame):
    day = frame.copy()
    day["t"] = (day["t"] + 50000.0).astype(np.float32)  # resolves 4 ms at 50000 s
    day.to_parquet(tmp_path / "day.parquet")
    with pytest.raises(LogFormatError, match="float32"):
        read_log(tmp_path / "day.parquet")
    start = frame.copy()
    start["t"] = start["t"].astype(np.float32)
    start.to_parquet(tmp_path / "start.parquet")
    assert len(read_log(tmp_path / "start.parquet").frame) == len(frame)


@pytest.mark.parametrize("column, value, unit", [("yaw_rate", 20.0, "deg/s"),
                                                 ("steer", 8.0, "steering-wheel angle"),
                                                 ("omega_fl", 900.0, "rpm")])
def test_an_out_of_bounds_value_names_the_likely_unit(frame, column, value, unit):
    frame.loc[4, column] = value
    with pytest.raises(LogFormatError, match=unit):
        validate_frame(frame)


def test_a_required_column_in_another_case_is_pointed_at(frame):
    frame = frame.rename(columns={"steer": "Steer"})
    with pytest.raises(LogFormatError, match="case-sensitive: 'Steer' for 'steer'"):
        validate_frame(frame)
