"""Bad or mismatched input through the command line: a clear error, a non-zero exit, no
output that looks whole; and inputs that look odd but are usable."""

from __future__ import annotations

import os
import shutil
import time

import numpy as np
import pandas as pd
import pytest

from gripwatch.cli import main
from gripwatch.model.params import default_vehicle_path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A short simulated lane change, its estimate (CSV), and a 300-row prefix of the log."""
    folder = tmp_path_factory.mktemp("inputs")
    log = folder / "log.csv"
    assert main(["simulate", "--maneuver", "lane-change", "--mu", "0.8", "--seed", "3",
                 "--out", str(log)]) == 0
    est = folder / "est.csv"
    assert main(["estimate", str(log), "--out", str(est)]) == 0
    short = folder / "short.csv"
    pd.read_csv(log).iloc[:300].to_csv(short, index=False)
    return folder, log, est, short


def _error(capsys) -> str:
    return capsys.readouterr().err


def test_detect_refuses_an_estimate_without_a_column_it_needs(files, tmp_path, capsys):
    """Without ``mu_fl`` the detector would judge no wheel's friction (it returned the
    other events and exit 0); now the column is named."""
    _, log, est, _ = files
    frame = pd.read_csv(est).drop(columns=["mu_fl"])
    bad = tmp_path / "no_mu.csv"
    frame.to_csv(bad, index=False)
    out = tmp_path / "ev.jsonl"
    assert main(["detect", str(bad), "--out", str(out)]) == 1
    assert "'mu_fl'" in _error(capsys) and not out.exists()
    # a sensor log given where the estimate belongs
    assert main(["detect", str(log), "--out", str(out)]) == 1
    assert "this is a sensor log" in _error(capsys) and not out.exists()


def test_detect_names_the_column_and_row_of_a_bad_estimate_cell(files, tmp_path, capsys):
    _, _, est, _ = files
    frame = pd.read_csv(est)
    frame["fz_fl"] = frame["fz_fl"].astype(object)
    frame.loc[41, "fz_fl"] = "zz"
    bad = tmp_path / "zz.csv"
    frame.to_csv(bad, index=False)
    assert main(["detect", str(bad), "--out", str(tmp_path / "ev.jsonl")]) == 1
    err = _error(capsys)
    assert "'fz_fl'" in err and "row 42" in err and "'zz'" in err
    frame = pd.read_csv(est)
    frame.loc[10, "t"] = frame.loc[9, "t"]
    frame.to_csv(bad, index=False)
    assert main(["detect", str(bad), "--out", str(tmp_path / "ev.jsonl")]) == 1
    assert "not strictly increasing" in _error(capsys)
    frame.iloc[:0].to_csv(bad, index=False)
    assert main(["detect", str(bad), "--out", str(tmp_path / "ev.jsonl")]) == 1
    assert "no data rows" in _error(capsys)


def test_an_estimate_is_scored_only_against_its_own_log(files, tmp_path, capsys):
    _, _, est, short = files
    out = tmp_path / "ev.jsonl"
    assert main(["detect", str(est), "--out", str(out), "--log", str(short)]) == 1
    assert "not an estimate of that log" in _error(capsys) and not out.exists()
    assert main(["report", str(short), str(est), "--out", str(tmp_path / "r.html")]) == 1
    assert "not an estimate of that log" in _error(capsys)
    assert not (tmp_path / "r.html").exists()


def test_detect_writes_nothing_when_its_scores_cannot_be_written(files, tmp_path, capsys):
    _, log, est, _ = files
    out = tmp_path / "ev.jsonl"
    blocker = tmp_path / "blocker"
    blocker.write_text("a file where a folder should be")
    assert main(["detect", str(est), "--out", str(out), "--log", str(log),
                 "--metrics", str(blocker / "scores.json")]) == 1
    err = _error(capsys)
    assert "cannot write" in err and "scores.json" in err and ".tmp" not in err
    assert not out.exists()
    assert main(["detect", str(est), "--out", str(out), "--metrics",
                 str(tmp_path / "s.json")]) == 1  # scores need the log
    assert "--log" in _error(capsys) and not out.exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_an_unwritable_output_is_named_not_its_temporary_file(files, tmp_path, capsys):
    _, log, _, _ = files
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert main(["estimate", str(log), "--out", str(locked / "est.csv")]) == 1
        err = _error(capsys)
        assert f"cannot write {locked / 'est.csv'}" in err and ".tmp" not in err
    finally:
        locked.chmod(0o755)


def test_thresholds_without_an_event_log_are_refused(files, tmp_path, capsys):
    _, log, _, _ = files
    out = tmp_path / "est.csv"
    assert main(["estimate", str(log), "--out", str(out), "--thresholds", "x.toml"]) == 1
    assert "--events" in _error(capsys) and not out.exists()


@pytest.mark.parametrize("bad", ["0", "-100", "nan", "inf", "fast"])
def test_a_bad_log_rate_is_a_usage_error(bad, tmp_path, capsys):
    out = tmp_path / "log.csv"
    assert main(["simulate", "--maneuver", "brake", "--rate", bad, "--out", str(out)]) == 2
    err = _error(capsys)
    assert "--rate" in err and "Traceback" not in err and not out.exists()


def test_a_long_gap_restarts_the_filter_instead_of_integrating_across_it(files, tmp_path,
                                                                        capsys):
    """10^4 s between two samples (a logger pause): the estimate takes as long as without
    the gap (sub-stepping across it took 6 times as long; 10^6 s would have taken 15 min)
    and says that the filter restarted."""
    _, _, _, short = files
    frame = pd.read_csv(short)
    frame.loc[150:, "t"] += 1.0e4
    gap = tmp_path / "gap.csv"
    frame.to_csv(gap, index=False)
    out = tmp_path / "est.csv"
    assert main(["estimate", str(short), "--out", str(out)]) == 0  # warm
    capsys.readouterr()
    t0 = time.perf_counter()
    assert main(["estimate", str(gap), "--out", str(out)]) == 0
    took = time.perf_counter() - t0
    captured = capsys.readouterr()
    assert "restarted after 1 gap" in captured.out
    # the command line prints a warning as its own line, not Python's source location
    assert "gripwatch estimate: warning:" in captured.err and "the filter restarts" in captured.err
    assert f"{gap}: a gap of more than 2 s" in captured.err  # names the file
    assert took < 5.0  # 1e6 sub-steps would take far longer on any machine
    est = pd.read_csv(out)
    after = est.iloc[150:]
    assert np.isfinite(after["vx"]).all()
    assert abs(after["vx"].iloc[0] - frame["speed"].iloc[150]) < 1.0  # started from it


def test_a_time_column_that_is_a_duration_is_read_in_seconds(files, tmp_path, capsys):
    _, _, _, short = files
    frame = pd.read_csv(short)
    frame["t"] = pd.to_timedelta(frame["t"], unit="s")
    path = tmp_path / "td.parquet"
    frame.to_parquet(path)
    out = tmp_path / "est.csv"
    assert main(["estimate", str(path), "--out", str(out)]) == 0
    assert pd.read_csv(out)["t"].iloc[-1] == pytest.approx(
        frame["t"].iloc[-1].total_seconds())


def test_a_time_column_in_milliseconds_is_refused(files, tmp_path, capsys):
    _, _, _, short = files
    frame = pd.read_csv(short)
    frame["t"] *= 1000.0
    path = tmp_path / "ms.csv"
    frame.to_csv(path, index=False)
    out = tmp_path / "est.csv"
    assert main(["estimate", str(path), "--out", str(out)]) == 1
    assert "milliseconds" in _error(capsys) and not out.exists()


def test_a_copied_vehicle_file_without_its_tire_file_serves_the_estimator(files, tmp_path,
                                                                         capsys):
    """The .tir file is the simulator's: the estimator needs the radius and stiffness."""
    _, _, _, short = files
    car = tmp_path / "car.toml"
    shutil.copy(default_vehicle_path(), car)
    out = tmp_path / "est.csv"
    assert main(["estimate", str(short), "--vehicle", str(car), "--out", str(out)]) == 0
    assert main(["params", "show", str(car)]) == 0
    capsys.readouterr()
    assert main(["simulate", "--maneuver", "brake", "--vehicle", str(car), "--out",
                 str(tmp_path / "log.csv")]) == 1
    err = _error(capsys)
    assert "property_file" in err and "does not exist" in err


