"""The per-wheel tire kernels the vehicle model calls, dispatching on the model kind.

All take a coefficient array ``coef`` (1-D float64, length COEFFICIENT_LENGTH) made by
:meth:`gripwatch.tire.TireModel.coefficients_for_side` (or :func:`dugoff_coefficients`),
already mirrored for the side the tire is mounted on. Conventions are ISO-W:
``kappa = (omega R_e - vx)/|vx|`` (driving positive gives Fx > 0),
``alpha = atan(vy/|vx|)`` (positive gives Fy < 0 for a normal tire), ``gamma`` inclination,
rad; forces in the wheel frame, x forward, y left; ``fz <= 0`` gives zero forces.
``mu_road`` is the road's peak friction; a negative value (TIRE_OWN_FRICTION) or NaN uses
the tire's own. An unknown kind returns NaN, so a wrong array cannot pass unnoticed.
"""

from __future__ import annotations

from numba import njit

from gripwatch import compiled
from gripwatch.compiled import NO_REFCOUNT
from gripwatch.tire import dugoff as _dugoff
from gripwatch.tire import kinds as _kinds
from gripwatch.tire import magic_formula as _magic_formula
from gripwatch.tire.dugoff import dugoff_forces, dugoff_relaxation_lengths, dugoff_rolling_radius
from gripwatch.tire.kinds import KIND_DUGOFF, KIND_INDEX, KIND_MAGIC_FORMULA
from gripwatch.tire.magic_formula import mf_forces, mf_relaxation_lengths, mf_rolling_radius

# numba keys a cached function by its own file only (see gripwatch.compiled)
compiled.refresh_cache(__file__, [_dugoff, _kinds, _magic_formula])

_NAN = float("nan")


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def tire_forces(coef, fz, kappa, alpha, gamma, mu_road):
    """(Fx, Fy), N, of one tire at load fz, slips kappa/alpha, camber gamma, road mu_road."""
    kind = coef[KIND_INDEX]
    if kind == KIND_MAGIC_FORMULA:
        return mf_forces(coef, fz, kappa, alpha, gamma, mu_road)
    if kind == KIND_DUGOFF:
        return dugoff_forces(coef, fz, kappa, alpha, gamma, mu_road)
    return _NAN, _NAN


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def relaxation_lengths(coef, fz):
    """(sigma_kappa, sigma_alpha), m, at load fz (floored at SIGMA_MIN)."""
    kind = coef[KIND_INDEX]
    if kind == KIND_MAGIC_FORMULA:
        return mf_relaxation_lengths(coef, fz)
    if kind == KIND_DUGOFF:
        return dugoff_relaxation_lengths(coef, fz)
    return _NAN, _NAN


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def rolling_radius(coef, fz):
    """Effective rolling radius R_e, m, at load fz (unloaded value for fz <= 0)."""
    kind = coef[KIND_INDEX]
    if kind == KIND_MAGIC_FORMULA:
        return mf_rolling_radius(coef, fz)
    if kind == KIND_DUGOFF:
        return dugoff_rolling_radius(coef, fz)
    return _NAN
