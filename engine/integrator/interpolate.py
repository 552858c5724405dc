"""Dense output between two accepted steps, for any of the integrators."""
from __future__ import annotations

from .._jit import hot


@hot
def hermite(t0, y0, f0, t1, y1, f1, t, out):
    """Cubic Hermite interpolation on [t0, t1] from end values and derivatives."""
    h = t1 - t0
    u = (t - t0) / h
    u2 = u * u
    u3 = u2 * u
    h00 = 2.0 * u3 - 3.0 * u2 + 1.0
    h10 = u3 - 2.0 * u2 + u
    h01 = -2.0 * u3 + 3.0 * u2
    h11 = u3 - u2
    for i in range(y0.shape[0]):
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i]
