"""Peak friction grid posterior: limiting cases, identifiability, memory, change, reference logs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from gripwatch.estimation import peak_friction as pf
from gripwatch.model.params import load_vehicle


class Wheel:
    """One wheel's posterior fed with normalised force and slip, 25 Hz like the estimator."""

    def __init__(self, tuning=None):
        self.p = pf.pack_peak_friction(tuning)
        self.mus = pf.mu_grid(self.p)
        self.state = pf.new_peak_friction_state(self.p, 1)
        self.last = np.zeros(3)
        self.scratch = np.empty(pf.SCRATCH_SIZE)

    def feed(self, y, sx, sy, fz=4000.0, dt=0.04, slip_var=1e-6, force_bias_var=0.0,
             static_load=0.0):
        fx = y * fz * (sx / max(np.hypot(sx, sy), 1e-12)) if (sx or sy) else 0.0
        fy = np.sqrt(max((y * fz) ** 2 - fx * fx, 0.0))
        pf.peak_friction_update(self.state, 0, self.p, self.mus, dt, fx, fy, fz, 50.0**2,
                                50.0**2, sx, sy, slip_var, slip_var, self.last, self.scratch,
                                static_load, force_bias_var)

    def moments(self):
        return pf.peak_friction_moments(self.state, 0, self.mus, self.p)


def tire(mu, slip, stiffness=20.0):
    """A saturating tire that is none of the estimator's shapes: mu tanh(c s / mu)."""
    return mu * np.tanh(stiffness * slip / mu)


def test_shape_slopes_match_finite_differences():
    for s in range(pf.N_SHAPES):
        kinks = (0.5, 3.0, pf.SHAPES[s, 3])
        for x in np.linspace(0.05, 4.0, 40):
            if min(abs(x - k) for k in kinks) < 1e-3:
                continue
            g, dg = pf.shape(x, s)
            num = (pf.shape(x + 1e-6, s)[0] - pf.shape(x - 1e-6, s)[0]) / 2e-6
            assert dg == pytest.approx(num, abs=1e-6)
            assert 0.0 <= g <= 1.0
        assert pf.shape(1e-6, s)[1] == pytest.approx(1.0, abs=1e-5)  # linear at first
        assert pf.shape(50.0, s)[0] > 0.99  # saturates at mu


@pytest.mark.parametrize("c, e", [(1.35, 0.0), (1.48, -0.35), (1.89, 0.46)])
def test_magic_formula_shapes_peak_at_one(c, e):
    s = [k for k in range(pf.N_SHAPES) if pf.SHAPES[k, 1] == c and pf.SHAPES[k, 2] == e][0]
    x_peak = pf.SHAPES[s, 3]
    xs = np.linspace(0.01, 3 * x_peak, 3000)
    phi = xs / c
    magic = np.sin(c * np.arctan(phi - e * (phi - np.arctan(phi))))
    assert xs[np.argmax(magic)] == pytest.approx(x_peak, rel=2e-3)
    assert magic.max() == pytest.approx(1.0, abs=1e-6)  # sampled near the peak
    below = xs < x_peak
    # the tabulated shape against the exact formula, between and at the table's nodes
    tabulated = np.array([pf.shape(x, s) for x in xs[below]])
    exact = np.array([pf.magic_formula_shape(x, c, e) for x in xs[below]])
    assert np.allclose(exact[:, 0], magic[below], atol=1e-12)
    assert np.abs(tabulated[:, 0] - exact[:, 0]).max() < 1e-9
    assert np.abs(tabulated[:, 1] - exact[:, 1]).max() < 1e-6
    assert pf.shape(1.5 * x_peak, s) == (1.0, 0.0)  # flat past the peak (fall-off allowed)
    with pytest.raises(ValueError, match="1 < C < 2"):
        pf.magic_formula_peak(2.5, 0.0)


def test_theoretical_slip_definitions():
    sx, sy = pf.theoretical_slip(20.0, -0.4, 20.0 * 1.05 / 0.3, 0.3)  # 5 % drive slip
    assert sx == pytest.approx(0.05 / 1.05)
    assert sy == pytest.approx(0.02 / 1.05)


def test_prior_is_wide():
    w = Wheel()
    mean, sd = w.moments()
    assert mean == pytest.approx(0.65, abs=1e-9)
    floor = w.p[pf.PF.STD_FLOOR]
    assert sd == pytest.approx(np.sqrt(1.1**2 / 12 + floor**2), rel=1e-6)


