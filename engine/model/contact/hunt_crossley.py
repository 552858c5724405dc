"""Hunt and Crossley's contact: F_n = K p^n (1 + alpha p' / v0), with the damping set by a restitution.

v0 is the approach speed p' at the touch-down that began the contact (the law's memory), so the
force is zero at first touch and an impact ends with the restitution alpha implies, at any
speed.  The exponent n is 1 for a line contact, 1.5 for Hertz's point contact.  ``hc_damping``
chooses how alpha follows from the restitution e:

* ``hunt_crossley``: alpha = 3 (1 - e) / 2 (Hunt & Crossley 1975), the form of the issue and of
  most codes; the restitution it gives is e only for e near 1 (0.909 for e = 0.9);
* ``lankarani_nikravesh``: alpha = 3 (1 - e^2) / 4 (Lankarani & Nikravesh 1990); 0.913 for e = 0.9;
* ``exact``: the alpha for which a free head-on impact ends with restitution e exactly.  In the
  phase plane, with u = p^(n+1) / (n + 1), the impact obeys v dv/du = -(K/m)(1 + alpha v / v0),
  whatever n is; integrating it from touch-down (v0) to lift-off (-e v0) gives
  alpha (1 + e) = ln((1 + alpha) / (1 - alpha e)), which ``exact_alpha`` solves.

The same relation gives the restitution of the other two (``restitution``), which the tests hold
the simulation to.

**History.** v0 is the approach speed of the touch-down that began the contact, and it is kept
for as long as the contact lasts.  For an impact that is the point of the law; in sustained
contact (rolling, a full rub) it is an accident of history: a rolling contact that began with a
2 mm/s touch-down would be damped as one (alpha K / v0 of about 1e5 N s/m, a damping ratio near
30 at the paper's K), another that began at 20 mm/s ten times less, for the same steady state.
The damping divides by the larger of v0 and the reference approach speed ``hc_v_ref_m_s``
(Flores et al. 2011 survey the forms; a fixed reference speed is the usual remedy for sustained
contact): a contact that begins slower than it (grazing, rolling on) is damped as one that began
at it, so the damping in sustained contact is at most alpha K p^n / v_ref whatever began it, and
an impact faster than it keeps exactly the restitution its alpha gives.
"""
from __future__ import annotations

import math

import numpy as np

from ..._jit import hot, jit
from ...layout import check_indices
from ..field import Field
from ..same_math import gamma, log1p, power

NAME = "hunt_crossley"
DAMPING_HUNT_CROSSLEY, DAMPING_LANKARANI_NIKRAVESH, DAMPING_EXACT = range(3)
DAMPING_FORMS = {"hunt_crossley": DAMPING_HUNT_CROSSLEY, "lankarani_nikravesh": DAMPING_LANKARANI_NIKRAVESH,
                 "exact": DAMPING_EXACT}
ENUMS = {"hc_damping": DAMPING_FORMS}
FIELDS = (
    Field("K_hc", 1.0e6, "N/m^n", "contact stiffness K of F_n = K p^n (1 + alpha p'/v0)", "> 0"),
    Field("hc_exponent", 1.0, "-", "exponent n: 1 for a line contact, 1.5 for Hertz's point contact", "in [1, 3]"),
    Field("restitution", 0.8, "-", "coefficient of restitution e that sets the damping alpha", "in (0, 1]"),
    Field("hc_damping", 0.0, "code", "alpha from e: 0 = hunt_crossley 3(1-e)/2, 1 = lankarani_nikravesh "
          "3(1-e^2)/4, 2 = exact (a head-on impact ends with restitution e)"),
    Field("hc_v_ref_m_s", 1e-2, "m/s", "reference approach speed: the damping divides by the larger of the "
          "touch-down's speed v0 and this, so sustained contact is damped at most alpha K p^n / v_ref, whatever "
          "impact began it; impacts faster than it keep their restitution", "> 0"),
)
#: alpha, worked out from the fields once a case starts (``prepare``), and the approach speed at the
#: touch-down of the current contact (0 between contacts).
MEMORY = ("hc_alpha", "hc_impact_speed")
K_HC, HC_EXPONENT, RESTITUTION, HC_DAMPING, HC_V_REF_M_S = range(len(FIELDS))
check_indices(globals(), "", [f.name for f in FIELDS])
ALPHA, IMPACT_SPEED = range(len(MEMORY))


@jit
def exact_alpha(e):
    """The alpha > 0 with alpha (1 + e) = ln((1 + alpha) / (1 - alpha e)); 0 for e = 1.

    G(alpha) = ln(1 + alpha) - ln(1 - alpha e) - alpha (1 + e) is 0 at alpha = 0 too, negative
    just above it (G''(0) = e^2 - 1 < 0) and grows without bound towards 1/e: bisection on
    (0, 1/e) finds the root that is not the trivial one."""
    if e >= 1.0:
        return 0.0
    lo, hi = 0.0, 1.0 / e if e > 0.0 else 1e300
    if hi > EXACT_ALPHA_MAX:
        hi = EXACT_ALPHA_MAX  # e below 1e-6: G is positive long before
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if log1p(mid) - log1p(-mid * e) - mid * (1.0 + e) < 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@jit
def damping_alpha(p, base):
    e = p[base + RESTITUTION]
    form = p[base + HC_DAMPING]
    if form == DAMPING_HUNT_CROSSLEY:
        return 1.5 * (1.0 - e)
    if form == DAMPING_LANKARANI_NIKRAVESH:
        return 0.75 * (1.0 - e * e)
    if form == DAMPING_EXACT:
        return exact_alpha(e)
    return math.nan


