"""Pacejka's Magic Formula: steady-state Fx and Fy in pure and combined slip.

Source: H. B. Pacejka, *Tire and Vehicle Dynamics*, 3rd ed., Elsevier 2012, sec. 4.3.2,
eq. (4.E1)-(4.E78) (MF 6.1), and the MF-Tyre 5.2 / PAC2002 formulation that the same
section reduces to when the MF 6.1 extensions are absent. Equation numbers below refer to
Pacejka 2012. Inputs and outputs follow ISO-W (TYDEX-W) contact-patch axes:

- ``kappa = (omega R_e - vx) / |vx|`` (positive when driving, gives positive Fx);
- ``alpha = atan(vy / |vx|)`` (a positive slip angle gives a negative Fy, PKY1 < 0);
- ``gamma`` inclination angle, rad; ``fz`` normal load, N (``fz <= 0`` gives no force).

What is evaluated, and where it departs from the book
-----------------------------------------------------
- Inflation pressure at its nominal value (``dpi = 0``): every PPX/PPY term vanishes.
- No turn slip: every zeta factor is 1 (the book's setting when turn slip is neglected).
- The slip angle enters as ``alpha`` itself, not ``alpha* = tan(alpha)`` (eq. 4.E3): the two
  differ by < 1 % below 10 deg, and ``alpha`` keeps the formula finite at 90 deg, which
  transient slip states can reach at low speed. The camber ``gamma`` enters as itself, not
  ``gamma* = sin(gamma)`` (eq. 4.E4; < 0.2 % apart at 6 deg).
- Lateral camber terms: MF 6.x files use the camber stiffness form (eq. 4.E27-4.E30,
  PKY6/PKY7, PVY3/PVY4 scaled by LKYC); PAC2002/MF 5.2 files use their horizontal shift PHY3
  and vertical shift ``(PVY3 + PVY4 dfz) gamma`` scaled by LVY. MF 6.1's PKY4/PKY5 and PEY5
  are used when present (their defaults 2 and 0 give MF 5.2's ``2 arctan``).
- The digressive scaling ``lambda'_mu`` of eq. (4.E8) is not used: vertical shifts scale with
  the friction ratio itself, so that a road friction scales the whole curve (see below).
- The combined-slip weights ``G_xa``, ``G_yk`` (eq. 4.E51, 4.E59) are clipped at zero: with
  ``RCX1 > 1`` the cosine turns negative at very large slips and would reverse the force.
- Files without combined-slip coefficients (no RBX1 or no RBY1, e.g. chrono's
  ``Sedan_Pac02Tire.tir``): the MF defaults (zero) would leave Fx and Fy independent and the
  resultant far outside the friction ellipse. Such tires are combined by the normalised-slip
  (similarity) method instead: the slips are normalised by their linear-range limits
  ``s_x = K_x kappa_x / D_x``, ``s_y = K_y alpha_y / D_y``; each pure-slip curve is evaluated
  at the resultant ``s = hypot(s_x, s_y)`` and weighted by ``|s_x|/s`` or ``|s_y|/s``
  (the combined-slip form of the similarity method, Pacejka 2012 sec. 4.2.2; chrono's
  PAC2002 "friction ellipsis" plays the same role for such files). The resultant then never
  leaves the ellipse of semi-axes D_x, D_y (plus the small vertical shifts).

Road friction scaling
---------------------
``mu_road`` is the road's peak friction: the most force per unit normal force a tire gets.
A Magic Formula tire carries its own friction ``mu_x(Fz) = (PDX1 + PDX2 dfz) LMUX`` and
``mu_y(Fz) = (PDY1 + PDY2 dfz) LMUY`` (eq. 4.E13, 4.E23 at zero camber), which depends on
the load. To make the pure-slip peak equal ``mu_road`` at *any* load, each direction gets its
own friction ratio ``lambda_x = mu_road / mu_x(Fz)``, ``lambda_y = mu_road / mu_y(Fz)``,
applied like LMUX/LMUY: the peak factors D and the vertical shifts S_V scale with it, the
slip stiffnesses K do not, so the stiffness factors B = K/(C D) grow and the peak slips shrink
by the same ratio (the tire reaches a lower peak at a smaller slip, as on a wet road).

Plain LMUX/LMUY scaling stops there, and its combined slip is wrong on a slippery road: the
weights ``G_xa(alpha)`` and ``G_yk(kappa)`` stay functions of the *absolute* slips, tuned to
the dry-road peak slips. At ``mu = 0.3`` the lateral force peaks at a third of the dry slip
angle, where ``G_xa`` is still close to 1, so the tire delivers nearly full Fx and full Fy at
once and the resultant reaches ``sqrt(2) mu Fz``. Here the weights (and every other
combined-slip term: B_xa's kappa, B_yk's alpha, the kappa-induced side force S_Vyk) see the
slips rescaled to the reduced peak slips, ``kappa' = kappa / lambda_x`` and
``alpha' = alpha / lambda_y``. With ``lambda_x = lambda_y`` and without horizontal shifts the
scaled tire is then an exact similarity of the tire on its own road,
``F(kappa, alpha; mu) = lambda F(kappa', alpha'; mu_tire)``, so a combined resultant that
stays inside the friction ellipse on the test road stays inside it on any road.

The horizontal shifts S_H (ply steer, conicity) are not scaled: they are geometric offsets in
slip, and the side force they cause at zero slip is ``K S_H``, independent of the road.

Friction ellipse
----------------
Fitted combined-slip coefficients do not by themselves keep the resultant inside the
friction ellipse of the pure-slip peaks: the MF 6.1 example file keeps 93 % of its Fx at a
slip angle where Fy is already 60 % of its peak, and its resultant exceeds the ellipse of
semi-axes ``D_x + |S_Vx|``, ``D_y + |S_Vy|`` by up to 6 % (8 % once scaled to a road mu).
That would contradict ``mu_road`` as the most force per unit load the tire can get, so the
combined resultant is scaled back onto that ellipse when it falls outside (direction kept).
This is a departure from the Magic Formula: the combined forces of such files differ from
MF-Tyre's by up to that margin near the limit; inside the ellipse they are unchanged, and
pure slip is never affected.

Low speed
---------
The kernels take slips, not velocities, so nothing here divides by ``vx``; every force is
bounded (``|F| <= D + |S_V|``) for any finite slip, including ``kappa`` in the thousands
(a spinning wheel at standstill) and ``alpha = +-pi/2``. The definitions of kappa and alpha
do diverge as ``vx -> 0``; the simulator regularises them with first-order transient slip
states (relaxation lengths from :func:`mf_relaxation_lengths`), so this module receives
slips that are already finite and smooth.

Coefficient array
-----------------
:func:`pack_magic_formula` turns a :class:`~gripwatch.tire.tir.TirFile` into a flat float64
array laid out by :class:`MF` (an IntEnum: use sites name their coefficient). Products of
coefficients with their scaling factors are formed once at pack time, so the kernel does
only the load-, slip- and camber-dependent arithmetic.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit

from gripwatch import compiled
from gripwatch.compiled import NO_REFCOUNT
from gripwatch.tire import kinds as _kinds
from gripwatch.tire.kinds import COEFFICIENT_LENGTH, KIND_INDEX, KIND_MAGIC_FORMULA, SIGMA_MIN
from gripwatch.tire.tir import TirFile

# numba keys a cached function by its own file only (see gripwatch.compiled)
compiled.refresh_cache(__file__, [_kinds])

EPS_FORCE = 1e-6
"""Guard added to C*D (N) and to the cornering stiffness (N/rad), as Pacejka's epsilon."""

