"""The columns of ``shared/spec/sensor-log.md`` as data, in one place.

Every column of the sensor log, the estimate log and the event log is described here once,
with its unit, its meaning and, for the sensor log, the physical bounds a value must lie in.
The readers and writers in :mod:`gripwatch.io.logs`, the CLI's help and the tests all read
these tables; nothing else spells a unit or a bound.

Physical bounds (inclusive) that a sensor-log value must respect; anything outside is a unit
or export mistake, not a driving situation, and is refused when the log is read:

=======================  ======================  =================================================
column                   bound                   why
=======================  ======================  =================================================
``speed``                |V| <= 150 m/s          540 km/h: beyond any road car
``steer``                |delta| <= 1.5 rad      86 deg road-wheel angle; a steering-wheel angle
                                                 (up to ~8.7 rad at full lock) is caught near lock
``yaw_rate``             |r| <= 5 rad/s          286 deg/s, more than a car spinning out
``ax``, ``ay``           |a| <= 50 m/s^2         5 g: well above the ~1.5 g tires give
``omega_XX``             |omega| <= 700 rad/s    250 m/s at a 0.36 m radius
``drive_torque_XX``      |T| <= 20 000 N m       wheel torque of a heavy EV in first gear is ~5000
``brake_torque_XX``      0 <= T <= 20 000 N m    a magnitude (spec); ~3000 N m in a hard stop
``roll_rate``,           |p|, |q| <= 5 rad/s     as for yaw rate
``pitch_rate``
``true_vx``, ``true_vy`` |v| <= 150 m/s          as for speed
``true_roll``,           |angle| <= pi rad       any attitude a simulation can reach, up to upside
``true_pitch``                                   down; degrees beyond 180 are caught
``true_omega_XX``        |omega| <= 700 rad/s    as for omega_XX
``true_radius_XX``       0 < R <= 2 m            a rolling radius
``true_fx/fy_XX``        |F| <= 100 000 N        five times a heavy car's weight on one wheel
``true_fz_XX``           -100 000 <= Fz <= 1e5 N a simulator may let Fz go slightly negative
                                                 when a wheel lifts, so the sign is not policed
``true_mu_XX``           0 <= mu <= 5            a road friction coefficient
``t``                    finite                  any origin; must increase strictly
=======================  ======================  =================================================

Other columns are carried through untouched and are not checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

from gripwatch.wheels import WHEEL_NAMES


@dataclass(frozen=True)
class Column:
    """One column of a log: its name, SI unit, meaning and, for inputs, its bounds.

    ``lower`` and ``upper`` are inclusive physical bounds (``None``: unbounded on that side).
    ``default`` is the value the estimator assumes when an optional column is absent
    (``None``: no default; the quantity is simply unavailable).
    """

    name: str
    unit: str
    meaning: str
    required: bool = False
    default: float | None = None
    lower: float | None = None
    upper: float | None = None

    def bounds_text(self) -> str:
        """The bounds as a short human-readable interval, e.g. ``[-150, 150] m/s``."""
        lo = "-inf" if self.lower is None else f"{self.lower:g}"
        hi = "inf" if self.upper is None else f"{self.upper:g}"
        unit = f" {self.unit}" if self.unit not in ("", "-") else ""
        return f"[{lo}, {hi}]{unit}"


def _per_wheel(prefix: str, unit: str, meaning: str, **kwargs) -> tuple[Column, ...]:
    return tuple(
        Column(f"{prefix}_{w}", unit, f"{meaning} ({w})", **kwargs) for w in WHEEL_NAMES
    )


# --- bounds: the single source for every bound documented above -----------------------------
MAX_SPEED = 150.0  # m/s
MAX_STEER = 1.5  # rad, road-wheel angle
MAX_BODY_RATE = 5.0  # rad/s, yaw, roll and pitch rate
MAX_ACCEL = 50.0  # m/s^2
MAX_WHEEL_SPEED = 700.0  # rad/s
MAX_WHEEL_TORQUE = 20_000.0  # N m
MAX_TIRE_FORCE = 100_000.0  # N
MAX_RADIUS = 2.0  # m
MAX_MU = 5.0  # -

# --- sensor log --------------------------------------------------------------------------------
TIME = Column("t", "s", "sample time", required=True)

REQUIRED_SENSORS: tuple[Column, ...] = (
    Column("steer", "rad", "road-wheel steering angle of the front wheels (delta)",
           required=True, lower=-MAX_STEER, upper=MAX_STEER),
    Column("speed", "m/s", "vehicle speed V at the centre of gravity",
           required=True, lower=-MAX_SPEED, upper=MAX_SPEED),
    Column("yaw_rate", "rad/s", "yaw rate", required=True,
           lower=-MAX_BODY_RATE, upper=MAX_BODY_RATE),
    Column("ax", "m/s^2", "longitudinal acceleration of the CG in the vehicle frame, "
           "gravity removed (= dvx/dt - yaw_rate*vy)", required=True,
           lower=-MAX_ACCEL, upper=MAX_ACCEL),
    Column("ay", "m/s^2", "lateral acceleration of the CG in the vehicle frame, "
           "gravity removed (= dvy/dt + yaw_rate*vx)", required=True,
           lower=-MAX_ACCEL, upper=MAX_ACCEL),
)

OPTIONAL_SENSORS: tuple[Column, ...] = (
    *_per_wheel("omega", "rad/s", "wheel angular velocity (ABS wheel-speed sensor)",
                lower=-MAX_WHEEL_SPEED, upper=MAX_WHEEL_SPEED),
    *_per_wheel("drive_torque", "N m", "drive torque applied to the wheel",
                default=0.0, lower=-MAX_WHEEL_TORQUE, upper=MAX_WHEEL_TORQUE),
    *_per_wheel("brake_torque", "N m",
                "brake torque magnitude (>= 0), acting against the wheel's rotation",
                default=0.0, lower=0.0, upper=MAX_WHEEL_TORQUE),
    Column("roll_rate", "rad/s", "body roll rate, where an IMU gives it",
           lower=-MAX_BODY_RATE, upper=MAX_BODY_RATE),
    Column("pitch_rate", "rad/s", "body pitch rate, where an IMU gives it",
           lower=-MAX_BODY_RATE, upper=MAX_BODY_RATE),
)

TRUTH_PREFIX = "true_"

TRUTH_COLUMNS: tuple[Column, ...] = (
    Column("true_vx", "m/s", "CG longitudinal velocity in the vehicle frame",
           lower=-MAX_SPEED, upper=MAX_SPEED),
    Column("true_vy", "m/s", "CG lateral velocity in the vehicle frame",
           lower=-MAX_SPEED, upper=MAX_SPEED),
    Column("true_roll", "rad", "sprung-mass roll angle", lower=-math.pi, upper=math.pi),
    Column("true_pitch", "rad", "sprung-mass pitch angle", lower=-math.pi, upper=math.pi),
    *_per_wheel("true_omega", "rad/s", "wheel angular velocity",
                lower=-MAX_WHEEL_SPEED, upper=MAX_WHEEL_SPEED),
    *_per_wheel("true_radius", "m", "rolling radius", lower=0.0, upper=MAX_RADIUS),
    *_per_wheel("true_fx", "N", "longitudinal tire force in the wheel's own frame",
                lower=-MAX_TIRE_FORCE, upper=MAX_TIRE_FORCE),
    *_per_wheel("true_fy", "N", "lateral tire force in the wheel's own frame",
                lower=-MAX_TIRE_FORCE, upper=MAX_TIRE_FORCE),
    *_per_wheel("true_fz", "N", "normal (vertical) tire force",
                lower=-MAX_TIRE_FORCE, upper=MAX_TIRE_FORCE),
    *_per_wheel("true_mu", "-", "the road's peak friction coefficient under the wheel",
                lower=0.0, upper=MAX_MU),
)

SENSOR_COLUMNS: tuple[Column, ...] = REQUIRED_SENSORS + OPTIONAL_SENSORS
"""Every sensor column (not ``t``): NaN or an empty cell in one of them is a dropout."""

SENSOR_LOG_COLUMNS: MappingProxyType[str, Column] = MappingProxyType(
    {c.name: c for c in (TIME, *SENSOR_COLUMNS, *TRUTH_COLUMNS)}
)
"""Every column the sensor-log spec names, by name, in the spec's order."""

