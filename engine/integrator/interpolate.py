"""Dense output between two accepted steps, for any of the integrators."""
from __future__ import annotations

from .._jit import hot


@hot
def hermite_weights(u):
    """The cubic Hermite basis at u in [0, 1]: the weights of y0, h f0, y1 and h f1."""
    u2 = u * u
    u3 = u2 * u
    return 2.0 * u3 - 3.0 * u2 + 1.0, u3 - 2.0 * u2 + u, -2.0 * u3 + 3.0 * u2, u3 - u2


@hot
def hermite(t0, y0, f0, t1, y1, f1, t, out):
    """Cubic Hermite interpolation on [t0, t1] from end values and derivatives."""
    h = t1 - t0
    h00, h10, h01, h11 = hermite_weights((t - t0) / h)
    for i in range(y0.shape[0]):
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]


@hot
def crossing_time(t0, v0, d0, t1, v1, d1, mark):
    """The time in [t0, t1] at which a component with values v0, v1 and rates d0, d1 at the step's
    ends reaches ``mark`` on its cubic Hermite curve (v0 < mark <= v1): Newton's iterations from the
    linear guess, kept inside the step."""
    h = t1 - t0
    u = (mark - v0) / (v1 - v0)
    for _ in range(4):
        h00, h10, h01, h11 = hermite_weights(u)
        value = h00 * v0 + h10 * h * d0 + h01 * v1 + h11 * h * d1
        u2 = u * u
        slope = (6.0 * u2 - 6.0 * u) * (v0 - v1) + (3.0 * u2 - 4.0 * u + 1.0) * h * d0 + (3.0 * u2 - 2.0 * u) * h * d1
        if not slope > 0.0:
            break
        u = min(max(u - (value - mark) / slope, 0.0), 1.0)
    return t0 + u * h
