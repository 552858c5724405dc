"""The rotor's state vector: its layout, named, and the names its recorded columns carry.

y = [x, y, theta, phi, x', y', theta', phi']: the generalised coordinates, then their rates in
the same order.  The integrators rely on that order (Rodas4 reduces its linear solve with it:
the first half's derivatives are the second half), so a model that adds coordinates adds them
to both halves.  Kernels index the state by these constants, never by a literal.
"""
from __future__ import annotations

from ..layout import check_indices

#: (column name in a recorded trajectory, meaning), in state order.
STATE = (
    ("x_m", "disk-centre x"),
    ("y_m", "disk-centre y"),
    ("theta_rad", "motor angle"),
    ("phi_rad", "shaft torsion; the disk angle is theta + phi"),
    ("vx_m_s", "disk-centre x'"),
    ("vy_m_s", "disk-centre y'"),
    ("omega_rad_s", "motor speed theta'"),
    ("phi_dot_rad_s", "torsion rate phi'"),
)
STATE_NAMES = tuple(name for name, _ in STATE)
N_STATE = len(STATE)
#: The number of generalised coordinates: y[:N_COORDS] are positions, y[N_COORDS:] their rates.
N_COORDS = N_STATE // 2

I_X, I_Y, I_THETA, I_PHI, I_VX, I_VY, I_OMEGA, I_PHIDOT = range(N_STATE)
check_indices(globals(), "I_", ("x", "y", "theta", "phi", "vx", "vy", "omega", "phidot"))
