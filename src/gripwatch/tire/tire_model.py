"""Python-level tire objects: load a tire, get its per-side coefficient arrays, plot curves.

The numeric work is in the njit kernels of :mod:`gripwatch.tire.dispatch`; this module
builds their coefficient arrays and offers vectorised wrappers for tests and figures.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from gripwatch import compiled
from gripwatch.compiled import NO_REFCOUNT
from gripwatch.tire import dispatch as _dispatch
from gripwatch.tire import dugoff as _dugoff
from gripwatch.tire import kinds as _kinds
from gripwatch.tire import magic_formula as _magic_formula
from gripwatch.tire.dispatch import relaxation_lengths, rolling_radius, tire_forces
from gripwatch.tire.dugoff import DG, dugoff_coefficients, dugoff_coefficients_from_magic_formula
from gripwatch.tire.kinds import KIND_DUGOFF, KIND_INDEX, KIND_MAGIC_FORMULA, TIRE_OWN_FRICTION
from gripwatch.tire.magic_formula import (
    MF,
    mf_cornering_stiffness,
    mf_longitudinal_stiffness,
    mf_own_friction,
    mf_pure_slip_forces,
    mf_shifts,
    pack_magic_formula,
)
from gripwatch.tire.tir import read_tir

# numba keys a cached function by its own file only (see gripwatch.compiled)
compiled.refresh_cache(__file__, [_dispatch, _dugoff, _kinds, _magic_formula])

DEFAULT_TIRE_FILE = (Path(__file__).resolve().parents[1] / "data" / "tires"
                     / "gripwatch-sedan-235-60R17.tir")
"""gripwatch's own default tire (PAC2002 format, not a measured tire)."""

MAGIC_FORMULA = "magic-formula"
DUGOFF = "dugoff"
_SIDES = ("LEFT", "RIGHT")


def _side(side: str) -> str:
    s = str(side).strip().upper()
    if s not in _SIDES:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return s


def _mu_arg(mu_road: float | None) -> float:
    return TIRE_OWN_FRICTION if mu_road is None else float(mu_road)


@njit(cache=True, **NO_REFCOUNT)
def _evaluate_many(coef, fz, kappa, alpha, gamma, mu, pure, fx, fy):
    for i in range(fz.size):
        if pure:
            fx[i], fy[i] = mf_pure_slip_forces(coef, fz[i], kappa[i], alpha[i], gamma[i], mu[i])
        else:
            fx[i], fy[i] = tire_forces(coef, fz[i], kappa[i], alpha[i], gamma[i], mu[i])


