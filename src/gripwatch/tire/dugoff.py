"""Dugoff's tire model: combined-slip forces from two stiffnesses and one friction.

Source: H. Dugoff, P. S. Fancher, L. Segel, "Tire performance characteristics affecting
vehicle response to steering and braking control inputs", HSRI report, 1969/1970; in the
form of R. Rajamani, *Vehicle Dynamics and Control*, 2nd ed., Springer 2012, sec. 13.8:

    lambda = mu Fz (1 + kappa) / (2 sqrt((C_kappa kappa)^2 + (C_alpha tan alpha)^2))
    f(lambda) = (2 - lambda) lambda  if lambda < 1,  else 1
    Fx = C_kappa kappa / (1 + kappa) f(lambda)
    Fy = -C_alpha tan(alpha) / (1 + kappa) f(lambda)          (ISO-W: alpha > 0 gives Fy < 0)

with ISO-W slips (``kappa`` positive driving, ``alpha = atan(vy/|vx|)``), stiffnesses as
positive magnitudes. The resultant is ``mu Fz (1 - lambda/2)`` while sliding (lambda < 1):
it never exceeds ``mu Fz``, and it tends to ``mu Fz`` along the slip direction as the slip
grows.

Departures and choices:
- No speed-dependent friction reduction (Dugoff's ``1 - e_r v sqrt(kappa^2 + tan^2 alpha)``):
  the road friction comes in as ``mu_road``.
- The factor ``1 + kappa`` is clipped at 0: at a reversed wheel (``kappa < -1``) the tire
  slides at full friction along the slip direction instead of flipping the force sign.
- The sliding branch is written without dividing by ``1 + kappa``, so the locked wheel
  (``kappa = -1``) is finite: ``F = mu Fz (C kappa, -C tan alpha) / S``.
- Optional load dependence of the stiffnesses, ``C(Fz) = C_ref (Fz/Fz_ref)^p``; ``p = 0``
  (the default) is the classic model with constant stiffnesses.
- Relaxation lengths are constants from the coefficient array; the effective rolling radius
  is ``R0 - rho/3`` with ``rho = Fz / C_z``, the small-angle estimate of
  ``R0 sin(theta)/theta`` for a tread that does not stretch (e.g. Jazar, *Vehicle Dynamics:
  Theory and Application*).
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit

from gripwatch import compiled
from gripwatch.compiled import NO_REFCOUNT
from gripwatch.tire import kinds as _kinds
from gripwatch.tire.kinds import (
    COEFFICIENT_LENGTH,
    KIND_DUGOFF,
    KIND_INDEX,
    KIND_MAGIC_FORMULA,
    SIGMA_MIN,
)

# numba keys a cached function by its own file only (see gripwatch.compiled)
compiled.refresh_cache(__file__, [_kinds])


class DG(IntEnum):
    """Index map of a Dugoff coefficient array (frozen: append, never renumber)."""

    KIND = KIND_INDEX
    MIRROR = 1          # kept for a uniform layout; Dugoff's tire is symmetric
    C_KAPPA = 2         # N per unit slip, at the reference load
    C_ALPHA = 3         # N/rad (magnitude), at the reference load
    MU = 4              # the tire's own friction, used when mu_road < 0
    FZ_REF = 5          # N, load at which the stiffnesses are given
    LOAD_EXPONENT = 6   # p in C(Fz) = C_ref (Fz / Fz_ref)^p
    R0 = 7              # m, unloaded radius
    CZ = 8              # N/m, vertical stiffness
    SIGMA_KAPPA = 9     # m, longitudinal relaxation length
    SIGMA_ALPHA = 10    # m, lateral relaxation length


def dugoff_coefficients(
    cornering_stiffness: float,
    longitudinal_stiffness: float,
    *,
    mu: float = 1.0,
    unloaded_radius: float = 0.365,
    vertical_stiffness: float = 250000.0,
    sigma_kappa: float = 0.3,
    sigma_alpha: float = 0.5,
    reference_load: float = 5000.0,
    load_exponent: float = 0.0,
) -> np.ndarray:
    """Coefficient array of a Dugoff tire.

    Args:
        cornering_stiffness: C_alpha, N/rad, positive magnitude, at ``reference_load``.
        longitudinal_stiffness: C_kappa, N per unit slip ratio, positive, at ``reference_load``.
        mu: the tire's own friction, used when the kernel gets ``mu_road < 0``.
        unloaded_radius: R0, m.
        vertical_stiffness: C_z, N/m (for the rolling radius).
        sigma_kappa: longitudinal relaxation length, m.
        sigma_alpha: lateral relaxation length, m.
        reference_load: Fz_ref, N, the load the stiffnesses belong to.
        load_exponent: p of ``C(Fz) = C_ref (Fz/Fz_ref)^p``; 0 keeps them constant.
    """
    checks = {
        "cornering_stiffness": cornering_stiffness,
        "longitudinal_stiffness": longitudinal_stiffness,
        "unloaded_radius": unloaded_radius,
        "vertical_stiffness": vertical_stiffness,
        "sigma_kappa": sigma_kappa,
        "sigma_alpha": sigma_alpha,
        "reference_load": reference_load,
    }
    for name, value in checks.items():
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and positive, got {value}")
    if not (math.isfinite(mu) and mu >= 0.0):
        raise ValueError(f"mu must be finite and >= 0, got {mu}")
    if not math.isfinite(load_exponent):
        raise ValueError(f"load_exponent must be finite, got {load_exponent}")
    c = np.zeros(COEFFICIENT_LENGTH)
    c[DG.KIND] = KIND_DUGOFF
    c[DG.MIRROR] = 1.0
    c[DG.C_KAPPA] = longitudinal_stiffness
    c[DG.C_ALPHA] = cornering_stiffness
    c[DG.MU] = mu
    c[DG.FZ_REF] = reference_load
    c[DG.LOAD_EXPONENT] = load_exponent
    c[DG.R0] = unloaded_radius
    c[DG.CZ] = vertical_stiffness
    c[DG.SIGMA_KAPPA] = sigma_kappa
    c[DG.SIGMA_ALPHA] = sigma_alpha
    return c


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def dugoff_forces(coef, fz, kappa, alpha, gamma, mu_road):
    """(Fx, Fy), N, of a Dugoff tire; ``gamma`` is ignored (no camber in the model)."""
    if not fz > 0.0:
        return 0.0, 0.0
    mu = mu_road if mu_road >= 0.0 else coef[DG.MU]
    load_factor = 1.0
    if coef[DG.LOAD_EXPONENT] != 0.0:
        load_factor = (fz / coef[DG.FZ_REF]) ** coef[DG.LOAD_EXPONENT]
    sx = coef[DG.C_KAPPA] * load_factor * kappa
    sy = coef[DG.C_ALPHA] * load_factor * math.tan(alpha)
    s = math.sqrt(sx * sx + sy * sy)
    if s < 1e-12:
        return 0.0, 0.0
    one_k = 1.0 + kappa
    if one_k < 0.0:
        one_k = 0.0
    lam = mu * fz * one_k / (2.0 * s)  # Rajamani 2012, sec. 13.8
    if lam >= 1.0:
        return sx / one_k, -sy / one_k
    # f(lambda) / (1 + kappa) = mu Fz (2 - lambda) / (2 S): no division by 1 + kappa.
    f = mu * fz * (2.0 - lam) / (2.0 * s)
    return sx * f, -sy * f


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def dugoff_relaxation_lengths(coef, fz):
    """(sigma_kappa, sigma_alpha), m: the constants of the coefficient array."""
    return max(coef[DG.SIGMA_KAPPA], SIGMA_MIN), max(coef[DG.SIGMA_ALPHA], SIGMA_MIN)


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def dugoff_rolling_radius(coef, fz):
    """R_e = R0 - rho/3, rho = Fz / C_z (module docstring); R0 for fz <= 0."""
    rho = fz / coef[DG.CZ] if fz > 0.0 else 0.0
    return coef[DG.R0] - rho / 3.0


def dugoff_coefficients_from_magic_formula(
    mf_coefficients: np.ndarray, fz: float, *, load_exponent: float = 0.0
) -> np.ndarray:
    """A Dugoff tire with a Magic Formula tire's slopes, friction and lengths at load ``fz``.

    C_kappa = K_x(fz), C_alpha = |K_y(fz)| (slopes at zero camber, eq. 4.E15/4.E25 of
    Pacejka 2012), mu = the mean of the tire's own mu_x and mu_y at fz, relaxation lengths and
    radius from the Magic Formula tire at fz. ``load_exponent`` as in
    :func:`dugoff_coefficients`, with fz as the reference load.
    """
    # Imported here: the Magic Formula module is only needed for this conversion.
    from gripwatch.tire.magic_formula import (
        MF,
        mf_cornering_stiffness,
        mf_longitudinal_stiffness,
        mf_own_friction,
        mf_relaxation_lengths,
    )

    if mf_coefficients[KIND_INDEX] != KIND_MAGIC_FORMULA:
        raise ValueError("not a Magic Formula coefficient array")
    if not (math.isfinite(fz) and fz > 0.0):
        raise ValueError(f"fz must be finite and positive, got {fz}")
    mux, muy = mf_own_friction(mf_coefficients, fz)
    sigma_kappa, sigma_alpha = mf_relaxation_lengths(mf_coefficients, fz)
    return dugoff_coefficients(
        cornering_stiffness=abs(mf_cornering_stiffness(mf_coefficients, fz, 0.0)),
        longitudinal_stiffness=mf_longitudinal_stiffness(mf_coefficients, fz),
        mu=0.5 * (mux + muy),
        unloaded_radius=float(mf_coefficients[MF.R0]),
        vertical_stiffness=float(mf_coefficients[MF.CZ]),
        sigma_kappa=sigma_kappa,
        sigma_alpha=sigma_alpha,
        reference_load=fz,
        load_exponent=load_exponent,
    )
