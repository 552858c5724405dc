"""The metrics' quadrature inside a step: crossings, trapezoids and the radius peak on the Hermite curve."""
import math

import numpy as np
import pytest

from engine.metrics.online import _crossing_share, _radius_peak


def test_crossing_share_is_the_part_of_the_step_a_linear_quantity_is_positive():
    assert _crossing_share(1.0, 2.0) == 1.0
    assert _crossing_share(-1.0, 0.0) == 0.0
    assert _crossing_share(-1.0, 3.0) == pytest.approx(0.75)  # positive from u = 1/4 on
    assert _crossing_share(3.0, -1.0) == pytest.approx(0.75)  # positive until u = 3/4


def _ellipse_state(t, a, b, w):
    """A point on x = a cos(w t), y = b sin(w t) with its velocity, in the rotor's state layout."""
    y = np.zeros(8)
    y[0], y[1] = a * math.cos(w * t), b * math.sin(w * t)
    y[4], y[5] = -a * w * math.sin(w * t), b * w * math.cos(w * t)
    return y


@pytest.mark.parametrize("dt", [0.2, 0.1, 0.05])
def test_radius_peak_inside_a_step_is_found_on_the_hermite_curve(dt):
    # R peaks at a = 2 when t = 0; the step [t0, t0 + dt] straddles it off-centre.
    a, b, w = 2.0, 1.0, 1.0
    t0 = -0.3 * dt
    y0, y1 = _ellipse_state(t0, a, b, w), _ellipse_state(t0 + dt, a, b, w)
    end = math.hypot(y1[0], y1[1])
    r, at = _radius_peak(y0, y1, end, dt)
    assert a - r < 1e-3 * (a - end)  # far closer to the peak than either end of the step
    assert abs(r - a) < 2.0 * dt**4  # a cubic's error, O(dt^4)
    assert t0 + at * dt == pytest.approx(0.0, abs=0.05 * dt)


def test_radius_peak_is_the_end_without_a_maximum_inside():
    y0, y1 = _ellipse_state(0.2, 2.0, 1.0, 1.0), _ellipse_state(0.4, 2.0, 1.0, 1.0)  # R falling throughout
    r, at = _radius_peak(y0, y1, math.hypot(y1[0], y1[1]), 0.2)
    assert at == 1.0 and r == pytest.approx(math.hypot(y1[0], y1[1]), rel=1e-15)