def test_gentle_driving_is_never_a_confident_low_mu(rng):
    w = Wheel()
    for k in range(500):  # 20 s, the tire uses at most 25 % of a 1.0 road
        slip = 0.0125 * abs(np.sin(0.3 * k * 0.04))
        w.feed(tire(1.0, slip) + rng.normal(0, 0.01), 0.0, slip)
    mean, sd = w.moments()
    assert sd > 0.15
    assert mean > 0.5
    assert mean - 2 * sd < 1.0


@pytest.mark.parametrize("mu", [0.3, 0.6, 0.9])
def test_saturating_tire_identifies_mu_and_remembers_it(mu, rng):
    w = Wheel()
    slips = np.linspace(0.0, 4.0 * mu / 20.0, 250)  # 10 s ramp well into saturation
    for s in slips:
        w.feed(tire(mu, s) + rng.normal(0, 0.01), 0.0, s)
    mean, sd = w.moments()
    assert abs(mean - mu) < 0.1
    assert abs(mean - mu) < 2 * sd
    assert sd < 0.1
    for _ in range(750):  # 30 s of straight, force-free driving
        w.feed(0.0 + abs(rng.normal(0, 0.005)), 0.0, 0.0)
    mean2, sd2 = w.moments()
    assert abs(mean2 - mean) < 0.03  # held, not decayed towards the friction in use (0)
    assert sd <= sd2 < 0.12


def test_the_friction_reported_is_at_the_static_load(rng):
    """A tire at twice its static load saturates at mu (1 + s (2 - 1)), s the load
    sensitivity; the estimate names the road's friction at the static load, mu."""
    tuning = pf.PeakFrictionTuning(load_sensitivity=-0.2)
    slips = np.linspace(0.0, 4.0 * 0.6 / 20.0, 250)
    noise = rng.normal(0, 0.01, slips.size)
    means = {}
    for static_load in (0.0, 4000.0):  # 0: no load sensitivity
        w = Wheel(tuning)
        for s, e in zip(slips, noise, strict=True):
            w.feed(tire(0.8 * 0.6, s) + e, 0.0, s, fz=8000.0, static_load=static_load)
        means[static_load] = w.moments()[0]
    assert means[0.0] == pytest.approx(0.48, abs=0.05)
    assert means[4000.0] / means[0.0] == pytest.approx(1.0 / 0.8, rel=0.05)


@pytest.mark.parametrize("exponent, within", [(-0.4, True), (0.0, False)])
def test_a_tire_whose_stiffness_per_unit_load_falls_with_load(exponent, within, rng):
    """A real tire's cornering stiffness per unit load falls with the load (here as
    (Fz / static)^-0.4); learnt at the static load, an inner wheel at 0.45 of it is stiffer
    than the fit expects, its curve at 0.85 of the friction looks straighter, and the road
    reads as grippier, unless the fit is given the tire's exponent."""
    mu, fz0, ratio = 0.8, 4000.0, 0.45
    w = Wheel(pf.PeakFrictionTuning(cy_load_exponent=exponent))
    gentle = np.concatenate([np.linspace(0.0, 0.012, 50), np.linspace(0.012, 0.0, 50)])
    for s in np.tile(gentle, 3):  # gentle curves at the static load teach the stiffness
        w.feed(tire(mu, s) + rng.normal(0, 0.01), 0.0, s, fz=fz0, static_load=fz0)
    stiffness = 20.0 * ratio ** -0.4
    s_end = np.arctanh(0.85) * mu / stiffness
    for s in np.concatenate([np.linspace(0.0, s_end, 50), np.full(100, s_end)]):
        w.feed(tire(mu, s, stiffness) + rng.normal(0, 0.01), 0.0, s, fz=ratio * fz0,
               static_load=fz0)
    mean, sd = w.moments()
    if within:
        assert abs(mean - mu) < 0.1 and abs(mean - mu) < 2 * sd
    else:
        assert mean - mu > 0.2 and mean - mu > 2 * sd