@dataclass(frozen=True)
class TireModel:
    """One tire: its kind, its coefficient array as measured, and its basic dimensions.

    Attributes:
        kind: 'magic-formula' or 'dugoff'.
        coefficients: the coefficient array for the side the tire was measured on.
        measured_side: 'LEFT' or 'RIGHT' (TYRESIDE of the .tir file).
        fnomin: nominal load, N (FNOMIN; Dugoff: the reference load).
        unloaded_radius: R0, m.
        vertical_stiffness: C_z, N/m.
        source: the file read, if any.
        format: the .tir format ('PAC2002', 'MF5.2', 'MF6.1', 'MF6.2'), None for Dugoff.
    """

    kind: str
    coefficients: np.ndarray = field(repr=False)
    measured_side: str
    fnomin: float
    unloaded_radius: float
    vertical_stiffness: float
    source: Path | None = None
    format: str | None = None

    @classmethod
    def from_tir(cls, path: str | Path) -> TireModel:
        """A Magic Formula tire from a .tir file."""
        tir = read_tir(path)
        coef = pack_magic_formula(tir)
        coef.setflags(write=False)
        return cls(kind=MAGIC_FORMULA, coefficients=coef, measured_side=tir.tyreside,
                   fnomin=float(coef[MF.FNOMIN]), unloaded_radius=float(coef[MF.R0]),
                   vertical_stiffness=float(coef[MF.CZ]), source=tir.path, format=tir.format)

    @classmethod
    def from_coefficients(cls, coefficients: np.ndarray, measured_side: str = "LEFT"
                          ) -> TireModel:
        """A tire from a coefficient array (Magic Formula or Dugoff)."""
        coef = np.array(coefficients, dtype=np.float64)
        coef.setflags(write=False)
        kind = coef[KIND_INDEX]
        if kind == KIND_MAGIC_FORMULA:
            return cls(kind=MAGIC_FORMULA, coefficients=coef, measured_side=_side(measured_side),
                       fnomin=float(coef[MF.FNOMIN]), unloaded_radius=float(coef[MF.R0]),
                       vertical_stiffness=float(coef[MF.CZ]))
        if kind == KIND_DUGOFF:
            return cls(kind=DUGOFF, coefficients=coef, measured_side=_side(measured_side),
                       fnomin=float(coef[DG.FZ_REF]), unloaded_radius=float(coef[DG.R0]),
                       vertical_stiffness=float(coef[DG.CZ]))
        raise ValueError(f"unknown tire model kind {kind}")

    @classmethod
    def dugoff(cls, cornering_stiffness: float, longitudinal_stiffness: float, **kwargs
               ) -> TireModel:
        """A Dugoff tire; keyword arguments as :func:`dugoff_coefficients`."""
        return cls.from_coefficients(
            dugoff_coefficients(cornering_stiffness, longitudinal_stiffness, **kwargs))

    def to_dugoff(self, fz: float | None = None, *, load_exponent: float = 0.0) -> TireModel:
        """The Dugoff tire with this Magic Formula tire's slopes at ``fz`` (default FNOMIN)."""
        self._require_mf("to_dugoff")
        load = self.fnomin if fz is None else float(fz)
        return self.from_coefficients(dugoff_coefficients_from_magic_formula(
            np.asarray(self.coefficients), load, load_exponent=load_exponent))

    def coefficients_for_side(self, side: str) -> np.ndarray:
        """A fresh (writeable) coefficient array for a tire mounted on ``side``.

        A tire mounted on the side opposite to where it was measured is mirrored:
        ``Fy(alpha, gamma) -> -Fy(-alpha, -gamma)``, ``Fx(alpha, gamma) -> Fx(-alpha, -gamma)``.
        """
        coef = np.array(self.coefficients, dtype=np.float64)
        coef[MF.MIRROR] = 1.0 if _side(side) == self.measured_side else -1.0
        return coef

    def forces(self, fz, kappa, alpha, gamma=0.0, mu_road=None, side: str | None = None,
               *, pure: bool = False):
        """(Fx, Fy) arrays, N, broadcast over the inputs; ``mu_road=None``: own friction.

        ``side`` defaults to the measured side; ``pure=True`` gives the pure-slip curves
        Fx0(kappa) and Fy0(alpha) (Magic Formula only).
        """
        if pure:
            self._require_mf("pure-slip forces")
        coef = self.coefficients_for_side(side or self.measured_side)
        mu = np.nan if mu_road is None else mu_road
        arrays = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64)
                                       for a in (fz, kappa, alpha, gamma, mu)))
        shape = arrays[0].shape
        flat = [np.ascontiguousarray(a).ravel() for a in arrays]
        fx = np.empty(flat[0].size)
        fy = np.empty(flat[0].size)
        _evaluate_many(coef, *flat, pure, fx, fy)
        return fx.reshape(shape), fy.reshape(shape)

    def relaxation_lengths(self, fz: float) -> tuple[float, float]:
        """(sigma_kappa, sigma_alpha), m."""
        return relaxation_lengths(np.asarray(self.coefficients), float(fz))

    def rolling_radius(self, fz: float) -> float:
        """Effective rolling radius, m."""
        return rolling_radius(np.asarray(self.coefficients), float(fz))

    def own_friction(self, fz: float) -> tuple[float, float]:
        """The tire's own peak friction (mu_x, mu_y) at load fz, zero camber."""
        if self.kind == DUGOFF:
            mu = float(self.coefficients[DG.MU])
            return mu, mu
        return mf_own_friction(np.asarray(self.coefficients), float(fz))

    def slip_stiffnesses(self, fz: float, gamma: float = 0.0) -> tuple[float, float]:
        """(K_x, K_y): dFx/dkappa (N) and dFy/dalpha (N/rad, negative) at the curve centres."""
        coef = np.asarray(self.coefficients)
        if self.kind == DUGOFF:
            load = (float(fz) / coef[DG.FZ_REF]) ** coef[DG.LOAD_EXPONENT]
            return float(coef[DG.C_KAPPA] * load), -float(coef[DG.C_ALPHA] * load)
        return (mf_longitudinal_stiffness(coef, float(fz)),
                mf_cornering_stiffness(coef, float(fz), float(gamma)))

    def shifts(self, fz: float, gamma: float = 0.0, mu_road: float | None = None,
               side: str | None = None) -> tuple[float, float, float, float]:
        """(S_Hx, S_Hy, S_Vx, S_Vy) of the pure-slip curves (Magic Formula only)."""
        self._require_mf("shifts")
        coef = self.coefficients_for_side(side or self.measured_side)
        return mf_shifts(coef, float(fz), float(gamma), _mu_arg(mu_road))

    def _require_mf(self, what: str) -> None:
        if self.kind != MAGIC_FORMULA:
            raise ValueError(f"{what} needs a Magic Formula tire, this one is {self.kind}")


def load_tire(path: str | Path | None = None) -> TireModel:
    """The Magic Formula tire of a .tir file; gripwatch's default tire when ``path`` is None."""
    return TireModel.from_tir(DEFAULT_TIRE_FILE if path is None else path)
