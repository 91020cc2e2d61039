"""Studies end to end: reproducible whatever the workers, failures recorded, resumable."""

from __future__ import annotations

import math

import pandas as pd
import pandas.testing as pdt
import pytest
from study_helpers import TINY_STUDY, reproducible, write_study

import gripwatch.simulation
from gripwatch.cli import main
from gripwatch.study import load_study, read_results, run_study
from gripwatch.study import sweep as sweep_module


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    """The tiny study run once in this process (workers=1)."""
    root = tmp_path_factory.mktemp("serial")
    path = write_study(root)
    text = run_study(path, root / "out", workers=1, progress=False)
    return path, root / "out", text


def test_table_has_a_row_per_run_with_inputs_and_metrics(serial_run):
    path, out, text = serial_run
    study = load_study(path)
    frame = read_results(out)
    assert len(frame) == study.total_runs == 8
    assert list(frame["run"]) == list(range(8))
    assert (frame["error"] == "").all(), frame["error"].tolist()
    plan = sweep_module.plan_runs(study)
    for row, spec in zip(frame.itertuples(index=False), plan, strict=True):
        assert row.maneuver == spec.maneuver and row.mu == spec.mu
        assert row.noise_seed == spec.noise_seed
    for k, v in plan[5].factors.items():
        assert frame.loc[5, f"factor.{k}"] == v
    for col in ("metrics.quantities.vx.rmse", "metrics.quantities.sideslip.rmse",
                "events.total.true", "events.friction_limit.detected", "duration",
                "seconds", "seconds_simulate"):
        assert col in frame, col
    assert frame["metrics.quantities.vx.rmse"].notna().all()
    # short maneuvers as asked: 3.15 s step steer, 3 s split brake
    assert frame["duration"].between(2.9, 3.2).all()
    assert (out / "figures" / "errors.png").stat().st_size > 1000
    assert (out / "figures" / "detection_vs_mu.png").is_file()
    assert (out / "figures" / "detection_vs_uncertainty.png").is_file()
    assert "study 'tiny': 8 runs" in text and "0 runs failed" in text


def test_same_table_with_two_workers(serial_run, tmp_path):
    path, out, _ = serial_run
    text = run_study(path, tmp_path / "two", workers=2, progress=False, figures=False)
    assert "2 local worker processes" in text
    pdt.assert_frame_equal(reproducible(read_results(out)),
                           reproducible(read_results(tmp_path / "two")))


def test_different_seed_gives_different_runs(tmp_path):
    study = load_study(write_study(tmp_path, TINY_STUDY.replace("seed = 7", "seed = 8")))
    other = sweep_module.plan_runs(study)
    base = sweep_module.plan_runs(load_study(write_study(tmp_path, name="b.toml")))
    assert all(a.factors["mass"] != b.factors["mass"] for a, b in zip(other, base, strict=True))


def test_a_run_that_raises_is_recorded_and_the_study_goes_on(tmp_path, monkeypatch):
    real = gripwatch.simulation.simulate
    doomed = sweep_module.plan_runs(load_study(write_study(tmp_path)))[4].noise_seed

    def flaky(*args, seed=0, **kwargs):
        if seed == doomed:
            raise FloatingPointError("injected failure")
        return real(*args, seed=seed, **kwargs)

    monkeypatch.setattr(gripwatch.simulation, "simulate", flaky)
    text = run_study(write_study(tmp_path), tmp_path / "out", workers=1, progress=False,
                     figures=False)
    frame = read_results(tmp_path / "out")
    assert len(frame) == 8
    assert frame.loc[4, "error"] == "FloatingPointError: injected failure"
    assert math.isnan(frame.loc[4, "metrics.quantities.vx.rmse"])
    assert math.isnan(frame.loc[4, "events.total.true"])
    others = frame.drop(index=4)
    assert (others["error"] == "").all() and others["metrics.quantities.vx.rmse"].notna().all()
    assert "1 runs failed" in text and "injected failure" in text


def test_an_impossible_sample_is_an_error_row(tmp_path):
    # a normal mass factor of mean 0.05 and sigma 0.2 is negative in some runs: those runs
    # fail in the vehicle checks, the others run
    text = TINY_STUDY.replace('mass = { distribution = "normal", sigma = 0.05 }',
                              'mass = { distribution = "normal", mean = 0.05, sigma = 0.2 }')
    run_study(write_study(tmp_path, text), tmp_path / "out", workers=1, progress=False,
              figures=False)
    frame = read_results(tmp_path / "out")
    negative = frame["factor.mass"] <= 0
    assert negative.any() and (~negative).any()
    assert frame.loc[negative, "error"].str.contains("mass").all()


def _stats(out):
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns)
            for p in sorted((out / "chunks").glob("chunk-*.parquet"))}


def test_resume_recomputes_only_the_missing_chunk(serial_run, tmp_path, monkeypatch):
    path, first_out, _ = serial_run
    out = tmp_path / "out"
    run_study(path, out, workers=1, progress=False, figures=False)
    before = _stats(out)
    assert len(before) == 3  # 8 runs in chunks of 3
    (out / "chunks" / "chunk-00001.parquet").unlink()

    computed = []
    real = sweep_module.run_chunk

    def counting(ctx, specs):
        computed.append([s.run for s in specs])
        return real(ctx, specs)

    monkeypatch.setattr(sweep_module, "run_chunk", counting)
    text = run_study(path, out, workers=1, progress=False, figures=False)
    assert computed == [[3, 4, 5]]
    assert "ran 1 chunks" in text and "2 chunks resumed" in text
    after = _stats(out)
    assert after["chunk-00000.parquet"] == before["chunk-00000.parquet"]
    assert after["chunk-00002.parquet"] == before["chunk-00002.parquet"]
    pdt.assert_frame_equal(reproducible(read_results(out)),
                           reproducible(read_results(first_out)))


