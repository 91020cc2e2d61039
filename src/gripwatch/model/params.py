"""Vehicle parameters: frozen dataclasses built from the TOML vehicle file.

The layout, key names and checks follow ``shared/spec/sensor-log.md`` ("Vehicle parameter
file"). Every field carries its unit, the paper's symbol and a description in its
metadata; :func:`describe` and ``gripwatch params show`` read them from there, so a unit
lives in exactly one place.

Checks made on load (each error names the key):
- every key of the spec present, except ``[tire]`` keys beyond radius and stiffness;
- no unknown key outside ``[tire]`` (extra ``[tire]`` keys are kept in ``Tire.extra``);
- numbers finite and positive (masses, lengths, inertias, stiffnesses, damping);
- ``mass.total`` equal to ``sprung + 2 unsprung_front + 2 unsprung_rear`` within 1 %;
- CG heights smaller than the wheelbase-scale sanity bound and radius smaller than 2 m.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

GRAVITY = 9.80665
"""Standard gravity, m/s^2 (ISO 80000-3); the one value every module uses."""


class VehicleFileError(ValueError):
    """A vehicle file that cannot be used; the message names the offending key."""


class FrozenMapping(Mapping):
    """A read-only, picklable mapping (``MappingProxyType`` cannot be pickled, and vehicles
    travel to worker processes)."""

    def __init__(self, data: Mapping[str, Any] | None = None) -> None:
        self._data = dict(data or {})

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return f"FrozenMapping({self._data!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Mapping) and dict(self) == dict(other)

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._data.items(), key=lambda kv: kv[0])))


def _p(unit: str, symbol: str, doc: str, **extra: Any) -> Any:
    return field(metadata={"unit": unit, "symbol": symbol, "doc": doc, **extra})


@dataclass(frozen=True)
class Mass:
    total: float = _p("kg", "m", "total vehicle mass")
    sprung: float = _p("kg", "m_b", "sprung (body) mass")
    unsprung_front: float = _p("kg", "m_f", "unsprung mass of each front wheel")
    unsprung_rear: float = _p("kg", "m_r", "unsprung mass of each rear wheel")


@dataclass(frozen=True)
class Geometry:
    cg_to_front_axle: float = _p("m", "L_f", "CG to front axle, longitudinal")
    cg_to_rear_axle: float = _p("m", "L_r", "CG to rear axle, longitudinal")
    track_width_front: float = _p("m", "L_w", "front track width")
    track_width_rear: float = _p("m", "L_w", "rear track width")
    cg_height_front: float = _p("m", "h_f", "CG height above the front wheel centres")
    cg_height_rear: float = _p("m", "h_r", "CG height above the rear wheel centres")

    @property
    def wheelbase(self) -> float:
        """L = L_f + L_r, m."""
        return self.cg_to_front_axle + self.cg_to_rear_axle


@dataclass(frozen=True)
class Inertia:
    yaw: float = _p("kg m^2", "I_psi", "sprung-mass yaw moment of inertia")
    pitch: float = _p("kg m^2", "I_theta", "sprung-mass pitch moment of inertia")
    roll: float = _p("kg m^2", "I_phi", "sprung-mass roll moment of inertia")
    wheel: float = _p("kg m^2", "I_w", "spin inertia of one wheel about its axle")


@dataclass(frozen=True)
class Suspension:
    stiffness_front: float = _p("N/m", "K_f", "suspension spring rate per front corner")
    stiffness_rear: float = _p("N/m", "K_r", "suspension spring rate per rear corner")
    damping_front: float = _p("N s/m", "B_f", "damper rate per front corner")
    damping_rear: float = _p("N s/m", "B_r", "damper rate per rear corner")


@dataclass(frozen=True)
class Tire:
    unloaded_radius: float = _p("m", "R_w", "free (unloaded) tire radius")
    vertical_stiffness: float = _p("N/m", "k_t", "tire vertical stiffness")
    effective_rolling_radius: float | None = _p(
        "m", "R_e", "radius relating free-rolling wheel speed to vehicle speed (optional)",
        optional=True,
    )
    model: str = _p(
        "-", "", "simulator tire model: 'magic-formula' or 'dugoff'", optional=True,
        default_value="magic-formula",
    )
    property_file: Path | None = _p(
        "-", "", "Magic Formula .tir file, relative to the vehicle file", optional=True
    )
    extra: Mapping[str, Any] = _p("-", "", "further [tire] keys, kept as given", optional=True)


@dataclass(frozen=True)
class Vehicle:
    """One vehicle, as read from a TOML vehicle file. Immutable."""

    name: str
    mass: Mass
    geometry: Geometry
    inertia: Inertia
    suspension: Suspension
    tire: Tire
    source: Path | None = None

    def replace(self, **changes: Mapping[str, float]) -> Vehicle:
        """A copy with some values changed, e.g. ``replace(mass={"total": 2100.0})``.

        Goes through the same validation as a file, so a perturbed vehicle is checked too.
        """
        data = to_dict(self)
        for table, values in changes.items():
            if table == "name":
                data["name"] = values
                continue
            if table not in data:
                raise VehicleFileError(f"unknown table [{table}]")
            for key, value in values.items():  # type: ignore[union-attr]
                data[table][key] = value
        return from_dict(data, base_dir=self.source.parent if self.source else None,
                         source=self.source)

    def describe(self) -> list[tuple[str, Any, str, str, str]]:
        """Rows (key, value, unit, symbol, description) for every parameter."""
        return describe(self)


_SECTIONS: dict[str, type] = {
    "mass": Mass,
    "geometry": Geometry,
    "inertia": Inertia,
    "suspension": Suspension,
    "tire": Tire,
}


def _require_number(section: str, key: str, value: Any) -> float:
    where = f"[{section}] {key}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise VehicleFileError(f"{where} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise VehicleFileError(f"{where} must be finite, got {value!r}")
    if value <= 0.0:
        raise VehicleFileError(f"{where} must be positive, got {value!r}")
    return value


def from_dict(
    data: Mapping[str, Any], base_dir: Path | None = None, source: Path | None = None
) -> Vehicle:
    """Build and validate a :class:`Vehicle` from parsed TOML."""
    data = dict(data)
    unknown = set(data) - set(_SECTIONS) - {"name"}
    if unknown:
        key = sorted(unknown)[0]
        raise VehicleFileError(f"unknown key or table {key!r} in the vehicle file")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise VehicleFileError("key 'name' is missing or not a string")

    built: dict[str, Any] = {}
    for section, cls in _SECTIONS.items():
        table = data.get(section)
        if not isinstance(table, Mapping):
            raise VehicleFileError(f"table [{section}] is missing")
        table = dict(table)
        values: dict[str, Any] = {}
        extra: dict[str, Any] = {}
        fields = {f.name: f for f in dataclasses.fields(cls)}
        for key in table:
            if key not in fields or key == "extra":
                if section == "tire":
                    extra[key] = table[key]
                    continue
                raise VehicleFileError(f"unknown key [{section}] {key}")
        for fname, f in fields.items():
            if fname == "extra":
                continue
            optional = f.metadata.get("optional", False)
            if fname not in table:
                if not optional:
                    raise VehicleFileError(f"missing key [{section}] {fname}")
                values[fname] = f.metadata.get("default_value")
                continue
            raw = table[fname]
            if fname == "model":
                if raw not in ("magic-formula", "dugoff"):
                    raise VehicleFileError(
                        f"[tire] model must be 'magic-formula' or 'dugoff', got {raw!r}"
                    )
                values[fname] = raw
            elif fname == "property_file":
                if not isinstance(raw, str):
                    raise VehicleFileError("[tire] property_file must be a path string")
                path = Path(raw)
                if not path.is_absolute() and base_dir is not None:
                    path = base_dir / path
                values[fname] = path
            else:
                values[fname] = _require_number(section, fname, raw)
        if section == "tire":
            values["extra"] = FrozenMapping(extra)
        built[section] = cls(**values)

    m: Mass = built["mass"]
    parts = m.sprung + 2 * m.unsprung_front + 2 * m.unsprung_rear
    if abs(parts - m.total) > 0.01 * m.total:
        raise VehicleFileError(
            f"[mass] total = {m.total} kg but sprung + 2 unsprung_front + 2 unsprung_rear"
            f" = {parts} kg (must agree within 1 %)"
        )
    g: Geometry = built["geometry"]
    for key in ("cg_height_front", "cg_height_rear"):
        if getattr(g, key) > 3.0:
            raise VehicleFileError(f"[geometry] {key} = {getattr(g, key)} m is implausible")
    t: Tire = built["tire"]
    if t.unloaded_radius > 2.0:
        raise VehicleFileError(f"[tire] unloaded_radius = {t.unloaded_radius} m is implausible")
    r_eff = t.effective_rolling_radius
    if r_eff is not None and r_eff > 1.05 * t.unloaded_radius:
        raise VehicleFileError(
            "[tire] effective_rolling_radius exceeds unloaded_radius by more than 5 %"
        )
    # a property_file that is not there is not checked here: only the simulator reads it
    # (simulation.tire_coefficients); the estimator needs the radius and stiffness above, so
    # a copied vehicle file without its .tir still serves the estimator
    return Vehicle(name=name, source=source, **built)


def load_vehicle(path: str | Path | None = None) -> Vehicle:
    """Read and validate a vehicle TOML file; ``None`` gives the paper's Table 1 car."""
    if path is None:
        path = default_vehicle_path()
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise VehicleFileError(f"cannot read vehicle file {str(path)!r}: {exc.strerror}") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleFileError(f"{path}: not valid TOML: {exc}") from exc
    try:
        return from_dict(data, base_dir=path.parent, source=path)
    except VehicleFileError as exc:
        raise VehicleFileError(f"{path}: {exc}") from None


