"""The motor's torque-speed curve (paper, section 2.2), and the controlled drive that holds a set speed
within it."""
from __future__ import annotations

from .._jit import hot, python_of

# T_m(w) = C [a3 (w/C)^3 + a2 (w/C)^2 + a1 (w/C) + a0] in N mm, C = 150/66.
_C = 150.0 / 66.0
_A3, _A2, _A1, _A0 = -0.002441, 0.177, -5.608, 290.65
_NMM_TO_NM = 1.0e-3


@hot
def _polynomial_nm(w):
    u = w / _C
    return _C * (((_A3 * u + _A2) * u + _A1) * u + _A0) * _NMM_TO_NM


@hot
def _polynomial_slope(w):
    u = w / _C
    return (3.0 * _A3 * u * u + 2.0 * _A2 * u + _A1) * _NMM_TO_NM


def _no_load_speed() -> float:
    """The root of the polynomial between 0 and 300 rad/s, found by bisection once at import."""
    lo, hi = 0.0, 300.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if python_of(_polynomial_nm)(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


#: Speed (rad/s) where the measured polynomial crosses zero, about 148 rad/s (23.6 Hz).
NO_LOAD_SPEED = _no_load_speed()
_NO_LOAD_SLOPE = python_of(_polynomial_slope)(NO_LOAD_SPEED)
_STALL_TORQUE = python_of(_polynomial_nm)(0.0)


@hot
def motor_torque(w, scale):
    """Motor torque (N m) at shaft speed ``w`` (rad/s), scaled by ``scale``.

    Between rest and the no-load speed this is the paper's measured cubic.  Beyond the
    no-load speed it is extrapolated *linearly* with the cubic's slope there: a braking
    torque that grows with overspeed, as an induction motor's does, instead of the
    cubic's own runaway.  Below rest (the rotor driven backwards) it is held at the
    stall torque T_m(0).  Both are choices, documented in docs/model.md.
    """
    if w <= 0.0:
        return scale * _STALL_TORQUE
    if w >= NO_LOAD_SPEED:
        return scale * _NO_LOAD_SLOPE * (w - NO_LOAD_SPEED)
    return scale * _polynomial_nm(w)


@hot
def motor_torque_slope(w, scale):
    """d(motor_torque)/dw (N m s/rad), for the Jacobian: the same three pieces."""
    if w <= 0.0:
        return 0.0
    if w >= NO_LOAD_SPEED:
        return scale * _NO_LOAD_SLOPE
    return scale * _polynomial_slope(w)


def motor_torque_array(w, scale):
    """``motor_torque`` over numpy arrays, for the columns worked out in Python (NumPy, not a compiled
    kernel: a map's block is a few dozen rows, and Python calling a kernel would compile it with its
    wrappers).  The same three pieces; tests/test_model.py holds the two equal."""
    import numpy as np

    w = np.asarray(w, dtype=float)
    u = w / _C
    curve = _C * (((_A3 * u + _A2) * u + _A1) * u + _A0) * _NMM_TO_NM
    return np.asarray(scale, dtype=float) * np.where(w <= 0.0, _STALL_TORQUE,
                                                     np.where(w >= NO_LOAD_SPEED, _NO_LOAD_SLOPE * (w - NO_LOAD_SPEED),
                                                              curve))


@hot
def torque_limit(w, scale):
    """The most torque (N m) the motor can give at shaft speed ``w`` (rad/s): its curve, scaled by
    ``scale``, and none beyond its no-load speed (where the curve turns to braking)."""
    return max(motor_torque(w, scale), 0.0)


@hot
def controlled_torque(w, hold, set_speed, scale, inertia, response):
    """The controlled drive's torque (N m) at shaft speed ``w`` (rad/s): the torque ``hold`` that keeps the
    speed where it is, plus what brings it back to ``set_speed`` at the time constant ``response`` (s)
    through the motor's inertia ``inertia``, limited to +-``torque_limit``: an ideal speed loop inside the
    motor's curve, and the curve itself beyond (docs/model.md, "The drives")."""
    limit = torque_limit(w, scale)
    demand = hold + inertia * (set_speed - w) / response
    return min(max(demand, -limit), limit)


@hot
def controlled_torque_slope(w, hold, set_speed, scale, inertia, response):
    """d(controlled torque)/dw (N m s/rad) with ``hold`` held, and whether the limit is in force: 0 (the
    speed loop's -inertia / response), 1 (at +limit) or -1 (at -limit), for the Jacobian."""
    limit = torque_limit(w, scale)
    demand = hold + inertia * (set_speed - w) / response
    if demand > limit:
        return (scale * _polynomial_slope(w) if 0.0 < w < NO_LOAD_SPEED else 0.0), 1
    if demand < -limit:
        return (-scale * _polynomial_slope(w) if 0.0 < w < NO_LOAD_SPEED else 0.0), -1
    return -inertia / response, 0