EPS_LAMBDA = 1e-6
"""Smallest friction ratio used to rescale slips (mu_road -> 0 gives zero force anyway)."""

# Fallback carcass stiffnesses, as multiples of the vertical stiffness, for files with
# neither PTX/PTY relaxation coefficients nor LONGITUDINAL/LATERAL_STIFFNESS: ratios of a
# passenger-car MF 6.1 fit (c_x ~ 1.25 c_z, c_y ~ 0.6 c_z).
FALLBACK_LONGITUDINAL_STIFFNESS_RATIO = 1.25
FALLBACK_LATERAL_STIFFNESS_RATIO = 0.6


class MF(IntEnum):
    """Index map of a Magic Formula coefficient array (frozen: append, never renumber)."""

    KIND = KIND_INDEX
    MIRROR = 1        # +1 mounted on the measured side, -1 mirrored
    FNOMIN = 2        # N, nominal load as in the file
    FZ0 = 3           # N, FNOMIN * LFZO (eq. 4.E1)
    R0 = 4            # m, UNLOADED_RADIUS
    CZ = 5            # N/m, VERTICAL_STIFFNESS
    MF6 = 6           # 1.0: MF 6.x lateral camber terms; 0.0: MF 5.2/PAC2002
    # longitudinal, pure slip (eq. 4.E9-4.E18)
    CX = 7            # PCX1 LCX
    MUX1 = 8          # PDX1 LMUX
    MUX2 = 9          # PDX2 LMUX
    MUX_GAMMA = 10    # PDX3 LGAX^2
    EX1 = 11          # PEX1 LEX
    EX2 = 12          # PEX2 LEX
    EX3 = 13          # PEX3 LEX
    EX4 = 14          # PEX4
    KX1 = 15          # PKX1 LKX
    KX2 = 16          # PKX2 LKX
    KX3 = 17          # PKX3
    HX1 = 18          # PHX1 LHX
    HX2 = 19          # PHX2 LHX
    VX1 = 20          # PVX1 LVX LMUX
    VX2 = 21          # PVX2 LVX LMUX
    # lateral, pure slip (eq. 4.E19-4.E30)
    CY = 22           # PCY1 LCY
    MUY1 = 23         # PDY1 LMUY
    MUY2 = 24         # PDY2 LMUY
    MUY_GAMMA = 25    # PDY3 LGAY^2
    EY1 = 26          # PEY1 LEY
    EY2 = 27          # PEY2 LEY
    EY3 = 28          # PEY3
    EY4 = 29          # PEY4 LGAY
    EY5 = 30          # PEY5 LGAY^2
    KY1 = 31          # PKY1 LKY
    KY2 = 32          # PKY2
    KY3 = 33          # PKY3 LGAY
    KY4 = 34          # PKY4 (2 in MF 5.2)
    KY5 = 35          # PKY5 LGAY^2
    KYG1 = 36         # PKY6 LKYC (MF 6.x camber stiffness)
    KYG2 = 37         # PKY7 LKYC
    HY1 = 38          # PHY1 LHY
    HY2 = 39          # PHY2 LHY
    HY3 = 40          # PHY3 LGAY (MF 5.2 only; 0 for MF 6.x)
    VY1 = 41          # PVY1 LVY LMUY
    VY2 = 42          # PVY2 LVY LMUY
    VY3 = 43          # PVY3 LMUY LGAY (LVY for MF 5.2, LKYC for MF 6.x)
    VY4 = 44          # PVY4 LMUY LGAY (same)
    # combined slip (eq. 4.E50-4.E67)
    COMBINED_MF = 45  # 1.0: MF weighting functions; 0.0: normalised-slip fallback
    BXA1 = 46         # RBX1 LXAL
    BXA2 = 47         # RBX2
    BXA3 = 48         # RBX3 LXAL LGAX^2
    CXA = 49          # RCX1
    EXA1 = 50         # REX1
    EXA2 = 51         # REX2
    HXA = 52          # RHX1
    BYK1 = 53         # RBY1 LYKA
    BYK2 = 54         # RBY2
    BYK3 = 55         # RBY3
    BYK4 = 56         # RBY4 LYKA LGAY^2
    CYK = 57          # RCY1
    EYK1 = 58         # REY1
    EYK2 = 59         # REY2
    HYK1 = 60         # RHY1
    HYK2 = 61         # RHY2
    VYK1 = 62         # RVY1
    VYK2 = 63         # RVY2
    VYK3 = 64         # RVY3 LGAY
    VYK4 = 65         # RVY4
    VYK5 = 66         # RVY5
    VYK6 = 67         # RVY6
    LVYKA = 68        # LVYKA
    # relaxation lengths
    SIGMA_FROM_PT = 69    # 1.0: PTX/PTY formulas (MF 5.2); 0.0: K / carcass stiffness
    TX1 = 70          # PTX1
    TX2 = 71          # PTX2
    TX3 = 72          # PTX3
    SGKP = 73         # LSGKP
    TY1 = 74          # PTY1 R0 LFZO LSGAL
    TY2 = 75          # PTY2
    SGAL = 76         # LSGAL
    CFX = 77          # N/m, longitudinal carcass stiffness
    CFX1 = 78         # PCFX1
    CFX2 = 79         # PCFX2
    CFY = 80          # N/m, lateral carcass stiffness
    CFY1 = 81         # PCFY1
    CFY2 = 82         # PCFY2
    # effective rolling radius
    RE0 = 83          # m, R0 Q_RE0
    BREFF = 84
    DREFF = 85
    FREFF = 86


