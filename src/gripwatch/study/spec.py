"""Study files: what a Monte Carlo robustness study runs, read from TOML and validated.

A study is the grid ``maneuvers x mu`` with ``runs`` Monte Carlo samples in each cell.
Every sample draws the *true* car from the nominal one (the estimator is always given the
nominal car) and the sensor errors from the distributions of ``[uncertainty]``; each
uncertain quantity is a dimensionless factor on its nominal value::

    [study]
    name = "robustness"          # optional, default: the file name
    seed = 2026                  # the study is reproducible from this alone
    runs = 6                     # Monte Carlo runs per (maneuver, mu) cell
    maneuvers = ["step-steer", "lane-change", "brake"]
    mu = [0.4, 0.9]              # road peak friction values
    sensors = "standard"         # optional: "standard" | "paper" | ["standard", "paper"]
    rate = 100.0                 # optional, Hz: log and estimation rate
    dt = 0.001                   # optional, s: integration step of the simulator
    chunk_size = 10              # optional: runs per task (and per checkpoint file)
    tolerance = 0.5              # optional, s: event matching tolerance
    vehicle = "car.toml"         # optional, relative to the study file: the nominal car
    thresholds = "th.toml"       # optional: detector thresholds

    [maneuver_options.step-steer]  # optional keyword arguments of a maneuver builder
    angle = 0.05

    [uncertainty]
    mass = { distribution = "normal", sigma = 0.05 }           # mean 1 unless given
    inertia = { distribution = "uniform", low = 0.9, high = 1.1 }
    cornering_stiffness = { distribution = "fixed", value = 0.9 }

A list of sensor sets makes them a dimension of the grid: the rows of one (maneuver, mu,
sample) that differ only in their sensor set share the true car and the sensor noise, so the
sets are compared on the same simulated logs.

Unknown keys, missing keys, wrong types and impossible values are refused when the file is
read, with the table and key named.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

UNCERTAIN_PARAMETERS: dict[str, str] = {
    "mass": "total, sprung and unsprung masses (one factor, so they stay consistent)",
    "inertia": "yaw, pitch and roll inertias together",
    "yaw_inertia": "yaw inertia (on top of 'inertia')",
    "pitch_inertia": "pitch inertia (on top of 'inertia')",
    "roll_inertia": "roll inertia (on top of 'inertia')",
    "cg_height": "CG height, front and rear",
    "cornering_stiffness": "tire cornering stiffness (Magic Formula scaling factor LKY)",
    "longitudinal_stiffness": "tire slip stiffness (Magic Formula scaling factor LKX)",
    "sensor_noise": "white-noise sigma of every sensor channel",
    "sensor_bias": "per-run bias sigma of every biased channel and the torque error",
}
"""The quantities a study can make uncertain, in their fixed sampling order."""

DISTRIBUTIONS = {"normal": ("sigma",), "uniform": ("low", "high"), "fixed": ("value",)}
_OPTIONAL_DISTRIBUTION_KEYS = {"normal": ("mean",), "uniform": (), "fixed": ()}
# Zero is a possible factor for sensor errors (perfect sensors), not for the car.
_ZERO_ALLOWED = ("sensor_noise", "sensor_bias")

SENSOR_SETS = ("standard", "paper")


class StudyFileError(ValueError):
    """A study file that cannot be run: the message names the table and key."""


@dataclass(frozen=True)
class Distribution:
    """One uncertain factor: ``normal(mean, sigma)``, ``uniform(low, high)`` or ``fixed``."""

    kind: str
    mean: float = 1.0
    sigma: float = 0.0
    low: float = 1.0
    high: float = 1.0
    value: float = 1.0

    def sample(self, rng) -> float:
        """One draw (a ``fixed`` factor draws nothing, so it uses no random numbers)."""
        if self.kind == "normal":
            return float(rng.normal(self.mean, self.sigma))
        if self.kind == "uniform":
            return float(rng.uniform(self.low, self.high))
        return float(self.value)

    def describe(self) -> str:
        if self.kind == "normal":
            return f"normal(mean {self.mean:g}, sigma {self.sigma:g})"
        if self.kind == "uniform":
            return f"uniform({self.low:g}, {self.high:g})"
        return f"fixed({self.value:g})"


@dataclass(frozen=True)
class Study:
    """A validated study file (immutable). Paths are absolute."""

    name: str
    seed: int
    runs: int
    maneuvers: tuple[str, ...]
    mu: tuple[float, ...]
    uncertainty: Mapping[str, Distribution] = field(default_factory=dict)
    maneuver_options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    sensors: tuple[str, ...] = ("standard",)
    rate: float = 100.0
    dt: float = 0.001
    chunk_size: int = 10
    tolerance: float = 0.5
    vehicle: Path | None = None
    thresholds: Path | None = None
    source: Path | None = None

    @property
    def total_runs(self) -> int:
        return len(self.maneuvers) * len(self.mu) * len(self.sensors) * self.runs

    @property
    def n_chunks(self) -> int:
        return -(-self.total_runs // self.chunk_size)

    def to_dict(self) -> dict[str, Any]:
        """Everything that defines the results (not where the file was), JSON-ready."""
        d = asdict(self)
        d.pop("source")
        d["maneuvers"] = list(self.maneuvers)
        d["mu"] = list(self.mu)
        d["sensors"] = list(self.sensors)
        d["uncertainty"] = {k: asdict(v) for k, v in sorted(self.uncertainty.items())}
        d["maneuver_options"] = {k: dict(sorted(v.items()))
                                 for k, v in sorted(self.maneuver_options.items())}
        for key in ("vehicle", "thresholds"):
            d[key] = None if d[key] is None else str(d[key])
        return d

    def digest(self) -> str:
        """SHA-256 of the study's content (plus the vehicle and threshold files' bytes).

        A results folder is only resumed by the study that made it: comments and key order
        in the TOML do not change the digest, any value does.
        """
        h = hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode())
        for path in (self.vehicle, self.thresholds):
            if path is not None:
                h.update(path.read_bytes())
        return h.hexdigest()


_STUDY_KEYS = {
    # key: (required, type check, description)
    "name": (False, "string"),
    "seed": (True, "integer"),
    "runs": (True, "integer"),
    "maneuvers": (True, "list of maneuver names"),
    "mu": (True, "list of numbers"),
    "sensors": (False, "sensor set or list of sensor sets"),
    "rate": (False, "number"),
    "dt": (False, "number"),
    "chunk_size": (False, "integer"),
    "tolerance": (False, "number"),
    "vehicle": (False, "path string"),
    "thresholds": (False, "path string"),
}
_TOP_TABLES = ("study", "uncertainty", "maneuver_options")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(where: str, v: Any) -> float:
    if not _is_number(v) or not math.isfinite(float(v)):
        raise StudyFileError(f"{where} must be a finite number, got {v!r}")
    return float(v)


def _integer(where: str, v: Any, minimum: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool):
        raise StudyFileError(f"{where} must be an integer, got {v!r}")
    if v < minimum:
        raise StudyFileError(f"{where} must be at least {minimum}, got {v}")
    return int(v)


def _unknown(where: str, keys, allowed) -> None:
    extra = sorted(set(keys) - set(allowed))
    if extra:
        raise StudyFileError(f"{where}: unknown key {extra[0]!r}"
                             f" (allowed: {', '.join(sorted(allowed))})")


def _distribution(name: str, spec: Any) -> Distribution:
    where = f"[uncertainty] {name}"
    if not isinstance(spec, Mapping):
        raise StudyFileError(f"{where} must be a table such as"
                             " {{ distribution = \"normal\", sigma = 0.05 }}")
    kind = spec.get("distribution")
    if kind is None:
        raise StudyFileError(f"{where}: missing key 'distribution'"
                             f" ({' | '.join(DISTRIBUTIONS)})")
    if kind not in DISTRIBUTIONS:
        raise StudyFileError(f"{where}: unknown distribution {kind!r}"
                             f" ({' | '.join(DISTRIBUTIONS)})")
    required = DISTRIBUTIONS[kind]
    allowed = ("distribution", *required, *_OPTIONAL_DISTRIBUTION_KEYS[kind])
    _unknown(where, spec, allowed)
    for key in required:
        if key not in spec:
            raise StudyFileError(f"{where}: missing key {key!r} for a {kind} distribution")
    values = {k: _number(f"{where}.{k}", spec[k]) for k in allowed[1:] if k in spec}
    floor = 0.0 if name in _ZERO_ALLOWED else None

    def positive(key: str, v: float) -> None:
        ok = v >= 0.0 if floor is not None else v > 0.0
        if not ok:
            bound = "non-negative" if floor is not None else "positive"
            raise StudyFileError(f"{where}.{key} must be {bound} (a factor on the nominal"
                                 f" value), got {v:g}")

    if kind == "normal":
        if values["sigma"] < 0.0:
            raise StudyFileError(f"{where}.sigma must be non-negative, got {values['sigma']:g}")
        positive("mean", values.get("mean", 1.0))
    elif kind == "uniform":
        positive("low", values["low"])
        if values["high"] < values["low"]:
            raise StudyFileError(f"{where}.high ({values['high']:g}) is below low"
                                 f" ({values['low']:g})")
    else:
        positive("value", values["value"])
    return Distribution(kind=kind, **values)


# Physical ranges of the maneuver builders' options (scenarios/maneuvers.py), SI: speeds
# m/s, times s, road-wheel angles rad, rates rad/s, accelerations m/s^2, lengths m, torques
# N m. Outside them a run cannot mean anything (a negative hold, a 30 rad steer) or the
# simulation cannot follow (a zero rise time is a steering jump).
_OPTION_RANGES: dict[str, tuple[float, float]] = {
    "speed": (0.5, 100.0), "final_speed": (0.0, 100.0),
    "duration": (0.1, 7200.0), "hold": (0.0, 600.0), "start": (0.0, 600.0),
    "after": (0.0, 600.0), "run_in": (0.0, 1000.0), "circle_time": (0.0, 600.0),
    "dwell": (0.0, 60.0), "rise_time": (0.01, 60.0),
    "rate": (1e-4, 1.0), "angle": (-1.0, 1.0), "amplitude": (-1.0, 1.0),
    "steer_at_0_3g": (-1.0, 1.0), "max_steer": (0.0, 1.0),
    "scale": (0.01, 20.0), "frequency": (0.01, 10.0),
    "deceleration": (0.01, 30.0), "lateral_acceleration": (0.01, 30.0),
    "radius": (1.0, 1.0e4), "vehicle_width": (0.5, 5.0), "wheelbase": (0.5, 10.0),
    "understeer_gradient": (-0.1, 0.1),
    "brake_torque_front": (0.0, 2.0e4), "brake_torque_rear": (0.0, 2.0e4),
}


def _maneuver_options(table: Any, maneuvers: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    from gripwatch.scenarios.maneuvers import MANEUVERS
    from gripwatch.scenarios.road import Road

    if not isinstance(table, Mapping):
        raise StudyFileError("[maneuver_options] must be a table of tables")
    out: dict[str, dict[str, Any]] = {}
    for name, options in table.items():
        where = f"[maneuver_options.{name}]"
        if name not in maneuvers:
            raise StudyFileError(f"{where}: {name!r} is not one of the study's maneuvers"
                                 f" ({', '.join(maneuvers)})")
        if not isinstance(options, Mapping):
            raise StudyFileError(f"{where} must be a table of keyword options")
        params = inspect.signature(MANEUVERS[name]).parameters
        allowed = [p for p in params if p != "road"]
        _unknown(where, options, allowed)
        for key, value in options.items():
            # every builder option is a quantity: a boolean (true read as 1 m/s) is not
            if isinstance(value, bool) or not _is_number(value) or not math.isfinite(value):
                raise StudyFileError(f"{where} {key} must be a finite number, got {value!r}")
            lo, hi = _OPTION_RANGES.get(key, (-math.inf, math.inf))
            if not lo <= value <= hi:
                raise StudyFileError(f"{where} {key} = {value!r} is outside {lo:g} .. {hi:g}"
                                     " (SI units)")
        try:  # the builder itself: what it refuses or cannot build is the file's error
            MANEUVERS[name](Road.uniform(0.8), **options)
        except (ValueError, IndexError, ZeroDivisionError) as exc:
            raise StudyFileError(f"{where}: the maneuver cannot be built with these options:"
                                 f" {exc}") from None
        out[name] = dict(options)
    return out


def _path(base: Path, where: str, value: Any) -> Path:
    if not isinstance(value, str):
        raise StudyFileError(f"{where} must be a path string, got {value!r}")
    path = (base / value).resolve()
    if not path.is_file():
        raise StudyFileError(f"{where}: file {str(path)!r} does not exist")
    return path


def study_from_dict(data: Mapping[str, Any], base_dir: Path | None = None,
                    source: Path | None = None, default_name: str = "study") -> Study:
    """A :class:`Study` from the parsed TOML tables (relative paths against ``base_dir``)."""
    from gripwatch.scenarios.maneuvers import MANEUVERS

    base = Path(base_dir) if base_dir is not None else Path.cwd()
    _unknown("study file", data, _TOP_TABLES)
    if "study" not in data:
        raise StudyFileError("study file: missing table [study]")
    st = data["study"]
    if not isinstance(st, Mapping):
        raise StudyFileError("[study] must be a table")
    _unknown("[study]", st, _STUDY_KEYS)
    for key, (required, _) in _STUDY_KEYS.items():
        if required and key not in st:
            raise StudyFileError(f"[study]: missing key {key!r}")

    name = st.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise StudyFileError(f"[study] name must be a non-empty string, got {name!r}")
    seed = _integer("[study] seed", st["seed"], 0)
    runs = _integer("[study] runs", st["runs"], 1)

    maneuvers = st["maneuvers"]
    if not isinstance(maneuvers, list) or not maneuvers:
        raise StudyFileError("[study] maneuvers must be a non-empty list of maneuver names")
    for m in maneuvers:
        if m not in MANEUVERS:
            raise StudyFileError(f"[study] maneuvers: unknown maneuver {m!r}"
                                 f" (choose from {', '.join(MANEUVERS)})")
    if len(set(maneuvers)) != len(maneuvers):
        raise StudyFileError("[study] maneuvers: a maneuver is listed twice")

    mus = st["mu"]
    if not isinstance(mus, list) or not mus:
        raise StudyFileError("[study] mu must be a non-empty list of numbers")
    mu = tuple(_number("[study] mu", v) for v in mus)
    for v in mu:
        if not 0.0 < v <= 2.0:
            raise StudyFileError(f"[study] mu: {v:g} is not a road friction in (0, 2]")

    sensors = st.get("sensors", "standard")
    sensors = [sensors] if isinstance(sensors, str) else sensors
    if not isinstance(sensors, list) or not sensors:
        raise StudyFileError("[study] sensors must be a sensor set or a non-empty list of them")
    for sensor_set in sensors:
        if sensor_set not in SENSOR_SETS:
            raise StudyFileError(f"[study] sensors must be among {', '.join(SENSOR_SETS)},"
                                 f" got {sensor_set!r}")
    if len(set(sensors)) != len(sensors):
        raise StudyFileError("[study] sensors: a sensor set is listed twice")
    rate = _number("[study] rate", st.get("rate", 100.0))
    dt = _number("[study] dt", st.get("dt", 0.001))
    if not 0.0 < dt <= 0.01:
        raise StudyFileError(f"[study] dt must be in (0, 0.01] s, got {dt:g}")
    decimation = round(1.0 / (rate * dt)) if rate > 0 else 0
    if rate <= 0 or decimation < 1 or abs(decimation * dt * rate - 1.0) > 1e-6:
        raise StudyFileError(f"[study] rate {rate:g} Hz must divide the integration rate"
                             f" 1/dt = {1 / dt:g} Hz")
    chunk_size = _integer("[study] chunk_size", st.get("chunk_size", 10), 1)
    tolerance = _number("[study] tolerance", st.get("tolerance", 0.5))
    if tolerance < 0:
        raise StudyFileError(f"[study] tolerance must be non-negative, got {tolerance:g}")
    vehicle = _path(base, "[study] vehicle", st["vehicle"]) if "vehicle" in st else None
    thresholds = (_path(base, "[study] thresholds", st["thresholds"])
                  if "thresholds" in st else None)

    unc = data.get("uncertainty", {})
    if not isinstance(unc, Mapping):
        raise StudyFileError("[uncertainty] must be a table")
    _unknown("[uncertainty]", unc, UNCERTAIN_PARAMETERS)
    uncertainty = {k: _distribution(k, v) for k, v in unc.items()}
    options = _maneuver_options(data.get("maneuver_options", {}), tuple(maneuvers))

    study = Study(name=name, seed=seed, runs=runs, maneuvers=tuple(maneuvers), mu=mu,
                  uncertainty=uncertainty, maneuver_options=options, sensors=tuple(sensors),
                  rate=rate, dt=dt, chunk_size=chunk_size, tolerance=tolerance,
                  vehicle=vehicle, thresholds=thresholds, source=source)
    _check_files(study)
    return study


def _check_files(study: Study) -> None:
    """Read the vehicle and thresholds files now, so that a bad one fails here."""
    from gripwatch.detection.thresholds import load_thresholds
    from gripwatch.model.params import load_vehicle

    try:
        load_vehicle(study.vehicle)
    except ValueError as exc:
        raise StudyFileError(f"[study] vehicle: {exc}") from None
    if study.thresholds is not None:
        try:
            load_thresholds(study.thresholds)
        except ValueError as exc:
            raise StudyFileError(f"[study] thresholds: {exc}") from None


def load_study(path: str | Path) -> Study:
    """Read and validate the study TOML file at ``path``; see the module docstring for its
    keys. Raises :class:`StudyFileError` naming the table and key of anything wrong."""
    path = Path(path).resolve()
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise StudyFileError(f"{path}: not valid TOML: {exc}") from None
    try:
        return study_from_dict(data, base_dir=path.parent, source=path,
                               default_name=path.stem)
    except StudyFileError as exc:
        raise StudyFileError(f"{path.name}: {exc}") from None