def test_a_certain_slip_leaves_the_relative_slip_error_out(rng):
    """The fit's relative slip error is bounded by the filter's slip variance: where the
    filter is sure of the slip, the posterior is the one without it, to rounding."""
    with_scale = Wheel()
    white = Wheel(pf.PeakFrictionTuning(slip_scale_time=0.0))
    for s in np.linspace(0.0, 4.0 * 0.6 / 20.0, 250):
        y = tire(0.6, s) + rng.normal(0, 0.01)
        with_scale.feed(y, 0.0, s, slip_var=0.0)
        white.feed(y, 0.0, s, slip_var=0.0)
    np.testing.assert_allclose(with_scale.state, white.state, rtol=1e-9, atol=1e-12)


def test_the_relative_slip_error_stays_bounded_and_each_fit_consistent(rng):
    """Fed combined slips that the filter holds uncertain by 20 %, each bin's (c_x, c_y, rho,
    bias) covariance (the force read with a slow error of 20 %) stays positive
    semi-definite, with rho coupled to both stiffnesses, rho within its bound and its
    variance within the filter's (capped); the tire's friction is still found once it
    saturates."""
    w = Wheel()
    cap = pf.PeakFrictionTuning().slip_scale_max
    for s in np.linspace(0.0, 4.0 * 0.6 / 20.0, 250):
        y = tire(0.6, np.hypot(s, 0.3 * s)) + rng.normal(0, 0.01)
        w.feed(y, 0.3 * s, s, slip_var=(0.2 * s) ** 2, force_bias_var=(0.2 * y * 4000.0) ** 2)
    st = w.state[0]
    G = pf.G
    cov = np.array([[st[G.PXX], st[G.PXY], st[G.PXR], st[G.PXB]],
                    [st[G.PXY], st[G.PYY], st[G.PYR], st[G.PYB]],
                    [st[G.PXR], st[G.PYR], st[G.PRR], st[G.PRB]],
                    [st[G.PXB], st[G.PYB], st[G.PRB], st[G.PBB]]]).transpose(2, 0, 1)
    scale = np.sqrt(np.einsum("bii->bi", cov))
    corr = cov / (scale[:, :, None] * scale[:, None, :])
    assert np.linalg.eigvalsh(corr).min() > -1e-9
    assert np.abs(corr[:, 0, 2]).max() > 0.05 and np.abs(corr[:, 1, 2]).max() > 0.05
    assert np.abs(st[G.RHO]).max() <= cap
    assert st[G.PRR].max() <= min(0.2, cap) ** 2 * (1 + 1e-9)
    mean, sd = w.moments()
    assert abs(mean - 0.6) < 0.1 and abs(mean - 0.6) < 2 * sd


def test_the_relative_slip_error_steps_in_time_also_where_the_update_is_gated(rng):
    """rho is a Gauss-Markov process: over a call the gates skip (no load) its mean decays
    with the correlation time; where the filter's slip variance drops below the bin's, the
    variance is scaled down to it with the mean (the mean stays as many sigmas out)."""
    tuning = pf.PeakFrictionTuning()
    w = Wheel(tuning)
    for s in np.linspace(0.0, 0.03, 100):
        w.feed(tire(0.8, s) + rng.normal(0, 0.01), 0.0, s, slip_var=(0.3 * s) ** 2)
    G = pf.G
    rho0 = w.state[0, G.RHO].copy()
    assert np.abs(rho0).max() > 1e-3  # the fits moved rho
    a = np.exp(-1.0 / tuning.slip_scale_time)
    # 1 s with no load on the wheel (gated), the filter's relative slip variance as large
    w.feed(0.0, 0.0, 0.03, fz=0.0, dt=1.0, slip_var=(0.3 * 0.03) ** 2)
    np.testing.assert_allclose(w.state[0, G.RHO], a * rho0, rtol=1e-12, atol=1e-15)
    # the filter now sure of the slip to 1 %: the Gauss-Markov step's variance is scaled
    # down to it, and the mean with it
    rho1 = w.state[0, G.RHO].copy()
    p1 = w.state[0, G.PRR].copy()
    v = 0.01**2
    w.feed(0.0, 0.0, 0.03, fz=0.0, dt=1.0, slip_var=v * 0.03**2)
    stepped = a * a * p1 + (1 - a * a) * v
    np.testing.assert_allclose(w.state[0, G.PRR], v, rtol=1e-12)
    np.testing.assert_allclose(w.state[0, G.RHO], a * rho1 * np.sqrt(v / stepped), rtol=1e-9,
                               atol=1e-15)


