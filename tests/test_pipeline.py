"""End to end through the command line: simulate -> estimate -> detect -> report."""

from __future__ import annotations

import json
import re

import pandas as pd
import pytest

from gripwatch.cli import main


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pipeline")
    log = folder / "log.csv"
    assert main(["simulate", "--maneuver", "lane-change", "--mu", "0.8", "--seed", "5",
                 "--out", str(log)]) == 0
    return folder, log


def test_estimate_writes_the_spec_estimate_log_and_metrics(run, capsys):
    folder, log = run
    est = folder / "est.parquet"
    metrics = folder / "metrics.json"
    events = folder / "events.jsonl"
    assert main(["estimate", str(log), "--out", str(est), "--metrics", str(metrics),
                 "--events", str(events)]) == 0
    out = capsys.readouterr().out
    assert "RMSE" in out
    assert "learnt at the end: mass" in out and "road force" in out
    frame = pd.read_parquet(est)
    for name in ("vx", "vy", "roll", "pitch", "sideslip", "ltr"):
        assert name in frame.columns
    for w in ("fl", "fr", "rl", "rr"):
        for q in ("omega", "radius", "fx", "fy", "fz", "mu"):
            assert f"{q}_{w}" in frame.columns and f"{q}_{w}_std" in frame.columns
        assert f"mu_used_{w}" in frame.columns and f"utilization_{w}" in frame.columns
    assert len(frame) == len(pd.read_csv(log))
    data = json.loads(metrics.read_text())
    assert data  # a table of metrics, since the log has truth
    lines = events.read_text().splitlines()
    assert all({"t_start", "t_end", "kind", "wheel", "peak", "message"} <= set(json.loads(x))
               for x in lines)


def test_detect_scores_against_the_truth(run, capsys):
    folder, log = run
    est = folder / "est2.parquet"
    assert main(["estimate", str(log), "--out", str(est)]) == 0
    capsys.readouterr()
    assert main(["detect", str(est), "--out", str(folder / "ev.csv"), "--log", str(log),
                 "--metrics", str(folder / "scores.json")]) == 0
    out = capsys.readouterr().out
    assert "friction_limit" in out and "false alarms" in out
    scores = json.loads((folder / "scores.json").read_text())
    assert scores["by_kind"]["friction_limit"]["true"] >= 1


def test_report_is_one_self_contained_html_file(run):
    folder, log = run
    est = folder / "est3.parquet"
    events = folder / "ev3.jsonl"
    assert main(["estimate", str(log), "--out", str(est), "--events", str(events)]) == 0
    html = folder / "report.html"
    assert main(["report", str(log), str(est), "--events", str(events), "--out",
                 str(html)]) == 0
    text = html.read_text()
    assert "<img" in text or "<svg" in text
    assert not re.search(r"""(src|href)=["']https?://""", text)
    # the events file holds the spec's six fields; the report still tells the events that
    # reached the limit from the warnings, as the detector did
    from gripwatch.detection import detect

    found = detect(pd.read_parquet(est))
    n_limit = sum(e.severity == "limit" for e in found)
    assert n_limit >= 1
    detected = text.split("<h2>Events</h2>")[1].split("<h3>")[0]
    assert detected.count('<tr class="limit">') == n_limit
    assert detected.count('<tr class="warning">') == len(found) - n_limit


def test_a_bad_log_is_refused_naming_column_and_row(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,steer,speed,yaw_rate,ax,ay\n0,0,20,0,0,0\n0.01,0,abc,0,0,0\n")
    out = tmp_path / "est.csv"
    assert main(["estimate", str(bad), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "speed" in err and "row 2" in err
    assert not out.exists()
