"""engine.model.same_math: the C library's functions, to within two units in the last place, in
arithmetic that gives the same bits on every machine, compiled or as Python."""
import math

import numba
import numpy as np
import pytest

from engine.model import same_math as sm


def _ulps(got, want) -> float:
    """How many units in the last place of ``want`` apart (0 for equal, NaNs alike)."""
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    both_nan = np.isnan(got) & np.isnan(want)
    same = (got == want) | both_nan
    spacing = np.abs(np.spacing(want))
    return float(np.max(np.where(same, 0.0, np.abs(got - want) / np.where(spacing > 0, spacing, 5e-324))))


@numba.njit
def _each(function_id, xs, ys):
    out = np.empty((len(xs), 2))
    for i in range(len(xs)):
        x, y = xs[i], ys[i]
        if function_id == 0:
            out[i, 0], out[i, 1] = sm.sincos(x)
        elif function_id == 1:
            out[i, 0] = sm.atan2(y, x)
        elif function_id == 2:
            out[i, 0] = sm.exp(x)
        elif function_id == 3:
            out[i, 0] = sm.log(x)
        elif function_id == 4:
            out[i, 0] = sm.log1p(x)
        elif function_id == 5:
            out[i, 0] = sm.power(x, y)
        else:
            out[i, 0] = sm.atan(x)
    return out


RNG = np.random.default_rng(2026)
#: function, its arguments (a range of each of its kinds), C's answer, the largest distance allowed in ulps.
CASES = {
    "sincos near 0": (0, RNG.uniform(-4, 4, 20000), None, lambda x, y: (np.sin(x), np.cos(x)), 1),
    "sincos of a motor's angle": (0, RNG.uniform(-2e5, 2e5, 20000), None, lambda x, y: (np.sin(x), np.cos(x)), 1),
    "atan2 all quadrants": (1, RNG.normal(0, 1, 20000), RNG.normal(0, 1, 20000), lambda x, y: (np.arctan2(y, x),), 1),
    "atan2 far from 1": (1, RNG.normal(0, 1, 20000) * 10.0 ** RNG.uniform(-20, 20, 20000), RNG.normal(0, 1, 20000),
                         lambda x, y: (np.arctan2(y, x),), 1),
    "exp": (2, RNG.uniform(-745, 709, 20000), None, lambda x, y: (np.exp(x),), 1),
    "exp near 0": (2, RNG.uniform(-3, 3, 20000), None, lambda x, y: (np.exp(x),), 1),
    "log": (3, 10.0 ** RNG.uniform(-300, 300, 20000), None, lambda x, y: (np.log(x),), 1),
    "log near 1": (3, RNG.uniform(0.5, 2, 20000), None, lambda x, y: (np.log(x),), 1),
    "log1p": (4, RNG.uniform(-0.9, 10, 20000), None, lambda x, y: (np.log1p(x),), 2),
    "log1p small": (4, RNG.normal(0, 1e-8, 20000), None, lambda x, y: (np.log1p(x),), 2),
    # e^(y ln x), y ln x carried in double-double: within 2 ulps however large |y ln x| (the plain
    # product gave 14 for a norm of 1e-12 to the -1/2 and 56 for a penetration of 1e-9 to the 2).
    "pow of a norm": (5, 10.0 ** RNG.uniform(-12, 4, 20000), -1.0 / RNG.integers(2, 9, 20000),
                      lambda x, y: (np.power(x, y),), 2),
    "pow of a penetration": (5, 10.0 ** RNG.uniform(-9, -3, 20000), RNG.uniform(1.0, 2.0, 20000),
                             lambda x, y: (np.power(x, y),), 2),
}


@pytest.mark.parametrize("name", CASES)
def test_within_a_few_ulps_of_the_c_library(name):
    function_id, xs, ys, want, allowed = CASES[name]
    ys = xs if ys is None else ys
    got = _each(function_id, xs, ys)
    for k, expected in enumerate(want(xs, ys)):
        assert _ulps(got[:, k], expected) <= allowed, name


@pytest.mark.parametrize("x, y", [(0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (-1.0, 0.0), (-1.0, -0.0),
                                  (math.inf, 1.0), (-math.inf, 1.0), (-math.inf, -1.0), (1.0, math.inf),
                                  (math.inf, math.inf), (-math.inf, -math.inf), (0.0, 1.0), (0.0, -2.0), (1.0, 3.0),
                                  (math.nan, 1.0), (-1e300, 1e-300)])
def test_atan2_takes_cs_answer_at_zeros_infinities_and_nan(x, y):
    want = math.atan2(y, x)
    got = sm.atan2(y, x)
    assert (math.isnan(want) and math.isnan(got)) or (got == want and math.copysign(1, got) == math.copysign(1, want))


@pytest.mark.parametrize("x", [0.0, -0.0, 1.0, -1.0, 710.0, -746.0, math.inf, -math.inf, 1e-320])
def test_exp_and_log_at_their_edges(x):
    assert _ulps(sm.exp(x), math.exp(x) if x < 709.9 else math.inf) <= 1
    if x > 0:
        assert _ulps(sm.log(x), math.log(x)) <= 1
    elif x == 0:
        assert sm.log(x) == -math.inf
    else:
        assert math.isnan(sm.log(x))


def test_python_gives_the_compiled_bits():
    """``same`` runs the kernels' sources as Python: the bits a grid or a start computed in Python
    has are the ones a kernel would compute."""
    xs = RNG.uniform(-50, 50, 2000)
    for function_id, python in ((0, sm.same.sincos), (2, sm.same.exp)):
        compiled = _each(function_id, xs, xs)
        for x, row in zip(xs, compiled):
            got = python(x)
            assert (got if isinstance(got, tuple) else (got,)) == tuple(row[:len(got) if isinstance(got, tuple) else 1])
    positive = np.abs(xs) + 1e-3
    compiled = _each(3, positive, positive)
    assert [sm.same.log(x) for x in positive] == list(compiled[:, 0])


def test_gamma_within_1e_14_of_the_c_librarys():
    xs = np.concatenate([RNG.uniform(0.05, 0.5, 500), RNG.uniform(0.5, 6.0, 500), [0.4, 1.0, 1.5, 2.5]])
    got = np.array([sm.gamma(x) for x in xs])
    assert np.max(np.abs(got / np.array([math.gamma(x) for x in xs]) - 1.0)) < 1e-14  # Lanczos's nine terms


def test_geomspace_has_its_ends_exact_and_numpys_values():
    values = sm.geomspace(1.0, 12.0, 16)
    assert values[0] == 1.0 and values[-1] == 12.0 and len(set(values)) == 16
    assert np.allclose(values, np.geomspace(1.0, 12.0, 16), rtol=4e-16, atol=0)