#: The largest alpha ``exact_alpha`` brackets: below e = 1e-6 the root lies beyond it.
EXACT_ALPHA_MAX = 1e6


def restitution(alpha: float) -> float:
    """The restitution of a free head-on impact under damping ``alpha``: the e in (0, 1] with
    alpha (1 + e) = ln((1 + alpha) / (1 - alpha e)), by bisection."""
    if alpha <= 0.0:
        return 1.0

    def g(e):
        return log1p(alpha) - log1p(-alpha * e) - alpha * (1.0 + e)

    lo, hi = 0.0, min(1.0, (1.0 - 1e-15) / alpha)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if g(mid) < 0.0 else (lo, mid)  # g rises with e
    return 0.5 * (lo + hi)


@hot
def _approach_speed(pen_rate, p, base, mem):
    v0 = p[mem + IMPACT_SPEED]
    if not v0 > 0.0:  # the step that touches down, before the loop has recorded its speed
        v0 = pen_rate
    return max(v0, p[base + HC_V_REF_M_S])


@hot
def _power(pen, n):
    """pen ** n, without the general power for a line contact (n = 1) or Hertz's (n = 1.5): pow
    was half of this law's RHS cost."""
    if n == 1.0:
        return pen
    if n == 1.5:
        return pen * math.sqrt(pen)
    return power(pen, n)


@jit
def prepare(p, base, mem):
    p[mem + ALPHA] = damping_alpha(p, base)
    p[mem + IMPACT_SPEED] = 0.0


@hot
def normal_force(pen, pen_rate, p, base, mem):
    damping = p[mem + ALPHA] / _approach_speed(pen_rate, p, base, mem)
    return p[base + K_HC] * _power(pen, p[base + HC_EXPONENT]) * (1.0 + damping * pen_rate)


@hot
def normal_force_partials(pen, pen_rate, p, base, mem):
    """(dF_n/dpen, dF_n/dpen_rate), v0 held (its dependence on p' is the one-step fallback's)."""
    n = p[base + HC_EXPONENT]
    damping = p[mem + ALPHA] / _approach_speed(pen_rate, p, base, mem)
    spring = p[base + K_HC] * _power(pen, n)
    d_pen = n * spring / pen * (1.0 + damping * pen_rate) if pen > 0.0 else 0.0
    return d_pen, spring * damping


@hot
def contact_time(m, v, p, base):
    """The length of an undamped impact of mass m at approach speed v: 2 (p_max / v) I_k with
    p_max = ((n + 1) m v^2 / (2 K))^(1/(n + 1)) and I_k = integral_0^1 (1 - x^k)^(-1/2) dx,
    k = n + 1 (pi sqrt(m / K) for n = 1, whatever v is)."""
    n = p[base + HC_EXPONENT]
    k = n + 1.0
    v = max(abs(v), p[base + HC_V_REF_M_S])
    p_max = power(k * m * v * v / (2.0 * p[base + K_HC]), 1.0 / k)
    if n == 1.0:  # the linear spring's pi / 2, to the bit, as the Kelvin-Voigt law's pi sqrt(m / K) has it
        integral = 0.5 * math.pi
    else:
        integral = gamma(1.0 / k) * math.sqrt(math.pi) / (k * gamma(1.0 / k + 0.5))
    return 2.0 * p_max / v * integral


@hot
def touch_down(pen_rate, p, base, mem):
    p[mem + IMPACT_SPEED] = max(pen_rate, p[base + HC_V_REF_M_S])


@hot
def lift_off(p, base, mem):
    p[mem + IMPACT_SPEED] = 0.0


def linear_coefficients(P, base):
    """K_hc where n = 1; the damping K alpha p / v0 is not a linear one: NaN."""
    linear = P[:, base + HC_EXPONENT] == 1.0
    return np.where(linear, P[:, base + K_HC], np.nan), np.full(len(P), np.nan)


def least_restitution(form: int) -> float:
    """The smallest restitution a damping form can give a head-on impact: at e -> 0 for the two
    approximate forms (alpha 3/2 and 3/4), and where ``exact_alpha``'s bracket ends for ``exact``."""
    largest_alpha = {DAMPING_HUNT_CROSSLEY: 1.5, DAMPING_LANKARANI_NIKRAVESH: 0.75, DAMPING_EXACT: EXACT_ALPHA_MAX}
    return restitution(largest_alpha[int(form)])


def check(params) -> str | None:
    """Why this law cannot represent the case's fields (a resolved parameter dict), or None: a
    restitution below what the chosen damping form can give would run as another restitution."""
    e, form = params["restitution"], params["hc_damping"]
    floor = least_restitution(form)
    if e < floor:
        names = {code: name for name, code in DAMPING_FORMS.items()}
        way = "raise it" if form == DAMPING_EXACT else "raise it, or use hc_damping = 'exact'"
        return (f"parameter 'restitution' = {e!r} is below what hc_damping = {names[int(form)]!r} can give (no "
                f"impact under it ends below {floor:.3g}, whatever e is): {way}")
    return None
