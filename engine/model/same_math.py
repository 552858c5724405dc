"""The transcendental functions a row depends on, computed the same on every machine.

A C library picks its ``sin``, ``exp``, ``atan2`` ... by CPU (glibc takes its FMA or AVX2
variants where the CPU has them), and the variants differ in their last bits: on the flagship
that moved 2051 of 2142 rows and relabelled five cells (docs/reliability.md).  The kernels' own
arithmetic does not depend on the CPU (no fast-math: LLVM neither fuses nor reorders it), so
these functions are written in that arithmetic alone (+, -, *, /, sqrt, and the exact frexp,
ldexp and copysign) and give the same bits on every IEEE-754 machine, compiled or, through
``same``, in Python.

Each is within two units in the last place of the C library's (``tests/test_same_math.py``),
and about as fast where a kernel calls it.

They follow FreeBSD's msun (fdlibm) as musl has it, with the words that test bits of a float
replaced by comparisons of its value:

    Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
    Developed at SunPro, a Sun Microsystems, Inc. business.
    Permission to use, copy, modify, and distribute this software is freely granted, provided
    that this notice is preserved.
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import hot, jit, python_of

# sin and cos on [-pi/4, pi/4] (__sin.c, __cos.c).
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
# pi/2 in three 33-bit pieces and their tails (__rem_pio2.c): x - n pi/2 to 151 bits for |x| < 2^20 pi/2.
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1, _PIO2_1T = 1.57079632673412561417e+00, 6.07710050650619224932e-11
_PIO2_2, _PIO2_2T = 6.07710050630396597660e-11, 2.02226624879595063154e-21
_PIO2_3, _PIO2_3T = 2.02226624871116645580e-21, 8.47842766036889956997e-32
_TO_INT = 1.5 / 2.220446049250313e-16  # adding and taking it away rounds to the nearest integer
#: Beyond it the reduction's n no longer fits the pieces' 33 bits: 2^20 pi/2, 262 144 turns of an angle.
REDUCTION_LIMIT = 1048576.0 * 1.5707963267948966

# atan (atan.c, atan2.c).
_ATAN_HI = (4.63647609000806093515e-01, 7.85398163397448278999e-01, 9.82793723247329054082e-01,
            1.57079632679489655800e+00)
_ATAN_LO = (2.26987774529616870924e-17, 3.06161699786838301793e-17, 1.39033110312309984516e-17,
            6.12323399573676603587e-17)
_AT0, _AT1, _AT2 = 3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01
_AT3, _AT4, _AT5 = -1.11111104054623557880e-01, 9.09088713343650656196e-02, -7.69187620504482999495e-02
_AT6, _AT7, _AT8 = 6.66107313738753120669e-02, -5.83357013379057348645e-02, 4.97687799461593236017e-02
_AT9, _AT10 = -3.65315727442169155270e-02, 1.62858201153657823623e-02
_PI, _PI_LO = 3.1415926535897931160e+00, 1.2246467991473531772e-16

# exp and log (exp.c, log.c).
_LN2_HI, _LN2_LO = 6.93147180369123816490e-01, 1.90821492927058770002e-10
_INVLN2 = 1.44269504088896338700e+00
_P1, _P2, _P3 = 1.66666666666666019037e-01, -2.77777777770155933842e-03, 6.61375632143793436117e-05
_P4, _P5 = -1.65339022054652515390e-06, 4.13813679705723846039e-08
_EXP_OVER, _EXP_UNDER = 7.09782712893383973096e+02, -7.45133219101941108420e+02
_LG1, _LG2, _LG3 = 6.666666666666735130e-01, 3.999999999940941908e-01, 2.857142874366239149e-01
_LG4, _LG5, _LG6, _LG7 = 2.222219843214978396e-01, 1.818357216161805012e-01, 1.531383769920937332e-01, \
    1.479819860511658591e-01
_SQRT_HALF = 0.70710678118654752440


@hot(inline="always")
def _sin_kernel(x, y):
    """sin(x + y) for |x| <= pi/4, y the tail of x."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@hot(inline="always")
