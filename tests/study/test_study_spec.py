"""Study files: refusals that name the key, defaults, digest, and the sampling plan."""

from __future__ import annotations

import numpy as np
import pytest
from study_helpers import TINY_STUDY, write_study

from gripwatch.study import StudyFileError, load_study, plan_runs
from gripwatch.study.spec import UNCERTAIN_PARAMETERS, study_from_dict


def _base() -> dict:
    return {"study": {"seed": 1, "runs": 2, "maneuvers": ["step-steer"], "mu": [0.8]}}


def _refused(data: dict, *words: str) -> str:
    with pytest.raises(StudyFileError) as info:
        study_from_dict(data)
    message = str(info.value)
    for w in words:
        assert w in message, message
    return message


def test_minimal_study_has_defaults():
    s = study_from_dict(_base())
    assert (s.sensors, s.rate, s.dt, s.chunk_size, s.tolerance) == (("standard",), 100.0,
                                                                     0.001, 10, 0.5)
    assert s.total_runs == 2 and s.uncertainty == {} and s.name == "study"


@pytest.mark.parametrize("key", ["seed", "runs", "maneuvers", "mu"])
def test_missing_study_key_is_named(key):
    data = _base()
    del data["study"][key]
    _refused(data, "missing", repr(key))


def test_unknown_keys_are_named():
    data = _base()
    data["study"]["seeds"] = 3
    _refused(data, "[study]", "'seeds'")
    data = _base()
    data["extra_table"] = {}
    _refused(data, "'extra_table'")
    data = _base()
    data["uncertainty"] = {"wheelbase": {"distribution": "normal", "sigma": 0.1}}
    _refused(data, "[uncertainty]", "'wheelbase'")
    data = _base()
    data["uncertainty"] = {"mass": {"distribution": "normal", "sigma": 0.1, "low": 0.9}}
    _refused(data, "[uncertainty] mass", "'low'")
    data = _base()
    data["maneuver_options"] = {"step-steer": {"angel": 0.05}}
    _refused(data, "[maneuver_options.step-steer]", "'angel'")


def test_bad_values_are_named():
    data = _base()
    data["study"]["maneuvers"] = ["step-steer", "moose-test"]
    _refused(data, "maneuvers", "'moose-test'")
    data = _base()
    data["study"]["mu"] = [0.8, -0.1]
    _refused(data, "[study] mu")
    data = _base()
    data["study"]["runs"] = 0
    _refused(data, "[study] runs")
    data = _base()
    data["study"]["seed"] = 1.5
    _refused(data, "[study] seed", "integer")
    data = _base()
    data["study"]["rate"] = 300.0  # does not divide 1 kHz
    _refused(data, "[study] rate")
    data = _base()
    data["study"]["sensors"] = "lidar"
    _refused(data, "[study] sensors")
    data = _base()
    data["maneuver_options"] = {"brake": {"speed": 20.0}}  # not one of the maneuvers
    _refused(data, "[maneuver_options.brake]", "not one of")


@pytest.mark.parametrize("key, value, why", [
    ("hold", -4.0, "outside"),        # every run failed with an IndexError
    ("rise_time", 0.0, "outside"),    # every run diverged
    ("speed", -10.0, "outside"),      # ran silently
    ("angle", 30.0, "outside"),       # 30 rad of steer, ran silently
    ("speed", True, "finite number"),  # read as 1 m/s
    ("angle", float("nan"), "finite number"),
])
def test_impossible_maneuver_options_are_refused_when_read(key, value, why):
    data = _base()
    data["study"]["maneuvers"] = ["step-steer"]
    data["maneuver_options"] = {"step-steer": {key: value}}
    _refused(data, f"[maneuver_options.step-steer] {key}", why)


def test_distribution_errors_are_named():
    def with_mass(spec):
        data = _base()
        data["uncertainty"] = {"mass": spec}
        return data

    _refused(with_mass({"sigma": 0.1}), "[uncertainty] mass", "'distribution'")
    _refused(with_mass({"distribution": "gamma"}), "[uncertainty] mass", "'gamma'")
    _refused(with_mass({"distribution": "normal"}), "[uncertainty] mass", "'sigma'")
    _refused(with_mass({"distribution": "uniform", "low": 1.1, "high": 0.9}),
             "[uncertainty] mass.high")
    _refused(with_mass({"distribution": "uniform", "low": 0.0, "high": 0.9}),
             "[uncertainty] mass.low", "positive")
    _refused(with_mass({"distribution": "normal", "sigma": -0.1}), "mass.sigma")
    _refused(with_mass({"distribution": "fixed", "value": "big"}), "mass.value")
    # perfect sensors are possible, a massless car is not
    data = _base()
    data["uncertainty"] = {"sensor_bias": {"distribution": "fixed", "value": 0.0}}
    assert study_from_dict(data).uncertainty["sensor_bias"].value == 0.0


