"""The main job: ``gripwatch demo`` end to end."""

from __future__ import annotations

import json

from gripwatch.cli import main


def test_demo_writes_logs_figures_reports_and_a_summary(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "lane-change-mu0.8" in printed and "peak mu" in printed and "lift" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"lane-change-mu0.8", "ramp-steer-mu0.3", "j-turn-mu1.0"}
    for name in summary:
        folder = out / name
        for file in ("log.csv", "estimate.csv", "events.jsonl", "metrics.json", "report.html"):
            assert (folder / file).stat().st_size > 0, f"{name}/{file}"
        assert len(list((folder / "figures").glob("*.png"))) >= 7
        assert len(list((folder / "figures").glob("*.svg"))) >= 7
    # The paper's headline: peak friction identified near the true 0.8 in the lane change.
    lane = summary["lane-change-mu0.8"]
    assert lane["mu_true"] == 0.8
    assert abs(lane["mu_estimate"] - 0.8) <= 0.1
    # The J-turn lifts wheels and the detector says so.
    assert "wheel_lift" in summary["j-turn-mu1.0"]["kinds"]


def test_the_background_compile_covers_the_demos_kernels():
    """The demo's second process compiles the estimator for the demo's own logs: after it,
    estimating a simulated log compiles nothing new (numba keeps one entry per signature)."""
    import warnings

    from gripwatch.demo import compile_estimation
    from gripwatch.detection import detector, margins
    from gripwatch.estimation import estimate, estimator
    from gripwatch.model.params import load_vehicle
    from gripwatch.simulation import simulate

    compile_estimation()
    kernels = [estimator.run_kernel] + [f for m in (detector, margins)
                                        for f in vars(m).values() if hasattr(f, "signatures")]
    compiled = {id(f): len(f.signatures) for f in kernels}
    assert compiled[id(estimator.run_kernel)] >= 1
    car = load_vehicle()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulate("step-steer", mu=0.8, vehicle=car, start=0.1, rise_time=0.1, hold=0.3)
        detector.detect(estimate(log, car, sensors="standard").frame)  # short: it says so
    assert {id(f): len(f.signatures) for f in kernels} == compiled


def test_the_demo_draws_its_figures_itself_on_one_core(tmp_path, monkeypatch):
    """Without a second core there is no worker pool: the same files, drawn in process."""
    from gripwatch import demo

    monkeypatch.setattr(demo, "_render_pool", lambda: None)
    monkeypatch.setattr(demo, "RUNS", demo.RUNS[:1])
    monkeypatch.setattr(demo, "_compile_estimation_elsewhere", lambda: None)
    out = tmp_path / "demo"
    printed = demo.run_demo(out)
    assert "lane-change-mu0.8" in printed
    folder = out / "lane-change-mu0.8"
    assert len(list((folder / "figures").glob("*.png"))) == 7
    assert len(list((folder / "figures").glob("*.svg"))) == 7
    html = (folder / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 7