REQUIRED_COLUMNS: tuple[str, ...] = (TIME.name, *(c.name for c in REQUIRED_SENSORS))
OPTIONAL_COLUMNS: tuple[str, ...] = tuple(c.name for c in OPTIONAL_SENSORS)
TRUTH_COLUMN_NAMES: tuple[str, ...] = tuple(c.name for c in TRUTH_COLUMNS)
SENSOR_COLUMN_NAMES: tuple[str, ...] = tuple(c.name for c in SENSOR_COLUMNS)
DEFAULTS: MappingProxyType[str, float] = MappingProxyType(
    {c.name: c.default for c in SENSOR_COLUMNS if c.default is not None}
)
"""Optional columns the estimator may assume when absent, and the value (0 N m torques)."""


# --- estimate log ------------------------------------------------------------------------------
STD_SUFFIX = "_std"

ESTIMATED_STATES: tuple[Column, ...] = tuple(
    Column(c.name[len(TRUTH_PREFIX):], c.unit, "estimated " + c.meaning)
    for c in TRUTH_COLUMNS
)
"""The ground-truth quantities without the ``true_`` prefix; each may have a ``_std`` column."""

DERIVED_ESTIMATES: tuple[Column, ...] = (
    Column("sideslip", "rad", "body sideslip angle beta = atan2(vy, vx)"),
    *_per_wheel("mu_used", "-", "friction in use: resultant tire force over normal force, "
                "as the paper's recursive least squares identifies it"),
    *_per_wheel("utilization", "-", "mu_used / mu: 1 means the tire is at its limit"),
    Column("ltr", "-", "load transfer ratio: right-side normal force minus left-side, over "
           "the total; +-1 means the wheels of one side have lifted"),
)