def test_file_errors_carry_the_file_name(tmp_path):
    path = write_study(tmp_path, TINY_STUDY.replace("runs = 2", "runs = 2\nwrokers = 3"))
    with pytest.raises(StudyFileError, match=r"tiny\.toml.*'wrokers'"):
        load_study(path)
    path = write_study(tmp_path, TINY_STUDY + "\n[study\n")
    with pytest.raises(StudyFileError, match="not valid TOML"):
        load_study(path)
    path = write_study(tmp_path, TINY_STUDY.replace('chunk_size = 3',
                                                    'chunk_size = 3\nvehicle = "nope.toml"'))
    with pytest.raises(StudyFileError, match="vehicle.*does not exist"):
        load_study(path)


def test_digest_ignores_comments_and_order_but_not_values(tmp_path):
    a = load_study(write_study(tmp_path, TINY_STUDY, "a.toml"))
    reordered = TINY_STUDY.replace('seed = 7\nruns = 2', 'runs = 2  # two per cell\nseed = 7')
    b = load_study(write_study(tmp_path, "# a comment\n" + reordered, "b.toml"))
    c = load_study(write_study(tmp_path, TINY_STUDY.replace("seed = 7", "seed = 8"), "c.toml"))
    assert a.digest() == b.digest()
    assert a.digest() != c.digest()


def test_plan_is_a_function_of_the_seed(tiny_study):
    study = load_study(tiny_study)
    first, second = plan_runs(study), plan_runs(study)
    assert first == second
    assert [r.run for r in first] == list(range(study.total_runs))
    assert len({r.noise_seed for r in first}) == len(first)
    assert [(r.maneuver, r.mu, r.sample) for r in first[:3]] == [
        ("step-steer", 0.5, 0), ("step-steer", 0.5, 1), ("step-steer", 0.9, 0)]
    for r in first:
        assert set(r.factors) == set(UNCERTAIN_PARAMETERS)
        assert r.factors["longitudinal_stiffness"] == 1.0  # not uncertain in this study
        assert r.factors["sensor_bias"] == 1.0  # fixed
        assert 0.9 <= r.factors["inertia"] <= 1.1


def test_adding_a_distribution_leaves_the_other_draws_alone(tmp_path):
    a = load_study(write_study(tmp_path, TINY_STUDY, "a.toml"))
    more = TINY_STUDY + 'roll_inertia = { distribution = "normal", sigma = 0.2 }\n'
    b = load_study(write_study(tmp_path, more, "b.toml"))
    for ra, rb in zip(plan_runs(a), plan_runs(b), strict=True):
        assert ra.noise_seed == rb.noise_seed
        assert {k: v for k, v in ra.factors.items() if k != "roll_inertia"} == {
            k: v for k, v in rb.factors.items() if k != "roll_inertia"}
        assert ra.factors["roll_inertia"] == 1.0 != rb.factors["roll_inertia"]


def test_sampled_factors_follow_their_distributions():
    data = {"study": {"seed": 3, "runs": 4000, "maneuvers": ["brake"], "mu": [0.8]},
            "uncertainty": {"mass": {"distribution": "normal", "mean": 1.02, "sigma": 0.05},
                            "inertia": {"distribution": "uniform", "low": 0.8, "high": 1.2}}}
    runs = plan_runs(study_from_dict(data))
    mass = np.array([r.factors["mass"] for r in runs])
    inertia = np.array([r.factors["inertia"] for r in runs])
    n = len(runs)
    # mean within 4 standard errors; sigma within 4 of its standard error sigma/sqrt(2n)
    assert abs(mass.mean() - 1.02) < 4 * 0.05 / np.sqrt(n)
    assert abs(mass.std() - 0.05) < 4 * 0.05 / np.sqrt(2 * n)
    assert inertia.min() >= 0.8 and inertia.max() <= 1.2
    assert abs(inertia.mean() - 1.0) < 4 * 0.4 / np.sqrt(12 * n)
    assert abs(np.corrcoef(mass, inertia)[0, 1]) < 4 / np.sqrt(n)  # independent draws


def test_sensor_sets():
    data = _base()
    data["study"]["sensors"] = ["paper", "standard"]
    data["study"]["name"] = "pairs"
    assert study_from_dict(data).sensors == ("paper", "standard")
    assert study_from_dict(data).name == "pairs"
    assert study_from_dict(data).total_runs == 4
    data["study"]["sensors"] = ["paper", "lidar"]
    _refused(data, "[study] sensors", "'lidar'")
    data["study"]["sensors"] = ["paper", "paper"]
    _refused(data, "[study] sensors", "twice")


def test_the_shipped_example_is_valid():
    from pathlib import Path

    example = Path(__file__).resolve().parents[2] / "examples" / "study.toml"
    study = load_study(example)
    assert study.total_runs == 36 and study.name == "example"
    assert set(study.uncertainty) <= set(UNCERTAIN_PARAMETERS)