def test_a_slip_within_its_noise_is_no_evidence(rng):
    """A slip within its one-sigma noise (min_slip_snr) makes no update: the posterior only
    diffuses over the elapsed time, exactly as where the wheel carries no load; a slip
    beyond its noise is taken."""
    def wheel():
        w = Wheel()
        for s in np.linspace(0.0, 0.08, 50):  # a tire that saturates on mu 0.8
            w.feed(tire(0.8, s) + rng.normal(0, 0.005), 0.0, s)
        return w

    def update(w, fz, sx, sy):
        return pf.peak_friction_update(w.state, 0, w.p, w.mus, 0.5, 120.0, 0.0, fz, 2500.0,
                                       2500.0, sx, sy, 1e-6, 1e-6, w.last, w.scratch)

    quiet, unloaded = wheel(), wheel()
    unloaded.state[:] = quiet.state
    assert not update(quiet, 4000.0, 0.002, 0.002)  # 0.002^2 / 1.7e-5 + ... < 1
    assert not update(unloaded, 0.0, 0.002, 0.002)  # no load: the diffusion only
    np.testing.assert_array_equal(quiet.state, unloaded.state)
    assert update(quiet, 4000.0, 0.01, 0.0)


def test_friction_in_use_above_the_estimate_lifts_it_at_once(rng):
    w = Wheel()
    for s in np.linspace(0.0, 0.05, 250):
        w.feed(tire(0.3, s), 0.0, s)
    assert w.moments()[0] < 0.4
    for _ in range(12):  # 0.5 s on a grippier surface, the tire uses 0.6
        w.feed(0.6 + rng.normal(0, 0.01), 0.0, 0.04)
    assert w.moments()[0] > 0.55


def test_a_force_with_a_model_bias_is_not_a_confident_lower_bound(rng):
    """An inner wheel whose share of the axle's force is a model (twice the truth on the
    independent car): counted as a slow bias, its friction in use no longer pins the peak
    friction from below; the same points without it do. The bias is a share of the force,
    as the estimator's split error is."""
    plain, biased = Wheel(), Wheel()
    for s in np.linspace(0.0, 4.0 * 0.8 / 20.0, 250):  # into saturation at 0.8
        y = tire(0.8, s) + rng.normal(0, 0.01)
        plain.feed(y, 0.0, s)
        biased.feed(y, 0.0, s, force_bias_var=(0.3 * y * 4000.0) ** 2)
    (m_plain, sd_plain), (m_biased, sd_biased) = plain.moments(), biased.moments()
    assert abs(m_plain - 0.8) < 0.05 and abs(m_biased - 0.8) < 0.05  # same centre
    assert sd_biased > 1.3 * sd_plain  # measured: 0.076 against 0.051
    # the biased wheel's posterior keeps weight below the friction it seems to use
    marg = np.empty(pf.N_MU)
    pf.marginal(biased.state, 0, marg)
    below = marg[biased.mus < 0.75].sum() / marg.sum()
    pf.marginal(plain.state, 0, marg)
    assert below > 0.1 > 100.0 * marg[plain.mus < 0.75].sum() / marg.sum()



@pytest.mark.parametrize("as_state, covered", ((True, True), (False, False)))
def test_an_unloaded_wheel_read_too_high_keeps_the_truth_in_its_band(as_state, covered):
    """The CommonRoad ramp steer's inner wheels: unloaded (1500 N of a static 2800 N), their
    friction in use read 25 % high through the load transfer's and the split's model errors,
    which the estimator's sigmas hold (30 % of the force here). Carried as a slow error of
    each bin's fit the 2-sigma band holds the road's 0.8 at 0.94 of it (measured: 1.018 +-
    0.120); counted as noise of 0.3 s it does not (1.032 +- 0.110)."""
    rng = np.random.default_rng(0)
    mu = 0.8
    w = Wheel(pf.PeakFrictionTuning(force_bias_time=3.0 if as_state else 0.0))
    for s in np.linspace(0.0, np.arctanh(0.94) * mu / 20.0, 500):  # a 20 s ramp
        y = 1.25 * tire(mu, s) + rng.normal(0, 0.01)
        w.feed(y, 0.0, s, fz=1500.0, static_load=2800.0,
               force_bias_var=(0.3 * y * 1500.0) ** 2)
    m, sd = w.moments()
    assert m > 0.95  # it reads high either way
    assert (abs(m - mu) <= 2.0 * sd) is covered