def test_outputs_that_cannot_all_be_written_are_refused_before_the_work(files, tmp_path,
                                                                       capsys):
    """A folder where the estimate log should go left the events and metrics written; a
    bad event suffix was found after the whole estimate; one file for two outputs was
    silently overwritten. Now none of them gets as far as writing anything."""
    _, log, est, _ = files
    folder = tmp_path / "est.csv"
    folder.mkdir()
    events, metrics = tmp_path / "ev.jsonl", tmp_path / "m.json"
    cases = [
        (["estimate", str(log), "--out", str(folder), "--events", str(events),
          "--metrics", str(metrics)], "it is a folder"),
        (["estimate", str(log), "--out", str(tmp_path / "e.csv"), "--events",
          str(tmp_path / "ev.txt")], "must end in .jsonl or .csv"),
        (["estimate", str(log), "--out", str(tmp_path / "e.csv"), "--metrics",
          str(tmp_path / "e.csv")], "the same file"),
        (["detect", str(est), "--out", str(folder), "--log", str(log), "--metrics",
          str(metrics)], "it is a folder"),
        (["detect", str(est), "--out", str(tmp_path / "d"), "--log", str(log)],
         "must end in .jsonl or .csv"),
    ]
    for argv, message in cases:
        assert main(argv) == 1, argv
        err = _error(capsys)
        assert message in err and ".tmp" not in err, (argv, err)
        assert not events.exists() and not metrics.exists()
        assert not (tmp_path / "e.csv").exists()
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary file left behind


def test_sigterm_takes_the_way_out_of_ctrl_c(monkeypatch, capsys):
    """timeout, CI and schedulers stop a run with SIGTERM: it unwinds as Ctrl-C does (a
    sweep's worker pool shut down, its temporary files removed), exit 143."""
    import signal

    import gripwatch.cli as cli

    unwound = []

    def long_command(args):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5.0)
            return 0
        finally:
            unwound.append(True)

    monkeypatch.setitem(cli.COMMANDS, "params", long_command)
    before = signal.getsignal(signal.SIGTERM)
    assert main(["params", "show"]) == 143
    assert unwound == [True] and "terminated" in _error(capsys)
    assert signal.getsignal(signal.SIGTERM) is before  # restored for the caller
