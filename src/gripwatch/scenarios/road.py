"""Roads: the friction under each wheel as a function of position, and the road height.

A road is packed into a small float array (:class:`R` names its slots) so that the compiled
model can evaluate it per wheel. Positions are earth-frame (X along the road, Y to the left
of the road's centre line), in metres.

Friction, in order of precedence:

1. ``mu`` everywhere;
2. split-mu: ``mu_left`` where ``Y >= split_y`` and ``mu_right`` below it;
3. a step along the road: ``mu_after`` for ``X >= step_x`` (both sides).

Height: flat, or one half-cosine bump of ``bump_height`` over ``bump_length`` starting at
``bump_x`` (a speed bump or a pothole when the height is negative).

Grade: a constant slope ``grade`` = dz/dX of the whole road (0.04: 4 % uphill in +X). It
enters the car's equations as gravity's component along the road (``road_grade``); the
bump's height stays measured from the sloped plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numba import njit

from gripwatch.compiled import NO_REFCOUNT


class R(IntEnum):
    MU = 0
    SPLIT = 1  # 1.0 when split-mu
    SPLIT_Y = 2
    MU_LEFT = 3
    MU_RIGHT = 4
    STEP_X = 5
    MU_AFTER = 6
    BUMP_X = 7
    BUMP_LENGTH = 8
    BUMP_HEIGHT = 9
    GRADE_SINE = 10  # sin of the inclination, from grade = dz/dX at packing


N_ROAD = len(R)


@dataclass(frozen=True)
class Road:
    """A road surface. ``mu`` values are the road's peak friction coefficient."""

    mu: float = 0.8
    split: bool = False
    split_y: float = 0.0
    mu_left: float = 0.8
    mu_right: float = 0.8
    step_x: float = math.inf
    mu_after: float = 0.8
    bump_x: float = math.inf
    bump_length: float = 1.0
    bump_height: float = 0.0
    grade: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mu", "mu_left", "mu_right", "mu_after"):
            value = getattr(self, name)
            if not (0.0 < value <= 2.0):
                raise ValueError(f"road {name} must be in (0, 2], got {value}")
        if self.bump_length <= 0.0:
            raise ValueError(f"road bump_length must be positive, got {self.bump_length}")
        if not abs(self.grade) <= 0.3:
            raise ValueError(f"road grade (dz/dX) must be within +-0.3, got {self.grade}")

    @classmethod
    def uniform(cls, mu: float) -> Road:
        return cls(mu=mu, mu_left=mu, mu_right=mu, mu_after=mu)

    @classmethod
    def split_mu(cls, mu_left: float, mu_right: float, split_y: float = 0.0) -> Road:
        return cls(mu=mu_left, split=True, split_y=split_y, mu_left=mu_left,
                   mu_right=mu_right, mu_after=mu_left)

    @classmethod
    def mu_step(cls, mu_before: float, mu_after: float, step_x: float) -> Road:
        return cls(mu=mu_before, mu_left=mu_before, mu_right=mu_before, step_x=step_x,
                   mu_after=mu_after)

    def with_bump(self, x: float, length: float, height: float) -> Road:
        return Road(**{**self.__dict__, "bump_x": x, "bump_length": length,
                       "bump_height": height})

    def with_grade(self, grade: float) -> Road:
        return Road(**{**self.__dict__, "grade": grade})

    def pack(self) -> np.ndarray:
        out = np.zeros(N_ROAD)
        out[R.MU] = self.mu
        out[R.SPLIT] = 1.0 if self.split else 0.0
        out[R.SPLIT_Y] = self.split_y
        out[R.MU_LEFT] = self.mu_left
        out[R.MU_RIGHT] = self.mu_right
        out[R.STEP_X] = self.step_x
        out[R.MU_AFTER] = self.mu_after
        out[R.BUMP_X] = self.bump_x
        out[R.BUMP_LENGTH] = self.bump_length
        out[R.BUMP_HEIGHT] = self.bump_height
        out[R.GRADE_SINE] = self.grade / math.sqrt(1.0 + self.grade * self.grade)
        return out


@njit(cache=True, **NO_REFCOUNT)
def road_mu(x, y, road):
    """Peak friction coefficient of the road at earth-frame position (x, y)."""
    if x >= road[R.STEP_X]:
        return road[R.MU_AFTER]
    if road[R.SPLIT] > 0.0:
        if y >= road[R.SPLIT_Y]:
            return road[R.MU_LEFT]
        return road[R.MU_RIGHT]
    return road[R.MU]


@njit(cache=True, **NO_REFCOUNT)
def road_height(x, road):
    """Road height (m, up) and its slope dz/dx at distance ``x`` along the road."""
    start = road[R.BUMP_X]
    length = road[R.BUMP_LENGTH]
    if x < start or x > start + length:
        return 0.0, 0.0
    phase = 2.0 * math.pi * (x - start) / length
    height = road[R.BUMP_HEIGHT]
    slope = math.pi * height / length * math.sin(phase)
    return 0.5 * height * (1.0 - math.cos(phase)), slope


@njit(cache=True, **NO_REFCOUNT)
def road_grade(road):
    """sin of the road's inclination (uphill in +X positive): gravity's share along it
    (computed once, when the road is packed: the model's right-hand side reads it)."""
    return road[R.GRADE_SINE]