def _cos_kernel(x, y):
    """cos(x + y) for |x| <= pi/4, y the tail of x."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@hot
def sincos(x):
    """(sin x, cos x), the angle reduced once for both.  Beyond ``REDUCTION_LIMIT`` the C library's
    (the same on every machine no longer)."""
    if not abs(x) < REDUCTION_LIMIT:  # NaN and infinity too
        return math.sin(x), math.cos(x)
    fn = (x * _INVPIO2 + _TO_INT) - _TO_INT
    n = int(fn)
    # Three rounds of pi/2 every time, where msun tests bits to stop after one or two: the same
    # reduction, to 151 bits, whatever the angle.
    r = x - fn * _PIO2_1
    w = fn * _PIO2_1T
    t = r
    w = fn * _PIO2_2
    r = t - w
    w = fn * _PIO2_2T - ((t - r) - w)
    t = r
    w = fn * _PIO2_3
    r = t - w
    w = fn * _PIO2_3T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w
    s = _sin_kernel(y0, y1)
    c = _cos_kernel(y0, y1)
    quadrant = n & 3
    if quadrant == 0:
        return s, c
    if quadrant == 1:
        return c, -s
    if quadrant == 2:
        return -s, -c
    return -c, s


@hot
def atan(x):
    """arctan x."""
    ax = abs(x)
    if ax != ax:
        return x
    if ax >= 7.378697629483821e19:  # 2^66: pi/2 to the last bit
        return math.copysign(_ATAN_HI[3] + _ATAN_LO[3], x)
    which = -1
    if ax < 0.4375:
        if ax < 3.725290298461914e-09:  # 2^-28
            return x
    elif ax < 1.1875:
        if ax < 0.6875:
            which, ax = 0, (2.0 * ax - 1.0) / (2.0 + ax)
        else:
            which, ax = 1, (ax - 1.0) / (ax + 1.0)
    elif ax < 2.4375:
        which, ax = 2, (ax - 1.5) / (1.0 + 1.5 * ax)
    else:
        which, ax = 3, -1.0 / ax
    if which < 0:
        z = x * x
        w = z * z
        s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
        s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
        return x - x * (s1 + s2)
    z = ax * ax
    w = z * z
    s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
    s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
    z = _ATAN_HI[which] - ((ax * (s1 + s2) - _ATAN_LO[which]) - ax)
    return -z if x < 0.0 else z


@hot
def atan2(y, x):
    """The angle of (x, y), in [-pi, pi], signed zeros as C's atan2."""
    if x != x or y != y:
        return x + y
    if x == 1.0:
        return atan(y)
    y_negative = math.copysign(1.0, y) < 0.0
    x_negative = math.copysign(1.0, x) < 0.0
    if y == 0.0:
        if not x_negative:
            return y
        return -_PI if y_negative else _PI
    if x == 0.0 or abs(y) == math.inf:
        if abs(x) == math.inf and abs(y) == math.inf:  # both infinite: the diagonal's angle
            z = 0.75 * _PI if x_negative else 0.25 * _PI
            return -z if y_negative else z
        return -0.5 * _PI if y_negative else 0.5 * _PI
    if abs(x) == math.inf:
        z = _PI if x_negative else 0.0
        return -z if y_negative else z
    if abs(y) > 1.8446744073709552e19 * abs(x):  # |y/x| > 2^64
        return -0.5 * _PI if y_negative else 0.5 * _PI
    if x_negative and abs(y) * 1.8446744073709552e19 < abs(x):  # |y/x| < 2^-64, x < 0
        z = 0.0
    else:
        z = atan(abs(y / x))
    if not x_negative:
        return -z if y_negative else z
    return (z - _PI_LO) - _PI if y_negative else _PI - (z - _PI_LO)


@hot
def exp(x):
    """e^x."""
    if x != x:
        return x
    if x > _EXP_OVER:
        return math.inf
    if x < _EXP_UNDER:
        return 0.0
    ax = abs(x)
    k = 0
    hi, lo = x, 0.0
    if ax > 0.34657359027997264:  # ln 2 / 2: x = k ln2 + r, |r| <= ln 2 / 2
        if ax < 1.0397207708399179:  # 3 ln 2 / 2
            k = -1 if x < 0.0 else 1
            hi = x - k * _LN2_HI
            lo = k * _LN2_LO
        else:
            k = int(_INVLN2 * x + (-0.5 if x < 0.0 else 0.5))
            hi = x - k * _LN2_HI  # exact: k ln2_hi has 32 bits at most
            lo = k * _LN2_LO
        x = hi - lo
    elif ax < 3.725290298461914e-09:  # 2^-28
        return 1.0 + x
    t = x * x
    c = x - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    if k == 0:
        return 1.0 - ((x * c) / (c - 2.0) - x)
    return math.ldexp(1.0 - ((lo - (x * c) / (2.0 - c)) - hi), k)


@hot(inline="always")
def _log_parts(x):
    """(k, f, the rest) of ln x = k ln 2 + f + rest, for finite x > 0: f = m - 1 exact, with the
    mantissa m in [sqrt(1/2), sqrt 2)."""
    m, e = math.frexp(x)  # x = m 2^e, m in [1/2, 1): exact
    if m < _SQRT_HALF:
        m, e = 2.0 * m, e - 1
    f = m - 1.0  # exact
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    r = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7))) + w * (_LG2 + w * (_LG4 + w * _LG6))
    half_f2 = 0.5 * f * f
    return float(e), f, s * (half_f2 + r) - half_f2


@hot
def log(x):
    """ln x."""
    if not x > 0.0:
        if x == 0.0:
            return -math.inf
        return math.nan  # negative, or NaN
    if x == math.inf:
        return x
    k, f, rest = _log_parts(x)
    return k * _LN2_HI - ((-rest - k * _LN2_LO) - f)


@hot(inline="always")
def _two_sum(a, b):
    """(a + b rounded, its rounding error): exact."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@hot(inline="always")
def _two_product(a, b):
    """(a b rounded, its rounding error), by Dekker's splitting (no fused multiply-add)."""
    p = a * b
    c = 134217729.0 * a  # 2^27 + 1
    a_hi = c - (c - a)
    a_lo = a - a_hi
    c = 134217729.0 * b
    b_hi = c - (c - b)
    b_lo = b - b_hi
    return p, ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo


