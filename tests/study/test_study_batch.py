"""Batches of logs: a row per log, a corrupt log is an error row, a rerun resumes."""

from __future__ import annotations

import pandas as pd
import pytest

from gripwatch.api import expand_logs
from gripwatch.io import read_events, read_table, write_table
from gripwatch.simulation import simulate
from gripwatch.study import estimate_batch


@pytest.fixture(scope="module")
def log_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("logs")
    a = simulate("step-steer", mu=0.9, seed=1, hold=1.5)
    b = simulate("split-brake", mu=0.8, seed=2, duration=2.5)
    write_table(a, folder / "a-step.parquet")
    write_table(b, folder / "b-split.csv")
    (folder / "c-corrupt.parquet").write_bytes(b"PAR1 this is not a parquet file")
    return folder, [len(a), len(b)]


def test_batch_over_a_folder(log_folder, tmp_path):
    log_folder, lengths = log_folder
    out = tmp_path / "out"
    text = estimate_batch(expand_logs([log_folder]), out, workers=2, progress=False)
    table = read_table(out / "batch.parquet")
    assert list(table["log"].map(lambda p: p.rsplit("/", 1)[-1])) == [
        "a-step.parquet", "b-split.csv", "c-corrupt.parquet"]
    good, bad = table.iloc[:2], table.iloc[2]
    assert (good["error"] == "").all(), good["error"].tolist()
    assert list(good["samples"]) == lengths
    assert good["metrics.quantities.vx.rmse"].notna().all()
    assert "events.total.true" in table and good["events.total.true"].notna().all()
    assert bad["error"] and bad["samples"] == 0 and pd.isna(bad["metrics.quantities.vx.rmse"])
    for stem, n in zip(("a-step", "b-split"), lengths, strict=True):
        assert len(read_table(out / f"{stem}.estimate.parquet")) == n
        assert isinstance(read_events(out / f"{stem}.events.jsonl"), list)
    assert not (out / "c-corrupt.estimate.parquet").exists()
    assert "3 logs" in text and "1 failed" in text
    # the failure in full, not cut at the table's width
    assert f"failed: {bad['log']}: {bad['error']}" in text

    again = estimate_batch(expand_logs([log_folder]), out, workers=1, progress=False)
    assert "0 chunks run, 1 resumed" in again
    pd.testing.assert_frame_equal(read_table(out / "batch.parquet"), table)


def test_repeated_stems_get_distinct_outputs(log_folder, tmp_path):
    log_folder, _ = log_folder
    other = tmp_path / "other"
    other.mkdir()
    (other / "a-step.parquet").write_bytes((log_folder / "a-step.parquet").read_bytes())
    out = tmp_path / "out"
    estimate_batch([log_folder / "a-step.parquet", other / "a-step.parquet"], out, workers=1,
                   progress=False)
    assert (out / "a-step-1.estimate.parquet").is_file()
    assert (out / "a-step-2.estimate.parquet").is_file()
    table = read_table(out / "batch.parquet")
    assert (table["error"] == "").all()
    # the same log twice gives the same estimate
    pd.testing.assert_frame_equal(read_table(out / "a-step-1.estimate.parquet"),
                                  read_table(out / "a-step-2.estimate.parquet"))


def test_the_command_line_estimates_a_folder(log_folder, tmp_path, capsys):
    from gripwatch.cli import main

    log_folder, _ = log_folder
    out = tmp_path / "cli"
    # the folder holds a corrupt log: the batch goes on past it, writes its table, and the
    # exit status says that a log failed (scripts and CI can tell)
    assert main(["estimate", str(log_folder), "--out", str(out), "--workers", "1"]) == 1
    captured = capsys.readouterr()
    assert "estimated 3 logs" in captured.out
    assert "1 log(s) could not be estimated" in captured.err
    assert len(read_table(out / "batch.parquet")) == 3
    good = tmp_path / "good"
    good.mkdir()
    (good / "a-step.parquet").write_bytes((log_folder / "a-step.parquet").read_bytes())
    assert main(["estimate", str(good), "--out", str(tmp_path / "cli2"), "--workers", "1"]) == 0


def test_a_batch_refuses_the_options_of_one_log(log_folder, tmp_path, capsys):
    """--metrics and --events name one log's files: silently ignored in a batch before."""
    from gripwatch.cli import main

    log_folder, _ = log_folder
    for option in ("--metrics", "--events"):
        target = tmp_path / ("m.json" if option == "--metrics" else "e.jsonl")
        assert main(["estimate", str(log_folder), "--out", str(tmp_path / "o"), option,
                     str(target)]) == 1
        err = capsys.readouterr().err
        assert "batch.parquet" in err and "--metrics name the files of one log" in err
        assert not (tmp_path / "o").exists()


def test_a_logs_warnings_go_into_its_row_and_the_summary(tmp_path):
    folder = tmp_path / "logs"
    folder.mkdir()
    log = simulate("step-steer", mu=0.9, seed=1, hold=1.5)
    paused = log[(log["t"] < 1.0) | (log["t"] >= 1.5)].reset_index(drop=True)
    write_table(paused, folder / "paused.parquet")
    text = estimate_batch(expand_logs([folder]), tmp_path / "out", workers=1, progress=False)
    row = read_table(tmp_path / "out" / "batch.parquet").iloc[0]
    assert "no samples between t = 0.99-1.5 s" in row["warnings"] and row["error"] == ""
    assert "warning: " in text and "no samples between" in text