@pytest.mark.parametrize("signed", (True, False))
def test_a_load_transfer_error_keeps_its_sign_through_steering_reversals(signed):
    """Steering reversals: the wheel is unloaded (1500 N of a static 2800 N) and read 30 %
    high, then loaded (4100 N) and read 15 % low, as a transfer model that moves too little
    load makes it; its sigma is 30 % of the transfer. Signed by the transfer, one slow state
    explains both phases and the road's 0.8 is found (measured 0.785 +- 0.102); taken with
    one sign throughout, the phases contradict each other and it reads 0.645 +- 0.084."""
    rng = np.random.default_rng(2)
    mu, static = 0.8, 2800.0
    w = Wheel()
    for _ in range(4):
        for fz, read, sign in ((1500.0, 1.3, 1.0), (4100.0, 0.85, -1.0)):
            for s in np.linspace(0.0, np.arctanh(0.9) * mu / 20.0, 40):  # to 0.9 of mu
                y = read * tire(mu, s) + rng.normal(0, 0.01)
                pf.peak_friction_update(w.state, 0, w.p, w.mus, 0.04, 0.0, y * fz, fz, 50.0**2,
                                        50.0**2, 0.0, s, 1e-6, 1e-6, w.last, w.scratch, static,
                                        0.0, (0.3 * (fz - static)) ** 2,
                                        sign if signed else 1.0)
    m, _sd = w.moments()
    if signed:
        assert abs(m - mu) < 0.05
    else:
        assert m < mu - 0.1


def test_both_slow_errors_time_updates_keep_each_fit_s_covariance_valid():
    """rho's variance scaled down to the filter's, and the bias's relaxed, each with its
    row and column: a bin whose rho and bias were strongly correlated stays positive
    semi-definite."""
    G = pf.G
    p = pf.PeakFrictionTuning().pack()
    state = pf.new_peak_friction_state(p, 1)
    rows = (G.PXX, G.PXY, G.PXR, G.PXB, G.PYY, G.PYR, G.PYB, G.PRR, G.PRB, G.PBB)
    rng = np.random.default_rng(5)
    a = rng.normal(size=(pf.N_BINS, 4, 4))
    a[:, 3] = 0.95 * a[:, 2] + 0.3 * a[:, 3]  # the bias and rho share most of their error
    cov = a @ a.transpose(0, 2, 1) + 1e-3 * np.eye(4)
    cov[:, 2] *= 0.1
    cov[:, :, 2] *= 0.1  # rho's sigma a tenth of the others'
    for (i, j), row in zip(((0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2),
                            (2, 3), (3, 3)), rows, strict=True):
        state[0, row] = cov[:, i, j]
    pf._slip_scale_time_update(state, 0, 0.1, 3.0, 1e-4)  # far below rho's variance
    pf._force_bias_time_update(state, 0, 0.1, 3.0)
    st = state[0]
    out = np.array([[st[G.PXX], st[G.PXY], st[G.PXR], st[G.PXB]],
                    [st[G.PXY], st[G.PYY], st[G.PYR], st[G.PYB]],
                    [st[G.PXR], st[G.PYR], st[G.PRR], st[G.PRB]],
                    [st[G.PXB], st[G.PYB], st[G.PRB], st[G.PBB]]]).transpose(2, 0, 1)
    assert np.allclose(st[G.PRR], 1e-4)
    scale = np.sqrt(np.einsum("bii->bi", out))
    assert np.linalg.eigvalsh(out / (scale[:, :, None] * scale[:, None, :])).min() > -1e-9

def test_the_force_bias_state_is_a_unit_gauss_markov_process():
    """Between updates each bin's bias relaxes to zero and its variance to one, its
    covariances with the other states decaying with it."""
    p = pf.PeakFrictionTuning(force_bias_time=2.0).pack()
    state = pf.new_peak_friction_state(p, 1)
    state[0, pf.G.BIAS] = 1.5
    state[0, pf.G.PBB] = 0.2
    state[0, pf.G.PYB] = 0.1
    pf._force_bias_time_update(state, 0, 1.0, 2.0)
    a = np.exp(-0.5)
    np.testing.assert_allclose(state[0, pf.G.BIAS], 1.5 * a)
    np.testing.assert_allclose(state[0, pf.G.PYB], 0.1 * a)
    np.testing.assert_allclose(state[0, pf.G.PBB], 0.2 * a * a + 1.0 - a * a)
    for _ in range(40):
        pf._force_bias_time_update(state, 0, 1.0, 2.0)
    np.testing.assert_allclose(state[0, pf.G.PBB], 1.0, rtol=1e-6)
    np.testing.assert_allclose(state[0, pf.G.BIAS], 0.0, atol=1e-8)

