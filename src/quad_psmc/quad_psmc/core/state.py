"""Named indices of the paper's 12-element state (docs/model.md §1), so that no module writes
``x[6]`` for roll: ``x = [x, xd, y, yd, z, zd, phi, phid, theta, thetad, psi, psid]``."""
from __future__ import annotations

X, XD, Y, YD, Z, ZD, PHI, PHID, THETA, THETAD, PSI, PSID = range(12)
N_STATE = 12

#: positions, velocities, Euler angles and Euler-angle rates, each in x, y, z / roll, pitch, yaw order
POS = [X, Y, Z]
VEL = [XD, YD, ZD]
ANGLES = [PHI, THETA, PSI]
ANGLE_RATES = [PHID, THETAD, PSID]