def test_interrupted_study_leaves_no_table_and_resumes(tmp_path, monkeypatch):
    path = write_study(tmp_path)
    out = tmp_path / "out"
    real = sweep_module.run_chunk
    calls = []

    def interrupted(ctx, specs):
        calls.append(specs[0].run)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(ctx, specs)

    monkeypatch.setattr(sweep_module, "run_chunk", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_study(path, out, workers=1, progress=False, figures=False)
    assert not (out / "results.parquet").exists()
    assert [p.name for p in (out / "chunks").iterdir()] == ["chunk-00000.parquet"]
    monkeypatch.setattr(sweep_module, "run_chunk", real)
    text = run_study(path, out, workers=1, progress=False, figures=False)
    assert "ran 2 chunks" in text and "1 chunks resumed" in text
    assert len(read_results(out)) == 8


def test_a_damaged_chunk_is_recomputed(serial_run, tmp_path):
    path, first_out, _ = serial_run
    out = tmp_path / "out"
    run_study(path, out, workers=1, progress=False, figures=False)
    chunk = out / "chunks" / "chunk-00002.parquet"
    chunk.write_bytes(chunk.read_bytes()[:100])  # a truncated file
    text = run_study(path, out, workers=1, progress=False, figures=False)
    assert "ran 1 chunks" in text
    pdt.assert_frame_equal(reproducible(read_results(out)),
                           reproducible(read_results(first_out)))


def test_another_study_does_not_resume_from_these_results(serial_run, tmp_path):
    path, _, _ = serial_run
    out = tmp_path / "out"
    run_study(path, out, workers=1, progress=False, figures=False)
    other = write_study(tmp_path, TINY_STUDY.replace("mu = [0.5, 0.9]", "mu = [0.5, 0.8]"),
                        "other.toml")
    with pytest.raises(ValueError, match="different study"):
        run_study(other, out, workers=1, progress=False, figures=False)


def test_results_carry_the_study(serial_run):
    import json

    import pyarrow.parquet as pq

    path, out, _ = serial_run
    meta = pq.read_schema(out / "results.parquet").metadata
    assert json.loads(meta[b"gripwatch.study"])["seed"] == 7
    assert meta[b"gripwatch.digest"].decode() == load_study(path).digest()
    assert isinstance(read_results(out), pd.DataFrame)


def test_the_command_line_runs_and_resumes_a_study(serial_run, tmp_path, capsys):
    import shutil

    from gripwatch.cli import main

    path, first_out, _ = serial_run
    out = tmp_path / "out"
    shutil.copytree(first_out, out)
    (out / "results.parquet").unlink()
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "0 chunks" in printed and "3 chunks resumed" in printed
    pdt.assert_frame_equal(read_results(out), read_results(first_out))


def test_a_study_where_every_run_fails_still_reports(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("no simulator today")

    monkeypatch.setattr(gripwatch.simulation, "simulate", broken)
    text = run_study(write_study(tmp_path), tmp_path / "out", workers=1, progress=False,
                     figures=False)
    frame = read_results(tmp_path / "out")
    assert len(frame) == 8 and (frame["error"] == "RuntimeError: no simulator today").all()
    assert "8 runs failed" in text and text.failed == 8
    # the command line says so in its exit status (it was 0): scripts and CI can tell
    assert main(["sweep", str(write_study(tmp_path)), "--out", str(tmp_path / "out2"),
                 "--workers", "1"]) == 1


def test_a_folder_of_another_study_is_a_plain_error(tmp_path, capsys, serial_run):
    _, first_out, _ = serial_run
    other = TINY_STUDY.replace("runs = 2", "runs = 3")
    assert main(["sweep", str(write_study(tmp_path, other)), "--out", str(first_out),
                 "--workers", "1"]) == 1
    err = capsys.readouterr().err
    assert "holds the results of a different study" in err and "Traceback" not in err


def test_sensor_sets_are_compared_on_the_same_logs(tmp_path):
    text = TINY_STUDY.replace('maneuvers = ["step-steer", "split-brake"]',
                              'maneuvers = ["step-steer"]\nsensors = ["standard", "paper"]')
    text = text.replace("runs = 2", "runs = 1").replace(
        "[maneuver_options.split-brake]\nduration = 3.0\n", "")
    path = write_study(tmp_path, text)
    study = load_study(path)
    assert study.sensors == ("standard", "paper") and study.total_runs == 4
    out_text = run_study(path, tmp_path / "out", workers=1, progress=False, figures=False)
    frame = read_results(tmp_path / "out")
    assert list(frame["sensors"]) == ["standard", "paper"] * 2
    for mu in (0.5, 0.9):
        pair = frame[frame["mu"] == mu]
        # the same true car, noise and so the same true events ...
        same = [c for c in frame.columns if c.startswith("factor.")] + [
            "noise_seed", "duration", "events.total.true"]
        assert (pair[same].nunique() == 1).all()
        # ... estimated with two sensor sets
        assert pair["metrics.quantities.vx.rmse"].nunique() == 2
    assert "sensors" in out_text


def test_results_of_another_gripwatch_version_are_not_resumed(serial_run, tmp_path, capsys):
    import json
    import shutil

    path, first_out, _ = serial_run
    out = tmp_path / "old"
    shutil.copytree(first_out, out)
    manifest = json.loads((out / "study.json").read_text())
    manifest["gripwatch"] = "0.0.0-old"
    (out / "study.json").write_text(json.dumps(manifest))
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 1
    assert "gripwatch 0.0.0-old" in capsys.readouterr().err
