"""Central differences of a right-hand side, for the analytic Jacobians' tests."""
import numpy as np


def central_differences(rhs, s, p, branch):
    """d rhs / d s at ``s`` by central differences at a relative step of 1e-7, and whether any
    step crossed to another branch of the contact law (``branch(s, p)``: touch-down or the
    F_n >= 0 clip), where a difference is no derivative."""
    n = len(s)
    fd = np.empty((n, n))
    f_plus, f_minus = np.empty(n), np.empty(n)
    crossed = False
    for j in range(n):
        step = 1e-7 * max(abs(s[j]), 1e-3)
        sp, sm = s.copy(), s.copy()
        sp[j] += step
        sm[j] -= step
        crossed |= branch(sp, p) != branch(s, p) or branch(sm, p) != branch(s, p)
        rhs(0.0, sp, p, f_plus)
        rhs(0.0, sm, p, f_minus)
        fd[:, j] = (f_plus - f_minus) / (2 * step)
    return fd, crossed
