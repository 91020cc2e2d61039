"""The command line as a function: exit codes, outputs, messages."""

from __future__ import annotations

import pandas as pd

from gripwatch.cli import main


def test_params_show_prints_every_value_with_unit_and_symbol(capsys):
    assert main(["params", "show"]) == 0
    out = capsys.readouterr().out
    assert "mass.total" in out and "1993 kg" in out and "m_b" in out
    assert "suspension.damping_rear" in out and "N s/m" in out


def test_simulate_writes_a_spec_log(tmp_path, capsys):
    out = tmp_path / "log.parquet"
    assert main(["simulate", "--maneuver", "step-steer", "--mu", "0.5", "--seed", "2",
                 "--out", str(out)]) == 0
    frame = pd.read_parquet(out)
    for col in ("t", "steer", "speed", "yaw_rate", "ax", "ay", "true_fz_rr", "true_mu_fl"):
        assert col in frame.columns
    assert frame["true_mu_fl"].iloc[0] == 0.5
    assert "wrote" in capsys.readouterr().out


def test_every_standard_maneuver_is_a_command_line_choice():
    from gripwatch.cli import MANEUVER_NAMES
    from gripwatch.scenarios.maneuvers import MANEUVERS

    assert MANEUVER_NAMES == tuple(MANEUVERS)


def test_estimate_tells_the_sensor_offsets_and_the_time_at_rest(tmp_path, capsys):
    log = tmp_path / "town.parquet"
    assert main(["simulate", "--maneuver", "start-stop", "--seed", "1", "--out", str(log)]) == 0
    capsys.readouterr()
    assert main(["estimate", str(log), "--out", str(tmp_path / "est.parquet")]) == 0
    out = capsys.readouterr().out
    offsets = next(line for line in out.splitlines()
                   if line.startswith("sensor offsets at the end:"))
    assert "yaw_rate" in offsets and "steer" in offsets and "rad/s" in offsets
    assert "at rest for" in out


def test_simulate_without_noise_logs_the_truth(tmp_path):
    out = tmp_path / "log.csv"
    assert main(["simulate", "--maneuver", "step-steer", "--no-noise", "--out", str(out)]) == 0
    frame = pd.read_csv(out)
    assert (frame["yaw_rate"] - frame["true_yaw_rate"]).abs().max() < 1e-12


def test_simulate_on_a_grade(tmp_path, capsys):
    """Up 4 %: the driver pushes harder than on the flat (m g sin(theta) = 782 N once its
    speed control has caught up; within the first second about half of it); a scenario
    file takes its grade from its own [road] table."""
    force = {}
    for grade in ("0", "0.04"):
        out = tmp_path / f"log{grade}.csv"
        assert main(["simulate", "--maneuver", "brake", "--grade", grade, "--no-noise",
                     "--out", str(out)]) == 0
        frame = pd.read_csv(out)
        cruise = frame["t"] < 1.0
        force[grade] = sum(frame[f"true_fx_{w}"][cruise].mean() for w in ("fl", "fr", "rl",
                                                                          "rr"))
    assert 300.0 < force["0.04"] - force["0"] < 900.0
    scenario = tmp_path / "s.toml"
    scenario.write_text('duration = 1.0\ninitial_speed = 20.0\n[road]\ngrade = 0.02\n')
    assert main(["simulate", "--scenario", str(scenario), "--grade", "0.04",
                 "--out", str(tmp_path / "s.csv")]) == 1
    assert "[road] table" in capsys.readouterr().err


def test_bad_input_gives_a_clear_error_and_no_output(tmp_path, capsys):
    out = tmp_path / "log.csv"
    assert main(["simulate", "--maneuver", "brake", "--vehicle", str(tmp_path / "none.toml"),
                 "--out", str(out)]) == 1
    assert "none.toml" in capsys.readouterr().err
    assert not out.exists()
    assert main(["simulate", "--maneuver", "brake", "--out", str(tmp_path / "x.txt")]) == 1
    assert ".csv or .parquet" in capsys.readouterr().err


def test_scenario_file(tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text(
        'name = "gentle"\nduration = 3.0\ninitial_speed = 15.0\n[road]\nmu = 0.6\n'
        "[steer]\nt = [0.0, 1.0, 1.5]\nvalue = [0.0, 0.0, 0.02]\n"
    )
    out = tmp_path / "log.csv"
    assert main(["simulate", "--scenario", str(scenario), "--out", str(out)]) == 0
    frame = pd.read_csv(out)
    assert frame["true_mu_rr"].iloc[-1] == 0.6
    assert frame["true_yaw_rate"].iloc[-1] > 0.01


def test_unknown_scenario_key_is_named(tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text("duration = 3.0\nwind = 4\n")
    assert main(["simulate", "--scenario", str(scenario), "--out",
                 str(tmp_path / "o.csv")]) == 1
    assert "wind" in capsys.readouterr().err
