"""Names and indices of the stored signals and in-loop metrics (one definition each)."""

TRAJECTORY_COLUMNS = (
    "t", "x", "y", "z", "phi", "theta", "psi", "vx", "vy", "vz", "p", "q", "r",
    "U1", "eta", "U2", "U3", "U4", "rho", "F1", "F2", "F3", "F4", "U1_ddot", "rho_est",
)  # fmt: skip
"""Columns of a trajectory row: t (s); x, y, z (m); phi, theta, psi (rad); vx, vy, vz (m/s, W);
p, q, r (rad/s, B); U1 (N); eta (N/s); U2, U3, U4 (N); rho clearance (m); F1..F4 rotor forces
(N); U1_ddot = d(eta)/dt (N/s^2); rho_est the clearance the guidance used (m): rho itself
with exact sensing, the last laser scan's estimate with laser sensing."""
UNITS = {
    "t": "s", "x": "m", "y": "m", "z": "m", "phi": "rad", "theta": "rad", "psi": "rad",
    "vx": "m/s", "vy": "m/s", "vz": "m/s", "p": "rad/s", "q": "rad/s", "r": "rad/s",
    "U1": "N", "eta": "N/s", "U2": "N", "U3": "N", "U4": "N", "rho": "m",
    "F1": "N", "F2": "N", "F3": "N", "F4": "N", "U1_ddot": "N/s^2", "rho_est": "m",
}  # fmt: skip
COL_T = 0
COL_STATE = 1  # 14 extended model states follow (model.state layout)
COL_U2, COL_U3, COL_U4 = 15, 16, 17
COL_RHO = 18
COL_F = 19
COL_UT1 = 23
COL_RHO_EST = 24
N_COLUMNS = len(TRAJECTORY_COLUMNS)

# in-loop metric accumulators
M_MIN_RHO = 0
M_COLLISION_T = 1
M_THRUST_MIN = 2
M_THRUST_MAX = 3
M_MIN_ROTOR_F = 4
M_INFEASIBLE_STEPS = 5
M_MAX_ROLL = 6
M_MAX_PITCH = 7
M_MAX_SPEED = 8
M_PATH = 9
M_T_GOAL = 10
M_T_YAW = 11
M_JERK_SQ = 12
M_STEPS = 13
M_SATURATED_STEPS = 14  # steps whose demanded rotor forces leave the rotor range
M_MAX_EXCESS = 15  # the largest distance of a demanded rotor force outside it (N)
M_MAX_YAW_RATE = 16  # the largest |r| of the stored rows (rad/s)
N_METRICS = 17
