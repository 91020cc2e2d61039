"""Magic Formula tires: physical invariants, closed forms and limits on real .tir files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gripwatch.tire import (
    MF,
    TIRE_OWN_FRICTION,
    mf_pure_slip_forces,
    relaxation_lengths,
    rolling_radius,
    tire_forces,
)

KAPPA = np.linspace(-1.0, 1.0, 4001)
ALPHA = np.linspace(-0.6, 0.6, 4001)


def _pure_peaks(tire, fz, mu=None):
    """(max, min) of the pure-slip Fx0(kappa) and Fy0(alpha) curves."""
    fx, _ = tire.forces(fz, KAPPA, 0.0, mu_road=mu, pure=True)
    _, fy = tire.forces(fz, 0.0, ALPHA, mu_road=mu, pure=True)
    return fx.max(), fx.min(), fy.max(), fy.min()


def test_zero_slip_gives_only_the_small_shifts(any_tire):
    """At zero slip and camber: F = K S_H + S_V to first order, a few per cent of Fz."""
    for fz in (0.5 * any_tire.fnomin, any_tire.fnomin):
        fx, fy = any_tire.forces(fz, 0.0, 0.0)
        kx, ky = any_tire.slip_stiffnesses(fz)
        shx, shy, svx, svy = any_tire.shifts(fz)
        assert fx == pytest.approx(kx * shx + svx, abs=0.003 * fz)
        assert fy == pytest.approx(ky * shy + svy, abs=0.003 * fz)
        # The largest, mf_185_80R14's PHX1 K_x, is 3.5 % of Fz.
        assert abs(fx) < 0.036 * fz and abs(fy) < 0.03 * fz


def test_iso_signs(any_tire):
    fz = any_tire.fnomin
    for kappa in (0.02, 0.1, 0.5):
        assert any_tire.forces(fz, kappa, 0.0)[0] > 0.0  # driving pushes forward
        assert any_tire.forces(fz, -kappa, 0.0)[0] < 0.0
    for alpha in (0.02, 0.1, 0.4):
        assert any_tire.forces(fz, 0.0, alpha)[1] < 0.0  # ISO: alpha > 0 gives Fy < 0
        assert any_tire.forces(fz, 0.0, -alpha)[1] > 0.0
    for side in ("left", "right"):
        assert any_tire.forces(fz, 0.0, 0.1, side=side)[1] < 0.0


def test_peak_is_the_peak_factor_and_near_pdx1(shared_tire):
    """Half the peak-to-peak range of each pure-slip curve is D = mu(Fz) Fz (eq. 4.E13)."""
    tire = shared_tire
    fz = tire.fnomin
    fx_max, fx_min, fy_max, fy_min = _pure_peaks(tire, fz)
    mux, muy = tire.own_friction(fz)
    assert 0.5 * (fx_max - fx_min) == pytest.approx(mux * fz, rel=2e-3)
    assert 0.5 * (fy_max - fy_min) == pytest.approx(muy * fz, rel=2e-3)
    # At FNOMIN, PDX1 LMUX apart from the LFZO offset of dfz (Sedan: LFZO = 0.81).
    coef = tire.coefficients
    pdx1_lmux = coef[MF.MUX1]
    assert 0.5 * (fx_max - fx_min) / fz == pytest.approx(pdx1_lmux, rel=0.04)


@pytest.mark.parametrize("mu", [0.3, 0.8, 1.0])
def test_mu_scaling_sets_the_pure_slip_peak(shared_tire, mu):
    tire = shared_tire
    for fz in (0.6 * tire.fnomin, tire.fnomin, 1.4 * tire.fnomin):
        fx_max, fx_min, fy_max, fy_min = _pure_peaks(tire, fz, mu)
        assert 0.5 * (fx_max - fx_min) == pytest.approx(mu * fz, rel=0.01)
        assert 0.5 * (fy_max - fy_min) == pytest.approx(mu * fz, rel=0.01)
        # The same through the combined kernel along the axes.
        fx, _ = tire.forces(fz, KAPPA, 0.0, mu_road=mu)
        _, fy = tire.forces(fz, 0.0, ALPHA, mu_road=mu)
        assert 0.5 * (fx.max() - fx.min()) == pytest.approx(mu * fz, rel=0.01)
        assert 0.5 * (fy.max() - fy.min()) == pytest.approx(mu * fz, rel=0.01)


@pytest.mark.parametrize("mu", [None, 0.3, 1.0])
def test_combined_stays_inside_the_pure_slip_envelope(any_tire, mu):
    tire = any_tire
    fz = tire.fnomin
    fx_max, fx_min, fy_max, fy_min = _pure_peaks(tire, fz, mu)
    ex = max(fx_max, -fx_min)
    ey = max(fy_max, -fy_min)
    kappa, alpha = np.meshgrid(np.linspace(-1.0, 1.0, 161), np.linspace(-0.6, 0.6, 161))
    fx, fy = tire.forces(fz, kappa, alpha, mu_road=mu)
    q = np.sqrt((fx / ex) ** 2 + (fy / ey) ** 2)
    assert q.max() <= 1.02
    if mu is not None:
        # On a given road both semi-axes are mu Fz up to the file's vertical shifts.
        shift = max(ex, ey) / fz - mu
        assert np.hypot(fx, fy).max() <= (1.02 * mu + max(shift, 0.0)) * fz


def test_combined_slip_reduces_each_force(any_tire):
    fz = any_tire.fnomin
    fx_pure, _ = any_tire.forces(fz, 0.1, 0.0)
    fx_comb, _ = any_tire.forces(fz, 0.1, 0.15)
    _, fy_pure = any_tire.forces(fz, 0.0, 0.08)
    _, fy_comb = any_tire.forces(fz, 0.15, 0.08)
    assert abs(fx_comb) < 0.9 * abs(fx_pure)
    assert abs(fy_comb) < 0.9 * abs(fy_pure)


def test_low_mu_combined_slip_is_scaled_with_the_peak_slip(default_tire):
    """At mu 0.3 the lateral peak slip shrinks; combined slip must shrink Fx there too."""
    tire = default_tire
    fz = tire.fnomin
    for mu in (0.3, 1.0):
        kappa, alpha = np.meshgrid(np.linspace(-0.5, 0.5, 201), np.linspace(-0.4, 0.4, 201))
        fx, fy = tire.forces(fz, kappa, alpha, mu_road=mu)
        assert np.hypot(fx, fy).max() <= 1.02 * mu * fz
    # Similarity: F(kappa, alpha; mu) ~ lambda F(kappa/lambda, alpha/lambda; mu0) when the
    # tire's own mu_x and mu_y are scaled alike; test it at the tire's mean friction.
    mux, muy = tire.own_friction(fz)
    fx1, fy1 = tire.forces(fz, 0.04, 0.03, mu_road=0.3)
    lam_x, lam_y = 0.3 / mux, 0.3 / muy
    fx0, fy0 = tire.forces(fz, 0.04 / lam_x, 0.03 / lam_y)
    assert fx1 == pytest.approx(lam_x * fx0, rel=5e-3)  # 0.13 % measured
    assert fy1 == pytest.approx(lam_y * fy0, rel=5e-3)  # 0.18 %: a slip scaled with the
    # wrong friction (lam_x for lam_y) moves it by 1.6-6 %


def test_mirroring(shared_tire):
    """Mounted on the other side: Fy(kappa, alpha, gamma) -> -Fy(kappa, -alpha, -gamma)."""
    tire = shared_tire
    other = "LEFT" if tire.measured_side == "RIGHT" else "RIGHT"
    fz = tire.fnomin
    kappa, alpha, gamma = np.meshgrid([-0.2, 0.0, 0.05], np.linspace(-0.3, 0.3, 13),
                                      [-0.03, 0.0, 0.04])
    fx_m, fy_m = tire.forces(fz, kappa, alpha, gamma, side=tire.measured_side)
    fx_o, fy_o = tire.forces(fz, kappa, -alpha, -gamma, side=other)
    np.testing.assert_allclose(fy_o, -fy_m, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(fx_o, fx_m, rtol=1e-12, atol=1e-9)
    # The shifts make the mirror image differ from the original (so the test can fail).
    _, fy_plain = tire.forces(fz, 0.0, 0.0, side=other)
    _, fy_meas = tire.forces(fz, 0.0, 0.0, side=tire.measured_side)
    assert fy_plain == pytest.approx(-fy_meas)
    assert abs(fy_meas) > 1.0


def test_slip_stiffnesses_equal_finite_differences(any_tire):
    """dF/dslip at the curve centre equals the analytic K = B C D (eq. 4.E15, 4.E25)."""
    tire = any_tire
    for fz in (0.5 * tire.fnomin, tire.fnomin, 1.5 * tire.fnomin):
        for gamma in (0.0, 0.03):
            kx, ky = tire.slip_stiffnesses(fz, gamma)
            shx, shy, _, _ = tire.shifts(fz, gamma)
            h = 1e-5
            fx_p, _ = tire.forces(fz, -shx + h, 0.0, gamma, pure=True)
            fx_m, _ = tire.forces(fz, -shx - h, 0.0, gamma, pure=True)
            _, fy_p = tire.forces(fz, 0.0, -shy + h, gamma, pure=True)
            _, fy_m = tire.forces(fz, 0.0, -shy - h, gamma, pure=True)
            assert (fx_p - fx_m) / (2 * h) == pytest.approx(kx, rel=0.01)
            assert (fy_p - fy_m) / (2 * h) == pytest.approx(ky, rel=0.01)
            assert ky < 0.0 < kx


def test_cornering_stiffness_through_the_combined_kernel(any_tire):
    tire = any_tire
    fz = tire.fnomin
    _, ky = tire.slip_stiffnesses(fz)
    _, shy, _, _ = tire.shifts(fz)
    h = 1e-5
    _, fy_p = tire.forces(fz, 0.0, -shy + h)
    _, fy_m = tire.forces(fz, 0.0, -shy - h)
    assert (fy_p - fy_m) / (2 * h) == pytest.approx(ky, rel=0.01)


def test_load_sensitivity(shared_tire):
    tire = shared_tire
    coef = tire.coefficients
    loads = tire.fnomin * np.array([0.5, 1.0, 1.5])
    peaks_x = []
    peaks_y = []
    for fz in loads:
        fx_max, fx_min, fy_max, fy_min = _pure_peaks(tire, fz)
        peaks_x.append(0.5 * (fx_max - fx_min))
        peaks_y.append(0.5 * (fy_max - fy_min))
    assert np.all(np.diff(peaks_x) > 0) and np.all(np.diff(peaks_y) > 0)
    if coef[MF.MUX2] < 0:
        assert np.all(np.diff(np.array(peaks_x) / loads) < 0)
    if coef[MF.MUY2] < 0:
        assert np.all(np.diff(np.array(peaks_y) / loads) < 0)


def test_no_load_no_force_and_bounded_at_extreme_slip(any_tire):
    coef = any_tire.coefficients_for_side("left")
    for fz in (0.0, -100.0):
        assert tire_forces(coef, fz, 0.3, 0.2, 0.0, TIRE_OWN_FRICTION) == (0.0, 0.0)
    fz = any_tire.fnomin
    mux, muy = any_tire.own_friction(fz)
    bound = 1.1 * max(mux, muy) * fz
    for kappa in (-1.0, -0.999, 5.0, 1e4):
        for alpha in (-math.pi / 2, -1.0, 0.0, 1.0, math.pi / 2):
            fx, fy = tire_forces(coef, fz, kappa, alpha, 0.0, TIRE_OWN_FRICTION)
            assert math.isfinite(fx) and math.isfinite(fy)
            assert math.hypot(fx, fy) <= bound


def test_zero_road_friction_gives_zero_force(default_tire):
    coef = default_tire.coefficients_for_side("left")
    assert tire_forces(coef, 5000.0, 0.1, 0.1, 0.0, 0.0) == (0.0, 0.0)
    # NaN means the tire's own friction, like TIRE_OWN_FRICTION.
    own = tire_forces(coef, 5000.0, 0.1, 0.0, 0.0, TIRE_OWN_FRICTION)
    assert tire_forces(coef, 5000.0, 0.1, 0.0, 0.0, math.nan) == own


def test_camber_thrust_follows_the_lean(any_tire):
    """A positive ISO inclination (top towards -y) pushes towards -y at zero slip."""
    fz = any_tire.fnomin
    _, fy0 = any_tire.forces(fz, 0.0, 0.0, 0.0)
    _, fy_g = any_tire.forces(fz, 0.0, 0.0, 0.05)
    assert fy_g < fy0


def test_relaxation_lengths_and_rolling_radius(any_tire):
    tire = any_tire
    coef = tire.coefficients_for_side("right")
    r0 = tire.unloaded_radius
    radii = [rolling_radius(coef, fz) for fz in np.linspace(0.0, 2.0 * tire.fnomin, 9)]
    assert radii[0] == pytest.approx(r0, rel=0.01)
    assert np.all(np.diff(radii) < 0.0)
    # The effective radius lies between the loaded radius R0 - rho and R0.
    fz = tire.fnomin
    re = rolling_radius(coef, fz)
    assert r0 - fz / tire.vertical_stiffness < re < r0
    for fz in (0.3 * tire.fnomin, tire.fnomin):
        sk, sa = relaxation_lengths(coef, fz)
        assert 0.05 < sk < 1.5 and 0.05 < sa < 1.5
    sk1, sa1 = relaxation_lengths(coef, 0.3 * tire.fnomin)
    sk2, sa2 = relaxation_lengths(coef, tire.fnomin)
    assert sk2 > sk1 and sa2 > sa1
    assert min(relaxation_lengths(coef, 0.0)) > 0.0


def test_pure_kernel_matches_combined_along_the_axes(default_tire):
    coef = default_tire.coefficients_for_side("left")
    for kappa in (-0.3, -0.05, 0.02, 0.2):
        fx_c, _ = tire_forces(coef, 4500.0, kappa, 0.0, 0.0, 0.8)
        fx_p, _ = mf_pure_slip_forces(coef, 4500.0, kappa, 0.0, 0.0, 0.8)
        assert fx_c == pytest.approx(fx_p, rel=1e-3)


def test_unknown_kind_is_nan(default_tire):
    coef = default_tire.coefficients_for_side("left")
    coef[MF.KIND] = 7.0
    fx, fy = tire_forces(coef, 5000.0, 0.1, 0.0, 0.0, 1.0)
    assert math.isnan(fx) and math.isnan(fy)
    assert math.isnan(rolling_radius(coef, 5000.0))