@hot
def log1p(x):
    """ln(1 + x), accurate for small x: log(u) x / (u - 1) with u = 1 + x rounded (Goldberg's
    correction for the rounding of u)."""
    u = 1.0 + x
    if u == 1.0:
        return x
    if u == math.inf:
        return u
    return log(u) * (x / (u - 1.0))


@hot
def power(x, y):
    """x^y for x >= 0 (the step controllers' and the contact's powers): e^(y ln x), with ln x and
    its product with y carried to twice a double's precision, so that the rounding of a large
    |y ln x| does not reach the result."""
    if x == 0.0:
        return 0.0 if y > 0.0 else (1.0 if y == 0.0 else math.inf)
    if y == 0.5:  # a square root, which IEEE rounds correctly
        return math.sqrt(x)
    if not (x > 0.0 and x < math.inf):
        return exp(y * log(x))  # NaN, a negative x (NaN) or infinity
    k, f, rest = _log_parts(x)
    hi, err = _two_sum(k * _LN2_HI, f)  # k ln2_hi: exact, ln2_hi's low bits are zeros
    hi, err2 = _two_sum(hi, rest)
    lo = err + err2 + k * _LN2_LO
    product, product_err = _two_product(y, hi)
    z = product + (product_err + y * lo)
    z_err = (product_err + y * lo) - (z - product)
    return exp(z) * (1.0 + z_err)


#: Lanczos's coefficients for g = 7, nine terms (as the GNU Scientific Library has them): Gamma to about
#: 1e-15 relative.
_LANCZOS_G = 7.0
_LANCZOS = (0.99999999999980993, 676.5203681218851, -1259.1392167224028, 771.32342877765313,
            -176.61502916214059, 12.507343278686905, -0.13857109526572012, 9.9843695780195716e-6,
            1.5056327351493116e-7)
_SQRT_TWO_PI = 2.5066282746310002


@hot
def gamma(x):
    """Gamma(x) for x > 0 (a contact law's impact-time integral), by Lanczos's series (for x < 1/2
    by reflection, Gamma(x) Gamma(1 - x) = pi / sin(pi x))."""
    if x < 0.5:
        return _PI / (sincos(_PI * x)[0] * gamma(1.0 - x))
    z = x - 1.0
    series = _LANCZOS[0]
    for i in range(1, 9):
        series += _LANCZOS[i] / (z + i)
    t = z + _LANCZOS_G + 0.5
    return _SQRT_TWO_PI * power(t, z + 0.5) * exp(-t) * series


@hot(inline="always")
def hypot(x, y):
    """sqrt(x^2 + y^2), which IEEE rounds the same everywhere (for lengths far from over- and
    underflow, as a rotor's are)."""
    return math.sqrt(x * x + y * y)


@hot
def sinh_cosh(x):
    """(sinh x, cosh x) from one exponential, for |x| of order 1 (a beam's mode numbers)."""
    e = exp(x)
    return 0.5 * (e - 1.0 / e), 0.5 * (e + 1.0 / e)


def geomspace(start: float, stop: float, num: int) -> list[float]:
    """``num`` log-spaced values from ``start`` to ``stop`` (both > 0), the ends exactly theirs: what
    ``numpy.geomspace`` gives, by this module's exp and log, so that a grid's values, and so its cases'
    ids, are the same on every machine."""
    if num == 1:
        return [float(start)]
    lo, hi = same.log(start), same.log(stop)
    return [float(start), *(same.exp(lo + i * (hi - lo) / (num - 1)) for i in range(1, num - 1)), float(stop)]


@jit
def geomspace_rows(start, stop, num):
    """``geomspace`` for each row: ``num`` log-spaced values from ``start[i]`` to ``stop[i]`` (arrays of
    positive values), the ends exactly theirs."""
    out = np.empty((len(start), num))
    for i in range(len(start)):
        lo, hi = log(start[i]), log(stop[i])
        out[i, 0] = start[i]
        for j in range(1, num - 1):
            out[i, j] = exp(lo + j * (hi - lo) / (num - 1))
        out[i, num - 1] = stop[i]
    return out


def modulus(z):
    """|z| of a complex array as sqrt(re^2 + im^2), which IEEE rounds the same everywhere (NumPy's
    abs takes the C library's hypot)."""
    return np.sqrt(z.real * z.real + z.imag * z.imag)


class same:
    """The same functions for Python code that decides a row (a grid's log spacing, a start's angle):
    the kernels' sources run as Python (``python_of``), whose floats are the same IEEE doubles, so
    they give the compiled bits without compiling."""

    sincos = staticmethod(python_of(sincos))
    atan2 = staticmethod(python_of(atan2))
    exp = staticmethod(python_of(exp))
    log = staticmethod(python_of(log))
    log1p = staticmethod(python_of(log1p))
    power = staticmethod(python_of(power))
    gamma = staticmethod(python_of(gamma))
    hypot = staticmethod(python_of(hypot))