def test_a_lower_surface_shows_once_the_tire_saturates_there(rng):
    w = Wheel()
    for s in np.linspace(0.0, 0.12, 250):
        w.feed(tire(0.9, s), 0.0, s)
    assert abs(w.moments()[0] - 0.9) < 0.1
    for _ in range(250):  # straight driving
        w.feed(0.0, 0.0, 0.0)
    for s in np.linspace(0.0, 0.05, 75):  # 3 s on ice-like 0.3
        w.feed(tire(0.3, s) + rng.normal(0, 0.01), 0.0, s)
    mean, sd = w.moments()
    assert mean < 0.42


def run_reference(reference_log, name, tuning):
    """The estimator's posterior fed with the TRUE forces, slips and loads of a reference log."""
    log, veh = reference_log(name)
    v = load_vehicle(veh)
    d = pd.read_csv(log)
    g = v.geometry
    xs = [g.cg_to_front_axle] * 2 + [-g.cg_to_rear_axle] * 2
    ys = [g.track_width_front / 2, -g.track_width_front / 2, g.track_width_rear / 2,
          -g.track_width_rear / 2]
    p = pf.pack_peak_friction(tuning)
    mus = pf.mu_grid(p)
    state = pf.new_peak_friction_state(p)
    last = np.zeros((4, 3))
    scratch = np.empty(pf.SCRATCH_SIZE)
    cols = {c: d[c].to_numpy() for c in d.columns}
    t = cols["t"]
    period = p[pf.PF.UPDATE_PERIOD]
    t_last = np.full(4, t[0])
    for k in range(len(t)):
        for i, w in enumerate(("fl", "fr", "rl", "rr")):
            if t[k] - t_last[i] < period - 1e-9:
                continue
            r = cols["yaw_rate"][k]
            ub = cols["true_vx"][k] - r * ys[i]
            vb = cols["true_vy"][k] + r * xs[i]
            dl = cols["steer"][k] if i < 2 else 0.0
            vxw = ub * np.cos(dl) + vb * np.sin(dl)
            vyw = -ub * np.sin(dl) + vb * np.cos(dl)
            sx, sy = pf.theoretical_slip(vxw, vyw, cols[f"true_omega_{w}"][k],
                                         cols[f"true_radius_{w}"][k])
            pf.peak_friction_update(state, i, p, mus, t[k] - t_last[i], cols[f"true_fx_{w}"][k],
                                    cols[f"true_fy_{w}"][k], cols[f"true_fz_{w}"][k], 50.0**2,
                                    50.0**2, sx, sy, 1e-8, 1e-8, last[i], scratch)
            t_last[i] = t[k]
    return [pf.peak_friction_moments(state, i, mus, p) for i in range(4)]


# With the true slips the slip error floors (meant for the filter's slip errors) are small.
TRUE_SLIPS = pf.PeakFrictionTuning(slip_x_std_floor=0.002, slip_y_std_floor=0.002)


def test_reference_ramp_steer_mu_0_3_final_peak_mu(reference_log):
    result = run_reference(reference_log, "ramp-steer-mu0.3", TRUE_SLIPS)
    for mean, sd in result:  # all four tires saturate (ay levels off at 2.94 m/s^2)
        assert abs(mean - 0.3) < 0.1
        assert abs(mean - 0.3) < 2 * sd


def test_reference_brake_mu_0_8_is_bounded_not_confidently_wrong(reference_log):
    result = run_reference(reference_log, "brake-mu0.8", TRUE_SLIPS)
    for mean, sd in result:
        # the tires use ~0.56-0.59 of friction: mu is bounded from below, not pinned
        assert mean - 2 * sd <= 0.8 <= mean + 2 * sd
        assert mean - 2 * sd >= 0.5


def _marginal(w):
    m = np.empty(pf.N_MU)
    pf.marginal(w.state, 0, m)
    return m


