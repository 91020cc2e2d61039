"""The HTML report: self-contained, images embedded, events and metrics included."""

from __future__ import annotations

import re

from gripwatch.detection.detector import detect, true_events
from gripwatch.report.html import write_report


def test_report_self_contained(tmp_path, brake_log, brake_estimate):
    events = detect(brake_estimate)
    assert events  # the fake estimate of this braking crosses the warning level
    metrics = {"rmse": {"vx": {"value": 0.05, "unit": "m/s"}, "fz_fl": {"value": 99.0,
                                                                          "unit": "N"}},
               "nees_mean": 1.03}
    out = write_report(brake_log, brake_estimate, events, tmp_path / "r.html", metrics,
                       title="brake test", vehicle_name="commonroad-mb-vehicle2",
                       true_events=true_events(brake_log))
    text = out.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert not re.search(r"https?://", text)
    assert "<script" not in text and "<link" not in text and "@import" not in text
    srcs = re.findall(r'src="([^"]*)"', text)
    assert len(srcs) == 7 and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert all(len(s) > 5000 for s in srcs)
    for e in events:
        assert e.message.replace("'", "&#x27;") in text
    assert "commonroad-mb-vehicle2" in text and "brake test" in text
    assert "fz_fl" in text and "nees_mean" in text and "Event scores" in text
    assert "duration [s]" in text and "5.58" in text
    assert "friction.warning" in text and "thresholds.toml" in text
    assert not list(tmp_path.glob(".*tmp*"))


def test_report_without_truth_or_events(tmp_path, brake_log, brake_estimate_no_std):
    real = brake_log[[c for c in brake_log.columns if not c.startswith("true_")]]
    out = write_report(real, brake_estimate_no_std, [], tmp_path / "r.html")
    text = out.read_text(encoding="utf-8")
    assert "No events." in text and "Event scores" not in text
    assert not re.search(r"https?://", text)


def test_report_embeds_png_bytes_given_instead_of_figures(tmp_path, brake_log, brake_estimate):
    import base64

    png = b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4  # any bytes: embedded as they are
    out = write_report(brake_log, brake_estimate, [], tmp_path / "r.html",
                       figures={"friction": png})
    srcs = re.findall(r'src="data:image/png;base64,([^"]*)"', out.read_text(encoding="utf-8"))
    assert srcs == [base64.b64encode(png).decode("ascii")]


def test_report_metrics_read_as_the_figures_do(tmp_path, brake_log, brake_estimate):
    """Angles in degrees (as in the figures; the metrics file keeps rad), the event scores
    in their own table only (not again with their raw match indices), the peak-friction
    columns explained."""
    from gripwatch.estimation.metrics import estimation_metrics
    from gripwatch.model.params import load_vehicle

    metrics = estimation_metrics(brake_log, brake_estimate, load_vehicle())
    metrics["events"] = {"by_kind": {}, "total": {}, "matches": [[0, 0], [1, 2]]}
    out = write_report(brake_log, brake_estimate, [], tmp_path / "r.html", metrics)
    text = out.read_text(encoding="utf-8")
    quantities = text.split("<h3>quantities</h3>")[1].split("<h3>")[0]
    row = re.search(r"<tr><td class=\"text\">roll</td>(.*?)</tr>", quantities).group(1)
    assert "deg" in row and "rad" not in row
    value = float(re.findall(r"<td>([-0-9.e]+)</td>", row)[0])
    assert abs(value - 180.0 / 3.141592653589793 * metrics["quantities"]["roll"]["rmse"]) \
        < 1e-3 * value + 1e-12
    assert "matches" not in text
    assert "coverage_2sigma: share with the truth inside" in text