MF_LENGTH = len(MF)


def pack_magic_formula(tir: TirFile) -> np.ndarray:
    """Pack a .tir file into a Magic Formula coefficient array (as measured, MIRROR = +1)."""
    v = tir.value
    mf6 = tir.is_mf6
    lgax, lgay = v("LGAX"), v("LGAY")
    c = np.zeros(COEFFICIENT_LENGTH)
    c[MF.KIND] = KIND_MAGIC_FORMULA
    c[MF.MIRROR] = 1.0
    c[MF.FNOMIN] = v("FNOMIN")
    c[MF.FZ0] = v("FNOMIN") * v("LFZO")
    c[MF.R0] = v("UNLOADED_RADIUS")
    c[MF.CZ] = v("VERTICAL_STIFFNESS")
    c[MF.MF6] = 1.0 if mf6 else 0.0

    c[MF.CX] = v("PCX1") * v("LCX")
    c[MF.MUX1] = v("PDX1") * v("LMUX")
    c[MF.MUX2] = v("PDX2") * v("LMUX")
    c[MF.MUX_GAMMA] = v("PDX3") * lgax**2
    c[MF.EX1] = v("PEX1") * v("LEX")
    c[MF.EX2] = v("PEX2") * v("LEX")
    c[MF.EX3] = v("PEX3") * v("LEX")
    c[MF.EX4] = v("PEX4")
    c[MF.KX1] = v("PKX1") * v("LKX")
    c[MF.KX2] = v("PKX2") * v("LKX")
    c[MF.KX3] = v("PKX3")
    c[MF.HX1] = v("PHX1") * v("LHX")
    c[MF.HX2] = v("PHX2") * v("LHX")
    c[MF.VX1] = v("PVX1") * v("LVX") * v("LMUX")
    c[MF.VX2] = v("PVX2") * v("LVX") * v("LMUX")

    c[MF.CY] = v("PCY1") * v("LCY")
    c[MF.MUY1] = v("PDY1") * v("LMUY")
    c[MF.MUY2] = v("PDY2") * v("LMUY")
    c[MF.MUY_GAMMA] = v("PDY3") * lgay**2
    c[MF.EY1] = v("PEY1") * v("LEY")
    c[MF.EY2] = v("PEY2") * v("LEY")
    c[MF.EY3] = v("PEY3")
    c[MF.EY4] = v("PEY4") * lgay
    c[MF.EY5] = v("PEY5") * lgay**2
    c[MF.KY1] = v("PKY1") * v("LKY")
    c[MF.KY2] = v("PKY2")
    c[MF.KY3] = v("PKY3") * lgay
    c[MF.KY4] = v("PKY4")
    c[MF.KY5] = v("PKY5") * lgay**2
    camber_vertical_scale = v("LKYC") if mf6 else v("LVY")
    c[MF.KYG1] = v("PKY6") * v("LKYC") if mf6 else 0.0
    c[MF.KYG2] = v("PKY7") * v("LKYC") if mf6 else 0.0
    c[MF.HY1] = v("PHY1") * v("LHY")
    c[MF.HY2] = v("PHY2") * v("LHY")
    c[MF.HY3] = 0.0 if mf6 else v("PHY3") * lgay
    c[MF.VY1] = v("PVY1") * v("LVY") * v("LMUY")
    c[MF.VY2] = v("PVY2") * v("LVY") * v("LMUY")
    c[MF.VY3] = v("PVY3") * camber_vertical_scale * v("LMUY") * lgay
    c[MF.VY4] = v("PVY4") * camber_vertical_scale * v("LMUY") * lgay

    has_combined = tir.has("RBX1") and tir.has("RBY1")
    c[MF.COMBINED_MF] = 1.0 if has_combined else 0.0
    c[MF.BXA1] = v("RBX1") * v("LXAL")
    c[MF.BXA2] = v("RBX2")
    c[MF.BXA3] = v("RBX3") * v("LXAL") * lgax**2
    c[MF.CXA] = v("RCX1")
    c[MF.EXA1] = v("REX1")
    c[MF.EXA2] = v("REX2")
    c[MF.HXA] = v("RHX1")
    c[MF.BYK1] = v("RBY1") * v("LYKA")
    c[MF.BYK2] = v("RBY2")
    c[MF.BYK3] = v("RBY3")
    c[MF.BYK4] = v("RBY4") * v("LYKA") * lgay**2
    c[MF.CYK] = v("RCY1")
    c[MF.EYK1] = v("REY1")
    c[MF.EYK2] = v("REY2")
    c[MF.HYK1] = v("RHY1")
    c[MF.HYK2] = v("RHY2")
    c[MF.VYK1] = v("RVY1")
    c[MF.VYK2] = v("RVY2")
    c[MF.VYK3] = v("RVY3") * lgay
    c[MF.VYK4] = v("RVY4")
    c[MF.VYK5] = v("RVY5")
    c[MF.VYK6] = v("RVY6")
    c[MF.LVYKA] = v("LVYKA")

    from_pt = tir.has("PTX1") and tir.has("PTY1") and v("PTY2") > 0.0
    c[MF.SIGMA_FROM_PT] = 1.0 if from_pt else 0.0
    c[MF.TX1] = v("PTX1")
    c[MF.TX2] = v("PTX2")
    c[MF.TX3] = v("PTX3")
    c[MF.SGKP] = v("LSGKP")
    c[MF.TY1] = v("PTY1") * v("UNLOADED_RADIUS") * v("LFZO") * v("LSGAL")
    c[MF.TY2] = v("PTY2")
    c[MF.SGAL] = v("LSGAL")
    cz = v("VERTICAL_STIFFNESS")
    c[MF.CFX] = (tir.parameters["LONGITUDINAL_STIFFNESS"] if tir.has("LONGITUDINAL_STIFFNESS")
                 else FALLBACK_LONGITUDINAL_STIFFNESS_RATIO * cz)
    c[MF.CFY] = (tir.parameters["LATERAL_STIFFNESS"] if tir.has("LATERAL_STIFFNESS")
                 else FALLBACK_LATERAL_STIFFNESS_RATIO * cz)
    c[MF.CFX1] = v("PCFX1")
    c[MF.CFX2] = v("PCFX2")
    c[MF.CFY1] = v("PCFY1")
    c[MF.CFY2] = v("PCFY2")

    c[MF.RE0] = v("UNLOADED_RADIUS") * v("Q_RE0")
    if tir.has("BREFF") and tir.has("DREFF") and tir.has("FREFF"):
        c[MF.BREFF] = tir.parameters["BREFF"]
        c[MF.DREFF] = tir.parameters["DREFF"]
        c[MF.FREFF] = tir.parameters["FREFF"]
    else:
        # R_e = R0 sin(theta)/theta ~ R0 - rho/3: the small-angle geometry of a tread that
        # does not stretch (e.g. Jazar, "Vehicle Dynamics: Theory and Application").
        c[MF.BREFF] = 0.0
        c[MF.DREFF] = 0.0
        c[MF.FREFF] = 1.0 / 3.0
    return c


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _magic_curve(b, c, d, e, x):
    """D sin(C atan(B x - E (B x - atan(B x)))), eq. (4.E9) for Fx0, (4.E19) for Fy0."""
    return d * math.sin(c * math.atan(_curvature_arg(b * x, e)))


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _weight(b, c, e, x, shift):
    """Combined-slip weight G = cos(C atan(B x - E(...))) / cos(same at the shift), >= 0."""
    g = _cos_c_atan(c, _curvature_arg(b * x, e))
    if shift != 0.0:
        g /= _cos_c_atan(c, _curvature_arg(b * shift, e))
    return g if g > 0.0 else 0.0


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _curvature_arg(bx, e):
    """B x - E (B x - atan(B x)), the argument of the outer atan of the Magic Formula."""
    if e == 0.0:
        return bx
    return bx - e * (bx - math.atan(bx))


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _cos_c_atan(c, y):
    """cos(C atan(y)); for C = 1 the identity cos(atan y) = 1/sqrt(1 + y^2) saves two calls."""
    if c == 1.0:
        return 1.0 / math.sqrt(1.0 + y * y)
    return math.cos(c * math.atan(y))


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _sin_n_atan(n, x):
    """sin(n atan(x)); for n = 2 (MF 5.2's cornering stiffness) sin(2 atan x) = 2x/(1+x^2)."""
    if n == 2.0:
        return 2.0 * x / (1.0 + x * x)
    return math.sin(n * math.atan(x))


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def mf_own_friction(coef, fz):
    """The tire's own peak friction (mu_x, mu_y) at load fz and zero camber (eq. 4.E13, 4.E23)."""
    fz0 = coef[MF.FZ0]
    dfz = (fz - fz0) / fz0
    mux = coef[MF.MUX1] + coef[MF.MUX2] * dfz
    muy = coef[MF.MUY1] + coef[MF.MUY2] * dfz
    return max(mux, 0.0), max(muy, 0.0)


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def mf_friction_ratios(coef, fz, mu_road):
    """(lambda_x, lambda_y) that scale the tire to the road: mu_road / own friction."""
    if not mu_road >= 0.0:
        return 1.0, 1.0
    mux, muy = mf_own_friction(coef, fz)
    lam_x = mu_road / mux if mux > 1e-9 else 0.0
    lam_y = mu_road / muy if muy > 1e-9 else 0.0
    return lam_x, lam_y


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def mf_longitudinal_stiffness(coef, fz):
    """K_x = dFx0/dkappa at kappa_x = 0, N per unit slip (eq. 4.E15)."""
    fz0 = coef[MF.FZ0]
    dfz = (fz - fz0) / fz0
    return fz * (coef[MF.KX1] + coef[MF.KX2] * dfz) * math.exp(coef[MF.KX3] * dfz)


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def mf_cornering_stiffness(coef, fz, gamma):
    """K_y = dFy0/dalpha at alpha_y = 0, N/rad, negative for a normal tire (eq. 4.E25)."""
    fz0 = coef[MF.FZ0]
    g = gamma * coef[MF.MIRROR]
    return (coef[MF.KY1] * fz0
            * _sin_n_atan(coef[MF.KY4], fz / ((coef[MF.KY2] + coef[MF.KY5] * g * g) * fz0))
            * (1.0 - coef[MF.KY3] * abs(g)))


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _pure_slip(coef, fz, kappa, alpha, g, lam_x, lam_y):
    """Load- and camber-dependent pure-slip factors (gamma and alpha already mirrored).

    Returns the longitudinal (C, D, B, shifted slip kappa_x, E before its sign term, S_V),
    the lateral (C, D, B, shifted slip alpha_y, E's load part, camber part and asymmetry
    part, S_V), the scaled mu_y and dfz, for the pure- and combined-slip stages.
    """
    fz0 = coef[MF.FZ0]
    dfz = (fz - fz0) / fz0
    g2 = g * g

    # Longitudinal, eq. (4.E9)-(4.E18).
    cx = coef[MF.CX]
    mux = (coef[MF.MUX1] + coef[MF.MUX2] * dfz) * (1.0 - coef[MF.MUX_GAMMA] * g2) * lam_x
    if mux < 0.0:
        mux = 0.0
    dx = mux * fz
    kxk = fz * (coef[MF.KX1] + coef[MF.KX2] * dfz) * math.exp(coef[MF.KX3] * dfz)
    bx = kxk / (cx * dx + EPS_FORCE)
    shx = coef[MF.HX1] + coef[MF.HX2] * dfz
    svx = fz * (coef[MF.VX1] + coef[MF.VX2] * dfz) * lam_x
    kappa_x = kappa + shx
    ex0 = coef[MF.EX1] + coef[MF.EX2] * dfz + coef[MF.EX3] * dfz * dfz

    # Lateral, eq. (4.E19)-(4.E30).
    cy = coef[MF.CY]
    muy = (coef[MF.MUY1] + coef[MF.MUY2] * dfz) * (1.0 - coef[MF.MUY_GAMMA] * g2) * lam_y
    if muy < 0.0:
        muy = 0.0
    dy = muy * fz
    kya = (coef[MF.KY1] * fz0
           * _sin_n_atan(coef[MF.KY4], fz / ((coef[MF.KY2] + coef[MF.KY5] * g2) * fz0))
           * (1.0 - coef[MF.KY3] * abs(g)))  # eq. (4.E25)
    kya_guarded = kya if abs(kya) > EPS_FORCE else (EPS_FORCE if kya >= 0.0 else -EPS_FORCE)
    by = kya / (cy * dy + EPS_FORCE)
    svyg = fz * (coef[MF.VY3] + coef[MF.VY4] * dfz) * g * lam_y
    svy = fz * (coef[MF.VY1] + coef[MF.VY2] * dfz) * lam_y + svyg
    kyg0 = fz * (coef[MF.KYG1] + coef[MF.KYG2] * dfz)
    shy = (coef[MF.HY1] + coef[MF.HY2] * dfz + coef[MF.HY3] * g
           + coef[MF.MF6] * (kyg0 * g - svyg) / kya_guarded)
    alpha_y = alpha + shy
    ey0 = (coef[MF.EY1] + coef[MF.EY2] * dfz)
    ey_camber = 1.0 + coef[MF.EY5] * g2
    ey_asym = coef[MF.EY3] + coef[MF.EY4] * g
    return (cx, dx, bx, kappa_x, ex0, svx, cy, dy, by, alpha_y, ey0, ey_camber, ey_asym, svy,
            muy, dfz)


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _ex(coef, ex0, kappa_x):
    ex = ex0 * (1.0 - coef[MF.EX4] * _sign(kappa_x))  # eq. (4.E14)
    return ex if ex < 1.0 else 1.0


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _ey(ey0, ey_camber, ey_asym, alpha_y):
    ey = ey0 * (ey_camber - ey_asym * _sign(alpha_y))  # eq. (4.E24)
    return ey if ey < 1.0 else 1.0


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def mf_forces(coef, fz, kappa, alpha, gamma, mu_road):
    """Combined-slip (Fx, Fy), N, of a Magic Formula tire (module docstring).

    Args: coef (MF layout, mirrored for its side), fz normal load N, kappa slip ratio,
    alpha slip angle rad, gamma inclination rad (ISO-W), mu_road road peak friction
    (< 0 or NaN: the tire's own). Returns the wheel-frame forces, N.
    """
    if not fz > 0.0:
        return 0.0, 0.0
    mirror = coef[MF.MIRROR]
    alpha = alpha * mirror
    g = gamma * mirror
    lam_x, lam_y = mf_friction_ratios(coef, fz, mu_road)
    (cx, dx, bx, kappa_x, ex0, svx, cy, dy, by, alpha_y, ey0, ey_camber, ey_asym, svy,
     muy, dfz) = _pure_slip(coef, fz, kappa, alpha, g, lam_x, lam_y)

    if coef[MF.COMBINED_MF] > 0.5:
        ex = _ex(coef, ex0, kappa_x)
        ey = _ey(ey0, ey_camber, ey_asym, alpha_y)
        fx0 = _magic_curve(bx, cx, dx, ex, kappa_x) + svx
        fy0 = _magic_curve(by, cy, dy, ey, alpha_y) + svy
        # Slips rescaled to the reduced peak slips (module docstring, "Road friction").
        kp = kappa / (lam_x if lam_x > EPS_LAMBDA else EPS_LAMBDA)
        ap = alpha / (lam_y if lam_y > EPS_LAMBDA else EPS_LAMBDA)
        g2 = g * g
        # Fx, eq. (4.E50)-(4.E57); cos(atan(x)) = 1/sqrt(1 + x^2) in B_xa (4.E54).
        t = coef[MF.BXA2] * kp
        bxa = (coef[MF.BXA1] + coef[MF.BXA3] * g2) / math.sqrt(1.0 + t * t)
        exa = coef[MF.EXA1] + coef[MF.EXA2] * dfz
        if exa > 1.0:
            exa = 1.0
        shxa = coef[MF.HXA]
        gxa = _weight(bxa, coef[MF.CXA], exa, ap + shxa, shxa)
        fx = gxa * fx0
        # Fy, eq. (4.E58)-(4.E67).
        t = coef[MF.BYK2] * (ap - coef[MF.BYK3])
        byk = (coef[MF.BYK1] + coef[MF.BYK4] * g2) / math.sqrt(1.0 + t * t)
        eyk = coef[MF.EYK1] + coef[MF.EYK2] * dfz
        if eyk > 1.0:
            eyk = 1.0
        shyk = coef[MF.HYK1] + coef[MF.HYK2] * dfz
        gyk = _weight(byk, coef[MF.CYK], eyk, kp + shyk, shyk)
        fy = gyk * fy0
        dvyk_ratio = coef[MF.VYK1] + coef[MF.VYK2] * dfz + coef[MF.VYK3] * g
        if dvyk_ratio != 0.0:  # kappa-induced side force, eq. (4.E66)-(4.E67)
            t = coef[MF.VYK4] * ap
            dvyk = muy * fz * dvyk_ratio / math.sqrt(1.0 + t * t)
            fy += (dvyk * math.sin(coef[MF.VYK5] * math.atan(coef[MF.VYK6] * kp))
                   * coef[MF.LVYKA])
    else:
        # Normalised-slip (similarity) combination for files without RBX/RBY.
        sx = bx * cx * kappa_x
        sy = by * cy * alpha_y
        s = math.sqrt(sx * sx + sy * sy)
        if s > 1e-12:
            kx_eq = _sign(kappa_x) * s / abs(bx * cx) if abs(bx * cx) > 0.0 else 0.0
            ay_eq = _sign(alpha_y) * s / abs(by * cy) if abs(by * cy) > 0.0 else 0.0
            ex = _ex(coef, ex0, kx_eq)
            ey = _ey(ey0, ey_camber, ey_asym, ay_eq)
            fx = abs(sx) / s * _magic_curve(bx, cx, dx, ex, kx_eq) + svx
            fy = abs(sy) / s * _magic_curve(by, cy, dy, ey, ay_eq) + svy
        else:
            fx = svx
            fy = svy
    fx, fy = _cap_to_ellipse(fx, fy, dx + abs(svx), dy + abs(svy))
    return fx, fy * mirror


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def _cap_to_ellipse(fx, fy, fx_limit, fy_limit):
    """Scale (fx, fy) back onto the friction ellipse of semi-axes fx_limit, fy_limit if outside.

    The pure-slip curves never leave the ellipse (|F0| <= D + |S_V|), so this only acts in
    combined slip (module docstring, "Friction ellipse").
    """
    if fx_limit <= EPS_FORCE:
        fx = 0.0
        fx_limit = 1.0
    if fy_limit <= EPS_FORCE:
        fy = 0.0
        fy_limit = 1.0
    qx = fx / fx_limit
    qy = fy / fy_limit
    q = qx * qx + qy * qy
    if q > 1.0:
        scale = 1.0 / math.sqrt(q)
        return fx * scale, fy * scale
    return fx, fy


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def mf_pure_slip_forces(coef, fz, kappa, alpha, gamma, mu_road):
    """Pure-slip (Fx0(kappa), Fy0(alpha)), N: each evaluated as if the other slip were 0."""
    if not fz > 0.0:
        return 0.0, 0.0
    mirror = coef[MF.MIRROR]
    alpha = alpha * mirror
    g = gamma * mirror
    lam_x, lam_y = mf_friction_ratios(coef, fz, mu_road)
    (cx, dx, bx, kappa_x, ex0, svx, cy, dy, by, alpha_y, ey0, ey_camber, ey_asym, svy,
     muy, dfz) = _pure_slip(coef, fz, kappa, alpha, g, lam_x, lam_y)
    fx0 = _magic_curve(bx, cx, dx, _ex(coef, ex0, kappa_x), kappa_x) + svx
    fy0 = _magic_curve(by, cy, dy, _ey(ey0, ey_camber, ey_asym, alpha_y), alpha_y) + svy
    return fx0, fy0 * mirror


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def mf_shifts(coef, fz, gamma, mu_road):
    """(S_Hx, S_Hy, S_Vx, S_Vy) of the pure-slip curves, in the mounted tire's axes.

    The pure-slip Fx0 curve is centred at ``kappa = -S_Hx`` and Fy0 at ``alpha = -S_Hy``,
    where their values are S_Vx and S_Vy and their slopes are exactly K_x and K_y.
    """
    if not fz > 0.0:
        return 0.0, 0.0, 0.0, 0.0
    mirror = coef[MF.MIRROR]
    g = gamma * mirror
    lam_x, lam_y = mf_friction_ratios(coef, fz, mu_road)
    (cx, dx, bx, kappa_x, ex0, svx, cy, dy, by, alpha_y, ey0, ey_camber, ey_asym, svy,
     muy, dfz) = _pure_slip(coef, fz, 0.0, 0.0, g, lam_x, lam_y)
    return kappa_x, alpha_y * mirror, svx, svy * mirror


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def mf_relaxation_lengths(coef, fz):
    """(sigma_kappa, sigma_alpha), m, at zero camber, floored at SIGMA_MIN.

    PAC2002/MF 5.2 files with PTX/PTY: ``sigma_kappa = Fz (PTX1 + PTX2 dfz) exp(-PTX3 dfz)
    R0/Fz0 LSGKP`` and ``sigma_alpha = PTY1 sin(2 atan(Fz / (PTY2 Fz0'))) R0 LFZO LSGAL``
    (MF-Tyre 5.2). Otherwise MF 6.1's ratio of slip stiffness to carcass stiffness,
    ``sigma_kappa = K_x / c_x``, ``sigma_alpha = |K_y| / c_y`` with
    ``c = c0 (1 + PCF1 dfz + PCF2 dfz^2)`` (Pacejka 2012 sec. 7.2, MF-Tyre 6.1), the
    carcass stiffnesses taken from the file or, failing that, as fixed multiples of the
    vertical stiffness (FALLBACK_*_STIFFNESS_RATIO).
    """
    fz_eval = fz if fz > 0.0 else 0.0
    fz0 = coef[MF.FZ0]
    dfz = (fz_eval - fz0) / fz0
    if coef[MF.SIGMA_FROM_PT] > 0.5:
        sk = (fz_eval * (coef[MF.TX1] + coef[MF.TX2] * dfz) * math.exp(-coef[MF.TX3] * dfz)
              * coef[MF.R0] / fz0 * coef[MF.SGKP])
        sa = coef[MF.TY1] * _sin_n_atan(2.0, fz_eval / (coef[MF.TY2] * fz0))
    else:
        cfx = coef[MF.CFX] * (1.0 + coef[MF.CFX1] * dfz + coef[MF.CFX2] * dfz * dfz)
        cfy = coef[MF.CFY] * (1.0 + coef[MF.CFY1] * dfz + coef[MF.CFY2] * dfz * dfz)
        kx = mf_longitudinal_stiffness(coef, fz_eval)
        ky = mf_cornering_stiffness(coef, fz_eval, 0.0)
        sk = abs(kx) / cfx * coef[MF.SGKP] if cfx > 0.0 else 0.0
        sa = abs(ky) / cfy * coef[MF.SGAL] if cfy > 0.0 else 0.0
    return max(sk, SIGMA_MIN), max(sa, SIGMA_MIN)


@njit(cache=True, error_model="numpy", **NO_REFCOUNT)
def mf_rolling_radius(coef, fz):
    """Effective rolling radius, m (MF-Tyre 5.2/6.1 manual; Pacejka 2012 sec. 4.3.2).

    ``R_e = R0 Q_RE0 - (Fnom / C_z) (DREFF atan(BREFF Fz/Fnom) + FREFF Fz/Fnom)``, at low
    speed (the centrifugal growth Q_V1 is left out). Files without BREFF/DREFF/FREFF use
    ``R0 - rho/3`` with the deflection ``rho = Fz / C_z``.
    """
    fz_eval = fz if fz > 0.0 else 0.0
    fnom = coef[MF.FNOMIN]
    rho_d = fz_eval / fnom
    return coef[MF.RE0] - (fnom / coef[MF.CZ]) * (
        coef[MF.DREFF] * math.atan(coef[MF.BREFF] * rho_d) + coef[MF.FREFF] * rho_d)