def static_wheel_loads(vehicle: Vehicle) -> np.ndarray:
    """Static normal force of each wheel, N, in the order fl, fr, rl, rr.

    Moments about the other axle: the front axle carries ``m g L_r / L`` and the rear
    ``m g L_f / L`` (eq. 17 of the paper with the axle index corrected, paper-notes.md).
    """
    g = vehicle.geometry
    weight = vehicle.mass.total * GRAVITY
    front = 0.5 * weight * g.cg_to_rear_axle / g.wheelbase
    rear = 0.5 * weight * g.cg_to_front_axle / g.wheelbase
    return np.array([front, front, rear, rear])


def default_vehicle_path() -> Path:
    """The packaged Table 1 vehicle (paper, Table 1) with the project's own tire."""
    return Path(__file__).resolve().parent.parent / "data" / "vehicles" / "paper-table-1.toml"


def to_dict(vehicle: Vehicle) -> dict[str, Any]:
    """The vehicle as TOML-shaped nested dicts (paths as strings)."""
    out: dict[str, Any] = {"name": vehicle.name}
    for section in _SECTIONS:
        obj = getattr(vehicle, section)
        table: dict[str, Any] = {}
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if f.name == "extra":
                table.update(dict(value))
            elif value is None:
                continue
            elif isinstance(value, Path):
                table[f.name] = str(value)
            else:
                table[f.name] = value
        out[section] = table
    return out


def describe(vehicle: Vehicle) -> list[tuple[str, Any, str, str, str]]:
    """Rows (key, value, unit, symbol, description) for every parameter of ``vehicle``."""
    rows: list[tuple[str, Any, str, str, str]] = [("name", vehicle.name, "", "", "vehicle name")]
    for section in _SECTIONS:
        obj = getattr(vehicle, section)
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if f.name == "extra":
                for k, v in value.items():
                    rows.append((f"{section}.{k}", v, "", "", "extra [tire] key"))
                continue
            if value is None:
                continue
            rows.append(
                (f"{section}.{f.name}", value, f.metadata["unit"], f.metadata["symbol"],
                 f.metadata["doc"])
            )
    return rows


def field_unit(section: str, key: str) -> str:
    """The unit of ``[section] key`` as declared in the dataclass metadata."""
    cls = _SECTIONS[section]
    for f in dataclasses.fields(cls):
        if f.name == key:
            return f.metadata["unit"]
    raise KeyError(f"{section}.{key}")