def std_column(name: str) -> str:
    """Name of the one-sigma companion of an estimate column: ``vx`` -> ``vx_std``."""
    return name + STD_SUFFIX


ESTIMATE_COLUMNS: MappingProxyType[str, Column] = MappingProxyType(
    {
        TIME.name: TIME,
        **{c.name: c for c in ESTIMATED_STATES},
        **{
            std_column(c.name): Column(std_column(c.name), c.unit, f"one sigma of {c.name}")
            for c in ESTIMATED_STATES
        },
        **{c.name: c for c in DERIVED_ESTIMATES},
    }
)
"""Every column the estimate log may hold, by name."""

ESTIMATE_REQUIRED: tuple[str, ...] = (
    TIME.name, "vx", *(f"{q}_{w}" for q in ("fx", "fy", "fz", "mu") for w in WHEEL_NAMES))
"""The estimate-log columns the detector and the report cannot do without (the LTR, the
friction in use and the utilization follow from them where a log lacks them)."""


# --- event log ---------------------------------------------------------------------------------
EVENT_FIELD_COLUMNS: tuple[Column, ...] = (
    Column("t_start", "s", "time the situation began"),
    Column("t_end", "s", "time the situation ended"),
    Column("kind", "", "friction_limit, wheel_lift, rollover_risk or low_friction"),
    Column("wheel", "", "fl, fr, rl, rr, or empty / null for the whole vehicle"),
    Column("peak", "", "the peak value of the quantity that triggered the event"),
    Column("message", "", "a sentence for the driver or engineer"),
)
EVENT_FIELDS: tuple[str, ...] = tuple(c.name for c in EVENT_FIELD_COLUMNS)
"""Field names of an event record, in file order."""

EVENT_KINDS: MappingProxyType[str, str] = MappingProxyType(
    {
        "friction_limit": "a tire near or at its friction limit",
        "wheel_lift": "a normal force near zero",
        "rollover_risk": "|ltr| near 1",
        "low_friction": "the road's friction estimate fell below a threshold",
    }
)


# --- unit conversions for foreign logs (MDF4 mapping files) -----------------------------------
UNIT_FACTORS: MappingProxyType[str, float] = MappingProxyType(
    {
        "km/h": 1.0 / 3.6,
        "mph": 0.44704,
        "deg": math.pi / 180.0,
        "deg/s": math.pi / 180.0,
        "rpm": 2.0 * math.pi / 60.0,
        "g": 9.80665,
        "kN": 1000.0,
        "kN m": 1000.0,
        "ms": 1e-3,
        "us": 1e-6,
    }
)
"""Multiplicative factors to SI, by the unit name a mapping file may give instead of a number."""

UNIT_SI: MappingProxyType[str, str] = MappingProxyType(
    {"km/h": "m/s", "mph": "m/s", "deg": "rad", "deg/s": "rad/s", "rpm": "rad/s",
     "g": "m/s^2", "kN": "N", "kN m": "N m", "ms": "s", "us": "s"}
)
"""The SI unit each of :data:`UNIT_FACTORS` converts to: a column takes only its own kind."""
