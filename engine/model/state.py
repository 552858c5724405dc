"""The state vector: its layout, named, and the names its recorded columns carry.

The rotor's: y = [x, y, theta, phi, x', y', theta', phi'], its generalised coordinates, then
their rates in the same order.  A stator that moves adds its own states after them
(``engine.model.stator``; a flexible ring, ``ring = "flexible"``, its [x_s, y_s, x_s', y_s']), and x
and y are then the disk centre's displacement *relative to the stator*.  So every kernel that looks
at the contact or the orbit (the contact law, the touch-down guard, every metric) reads the first 8
as it does with a fixed ring, and sees the relative orbit; only the right-hand side knows the ring
moves.  Rodas4 and BDF are told which entries are coordinates and which their rates
(``POSITIONS``, ``VELOCITIES``, and the stator's after them).  Kernels index the
state by these constants, never by a literal.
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

#: Which entries of the rotor's state are coordinates, and which their rates, pairwise.  A stator's
#: own states follow, its coordinates and then their rates (``engine.model.stator``).
POSITIONS = (I_X, I_Y, I_THETA, I_PHI)
VELOCITIES = (I_VX, I_VY, I_OMEGA, I_PHIDOT)