def test_a_wheel_that_learnt_nothing_reports_what_its_track_partner_found(rng):
    front, rear = Wheel(), Wheel()
    for s in np.linspace(0.0, 4.0 * 0.3 / 20.0, 250):  # the front saturates on mu 0.3
        front.feed(tire(0.3, s) + rng.normal(0, 0.01), 0.0, s)
        rear.feed(0.0 + abs(rng.normal(0, 0.005)), 0.0, 0.0)  # the rear rolls free
    prior = np.empty(pf.N_MU)
    pf.track_prior(_marginal(front), front.p, prior, np.empty(pf.TRACK_SCRATCH_SIZE))
    assert prior.sum() == pytest.approx(1.0)
    assert prior.min() >= front.p[pf.PF.TRACK_MIX] / pf.N_MU * (1 - 1e-12)  # never excludes
    own_mean, own_sd = rear.moments()
    assert own_sd > 0.25  # on its own the rear knows nothing
    mean, sd = pf.fused_moments(_marginal(rear), prior, rear.mus, rear.p, np.empty(pf.N_MU))
    front_mean, front_sd = front.moments()
    assert abs(mean - 0.3) < 0.1
    assert front_sd <= sd < 0.15  # widened by the track spread, never narrower than the source


def test_a_wheel_with_its_own_evidence_keeps_it_against_its_partner(rng):
    front, rear = Wheel(), Wheel()
    for s in np.linspace(0.0, 0.12, 250):
        front.feed(tire(0.3, min(s, 0.05)) + rng.normal(0, 0.01), 0.0, min(s, 0.05))
        rear.feed(tire(0.9, s) + rng.normal(0, 0.01), 0.0, s)  # e.g. just past a change
    prior = np.empty(pf.N_MU)
    pf.track_prior(_marginal(front), front.p, prior, np.empty(pf.TRACK_SCRATCH_SIZE))
    mean, _ = pf.fused_moments(_marginal(rear), prior, rear.mus, rear.p, np.empty(pf.N_MU))
    assert abs(mean - rear.moments()[0]) < 0.05
    assert abs(mean - 0.9) < 0.1


def test_the_fast_exponential_matches_numpy():
    a = np.concatenate([np.linspace(-700.0, 0.0, 20001), -np.logspace(-12, 0, 200), [0.0]])
    got = np.array([pf._exp_nonpositive(v) for v in a])
    np.testing.assert_allclose(got, np.exp(a), rtol=2e-14, atol=0.0)
    assert pf._exp_nonpositive(-1e4) == pytest.approx(np.exp(-700.0), rel=1e-12)  # floored


def test_the_fast_exponential_rounds_ties_and_its_callers_keep_it_rounding():
    """n is rounded by adding 1.5 2^52; reassociation would fold that away. The halfway
    points of n ln 2 are where the rounding shows; every compiled function that calls it
    (it is inlined, and takes the caller's fastmath flags) must not allow reassociation."""
    import ast
    import inspect

    ties = -(np.arange(1, 1400) + 0.5) * np.log(2.0)
    ties = ties[ties > -700.0]
    a = np.concatenate([ties, np.nextafter(ties, 0.0), np.nextafter(ties, -np.inf)])
    got = np.array([pf._exp_nonpositive(v) for v in a])
    np.testing.assert_allclose(got, np.exp(a), rtol=2e-14, atol=0.0)
    tree = ast.parse(inspect.getsource(pf))
    callers = [node.name for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)
               and node.name != "_exp_nonpositive"
               and any(isinstance(c, ast.Call) and getattr(c.func, "id", "") == "_exp_nonpositive"
                       for c in ast.walk(node))]
    assert callers, "no caller found"
    for name in callers:
        flags = getattr(pf, name).targetoptions.get("fastmath", False)
        assert flags is not True and "reassoc" not in flags and "fast" not in flags, name


def test_bad_scratch_or_floor_is_refused():
    p = pf.pack_peak_friction()
    with pytest.raises(ValueError, match="TRACK_SCRATCH_SIZE"):
        pf.track_prior(np.full(pf.N_MU, 1.0 / pf.N_MU), p, np.empty(pf.N_MU),
                       np.empty(2 * pf.N_MU + 1))
    with pytest.raises(ValueError, match="y_std_floor"):
        pf.PeakFrictionTuning(y_std_floor=0.0).pack()
