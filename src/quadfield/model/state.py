"""Index constants of the state vectors (design §1). One definition, used everywhere.

Model plant, 12 states plus the two dynamic-extension states of the controller:
``x y z phi theta psi vx vy vz p q r U1 eta`` (m, rad, m/s in W, rad/s in B, N, N/s).

Chain plant (the ideal integrator chains of the report's fig. 6), also 14 states:
``x y z  vx vy vz  ax ay az  jx jy jz  psi psi_dot`` (m, m/s, m/s^2, m/s^3, rad, rad/s).
"""

# model plant + dynamic extension
X, Y, Z = 0, 1, 2
PHI, THETA, PSI = 3, 4, 5
VX, VY, VZ = 6, 7, 8
P, Q, R = 9, 10, 11
U1, ETA = 12, 13
N_PLANT = 12
N_EXTENDED = 14

# chain plant
C_POS = 0
C_VEL = 3
C_ACC = 6
C_JERK = 9
C_PSI = 12
C_PSI_DOT = 13
N_CHAIN = 14

MODEL_STATE_NAMES = (
    "x", "y", "z", "phi", "theta", "psi", "vx", "vy", "vz", "p", "q", "r", "U1", "eta",
)  # fmt: skip
